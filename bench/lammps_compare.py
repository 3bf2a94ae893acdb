#!/usr/bin/env python3
"""The same bonded sample in LAMMPS (BPM package) and in dem, one process each,
same step count, one thread: bond updates per second and their ratio.

    python3 bench/lammps_compare.py DOMAIN.h5 DATA.data STEPS [--dem target/release/dem]

DOMAIN.h5 is a `dem pack` output, DATA.data its `dem export`. LAMMPS runs bond_style
bpm/rotational (no breaking, no smoothing, no damping) with fix nve/bpm/sphere and a
zero pair style (our runs have no contacts either), stiffnesses of the mean beam
(k_r = E S / l, k_s = 12 E I / l^3, k_t = G I_o / l, k_b = E I / l); dem runs the
same sample with its beams (Eq. 1-4) and velocity Verlet. Both at the same dt. The
run to be timed follows a `run 0` (LAMMPS) and the sample setup (dem), so neither
counts its setup. Needs the `lammps` Python package (bench/lammps_compare.sh sets
up its MPI library).
"""
import argparse
import math
import os
import re
import subprocess
import tempfile
import time

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("domain")
    ap.add_argument("data")
    ap.add_argument("steps", type=int)
    ap.add_argument("--dem", default="target/release/dem")
    a = ap.parse_args()

    with h5py.File(a.domain, "r") as f:
        radii = f["elements/radius"][:]
        rest = f["bonds/rest_length"][:]
        n, nb = len(radii), len(rest)
    e_mu, r_tilde, nu, density = 129e9, 0.6, 0.3, 3235.294
    r_mu = r_tilde * radii.mean()
    l = rest.mean()
    s = math.pi * r_mu**2
    i = math.pi * r_mu**4 / 4
    g = e_mu / (2 * (1 + nu))
    # The beams' stable step, half of it: the same for both codes.
    tmp = tempfile.mkdtemp()
    scene = os.path.join(tmp, "s.toml")
    with open(scene, "w") as fh:
        fh.write(f"""[domain]
file = "{os.path.abspath(a.domain)}"
[material]
young = {e_mu}
r_tilde = {r_tilde}
poisson = {nu}
density = {density}
[solver]
steps = {a.steps}
threads = 1
[output]
frames = 1
series_every = {a.steps}
""")
    check = subprocess.run([a.dem, "check", scene, "-o", os.path.join(tmp, "r.h5")],
                           capture_output=True, text=True, check=True).stdout
    dt = float(re.search(r"dt ([0-9.e+-]+) s", check).group(1))

    import lammps

    log = os.path.join(tmp, "lammps.log")
    lmp = lammps.lammps(cmdargs=["-log", log, "-screen", "none"])
    for c in f"""units si
atom_style bpm/sphere
boundary f f f
newton on off
comm_modify vel yes cutoff {6 * radii.max()}
special_bonds lj 0.0 1.0 1.0 coul 1.0 1.0 1.0
read_data {a.data}
bond_style bpm/rotational break no smooth no
bond_coeff 1 {e_mu * s / l} {12 * e_mu * i / l**3} {g * 2 * i / l} {e_mu * i / l} 1e30 1e30 1e30 1e30 0 0 0 0
pair_style zero {2 * radii.max()} nocoeff
pair_coeff * *
neighbor {radii.mean()} bin
fix 1 all nve/bpm/sphere
timestep {dt}
thermo {a.steps}""".splitlines():
        lmp.command(c)
    lmp.command("run 0")
    t0 = time.perf_counter()
    lmp.command(f"run {a.steps}")
    lammps_s = time.perf_counter() - t0
    lmp.close()
    text = open(log).read().split("run " + str(a.steps))[-1]
    bond_s = float(re.search(r"^Bond\s*\|\s*([0-9.e+-]+)", text, re.M).group(1))

    out = subprocess.run([a.dem, "--threads", "1", "run", scene, "-o", os.path.join(tmp, "r.h5")],
                         capture_output=True, text=True, check=True).stdout
    dem_sps = float(re.search(r"^speed\s+([0-9.]+) steps/s", out, re.M).group(1))
    dem_s = a.steps / dem_sps

    lmp_rate = nb * a.steps / lammps_s
    lmp_bond_rate = nb * a.steps / bond_s
    dem_rate = nb * a.steps / dem_s
    print(f"{n} elements, {nb} bonds, {a.steps} steps of {dt:.4e} s, 1 thread each")
    print()
    print("| code | wall s | bond updates/s (whole step) | bond updates/s (bond force only) |")
    print("|---|---|---|---|")
    print(f"| LAMMPS {lammps.__version__} BPM bpm/rotational | {lammps_s:.3f} | {lmp_rate:.3e} | {lmp_bond_rate:.3e} |")
    print(f"| dem (beams, Eq. 1-4) | {dem_s:.3f} | {dem_rate:.3e} | see cargo bench -p dem-bonds |")
    print()
    print(f"ratio, whole step: {dem_rate / lmp_rate:.2f} x LAMMPS per core")


if __name__ == "__main__":
    main()
