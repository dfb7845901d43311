"""Buckling under external pressure: the load at which the tangent stiffness loses positive definiteness.

The outer (follower) pressure is stepped up to ``load.outer_pressure``; at
each converged state the lowest eigenvalues omega^2 of K phi = omega^2 M phi
(K the tangent stiffness about that state, geometric and load stiffness
included) are computed by shift-invert near zero. The buckling pressure is
where the lowest one crosses zero, interpolated linearly in the pressure
between the last stable and the first unstable state. The thin-shell
reference is Zoelly's p_cr = 2 E (H/R)^2 / sqrt(3 (1 - nu^2)).
"""


from __future__ import annotations

import time

from workbench.core.model import resolve
from workbench.core.outputs import RunOutput
from workbench.core.results import relative_error
from workbench.core.scene import Scene
from workbench.fem import compat
from workbench.fem.modal import modal_forms
from workbench.fem.problem import build
from workbench.post import plots
from workbench.post.modeshapes import ModeClassifier
from workbench.post.recorders import StepRecorder
from workbench.references import breathing, sphere_modes
from workbench.solvers.continuation import Step
from workbench.solvers.eigen import EigenError, solve_eigenproblem
from workbench.studies.base import Study, study_summary

#: Eigenpairs computed at each load level; enough to follow the lowest through mode crossings.
LOWEST = 6


def validate(scene: Scene) -> None:
    """An outer pressure to step up to, and no inner pressure (the reference is for external pressure alone)."""
    if not scene.load.outer_pressure > 0:
        raise ValueError("load.outer_pressure: the buckling study needs an outer pressure > 0 Pa to step up to")
    if scene.load.inner_pressure:
        raise ValueError("load.inner_pressure: must be 0 for the buckling study (Zoelly's reference is for external "
                         "pressure alone)")


class Buckled(Exception):
    """The lowest omega^2 of the tangent stiffness crossed zero: stop the ramp."""


def run(scene: Scene, out: RunOutput) -> dict:
    """The buckling study; returns its part of summary.json."""
    model = resolve(scene)
    log = out.log
    ratio, nu, mu = model.geometry.outer_ratio, model.material.poisson_ratio, model.scales.stress_pa
    outer_pa = scene.load.outer_pressure
    p_zoelly = sphere_modes.zoelly_buckling_pressure(ratio, nu)
    log(f"Zoelly's thin-shell buckling pressure p_cr/mu = {p_zoelly:.6g} ({p_zoelly * mu:.4g} Pa); "
        f"stepping to {model.loads.outer_pressure / p_zoelly:.3g} times it")
    problem = build(model, out.comm, log)
    disc = problem.disc
    stiffness, mass, bcs = modal_forms(disc, problem.terms)
    M = compat.assemble_matrix(mass, bcs, diagonal=0.0)
    omega_b = breathing.breathing_frequency(ratio, nu)
    shift = (0.05 * omega_b) ** 2  # positive, so the singular K at buckling is never factorised alone
    classifier = ModeClassifier(disc, rigid_omega=1e-3 * omega_b)
    levels: list[dict] = []
    eigen_seconds = [0.0]

    def columns(step: Step) -> dict:
        """The lowest elastic mode about the loaded state (appended to ``levels``)."""
        p = step.load_factor * outer_pa / mu
        start = time.perf_counter()
        K = compat.assemble_matrix(stiffness, bcs, diagonal=1.0)
        pairs = [pair for pair in solve_eigenproblem(K, M, shift, LOWEST, symmetric=False)
                 if abs(pair.omega) >= classifier.rigid_omega]
        eigen_seconds[0] += time.perf_counter() - start
        lowest = pairs[0]
        shape = classifier.classify(lowest.vector, lowest.omega)
        levels.append({"pressure_ratio": p, "lowest_omega_squared": lowest.omega_squared,
                       "kind": shape.kind, "degree": shape.degree})
        log(f"    p/mu = {p:.6g} ({p / p_zoelly:.3f} p_Zoelly): lowest omega^2 = {lowest.omega_squared:+.5g}, "
            f"{shape.kind} n = {shape.degree}")
        return {"outer_pressure_ratio": p, "outer_pressure_pa": p * mu, "lowest_omega_squared": lowest.omega_squared,
                "lowest_mode_degree": shape.degree}

    recorder = StepRecorder(out.history(), columns, cutbacks=False)

    def on_step(step: Step) -> None:
        recorder.record(step)
        if levels[-1]["lowest_omega_squared"] < 0:
            raise Buckled

    try:
        problem.ramp(log, on_step, hint="near the buckling load the tangent stiffness becomes singular and pressure control "
                                       "loses the spherical equilibrium: more study.load_steps resolve the approach")
        buckled = False
    except Buckled:
        buckled = True
    if not buckled:
        raise EigenError(f"no buckling up to load.outer_pressure = {outer_pa:.4g} Pa "
                         f"({model.loads.outer_pressure / p_zoelly:.3g} p_Zoelly): the lowest omega^2 stayed "
                         f"positive ({levels[-1]['lowest_omega_squared']:.4g}); raise load.outer_pressure")
    before, after = levels[-2] if len(levels) > 1 else {"pressure_ratio": 0.0, "lowest_omega_squared": None}, levels[-1]
    if before["lowest_omega_squared"] is None:
        raise EigenError("the first load step is already unstable: raise study.load_steps to bracket the buckling load")
    w0, w1 = before["lowest_omega_squared"], after["lowest_omega_squared"]
    p0, p1 = before["pressure_ratio"], after["pressure_ratio"]
    p_cr = p0 + (p1 - p0) * w0 / (w0 - w1)
    results = {
        "buckling_pressure_ratio": p_cr,
        "buckling_pressure_pa": p_cr * mu,
        "bracket_pressure_ratio": [p0, p1],
        "buckling_mode_degree": after["degree"],
        "levels": levels,
    }
    reference = {"zoelly": {"buckling_pressure_ratio": p_zoelly}}
    error = {"zoelly": {"buckling_pressure_ratio": relative_error(p_cr, p_zoelly)}}
    log(f"buckling pressure p_cr/mu = {p_cr:.6g} ({p_cr * mu:.4g} Pa), bracketed by [{p0:.5g}, {p1:.5g}]; "
        f"Zoelly {p_zoelly:.6g}: ratio {p_cr / p_zoelly:.4f}; buckling mode n = {after['degree']}")
    if scene.output.plots:
        out.defer("plots", lambda: plots.buckling_plot(out.directory, model, levels, p_cr, p_zoelly))
    return study_summary(problem, results, reference, error, [], eigensolve=eigen_seconds[0])


STUDY = Study(name="buckling", models=("neo-hookean",), effects=(), validate=validate, run=run,
              plots=plots.buckling_plot)
