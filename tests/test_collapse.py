"""The 3D collapse study against the linear det M root and the nonlinear 1D radial dynamics."""

from __future__ import annotations

import csv
import re

import pytest

from conftest import REPO, run_in_process, summaries_serial_and_two_ranks

COLLAPSE = REPO / "runs" / "collapse.toml"
#: Long enough for the first return to the stress-free radius (about 0.26 periods), not the period.
SHORT = ["study.end_periods=0.3"]


@pytest.mark.parametrize("nu, outer_ratio", [(0.48, 1.02), (0.3, 1.1)])
def test_small_load_collapse_time_is_the_linear_one(tmp_path, nu, outer_ratio):
    """At p = 1e-4 mu the collapse time is pi/(2 omega_1) within 0.3 % (omega_1 the root of det M, 2.154).

    Two (nu, R_O/R_I) pairs, so a wrong wave speed, a wrong beta or a wrong
    mass scaling shows. For the thick shell the first crossing also carries
    thickness modes that pi/(2 omega_1) ignores (0.15 %, see the 1D reference).
    Measured from the linear time 2.9e-4 and 1.7e-4 (asserted 3e-3), from the
    1D one 7.5e-4 and 1.4e-3 (the step's error at T/100; asserted 5e-3, the acceptance).
    """
    summary = run_in_process(tmp_path, [
        f"material.poisson_ratio={nu}", f"geometry.outer_radius={outer_ratio * 1e-6}",
        "load.inner_pressure=2000.0", "study.load_steps=1", *SHORT,
    ], COLLAPSE)
    assert summary["converged"] is True
    assert summary["error"]["linear"]["collapse_time"] < 3e-3, summary["error"]
    assert summary["error"]["radial_1d"]["collapse_time"] < 5e-3


def test_headline_collapse_matches_nonlinear_1d(tmp_path):
    """At the thesis's load (p/mu = 0.01) the 3D collapse time is the 1D nonlinear one within 0.5 %.

    Measured 7.2e-4 at the default step (T/100). The linear theory is 5.35 % short here, which the test pins
    too, since it is the point of the nonlinear model: the linear reference must be pi/(2 omega_1) with
    omega_1 the exact breathing root, and its deficit must be the 1D model's own (5.43 %) to within the
    3D-1D difference (measured 7.6e-4, asserted 1.5e-3). The time in seconds uses gamma = sqrt(rho R_I^2/mu).
    """
    import math

    from workbench.references.sphere_modes import spheroidal_frequencies

    summary = run_in_process(tmp_path, SHORT, COLLAPSE)
    results, error, reference = summary["results"], summary["error"], summary["reference"]
    assert error["radial_1d"]["collapse_time"] < 5e-3
    assert error["radial_1d"]["outer_collapse_time"] < 5e-3
    linear = math.pi / (2 * spheroidal_frequencies(0, 1.02, 0.48)[0])
    assert reference["linear"]["collapse_time"] == pytest.approx(linear, rel=1e-10)
    nonlinear_excess = reference["radial_1d"]["collapse_time"] / linear - 1
    assert nonlinear_excess > 0.04  # the 1D nonlinear model is slower than the linear one
    assert error["linear"]["collapse_time"] == pytest.approx(nonlinear_excess, abs=1.5e-3)
    time_scale = math.sqrt(1100 * 1e-6**2 / 20e6)  # runs/collapse.toml: rho, R_I, mu
    assert results["collapse_time_s"] == pytest.approx(results["collapse_time"] * time_scale, rel=1e-12)
    # the Newton statistics are the history's: its mean and largest count a step, and the Jacobians of the time
    # loop alone (the inflation's are not among them); factorisation reuse keeps those well below the iterations
    with open(tmp_path / "out" / "history.csv") as handle:
        iterations = [int(row["newton_iterations"]) for row in csv.DictReader(handle)][1:]
    assert len(iterations) == results["steps"] == 30  # 0.3 periods at 100 steps a period
    assert results["newton_iterations_per_step"] == pytest.approx(sum(iterations) / len(iterations), rel=1e-12)
    assert results["newton_iterations_max"] == max(iterations) >= 2
    assert 1 <= results["jacobians"] < sum(iterations) / 5
    assert results["jacobians"] <= summary["timings_s"]["jacobian_evaluations"] - 1


