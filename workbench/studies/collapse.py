"""Dynamic collapse (thesis 2.5, 2.7): release the inflated shell and follow it in time.

The initial state is the converged inflation equilibrium of the same scene,
at rest. At t = 0 the pressure term is dropped (both faces traction free)
and the shell moves by rho_0 u_tt = Div P, integrated by TSALPHA2. The
collapse time is the first time the surface-mean inner radius returns to
its stress-free value. References: the linear pi / (2 omega_1), omega_1 the
lowest root of det M(i omega) (2.154), and the nonlinear 1D radial
elastodynamics of the same energy at the same load.

With effects (gas, liquid, surface tension, ambient pressure, viscosity,
ultrasound; workbench/fem/effects.py) the shell oscillates about the rest state
those effects hold it in, the collapse time is the first return to that
state's radius, and the reference is the linear shell-gas-liquid breathing
root (references/bubble.py; its imaginary part is the decay rate).
"""

from __future__ import annotations

import math
import time

import numpy as np

from workbench.core import checks, child_processes
from workbench.core.ladder import P2_CURVED, STEPS, Family, H, Ladder, vary
from workbench.core.model import Model, resolve
from workbench.core.outputs import RunOutput, sleeping_barrier
from workbench.core.results import relative_errors
from workbench.core.scene import Scene
from workbench.core.schema import field, ge
from workbench.core.spherical import bubble_reference, rest_displacements
from workbench.fem import compat, effects, liquid_shapes, radial_state
from workbench.fem.fields import FieldWriter
from workbench.fem.problem import ShellProblem, build, dynamics_settings
from workbench.post import nonspherical, plots, renders
from workbench.post.recorders import Snapshots
from workbench.post.timeseries import damped_oscillation_fit, forced_response_fit, oscillation_metrics
from workbench.reduced import driven_start, release_mode
from workbench.references import breathing, radial, radial_dynamics
from workbench.references.bubble import breathing_frequency as bubble_root
from workbench.references.bubble import forced_response as bubble_forced
from workbench.solvers.checkpoint import Checkpointing
from workbench.solvers.dynamics import DynamicsError, Elastodynamics, StepState
from workbench.studies.base import Study, study_summary
from workbench.studies.time_stepping import TIME_STEPPING

METRICS = ("collapse_time", "outer_collapse_time", "period", "min_inner_displacement")
#: The 1D reference runs at most this many linear periods (its metrics are read in the first 1.5; an explicit
#: step below the thickness modes costs about 1 s a period).
REFERENCE_PERIODS = 3
#: The largest study.shape_noise, as a fraction of the shell's thickness: a seed, not a deformation.
NOISE_LIMIT = 0.1


def validate(scene: Scene) -> None:
    """The inflated initial state must exist: inner pressure only, below the limit pressure."""
    checks.require_inner_pressure_only(scene)
    checks.check_below_limit(scene)
    checks.check_checkpoints(scene)
    checks.time_settings(resolve(scene), breathing_root(scene).real)
    if scene.study.start == "periodic":
        driven_start.check(scene)
    release_mode.check(scene)
    for key in ("shape_noise", "floquet_seed_amplitude"):
        if getattr(scene.study, key) > NOISE_LIMIT * scene.thickness:
            raise ValueError(f"{scene.source}: study.{key}: {getattr(scene.study, key):.3g} m is not a small "
                             f"perturbation of this shell; keep it below {NOISE_LIMIT:.0%} of the thickness "
                             f"({NOISE_LIMIT * scene.thickness:.3g} m)")


def breathing_root(scene: Scene) -> complex:
    """The linear breathing root omega (nondimensional; complex with the damping of the scene's effects)."""
    if scene.effects_active:
        return bubble_root(bubble_reference(scene)) * scene.time_scale
    return complex(breathing.breathing_frequency(scene.outer_ratio, scene.material.poisson_ratio))


