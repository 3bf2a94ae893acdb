#!/usr/bin/env python3
"""E_M and nu_M of a uniaxial tension run (data/scenes/uniaxial_tension.toml).

    dem run data/scenes/uniaxial_tension.toml
    python3 examples/uniaxial_moduli.py uniaxial_tension.h5

Reads the last series row of the run file: the reactions on the two end sets
(probes `top` and `bottom`, N), the strain fitted to the middle half (probe
`gauge`), and the prism's section from the scene the file keeps
(`[domain.packing] lengths`). E_M = (mean end reaction / section) / gauge_zz,
nu_M = -(gauge_xx + gauge_yy) / (2 gauge_zz). Exits non-zero if the run did not
stop at static equilibrium or its end reactions do not balance.
"""
import argparse
import sys
import tomllib

import h5py


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    a = ap.parse_args()
    with h5py.File(a.file, "r") as f:
        if f.attrs.get("format") != "dem-run":
            sys.exit(f"{a.file}: not a dem run file")
        s = f["series"]
        needed = ["top_z", "bottom_z", "gauge_xx", "gauge_yy", "gauge_zz", "gauge_misfit"]
        missing = [c for c in needed if c not in s]
        if missing:
            sys.exit(f"{a.file}: no series {', '.join(missing)}: the probes `top`, `bottom` (reaction) and `gauge` (strain) are needed")
        last = {c: float(s[c][-1]) for c in needed}
        unbalanced = float(s["unbalanced_force"][-1]) if "unbalanced_force" in s else float("nan")
        lengths = tomllib.loads(f.attrs["scene"])["domain"]["packing"]["lengths"]
    section = lengths[0] * lengths[1]
    top, bottom = last["top_z"], -last["bottom_z"]
    if abs(top - bottom) > 1e-3 * abs(top):
        sys.exit(f"{a.file}: the end reactions do not balance: {top:.6e} N and {bottom:.6e} N")
    stress = 0.5 * (top + bottom) / section
    e = stress / last["gauge_zz"]
    nu = -(last["gauge_xx"] + last["gauge_yy"]) / (2 * last["gauge_zz"])
    print(f"{a.file}: section {section * 1e6:.4g} mm^2, end reactions {top:.6e} N and {bottom:.6e} N")
    print(f"axial stress {stress:.6e} Pa, gauge strain zz {last['gauge_zz']:.6e} (fit misfit {last['gauge_misfit']:.3f})")
    print(f"E_M  = {e:.6e} Pa")
    print(f"nu_M = {nu:.5f}")
    if not unbalanced <= 1e-5:
        sys.exit(f"{a.file}: the run did not reach static equilibrium (unbalanced force {unbalanced:.3e})")


if __name__ == "__main__":
    main()
