#!/usr/bin/env bash
# Cost per step of each stage of `dem run`, on one sample: a scene pays only for
# the stages it asks for. The sample is packed once (`dem pack`) and read by every
# variant; each variant runs STEPS steps, best of REPEAT runs. Prints a markdown table.
#   bench/stage_cost.sh [ELEMENTS] [STEPS] [REPEAT]     default: 20000 400 3
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-20000}
steps=${2:-400}
repeat=${3:-3}
cargo build --release -q -p dem-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
./target/release/dem pack -q -n "$n" -o "$tmp/sample.h5"

base() {
  cat <<EOT
[domain]
file = "sample.h5"
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.294
[solver]
steps = $steps
EOT
}
pressure='[loading]
pressure = [[0.0, 0.0], [1.0e-4, 1.0e9]]'
# Variants: name, extra solver keys, extra tables.
declare -a names=(
  "beams only, series every 10 steps"
  "+ pressure surface and volume"
  "+ local damping"
  "+ virial stress (Eq. 17) at each series row"
  "+ virial stress at every step (series every step)"
  "+ frames of 8 fields every 20 steps"
)
write_scene() {
  local k=$1 f=$tmp/s$k.toml
  base > "$f"
  [ "$k" -ge 2 ] && echo 'damping = "local_non_viscous"' >> "$f"
  [ "$k" -ge 1 ] && echo "$pressure" >> "$f"
  [ "$k" -ge 3 ] && printf '[virial]\nvolume = "shape_corrected"\n' >> "$f"
  echo "[output]" >> "$f"
  if [ "$k" -eq 4 ]; then echo "series_every = 1" >> "$f"; else echo "series_every = 10" >> "$f"; fi
  if [ "$k" -ge 5 ]; then
    echo 'frame_every = 20' >> "$f"
    echo 'fields = ["position", "orientation", "velocity", "angular_velocity", "force", "torque", "stress", "pressure"]' >> "$f"
  else
    echo "frames = 1" >> "$f"
  fi
}
echo "$n elements, $steps steps, best of $repeat, $(nproc) threads"
echo
echo "| stages | ms per step | steps per s | file MiB |"
echo "|---|---|---|---|"
for k in 0 1 2 3 4 5; do
  write_scene "$k"
  best=""
  for _ in $(seq "$repeat"); do
    ./target/release/dem run "$tmp/s$k.toml" -o "$tmp/r$k.h5" > "$tmp/out"
    sps=$(sed -n 's/^speed *\([0-9.]*\) steps\/s.*/\1/p' "$tmp/out")
    if [ -z "$best" ] || awk "BEGIN{exit !($sps > $best)}"; then best=$sps; fi
  done
  size=$(du -m "$tmp/r$k.h5" | cut -f1)
  awk -v name="${names[$k]}" -v s="$best" -v mb="$size" \
    'BEGIN{printf "| %s | %.2f | %.1f | %s |\n", name, 1000/s, s, mb}'
done
