#!/usr/bin/env python3
"""Plot the shipped shape correction study: c of Eq. 17 against the element count.

    python3 examples/shape_correction_plot.py [data/calibration/shape_correction.toml] --plot c.png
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
        t = tomllib.load(f)["shape_correction"]
    table = np.array(t["table"])
    runs = np.array(t["runs"])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.semilogx(runs[:, 0], runs[:, 2], "o", mfc="none", label="one seed")
    ax.semilogx(table[:, 0], table[:, 1], "-", label="mean (shipped table)")
    ax.set_xlabel("elements")
    ax.set_ylabel("shape correction c (Eq. 17)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(a.plot, dpi=110)
    for n, c in table:
        print(f"{int(n):>6} elements: c = {c:.4f}")


if __name__ == "__main__":
    main()
