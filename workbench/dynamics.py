"""Elastodynamics rho_0 u_tt = Div P with PETSc TS generalised-alpha (TSALPHA2).

The residual is the sum of the declared terms (here the elastic energy and
inertia); TS calls I2Function/I2Jacobian, which assemble it with DOLFINx.
Time is in units of gamma = sqrt(rho_0 R_I^2 / mu).

The step is driven here, one ``TS.step`` at a time, so that every step is
checked (SNES reason, NaN, det F > 0) before it is recorded; a failed step
stops the run with the time reached, the reason, and what to try.

Factorisation reuse: with a fixed step the effective Jacobian K(u) + a_shift M
is dominated by a_shift M and changes little, so the LU factorisation is
lagged (``refactor_every`` Jacobian evaluations; PETSc's persistent lagged
preconditioner) and GMRES corrects for the difference. Newton still uses the
exact Jacobian, assembled every iteration; only the factorisation is old.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import ufl
from petsc4py import PETSc

from forms import residual
from forms.inertia import Inertia
from workbench import compat
from workbench.discretisation import Discretisation
from workbench.failures import StudyFailure
from workbench.nonlinear import KSP_REASONS, SNES_REASONS, NewtonSettings, QuadratureMin, Timings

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
    refactor_every: int = 0  # 0: refactorise at every Jacobian; N: reuse one LU for N Jacobians
    newton: NewtonSettings = field(default_factory=NewtonSettings)

    @property
    def lags_jacobian(self) -> bool:
        """Reuse is for fixed steps: the Jacobian's a_shift M changes with the step, so an adaptive run refactorises."""
        return self.refactor_every > 1 and not self.adaptive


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

    def __init__(self, disc: Discretisation, terms: tuple, settings: DynamicsSettings, timings: Timings):
        self.disc = disc
        self.settings = settings
        self.timings = timings
        V = disc.V
        self.u = disc.u
        self.velocity = compat.function(V, "velocity")
        self.acceleration = compat.function(V, "acceleration")
        self.inertia = Inertia(self.acceleration)
        self._shift_a = compat.constant(disc.shell.mesh, 1.0)
        start = time.perf_counter()
        form = residual((*terms, self.inertia), disc.ctx)
        du = ufl.TrialFunction(V)
        jacobian = ufl.derivative(form, self.u, du) + self._shift_a * ufl.derivative(form, self.acceleration, du)
        self._residual = compat.compile_form(form)
        self._jacobian = compat.compile_form(jacobian)
        self.kinetic = compat.compile_form(self.inertia.kinetic_energy(disc.ctx, self.velocity))
        self._det_F = QuadratureMin(ufl.det(disc.ctx.F), disc.shell.mesh, settings.newton.quadrature_degree)
        timings.compile += time.perf_counter() - start
        self._b = compat.create_vector(self._residual)
        self._A = compat.create_matrix(self._jacobian)
        self.ts = self._make_ts()

    def _make_ts(self) -> PETSc.TS:
        s = self.settings
        ts = PETSc.TS().create(self.disc.comm)
        prefix = f"workbench_ts_{id(self)}_"
        ts.setOptionsPrefix(prefix)
        options = PETSc.Options()
        options.setValue(f"{prefix}ts_alpha_radius", s.rho_inf)
        options.setValue(f"{prefix}ts_adapt_type", "basic" if s.adaptive else "none")
        options.setValue(f"{prefix}snes_linesearch_type", s.newton.line_search)
        if s.lags_jacobian:
            options.setValue(f"{prefix}snes_lag_jacobian", s.refactor_every)
            options.setValue(f"{prefix}snes_lag_jacobian_persists", True)
        ts.setType("alpha2")
        ts.setI2Function(self._assemble_residual, self._b)
        ts.setI2Jacobian(self._assemble_jacobian, self._A)
        ts.setTime(0.0)
        ts.setTimeStep(s.time_step)
        ts.setMaxTime(s.end_time)
        ts.setExactFinalTime(PETSc.TS.ExactFinalTime.MATCHSTEP)
        ts.setMaxSNESFailures(1 if not s.adaptive else 10)
        snes = ts.getSNES()
        snes.setTolerances(rtol=s.newton.rtol, atol=s.newton.atol, stol=0.0, max_it=s.newton.max_iterations)
        ts.setFromOptions()
        ksp = snes.getKSP()
        s.newton.linear_solver.configure(ksp)
        return ts

    def _sync(self, U: PETSc.Vec, V: PETSc.Vec, A: PETSc.Vec) -> None:
        for vec, function in ((U, self.u), (V, self.velocity), (A, self.acceleration)):
            vec.copy(function.vector)
            function.vector.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)

    def _assemble_residual(self, ts, t, U, V, A, F) -> None:
        start = time.perf_counter()
        self._sync(U, V, A)
        compat.assemble_residual(F, self._residual, self._jacobian, self.disc.bcs, U)
        self.timings.assemble_residual += time.perf_counter() - start
        self.timings.residual_evaluations += 1

    def _assemble_jacobian(self, ts, t, U, V, A, shift_v, shift_a, J, P) -> None:
        start = time.perf_counter()
        self._sync(U, V, A)
        self._shift_a.value = shift_a
        compat.assemble_jacobian(J, self._jacobian, self.disc.bcs)
        self.timings.assemble_jacobian += time.perf_counter() - start
        self.timings.jacobian_evaluations += 1

    def run(self, on_step: Callable[[StepState], None], describe_failure_hint: str = "") -> int:
        """Integrate from the current u at rest to end_time; returns the number of steps."""
        s = self.settings
        U = self.u.vector.copy()
        V = U.duplicate()
        V.set(0.0)
        self.velocity.vector.set(0.0)
        self.ts.setSolution2(U, V)
        if s.adaptive:
            scale = max(U.norm(PETSc.NormType.NORM_INFINITY), 1e-300)
            self.ts.setTolerances(rtol=s.tolerance, atol=s.tolerance * scale)
        step = 0
        t = 0.0
        while t < s.end_time * (1 - 1e-12):
            start = time.perf_counter()
            assembly_before = self.timings.assemble_residual + self.timings.assemble_jacobian
            snes = self.ts.getSNES()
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
            step += 1
            t = self.ts.getTime()
            elapsed = time.perf_counter() - start
            self.timings.solve += elapsed - (self.timings.assemble_residual + self.timings.assemble_jacobian - assembly_before)
            on_step(StepState(step, t, snes.getIterationNumber(), snes.getLinearSolveIterations(), min_det, elapsed))
        return step
