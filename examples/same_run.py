#!/usr/bin/env python3
"""Whether two run files hold the same run, bit for bit: every dataset's values
(compared as raw bytes, so -0.0 and 0.0, or two NaNs, are told apart) and every
attribute, of every group. A run file records nothing of when, where or how fast
it was written, so two runs of one scene give the same bytes.

    python3 examples/same_run.py serial.h5 ranks.h5

Exits 0 when they are the same run, 1 with the first differences otherwise.
A run over ranks (`mpirun -np N dem run`) must give its serial run's file.
"""
import sys

import h5py
import numpy as np


def walk(f):
    out = {}

    def visit(name, obj):
        out[name] = obj

    f.visititems(visit)
    out[""] = f
    return out


def main(a_path, b_path):
    diffs, datasets = [], 0
    with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
        ea, eb = walk(a), walk(b)
        if set(ea) != set(eb):
            diffs.append(f"objects only in one: {sorted(set(ea) ^ set(eb))[:10]}")
        for name in sorted(set(ea) & set(eb)):
            oa, ob = ea[name], eb[name]
            for k in sorted(set(oa.attrs) | set(ob.attrs)):
                va, vb = oa.attrs.get(k), ob.attrs.get(k)
                same = (
                    va is not None
                    and vb is not None
                    and np.asarray(va).tobytes() == np.asarray(vb).tobytes()
                )
                if not same:
                    diffs.append(f"{name or '/'} @{k}: {va!r} != {vb!r}")
            if isinstance(oa, h5py.Dataset):
                datasets += 1
                xa, xb = oa[()], ob[()]
                if np.asarray(xa).shape != np.asarray(xb).shape:
                    diffs.append(f"{name}: shape {np.shape(xa)} != {np.shape(xb)}")
                elif np.asarray(xa).tobytes() != np.asarray(xb).tobytes():
                    n = np.count_nonzero(np.asarray(xa) != np.asarray(xb))
                    diffs.append(f"{name}: {n} values differ")
    if diffs:
        print(f"{a_path} and {b_path} differ:")
        for d in diffs[:20]:
            print("  " + d)
        return 1
    print(f"the same run: {datasets} datasets and every attribute, bit for bit")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
