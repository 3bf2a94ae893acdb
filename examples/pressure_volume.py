#!/usr/bin/env python3
"""Pressure against volume change of a `dem run` under hydrostatic pressure.

    python3 examples/pressure_volume.py run.h5 [--plot figure.png] [--bulk-modulus K]

Reads the run file with h5py (layout: docs/output.md, "Run files"), checks that its
series are consistent, prints the secant bulk modulus -p / (dV/V0) at the end and the
least-squares slope over the loading branch, and with --plot draws the imposed
pressure against the volume change (matplotlib), beside the line of the continuum's
bulk modulus when --bulk-modulus is given (Pa; silica: 36.4e9). Exits non-zero if
the file is not a consistent run file with a pressure load.
"""
import argparse
import sys

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--plot", metavar="PNG")
    ap.add_argument("--bulk-modulus", type=float, metavar="PA")
    a = ap.parse_args()

    with h5py.File(a.file, "r") as f:
        if f.attrs.get("format") != "dem-run":
            sys.exit(f"{a.file}: not a dem run file")
        if "pressure" not in f["series"]:
            sys.exit(f"{a.file}: the run has no pressure load (no series/pressure)")
        s = f["series"]
        step = s["step"][:]
        t = s["time"][:]
        p = s["pressure"][:]
        dv = s["volume_change"][:]
        v = s["volume"][:]
        v0 = f["surface"].attrs["volume0"]
        n = f["elements/position"].shape[0]
        frames = sorted(f["frames"])
        # A Rust driver of dem-sim writes no scene.
        scene = f.attrs.get("scene", "")

    # Consistency: one row per series step, increasing steps, the volume change is
    # what the volume says.
    lengths = {len(x) for x in (step, t, p, dv, v)}
    if len(lengths) != 1:
        sys.exit(f"{a.file}: series of different lengths {lengths}")
    if np.any(np.diff(step) <= 0):
        sys.exit(f"{a.file}: series steps do not increase")
    if not np.allclose(dv, (v - v0) / v0, rtol=0, atol=1e-12):
        sys.exit(f"{a.file}: volume_change is not (V - V0)/V0")
    if not frames:
        sys.exit(f"{a.file}: no frames")

    loading = np.r_[True, np.diff(p) > 0] & (p > 0)
    k_end = -p[-1] / dv[-1] if dv[-1] != 0 else float("nan")
    inside = f"{len(scene.splitlines())}-line scene inside" if scene else "no scene (a Rust driver)"
    print(f"{a.file}: {n} elements, {len(step)} series rows, {len(frames)} frames, {inside}")
    print(f"final: t = {t[-1]:.4e} s, p = {p[-1]:.4e} Pa, dV/V0 = {dv[-1]:.4e}, "
          f"secant bulk modulus {k_end:.4e} Pa")
    if loading.sum() >= 3:
        slope = np.polyfit(dv[loading], p[loading], 1)[0]
        print(f"loading branch: {loading.sum()} rows, fitted bulk modulus {-slope:.4e} Pa")
    if a.bulk_modulus:
        print(f"against the continuum's {a.bulk_modulus:.4e} Pa: "
              f"{(k_end / a.bulk_modulus - 1) * 100:+.1f} %")

    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.5))
        ax.plot(-dv * 100, p / 1e9, label=f"dem run ({n} elements)")
        if a.bulk_modulus:
            x = np.linspace(0, -dv.min(), 2)
            ax.plot(x * 100, a.bulk_modulus * x / 1e9, "--", label="continuum, K")
        ax.set_xlabel("volume change -(V - V0)/V0 (%)")
        ax.set_ylabel("imposed pressure (GPa)")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)
        print(f"figure: {a.plot}")


if __name__ == "__main__":
    main()
