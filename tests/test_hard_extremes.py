"""Hard cases: ultrathin shells, bad discretisations, open shells at the extremes.

Stable means: the run converges to the right answer (checked against an exact
or independent reference), or stops with a reason naming the cause; it never
returns a wrong number quietly and never writes NaN. Every run directory is
scanned for non-finite numbers.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from conftest import REPO, assert_finite_outputs, command
from workbench.references import breathing

HARD = REPO / "runs" / "hard"

pytestmark = pytest.mark.hard


def run(tmp_path: Path, scene: str, sets: tuple[str, ...] = (), status: int = 0) -> tuple[dict, str]:
    """Run runs/hard/<scene> (no plots or fields) into tmp_path; (summary, run.log), the exit status asserted."""
    out = tmp_path / scene.replace(".toml", "")
    args = ["run", str(HARD / scene), "--out", str(out), "--quiet",
            "--set", "output.plots=false", "--set", "output.fields=false"]
    for item in sets:
        args += ["--set", item]
    result = command(args)
    assert result.returncode == status, result.stderr
    assert_finite_outputs(out)
    return json.loads((out / "summary.json").read_text()), (out / "run.log").read_text()


@pytest.mark.parametrize("ratio, pressure", [(1.002, 2e4), (1.004, 4e4)])
def test_ultrathin_inflation_on_the_automatic_layered_mesh(tmp_path, ratio, pressure):
    """A 2 nm and a 4 nm shell on 1 um at 41 % of their limit pressure match the 1D solution.

    The acceptance bound is 1 %; measured 2.8e-5 on both shells and faces on the automatic mesh (one
    extruded layer at h = 0.15 R_I, 3 780 dofs), so 3e-4 is asserted. The dof
    bound pins the cost: gmsh's unstructured default (h = 4 thicknesses) would
    need about a million dofs at 1.002.
    """
    summary, _ = run(tmp_path, "ultrathin_inflation.toml", (f"geometry.outer_radius={ratio * 1e-6}",
                                                          f"load.inner_pressure={pressure}"))
    assert summary["converged"] is True
    assert summary["results"]["pressure_ratio"] < 0.5 * summary["results"]["limit_pressure_ratio_1d"]
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        assert summary["error"]["radial_1d"][key] < 3e-4, summary["error"]
    assert summary["results"]["inner_spread"] < 1e-3 * summary["results"]["inner_radial_displacement"]
    assert summary["mesh"]["elements_through_thickness"] == pytest.approx(1.0)
    assert summary["mesh"]["cells_on_one_face"] == 0
    assert summary["dofs"] < 5000
    assert summary["reference_check"]["passed"] is True


@pytest.mark.parametrize("ratio", [1.002, 1.004])
def test_ultrathin_breathing_frequency(tmp_path, ratio):
    """The breathing mode of the ultrathin shells is the exact root of det M to 1.5e-4 (acceptance 1 %; measured
    1.24e-5 and 1.26e-5)."""
    summary, _ = run(tmp_path, "ultrathin_modes.toml", (f"geometry.outer_radius={ratio * 1e-6}",))
    exact = breathing.breathing_frequency(ratio, 0.48)
    assert summary["results"]["breathing_frequency"] == pytest.approx(exact, rel=1.5e-4)
    assert summary["error"]["linear"]["breathing_frequency"] < 1.5e-4, summary["error"]
    assert summary["reference_check"]["passed"] is True


def test_unstructured_ultrathin_mesh_is_flagged_not_trusted(tmp_path):
    """gmsh's unstructured mesh of the 1.002 shell at h = 0.08 R_I (40 thicknesses, sliver cells) converges to an
    answer 71 % off: the summary's reference check must fail and run.log must warn (no wrong number quietly)."""
    summary, log = run(tmp_path, "ultrathin_inflation.toml", ("geometry.thickness_layers=0", "geometry.mesh_size=0.08e-6"))
    assert summary["converged"] is True
    check = summary["reference_check"]
    assert check["passed"] is False and check["error"] > 0.1
    assert "warning: discretisation check failed" in log


