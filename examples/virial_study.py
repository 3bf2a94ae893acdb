#!/usr/bin/env python3
"""The paper's virial study: numerical pressures against volume change, per volume.

    python3 examples/virial_study.py RUN.h5 [RUN.h5 ...] [--plot figure.png]

Each RUN.h5 is a `dem run` with a pressure load and a [virial] table (the scenes
data/scenes/virial_*.toml; bench/virial_study.sh runs them all). Prints, per run, the
specimen and boundary numerical pressures against the imposed pressure at the peak
load (the last row at the largest imposed pressure: the end of a ramp-and-hold, the
top of a load cycle) and their linearity over the ramp; with --plot draws the three pressures against the
volume change, one panel per effective volume.
"""
import argparse
import sys

import h5py
import numpy as np


def load(path):
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != "dem-run" or "virial_volume" not in f.attrs:
            sys.exit(f"{path}: not a dem run with a virial stage")
        s = f["series"]
        return {
            "path": path,
            "volume": f.attrs["virial_volume"],
            "c": float(f.attrs["shape_correction"]),
            "n": f["elements/radius"].shape[0],
            "p": s["pressure"][:],
            "dv": s["volume_change"][:],
            "specimen": s["specimen_pressure"][:],
            "boundary": s["boundary_pressure"][:],
            "t": s["time"][:],
        }


def linearity(x, y):
    """R^2 of the least-squares line y = a x + b."""
    a, b = np.polyfit(x, y, 1)
    r = y - (a * x + b)
    return 1 - (r @ r) / ((y - y.mean()) @ (y - y.mean()))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--plot", metavar="PNG")
    a = ap.parse_args()
    runs = [load(p) for p in a.files]
    print("| volume | elements | specimen / imposed | boundary / imposed | boundary / specimen | R^2 specimen vs dV (ramp) |")
    print("|---|---|---|---|---|---|")
    for r in runs:
        ramp = (r["p"] > 0) & (np.r_[True, np.diff(r["p"]) > 0])
        k = len(r["p"]) - 1 - int(np.argmax(r["p"][::-1]))  # last row at the peak
        if r["p"][k] <= 0:
            sys.exit(f"{r['path']}: the imposed pressure never rises above zero")
        name = r["volume"] + (f" (c = {r['c']:.4f})" if r["volume"] == "shape_corrected" else "")
        print(f"| {name} | {r['n']} | {r['specimen'][k] / r['p'][k]:.4f} | "
              f"{r['boundary'][k] / r['p'][k]:.4f} | {r['boundary'][k] / r['specimen'][k]:.4f} | "
              f"{linearity(r['dv'][ramp], r['specimen'][ramp]):.5f} |")
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 4), sharey=True)
        axes = np.atleast_1d(axes)
        for ax, r in zip(axes, runs):
            x = -r["dv"] * 100
            ax.plot(x, r["p"] / 1e9, "k-", label="imposed")
            ax.plot(x, r["specimen"] / 1e9, label="specimen (numerical)")
            ax.plot(x, r["boundary"] / 1e9, label="boundary (numerical)")
            ax.set_title(r["volume"])
            ax.set_xlabel("-(V - V0)/V0 (%)")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("pressure (GPa)")
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=110)
        print(f"figure: {a.plot}")


if __name__ == "__main__":
    main()
