#!/usr/bin/env python3
"""Read a domain file written by `dem pack` with h5py, check its layout, summarise it.

    python3 examples/domain_summary.py domain.h5 [--plot figure.png]

The layout is described in docs/output.md. With --plot (needs matplotlib) it draws the
coordination histogram and, for a sphere, the radial volume-fraction profile.
Exits non-zero if the file is not a consistent domain file.
"""
import argparse
import sys

import h5py
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--plot", metavar="PNG")
    a = ap.parse_args()

    with h5py.File(a.file, "r") as f:
        if f.attrs.get("format") != "dem-domain":
            sys.exit(f"{a.file}: not a dem domain file")
        x = f["elements/position"][:]
        r = f["elements/radius"][:]
        boundary = f["elements/boundary"][:].astype(bool)
        coord = f["elements/coordination"][:]
        pairs = f["bonds/pairs"][:]
        rest = f["bonds/rest_length"][:]
        shape = f["domain"].attrs["shape"]
        volume = f["domain"].attrs["volume"]
        r_mean = f["packing"].attrs["r_mean"]
        checks = dict(zip(f["checks/name"].asstr()[:], f["checks/passed"][:].astype(bool)))
        profile = f["checks/radial_profile"][:] if "radial_profile" in f["checks"] else None

    n, nb = len(r), len(pairs)
    # The file's own invariants, recomputed independently of the Rust code.
    assert x.shape == (n, 3) and rest.shape == (nb,)
    assert np.all(pairs[:, 0] < pairs[:, 1]), "pairs are stored with i < j"
    assert len(np.unique(pairs, axis=0)) == nb, "no duplicate bonds"
    np.testing.assert_allclose(rest, np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1), rtol=1e-14)
    counted = np.bincount(pairs.ravel(), minlength=n)
    assert np.array_equal(counted, coord), "stored coordination matches the bonds"
    vf = (4.0 / 3.0 * np.pi * r**3).sum() / volume

    print(f"{a.file}: {shape}, {n} elements ({boundary.sum()} boundary), {nb} bonds")
    print(f"volume fraction {vf:.4f}, mean coordination {2 * nb / n:.3f}, r_mean {r_mean:.4e} m")
    print(f"checks: {sum(checks.values())} of {len(checks)} passed"
          + ("" if all(checks.values()) else f"; failed: {[k for k, v in checks.items() if not v]}"))

    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2 if profile is not None else 1, figsize=(10, 4), squeeze=False)
        ax = axes[0][0]
        ax.bar(np.arange(len(np.bincount(coord))), np.bincount(coord))
        ax.set_xlabel("bonds per element")
        ax.set_ylabel("elements")
        ax.set_title(f"coordination (mean {2 * nb / n:.2f})")
        if profile is not None:
            ax = axes[0][1]
            mid = 0.5 * (profile[:, 0] + profile[:, 1]) / r_mean
            ax.step(mid, profile[:, 2], where="mid")
            ax.axhline(vf, ls="--", c="gray", label=f"global {vf:.3f}")
            ax.set_xlabel("distance from centre (mean radii)")
            ax.set_ylabel("volume fraction")
            ax.legend()
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)
        print(f"figure: {a.plot}")


if __name__ == "__main__":
    main()
