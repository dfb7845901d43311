"""ParaView as a client of the workbench's output: its own XDMF reader reads what a run wrote, and the collapse
and modes studies draw pictures of the shell with pvbatch (workbench/paraview, workbench/post/renders.py)."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import h5py
import pytest

from conftest import REPO, assert_png, command, run_in_process, run_process
from workbench.post import renders

PVBATCH = shutil.which("pvbatch")
needs_paraview = pytest.mark.skipif(PVBATCH is None, reason="ParaView's pvbatch is not installed")
INSPECT = REPO / "workbench" / "paraview" / "inspect_xdmf.py"
#: VTK's 10-node quadratic tetrahedron: the order-2 (curved) cells.
QUADRATIC_TETRA = 24
FIELD_ARRAYS = {"displacement_over_RI": 3, "J": 1, "cauchy_radial_over_mu": 1, "cauchy_hoop_over_mu": 1}


def paraview_reads(path: Path) -> dict:
    """inspect_xdmf.py's JSON of ``path``: what ParaView's reader makes of the file."""
    result = run_process([PVBATCH, str(INSPECT), str(path)], timeout=120)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def assert_p2_mesh(info: dict, summary: dict, h5: Path) -> None:
    """ParaView's grid is the run's order-2 mesh: quadratic tetrahedra only, one point per P2 node (the mesh
    report's node count, a third of the vector P2 displacement's dofs, the HDF5 geometry's rows), every cell."""
    with h5py.File(h5, "r") as file:
        nodes, cells = file["Mesh/mesh/geometry"].shape[0], file["Mesh/mesh/topology"].shape[0]
    assert info["cell_types"] == [QUADRATIC_TETRA]
    assert info["points"] == summary["mesh"]["nodes"] == summary["dofs"] // 3 == nodes
    assert info["cells"] == summary["mesh"]["cells"] == cells


def history_rows(directory: Path) -> list[dict]:
    with open(directory / "history.csv", newline="") as handle:
        return list(csv.DictReader(handle))


@needs_paraview
@pytest.mark.fast
def test_paraview_reads_a_collapse_series_and_the_run_draws_it(tmp_path):
    """runs/collapse.toml, coarse (h = 0.15 R_I, 30 steps, fields every 5): ParaView's Xdmf3ReaderS finds the four
    fields, the 7 snapshot times the run wrote (steps 0, 5, ..., 30 of history.csv, and the XML's own list), the
    curved P2 mesh, and the values: at release the displacement's magnitude spans the outer to the inner face's mean
    radial displacement (3.4 % apart; nodal values measured within 1.5e-3 of the means, asserted 5e-3). The run drew
    the released and most compressed shell as two different PNGs and listed them among its files; the state at a
    non-spherical flag is drawn as a third."""
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.end_periods=0.3", "output.snapshot_every=5",
                                        "output.fields=true"], REPO / "runs" / "collapse.toml")
    out = tmp_path / "out"
    info = paraview_reads(out / "fields.xdmf")
    assert info["point_arrays"] == FIELD_ARRAYS
    rows = history_rows(out)
    written = [float(row["time"]) for row in rows if int(row["step"]) % 5 == 0]
    assert summary["results"]["steps"] == 30 and info["time_steps"] == len(written) == 7
    assert info["times"] == pytest.approx(written, rel=1e-9, abs=1e-12)
    assert info["times"] == pytest.approx(renders.written_times(out / "fields.xdmf"), rel=1e-12, abs=1e-15)
    assert_p2_mesh(info, summary, out / "fields.h5")
    assert info["bounds"] == pytest.approx([0, 1.02] * 3, abs=1e-6)  # the undeformed octant, in R_I
    low, high = info["point_array_ranges"]["displacement_over_RI"]
    assert low == pytest.approx(float(rows[0]["outer_radial_displacement"]), rel=5e-3)
    assert high == pytest.approx(float(rows[0]["inner_radial_displacement"]), rel=5e-3)
    pictures = ["shell_release.png", "shell_compressed.png"]  # the coarse run trips no non-spherical flag
    assert summary["results"]["non_spherical"]["flagged"] is False
    for name in pictures:
        assert_png(out / name)
        assert name in summary["files"]
    assert (out / pictures[0]).read_bytes() != (out / pictures[1]).read_bytes()
    assert summary["warnings"] == []
    assert "pictures of the shell (ParaView)" in (out / "run.log").read_text()
    flagged = renders.collapse_frames(0.49, {"flagged": True, "flag_time": 0.3})  # as a run whose flag tripped
    assert [frame.time for frame in flagged] == [0.0, 0.49, 0.3]
    assert renders.render(out, "fields.xdmf", flagged[2:], lambda note: None) == ["shell_non_spherical.png"]
    assert_png(out / "shell_non_spherical.png")


