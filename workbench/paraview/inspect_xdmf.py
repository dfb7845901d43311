"""What ParaView reads from an XDMF file, as JSON on stdout (run by pvbatch; no display needed)::

    pvbatch workbench/paraview/inspect_xdmf.py results/collapse/fields.xdmf

Read by the reader show_shell.py uses (Xdmf3ReaderS), with every function's point array merged onto one grid:
``point_arrays`` and ``cell_arrays`` ({name: components}), ``blocks`` (the reader's grids, one per function),
``time_steps`` and ``times`` (nondimensional; a mode file's 'times' are the mode indices), ``cell_types``
(VTK type ids: 24 is the 10-node quadratic tetrahedron, the curved order-2 geometry), ``points`` and ``cells``
of the grid, its ``bounds`` (x0, x1, y0, y1, z0, z1 in units of R_I, undeformed) and ``point_array_ranges``
at the first time. It checks that ParaView reads the files the workbench writes.
"""

from __future__ import annotations

import json
import sys

from paraview import servermanager
from show_shell import READER, open_series, point_arrays, written_times


def leaf_count(data) -> int:
    """The number of grids in ``data`` (one for a grid that is no composite)."""
    if not data.IsA("vtkCompositeDataSet"):
        return 1
    leaves, count = data.NewIterator(), 0
    leaves.InitTraversal()
    while not leaves.IsDoneWithTraversal():
        count += 1
        leaves.GoToNextItem()
    return count


def inspect(path: str) -> dict:
    """The description above of the XDMF file at ``path``."""
    reader, merged = open_series(path)
    times = written_times(reader)
    merged.UpdatePipeline(times[0] if times else 0.0)
    grid = servermanager.Fetch(merged)
    blocks = leaf_count(servermanager.Fetch(reader))
    cell_data = grid.GetCellData()
    return {
        "file": path,
        "reader": READER,
        "blocks": blocks,
        "point_arrays": point_arrays(merged),
        "cell_arrays": {cell_data.GetArrayName(i): cell_data.GetArray(i).GetNumberOfComponents()
                        for i in range(cell_data.GetNumberOfArrays())},
        "time_steps": len(times),
        "times": times,
        "cell_types": sorted({grid.GetCellType(i) for i in range(grid.GetNumberOfCells())}),
        "points": grid.GetNumberOfPoints(),
        "cells": grid.GetNumberOfCells(),
        "bounds": list(grid.GetBounds()),
        "point_array_ranges": {name: list(merged.PointData[name].GetRange(-1)) for name in merged.PointData.keys()},
    }


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: pvbatch inspect_xdmf.py FILE.xdmf")
    print(json.dumps(inspect(sys.argv[1]), indent=2))
