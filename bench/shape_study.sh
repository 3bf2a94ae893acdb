#!/usr/bin/env bash
# The shape correction c of Eq. 17 against the fraction of boundary elements, over
# shapes and sizes (docs/virial.md): for each shape, size and seed, an elastic
# silica specimen (Table I) under a pressure ramped to 1 GPa over 200 us and held
# 100 us, virial volume Eq. 15 (c = 1), then `dem calibrate-shape`. Prints one row
# per run, in the format of data/calibration/shape_correction.toml's `runs` (with
# the interior elements' own c beside), then the least-squares line c = a + b f
# through them (f the boundary fraction).
#   bench/shape_study.sh [SCOPE] [RUNS]
# SCOPE: `interior` (default) or `sample`, the packing's coordination_scope.
# RUNS: "shape:n:seed ..." (default: the shipped study's).
set -euo pipefail
cd "$(dirname "$0")/.."
scope=${1:-interior}
default="sphere:2000:1 sphere:2000:2 sphere:5000:1 sphere:5000:2 sphere:10000:1 sphere:10000:2
  sphere:20000:1 sphere:20000:2 sphere:50000:1 sphere:100000:1
  box:2000:1 box:2000:2 box:5000:1 box:5000:2 box:10000:1 box:10000:2 box:20000:1 box:40000:1
  cylinder:2000:1 cylinder:2000:2 cylinder:5000:1 cylinder:5000:2 cylinder:10000:1
  cylinder:10000:2 cylinder:20000:1 cylinder:40000:1"
runs=${2:-$default}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "# [shape, elements, seed, boundary fraction, c, interior c]"
for run in $runs; do
  IFS=: read -r shape n seed <<<"$run"
  case $shape in
    sphere) domain='shape = "sphere"\ndiameter = 0.1' ;;
    box) domain='shape = "box"\nlengths = [0.08, 0.08, 0.08]' ;;
    cylinder) domain='shape = "cylinder"\ndiameter = 0.08\nheight = 0.1' ;;
    *) echo "unknown shape $shape" >&2; exit 2 ;;
  esac
  sed -e "s/^shape = .*/$domain/" -e '/^diameter = 0.1$/d' -e "s/^n = .*/n = $n/" \
    -e "s/^seed = .*/seed = $seed\ncoordination_scope = \"$scope\"/" \
    data/scenes/virial_boundary_corrected.toml > "$tmp/s.toml"
  ./target/release/dem run -q "$tmp/s.toml" -o "$tmp/r.h5"
  line=$(./target/release/dem calibrate-shape "$tmp/r.h5")
  c=$(sed -n 's/^c = \([0-9.]*\) .*/\1/p' <<<"$line")
  f=$(sed -n 's/.*boundary fraction \([0-9.]*\),.*/\1/p' <<<"$line")
  ci=$(sed -n 's/.*interior c \([0-9.]*\);.*/\1/p' <<<"$line")
  echo "  [\"$shape\", $n, $seed, $f, $c, $ci],"
done | tee "$tmp/rows"
awk -F'[][,]+' '{f = $5; c = $6; n++; sf += f; sc += c; sff += f * f; sfc += f * c}
  END {b = (n * sfc - sf * sc) / (n * sff - sf * sf); a = (sc - b * sf) / n;
       printf "fit: c = %.5f + %.5f f over %d runs\n", a, b, n}' "$tmp/rows"