class CollapseRecorder:
    """The released shell's history rows (radial means and spreads, energies, degree amplitudes), its field
    snapshots, and its most compressed state (for the modal check)."""

    def __init__(self, history, problem: ShellProblem, dynamics: Elastodynamics, model: Model, snapshots: Snapshots):
        disc = problem.disc
        self.history = history
        self.snapshots = snapshots
        self._measures = problem.measures
        self._dynamics = dynamics
        self._disc = disc
        self._harmonics = nonspherical.InnerFaceHarmonics(disc)
        self.degree_names = nonspherical.degree_columns(self._harmonics.max_degree)
        self._time_s, self._energy_j = model.scales.time_s, model.scales.energy_j
        self.compressed_inner = math.inf  # the smallest inner displacement recorded, at compressed_time
        self.compressed_time = None
        self.compressed_state = disc.u.vector.copy()

    def record(self, step: int, t: float, iterations: int) -> None:
        m = self._measures.radial_profile()
        kinetic = self._disc.sector_copies * compat.assemble_scalar(self._dynamics.kinetic, self._disc.comm)
        strain_energy = self._measures.strain_energy()
        if m["inner_radial_displacement"] < self.compressed_inner:
            self.compressed_inner, self.compressed_time = m["inner_radial_displacement"], t
            self._disc.u.vector.copy(self.compressed_state)
        self.history.append({
            "step": step, "time": t, "time_s": t * self._time_s,
            **m,
            "kinetic_energy": kinetic, "strain_energy": strain_energy, "total_energy": kinetic + strain_energy,
            "total_energy_j": (kinetic + strain_energy) * self._energy_j,
            "newton_iterations": iterations,
            **dict(zip(self.degree_names, self._harmonics.amplitudes()[1:])),
        })
        self.snapshots.record(step, t)

    def degrees(self) -> dict[int, np.ndarray]:
        """The recorded amplitude of each degree n >= 1 against time."""
        return {n: self.history.column(name) for n, name in enumerate(self.degree_names, 1)}


class ReferenceMotion:
    """The 1D nonlinear radial collapse (references/radial_dynamics.py) of (p_hat, R_O/R_I, nu, end time), or
    none: computed by a child process beside the 3D run where a core is free, else by rank 0 when collected
    (about 1 s a period)."""

    def __init__(self, arguments: tuple | None, out: RunOutput):
        self.arguments, self.comm = arguments, out.comm
        self.seconds = 0.0  # the wait for it, or its computation, when collected
        self._call = None
        if arguments is not None and self.comm.rank == 0 and child_processes.spare_core(self.comm):
            self._call = child_processes.Call(radial_dynamics.radial_collapse, *arguments[:3], end_time=arguments[3])
            out.track_child(self._call)  # stopped if the run fails before collecting it

    def collect(self, timings) -> radial_dynamics.RadialMotion | None:
        """The motion, on every rank; the wait (or the computation) is the run's phase "reference"."""
        if self.arguments is None:
            return None
        start = time.perf_counter()
        if self._call is not None or self.comm.rank == 0:
            p_hat, ratio, nu, end = self.arguments
            motion = self._call.result() if self._call is not None else \
                radial_dynamics.radial_collapse(p_hat, ratio, nu, end_time=end)
        else:
            motion = None
        sleeping_barrier(self.comm)  # the other ranks leave rank 0's pvbatch a core while it computes
        motion = self.comm.bcast(motion, root=0)
        self.seconds = time.perf_counter() - start
        timings.add_phase("reference", self.seconds)
        return motion


def shape_degrees(model: Model) -> range:
    """The shape degrees a run records, seeds with shape noise and compares with Floquet: 2 up to the recorded
    harmonics' degree, and with a liquid up to the degree its added mass reaches."""
    top = nonspherical.MAX_DEGREE
    if model.effects.liquid:
        top = max(2, min(top, liquid_shapes.max_degree(model)))
    return range(2, top + 1)


def shape_loading(model: Model, problem: ShellProblem, log) -> liquid_shapes.ShapeLoading:
    """The liquid's load on the shapes of degree 1..liquid_shapes.max_degree (on top of the breathing motion's
    Rayleigh-Plesset pressure, forms.liquid.Liquid): about the breathing sphere, built on the reference sphere R_O
    (the same for a run resumed from any step)."""
    start = time.perf_counter()
    degree = liquid_shapes.max_degree(model)
    loading = liquid_shapes.shape_loading(problem.disc, model.effects.liquid.density_ratio, model.geometry.outer_ratio,
                                          degree)
    problem.timings.compile += time.perf_counter() - start
    log(f"liquid: the shapes of degree 1..{degree} on the outer face carry its added mass and Plesset's coupling to "
        f"the breathing motion ({len(loading.pairs)} rank-one terms; a solve with one right-hand side each after every "
        f"factorisation)")
    return loading


