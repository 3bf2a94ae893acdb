#!/usr/bin/env bash
# Two `dem` binaries on one scene, in ABBA order (A, B, B, A per repetition), which
# cancels the slow drift of this machine's speed and the bias of a run that follows
# another (docs/performance.md). Prints each binary's mean steps per second.
#   bench/ab_compare.sh DEM_A DEM_B SCENE.toml [THREADS] [REPETITIONS]
# e.g. build a commit into another worktree, then
#   bench/ab_compare.sh /tmp/old/target/release/dem target/release/dem scene.toml 1 2
set -euo pipefail
a=$1; b=$2; scene=$3; threads=${4:-1}; reps=${5:-2}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for _ in $(seq "$reps"); do
  for bin in "$a" "$b" "$b" "$a"; do
    speed=$("$bin" --threads "$threads" run "$scene" -o "$out/r.h5" | awk '/^speed/ {print $2}')
    echo "$bin $speed"
  done
done | awk '{s[$1] += $2; n[$1]++; v[$1] = v[$1] " " $2}
  END {for (k in s) printf "%s: mean %.1f steps/s [%s ]\n", k, s[k] / n[k], v[k]}'
