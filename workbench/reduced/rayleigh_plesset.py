"""Rayleigh-Plesset study of the liquid-crystal shell (thesis ch. 4, Fig 4.2).

No mesh: the model is the ODE (4.44) for R_1(t) (``workbench.reduced.lc_shell``),
integrated by an adaptive Rosenbrock-W scheme (PETSc TSROSW, L-stable, with
the exact Jacobian) in scaled variables R_1/R_o1 and t omega_0. Two runs:

- forced: from rest at equilibrium under P_A sin(2 pi f t) for
  ``study.forcing_periods`` periods (only with an [ultrasound] table), beside
  the closed-form linear response (4.49) from the same state (Fig 4.2);
- free decay: unforced, from R_1 = R_o1 (1 + ``study.decay_displacement``)
  at rest, for ``study.decay_periods`` linear periods; a fitted damped cosine
  gives the nonlinear small-amplitude frequency and decay rate, reported
  beside the linear sqrt(omega_0^2 - gamma_d^2) and gamma_d (4.51)-(4.55).

Every rank integrates the same 2-unknown ODE (PETSc.COMM_SELF); rank 0 writes.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from petsc4py import PETSc

from workbench.core.failures import StudyFailure
from workbench.core.outputs import RunOutput
from workbench.core.results import relative_error
from workbench.core.scene import Scene
from workbench.core.schema import field, ge, gt, le, lt
from workbench.post.timeseries import damped_oscillation_fit
from workbench.reduced import lc_plots, lc_shell
from workbench.reduced.lc_scene import require_environment, shell_model
from workbench.solvers.dynamics import TS_REASONS
from workbench.solvers.prefixes import unique_prefix
from workbench.studies.base import Study

_MAX_STEPS = 1_000_000


def check_oscillator(scene: Scene, p: lc_shell.LCShell) -> None:
    """The equilibrium must exist and the linear model must be a damped oscillator."""
    gas = lc_shell.equilibrium_gas_pressure(p)
    if gas <= 0:
        raise ValueError(f"{scene.source}: material.splay_constant: the equilibrium gas pressure (A.17) is "
                         f"{gas:.4g} Pa <= 0; lower K_1 or raise ambient.pressure")
    k = lc_shell.stiffness(p)
    if k <= 0:
        raise ValueError(f"{scene.source}: gas.polytropic_index: no restoring pressure (3 kappa P_g - 2 gamma_1/R_o1 - ... "
                         f"= {k:.4g} Pa <= 0), so R_o1 is not a stable equilibrium; raise kappa or ambient.pressure")
    gamma, omega = lc_shell.damping_coefficient(p), lc_shell.natural_angular_frequency(p)
    if gamma >= omega:
        raise ValueError(f"{scene.source}: material.leslie_viscosity: the linear model is overdamped (gamma_d = "
                         f"{gamma:.4g} 1/s >= omega_0 = {omega:.4g} rad/s), no oscillation to measure; lower the viscosities")


def validate(scene: Scene) -> None:
    """Environment present, alpha_4 only with the corrected equation, a damped stable equilibrium."""
    require_environment(scene)
    if scene.study.equation == "thesis" and scene.material.isotropic_viscosity != 0.0:
        raise ValueError(f"{scene.source}: material.isotropic_viscosity: the thesis's equation (4.44) has no alpha_4 "
                         "term; set study.equation = \"corrected\" or remove the key")
    check_oscillator(scene, shell_model(scene))


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Accepted steps of one integration: time (s), R_1 (m), R_1' (m/s); steps and rejected steps."""

    t: np.ndarray
    r1: np.ndarray
    v1: np.ndarray
    steps: int
    rejected: int
    seconds: float


