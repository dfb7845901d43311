"""Newton iteration counts (the histories' newton_iterations): an exact Jacobian converges quadratically, so each
load or time step takes the few iterations quadratic convergence allows, and a lagged Jacobian visibly more.

The bound: from a relative residual eps after the first (linearised) iteration, quadratic convergence leaves
eps^(2^(k-1)) after k, and the solver stops at a relative residual of 1e-9 (solver.rtol). The nonlinear part
of the residual is of the order of the strain increment of the step, so eps is about that strain: 5e-3 for
p/mu = 0.001 in one step (k = 3), 1e-2 for steps of p/mu = 0.002 (k = 4), and for a time step of the
coarse collapse (the shell's 5.7 % strain undone in about 10 steps) at most 5e-3 (k = 3); one more iteration is allowed for the constant of the quadratic
rate. A Jacobian that is wrong in one term (the follower pressure's, the geometric stiffness, the time
integrator's mass shift) converges only linearly, at a rate set by that term's share: tens of iterations,
or a failed step, never these counts.
"""

from __future__ import annotations

import csv

import pytest

from conftest import REPO, run_in_process

COLLAPSE = REPO / "runs" / "collapse.toml"
#: The coarse headline inflation, each Jacobian exact (runs/inflation.toml reuses one for 10 iterations).
EXACT = ["geometry.mesh_size=1.2e-7", "solver.refactor_every=1"]


def _iterations(tmp_path, sets, scene=None) -> list[int]:
    """newton_iterations of every recorded step (the collapse's step 0, the released state, has none)."""
    summary = run_in_process(tmp_path, sets) if scene is None else run_in_process(tmp_path, sets, scene)
    assert summary["converged"] is True
    with open(tmp_path / "out" / "history.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [int(row["newton_iterations"]) for row in rows if int(row["step"]) > 0]


@pytest.mark.fast
def test_exact_newton_inflation_takes_the_iterations_quadratic_convergence_allows(tmp_path):
    """p/mu = 0.001 in one step: 2 to 4 iterations (measured 3); p/mu = 0.01 in five steps: 2 to 5 each, no
    cutback (measured 4). The same step with the Jacobian of the unloaded shell kept throughout (modified
    Newton, solver.refactor_every = 1000) converges linearly and takes at least 3 more (measured 14), so the
    column counts what the solver did."""
    small = _iterations(tmp_path / "small", [*EXACT, "study.load_steps=1", "load.inner_pressure=2e4"])
    assert len(small) == 1 and 2 <= small[0] <= 4, small
    steps = _iterations(tmp_path / "steps", [*EXACT, "study.load_steps=5", "load.inner_pressure=2e5"])
    assert len(steps) == 5 and all(2 <= n <= 5 for n in steps), steps
    frozen = _iterations(tmp_path / "frozen", [*EXACT, "study.load_steps=1", "load.inner_pressure=2e4",
                                               "solver.refactor_every=1000"])
    assert frozen[0] >= small[0] + 3, (frozen, small)


@pytest.mark.fast
def test_exact_newton_time_steps_of_the_collapse_take_two_to_four_iterations(tmp_path):
    """Every TSALPHA2 step of the coarse collapse (h = 0.15 R_I, 40 steps a period, 0.3 periods) with a new
    Jacobian each iteration (study.refactor_every = 1): the step's system is dominated by its mass shift and
    barely nonlinear, so 2 to 4 iterations (measured 3); with the mass shift or the stiffness wrong the
    iteration only contracts by that error's share and takes far more, or the step fails."""
    counts = _iterations(tmp_path, ["geometry.mesh_size=1.5e-7", "study.load_steps=2", "study.end_periods=0.3",
                                    "study.steps_per_period=40", "study.refactor_every=1"], COLLAPSE)
    assert len(counts) == 12 and all(2 <= n <= 4 for n in counts), counts
