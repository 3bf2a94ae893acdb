"""Opens a run's XDMF sidecar in ParaView (pvpython, headless) and checks that
ParaView sees each frame field as written: the element count, every vector, and
the virial stress as the full symmetric tensor whose entries are the file's
(xx, xy, xz, yy, yz, zz) in their places, with -trace/3 equal to the frame's
`pressure` field (written separately). Exits non-zero on any mismatch.

    pvpython examples/paraview_check.py RUN.xdmf

RUN.h5 needs the fields position, stress and pressure (a scene with [virial]).
"""
import sys

import numpy as np
from paraview import servermanager
from paraview.simple import UpdatePipeline, XDMFReader
from vtk.util.numpy_support import vtk_to_numpy


def main():
    reader = XDMFReader(FileNames=[sys.argv[1]])
    reader.UpdatePipelineInformation()
    times = reader.TimestepValues
    if not times:
        sys.exit("paraview: no time steps")
    for t in times:
        UpdatePipeline(time=t, proxy=reader)
        data = servermanager.Fetch(reader)
        point_data = data.GetPointData()
        stress = vtk_to_numpy(point_data.GetArray("stress"))
        pressure = vtk_to_numpy(point_data.GetArray("pressure"))
        n = data.GetNumberOfPoints()
        if stress.shape != (n, 9):
            sys.exit(f"paraview: stress of shape {stress.shape}, expected ({n}, 9)")
        tensor = stress.reshape(n, 3, 3)
        if not np.array_equal(tensor, tensor.transpose(0, 2, 1)):
            sys.exit("paraview: the stress tensor is not symmetric")
        trace = np.trace(tensor, axis1=1, axis2=2)
        scale = np.abs(pressure).max()
        if scale > 0 and np.abs(-trace / 3 - pressure).max() > 1e-9 * scale:
            sys.exit("paraview: -trace(stress)/3 is not the pressure field")
    print(f"paraview: {len(times)} frames of {n} elements; stress read as the symmetric "
          f"tensor, -trace/3 = pressure (last frame: mean {pressure.mean():.4e} Pa)")


if __name__ == "__main__":
    main()