@pytest.mark.slow
def test_energy_is_conserved_with_rho_inf_one(tmp_path):
    """With rho_inf = 1 (no numerical damping) the total energy drifts by less than 1e-4 over 5 periods.

    At p = 1e-3 mu: the compressive swing (0.5 % hoop strain) stays below the
    shell's buckling strain (about 0.7 %). At the thesis's load it does not,
    non-spherical modes grow, and energy is no longer a test of the integrator. Each step is solved to the
    schema's default Newton tolerance (1e-10 |u|): without numerical damping the Newton errors of the steps
    add up, and at the headline scene's 1e-8 they make a drift of 1.4e-4 (measured) here.
    """
    summary = run_in_process(tmp_path, ["study.rho_inf=1.0", "study.end_periods=5", "geometry.mesh_size=1.2e-7",
                                        "load.inner_pressure=2e4", "study.load_steps=2",
                                        "study.newton_step_tolerance=1e-10"], COLLAPSE)
    assert summary["results"]["energy_drift"] < 1e-4
    assert summary["error"]["radial_1d"]["period"] < 2e-3


@pytest.mark.fast
def test_failed_step_stops_with_reason_and_keeps_the_history(tmp_path):
    """A time step whose Newton solve cannot converge stops the run: reason, time, advice; no results.

    Two Newton iterations a step with one Jacobian for 1000 of them: the load is small (p = 1e-4 mu in one
    step) so that the inflation converges within the two allowed, and a step whose Jacobian has grown
    stale fails (at step 26 today) to reach the schema's default step tolerance (1e-10 |u|; the headline
    scene's 1e-8 is reached in two iterations throughout). The history holds the released state and every step before the failed
    one, readable, the last at the time the message names."""
    summary = run_in_process(tmp_path, ["study.refactor_every=1000", "solver.max_iterations=2", "load.inner_pressure=2e3",
                                        "study.load_steps=1", "study.newton_step_tolerance=1e-10", *SHORT], COLLAPSE)
    assert summary["converged"] is False and "results" not in summary
    failed = re.search(r"the time step from t = (\S+) \(step (\d+)\) failed: SNES DIVERGED", summary["failure"])
    assert failed, summary["failure"]
    assert "study.time_step" in summary["failure"]
    with open(tmp_path / "out" / "history.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(row["step"]) for row in rows] == list(range(int(failed[2])))
    assert float(rows[-1]["time"]) == pytest.approx(float(failed[1]), rel=1e-5)


@pytest.mark.mpi
def test_two_ranks_give_the_serial_collapse_time(tmp_path):
    """mpirun -n 2 gives the serial collapse time: round-off (every result within 1e-12, measured), asserted 1e-10."""
    summaries = summaries_serial_and_two_ranks(tmp_path, COLLAPSE, [
        "output.fields=false", "study.end_periods=0.3", "geometry.mesh_size=1.2e-7"])
    assert summaries[2]["results"]["collapse_time"] == pytest.approx(summaries[1]["results"]["collapse_time"], rel=1e-10)


@pytest.mark.slow
def test_adaptive_step_reaches_the_same_collapse_time(tmp_path):
    """study.time_adapt = "basic" (PETSc TSAdapt) adapts the step and meets the same 0.5 % bound as the fixed step.

    Thick shell at small load (measured: 158 adaptive steps from 1.9e-3 to 5.5e-3, error 1.7e-3, against 30
    fixed steps of 2.4e-2, 1.4e-3): the adaptive step follows the thickness modes, which is why a fixed step
    is the default. The adaptive and the fixed-step collapse times agree to 3.4e-4 (asserted 4e-3, inside the
    time tolerance 1e-2); the step sizes must vary (measured max/min 2.9) and sum to the run's end time.
    """
    import numpy as np

    case = ["geometry.outer_radius=1.1e-6", "material.poisson_ratio=0.3", "load.inner_pressure=2e3",
            "geometry.mesh_size=1.5e-7", "study.load_steps=1", *SHORT]
    summary = run_in_process(tmp_path / "adaptive", ["study.time_adapt=basic", "study.time_tolerance=1e-2", *case],
                             COLLAPSE)
    fixed = run_in_process(tmp_path / "fixed", case, COLLAPSE)
    assert summary["error"]["radial_1d"]["collapse_time"] < 5e-3
    adaptive_time, fixed_time = summary["results"]["collapse_time"], fixed["results"]["collapse_time"]
    assert abs(adaptive_time / fixed_time - 1) < 4e-3, (adaptive_time, fixed_time)

    def times(directory):
        rows = (directory / "out" / "history.csv").read_text().splitlines()[1:]
        return np.array([float(row.split(",")[1]) for row in rows])

    steps, fixed_steps = np.diff(times(tmp_path / "adaptive")), np.diff(times(tmp_path / "fixed"))
    assert len(steps) == summary["results"]["steps"]
    assert np.ptp(fixed_steps) < 1e-9 * fixed_steps[0]  # the fixed step is fixed
    assert steps.min() > 0 and steps.max() / steps.min() > 1.5, (steps.min(), steps.max())  # the adaptive one varies
    assert steps.sum() == pytest.approx(fixed_steps.sum(), rel=1e-6)  # both reach the end time