def run(scene: Scene, out: RunOutput) -> dict:
    """The collapse study; returns its part of summary.json."""
    model = resolve(scene)
    log = out.log
    nu, ratio, p_hat = model.material.poisson_ratio, model.geometry.outer_ratio, model.loads.inner_pressure
    tau = model.scales.time_s
    bubble = bubble_reference(scene) if model.effects.active else None
    root = breathing_root(scene)
    omega_1 = root.real
    dt, end = checks.time_settings(model, omega_1)
    log(f"linear breathing mode: omega_1 = {omega_1:.6g}, collapse time pi/(2 omega_1) = {math.pi / (2 * omega_1):.6g} "
        f"({math.pi / (2 * omega_1) * tau * 1e9:.4g} ns); step {dt:.4g}, end {end:.4g} (time scale {tau:.4g} s)")
    reference_end = min(end, REFERENCE_PERIODS * 2 * math.pi / omega_1)
    reference_motion = ReferenceMotion(None if bubble else (p_hat, ratio, nu, reference_end), out)
    if bubble:
        log(f"with {', '.join(model.effects.active)}: the linear reference is the shell-gas-liquid breathing root "
            f"(references/bubble.py); no 1D nonlinear reference")
    start = driven_start.periodic_start(scene, shape_degrees(model), log) if scene.study.start == "periodic" else None
    seed = release_mode.release_mode(scene, log) if scene.study.floquet_seed_degree else None
    problem = build(model, out.comm, log)
    checkpoints = Checkpointing(out, problem.disc.V, scene)

    def inflate() -> None:
        log(f"inflating to p/mu = {p_hat:.6g} (the initial state)")
        problem.ramp(log, hint=checks.limit_hint(scene))

    resume = checkpoints.initial_state(inflate, log)
    disc = problem.disc
    settings = dynamics_settings(model.numerics, dt, end)
    rate_terms = (lambda velocity, acceleration: effects.dynamic_terms(model.effects, disc, velocity, acceleration)) \
        if model.effects.active else None
    added_mass = shape_loading(model, problem, log) if model.effects.liquid else None
    dynamics = Elastodynamics(disc, (problem.material,), settings, problem.timings, rate_terms=rate_terms,
                              added_mass=added_mass)
    writer = FieldWriter(disc, problem.material, out.directory, warn=out.warn) if scene.output.fields else None
    recorder = CollapseRecorder(out.history(), problem, dynamics, model, Snapshots(writer, scene.output.snapshot_every))
    history = recorder.history
    files = checkpoints.open_outputs(resume, history, writer)
    initial = resume
    if start is not None and resume is None:
        initial = radial_state.radial_start(disc, dynamics.velocity, start.grid, start.u, start.v, start.a, dt)
    if resume is None and scene.study.shape_noise:
        degrees = shape_degrees(model)
        initial = radial_state.add_shape_noise(disc, initial, scene.study.shape_noise / model.scales.length_m, degrees)
        log(f"shape noise: every degree {degrees[0]}..{degrees[-1]} seeded with an RMS radial displacement of "
            f"{scene.study.shape_noise:.3g} m ({scene.study.shape_noise / model.scales.length_m:.3g} R_I) at t = 0")
    velocity = None
    if resume is None and seed is not None:
        velocity = radial_state.add_zonal_shape(
            disc, dynamics.velocity, seed.grid, seed.degree, (seed.radial, seed.tangential),
            (seed.radial_rate, seed.tangential_rate), scene.study.floquet_seed_amplitude / model.scales.length_m)
    if resume is None:
        recorder.record(0, 0.0, 0)
    reuse = f"LU reused for {settings.refactor_every} Newton iterations" if settings.lags_jacobian else "LU every iteration"
    log(f"released: integrating to t = {end:.4g} by generalised-alpha (rho_inf = {settings.rho_inf}, "
        f"{'adaptive step from' if settings.adaptive else 'fixed step'} {dt:.4g}, {reuse})")
    next_report = [0.1 * end * (math.floor(resume.time / (0.1 * end) + 1e-9) + 1) if resume else 0.1 * end]

    def on_step(state: StepState) -> None:
        recorder.record(state.step, state.time, state.newton_iterations)
        checkpoints.after_step(dynamics)
        if state.time >= next_report[0] * (1 - 1e-9):
            next_report[0] += 0.1 * end
            row = history.rows[-1]
            log(f"  t = {state.time:.4g} ({100 * state.time / end:.0f} %): inner (r - R)/R_I = "
                f"{row['inner_radial_displacement']:+.5f}, energy {row['total_energy']:.6g}, "
                f"{state.newton_iterations} Newton its, {state.seconds:.2f} s/step")

    try:
        jacobians_before = problem.timings.jacobian_evaluations
        steps = checkpoints.integrate(dynamics, on_step, "for a load near the limit pressure the motion is large; try "
                                      "more steps per period", initial, recorder.snapshots, velocity)
    except DynamicsError as error:
        raise DynamicsError(f"{error}{nonspherical.buckling_context(history)}") from None
    newton = newton_statistics(history.column("newton_iterations")[1:],
                               problem.timings.jacobian_evaluations - jacobians_before)
    if newton["newton_iterations_per_step"] is not None:
        log(f"{steps} time steps: {newton['newton_iterations_per_step']:.2f} Newton iterations a step (at most "
            f"{newton['newton_iterations_max']}), {newton['jacobians']} Jacobians factorised")
    post_start = time.perf_counter()

    t = history.column("time")
    energy = history.column("total_energy")
    rest = rest_displacements(model)
    inner = history.column("inner_radial_displacement") - rest[0]
    metrics = oscillation_metrics(t, inner, history.column("outer_radial_displacement") - rest[1])
    if not p_hat:  # driven from rest: no initial displacement, nothing collapses
        metrics.update(collapse_time=None, outer_collapse_time=None, period=None)
    if metrics["collapse_time"] is None and (p_hat or model.effects.ultrasound is None):
        raise DynamicsError(f"the run ended at t = {t[-1]:.4g} before the inner face returned to its stress-free "
                            f"radius; raise study.end_periods (now {scene.study.end_periods})")
    if metrics["period"] is None:
        log("note: the run ended before a full period (needs about 1.3 periods); results.period is null")
    spread = history.column("inner_spread")
    growth = nonspherical.growth_report(t, spread, recorder.degrees(), inner)
    growth["seeded_degree"] = model.geometry.imperfection_degree if model.geometry.imperfection else None
    # The field series is complete: ParaView draws it in a child process, at once where a core is free, else once
    # the modal check (all ranks) is done and rank 0 goes on alone (reference, summary, plots).
    pictures = writer is not None and writer.xdmf and scene.output.renders
    early = child_processes.spare_core(out.comm)

    def draw_pictures() -> None:
        out.start_background("renders", lambda: renders.CollapsePictures.start(
            out.directory, recorder.compressed_time, growth, scene.output.animation, log))

    if pictures and early:
        draw_pictures()
    if growth["flagged"] or scene.study.stability_check:
        growth["modal_check"] = nonspherical.modal_check(disc, problem.material, recorder.compressed_state, omega_1, log)
        growth["modal_check"]["time"] = recorder.compressed_time
    if pictures and not early:
        draw_pictures()
    motion = reference_motion.collect(problem.timings)
    if motion:
        reached = f"{motion.collapse_time:.6g}" if math.isfinite(motion.collapse_time) else f"not reached by t = {reference_end:.4g}"
        log(f"1D nonlinear reference: collapse time {reached}"
            + (f" (computed to t = {reference_end:.4g}, {REFERENCE_PERIODS} periods)" if reference_end < end else ""))
    if growth["flagged"]:
        metrics, dropped = nonspherical.non_spherical_past(metrics, growth, t, inner)
        log(nonspherical.flag_note(growth, dropped))
    results = {
        **metrics,
        "collapse_time_s": metrics["collapse_time"] * tau if metrics["collapse_time"] is not None else None,
        "period_s": metrics["period"] * tau if metrics["period"] is not None else None,
        # with effects the shell exchanges work with the gas, liquid and ambient: its own energy is not conserved
        "energy_drift": None if bubble else float(np.max(np.abs(energy - energy[0])) / energy[0]),
        "initial_strain_energy_j": energy[0] * model.scales.energy_j,
        "max_inner_spread": float(spread.max()),
        "non_spherical": growth,
        "steps": steps,
        "time_step": dt,
        **newton,
    }
    if model.effects.liquid:
        results["liquid_max_degree"] = liquid_shapes.max_degree(model)
    if start is not None:
        admitted = {n: a for n, a in recorder.degrees().items() if a.max() > nonspherical.ROUND_OFF}
        results["floquet"] = driven_start.comparison(start, t, admitted, log)
    if seed is not None:
        results["floquet_seed"] = release_mode.comparison(seed, t, recorder.degrees()[seed.degree],
                                                          growth["flag_time"] or t[-1], log)
    linear = {"collapse_time": math.pi / (2 * omega_1), "period": 2 * math.pi / omega_1, "breathing_frequency": omega_1}
    if bubble:
        reference, error = bubble_comparison(scene, model, bubble, root, results, linear, t, inner, log)
    else:
        radial_1d = {key: _reached(getattr(motion, key)) for key in METRICS}
        reference = {"linear": linear, "radial_1d": radial_1d}
        error = {"linear": relative_errors(results, linear, ("collapse_time", "period")),
                 "radial_1d": relative_errors(results, radial_1d)}
        if results["collapse_time"] is None:
            log(f"no spherical collapse time (the non-spherical flag came first); 1D nonlinear {radial_1d['collapse_time']:.6g}, "
                f"linear {linear['collapse_time']:.6g}; energy drift {results['energy_drift']:.2e}")
        else:
            log(f"collapse time {results['collapse_time']:.6g} ({results['collapse_time_s'] * 1e9:.4g} ns): 1D nonlinear "
                f"{radial_1d['collapse_time']:.6g} (error {error['radial_1d']['collapse_time']:.2e}), linear "
                f"{linear['collapse_time']:.6g} (error {error['linear']['collapse_time']:.2e}); energy drift "
                f"{results['energy_drift']:.2e}")
    if scene.output.plots:
        out.defer("plots", lambda: plots.collapse_plots(out.directory, model, history, motion, linear,
                                                        radial.linear_inflation(p_hat, ratio, nu)))
        out.defer("non-spherical plot", lambda: nonspherical.amplitude_plot(out.directory, t, recorder.degrees(), spread, growth))
    problem.timings.add_phase("post_processing", time.perf_counter() - post_start - reference_motion.seconds)
    return study_summary(problem, results, reference, error, files, terms=dynamics.terms)


