"""Elastodynamics rho_0 u_tt = Div P with PETSc TS generalised-alpha (TSALPHA2).

The residual is the sum of the declared terms (here the elastic energy and
inertia); TS calls I2Function/I2Jacobian, which assemble it with DOLFINx.
Time is in units of gamma = sqrt(rho_0 R_I^2 / mu).

The step is driven here, one ``TS.step`` at a time, so that every step is
checked (SNES reason, NaN, det F > 0) before it is recorded; a failed step
stops the run with the time reached, the reason, and what to try.

Checkpoints (opt-in, ``run(track=True)`` and ``run(resume=...)``): TSALPHA2
keeps the acceleration internally and a fresh TS starts by estimating it
(two backward-Euler half steps), so a restart from u and u_t alone would
drift (1e-4 in a few steps). The acceleration is therefore tracked here:
the first step's is TS's own estimate, rebuilt from the velocities of its
two half steps, later ones follow from the generalised-alpha update. On a
restart the half steps are given the residual u_tt = a_saved / 2 (with the
physical Jacobian), whose backward difference is exactly a_saved: the
resumed steps then repeat the uninterrupted ones to round-off when Newton is
solved to round-off (``step_tolerance`` 0), and to that tolerance otherwise
(the resumed run's Jacobians are built at other iterates).

Each step's Newton solve stops once the error estimated from the residual's
contraction, rho / (1 - rho) |du| with rho = |F_k| / |F_k-1|, is below
``step_tolerance`` of the displacement |u| (the test of implicit Runge-Kutta
codes, Hairer & Wanner IV.8): the integrator's own error per step is orders of
magnitude larger, and iterations past it change no reported digit (the study
is in benchmarks/collapse.py). It starts from TS's own guess, u at the start
of the step: extrapolations from u_t and u_tt start further away, since the
unresolved thickness modes carry large, rapidly turning velocities and
accelerations.

Factorisation reuse: with a fixed step the effective Jacobian K(u) + a_shift M
is dominated by a_shift M and changes little, so one Jacobian and its LU
factorisation serve many Newton iterations across steps (modified Newton: a
few more iterations, each without an assembly or a factorisation). The
Jacobian callback leaves the matrix untouched, and PETSc then keeps its
factorisation, until the matrix has served ``refactor_every`` iterations,
the residual contracts by less than ``REFRESH_RATE`` in an iteration, or the
shift changes (TS's start-up half steps, then the first step's own solve).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import ufl
from petsc4py import PETSc
from ufl.algorithms import expand_derivatives

from forms import residual
from forms.inertia import Inertia
from workbench.core.failures import StudyFailure
from workbench.fem import compat
from workbench.fem.coupling import GlobalCoupling, LowRankOperator, WoodburyInverse
from workbench.fem.discretisation import Discretisation
from workbench.fem.liquid_shapes import ShapeLoading
from workbench.solvers.newton import KSP_REASONS, SNES_REASONS, NewtonSettings, QuadratureMin, Timings
from workbench.solvers.prefixes import unique_prefix

TS_REASONS = {getattr(PETSc.TS.ConvergedReason, n): n for n in dir(PETSc.TS.ConvergedReason) if n.isupper()}


class DynamicsError(StudyFailure):
    """A time step failed; the message says when, why, and what to try."""


@dataclass(frozen=True)
class DynamicsSettings:
    time_step: float  # nondimensional
    end_time: float  # nondimensional
    rho_inf: float = 0.9  # spectral radius at infinite frequency of generalised-alpha
    adaptive: bool = False
    tolerance: float = 1e-4  # adaptive only: TSAdapt's local error tolerance, relative to the initial displacement
    refactor_every: int = 0  # 0 or 1: a Jacobian every Newton iteration; N: one serves at most N iterations
    step_tolerance: float = 0.0  # Newton stops at an estimated error below this fraction of |u| (0: rtol, atol)
    newton: NewtonSettings = field(default_factory=NewtonSettings)

    @property
    def lags_jacobian(self) -> bool:
        """Reuse is for fixed steps: the Jacobian's a_shift M changes with the step, so an adaptive run refactorises."""
        return self.refactor_every > 1 and not self.adaptive


@dataclass(frozen=True)
class DynamicsState:
    """What restarts TSALPHA2 exactly: this rank's owned u, u_t, u_tt (nondimensional), time, step and time step."""

    step: int
    time: float
    time_step: float
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray


