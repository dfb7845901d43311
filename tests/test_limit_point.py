"""The limit point of inflation: volume control past p_max, and pressure control refusing it.

The reference is the 1D finite-strain equilibrium under displacement control
(references/radial.py, scipy solve_bvp), independent of DOLFINx.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from conftest import HEADLINE, REPO, assert_finite_outputs, command, run_in_process
from workbench.references import radial

LIMIT_POINT = REPO / "runs" / "limit_point.toml"
SHELL = (1.02, 0.48)  # R_O/R_I and nu of runs/inflation.toml and runs/limit_point.toml


def history_rows(directory) -> list[dict]:
    return [{key: float(value) for key, value in row.items()}
            for row in csv.DictReader((directory / "history.csv").read_text().splitlines())]


@pytest.mark.hard
def test_volume_control_traces_the_limit_point_of_the_thesis_shell(tmp_path):
    """runs/limit_point.toml as shipped: inflated to inner stretch 2 under volume control, through p_max.

    Measured at the default mesh (h = 0.08 R_I, 12 330 dofs): p_max/mu within
    3.7e-6 of 1D, the stretch there within 5.7e-7, every traced pressure within
    3.8e-6 p_max of 1D (the mesh's error, as for the headline inflation's
    6.6e-6). 5e-5 is asserted: 13x the measurement, and far below any modelling
    error (a wrong sign or factor in the border moves p_max by percents).
    The 1D curve is recomputed here from the history's stretches, not read
    from the summary. Also: the prescribed volume is met, the curve rises then
    falls (the limit was passed), and nothing written is NaN or Inf.
    """
    out = tmp_path / "out"
    result = command(["run", str(LIMIT_POINT), "--out", str(out), "--quiet"])
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] is True
    p_max, stretch = radial.limit_pressure(*SHELL)
    results = summary["results"]
    assert results["limit_pressure_ratio"] == pytest.approx(p_max, rel=5e-5)
    assert results["limit_inner_stretch"] == pytest.approx(stretch, rel=1e-4)
    assert summary["error"]["radial_1d"]["limit_pressure_ratio"] < 5e-5

    rows = history_rows(out)
    trace = [row for row in rows if not row["refinement"]]
    stretches = np.array([row["inner_stretch"] for row in trace])
    pressures = np.array([row["pressure_ratio"] for row in trace])
    np.testing.assert_allclose(stretches, np.linspace(1.05, 2.0, 20), rtol=1e-12)
    np.testing.assert_allclose([row["cavity_volume_ratio"] for row in trace], stretches ** 3, rtol=1e-9)
    reference = radial.inflation_pressures(stretches, *SHELL)
    assert np.max(np.abs(pressures - reference)) < 5e-5 * p_max
    top = int(np.argmax(pressures))
    assert 0 < top < len(pressures) - 1
    assert np.all(np.diff(pressures[: top + 1]) > 0) and np.all(np.diff(pressures[top:]) < 0)
    assert pressures[-1] < 0.85 * p_max  # well down the falling branch: pressure control could not get here
    assert results["max_inner_spread"] < 1e-4  # the traced states are spherical
    assert (out / "pressure_volume.png").is_file()
    assert assert_finite_outputs(out) >= 3


@pytest.mark.hard
@pytest.mark.mpi
def test_volume_control_on_two_ranks_gives_the_serial_limit_point(tmp_path):
    """The bordered system's pressure row lives on the last rank: mpirun -n 2 gives the serial trace to 1e-9.

    Coarse (h = 0.12 R_I, 10 steps): measured agreement 1e-12; p_max within 1.6e-5 of 1D (asserted 1e-4)."""
    sets = ["geometry.mesh_size=1.2e-7", "study.load_steps=10", "output.plots=false"]
    summaries = {}
    for ranks in (1, 2):
        out = tmp_path / f"n{ranks}"
        args = ["run", str(LIMIT_POINT), "--out", str(out), "--quiet"]
        for item in sets:
            args += ["--set", item]
        result = command(args, ranks=ranks)
        assert result.returncode == 0, result.stderr
        summaries[ranks] = json.loads((out / "summary.json").read_text())
        assert_finite_outputs(out)
    for key in ("limit_pressure_ratio", "limit_inner_stretch", "final_pressure_ratio"):
        assert summaries[2]["results"][key] == pytest.approx(summaries[1]["results"][key], rel=1e-9), key
    assert summaries[1]["error"]["radial_1d"]["limit_pressure_ratio"] < 1e-4


@pytest.mark.fast
def test_pressure_above_the_limit_says_how_to_go_past_it():
    """Pressure control above p_max is refused before meshing (exit 2) naming the limit, its value and the remedy."""
    p_max, stretch = radial.limit_pressure(*SHELL)
    result = command(["check", str(HEADLINE), "--set", f"load.inner_pressure={1.05 * p_max * 20e6}"])
    assert result.returncode == 2
    message = result.stderr
    assert "limit pressure" in message and f"{p_max:.4g}" in message and f"{stretch:.3f}" in message
    assert 'study.control = "volume"' in message and "study.target_stretch" in message


@pytest.mark.fast
def test_newton_failure_near_the_limit_says_the_limit_was_reached(tmp_path):
    """A pressure-controlled ramp that fails at 99.9 % of p_max stops (converged false) saying so, with the remedy.

    One step from the undeformed shell to 0.999 p_max with no cutback cannot converge (the stretch jumps to ~1.37
    where the tangent is nearly singular)."""
    p_max, _ = radial.limit_pressure(*SHELL)
    summary = run_in_process(tmp_path, [f"load.inner_pressure={0.999 * p_max * 20e6}", "study.load_steps=1",
                                        "study.max_cutbacks=0", "geometry.mesh_size=1.5e-7"])
    assert summary["converged"] is False and "results" not in summary
    failure = summary["failure"]
    assert "99.9% of the limit pressure" in failure and "limit was probably reached" in failure
    assert 'study.control = "volume"' in failure
    assert_finite_outputs(tmp_path / "out")


@pytest.mark.fast
@pytest.mark.parametrize("sets, field", [
    (["load.inner_pressure=1e5"], "load.inner_pressure"),
    (["solver.linear_solver=gmres-gamg"], "solver.linear_solver"),
])
def test_volume_control_refuses_what_it_cannot_honour(sets, field):
    """Under volume control the pressure is an unknown (a given one is refused) and the bordered matrix needs LU."""
    args = ["check", str(LIMIT_POINT)]
    for item in sets:
        args += ["--set", item]
    result = command(args)
    assert result.returncode == 2 and field in result.stderr


@pytest.mark.fast
def test_target_stretch_belongs_to_volume_control():
    """study.target_stretch is required by volume control and refused under pressure control (one-line errors)."""
    result = command(["check", str(LIMIT_POINT), "--set", "study.control=pressure", "--set", "load.inner_pressure=1e5"])
    assert result.returncode == 2 and "study.target_stretch" in result.stderr
    result = command(["check", str(HEADLINE), "--set", "study.control=volume"])
    assert result.returncode == 2 and "study.target_stretch" in result.stderr


@pytest.mark.hard
def test_volume_control_finds_the_limit_point_of_a_thick_shell(tmp_path):
    """R_O/R_I = 1.1, nu = 0.3 (limit p_max/mu = 0.1011 at stretch 1.544, 1D): the same scene with another shell.

    Measured at 24 steps: p_max within 1.4e-5 of 1D, its stretch 6.8e-7; 12 steps here, 1e-4 asserted."""
    summary = run_in_process(tmp_path, ["geometry.outer_radius=1.1e-6", "material.poisson_ratio=0.3",
                                        "study.target_stretch=2.2", "study.load_steps=12"], LIMIT_POINT)
    assert summary["converged"] is True
    p_max, stretch = radial.limit_pressure(1.1, 0.3)
    assert summary["results"]["limit_pressure_ratio"] == pytest.approx(p_max, rel=1e-4)
    assert summary["results"]["limit_inner_stretch"] == pytest.approx(stretch, rel=1e-4)
    assert summary["error"]["radial_1d"]["pressure_curve"] < 1e-4
    assert_finite_outputs(tmp_path / "out")
