#!/usr/bin/env bash
# The shape correction c of Eq. 17 against the element count (docs/virial.md): for
# each size and seed, an elastic 100 mm silica sphere under a pressure ramped to
# 1 GPa over 200 us and held 100 us, virial volume Eq. 15 (c = 1), then
# `dem calibrate-shape`. Prints one markdown row per run and the mean per size.
#   bench/shape_study.sh "SIZES" "SEEDS" [SCOPE]   default: "2000 5000 10000 20000 40000" "1 2 3"
# SCOPE, `interior` (default) or `sample`, is the packing's coordination_scope.
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-"2000 5000 10000 20000 40000"}
seeds=${2:-"1 2 3"}
scope=${3:-interior}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| elements | seed | c | specimen/imposed range | run s |"
echo "|---|---|---|---|---|"
declare -A sum count
for n in $sizes; do
  for seed in $seeds; do
    sed -e "s/^n = .*/n = $n/" -e "s/^seed = .*/seed = $seed\ncoordination_scope = \"$scope\"/" \
      data/scenes/virial_boundary_corrected.toml > "$tmp/s.toml"
    t0=$(date +%s.%N)
    ./target/release/dem run -q "$tmp/s.toml" -o "$tmp/r.h5"
    t1=$(date +%s.%N)
    line=$(./target/release/dem calibrate-shape "$tmp/r.h5")
    c=$(sed -n 's/^c = \([0-9.]*\) .*/\1/p' <<<"$line")
    range=$(sed -n 's/.*specimen\/imposed \([0-9.]* \.\. [0-9.]*\);.*/\1/p' <<<"$line")
    awk -v n="$n" -v s="$seed" -v c="$c" -v r="$range" -v t0="$t0" -v t1="$t1" \
      'BEGIN{printf "| %s | %s | %s | %s | %.1f |\n", n, s, c, r, t1 - t0}'
    sum[$n]=$(awk -v a="${sum[$n]:-0}" -v b="$c" 'BEGIN{print a + b}')
    count[$n]=$(( ${count[$n]:-0} + 1 ))
  done
done
echo
echo "mean per size (the rows of data/calibration/shape_correction.toml):"
for n in $sizes; do
  awk -v n="$n" -v s="${sum[$n]}" -v k="${count[$n]}" 'BEGIN{printf "  [%s, %.4f],\n", n, s / k}'
done