def alpha_parameters(rho_inf: float) -> tuple[float, float, float, float]:
    """(alpha_m, alpha_f, gamma, beta) of generalised-alpha for spectral radius rho_inf (PETSc's TSAlpha2SetRadius)."""
    alpha_m = (2 - rho_inf) / (1 + rho_inf)
    alpha_f = 1 / (1 + rho_inf)
    return alpha_m, alpha_f, 0.5 + alpha_m - alpha_f, 0.25 * (1 + alpha_m - alpha_f) ** 2


#: A reused Jacobian is replaced once the Newton residual contracts by less than this factor in an iteration.
REFRESH_RATE = 0.5

#: The smallest rho_inf of checkpoints: at 0 the step's stage time is the end of TS's start-up half steps, so the
#: calls of the two cannot be told apart.
MIN_TRACKED_RHO_INF = 1e-3


class StartupPhases:
    """Which solve of a first step a residual call at stage time t belongs to: TSALPHA2 starts with two
    backward-Euler half steps, at t0 + dt/2 ("half1") and t0 + dt ("half2"), then solves the step itself at
    t0 + alpha_f dt ("step"), alpha_f in [1/2, 1): a call at t0 + dt starts the second half step, the next
    call at another time the step."""

    def __init__(self, t0: float, dt: float):
        self.t0, self.dt = t0, dt
        self.phase = "half1"

    def advance(self, t: float) -> str:
        at_end = abs(t - (self.t0 + self.dt)) < 1e-9 * self.dt
        if self.phase == "half1" and at_end:
            self.phase = "half2"
        elif self.phase == "half2" and not at_end:
            self.phase = "step"
        return self.phase


@dataclass(frozen=True)
class StepState:
    """What a monitor sees after an accepted step."""

    step: int
    time: float
    newton_iterations: int
    linear_iterations: int
    min_det_F: float
    seconds: float


