#!/usr/bin/env python3
"""Pressure against volume change of a `dem run` under hydrostatic pressure.

    python3 examples/pressure_volume.py run.h5 [--plot figure.png] [--bulk-modulus K]

Reads the run file with h5py (layout: docs/output.md, "Run files"), checks that its
series are consistent, prints the secant bulk modulus -p / (dV/V0) at the peak
pressure, the least-squares slope over the first half of the loading branch (the
elastic part, below any densification onset) and, for a run that unloaded, the
permanent volume change; with --plot it draws the imposed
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

    peak = len(p) - 1 - int(np.argmax(p[::-1]))  # the last row at the peak (after a hold)
    k_peak = -p[peak] / dv[peak] if dv[peak] != 0 else float("nan")
    # The loading branch up to half the peak: elastic for an elastic run, and below
    # the onset for a densifying one (silica: 8 GPa of a 14-25 GPa cycle).
    loading = np.r_[True, np.diff(p) > 0] & (p > 0) & (p <= 0.5 * p[peak])
    loading[peak + 1:] = False
    inside = f"{len(scene.splitlines())}-line scene inside" if scene else "no scene (a Rust driver)"
    print(f"{a.file}: {n} elements, {len(step)} series rows, {len(frames)} frames, {inside}")
    print(f"peak: t = {t[peak]:.4e} s, p = {p[peak]:.4e} Pa, dV/V0 = {dv[peak]:.4e}, "
          f"secant bulk modulus {k_peak:.4e} Pa")
    if loading.sum() >= 3:
        slope = np.polyfit(dv[loading], p[loading], 1)[0]
        print(f"loading to half the peak: {loading.sum()} rows, fitted bulk modulus {-slope:.4e} Pa")
    if peak < len(p) - 1 and p[-1] < 0.01 * p[peak]:
        print(f"unloaded: t = {t[-1]:.4e} s, p = {p[-1]:.4e} Pa, "
              f"permanent volume change dV/V0 = {dv[-1]:.4e}")
    if a.bulk_modulus:
        print(f"secant at the peak against the continuum's {a.bulk_modulus:.4e} Pa: "
              f"{(k_peak / a.bulk_modulus - 1) * 100:+.1f} %")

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
