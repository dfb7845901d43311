"""Volume-coupled (global) terms in the solvers: their scalars and their rank-one Jacobian parts.

A gas or liquid pressure depends on a volume, one number for the whole
shell, so its exact Jacobian is the sparse part plus a few dense rank-one
terms c b b^T (b the load vector of a unit pressure on a face). They are
kept as rank-one terms, never assembled: the operator is a shell matrix
(sparse part + low rank) and the preconditioner is the LU factorisation of
the sparse part, so GMRES converges in one iteration per rank-one term.
"""

from __future__ import annotations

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
