"""Output files no other test reads back: modes.xdmf, spectrum.png, buckling.png, fields.pvd and provenance.json
must hold what they claim (the mode shapes in order and normalised, the plotted points the summary's, true
P2 cells with the displacement, the versions, commit and rank count of the run)."""

from __future__ import annotations

import datetime
import json
import platform
import re
import subprocess
import xml.etree.ElementTree as ElementTree

import h5py
import numpy as np
import pytest

from conftest import HEADLINE, REPO, assert_png, command, run_in_process

MODES = REPO / "runs" / "modes.toml"
BUCKLING = REPO / "runs" / "buckling.toml"
#: run_in_process switches fields and plots off first; these switch them back on.
OUTPUTS_ON = ["output.fields=true", "output.plots=true"]


def _capture_figures(monkeypatch) -> list[dict]:
    """Record every figure workbench.post.plots saves (its lines and scatter points), then save it as usual."""
    from workbench.post import plots

    seen = []
    save = plots._save

    def record(fig, path):
        ax = fig.axes[0]
        seen.append({"name": path.name,
                     "lines": [(line.get_label(), np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float))
                               for line in ax.get_lines()],
                     "points": [(collection.get_label(), np.asarray(collection.get_offsets(), float)) for collection in ax.collections]})
        return save(fig, path)

    monkeypatch.setattr(plots, "_save", record)
    return seen


@pytest.mark.fast
def test_mode_shapes_and_spectrum_are_the_summarys_modes(tmp_path, monkeypatch):
    """modes.xdmf is what a user steps through in ParaView: one 'time' per mode, at its index, each shape
    scaled to a unit maximum component; the shape at the breathing mode's index is radial and nearly uniform
    (a thin shell's n = 0 mode) while an n = 12 mode is not, so the series is in the summary's order.
    spectrum.png plots exactly the summary's (degree, omega) of every mode and the breathing root of det M."""
    figures = _capture_figures(monkeypatch)
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.modes=6", *OUTPUTS_ON], MODES)
    out = tmp_path / "out"
    modes = summary["results"]["modes"]
    assert {"modes.xdmf", "modes.h5", "spectrum.png"} <= set(summary["files"]) and not summary["warnings"]

    root = ElementTree.parse(out / "modes.xdmf").getroot()
    (series,) = [grid for grid in root.iter("Grid") if grid.get("CollectionType") == "Temporal"]
    times = [float(grid.find("Time").get("Value")) for grid in series]
    assert times == [float(mode["index"]) for mode in modes] == [float(i) for i in range(6)]
    with h5py.File(out / "modes.h5", "r") as h5:
        X = h5["Mesh/mesh/geometry"][()]
        shapes = [h5[grid.find("Attribute/DataItem").text.split(":", 1)[1]][()] for grid in series]
    for shape in shapes:
        assert shape.shape == X.shape
        assert np.abs(shape).max() == pytest.approx(1.0, abs=1e-12)

    def radial_and_uniform(shape):
        size = np.linalg.norm(shape, axis=1)
        radial = np.abs(np.sum(shape * X, axis=1)) / np.linalg.norm(X, axis=1) / size
        return radial.min(), size.min() / size.max()

    breathing = summary["results"]["breathing_mode_index"]
    assert modes[breathing]["degree"] == 0
    radial, uniform = radial_and_uniform(shapes[breathing])
    assert radial > 0.999 and uniform > 0.8  # measured 0.99998 and 0.90 (the n = 12 modes: 0.001-0.008)
    bending = next(i for i, mode in enumerate(modes) if mode["degree"] == 12)
    assert radial_and_uniform(shapes[bending])[1] < 0.1  # nodal lines: somewhere it nearly vanishes

    (spectrum,) = [figure for figure in figures if figure["name"] == "spectrum.png"]
    plotted = sorted(tuple(point) for label, points in spectrum["points"] if label.startswith("3D") for point in points)
    assert plotted == pytest.approx(sorted((float(mode["degree"]), mode["omega"]) for mode in modes), rel=1e-12)
    omega_exact = summary["reference"]["linear"]["breathing_frequency"]
    (root_line,) = [ys for label, _, ys in spectrum["lines"] if "breathing root" in label]
    assert root_line == pytest.approx([omega_exact, omega_exact], rel=1e-12)
    assert_png(out / "spectrum.png")


