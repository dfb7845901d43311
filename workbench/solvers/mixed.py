"""The mixed displacement-pressure formulation (forms/incompressible.py) for nu near 1/2.

``solver.formulation = "auto"`` resolves to ``"mixed"`` for nu >= MIXED_FROM_POISSON
and to ``"displacement"`` below it (workbench.core.formulation), so the headline nu = 0.48 cases keep the
displacement formulation and their numbers. The pressure lives in
PRESSURE_ELEMENT (with P2 displacements the Taylor-Hood pair, inf-sup stable);
the unknowns are solved as one block system [u, s] (DOLFINx block assembly,
a direct LU of the indefinite matrix). The displacement stays its own Function on the vector space, so the
measures, field writers and mode classifier work on it unchanged.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import ufl
from petsc4py import PETSc

from forms import residual
from forms.incompressible import MixedNeoHookean
from forms.inertia import Inertia
from workbench.fem import compat
from workbench.solvers.newton import NewtonSettings, NewtonSolver, QuadratureMin, SolveReport, Timings, newton_snes
from workbench.solvers.prefixes import unique_prefix

#: auto: the mixed form from this Poisson ratio up (beta >= 49.5); README "Near-incompressible shells".
MIXED_FROM_POISSON = 0.495
#: (family, degree) of the pressure space: P2/P1 Taylor-Hood. One element through a thin shell, its P1 pressure is
#: linear through the thickness, as in bending; a P0 pressure drops that part of the volumetric energy and makes
#: bending too soft (measured: n = 8 spheroidal mode 4.5e-2 low at nu = 0.48, against 1.3e-3 with P1).
PRESSURE_ELEMENT = ("Lagrange", 1)


@dataclass
class PressureField:
    """The pressure unknown s = ln q of the mixed form, on its own space."""

    Q: object  # dolfinx.fem.FunctionSpace
    s: object  # dolfinx.fem.Function
    element: str  # family and degree, e.g. "Lagrange1"

    @property
    def dofs(self) -> int:
        return compat.global_size(self.Q)


def pressure_field(mesh) -> PressureField:
    """The PRESSURE_ELEMENT space and s = 0 (q = 1: the stress-free state)."""
    Q = compat.scalar_space(mesh, *PRESSURE_ELEMENT)
    family, degree = PRESSURE_ELEMENT
    return PressureField(Q, compat.function(Q, "log_pressure"), f"{family}{degree}")


def material(beta: float, pressure: PressureField) -> MixedNeoHookean:
    return MixedNeoHookean(beta, pressure.s, ufl.TestFunction(pressure.Q))


def block_forms(terms: tuple, ctx, material: MixedNeoHookean) -> list:
    """The residual blocks [displacement equation of all terms, pressure equation]."""
    return [residual(terms, ctx), material.constraint(ctx)]


def block_derivatives(forms: list, fields: list) -> list:
    """d form_i / d field_j for every block, in trial functions of the fields' spaces."""
    return [[ufl.derivative(form, f, ufl.TrialFunction(f.function_space)) for f in fields] for form in forms]


class MixedNewtonSolver(NewtonSolver):
    """SNES Newton on the block system of (u, s); a failed solve leaves s where it started.

    The caller (workbench.solvers.continuation.step_load) restores u to the last
    converged state after a failure, so a retried step starts from a converged
    (u, s) pair.
    """

    def __init__(self, forms: list, u, pressure: PressureField, bcs: list, settings: NewtonSettings, timings: Timings):
        self.u, self.s = u, pressure.s
        self.coupling = None
        self.bcs = bcs
        self.settings = settings
        self.timings = timings
        start = time.perf_counter()
        fields = [u, self.s]
        self._residuals = [compat.compile_form(form) for form in forms]
        self._jacobians = [[compat.compile_form(form) for form in row] for row in block_derivatives(forms, fields)]
        self._det_F = QuadratureMin(ufl.det(ufl.Identity(3) + ufl.grad(u)), u.function_space.mesh, settings.quadrature_degree)
        timings.compile += time.perf_counter() - start
        self._b = compat.create_vector_block(self._residuals)
        self._A = compat.create_matrix_block(self._jacobians)
        self._x = self._b.duplicate()
        self.snes = newton_snes(u.function_space.mesh.comm, settings, unique_prefix("mixed_newton"))
        self.snes.setFunction(self._assemble_residual, self._b)
        self.snes.setJacobian(self._assemble_jacobian, self._A)
        self.snes.setFromOptions()
        settings.linear_solver.configure(self.snes.getKSP())

    def _fields_to_vector(self, x) -> None:
        compat.functions_to_block([self.u, self.s], x)

    def _vector_to_fields(self, x) -> None:
        compat.block_to_functions(x, [self.u, self.s])

    def _assemble_residual(self, snes, x, b) -> None:
        start = time.perf_counter()
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        self._vector_to_fields(x)
        compat.assemble_residual_block(b, self._residuals, self._jacobians, self.bcs, x)
        self.timings.assemble_residual += time.perf_counter() - start
        self.timings.residual_evaluations += 1

    def _assemble_jacobian(self, snes, x, A, P) -> None:
        start = time.perf_counter()
        compat.assemble_matrix_block(P, self._jacobians, self.bcs)
        self.timings.assemble_jacobian += time.perf_counter() - start
        self.timings.jacobian_evaluations += 1

    def solve(self) -> SolveReport:
        """One Newton solve from the current (u, s); on failure s goes back to its starting value."""
        start = self.s.vector.copy()
        report = super().solve()
        if not report.converged:
            start.copy(self.s.vector)
            compat.scatter_forward(self.s)
        return report


def modal_matrices(disc, pressure: PressureField, terms: tuple, material: MixedNeoHookean, bcs: list) -> tuple:
    """(K, M) block matrices of a modal problem about the current (u, s): K the tangent of both equations, M the
    displacement mass (zero pressure block: the pressure carries no inertia, so its modes are at infinity)."""
    fields = [disc.u, pressure.s]
    K = block_derivatives(block_forms(terms, disc.ctx, material), fields)
    acceleration = compat.function(disc.V, "acceleration")
    du, dp = ufl.TrialFunction(disc.V), ufl.TrialFunction(pressure.Q)
    zero = compat.constant(disc.shell.mesh, 0.0)
    M = [[ufl.derivative(Inertia(acceleration).residual(disc.ctx), acceleration, du), None],
         [None, zero * dp * material.q * disc.ctx.dx]]
    matrices = []
    for forms, diagonal in ((K, 1.0), (M, 0.0)):
        compiled = [[None if form is None else compat.compile_form(form) for form in row] for row in forms]
        A = compat.create_matrix_block(compiled)
        compat.assemble_matrix_block(A, compiled, bcs, diagonal=diagonal)
        matrices.append(A)
    return tuple(matrices)


def displacement_modes(pairs: list, disc) -> list:
    """The eigenpairs with their vectors cut to the displacement block (for the classifier and the writers)."""
    return [replace(pair, vector=compat.first_block(pair.vector, disc.u)) for pair in pairs]
