#!/usr/bin/env bash
# dem against LAMMPS's BPM package on the same exported sample (docs/performance.md).
#   bench/lammps_compare.sh [ELEMENTS] [STEPS]      default: 20000 1000
# Installs the `lammps` Python wheel (and h5py, numpy) if missing, and libmpich12 with
# apt-get when run as root. The wheel loads libmpi.so.12; Debian's
# libmpich12 provides it as libmpich.so.12, so a symlink in a private directory on
# LD_LIBRARY_PATH serves (apt-get install libmpich12 when the library is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-20000}
steps=${2:-1000}
cargo build --release -q -p dem-cli
python3 -c "import lammps, h5py, numpy" 2>/dev/null ||
  python3 -m pip install --quiet --disable-pip-version-check lammps h5py numpy
lib=$(ls /usr/lib/*/libmpich.so.12 2>/dev/null | head -1 || true)
if [ -z "$lib" ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  apt-get install -y -q libmpich12 >/dev/null 2>&1 ||
    { apt-get update -q >/dev/null && apt-get install -y -q libmpich12 >/dev/null; }
  lib=$(ls /usr/lib/*/libmpich.so.12 2>/dev/null | head -1 || true)
fi
if [ -z "$lib" ]; then
  echo "libmpich.so.12 not found: apt-get install libmpich12" >&2
  exit 2
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/mpi"
ln -s "$lib" "$tmp/mpi/libmpi.so.12"
./target/release/dem pack -q -n "$n" -o "$tmp/sample.h5"
./target/release/dem export -q "$tmp/sample.h5" -o "$tmp/sample.data"
LD_LIBRARY_PATH="$tmp/mpi${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" \
  python3 bench/lammps_compare.py "$tmp/sample.h5" "$tmp/sample.data" "$steps"
