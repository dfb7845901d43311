"""Generalised eigenproblems K phi = omega^2 M phi with SLEPc (Krylov-Schur, shift-invert).

The shift sigma is always a positive target omega^2: a free shell's six
rigid-body modes make K singular, so sigma = 0 would factorise a singular
matrix. Dirichlet rows carry 1 in K and 0 in M, so constrained dofs map to
infinite eigenvalues, far from any target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from petsc4py import PETSc
from slepc4py import SLEPc

from workbench.core.failures import StudyFailure
from workbench.fem.coupling import LowRankOperator, WoodburyInverse


def _direct(ksp: PETSc.KSP, factorisation: str) -> PETSc.PC:
    """A MUMPS direct solve (``lu`` or ``cholesky``) on ``ksp``; returns its PC."""
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType(factorisation)
    pc.setFactorSolverType("mumps")
    return pc


def _transpose(K: PETSc.Mat) -> PETSc.Mat:
    T = K.duplicate(copy=True)
    T.transpose()
    return T


class EigenError(StudyFailure):
    """SLEPc did not converge the requested eigenpairs."""


@dataclass(frozen=True)
class Eigenpair:
    omega_squared: float
    vector: PETSc.Vec
    residual: float  # SLEPc's relative error estimate

    @property
    def omega(self) -> float:
        """Nondimensional angular frequency (negative omega^2 gives a negative value: unstable)."""
        return float(np.sign(self.omega_squared) * np.sqrt(abs(self.omega_squared)))


def solve_eigenproblem(K: PETSc.Mat, M: PETSc.Mat, target: float, count: int, symmetric: bool,
                       tol: float = 1e-10, low_rank_K: list = (), low_rank_M: list = ()) -> list[Eigenpair]:
    """The ``count`` eigenpairs with omega^2 nearest ``target`` (> 0), sorted by omega^2.

    ``low_rank_K``/``low_rank_M``: (c, b) pairs of rank-one parts c b b^T of the
    stiffness and mass (gas, liquid added mass; workbench.fem.coupling). With any,
    the operators are shell matrices and each shift-invert solve is exact, by the
    Woodbury identity on the LU factorisation of the sparse K - sigma M
    (workbench.fem.coupling.WoodburyInverse).
    """
    if not target > 0:
        raise ValueError(f"the shift-invert target omega^2 must be positive, got {target}")
    eps = SLEPc.EPS().create(K.getComm())
    low_rank = bool(low_rank_K or low_rank_M)
    if low_rank:
        operators = [LowRankOperator(A) for A in (K, M)]
        operators[0].pairs, operators[1].pairs = list(low_rank_K), list(low_rank_M)
        eps.setOperators(*(op.as_matrix() for op in operators))
    else:
        eps.setOperators(K, M)
    eps.setProblemType(SLEPc.EPS.ProblemType.GHEP if symmetric else SLEPc.EPS.ProblemType.GNHEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    eps.setDimensions(count, max(2 * count + 10, 40))
    eps.setTarget(target)
    eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
    eps.setTolerances(tol, 500)
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    st.setShift(target)
    _direct(st.getKSP(), "lu")
    if low_rank:
        shifted = K.duplicate(copy=True)
        shifted.axpy(-target, M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
        st.setMatMode(SLEPc.ST.MatMode.SHELL)
        inverse = WoodburyInverse(shifted, lambda ksp: _direct(ksp, "lu"),
                                  list(low_rank_K) + [(-target * c, b) for c, b in low_rank_M])
        ksp = st.getKSP()
        ksp.setType("preonly")
        ksp.getPC().setType(PETSc.PC.Type.PYTHON)
        ksp.getPC().setPythonContext(inverse)
    eps.solve()
    converged = eps.getConverged()
    if converged < count:
        raise EigenError(f"SLEPc converged {converged} of {count} eigenpairs near omega^2 = {target:.6g} "
                         f"(reason {eps.getConvergedReason()}); try fewer study.modes or another target")
    pairs = []
    for i in range(converged):
        vector = K.createVecRight()
        value = eps.getEigenpair(i, vector)
        pairs.append(Eigenpair(float(value.real), vector, float(eps.computeError(i))))
    eps.destroy()
    if low_rank:
        inverse.destroy()
        shifted.destroy()
    pairs.sort(key=lambda pair: abs(pair.omega_squared - target))
    return sorted(pairs[:count], key=lambda pair: pair.omega_squared)


def count_below(K: PETSc.Mat, M: PETSc.Mat, sigma: float, symmetrize: bool = False, low_rank_K: list = ()) -> int:
    """Number of eigenvalues omega^2 < sigma, from the inertia of K - sigma M (Sylvester's law).

    Uses a MUMPS LDL^T factorisation of a symmetric matrix: with
    ``symmetrize`` the symmetric part (K + K^T)/2 is used (the load stiffness
    of a uniform follower pressure on a closed surface is symmetric, so only
    discretisation-level asymmetry is dropped). Dirichlet rows (1 in K, 0 in
    M) are positive and not counted.

    Rank-one parts c b b^T of K (``low_rank_K``) are counted exactly without
    forming them: adding one changes the number of negative eigenvalues by
    one (down for c > 0, up for c < 0) exactly when 1 + c b^T A^-1 b < 0
    (matrix determinant lemma), A^-1 applied by Sherman-Morrison on the
    factorisation.
    """
    A = K.duplicate(copy=True)
    if symmetrize:
        A.axpy(1.0, _transpose(K))
        A.scale(0.5)
    A.axpy(-sigma, M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    ksp = PETSc.KSP().create(K.getComm())
    ksp.setOperators(A)
    pc = _direct(ksp, "cholesky")
    pc.setFactorSetUpSolverType()
    factor = pc.getFactorMatrix()
    factor.setMumpsIcntl(13, 1)  # inertia must not be computed on a ScaLAPACK root
    factor.setMumpsIcntl(24, 1)
    ksp.setUp()
    negative, _, _ = pc.getFactorMatrix().getInertia()
    negative += _rank_one_inertia_change(ksp, low_rank_K)
    ksp.destroy()
    A.destroy()
    return int(negative)


def _rank_one_inertia_change(ksp: PETSc.KSP, pairs: list) -> int:
    """Change of the negative count of A when the (c, b) rank-one terms are added one by one (A factored in ksp)."""
    change = 0
    added: list[tuple[float, PETSc.Vec, PETSc.Vec]] = []  # (c, b, A_k^-1 b) of the terms added before

    def solve(rhs: PETSc.Vec) -> PETSc.Vec:  # A_k^-1 rhs, A_k = A + the terms added so far (Sherman-Morrison)
        x = rhs.duplicate()
        ksp.solve(rhs, x)
        for c, b, z in added:
            x.axpy(-c * b.dot(x) / (1.0 + c * b.dot(z)), z)
        return x

    for c, b in pairs:
        z = solve(b)
        if 1.0 + c * b.dot(z) < 0.0:
            change += -1 if c > 0 else 1
        added.append((c, b, z))
    return change
