"""The inflation study under volume control: the pressure-volume curve through the limit point.

``study.control = "volume"``: the cavity's inner stretch s = (V/V_0)^(1/3)
is stepped from 1 to ``study.target_stretch`` in ``study.load_steps`` equal
steps (cut back on failure), the inner pressure solved with the shell
(workbench.solvers.volume_control). The limit point, the largest pressure of the trace, is
then refined by successive parabolic interpolation of p(s): a parabola
through the best three states, a solve at its vertex, until the vertex moves
less than ``_STRETCH_TOL``. Reference: the 1D equilibrium at the same
stretches and the 1D limit point (references/radial.py), computed by scipy.
"""

from __future__ import annotations

import numpy as np

from workbench.post import plots
from workbench.solvers.continuation import Step, step_load
from workbench.core.failures import StudyFailure
from workbench.core.outputs import RunOutput
from workbench.fem.measures import Measures
from workbench.references import radial
from workbench.core.scene import Scene
from workbench.studies.base import study_summary

#: The refinement stops when the parabola's vertex moves less than this in stretch (p then to ~1e-12 relative).
_STRETCH_TOL = 1e-6
_MAX_REFINEMENTS = 8


class LimitPointError(StudyFailure):
    """A refinement solve near the limit point did not converge."""


def parabola_vertex(s: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """(s, p) at the vertex of the parabola through three points (s_i, p_i)."""
    a, b, c = np.polyfit(s, p, 2)
    if not a < 0.0:
        raise ValueError(f"the three points {list(zip(s, p))} do not bound a maximum")
    vertex = -b / (2 * a)
    return float(vertex), float(np.polyval([a, b, c], vertex))


def run(scene: Scene, out: RunOutput, problem) -> dict:
    """Trace p(s) to the target stretch, refine the limit point; the study's part of summary.json."""
    from workbench.studies.inflation import log_step

    comm, log = out.comm, out.log
    solver = problem.solver
    mu, nu, ratio = scene.material.shear_modulus, scene.material.poisson_ratio, scene.outer_ratio
    target = scene.study.target_stretch
    measures = Measures(problem.disc)
    history = out.history()
    states: dict[float, object] = {}
    pressure_1d = radial.StretchControl(ratio, nu).pressure

    def set_stretch(factor: float) -> None:
        solver.target_volume = solver.reference_volume * (1.0 + factor * (target - 1.0)) ** 3

    def record(stretch: float, step: Step | None, refinement: bool) -> None:
        m = measures.evaluate()
        p = solver.pressure_ratio
        states[stretch] = solver.state()
        history.append({
            "step": len(history.rows) + 1,
            "inner_stretch": stretch,
            "pressure_ratio": p,
            "pressure_pa": p * mu,
            "pressure_ratio_1d": pressure_1d(stretch),
            **m.as_dict(),
            "refinement": int(refinement),
            "newton_iterations": step.report.iterations,
            "cutbacks": step.cutbacks,
        })

    def on_step(step: Step) -> None:
        stretch = 1.0 + step.load_factor * (target - 1.0)
        log_step(log, step)
        log(f"    inner stretch {stretch:.5f}: p/mu = {solver.pressure_ratio:.8g}")
        record(stretch, step, refinement=False)

    log(f"volume control: inner stretch 1 -> {target:g} in {scene.study.load_steps} steps, the pressure an unknown")
    step_load(solver, set_stretch, steps=scene.study.load_steps, max_cutbacks=scene.study.max_cutbacks,
              on_step=on_step,
              describe=lambda lam: f"inner stretch {1.0 + lam * (target - 1.0):.6g} (volume control)")

    p_max_1d, stretch_1d = radial.limit_pressure(ratio, nu)
    limit = refine_limit(solver, states, history, lambda s, step: record(s, step, refinement=True), log)
    trace = [row for row in history.rows if not row["refinement"]]
    results = {
        "control": "volume",
        "target_stretch": target,
        "final_pressure_ratio": trace[-1]["pressure_ratio"],
        "final_cavity_volume_ratio": trace[-1]["cavity_volume_ratio"],
        "limit_pressure_ratio": limit[1] if limit else None,
        "limit_inner_stretch": limit[0] if limit else None,
        "limit_pressure_pa": limit[1] * mu if limit else None,
        "max_inner_spread": float(history.column("inner_spread").max()),
    }
    curve_error = float(max(abs(r["pressure_ratio"] - r["pressure_ratio_1d"]) for r in trace) / p_max_1d)
    reference = {"radial_1d": {"limit_pressure_ratio": p_max_1d, "limit_inner_stretch": stretch_1d}}
    error = {"radial_1d": {
        "pressure_curve": curve_error,  # max |p - p_1D| over the traced stretches, relative to p_max (1D)
        "limit_pressure_ratio": abs(limit[1] - p_max_1d) / p_max_1d if limit else None,
        "limit_inner_stretch": abs(limit[0] - stretch_1d) / stretch_1d if limit else None,
    }}
    if limit:
        log(f"limit point: p_max/mu = {limit[1]:.8g} at inner stretch {limit[0]:.6f}; 1D {p_max_1d:.8g} at "
            f"{stretch_1d:.6f} (errors {error['radial_1d']['limit_pressure_ratio']:.2e}, "
            f"{error['radial_1d']['limit_inner_stretch']:.2e}); pressure curve within {curve_error:.2e} p_max of 1D")
    else:
        log(f"note: the pressure rose over the whole trace (to stretch {target:g}): the limit point (1D: stretch "
            f"{stretch_1d:.4f}) lies beyond it; raise study.target_stretch to pass it")
    files = []
    if scene.output.plots and comm.rank == 0:
        files += plots.pressure_volume_plot(out.directory, scene, history, limit, (stretch_1d, p_max_1d))
    return study_summary(problem, results, reference, error, files, terms=problem.terms)


def refine_limit(solver, states: dict, history, record, log) -> tuple[float, float] | None:
    """(stretch, p/mu) of the largest pressure, refined by successive parabolic interpolation; None if the
    largest traced pressure is at an end of the trace (the limit point was not passed)."""
    stretches = sorted(states)
    pressures = {row["inner_stretch"]: row["pressure_ratio"] for row in history.rows}
    top = max(range(len(stretches)), key=lambda i: pressures[stretches[i]])
    if top in (0, len(stretches) - 1):
        return None
    points = stretches[top - 1: top + 2]
    for _ in range(_MAX_REFINEMENTS):
        vertex, _ = parabola_vertex(np.array(points), np.array([pressures[s] for s in points]))
        if min(abs(vertex - s) for s in points) < _STRETCH_TOL:
            break
        nearest = min(points, key=lambda s: abs(s - vertex))
        solver.restore(states[nearest])
        solver.target_volume = solver.reference_volume * vertex ** 3
        report = solver.solve()
        if not report.converged:
            raise LimitPointError(f"the refinement solve at inner stretch {vertex:.8g} (near the limit point) failed: "
                                  f"{report.reason} after {report.iterations} Newton iterations; the traced curve is in "
                                  f"history.csv. Try more study.load_steps")
        record(vertex, Step(0.0, report, 0))
        pressures[vertex] = solver.pressure_ratio
        points = sorted(sorted(points + [vertex], key=lambda s: -pressures[s])[:3])
        log(f"  limit point refinement: stretch {vertex:.8f}, p/mu = {pressures[vertex]:.10g} "
            f"({report.iterations} Newton iterations)")
    best = max(points, key=lambda s: pressures[s])
    return best, pressures[best]
