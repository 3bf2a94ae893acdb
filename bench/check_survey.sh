#!/usr/bin/env bash
# The measured values behind the check thresholds of docs/packing.md: packs spheres,
# boxes and cylinders at several sizes and seeds and tabulates every check value.
#   bench/check_survey.sh            (about 2 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
run() { # label, then dem pack arguments
  local label=$1; shift
  ./target/release/dem pack -q "$@" -o "$tmp/d.h5"
  ./target/release/dem inspect --json "$tmp/d.h5" >"$tmp/d.json" || true
  python3 - "$label" "$tmp/d.json" <<'PY'
import json, sys
label, path = sys.argv[1], sys.argv[2]
j = json.load(open(path))
c = {k["name"]: k["value"] for k in j["checks"]}
fmt = lambda k, f="{:.4f}": f.format(c[k]) if k in c else "-"
print(f"| {label} | {j['bulk_volume_fraction'] or float('nan'):.4f} | {fmt('radial_profile')} | {fmt('subvolume_spread')} "
      f"| {fmt('below_three_bonds')} | {fmt('fabric_anisotropy')} | {fmt('direction_uniformity')} | {j['direction_p_value']:.2g} "
      f"| {j['overlap']['mean']:.4f} | {j['overlap']['max']:.4f} | {'yes' if j['passed'] else 'NO'} |")
PY
}
echo "| domain | bulk fraction | radial_profile | subvolume_spread | below_three_bonds | fabric_anisotropy | direction_uniformity | direction p-value | mean overlap | max overlap | all pass |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
for seed in 1 2 3; do run "sphere 2 000, seed $seed" -n 2000 --seed $seed; done
for seed in 1 2 3; do run "sphere 20 000, seed $seed" -n 20000 --seed $seed; done
for seed in 1 2; do run "box 1x1x2, 10 000, seed $seed" --shape box --lengths 0.05,0.05,0.1 -n 10000 --seed $seed; done
for seed in 1 2; do run "cylinder d x 2d, 10 000, seed $seed" --shape cylinder --diameter 0.05 --height 0.1 -n 10000 --seed $seed; done
run "cube, 20 000" --shape box --lengths 0.1,0.1,0.1 -n 20000
