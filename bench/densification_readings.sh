#!/usr/bin/env bash
# The densification's readings compared on the main job (docs/densification.md):
# data/scenes/silica_sphere.toml with its cycle scaled to each peak pressure, for
# each reading of the return and each local state, and the elastic sphere (no
# [densification]) beside them for the step's cost. One sample, packed once.
# Prints a markdown table: steps per second, wall time, the permanent volume change
# against the law's, or the diagnostic of a run that stopped.
#   bench/densification_readings.sh ["PEAKS (Pa)"]     default: "14e9 25e9"
set -euo pipefail
cd "$(dirname "$0")/.."
peaks=${1:-"14e9 25e9"}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
./target/release/dem pack -q -n 20000 --seed 1 -o "$tmp/sample.h5"
law=$(pwd)/data/materials/silica.toml
# The main scene on the packed sample, its peak at $1, with densification keys $2
# ("none": no [densification] table).
scene() {
  sed -e '/^\[domain.packing\]/,/^seed = /d' -e "s/25.0e9/$1/" \
      -e 's/^fields = .*/fields = ["position"]/' -e "s#\"../materials/silica.toml\"#\"$law\"#" \
      data/scenes/silica_sphere.toml > "$tmp/s.toml"
  printf '[domain]\nfile = "sample.h5"\n' >> "$tmp/s.toml"
  if [ "$2" = none ]; then
    python3 - "$tmp/s.toml" <<'EOP'
import sys, re
p = sys.argv[1]; s = open(p).read()
s = re.sub(r'\[densification\][^\[]*', '', s)
open(p, 'w').write(s)
EOP
  else
    sed -i -e "s/^reading = .*/reading = \"${2%/*}\"/" -e "s/^local = .*/local = \"${2#*/}\"/" "$tmp/s.toml"
  fi
}
echo "20000 elements, $(nproc) threads, $(date -u +%F) $(git rev-parse --short HEAD)"
echo
echo "| peak GPa | densification | steps/s | wall s | permanent % | law % | difference | outcome |"
echo "|---|---|---|---|---|---|---|---|"
for peak in $peaks; do
  for v in none rest_length/neighbourhood rest_length/element force_correction/neighbourhood force_correction/element; do
    scene "$peak" "$v"
    if ./target/release/dem run "$tmp/s.toml" -o "$tmp/r.h5" > "$tmp/out" 2> "$tmp/err"; then
      outcome=completed
    else
      outcome="stopped: $(sed -n 's/^error: the run went unstable: \(step [0-9]*: [^;(]*\).*/\1/p' "$tmp/err" | head -1)"
    fi
    sps=$(sed -n 's/^speed *\([0-9.]*\) steps\/s.*/\1/p' "$tmp/out")
    wall=$(sed -n 's/^wall time *\([0-9.]*\) s/\1/p' "$tmp/out")
    perm=$(sed -n 's/^permanent *volume change \([0-9.-]*\) %.*/\1/p' "$tmp/out")
    lawp=$(sed -n "s/^permanent .*the law's \([0-9.]*\) %.*/\1/p" "$tmp/out")
    diff=$(sed -n 's/^permanent .*(\([-+0-9.]*\) points).*/\1/p' "$tmp/out")
    [ "$v" = none ] && perm=$(sed -n 's/^volume .*change (V - V0)\/V0 \([-0-9.e]*\)/\1/p' "$tmp/out" | awk '{printf "%.2f", -100*$1}')
    echo "| $(awk "BEGIN{print $peak/1e9}") | ${v/\// \/ } | ${sps:--} | ${wall:--} | ${perm:--} | ${lawp:--} | ${diff:--} | $outcome |"
    rm -f "$tmp/r.h5"
  done
done