def integrate(p: lc_shell.LCShell, end_time: float, x0: float, tolerance: float, min_radius_ratio: float,
              what: str) -> Trajectory:
    """(4.44) from R_1 = R_o1 (1 + x0) at rest to end_time (s) by TSROSW; StudyFailure if it cannot."""
    start = time.perf_counter()
    length = p.inner_radius
    scale_t = 1.0 / lc_shell.natural_angular_frequency(p)
    scales = np.array([length, length / scale_t])

    def function(ts, tau, u, f):
        f.setArray(scale_t * lc_shell.rhs(p, tau * scale_t, u.getArray(readonly=True) * scales) / scales)

    def jacobian(ts, tau, u, jac, pre):
        physical = lc_shell.rhs_jacobian(p, tau * scale_t, u.getArray(readonly=True) * scales)
        jac.setValues([0, 1], [0, 1], (scale_t * physical * scales[None, :] / scales[:, None]).ravel())
        jac.assemble()

    u = PETSc.Vec().createSeq(2, comm=PETSc.COMM_SELF)
    u.setArray([1.0 + x0, 0.0])
    matrix = PETSc.Mat().createDense((2, 2), comm=PETSc.COMM_SELF)
    matrix.setUp()
    ts = PETSc.TS().create(comm=PETSc.COMM_SELF)
    ts.setOptionsPrefix(unique_prefix("lc"))
    ts.setProblemType(PETSc.TS.ProblemType.NONLINEAR)
    ts.setType("rosw")
    ts.setRHSFunction(function, u.duplicate())
    ts.setRHSJacobian(jacobian, matrix, matrix)
    ts.setTime(0.0)
    ts.setTimeStep(1e-3)
    ts.setMaxTime(end_time / scale_t)
    ts.setMaxSteps(_MAX_STEPS)
    ts.setExactFinalTime(PETSc.TS.ExactFinalTime.MATCHSTEP)
    ts.setTolerances(rtol=tolerance, atol=tolerance)
    ts.setFromOptions()
    ksp = ts.getSNES().getKSP()
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ts.setSolution(u)
    ts.setUp()
    times, states = [0.0], [u.getArray().copy()]
    end = end_time / scale_t
    while ts.getTime() < end * (1 - 1e-12):
        t_before = ts.getTime()
        try:
            ts.step()
            failure = None
        except PETSc.Error as error:
            failure = f"PETSc error {error.ierr}"
        reason = ts.getConvergedReason()
        if reason < 0:
            failure = f"TS {TS_REASONS.get(reason, reason)}"
        state = ts.getSolution().getArray().copy()
        if failure is None and not np.all(np.isfinite(state)):
            failure = "a non-finite radius or velocity"
        if failure is None and ts.getStepNumber() >= _MAX_STEPS and ts.getTime() < end * (1 - 1e-12):
            failure = f"{_MAX_STEPS} steps without reaching the end time"
        if failure is not None:
            raise StudyFailure(f"{what}: the step from t = {t_before * scale_t:.6g} s failed ({failure}); nothing after "
                               f"it is written. Try a smaller study.ode_tolerance or a weaker forcing")
        if state[0] < min_radius_ratio:
            raise StudyFailure(
                f"{what}: R_1 fell to {state[0]:.3g} R_o1 at t = {ts.getTime() * scale_t:.6g} s, below "
                f"study.min_radius_ratio = {min_radius_ratio}: the forcing (ultrasound.amplitude = {p.amplitude:.4g} Pa "
                f"against ambient.pressure = {p.ambient_pressure:.4g} Pa) collapses the bubble, where a thin shell and "
                "an incompressible liquid no longer model it; lower ultrasound.amplitude")
        times.append(ts.getTime())
        states.append(state)
    rejected = ts.getStepRejections()
    steps = ts.getStepNumber()
    ts.destroy()
    u.destroy()
    matrix.destroy()
    values = np.array(states) * scales
    return Trajectory(np.array(times) * scale_t, values[:, 0], values[:, 1], steps, rejected,
                      time.perf_counter() - start)