def test_buckling_plot_is_the_summarys_levels_and_pressures(tmp_path, monkeypatch):
    """buckling.png shows the lowest omega^2 of every load level against p/mu, Zoelly's p_cr and the 3D p_cr:
    the plotted points are the summary's levels, the curve changes sign between its last two points, and the
    3D line sits at the interpolated zero inside that bracket (the settings of tests/test_fast_buckling.py)."""
    figures = _capture_figures(monkeypatch)
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1e-7", "study.load_steps=5", *OUTPUTS_ON], BUCKLING)
    assert summary["converged"] is True and "buckling.png" in summary["files"]
    results = summary["results"]
    (figure,) = [figure for figure in figures if figure["name"] == "buckling.png"]
    (label, pressures, omega2), *others = figure["lines"]
    assert label.startswith("3D")
    assert pressures == pytest.approx([level["pressure_ratio"] for level in results["levels"]], rel=1e-12)
    assert omega2 == pytest.approx([level["lowest_omega_squared"] for level in results["levels"]], rel=1e-12)
    assert omega2[-2] > 0 > omega2[-1] and (omega2[:-1] > 0).all()
    vertical = {label.split(" ")[0]: xs for label, xs, _ in others if label.startswith(("Zoelly", "3D"))}
    assert vertical["Zoelly"] == pytest.approx([summary["reference"]["zoelly"]["buckling_pressure_ratio"]] * 2, rel=1e-12)
    p_cr = results["buckling_pressure_ratio"]
    assert vertical["3D"] == pytest.approx([p_cr] * 2, rel=1e-12)
    assert pressures[-2] < p_cr < pressures[-1]
    assert p_cr == pytest.approx(pressures[-2] + (pressures[-1] - pressures[-2]) * omega2[-2] / (omega2[-2] - omega2[-1]), rel=1e-12)
    assert_png(tmp_path / "out" / "buckling.png")


#: P2 displacement on straight (order-1) cells: XDMF keeps vertex values only, so the fields also go to VTK.
STRAIGHT_P2 = ["geometry.mesh_size=1.2e-7", "study.load_steps=1", "load.inner_pressure=2e4", "output.plots=false",
               "geometry.geometric_order=1", "solver.element_degree=2"]


def _run_args(out, sets) -> list[str]:
    args = ["run", str(HEADLINE), "--out", str(out), "--quiet"]
    for item in sets:
        args += ["--set", item]
    return args


def _head() -> str:
    return subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()


@pytest.fixture(scope="module")
def straight_p2(tmp_path_factory):
    """A serial run with P2 on straight cells and fields on: its directory, summary, the commits around it, its argv."""
    out = tmp_path_factory.mktemp("outputs") / "p2"
    args = _run_args(out, STRAIGHT_P2)
    before, start = _head(), datetime.datetime.now(datetime.timezone.utc)
    result = command(args)
    after, end = _head(), datetime.datetime.now(datetime.timezone.utc)
    assert result.returncode == 0, result.stderr
    return {"out": out, "summary": json.loads((out / "summary.json").read_text()), "heads": {before, after},
            "window": (start, end), "args": args}


def _vtk_arrays(piece) -> dict[str, np.ndarray]:
    return {item.get("Name"): np.array(item.text.split(), float) for item in piece.iter("DataArray")}


