"""Opens the H5MD trajectory `dem export --format h5md` wrote with two H5MD
readers from PyPI and checks it against the run file it came from.

    dem export run.h5 --format h5md                      # run.h5md, positions in m
    dem export run.h5 --format h5md --position-unit nm -o run_nm.h5md
    python3 examples/h5md_check.py run.h5 run.h5md [--mdanalysis run_nm.h5md]

- pyh5md (the H5MD reference implementation's reader): every frame field is the
  run file's, bit for bit, as a [T, N, ...] array in one slice; every series
  column is an observable with the run's steps and times.
- MDAnalysis (its H5MDReader, which knows no metre: hence the nm file): the
  positions and velocities of every frame, in its own units (Angstrom, Angstrom/ps)
  and single precision, within float32 rounding of the run file's.
"""

import argparse
import sys

import h5py
import numpy as np
import pyh5md


def check_pyh5md(run, traj):
    with h5py.File(run, "r") as r, pyh5md.File(traj, "r") as f:
        frames = sorted(r["frames"])
        fields = r.attrs["fields"].split(",")
        group = f.particles_group("elements")
        steps = [int(r[f"frames/{g}"].attrs["step"]) for g in frames]
        times = [float(r[f"frames/{g}"].attrs["time"]) for g in frames]
        for name in fields:
            # Bond fields are observables of the beams, not particle data.
            e = pyh5md.element(f["observables/bonds"] if name.startswith("bond_") else group, name)
            assert e.element_type == "TimeElement", (name, e.element_type)
            value = e.value[:]
            expected = np.stack([r[f"frames/{g}/{name}"][:] for g in frames])
            assert value.shape == expected.shape, (name, value.shape, expected.shape)
            assert np.array_equal(value.view(np.uint64), expected.view(np.uint64)), name
            assert list(e.step[:]) == steps and list(e.time[:]) == times, name
        assert np.array_equal(group["radius"][:], r["elements/radius"][:])
        for column in r["series"]:
            if column in ("step", "time"):
                continue
            o = pyh5md.element(f["observables"], column)
            assert np.array_equal(
                o.value[:].view(np.uint64), r[f"series/{column}"][:].view(np.uint64)
            ), column
            assert np.array_equal(o.step[:], r["series/step"][:]), column
        print(
            f"pyh5md: {len(fields)} fields x {len(frames)} frames x "
            f"{value.shape[1]} rows bitwise the run file's, "
            f"{len(f['observables'])} observables"
        )


def check_mdanalysis(run, traj):
    import MDAnalysis as mda

    with h5py.File(run, "r") as r:
        frames = sorted(r["frames"])
        n = r["elements/radius"].shape[0]
        u = mda.Universe.empty(n, trajectory=True)
        u.load_new(traj, format="H5MD")
        assert u.trajectory.n_frames == len(frames), u.trajectory.n_frames
        for ts, g in zip(u.trajectory, frames):
            x = r[f"frames/{g}/position"][:] * 1e10  # m -> Angstrom
            err = np.abs(ts.positions - x).max() / np.abs(x).max()
            assert err < 2e-7, (g, err)  # float32: half an ulp is 6e-8 of the value
            t = float(r[f"frames/{g}"].attrs["time"]) * 1e12  # s -> ps
            assert abs(ts.time - t) <= 1e-12 * max(abs(t), 1.0), (g, ts.time, t)
            if "velocity" in r[f"frames/{g}"]:
                v = r[f"frames/{g}/velocity"][:] * 1e-2  # m/s -> Angstrom/ps
                scale = max(np.abs(v).max(), 1e-300)
                assert np.abs(ts.velocities - v).max() / scale < 2e-7, g
        print(f"MDAnalysis {mda.__version__}: {len(frames)} frames of {n} elements read, positions within float32 rounding")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("h5md")
    p.add_argument("--mdanalysis", metavar="NM_H5MD")
    a = p.parse_args()
    check_pyh5md(a.run, a.h5md)
    if a.mdanalysis:
        check_mdanalysis(a.run, a.mdanalysis)


if __name__ == "__main__":
    sys.exit(main())