def history_rows(p: lc_shell.LCShell, motion: Trajectory, linear_r1: np.ndarray) -> list[dict]:
    """One row per accepted step: t, R_1, R_2, R_1', gas pressure, and the linear R_1 at the same t."""
    r2 = lc_shell.outer_radius(p, motion.r1)
    gas = lc_shell.gas_pressure(p, motion.r1)
    return [{"time_s": float(t), "inner_radius_m": float(r1), "outer_radius_m": float(b), "inner_velocity_m_s": float(v),
             "gas_pressure_pa": float(g), "linear_inner_radius_m": float(lin)}
            for t, r1, b, v, g, lin in zip(motion.t, motion.r1, r2, motion.v1, gas, linear_r1)]


def run(scene: Scene, out: RunOutput) -> dict:
    """Forced and free-decay runs of (4.44) with their linear references; returns the summary part."""
    log = out.log
    p = shell_model(scene)
    st = scene.study
    r0 = p.inner_radius
    omega_0 = lc_shell.natural_angular_frequency(p)
    gamma_d = lc_shell.damping_coefficient(p)
    omega_d = lc_shell.damped_angular_frequency(p)
    log(f"equation {p.equation!r}: P_g = {lc_shell.equilibrium_gas_pressure(p):.6g} Pa; linear f_0 = "
        f"{omega_0 / (2 * math.pi) / 1e6:.6g} MHz, gamma_d = {gamma_d:.6g} 1/s (t_relax = {1e9 / gamma_d:.5g} ns), "
        f"damped f_d = {omega_d / (2 * math.pi) / 1e6:.6g} MHz")
    files: list[str] = []
    results: dict = {}
    reference: dict = {}
    error: dict = {}
    seconds: dict = {}

    forced = None
    if scene.ultrasound is not None:
        end = st.forcing_periods / p.frequency
        log(f"forced run: P_A = {p.amplitude:.6g} Pa at f = {p.frequency / 1e6:.6g} MHz for {st.forcing_periods:g} periods "
            f"({end * 1e6:.4g} us), from rest at R_1 = R_o1")
        forced = integrate(p, end, 0.0, st.ode_tolerance, st.min_radius_ratio, "forced run")
        linear_r1 = r0 * (1.0 + lc_shell.linear_response(p, forced.t))
        history = out.history()
        history.rows = history_rows(p, forced, linear_r1)
        history.flush()
        files += ["history.csv", "history.h5"]
        seconds["forced"] = forced.seconds
        results.update({"max_radius": float(forced.r1.max()), "min_radius": float(forced.r1.min()),
                        "forced_steps": forced.steps, "forced_rejected_steps": forced.rejected})
        reference["linear_forced"] = {"max_radius": float(linear_r1.max()), "min_radius": float(linear_r1.min())}
        error["linear_forced"] = {key: relative_error(results[key] - r0, reference["linear_forced"][key] - r0)
                                  for key in ("max_radius", "min_radius") if reference["linear_forced"][key] != r0}
        log(f"  {forced.steps} steps ({forced.rejected} rejected), {forced.seconds:.2f} s: R_1 in "
            f"[{forced.r1.min() * 1e6:.6g}, {forced.r1.max() * 1e6:.6g}] um; linear [{linear_r1.min() * 1e6:.6g}, "
            f"{linear_r1.max() * 1e6:.6g}] um")

    free = dataclasses.replace(p, amplitude=0.0)
    x0 = st.decay_displacement
    end = st.decay_periods * 2 * math.pi / omega_0
    log(f"free decay: R_1(0) = R_o1 (1 + {x0:g}) at rest, {st.decay_periods:g} linear periods ({end * 1e6:.4g} us)")
    decay = integrate(free, end, x0, st.ode_tolerance, st.min_radius_ratio, "free decay")
    seconds["free_decay"] = decay.seconds
    x = decay.r1 / r0 - 1.0
    try:
        fit = damped_oscillation_fit(decay.t, x)
    except (ValueError, RuntimeError) as exc:
        raise StudyFailure(f"free decay: no damped oscillation could be fitted ({exc}); raise study.decay_periods") from None
    decay_history = out.history("free_decay")
    decay_history.rows = history_rows(free, decay, r0 * (1.0 + lc_shell.linear_response(free, decay.t, x0)))
    decay_history.flush()
    files += ["free_decay.csv", "free_decay.h5"]
    if forced is None:
        results.update({"max_radius": float(decay.r1.max()), "min_radius": float(decay.r1.min())})
    results.update({
        "equation": p.equation,
        "natural_frequency_hz": omega_0 / (2 * math.pi),
        "damped_frequency_hz": omega_d / (2 * math.pi),
        "damping_coefficient": gamma_d,
        "relaxation_time_s": lc_shell.relaxation_time(p),
        "equilibrium_gas_pressure_pa": lc_shell.equilibrium_gas_pressure(p),
        "nonlinear_small_amplitude_frequency_hz": fit["angular_frequency"] / (2 * math.pi),
        "free_decay_rate": fit["decay_rate"],
        "free_decay_fit_rms": fit["rms_residual"] / x0,
        "free_decay_steps": decay.steps,
    })
    reference["linear"] = {"damped_frequency_hz": omega_d / (2 * math.pi), "natural_frequency_hz": omega_0 / (2 * math.pi),
                           "decay_rate": gamma_d}
    error["linear"] = {
        "frequency_vs_damped": relative_error(fit["angular_frequency"], omega_d),
        "frequency_vs_natural": relative_error(fit["angular_frequency"], omega_0),
        "decay_rate": relative_error(fit["decay_rate"], gamma_d),
    }
    log(f"  {decay.steps} steps, {decay.seconds:.2f} s: fitted f = {fit['angular_frequency'] / (2 * math.pi) / 1e6:.6g} MHz "
        f"(linear damped {omega_d / (2 * math.pi) / 1e6:.6g}, error {error['linear']['frequency_vs_damped']:.2e}; "
        f"vs f_0 {error['linear']['frequency_vs_natural']:.2e}), decay rate {fit['decay_rate']:.6g} 1/s "
        f"(gamma_d {gamma_d:.6g}, error {error['linear']['decay_rate']:.2e})")
    if scene.output.plots and out.comm.rank == 0:
        files += lc_plots.rayleigh_plesset_plots(out.directory, p, forced, free, decay, fit)
    return {"converged": True, "dofs": 2, "results": results, "reference": reference, "error": error,
            "timings_s": seconds, "files": files}