def bubble_comparison(scene: Scene, model: Model, bubble, root: complex, results: dict, linear: dict, t: np.ndarray,
                      inner: np.ndarray, log) -> tuple[dict, dict]:
    """(reference, error) against the linear shell-gas-liquid root; adds the fitted decay rate and forced response
    to ``results`` and the damped collapse time, decay rate and forced amplitude to ``linear``."""
    omega_1 = root.real
    # released at rest, a damped mode x0 e^(-delta t) (cos w t + delta/w sin w t) first returns at w t = pi/2 + atan(delta/w)
    linear["collapse_time"] = (math.pi / 2 + math.atan(root.imag / omega_1)) / omega_1
    linear["decay_rate"] = root.imag
    sound = model.effects.ultrasound
    results["decay_rate"] = fitted_decay_rate(t, inner, log) if root.imag and not sound else None
    if sound:
        fit = forced_response_fit(t, inner, sound.angular_frequency, root)
        results.update({"forced_amplitude_m": fit["amplitude"] * model.scales.length_m, "forced_phase": fit["phase"]})
        linear["forced_amplitude_m"] = abs(bubble_forced(bubble, 2 * math.pi * scene.ultrasound.frequency,
                                                         scene.ultrasound.amplitude)[0])
    reference = {"bubble_linear": linear}
    keys = [key for key in ("collapse_time", "period", "decay_rate", "forced_amplitude_m") if key in linear]
    error = {"bubble_linear": relative_errors(results, linear, keys)}
    log("against the linear shell-gas-liquid reference: " + ", ".join(
        f"{key} {results[key]:.6g} (error {value:.2e})" for key, value in error["bubble_linear"].items() if value is not None))
    return reference, error


