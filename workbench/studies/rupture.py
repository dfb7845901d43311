"""Rupture (the unfolding the thesis names as future work): release a loaded open shell and follow it in time.

The initial state is the open-angle equilibrium of the same scene (rim
tension on a supported shell, or the self-equilibrated inflated open shell),
at rest. At t = 0 the rim load is removed, and the inner pressure too unless
``study.release_pressure = false``; a declared support stays, the static
gauge of a self-equilibrated shell is dropped (inertia fixes the translation),
and the shell moves by rho_0 u_tt = Div P, integrated by TSALPHA2
(``workbench/solvers/dynamics.py``). The energy K + W - W_p is conserved by the
continuum, W_p the work of a kept pressure (its power -p int u_t . n da, n out of the shell,
integrated by the trapezoid rule, exact to the step's order); with
rho_inf = 1 generalised-alpha conserves it to the time step's accuracy,
which is the check reported (``energy_drift``).
"""

from __future__ import annotations

import numpy as np
import ufl

from forms.loads import FollowerPressure
from forms.volume import current_normal
from workbench.core import checks
from workbench.core.model import Model, resolve
from workbench.core.outputs import RunOutput
from workbench.core.scene import Scene
from workbench.core.schema import field
from workbench.fem import compat
from workbench.fem.open_shell import OpenShellMeasures
from workbench.fem.open_shell_fields import OpenShellFields
from workbench.fem.problem import build, dynamics_settings
from workbench.post import plots
from workbench.post.recorders import Snapshots
from workbench.references import breathing
from workbench.solvers.checkpoint import Checkpointing
from workbench.solvers.dynamics import Elastodynamics, StepState
from workbench.studies.base import Study, study_summary
from workbench.studies.time_stepping import TIME_STEPPING


def validate(scene: Scene) -> None:
    """The loaded initial state must exist (as for the open-angle study) and the time settings make sense."""
    if scene.load.rim_mode == "displacement":
        raise ValueError("load.rim_mode: rupture releases a rim load; a displacement-controlled rim has none to release "
                         "(use \"traction\" or \"self-equilibrated\")")
    checks.check_open_shell_loads(scene)
    checks.time_settings(resolve(scene), breathing.breathing_frequency(scene.outer_ratio, scene.material.poisson_ratio))
    checks.check_checkpoints(scene)
    if scene.output.checkpoint_every and not scene.study.release_pressure and scene.pressure_ratio:
        raise ValueError(f"{scene.source}: output.checkpoint_every: a kept pressure's accumulated work is not "
                         f"checkpointed; release it (study.release_pressure = true) or run without checkpoints")


class RuptureRecorder:
    """The released open shell's history rows (rim angle, radial means, energies and a kept pressure's work) and
    its field snapshots."""

    def __init__(self, history, measures: OpenShellMeasures, dynamics: Elastodynamics, power, model: Model,
                 snapshots: Snapshots):
        self.history = history
        self.snapshots = snapshots
        self._measures = measures
        self._dynamics = dynamics
        self._power = power  # compiled power of the kept pressure, or None
        self._disc = dynamics.disc
        self._time_s, self._energy_j = model.scales.time_s, model.scales.energy_j
        self.pressure_work = 0.0  # accumulated work of the kept pressure
        self._last_power = 0.0  # its power at the last recorded step

    def record(self, step: int, t: float, iterations: int) -> None:
        copies, comm = self._disc.sector_copies, self._disc.comm
        kinetic = copies * compat.assemble_scalar(self._dynamics.kinetic, comm)
        strain_energy = self._measures.strain_energy()
        if self._power is not None:
            now = copies * compat.assemble_scalar(self._power, comm)
            previous_time = self.history.rows[-1]["time"] if self.history.rows else t
            self.pressure_work += 0.5 * (self._last_power + now) * (t - previous_time)
            self._last_power = now
        total = kinetic + strain_energy - self.pressure_work
        self.history.append({"step": step, "time": t, "time_s": t * self._time_s, **self._measures.evaluate(),
                             "kinetic_energy": kinetic, "strain_energy": strain_energy,
                             "pressure_work": self.pressure_work, "total_energy": total,
                             "total_energy_j": total * self._energy_j, "newton_iterations": iterations})
        self.snapshots.record(step, t)


