#!/usr/bin/env bash
# The paper's virial study (docs/virial.md): the four scenes data/scenes/virial_*.toml
# (elastic 100 mm silica sphere, 10 000 elements, 1 GPa), then the table and figure of
# examples/virial_study.py.   bench/virial_study.sh [FIGURE.png]
set -euo pipefail
cd "$(dirname "$0")/.."
fig=${1:-docs/virial_pressures.png}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
files=()
for v in constant variable boundary_corrected shape_corrected; do
  ./target/release/dem run -q "data/scenes/virial_$v.toml" -o "$tmp/$v.h5"
  files+=("$tmp/$v.h5")
done
python3 examples/virial_study.py "${files[@]}" --plot "$fig"