def fitted_decay_rate(t: np.ndarray, displacement: np.ndarray, log) -> float | None:
    """The decay rate (1/gamma) of a damped cosine fitted to the displacement about rest, or None if too short."""
    try:
        return damped_oscillation_fit(t, displacement)["decay_rate"]
    except ValueError as reason:
        log(f"note: no decay rate: {reason}; raise study.end_periods")
        return None


def newton_statistics(iterations: np.ndarray, jacobians: int) -> dict:
    """Newton iterations a time step (mean and most, over the steps of the history) and the Jacobians assembled
    and factorised in the time loop."""
    if not iterations.size:
        return {"newton_iterations_per_step": None, "newton_iterations_max": None, "jacobians": jacobians}
    return {"newton_iterations_per_step": float(iterations.mean()), "newton_iterations_max": int(iterations.max()),
            "jacobians": jacobians}


def _reached(value: float) -> float | None:
    """A 1D reference metric, or None where the 1D run ended before it (radial_dynamics gives nan there)."""
    return None if math.isnan(value) else value


STUDY = Study(
    name="collapse", models=("neo-hookean",),
    effects=("ambient", "gas", "surface_tension", "liquid", "ultrasound", "shell_viscosity"), checkpoints=True,
    target_error=5e-3, validate=validate, run=run, plots=plots.collapse_plots,
    fields=(
        *TIME_STEPPING,
        field("study.start", ("rest", "periodic"), "", "rest",
              doc="collapse: `rest` releases the shell from rest (inflated, or at its rest state when driven); "
                  "`periodic` (with [ultrasound] and an inviscid [liquid], no inner pressure) starts it on the periodic "
                  "radial motion of its drive and sets each degree's Floquet growth beside the run's"),
        field("study.shape_noise", float, "m", 0.0, ge(0),
              doc="collapse: seed every shape degree n = 2..16 (to the liquid's max degree) at t = 0 with this RMS "
                  "radial displacement (random harmonics of a fixed seed; uniform through the thickness); 0: none "
                  "beyond the mesh's own"),
        field("study.floquet_seed_degree", int, "1", 0, ge(0),
              doc="collapse: seed the growing Floquet solution of this degree about the release (vacuum or an inviscid "
                  "liquid; zonal about z, displacement and velocity through the thickness from the shape-stability "
                  "model) and set its growth a period in the run beside the multiplier; 0: none"),
        field("study.floquet_seed_amplitude", float, "m", 0.0, ge(0),
              doc="collapse: the RMS radial displacement of the inner face of study.floquet_seed_degree's seed at t = 0"),
        field("study.stability_check", bool, "", False,
              doc="collapse: compute the lowest eigenvalues of the tangent stiffness at the most compressed state even "
                  "when no non-spherical growth was flagged (a flagged run always gets this check)"),
    ),
    ladder=Ladder(
        "collapse_time", "collapse time t/gamma", ("radial_1d", "collapse_time"),
        "the independent 1D nonlinear radial dynamics (Verlet on 1D elements, same energy)",
        (Family("time step, rho_inf 0.9, h 0.15", "dt",
                vary(STEPS, (25, 50, 100, 200), **P2_CURVED, **{H: 0.15, "study.rho_inf": 0.9})),
         Family("h, rho_inf 1.0, 100 steps/period", "h",
                vary(H, (0.3, 0.08), **P2_CURVED, **{STEPS: 100, "study.rho_inf": 1.0})),
         Family("time step, rho_inf 1.0, h 0.15", "dt",
                vary(STEPS, (25, 50, 100, 200), **P2_CURVED, **{H: 0.15, "study.rho_inf": 1.0}))),
        ("study.end_periods=0.4",),
        "every level stops at 0.4 linear periods, after the collapse (0.26 periods): the collapse time is the same, "
        "the cost about 0.4/1.5 of the headline's 1.5 periods"))
