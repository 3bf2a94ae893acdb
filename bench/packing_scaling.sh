#!/usr/bin/env bash
# Packing time and peak memory against the element count, one process per size
# (peak resident memory is per process). Prints a markdown table.
#   bench/packing_scaling.sh [N ...]     default: 20000 100000 1000000
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p dem-cli
sizes=("$@")
[ ${#sizes[@]} -eq 0 ] && sizes=(20000 100000 1000000)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| elements | pack (s) | total with bonds and checks (s) | iterations | peak memory (MiB) | bytes per element |"
echo "|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
  /usr/bin/time -v ./target/release/dem pack -n "$n" -o "$tmp/d.h5" >"$tmp/out" 2>"$tmp/err"
  pack_s=$(sed -n 's/.* in \([0-9.]*\) s (\([0-9]*\) iterations.*total \([0-9.]*\) s.*/\1 \2 \3/p' "$tmp/out")
  read -r ps it ts <<<"$pack_s"
  kb=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$tmp/err")
  echo "| $n | $ps | $ts | $it | $((kb / 1024)) | $((kb * 1024 / n)) |"
done