class Elastodynamics:
    """TSALPHA2 on the declared terms plus inertia, from a given displacement at rest."""

    def __init__(self, disc: Discretisation, terms: tuple, settings: DynamicsSettings, timings: Timings,
                 rate_terms: Callable[[object, object], tuple] | None = None,
                 added_mass: ShapeLoading | None = None):
        """``rate_terms(velocity, acceleration)`` builds the terms that need u_t or u_tt (liquid, viscosity).

        Volume-coupled terms among them (gas, liquid; workbench.fem.coupling) are
        updated before each residual and add their rank-one parts to the
        Jacobian. ``added_mass``: the liquid's load on the shapes that no form
        carries (workbench.fem.liquid_shapes.ShapeLoading, rank one per
        harmonic b): the residual gains sum (m b.u_tt + d b.u_t + k b.u) b with
        the coefficients of the breathing motion at the step.
        With either, the Jacobian is the sparse matrix plus those rank-one
        terms, solved exactly by the Woodbury identity on the sparse part's
        factorisation (workbench.fem.coupling.WoodburyInverse)."""
        self.disc = disc
        self.settings = settings
        self.timings = timings
        V = disc.V
        self.u = disc.u
        self.velocity = compat.function(V, "velocity")
        self.acceleration = compat.function(V, "acceleration")
        self.inertia = Inertia(self.acceleration)
        self._shift_a = compat.constant(disc.shell.mesh, 1.0)
        self._shift_v = compat.constant(disc.shell.mesh, 0.0)
        start = time.perf_counter()
        self.terms = (*terms, *(rate_terms(self.velocity, self.acceleration) if rate_terms else ()), self.inertia)
        form = residual(self.terms, disc.ctx)
        du = ufl.TrialFunction(V)
        jacobian = ufl.derivative(form, self.u, du) + self._shift_a * ufl.derivative(form, self.acceleration, du)
        viscous = expand_derivatives(ufl.derivative(form, self.velocity, du))
        if not viscous.empty():
            jacobian += self._shift_v * viscous
        self.coupling = GlobalCoupling(self.terms, disc)
        self.added_mass = added_mass
        # the shapes' part of the residual, sum (m b.u_tt + d b.u_t + k b.u) b, as two dense products, one reduction
        self._added_B = np.column_stack([b.getArray(readonly=True) for _, b in added_mass.pairs]) if added_mass else None
        self._residual = compat.compile_form(form)
        self._jacobian = compat.compile_form(jacobian)
        self.kinetic = compat.compile_form(self.inertia.kinetic_energy(disc.ctx, self.velocity))
        self._det_F = QuadratureMin(ufl.det(disc.ctx.F), disc.shell.mesh, settings.newton.quadrature_degree)
        timings.compile += time.perf_counter() - start
        self._b = compat.create_vector(self._residual)
        self._A = compat.create_matrix(self._jacobian)
        self._start_acceleration = None  # set while a resumed run's start-up half steps are solved
        self._previous_f_norm = 0.0  # the residual norm of the last Newton iteration
        self._solves = 0  # SNES solves in the current TS step
        self._refresh = True  # assemble the Jacobian at the next Newton iteration
        self._age = 0  # Newton iterations the current Jacobian has served
        self._phases = None  # StartupPhases of a tracked first step
        self._half_velocities = {}  # the velocities of TS's start-up half steps of a fresh tracked run
        self.acceleration_state = None  # u_tt of the last step, when tracked
        self.ts = self._make_ts()

    def _make_ts(self) -> PETSc.TS:
        s = self.settings
        ts = PETSc.TS().create(self.disc.comm)
        prefix = unique_prefix("ts")
        ts.setOptionsPrefix(prefix)
        options = PETSc.Options()
        options.setValue(f"{prefix}ts_alpha_radius", s.rho_inf)
        options.setValue(f"{prefix}ts_adapt_type", "basic" if s.adaptive else "none")
        options.setValue(f"{prefix}snes_linesearch_type", s.newton.line_search)
        ts.setType("alpha2")
        ts.setI2Function(self._assemble_residual, self._b)
        if self._low_rank:
            self._operator = LowRankOperator(self._A)
            ts.setI2Jacobian(self._assemble_jacobian, self._operator.as_matrix(), self._A)
        else:
            ts.setI2Jacobian(self._assemble_jacobian, self._A)
        ts.setTime(0.0)
        ts.setTimeStep(s.time_step)
        ts.setMaxTime(s.end_time)
        ts.setExactFinalTime(PETSc.TS.ExactFinalTime.MATCHSTEP)
        ts.setMaxSNESFailures(1 if not s.adaptive else 10)
        snes = ts.getSNES()
        snes.setTolerances(rtol=s.newton.rtol, atol=s.newton.atol, stol=0.0, max_it=s.newton.max_iterations)
        snes.setInitialGuess(self._start_solve)
        if s.step_tolerance > 0:
            snes.setConvergenceTest(self._converged)
        ts.setFromOptions()
        ksp = snes.getKSP()
        if self._low_rank:
            self._configure_woodbury(ksp)
        else:
            symmetric = all(getattr(term, "symmetric_tangent", False) for term in self.terms)
            if symmetric:
                self._A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
            s.newton.linear_solver.configure(ksp, self.u.function_space, self.disc.bcs, symmetric=symmetric)
        return ts

    @property
    def _low_rank(self) -> bool:
        return bool(self.coupling) or self.added_mass is not None

    def _configure_woodbury(self, ksp: PETSc.KSP) -> None:
        """The Jacobian's inverse by Woodbury on the scene's solver of the sparse part: exact in one application
        for a direct solver (preonly), a preconditioner of GMRES on the whole operator for an iterative one."""
        solver = self.settings.newton.linear_solver
        direct = solver.name in ("mumps", "superlu_dist")
        self._inverse = WoodburyInverse(self._A, lambda inner: solver.configure(inner, self.u.function_space, self.disc.bcs),
                                        lambda: self._operator.pairs)
        ksp.setType("preonly" if direct else "gmres")
        if not direct:
            ksp.setTolerances(rtol=solver.rtol, atol=0.0, max_it=50)
        ksp.getPC().setType(PETSc.PC.Type.PYTHON)
        ksp.getPC().setPythonContext(self._inverse)

    def _start_solve(self, snes, X: PETSc.Vec) -> None:
        """Before each SNES solve: a new Jacobian where the shift changes, at TS's two start-up half steps of
        the first step and at that step's own (third) solve."""
        self._solves += 1
        if self.ts.getStepNumber() == 0 and self._solves in (1, 3):
            self._refresh = True

    def _converged(self, snes, iteration: int, norms: tuple[float, float, float]) -> int:
        """SNES convergence test: the error estimate rho / (1 - rho) |du| against step_tolerance |u|, rho the
        residual's contraction in the last iteration."""
        reasons = PETSc.SNES.ConvergedReason
        x_norm, step_norm, f_norm = norms
        previous, self._previous_f_norm = self._previous_f_norm, f_norm
        if not np.isfinite(f_norm):
            return reasons.DIVERGED_FNORM_NAN
        if f_norm < self.settings.newton.atol:
            return reasons.CONVERGED_FNORM_ABS
        if iteration == 0:
            return reasons.ITERATING
        rate = f_norm / previous
        if rate < 1 and rate / (1 - rate) * step_norm <= self.settings.step_tolerance * x_norm:
            return reasons.CONVERGED_SNORM_RELATIVE
        if rate > REFRESH_RATE:
            self._refresh = True
        if iteration >= self.settings.newton.max_iterations:
            return reasons.DIVERGED_MAX_IT
        return reasons.ITERATING

    def _sync(self, U: PETSc.Vec, V: PETSc.Vec, A: PETSc.Vec) -> None:
        for vec, function in ((U, self.u), (V, self.velocity), (A, self.acceleration)):
            vec.copy(function.vector)
            function.vector.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)

    def _assemble_residual(self, ts, t, U, V, A, F) -> None:
        if self._phases is not None and self._phases.advance(t) != "step":
            if self._start_acceleration is not None:
                self._startup_residual(A, F)
                return
            self._half_velocities[self._phases.phase] = V.copy()  # alpha_f = 1 there: V is the half step's u_t
        start = time.perf_counter()
        self._sync(U, V, A)
        if self.coupling:
            self.coupling.update(t)
        compat.assemble_residual(F, self._residual, self._jacobian, self.disc.bcs, U)
        if self._added_B is not None:
            states = np.column_stack([X.getArray(readonly=True) for X in (A, V, U)])
            b_a, b_v, b_u = self.disc.comm.allreduce(self._added_B.T @ states).T
            mass, damping, stiffness = self.added_mass.factors(self.coupling.values if self.coupling else None)
            F.getArray()[:] += self._added_B @ (mass * b_a + damping * b_v + stiffness * b_u)
        self.timings.assemble_residual += time.perf_counter() - start
        self.timings.residual_evaluations += 1

    def _assemble_jacobian(self, ts, t, U, V, A, shift_v, shift_a, J, P) -> None:
        if self._start_acceleration is not None and self._phases.phase != "step":
            return  # the start-up half steps keep the Jacobian assembled for them in _resume
        self._age += 1
        if self.settings.lags_jacobian and not self._refresh and self._age < self.settings.refactor_every:
            return  # modified Newton: the matrix is unchanged, so PETSc keeps its factorisation
        self._refresh, self._age = False, 0
        start = time.perf_counter()
        self._sync(U, V, A)
        self._shift_a.value = shift_a
        self._shift_v.value = shift_v
        compat.assemble_jacobian(P, self._jacobian, self.disc.bcs)
        if self._low_rank:
            if self.coupling:
                self.coupling.update(t)
            self._operator.pairs = self.coupling.rank_one(stiffness=1.0, damping=shift_v, mass=shift_a)
            if self.added_mass is not None:
                mass, damping, stiffness = self.added_mass.factors(self.coupling.values if self.coupling else None)
                self._operator.pairs += [(shift_a * m + shift_v * d + k, b) for m, d, k, (_, b)
                                         in zip(mass, damping, stiffness, self.added_mass.pairs)]
        self.timings.assemble_jacobian += time.perf_counter() - start
        self.timings.jacobian_evaluations += 1

    def _startup_residual(self, A: PETSc.Vec, F: PETSc.Vec) -> None:
        """Residual of a resumed run's two start-up half steps: J (u_tt - a_saved / 2) / shift, linear, so one
        Newton iteration each; their backward-difference acceleration is then a_saved exactly."""
        work = A.copy()
        work.axpy(-0.5, self._start_acceleration)
        work.scale(1.0 / self._startup_shift)
        self._A.mult(work, F)

    def _resume(self, state: DynamicsState, U: PETSc.Vec, V: PETSc.Vec) -> None:
        """Load ``state`` into U, V and the tracked acceleration; prepare the exact start-up of the first step."""
        U.array[:] = state.u
        V.array[:] = state.v
        self.acceleration_state = U.duplicate()
        self.acceleration_state.array[:] = state.a
        self._start_acceleration = self.acceleration_state.copy()
        self._startup_shift = 8.0 / state.time_step ** 2  # backward Euler on half steps: 2 / (dt / 2)^2
        self._sync(U, V, self.acceleration_state)
        self._shift_a.value = self._startup_shift
        compat.assemble_jacobian(self._A, self._jacobian, self.disc.bcs)
        if self._low_rank:
            self._operator.pairs = []  # the start-up operator is the sparse part alone, as in _startup_residual
        self.ts.setTimeStep(state.time_step)

    def _track(self, previous: tuple[PETSc.Vec, PETSc.Vec], U: PETSc.Vec, V: PETSc.Vec, h: float) -> None:
        """The acceleration after a step of size h from the generalised-alpha update (previous = u, u_t before it):
        u_t1 = u_t0 + h ((1 - gamma) a0 + gamma a1), a0 of the first step being TS's start-up estimate."""
        gamma = alpha_parameters(self.settings.rho_inf)[2]
        X0, V0 = previous
        dV = V.copy()
        dV.axpy(-1.0, V0)
        dV.scale(1.0 / h)
        if self.acceleration_state is None:  # TS's start-up estimate: (-3 v0 + 4 v_half1 - v_half2) / (h / 2)
            self.acceleration_state = V0.copy()
            self.acceleration_state.scale(-3.0)
            self.acceleration_state.axpy(4.0, self._half_velocities.pop("half1"))
            self.acceleration_state.axpy(-1.0, self._half_velocities.pop("half2"))
            self.acceleration_state.scale(2.0 / h)
        dV.axpy(-(1 - gamma), self.acceleration_state)
        dV.scale(1.0 / gamma)
        self.acceleration_state = dV
        U.copy(X0)
        V.copy(V0)

    def state(self) -> DynamicsState:
        """The state after the last step (needs ``run(track=True)`` or a resumed run)."""
        return DynamicsState(step=self._step, time=self._time, time_step=self.ts.getTimeStep(),
                             u=self.u.vector.array.copy(), v=self.velocity.vector.array.copy(),
                             a=self.acceleration_state.array.copy())

    def run(self, on_step: Callable[[StepState], None], describe_failure_hint: str = "",
            resume: DynamicsState | None = None, track: bool = False, velocity: np.ndarray | None = None) -> int:
        """Integrate to end_time from the current u at rest (or at the owned values ``velocity`` of u_t), or from
        ``resume``; returns the last step number.

        ``track`` keeps the acceleration for ``state()`` (checkpoints; fixed steps, rho_inf >= 1e-3).
        """
        s = self.settings
        U = self.u.vector.copy()
        V = U.duplicate()
        V.set(0.0)
        if velocity is not None:
            V.array[:] = velocity
        step, t = 0, 0.0
        if resume is not None:
            self._resume(resume, U, V)
            step, t = resume.step, resume.time
        track = track or resume is not None
        V.copy(self.velocity.vector)
        self.ts.setSolution2(U, V)
        self.ts.setTime(t)
        previous = (U.copy(), V.copy()) if track else None
        self._phases = StartupPhases(t, s.time_step) if track else None
        if s.adaptive:
            scale = max(U.norm(PETSc.NormType.NORM_INFINITY), 1e-300)
            self.ts.setTolerances(rtol=s.tolerance, atol=s.tolerance * scale)
        while t < s.end_time * (1 - 1e-12):
            start = time.perf_counter()
            assembly_before = self.timings.assemble_residual + self.timings.assemble_jacobian
            snes = self.ts.getSNES()
            self._solves = 0
            try:
                self.ts.step()
                failure = None
            except PETSc.Error as error:
                failure = f"PETSc error {error.ierr} in the step"
            snes_reason = snes.getConvergedReason()
            if snes_reason <= 0:
                failure = f"SNES {SNES_REASONS.get(snes_reason, snes_reason)} after {snes.getIterationNumber()} iterations"
            if failure is not None and snes_reason == PETSc.SNES.ConvergedReason.DIVERGED_LINEAR_SOLVE:
                failure += f" (KSP {KSP_REASONS.get(snes.getKSP().getConvergedReason())})"
            U, V = self.ts.getSolution2()
            U.copy(self.u.vector)
            V.copy(self.velocity.vector)
            compat.scatter_forward(self.u)
            compat.scatter_forward(self.velocity)
            min_det = self._det_F.evaluate()
            if failure is None and not (np.isfinite(U.norm()) and min_det > 0):
                failure = f"det F = {min_det:.3g} (or a non-finite displacement)"
            if failure is not None:
                raise DynamicsError(
                    f"the time step from t = {t:.6g} (step {step + 1}) failed: {failure}. Nothing after "
                    f"t = {t:.6g} is written. Try a smaller study.time_step (or more study.steps_per_period), "
                    f"study.rho_inf < 1 to damp unresolved modes, a smaller study.refactor_every, or study.time_adapt = \"basic\""
                    + (f"; {describe_failure_hint}" if describe_failure_hint else "")
                )
            self._phases = None
            self._start_acceleration = None
            if track:
                self._track(previous, U, V, self.ts.getTime() - t)
            step += 1
            t = self.ts.getTime()
            self._step, self._time = step, t
            elapsed = time.perf_counter() - start
            self.timings.solve += elapsed - (self.timings.assemble_residual + self.timings.assemble_jacobian - assembly_before)
            on_step(StepState(step, t, snes.getIterationNumber(), snes.getLinearSolveIterations(), min_det, elapsed))
        return step
