#!/usr/bin/env bash
# The densification's readings compared on the main job (docs/densification.md):
# data/scenes/silica_sphere.toml, one sample packed once, for each reading of the
# return and each local state, `dem campaign` of its cycle scaled to each peak
# (one run at a time, on all the cores); the elastic sphere (no [densification])
# at the first peak beside them for the step's cost. Prints a markdown table:
# steps per second, wall time, the permanent volume change against the law's, the
# loading curve's rms departure from the law's, or the diagnostic of a run that
# stopped.
#   bench/densification_readings.sh ["PEAKS (Pa)"]     default: "14e9,25e9"
set -euo pipefail
cd "$(dirname "$0")/.."
peaks=${1:-"14e9,25e9"}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
./target/release/dem pack -q -n 20000 --seed 1 -o "$tmp/sample.h5"
law=$(pwd)/data/materials/silica.toml
# The main scene on the packed sample with reading $1 and local state $2
# ("none": no [densification] table, peaked at the first peak).
scene() {
  sed -e '/^\[domain.packing\]/,/^seed = /d' \
      -e 's/^fields = .*/fields = ["position"]/' -e "s#\"../materials/silica.toml\"#\"$law\"#" \
      data/scenes/silica_sphere.toml > "$tmp/s.toml"
  printf '[domain]\nfile = "sample.h5"\n' >> "$tmp/s.toml"
  if [ "$1" = none ]; then
    python3 - "$tmp/s.toml" "${peaks%%,*}" <<'EOP'
import sys, re
p = sys.argv[1]; s = open(p).read()
s = re.sub(r'\[densification\][^\[]*', '', s).replace('25.0e9', sys.argv[2])
# The loading only: the elastic cycle's balance drifts past 10 % on unloading.
s = re.sub(r'^duration = .*$', 'duration = 3.0e-4', s, flags=re.M)
open(p, 'w').write(s)
EOP
  else
    sed -i -e "s/^reading = .*/reading = \"$1\"/" -e "s/^local = .*/local = \"$2\"/" "$tmp/s.toml"
  fi
}
echo "20000 elements, $(nproc) threads, $(date -u +%F) $(git rev-parse --short HEAD)"
echo
scene none none
./target/release/dem run "$tmp/s.toml" -o "$tmp/elastic.h5" > "$tmp/out" || true
echo "elastic, loaded to ${peaks%%,*} Pa: $(sed -n 's/^speed *\([0-9.]*\) steps\/s.*/\1/p' "$tmp/out") steps/s"
echo
echo "| reading | local | peak GPa | steps/s | wall s | permanent % | law % | difference (points) | loading curve rms (points) |"
echo "|---|---|---|---|---|---|---|---|---|"
for reading in rest_length force_correction; do
  for local in neighbourhood element; do
    scene "$reading" "$local"
    mkdir -p "$tmp/$reading-$local"
    ./target/release/dem campaign "$tmp/s.toml" --max-pressure "$peaks" --jobs 1 \
      -o "$tmp/$reading-$local" > /dev/null || true
    python3 - "$tmp/$reading-$local"/*_campaign.csv "$reading" "$local" <<'EOP'
import csv, sys
for r in csv.DictReader(open(sys.argv[1])):
    peak = float(r['max_pressure_pa']) / 1e9
    head = f"| {sys.argv[2]} | {sys.argv[3]} | {peak:g} |"
    if r['failure']:
        print(f"{head} - | {float(r['seconds']):.1f} | stopped: {r['failure'][:160]} | | | |")
        continue
    sps = int(r['steps']) / float(r['seconds'])
    perm, law = 100 * float(r['permanent_volume_change']), 100 * float(r['law_permanent_strain'])
    print(f"{head} {sps:.1f} | {float(r['seconds']):.1f} | {perm:.2f} | {law:.2f} | {perm - law:+.2f} | {100 * float(r['curve_error']):.2f} |")
EOP
  done
done