STUDY = Study(
    name="rayleigh-plesset", models=("liquid-crystal",),
    effects=("ambient", "gas", "liquid", "surface_tension", "ultrasound"), validate=validate, run=run,
    plots=lc_plots.rayleigh_plesset_plots,
    fields=(
        field("study.equation", ("thesis", "corrected"), "", "thesis",
              doc="rayleigh-plesset: (4.44) as printed, or corrected (α_4 interface stress kept, splay force with the "
                  "sign of 4.35); see the README"),
        field("study.forcing_periods", float, "1", 15.0, gt(0), le(10000),
              doc="rayleigh-plesset: length of the forced run in periods 1/f of the ultrasound"),
        field("study.decay_displacement", float, "1", 1e-3, gt(0), le(0.5),
              doc="rayleigh-plesset: initial R_1/R_o1 − 1 of the unforced free-decay run"),
        field("study.decay_periods", float, "1", 10.0, ge(2), le(10000),
              doc="rayleigh-plesset: length of the free-decay run in linear natural periods 1/f_0"),
        field("study.ode_tolerance", float, "1", 1e-9, gt(0), le(1e-3),
              doc="rayleigh-plesset: local error tolerance of the adaptive PETSc TS, relative to R_o1 and R_o1 ω_0"),
        field("study.min_radius_ratio", float, "1", 0.05, gt(0), lt(1),
              doc="rayleigh-plesset: the run fails if R_1 falls below this fraction of R_o1 (the forcing collapses the bubble)"),
    ))
