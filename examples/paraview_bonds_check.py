"""Opens the beam grid of a run's XDMF sidecar with each of ParaView's three XDMF
readers and checks the bond field on its line cells.

    pvpython examples/paraview_bonds_check.py ./bar.xdmf BONDS FIELD VALUE TOLERANCE

For the bar of data/scenes/tension_bar.toml run with
`fields = ["position", "bond_axial_force"]` and `--xdmf`: 4 beams, each carrying
the 1 N end force (`... 4 bond_axial_force 1.0 1e-6`). Each reader must give a
grid of BONDS line cells whose FIELD is VALUE within TOLERANCE on every cell, at
the last time step, beside the elements' grid.
"""
import sys

from paraview import servermanager, simple


def leaves(d, out):
    if d.IsA("vtkMultiBlockDataSet"):
        for k in range(d.GetNumberOfBlocks()):
            if d.GetBlock(k) is not None:
                leaves(d.GetBlock(k), out)
    elif d.IsA("vtkMultiPieceDataSet"):
        for k in range(d.GetNumberOfPieces()):
            if d.GetPiece(k) is not None:
                leaves(d.GetPiece(k), out)
    else:
        out.append(d)


def main(path, bonds, field, value, tolerance):
    for name in ("XDMFReader", "Xdmf3ReaderS", "Xdmf3ReaderT"):
        if name == "XDMFReader":
            reader = simple.XDMFReader(FileNames=[path])
        else:
            reader = getattr(simple, name)(FileName=[path])
        reader.UpdatePipelineInformation()
        reader.UpdatePipeline(reader.TimestepValues[-1])
        grids = []
        leaves(servermanager.Fetch(reader), grids)
        lines = [g for g in grids if g.GetCellData().GetArray(field) is not None]
        if len(lines) != 1 or len(grids) != 2:
            sys.exit(f"{name}: {len(grids)} grids, {len(lines)} with {field}: expected the elements' and the beams'")
        g = lines[0]
        a = g.GetCellData().GetArray(field)
        got = [a.GetValue(k) for k in range(a.GetNumberOfTuples())]
        if g.GetNumberOfCells() != bonds or len(got) != bonds or g.GetCell(0).GetNumberOfPoints() != 2:
            sys.exit(f"{name}: {g.GetNumberOfCells()} cells, {len(got)} values: expected {bonds} line cells")
        bad = [x for x in got if abs(x - value) > tolerance]
        if bad:
            sys.exit(f"{name}: {field} = {bad} on some cells: expected {value} within {tolerance}")
        print(f"{name}: {bonds} beams, {field} = {value} within {tolerance} on each")


if __name__ == "__main__":
    p, n, f, v, t = sys.argv[1:6]
    main(p, int(n), f, float(v), float(t))
