#!/usr/bin/env bash
# The largest safe time step of each densification reading (docs/densification.md):
# a 2 000-element, 20 mm silica sphere densifying through a cycle to PEAK, at
# fractions of the stable estimate (which already divides by the stiffening the
# densification can reach); `force_dt` past 1. Prints one markdown row per run:
# completed with its permanent volume change, or the diagnostic it stopped with.
#   bench/densification_dt.sh [PEAK (Pa)] ["SAFETIES"]   default: 25e9 "0.5 0.8 1.0 1.3 1.6"
set -euo pipefail
cd "$(dirname "$0")/.."
peak=${1:-25e9}
safeties=${2:-"0.5 0.8 1.0 1.3 1.6"}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
law=$(pwd)/data/materials/silica.toml
echo "| reading | safety | outcome |"
echo "|---|---|---|"
for reading in rest_length force_correction; do
  for f in $safeties; do
    dt=""
    if awk "BEGIN{exit !($f > 1)}"; then
      dt="force_dt = true"
    fi
    cat > "$tmp/s.toml" <<EOT
[domain.packing]
diameter = 0.02
n = 2000
seed = 1
[material]
young_macro = 72e9
poisson_macro = 0.17
density = 3235.294
[loading]
pressure = [[0.0, 0.0], [1.0e-4, $peak], [2.0e-4, 0.0], [2.5e-4, 0.0]]
[solver]
duration = 2.5e-4
damping = "local_non_viscous"
damping_coefficient = 0.7
energy_tolerance = 0.1
EOT
    cat >> "$tmp/s.toml" <<EOT
[virial]
[densification]
law = "$law"
reading = "$reading"
[output]
frames = 1
series_every = 20
EOT
    if [ -n "$dt" ]; then
      est=$(./target/release/dem check --json "$tmp/s.toml" | python3 -c 'import json,sys; print(json.load(sys.stdin)["stable_dt"])')
      sed -i "s/^energy_tolerance = 0.1/energy_tolerance = 0.1\ndt = $(python3 -c "print($f * $est)")\nforce_dt = true/" "$tmp/s.toml"
    else
      sed -i "s/^energy_tolerance = 0.1/energy_tolerance = 0.1\nsafety = $f/" "$tmp/s.toml"
    fi
    if ./target/release/dem run "$tmp/s.toml" -o "$tmp/r.h5" > "$tmp/out" 2> "$tmp/err"; then
      echo "| $reading | $f | completed: $(sed -n 's/^permanent *volume change \([0-9.]*\) %.*/\1/p' "$tmp/out") % permanent |"
    else
      echo "| $reading | $f | stopped: $(sed -n 's/^error: the run went unstable: \(step [0-9]*: [^;(]*\).*/\1/p' "$tmp/err" | head -c 150) |"
    fi
    rm -f "$tmp/r.h5"
  done
done
