"""Quasistatic inflation of a shell by a follower inner pressure (thesis 2.2-2.4, 2.6).

The pressure is ramped from zero to the scene's value by SNES Newton solves
with cutback. The converged state is compared with the linearised solution
(2.117)-(2.119) and the nonlinear spherically symmetric solution of
(2.98)-(2.100), both computed without DOLFINx.

Under ``study.control = "volume"`` the pressure-volume curve is traced
through the limit point instead: the cavity's inner stretch s = (V/V_0)^(1/3)
is stepped from 1 to ``study.target_stretch`` in ``study.load_steps`` equal
steps (cut back on failure), the inner pressure solved with the shell
(workbench.solvers.volume_control), and the limit point, the largest
pressure of the trace, refined by parabolic interpolation. Reference: the
1D equilibrium at the same stretches and the 1D limit point
(references/radial.py), computed by scipy.
"""

from __future__ import annotations

from forms.gas import Gas
from workbench.core import checks, schema
from workbench.core.ladder import P1_STRAIGHT, P2_CURVED, P2_STRAIGHT, Family, H, Ladder, vary
from workbench.core.model import Model, formulation, resolve
from workbench.core.outputs import RunOutput
from workbench.core.results import error_text, relative_errors
from workbench.core.scene import Scene
from workbench.core.spherical import radial_references
from workbench.fem.fields import FieldSnapshot, FieldWriter
from workbench.fem.problem import ShellProblem, build, log_step
from workbench.post import plots
from workbench.post.recorders import StepRecorder
from workbench.references import radial
from workbench.solvers.continuation import Step, step_load
from workbench.solvers.volume_control import refine_limit
from workbench.studies.base import Study, study_summary

RESULT_KEYS = ("inner_radial_displacement", "outer_radial_displacement")


def validate(scene: Scene) -> None:
    """Cheap physical checks before any output: inner pressure only, below the limit pressure (or volume control)."""
    checks.require_inner_pressure_only(scene)
    if scene.study.control == "volume" and formulation(scene) == "mixed":
        raise ValueError(f"{scene.source}: solver.formulation: volume control has no mixed displacement-pressure form "
                         f"(resolved from material.poisson_ratio = {scene.material.poisson_ratio}); set "
                         f"solver.formulation = \"displacement\" or use pressure control")
    if scene.study.control == "volume":
        checks.require_volume_control_scope(scene)
    else:
        checks.check_below_limit(scene)


def effect_results(problem: ShellProblem, model: Model) -> dict:
    """The volume-coupled effects' state at the current solution: gas pressure and cavity volume, in SI."""
    values = problem.coupling.update()
    out = {}
    for term in problem.coupling.terms:
        if isinstance(term, Gas):
            out["gas_pressure_pa"] = term.pressure_at(values["cavity_volume"]) * model.scales.stress_pa
            out["cavity_volume_m3"] = values["cavity_volume"] * model.scales.length_m ** 3
    return out


def _radial_results(state: radial.RadialState) -> dict:
    return {"inner_radial_displacement": state.inner_displacement, "outer_radial_displacement": state.outer_displacement}


def run(scene: Scene, out: RunOutput) -> dict:
    """The inflation study; returns the study's part of summary.json."""
    model = resolve(scene)
    if model.loads.control == "volume":
        return run_volume_control(scene, model, out)
    log = out.log
    p_max, limit_stretch = checks.check_below_limit(scene)
    linear_state, nonlinear_state = radial_references(model)
    refs = {"radial_1d": _radial_results(nonlinear_state)}
    if linear_state is not None:
        refs["linear"] = _radial_results(linear_state)
    problem = build(model, out.comm, log)
    measures = problem.measures
    mass_kg = model.scales.mass_kg * measures.reference_shell_volume * problem.disc.sector_copies
    p_hat, length = model.loads.inner_pressure, model.scales.length_m

    def columns(step: Step) -> dict:
        m = measures.evaluate()
        return {"pressure_ratio": step.load_factor * p_hat, "pressure_pa": step.load_factor * scene.load.inner_pressure,
                **m.as_dict(),
                # mass = mean current density (rho_0 V_0 / int J dV) x current volume bounded by the deformed faces
                "shell_mass_kg": mass_kg * m.shell_volume_ratio_boundary / m.shell_volume_ratio}

    recorder = StepRecorder(out.history(), columns)
    problem.ramp(log, recorder.record, hint=checks.limit_hint(scene))
    final = measures.evaluate()
    results = {
        "pressure_ratio": p_hat,
        **{key: getattr(final, key) for key in RESULT_KEYS},
        "inner_spread": final.inner_spread,
        "outer_spread": final.outer_spread,
        "cavity_volume_ratio": final.cavity_volume_ratio,
        "inner_radial_displacement_m": final.inner_radial_displacement * length,
        "outer_radial_displacement_m": final.outer_radial_displacement * length,
        "shell_mass_kg": recorder.history.rows[-1]["shell_mass_kg"],
        "limit_pressure_ratio_1d": p_max,
        "limit_inner_stretch_1d": limit_stretch,
    }
    if problem.coupling:
        results.update(effect_results(problem, model))
    errors = {name: relative_errors(results, ref) for name, ref in refs.items()}
    log(f"inner displacement (r - R)/R_I = {results['inner_radial_displacement']:.6g}: " + ", ".join(
        f"{name} {refs[name]['inner_radial_displacement']:.6g} ({error_text(errors[name], 'inner_radial_displacement')})" for name in refs))
    snapshot = FieldSnapshot(lambda: FieldWriter(problem.disc, problem.material, out.directory, warn=out.warn))
    if scene.output.fields:
        out.defer("fields", snapshot.write, collective=True)
    if scene.output.plots:
        def profile_plots() -> list[str]:
            profile = plots.gather_profile(snapshot.functions, out.comm)
            if out.comm.rank != 0:
                return []
            return plots.inflation_plots(out.directory, model, recorder.history, profile, linear_state, nonlinear_state)

        out.defer("plots", profile_plots, collective=True)
    return study_summary(problem, results, refs, errors, [], terms=problem.terms)


