#!/usr/bin/env bash
# The ratio rho(P) of the densification's local pressure to the imposed one on the
# elastic specimen (docs/densification.md, "the pressure ratio"):
# the main job's sphere (data/scenes/silica_sphere.toml without [densification]),
# pressure raised in 100 us ramps to each level and held 100 us, a frame of the
# element pressures at the end of each ramp and hold; then, per frame, the mean over
# the interior elements of their neighbourhood pressure (the element and its bonded
# interior neighbours), over the imposed one, with the boundary and own readings
# beside it. Needs python3 with h5py and numpy.
#   bench/pressure_ratio.sh ["LEVELS (GPa)"] [SEED] [N] [SHAPE]
# default: "1 5 10 15 20 25" 1 20000 sphere (SHAPE: sphere, box (80 mm cube),
# cylinder (80 x 100 mm)). It also prints the ratio the stage computes for the
# sample, the interior's c over the run's (data/calibration/shape_correction.toml).
set -euo pipefail
cd "$(dirname "$0")/.."
levels=${1:-"1 5 10 15 20 25"}
seed=${2:-1}
n=${3:-20000}
shape=${4:-sphere}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 - "$levels" "$seed" data/scenes/silica_sphere.toml "$tmp/s.toml" "$n" "$shape" <<'EOP'
import re, sys
levels, seed, src, dst, n, shape = sys.argv[1].split(), sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5], sys.argv[6]
s = open(src).read()
s = re.sub(r'^n = .*$', f'n = {n}', s, flags=re.M)
domain = {'sphere': 'shape = "sphere"\ndiameter = 0.1',
          'box': 'shape = "box"\nlengths = [0.08, 0.08, 0.08]',
          'cylinder': 'shape = "cylinder"\ndiameter = 0.08\nheight = 0.1'}[shape]
s = re.sub(r'^shape = .*\ndiameter = .*$', domain, s, flags=re.M)
s = re.sub(r'\[densification\][^\[]*', '', s)
pts, t = ['[0.0, 0.0]'], 0.0
for p in levels:
    for _ in range(2):
        t += 1e-4
        pts.append(f'[{t:.4e}, {float(p) * 1e9:.4e}]')
s = re.sub(r'^pressure = .*$', 'pressure = [' + ', '.join(pts) + ']', s, flags=re.M)
s = re.sub(r'^duration = .*$', f'duration = {t:.4e}', s, flags=re.M)
s = re.sub(r'^seed = .*$', f'seed = {seed}', s, flags=re.M)
s = re.sub(r'^frames = .*$', 'frames = 1', s, flags=re.M)
s = s.replace('[output]', '[output]\ncheckpoint_every = 1000000')
open(dst, 'w').write(s)
EOP
# A frame at the end of every ramp and hold: 1e-4 s in steps of the run's dt.
dt=$(./target/release/dem check --json "$tmp/s.toml" | python3 -c 'import json,sys; print(json.load(sys.stdin)["dt"])')
every=$(python3 -c "print(round(1e-4 / $dt))")
sed -i "s/^frames = 1/frame_every = $every/" "$tmp/s.toml"
./target/release/dem run -q "$tmp/s.toml" -o "$tmp/r.h5" || echo "(the run stopped: the frames before it are read)"
python3 - "$tmp/r.h5" data/calibration/shape_correction.toml <<'EOP'
import sys, tomllib
import h5py, numpy as np
f = h5py.File(sys.argv[1], 'r')
line = tomllib.load(open(sys.argv[2], 'rb'))['shape_correction']['interior']['fit']
s = f['series']
steps, imposed = s['step'][:], s['pressure'][:]
b = f['elements/boundary'][:].astype(bool)
pairs = f['bonds/pairs'][:]
c = f.attrs['shape_correction']
print(f"# {len(b)} elements, seed {f.attrs['seed']}, boundary fraction {b.mean():.4f}, c {c:.4f}; computed ratio (the interior's c over it) {line['intercept'] / c:.4f}")
print("# imposed GPa | interior neighbourhood | interior own (std) | boundary own")
rows = []
for name in sorted(f['frames'].keys())[1:]:
    step = int(name)
    p_imp = np.interp(step, steps, imposed)
    p = f['frames'][name]['pressure'][:]
    total = np.where(~b, p, 0.0)
    count = (~b).astype(float)
    for a, c in ((0, 1), (1, 0)):
        i, j = pairs[:, a], pairs[:, c]
        m = ~b[j]
        np.add.at(total, i[m], p[j[m]])
        np.add.at(count, i[m], 1.0)
    nb = total[~b] / count[~b]
    print(f"# {p_imp / 1e9:6.2f} | {nb.mean() / p_imp:.3f} | {p[~b].mean() / p_imp:.3f} ({p[~b].std() / p_imp:.3f}) | {p[b].mean() / p_imp:.3f}")
    rows.append((p_imp, nb.mean() / p_imp))
# The last frame at each level (the end of its hold, or of its ramp if the run
# stopped in the hold), as the table's points; the first held at zero pressure.
last = {}
for p, r in rows:
    last[round(p / 1e8)] = (p, r)
held = [last[k] for k in sorted(last)]
print("points = [")
print(f"  [0.0, {held[0][1]:.3f}],")
for p, r in held:
    print(f"  [{p:.4e}, {r:.3f}],")
print("]")
EOP
