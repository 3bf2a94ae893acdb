#!/usr/bin/env bash
# E_M and nu_M of the uniaxial test against the element count and the coordination
# scope (docs/calibration.md, "What the moduli depend on: the sample's size"): a
# 10 x 10 x 20 mm box with Table I beams (E_mu 129 GPa, r_tilde 0.6), stretched
# along z, solved statically; both readings. Writes the TOML that
# data/calibration/size_study.toml ships, and `dem plot` draws.
#   bench/size_study.sh "SIZES" "SEEDS" "SCOPES" > data/calibration/size_study.toml
#   default: "2000 4000 10000" "1 2 3" "sample interior"
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-"2000 4000 10000"}
seeds=${2:-"1 2 3"}
scopes=${3:-"sample interior"}
cargo build --release -q -p dem-sim --features statics --example uniaxial
echo "# E_M and nu_M of the static uniaxial test against the element count (docs/calibration.md)."
echo "# Made on $(date -u +%Y-%m-%d) at commit $(git rev-parse --short HEAD) by"
echo "#   bench/size_study.sh \"$sizes\" \"$seeds\" \"$scopes\""
echo "[size_study]"
echo "command = 'bench/size_study.sh \"$sizes\" \"$seeds\" \"$scopes\"'"
echo "runs = ["
for scope in $scopes; do
  for n in $sizes; do
    for seed in $seeds; do
      line=$(./target/release/examples/uniaxial "$n" "$seed" "$scope" 129e9 0.6)
      read -r by bn ny nn < <(sed -n 's/.*bulk E_M \([^ ]*\) nu_M \([^ ]*\) .* nominal E_M \([^ ]*\) nu_M \([^ ]*\) .*/\1 \2 \3 \4/p' <<<"$line")
      echo "  { elements = $n, seed = $seed, scope = \"$scope\", bulk_young = $by, bulk_poisson = $bn, nominal_young = $ny, nominal_poisson = $nn },"
    done
  done
done
echo "]"
