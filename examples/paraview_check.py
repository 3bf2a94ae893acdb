"""Opens a run's XDMF sidecar with each of ParaView's three XDMF readers
(pvpython, headless) and checks that ParaView sees each frame field as written:
the element count, the virial stress as the full symmetric tensor with each entry
in its place (the file's own values, when EXPECTED is given), -trace/3 equal to
the frame's `pressure` field (written separately), and every field alike in the
three readers. Exits non-zero on any mismatch.

    python3 examples/paraview_expected.py RUN.h5 EXPECTED.npz   # h5py, outside ParaView
    pvpython examples/paraview_check.py ./RUN.xdmf [EXPECTED.npz]

RUN.h5 needs the fields position, stress and pressure (a scene with [virial]).
Give the Xdmf3 readers a path with a directory part (`./RUN.xdmf`, not
`RUN.xdmf`): ParaView 5.11's Xdmf3 readers look for the data beside a bare name's
empty directory and abort.
"""
import sys

import numpy as np
from paraview import servermanager, simple
from vtk.util.numpy_support import vtk_to_numpy

READERS = ("XDMFReader", "Xdmf3ReaderS", "Xdmf3ReaderT")


def open_reader(name, path):
    if name == "XDMFReader":
        return simple.XDMFReader(FileNames=[path])
    return getattr(simple, name)(FileName=[path])


def frames(name, path):
    """Each frame's point arrays, as ParaView's reader `name` reads them."""
    reader = open_reader(name, path)
    reader.UpdatePipelineInformation()
    out = []
    for t in reader.TimestepValues:
        # The proxy's own update: `simple.UpdatePipeline(time=0.0)` takes a time of
        # 0 for no time at all and updates at the current one.
        reader.UpdatePipeline(t)
        data = servermanager.Fetch(reader)
        if data.IsA("vtkMultiBlockDataSet"):
            data = data.GetBlock(0)
        pd = data.GetPointData()
        # Copies: the arrays are views of the reader's buffers, reused at the next update.
        arrays = {pd.GetArrayName(k): np.array(vtk_to_numpy(pd.GetArray(k)))
                  for k in range(pd.GetNumberOfArrays())}
        out.append((t, data.GetNumberOfPoints(), arrays))
    return out


def check(name, read, expected):
    if not read:
        sys.exit(f"paraview {name}: no time steps")
    for k, (t, n, arrays) in enumerate(read):
        stress, pressure = arrays.get("stress"), arrays.get("pressure")
        if stress is None or pressure is None:
            sys.exit(f"paraview {name}: frame {k} lacks stress or pressure: {sorted(arrays)}")
        if stress.shape != (n, 9):
            sys.exit(f"paraview {name}: stress of shape {stress.shape}, expected ({n}, 9)")
        tensor = stress.reshape(n, 3, 3)
        if not np.array_equal(tensor, tensor.transpose(0, 2, 1)):
            sys.exit(f"paraview {name}: the stress tensor is not symmetric")
        if expected is not None and not np.array_equal(tensor, expected[k]):
            sys.exit(f"paraview {name}: frame {k}: the stress entries are not the file's, in place")
        trace = np.trace(tensor, axis1=1, axis2=2)
        scale = np.abs(pressure).max()
        if scale > 0 and np.abs(-trace / 3 - pressure).max() > 1e-9 * scale:
            sys.exit(f"paraview {name}: -trace(stress)/3 is not the pressure field")
    return n, read[-1][2]["pressure"]


def main():
    path = sys.argv[1]
    expected = None
    if len(sys.argv) > 2:
        z = np.load(sys.argv[2])
        expected = [z[k] for k in sorted(z.files)]
    results = {name: frames(name, path) for name in READERS}
    for name in READERS:
        n, pressure = check(name, results[name], expected)
    first = results[READERS[0]]
    for name in READERS[1:]:
        other = results[name]
        if len(other) != len(first):
            sys.exit(f"paraview {name}: {len(other)} frames, {READERS[0]} {len(first)}")
        for (t, _, a), (u, _, b) in zip(first, other):
            if t != u or sorted(a) != sorted(b) or any(not np.array_equal(a[k], b[k]) for k in a):
                sys.exit(f"paraview {name}: frame at t = {t} differs from {READERS[0]}'s")
    placed = "the file's entries in place" if expected is not None else "symmetric"
    print(f"paraview: {', '.join(READERS)} read {len(first)} frames of {n} elements alike; "
          f"stress the full tensor ({placed}), -trace/3 = pressure "
          f"(last frame: mean {pressure.mean():.4e} Pa)")


if __name__ == "__main__":
    main()
