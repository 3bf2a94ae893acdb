#!/usr/bin/env python3
"""Plot the shipped shape correction study: c of Eq. 17 against the boundary fraction.

    python3 examples/shape_correction_plot.py [data/calibration/shape_correction.toml] --plot c.png

One marker per run (shape by marker, both coordination scopes), the shipped lines,
and the interior elements' own c.
"""
import argparse
import tomllib

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", default="data/calibration/shape_correction.toml")
    ap.add_argument("--plot", metavar="PNG", required=True)
    a = ap.parse_args()
    with open(a.file, "rb") as f:
        tables = tomllib.load(f)["shape_correction"]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    markers = {"sphere": "o", "box": "s", "cylinder": "^"}
    colours = {"interior": "C0", "sample": "C1"}
    for scope, t in tables.items():
        runs = t["runs"]
        f = np.array([r[3] for r in runs])
        for shape, m in markers.items():
            rows = [r for r in runs if r[0] == shape]
            if not rows:
                continue
            ax.plot([r[3] for r in rows], [r[4] for r in rows], m, mfc="none",
                    color=colours[scope], label=f"{scope} scope, {shape}")
            ax.plot([r[3] for r in rows], [r[5] for r in rows], m, ms=4,
                    color=colours[scope], alpha=0.5)
        x = np.linspace(f.min(), f.max(), 2)
        for fit, style in ((t["fit"], "-"), (t["interior_fit"], ":")):
            ax.plot(x, fit["intercept"] + fit["slope"] * x, style, color=colours[scope])
        print(f"{scope}: c = {t['fit']['intercept']:.5f} + {t['fit']['slope']:.5f} f "
              f"(rms {t['fit']['rms']:.5f}); interior elements "
              f"{t['interior_fit']['intercept']:.5f} + {t['interior_fit']['slope']:.5f} f")
    ax.set_xlabel("boundary fraction f")
    ax.set_ylabel("shape correction c (Eq. 17)")
    ax.set_title("open: whole sample; filled, dotted: interior elements", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(a.plot, dpi=110)


if __name__ == "__main__":
    main()
