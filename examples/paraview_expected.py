"""Writes each frame's stress of a run file, as h5py reads it ([N, 3, 3]), into
an .npz for `examples/paraview_check.py`, which runs inside ParaView's Python
(pvpython has no h5py) and compares what ParaView reads with it.

    python3 examples/paraview_expected.py RUN.h5 EXPECTED.npz
"""
import sys

import h5py
import numpy as np


def main():
    run, out = sys.argv[1], sys.argv[2]
    with h5py.File(run, "r") as f:
        # Frame groups are named by their zero-padded step: sorted is time order.
        frames = {g: f[f"frames/{g}/stress"][()] for g in sorted(f["frames"])}
    for g, s in frames.items():
        if s.ndim != 3 or s.shape[1:] != (3, 3):
            sys.exit(f"{run}: /frames/{g}/stress has shape {s.shape}, expected (N, 3, 3)")
    np.savez(out, **frames)
    print(f"{out}: the stress of {len(frames)} frames")


if __name__ == "__main__":
    main()
