"""Load stepping with cutback: reach a load factor of 1 through converged states only."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from workbench.core.failures import StudyFailure
from workbench.solvers.newton import NewtonSolver, SolveReport


class LoadSteppingError(StudyFailure):
    """The load could not be reached; the message says how far it got and what to try."""


@dataclass(frozen=True)
class Step:
    load_factor: float
    report: SolveReport
    cutbacks: int  # failed attempts before this step converged


def step_load(
    solver: NewtonSolver,
    set_load: Callable[[float], None],
    *,
    steps: int,
    max_cutbacks: int,
    on_step: Callable[[Step], None],
    describe: Callable[[float], str] = lambda lam: f"load factor {lam:.6g}",
    hint: str = "",
) -> list[Step]:
    """Ramp the load factor 0 -> 1 in ``steps`` equal increments, halving on failure.

    After a failed solve the state goes back to the last converged one and the
    increment is halved, at most ``max_cutbacks`` times in a row; after a
    success the increment grows back toward its initial size. An increment
    is never below the initial one halved ``max_cutbacks`` times: failures
    spread over successes (creeping toward a bifurcation or limit point)
    stop there instead of shrinking the steps forever. ``on_step`` is
    called only for converged states.
    """
    u = solver.u
    saved = u.vector.copy()
    initial_increment = 1.0 / steps
    smallest = initial_increment * 0.5**max_cutbacks
    increment = initial_increment
    load = 0.0
    failures = 0
    history: list[Step] = []
    while load < 1.0:
        trial = min(1.0, load + increment)
        if 1.0 - trial < 1e-12:
            trial = 1.0
        set_load(trial)
        report = solver.solve()
        if report.converged:
            load = trial
            u.vector.copy(saved)
            step = Step(load, report, failures)
            history.append(step)
            on_step(step)
            failures = 0
            increment = min(initial_increment, 1.5 * increment)
            continue
        saved.copy(u.vector)
        u.x.scatter_forward()
        failures += 1
        if failures > max_cutbacks or increment / 2 < smallest * (1 - 1e-9):
            set_load(load)
            how = (f"failed {failures} times, halving each time" if failures > max_cutbacks else
                   f"failed with the increment at its smallest, {increment:.3g} (the first halved study.max_cutbacks times)")
            raise LoadSteppingError(
                f"stopped at {describe(load)} (the last converged state): the step to {describe(trial)} "
                f"{how} ({report.reason}, {report.iterations} Newton "
                f"iterations). Try more load steps (study.load_steps) or cutbacks (study.max_cutbacks)"
                + (f"; {hint}" if hint else "")
            )
        increment /= 2
    return history