@needs_paraview
@pytest.mark.fast
def test_paraview_reads_the_mode_shapes_and_the_run_draws_the_lowest(tmp_path):
    """runs/modes.toml, coarse (h = 0.15 R_I, 6 modes): ParaView reads one vector array, one 'time' per mode equal
    to the modes' indices in summary.json, on the curved P2 mesh; each shape is normalised to a largest component
    of 1, so the first's magnitude peaks between 1 and sqrt(3). The run drew the 4 lowest modes."""
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.modes=6", "output.fields=true"],
                             REPO / "runs" / "modes.toml")
    out = tmp_path / "out"
    info = paraview_reads(out / "modes.xdmf")
    assert info["point_arrays"] == {"mode_shape": 3}
    modes = summary["results"]["modes"]
    assert info["time_steps"] == len(modes) == 6
    assert info["times"] == [float(mode["index"]) for mode in modes] == renders.written_times(out / "modes.xdmf")
    assert_p2_mesh(info, summary, out / "modes.h5")
    peak = info["point_array_ranges"]["mode_shape"][1]
    assert 1 - 1e-6 <= peak <= math.sqrt(3) + 1e-6
    for index in range(renders.MODES_DRAWN):
        assert_png(out / f"mode_{index}.png")
        assert f"mode_{index}.png" in summary["files"]
    assert summary["warnings"] == []


@needs_paraview
@pytest.mark.fast
def test_paraview_reads_the_open_shell_and_the_run_draws_its_meridian(tmp_path):
    """runs/open_angle_equilibrated.toml, coarse (h = 0.1 R_I, 3 load steps): the final state's fields at 'time' 0,
    with the open shell's own stress components and rim rotation, on the curved P2 mesh of the quarter whose south
    cap is cut at Theta = 2 pi/3: z from R_O cos(2 pi/3) = -0.51 R_I to R_O. The run drew the deformed meridian."""
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1e-7", "study.load_steps=3", "output.fields=true"],
                             REPO / "runs" / "open_angle_equilibrated.toml")
    out = tmp_path / "out"
    info = paraview_reads(out / "fields.xdmf")
    expected = {**FIELD_ARRAYS, "theta_minus_Theta": 1,
                **{f"cauchy_{part}_over_mu": 1 for part in ("rr", "thth", "phph", "rth")}}
    assert info["point_arrays"] == expected
    assert info["times"] == [0.0] == renders.written_times(out / "fields.xdmf")
    assert_p2_mesh(info, summary, out / "fields.h5")
    assert info["bounds"][4] == pytest.approx(1.02 * math.cos(2 * math.pi / 3), abs=1e-6)
    assert info["bounds"][5] == pytest.approx(1.02, abs=1e-6)
    assert_png(out / "shell_meridian.png")
    assert "shell_meridian.png" in summary["files"] and summary["warnings"] == []


@pytest.mark.fast
def test_without_paraview_a_run_notes_it_and_draws_nothing(tmp_path, monkeypatch):
    """Where pvbatch is absent the renders are skipped with one note in the run log, not an error."""
    monkeypatch.setattr(renders.shutil, "which", lambda name: None)
    notes = []
    assert renders.render(tmp_path, "fields.xdmf", [renders.Frame(0.0, "shell.png", "released")], notes.append) == []
    assert len(notes) == 1 and notes[0].startswith("note: no pictures of the shell") and "pvbatch" in notes[0]
    assert list(tmp_path.iterdir()) == []