def run(scene: Scene, out: RunOutput) -> dict:
    """The rupture study; returns its part of summary.json."""
    model = resolve(scene)
    log = out.log
    omega_1 = breathing.breathing_frequency(model.geometry.outer_ratio, model.material.poisson_ratio)
    dt, end = checks.time_settings(model, omega_1)
    problem = build(model, out.comm, log)
    checkpoints = Checkpointing(out, problem.disc.V, scene)

    def load() -> None:
        log("loading the open shell (the initial state)")
        problem.ramp(log)

    resume = checkpoints.initial_state(load, log)
    disc = problem.disc
    if model.loads.support == "none":
        disc.bcs.remove(problem.rim.support_bc)
    released = scene.study.release_pressure or not model.loads.inner_pressure
    kept = () if released else (FollowerPressure("inner", problem.pressure),)
    settings = dynamics_settings(model.numerics, dt, end)
    dynamics = Elastodynamics(disc, (problem.material, *kept), settings, problem.timings)
    ctx = disc.ctx
    # the pressure's traction on the shell is -p J F^-T N (N out of the shell, into the cavity)
    power = compat.compile_form(-problem.pressure * ufl.dot(dynamics.velocity, current_normal(ctx))
                                * ctx.ds_group("inner")) if kept else None
    writer = OpenShellFields(disc, problem.material, out.directory) if scene.output.fields else None
    recorder = RuptureRecorder(out.history(), problem.measures, dynamics, power, model,
                               Snapshots(writer, scene.output.snapshot_every))
    history = recorder.history
    files = checkpoints.open_outputs(resume, history, writer)

    if resume is None:
        recorder.record(0, 0.0, 0)
    rim_angle = model.geometry.rim_angle
    log(f"released at t = 0{' (the inner pressure kept)' if kept else ''}: rim polar angle "
        f"{history.rows[0]['rim_polar_angle']:.6g} (reference {rim_angle:.6g}); integrating to t = {end:.4g} by generalised-alpha "
        f"(rho_inf = {settings.rho_inf}, step {dt:.4g})")

    def on_step(state: StepState) -> None:
        recorder.record(state.step, state.time, state.newton_iterations)
        checkpoints.after_step(dynamics)

    steps = checkpoints.integrate(dynamics, on_step, "an unfolding rim moves fast near the rim; try a finer time step",
                                  resume, recorder.snapshots)
    energy = history.column("total_energy")
    rim = history.column("rim_polar_angle")
    results = {
        "initial_rim_polar_angle": float(rim[0]),
        "final_rim_polar_angle": float(rim[-1]),
        "min_rim_polar_angle": float(rim.min()),
        "max_rim_polar_angle": float(rim.max()),
        "initial_strain_energy": float(energy[0]),
        "initial_strain_energy_j": float(energy[0]) * model.scales.energy_j,
        "energy_drift": float(np.max(np.abs(energy - energy[0])) / energy[0]),
        "steps": steps,
        "time_step": dt,
        "end_time": end,
    }
    reference = {"rim_angle": rim_angle, "energy": float(energy[0])}
    error = {"energy": results["energy_drift"]}
    log(f"rim polar angle from {rim[0]:.6g} through [{rim.min():.6g}, {rim.max():.6g}] to {rim[-1]:.6g} "
        f"(reference {rim_angle:.6g}); energy drift {results['energy_drift']:.2e} over {steps} steps")
    if scene.output.plots:
        out.defer("plots", lambda: plots.rupture_plot(out.directory, model, history))
    return study_summary(problem, results, reference, error, files)


STUDY = Study(
    name="rupture", models=("neo-hookean",), effects=(), sectors=("open-quarter",), checkpoints=True,
    validate=validate, run=run, plots=plots.rupture_plot,
    fields=(
        field("study.release_pressure", bool, "", True,
              doc="rupture: remove the inner pressure at t = 0 with the rim load (`false` keeps it; its work is "
                  "counted in the energy)"),
        *TIME_STEPPING,
    ))