def test_p1_one_element_converges_but_is_flagged(tmp_path):
    """P1, one element through the nu = 0.48 shell: Newton converges to an answer about 1 % off the 1D solution
    (measured 9.8e-3, asserted between 3e-3 and 3e-2: P1's locking error, not a solver's; P2 on the same mesh:
    7e-6). The summary marks it (reference_check failed) and run.log warns."""
    summary, log = run(tmp_path, "p1_one_element.toml")
    assert summary["converged"] is True
    error = summary["error"]["radial_1d"]["inner_radial_displacement"]
    assert 3e-3 < error < 3e-2
    check = summary["reference_check"]
    assert check["passed"] is False and check["error"] == pytest.approx(error)
    assert "warning: discretisation check failed" in log and "solver.element_degree = 2" in log


def test_very_coarse_mesh_still_resolves_the_inflation(tmp_path):
    """h = 0.5 R_I (25 thicknesses): P2 on curved cells is still within 1e-3 of the 1D solution (measured 2.2e-4)."""
    summary, log = run(tmp_path, "coarse_mesh.toml")
    assert summary["converged"] is True
    assert summary["error"]["radial_1d"]["inner_radial_displacement"] < 1e-3
    assert summary["reference_check"]["passed"] is True
    assert "warning" not in log


def test_excessive_load_step_stops_naming_the_cause(tmp_path):
    """The whole load of a thick shell in one step without cutback inverts an element: exit 1, converged false,
    no results, and a reason naming the load factor tried, det F <= 0 and what to try."""
    summary, log = run(tmp_path, "excessive_step.toml", status=1)
    assert summary["converged"] is False and "results" not in summary
    failure = summary["failure"]
    assert "the step to load factor 1 " in failure and "det F" in failure and "<= 0" in failure
    assert "study.load_steps" in failure and "study.max_cutbacks" in failure
    assert "error: stopped at load factor 0" in log


def test_excessive_load_step_with_cutbacks_reaches_the_right_answer(tmp_path):
    """The same step with cutbacks allowed is cut back (to 0.25 first) until Newton converges, and reaches the 1D
    solution: measured 2.9e-3 (inner) and 3.5e-3 (outer) at 7 089 dofs, so 1e-2 is asserted. That is the mesh's
    error at 83 % of the limit pressure of a thick shell (inner stretch 1.56), not the solver's; the reference check
    reports it against its 1e-3 default."""
    summary, _ = run(tmp_path, "excessive_step.toml", ("study.max_cutbacks=6",))
    assert summary["converged"] is True
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        assert summary["error"]["radial_1d"][key] < 1e-2
    check = summary["reference_check"]
    assert (check["quantity"], check["tolerance"], check["passed"]) == ("outer_radial_displacement", 1e-3, False)
    assert check["error"] == summary["error"]["radial_1d"]["outer_radial_displacement"]
    with open(tmp_path / "excessive_step" / "history.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    # the cut-back rule's path (halve on failure, grow the increment 1.5x after a success, never past 1): the whole
    # step and its half fail, 0.25 holds, 0.625 holds, the step to 1 fails and its half (0.90625) holds, then 1
    assert [float(row["pressure_ratio"]) for row in rows] == [0.25, 0.625, 0.90625, 1.0]
    assert [int(row["cutbacks"]) for row in rows] == [2, 0, 1, 0]


@pytest.mark.parametrize("scene, rim_angle", [("open_nearly_closed.toml", 0.95 * math.pi),
                                              ("open_hemisphere.toml", math.pi / 2)])
def test_open_shell_extremes_match_the_full_shell(tmp_path, scene, rim_angle):
    """The self-equilibrated open shell with a small hole (0.95 pi) and as a hemisphere is the full-shell inflation.

    Same reference and acceptance (0.5 %) as tests/test_open_angle.py; measured 3.0e-4 and 3.8e-4, so 1e-3 is
    asserted; no sliver cell at the small rim (the mesher refuses one)."""
    summary, _ = run(tmp_path, scene)
    assert summary["converged"] is True
    assert summary["results"]["rim_angle"] == pytest.approx(rim_angle)
    assert abs(summary["results"]["rim_angle_change"]) < 1e-3  # the rim keeps its place: the cap's traction is exact
    assert summary["error"]["full_shell"]["max_radial_displacement"] < 1e-3
    assert summary["mesh"]["cells_on_one_face"] == 0
    assert summary["reference_check"]["passed"] is True