def run_volume_control(scene: Scene, model: Model, out: RunOutput) -> dict:
    """Trace p(s) to the target stretch, refine the limit point; the study's part of summary.json."""
    log = out.log
    problem = build(model, out.comm, log)
    solver, measures = problem.solver, problem.measures
    mu, nu, ratio = model.scales.stress_pa, model.material.poisson_ratio, model.geometry.outer_ratio
    target = model.loads.target_stretch
    states: dict[float, object] = {}
    pressure_1d = radial.StretchControl(ratio, nu).pressure

    def columns(step: Step, stretch: float, refinement: bool) -> dict:
        m = measures.evaluate()
        p = solver.pressure_ratio
        states[stretch] = solver.state()
        return {"inner_stretch": stretch, "pressure_ratio": p, "pressure_pa": p * mu,
                "pressure_ratio_1d": pressure_1d(stretch), **m.as_dict(), "refinement": int(refinement)}

    recorder = StepRecorder(out.history(), columns)
    history = recorder.history

    def set_stretch(factor: float) -> None:
        solver.target_volume = solver.reference_volume * (1.0 + factor * (target - 1.0)) ** 3

    def on_step(step: Step) -> None:
        stretch = 1.0 + step.load_factor * (target - 1.0)
        log_step(log, step)
        log(f"    inner stretch {stretch:.5f}: p/mu = {solver.pressure_ratio:.8g}")
        recorder.record(step, stretch, False)

    log(f"volume control: inner stretch 1 -> {target:g} in {model.numerics.load_steps} steps, the pressure an unknown")
    step_load(solver, set_stretch, steps=model.numerics.load_steps, max_cutbacks=model.numerics.max_cutbacks,
              on_step=on_step, describe=lambda lam: f"inner stretch {1.0 + lam * (target - 1.0):.6g} (volume control)")

    p_max_1d, stretch_1d = radial.limit_pressure(ratio, nu)
    pressures = {row["inner_stretch"]: row["pressure_ratio"] for row in history.rows}
    limit = refine_limit(solver, states, pressures, lambda s, step: recorder.record(step, s, True), log)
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
        **relative_errors(results, reference["radial_1d"]),
    }}
    if limit:
        log(f"limit point: p_max/mu = {limit[1]:.8g} at inner stretch {limit[0]:.6f}; 1D {p_max_1d:.8g} at "
            f"{stretch_1d:.6f} (errors {error['radial_1d']['limit_pressure_ratio']:.2e}, "
            f"{error['radial_1d']['limit_inner_stretch']:.2e}); pressure curve within {curve_error:.2e} p_max of 1D")
    else:
        log(f"note: the pressure rose over the whole trace (to stretch {target:g}): the limit point (1D: stretch "
            f"{stretch_1d:.4f}) lies beyond it; raise study.target_stretch to pass it")
    if scene.output.plots:
        out.defer("plots", lambda: plots.pressure_volume_plot(out.directory, model, history, limit, (stretch_1d, p_max_1d)))
    return study_summary(problem, results, reference, error, [], terms=problem.terms)


STUDY = Study(
    name="inflation", models=("neo-hookean",), effects=("ambient", "gas", "surface_tension"), mixed=True,
    exact_reference="radial_1d", target_error=1e-3, validate=validate, run=run, plots=plots.inflation_plots,
    fields=(
        schema.field("study.control", ("pressure", "volume"), "", "pressure",
                     doc="inflation: `pressure` ramps `load.inner_pressure` (no equilibrium past the limit pressure); "
                         "`volume` prescribes the cavity volume, the pressure an unknown, and traces the "
                         "pressure-volume curve through the limit point"),
        schema.field("study.target_stretch", float, "1", schema.REQUIRED, schema.gt(1), schema.le(10),
                     doc="volume control: the inner stretch (V/V_0)^(1/3) of the cavity to reach, in "
                         "`study.load_steps` equal stretch steps; the limit point is then refined",
                     when=("study.control", ("volume",))),
    ),
    ladder=Ladder(
        "inner_radial_displacement", "inner displacement (r - R)/R_I", ("radial_1d", "inner_radial_displacement"),
        "the independent 1D nonlinear radial solution (scipy, 2.98-2.100)",
        (Family("P1, straight cells", "h", vary(H, (0.15, 0.1, 0.07), **P1_STRAIGHT)),
         Family("P2, straight cells", "h", vary(H, (0.3, 0.15, 0.1), **P2_STRAIGHT)),
         Family("P2, curved, full shell", "h", vary(H, (0.3, 0.15), **P2_CURVED, **{"geometry.sector": "full"})),
         Family("P2, curved cells", "h", vary(H, (0.3, 0.15, 0.1, 0.08, 0.06), **P2_CURVED)))))
