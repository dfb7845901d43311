"""Volume-coupled (global) terms in the solvers: their scalars and their rank-one Jacobian parts.

A gas or liquid pressure depends on a volume, one number for the whole
shell, so its exact Jacobian is the sparse part plus a few dense rank-one
terms c b b^T (b the load vector of a unit pressure on a face). They are
kept as rank-one terms, never assembled: the operator is a shell matrix
(sparse part + low rank). A Newton solve of the inflation preconditions GMRES
by the LU factorisation of the sparse part (one iteration per rank-one term);
the time steps and the modes' shift-invert, where the liquid's shapes add one
term per harmonic, invert it exactly by the Woodbury identity on that
factorisation (WoodburyInverse).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.linalg
from petsc4py import PETSc

from forms.volume import unit_pressure_load
from workbench.fem import compat

# GMRES on (sparse + rank k) preconditioned by LU(sparse) converges in k + 1 iterations in exact
# arithmetic; the tolerance makes the linear solve as exact as the direct one it replaces.
_KSP_RTOL = 1e-12


class GlobalCoupling:
    """The volume-coupled terms among ``terms``: assemble their scalars, update them, give their rank-one parts."""

    def __init__(self, terms: tuple, disc):
        self.terms = [term for term in terms if hasattr(term, "scalars")]
        self._comm = disc.comm
        self._bcs = disc.bcs
        self._scalars = {name: compat.compile_form(form)
                         for term in self.terms for name, form in term.scalars(disc.ctx).items()}
        groups = sorted({term.group for term in self.terms})
        self._loads = {group: compat.compile_form(unit_pressure_load(disc.ctx, group)) for group in groups}
        self.values: dict[str, float] = {}

    def __bool__(self) -> bool:
        return bool(self.terms)

    def update(self, time: float = 0.0) -> dict[str, float]:
        """Assemble the global scalars from the current fields and set the terms' pressures."""
        self.values = {name: compat.assemble_scalar(form, self._comm) for name, form in self._scalars.items()}
        for term in self.terms:
            term.update(self.values, time)
        return self.values

    def _vectors(self, pairs: list[tuple[float, str]]) -> list[tuple[float, PETSc.Vec]]:
        vectors = {}
        for _, group in pairs:
            if group not in vectors:
                vectors[group] = compat.assemble_vector(self._loads[group])
                compat.zero_dirichlet_rows(vectors[group], self._bcs)
        return [(c, vectors[group]) for c, group in pairs]

    def rank_one(self, stiffness: float = 1.0, damping: float = 0.0, mass: float = 0.0) -> list[tuple[float, PETSc.Vec]]:
        """(c, b) pairs of  stiffness K_r + damping C_r + mass M_r  at the current values (call update first)."""
        pairs = []
        for term in self.terms:
            for factor, parts in ((stiffness, term.stiffness_rank_one), (damping, term.damping_rank_one),
                                  (mass, term.mass_rank_one)):
                if factor:
                    pairs += [(factor * c, group) for c, group in parts(self.values)]
        return self._vectors(pairs)


class LowRankOperator:
    """Python context of a shell matrix A + sum c_k b_k b_k^T (A sparse, assembled elsewhere)."""

    def __init__(self, A: PETSc.Mat):
        self.A = A
        self.pairs: list[tuple[float, PETSc.Vec]] = []

    def mult(self, mat: PETSc.Mat, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self.A.mult(x, y)
        for c, b in self.pairs:
            y.axpy(c * b.dot(x), b)

    def as_matrix(self) -> PETSc.Mat:
        """The shell matrix of this operator."""
        M = PETSc.Mat().createPython(self.A.getSizes(), self, comm=self.A.getComm())
        M.setUp()
        return M


def configure_low_rank_ksp(ksp: PETSc.KSP, linear_solver) -> None:
    """GMRES on the shell operator, preconditioned by the scene's direct solve of the sparse part."""
    linear_solver.configure(ksp)
    ksp.setType("gmres")
    ksp.setTolerances(rtol=_KSP_RTOL, atol=0.0, max_it=50)


class WoodburyInverse:
    """PC context: (A + sum_k d_k b_k b_k^T)^-1 by the Woodbury identity on a direct factorisation of A, exact in
    one application. Set-up: Z = A^-1 B (one solve with k right-hand sides) and the k x k matrix D^-1 + B^T Z; each
    application: one solve, the k products B^T y and a k x k solve. B and Z are kept as dense arrays of this
    rank's entries, their products summed over the ranks. (GMRES preconditioned by the factorisation of A alone,
    exact in k + 1 iterations in exact arithmetic, stalls when the terms are large, as the liquid's added mass
    is: 46 times the shell's own for the breathing motion.)

    ``configure(ksp)`` makes ``ksp`` a direct solve of A. With ``pairs`` a list the factorisation is made here,
    once; with ``pairs`` a callable (giving the current pairs), PETSc's set-up of the PC, whenever A has changed,
    refactors A and takes the pairs then."""

    def __init__(self, A: PETSc.Mat, configure: Callable[[PETSc.KSP], None], pairs):
        self.comm = A.getComm().tompi4py()
        self.ksp = PETSc.KSP().create(A.getComm())
        self.ksp.setOperators(A)
        configure(self.ksp)
        self.B = None
        self._pairs = pairs
        if not callable(pairs):
            self._factor(pairs)

    def _factor(self, pairs: list[tuple[float, PETSc.Vec]]) -> None:
        self.ksp.setUp()
        pairs = [(d, b) for d, b in pairs if d != 0.0]
        self.B = np.column_stack([b.getArray(readonly=True) for _, b in pairs]) if pairs else None
        if pairs:
            self.Z = self._solve_columns([b for _, b in pairs])
            capacitance = np.diag([1.0 / d for d, _ in pairs]) + self.comm.allreduce(self.B.T @ self.Z)
            self.factor = scipy.linalg.lu_factor(capacitance)

    def _solve_columns(self, vectors: list[PETSc.Vec]) -> np.ndarray:
        """A^-1 [b_1 ... b_k] as this rank's rows: one multi-right-hand-side solve of the factorisation (a direct
        solver), else one solve a column."""
        pc = self.ksp.getPC()
        if self.ksp.getType() == "preonly" and pc.getType() in ("lu", "cholesky"):
            sizes = (vectors[0].getSizes(), (None, len(vectors)))
            B = PETSc.Mat().createDense(sizes, array=np.asfortranarray(self.B), comm=self.ksp.getComm())
            X = B.duplicate()
            pc.getFactorMatrix().matSolve(B, X)
            columns = X.getDenseArray().copy()
            B.destroy()
            X.destroy()
            return columns
        z = vectors[0].duplicate()
        columns = []
        for b in vectors:
            self.ksp.solve(b, z)
            columns.append(z.getArray(readonly=True).copy())
        z.destroy()
        return np.column_stack(columns)

    def setUp(self, pc: PETSc.PC) -> None:
        if callable(self._pairs):
            self._factor(self._pairs())

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self.ksp.solve(x, y)
        if self.B is not None:
            values = y.getArray()
            values -= self.Z @ scipy.linalg.lu_solve(self.factor, self.comm.allreduce(self.B.T @ values))

    def destroy(self, pc: PETSc.PC | None = None) -> None:
        self.ksp.destroy()