@needs_paraview
@pytest.mark.fast
def test_a_failed_render_raises_and_leaves_no_picture(tmp_path):
    """pvbatch failing on an unreadable file is an error the deferred-output runner turns into a warning (the
    results stand); no PNG, whole or partial, is left behind."""
    (tmp_path / "fields.xdmf").write_text("<Xdmf><Domain></Domain></Xdmf>\n")
    with pytest.raises(RuntimeError, match="pvbatch failed"):
        renders.render(tmp_path, "fields.xdmf", [renders.Frame(0.0, "shell.png", "released")], lambda note: None)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["fields.xdmf"]


@needs_paraview
@pytest.mark.fast
def test_a_render_past_its_time_is_stopped_with_its_x_server(tmp_path, monkeypatch):
    """A pvbatch that hangs is killed at the timeout with its whole session (xvfb-run and its X server too), and
    the run is told so: a hung ParaView must not hold a finished run, nor leave processes behind."""
    script = tmp_path / "hangs.py"
    script.write_text("import time\ntime.sleep(120)\n")
    monkeypatch.setattr(renders, "SHOW_SHELL", script)
    monkeypatch.setattr(renders, "TIMEOUT_S", 3.0)
    (tmp_path / "fields.xdmf").write_text("<Xdmf/>\n")
    with pytest.raises(RuntimeError, match="longer than 3 s"):
        renders.render(tmp_path, "fields.xdmf", [renders.Frame(0.0, "shell.png", "released")], lambda note: None)
    left = run_process(["pgrep", "-f", str(script)], timeout=10)
    assert left.stdout == ""


@needs_paraview
@pytest.mark.fast
def test_the_collapse_animation_has_a_frame_for_every_snapshot(tmp_path):
    """With output.animation, the coarse collapse (30 steps, fields every 10) joins its 4 snapshots into
    collapse.gif: a GIF of 4 frames of one size, listed among the run's files, and no frame file is left behind."""
    imageio = renders._imageio()
    if imageio is None:
        pytest.skip("imageio is not installed")
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.end_periods=0.3", "output.snapshot_every=10",
                                        "output.fields=true", "output.animation=true"], REPO / "runs" / "collapse.toml")
    out = tmp_path / "out"
    assert len(renders.written_times(out / "fields.xdmf")) == 4
    assert (out / "collapse.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    frames = imageio.mimread(out / "collapse.gif")
    assert len(frames) == 4 and len({frame.shape for frame in frames}) == 1
    assert "collapse.gif" in summary["files"]
    assert not [path.name for path in out.iterdir() if path.name.startswith(".") and path.suffix in (".png", ".gif")]


@needs_paraview
@pytest.mark.fast
def test_the_front_picture_is_drawn_from_a_collapse_run(tmp_path):
    """make pictures draws the README's picture from a collapse run: the coarse collapse (30 steps, fields every 10)
    gives a PNG of the three panels (wider than tall), and a run that is not a collapse is refused by name."""
    from workbench.post.front_picture import front_picture

    run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.end_periods=0.3", "output.snapshot_every=10",
                              "output.fields=true", "output.renders=false"], REPO / "runs" / "collapse.toml")
    png = front_picture(tmp_path / "out", tmp_path / "front.png")
    assert_png(png)
    import matplotlib.pyplot as plt

    height, width = plt.imread(png).shape[:2]
    assert width > 2 * height
    summary = tmp_path / "out" / "summary.json"
    summary.write_text(summary.read_text().replace('"study": "collapse"', '"study": "modes"'))
    with pytest.raises(ValueError, match="not a converged collapse run"):
        front_picture(tmp_path / "out", tmp_path / "again.png")


@needs_paraview
@pytest.mark.fast
@pytest.mark.mpi
def test_a_run_under_mpirun_draws_its_pictures(tmp_path):
    """Under mpirun -n 2 the modes run (coarse) draws its four mode pictures from rank 0: pvbatch is an MPI program
    too, and started with the job's Open MPI variables it aborted in MPI_Init, so renders.py leaves them out."""
    out = tmp_path / "out"
    result = command(["run", str(REPO / "runs" / "modes.toml"), "--out", str(out), "--set", "geometry.mesh_size=1.5e-7"],
                     ranks=2, timeout=300)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ranks"] == 2 and not summary["warnings"]
    for index in range(renders.MODES_DRAWN):
        assert f"mode_{index}.png" in summary["files"]
        assert_png(out / f"mode_{index}.png")