@pytest.mark.fast
def test_fields_pvd_holds_true_p2_cells_with_the_displacement(straight_p2):
    """P2 on straight cells is the one case whose mid-edge values only VTK keeps: fields.pvd must name a .pvtu
    whose piece has every P2 node (dofs / 3 points, more than the XDMF's vertices), 10-node Lagrange tetrahedra
    (VTK type 71) and a 3-component displacement whose radial part on the inner face is the summary's mean
    inner displacement (within one RMS spread; each node within five)."""
    out, summary = straight_p2["out"], straight_p2["summary"]
    assert "fields.pvd" in summary["files"] and not summary["warnings"]
    (dataset,) = ElementTree.parse(out / "fields.pvd").getroot().iter("DataSet")
    parallel = ElementTree.parse(out / dataset.get("file")).getroot()
    names = {item.get("Name"): item.get("NumberOfComponents") for item in parallel.iter("PDataArray")}
    assert names.get("displacement") == "3"
    (piece_file,) = [piece.get("Source") for piece in parallel.iter("Piece")]
    piece = ElementTree.parse(out / piece_file).getroot().find("UnstructuredGrid/Piece")
    points = np.array(piece.find("Points/DataArray").text.split(), float).reshape(-1, 3)
    arrays = _vtk_arrays(piece)
    u = arrays["displacement"].reshape(-1, 3)
    assert len(points) == len(u) == summary["dofs"] // 3
    with h5py.File(out / "fields.h5", "r") as h5:
        assert len(points) > 2 * len(h5["Mesh/mesh/geometry"])  # the vertices alone are far fewer
    assert set(arrays["types"]) == {71.0} and set(np.diff(np.concatenate([[0], arrays["offsets"]]))) == {10.0}
    R = np.linalg.norm(points, axis=1)
    inner = np.abs(R - 1.0) < 1e-9
    radial = np.linalg.norm(points + u, axis=1)[inner] - 1.0
    results = summary["results"]
    assert inner.sum() > 50
    assert abs(radial.mean() - results["inner_radial_displacement"]) < results["inner_spread"]
    assert np.abs(radial - results["inner_radial_displacement"]).max() < 5 * results["inner_spread"]


def _assert_provenance(provenance: dict, ranks: int, heads: set[str], window, args: list[str]) -> None:
    import dolfinx
    import gmsh
    import petsc4py
    import slepc4py
    from petsc4py import PETSc

    assert provenance["ranks"] == ranks
    assert provenance["python"] == platform.python_version() and provenance["host"] == platform.node()
    assert provenance["dolfinx"] == dolfinx.__version__
    assert provenance["petsc"] == ".".join(map(str, PETSc.Sys.getVersion())) and provenance["petsc4py"] == petsc4py.__version__
    assert provenance["slepc4py"] == slepc4py.__version__ and provenance["gmsh"] == gmsh.__version__
    match = re.fullmatch(r"([0-9a-f]{40})(-dirty)?", provenance["git_commit"])
    assert match and match.group(1) in heads  # other work may commit while the run runs
    start, end = window
    date = datetime.datetime.fromisoformat(provenance["date"])
    assert start.replace(microsecond=0) <= date <= end
    assert provenance["command"].endswith(" ".join(args))


@pytest.mark.fast
@pytest.mark.mpi
def test_provenance_states_the_runs_versions_commit_and_ranks(straight_p2, tmp_path):
    """provenance.json is how a result is traced back: the versions must be those this interpreter imports, the
    commit the checkout's HEAD, the date inside the run, the command line the one given, and the ranks those the
    run had, 1 serially and 2 under mpirun -n 2."""
    serial = json.loads((straight_p2["out"] / "provenance.json").read_text())
    _assert_provenance(serial, 1, straight_p2["heads"], straight_p2["window"], straight_p2["args"])
    out = tmp_path / "n2"
    args = _run_args(out, [*STRAIGHT_P2, "output.fields=false"])
    before, start = _head(), datetime.datetime.now(datetime.timezone.utc)
    result = command(args, ranks=2)
    after, end = _head(), datetime.datetime.now(datetime.timezone.utc)
    assert result.returncode == 0, result.stderr
    _assert_provenance(json.loads((out / "provenance.json").read_text()), 2, {before, after}, (start, end), args)
    assert json.loads((out / "summary.json").read_text())["ranks"] == 2
