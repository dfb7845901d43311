"""The scene's MUMPS ordering reaches MUMPS (workbench.solvers.newton.LinearSolver)."""

from __future__ import annotations

import numpy as np
import pytest
from petsc4py import PETSc

from workbench.solvers.newton import MUMPS_ORDERINGS, LinearSolver

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)


def _laplacian(n: int) -> PETSc.Mat:
    """The 5-point Laplacian on an n x n grid (serial), a matrix every ordering can factor."""
    A = PETSc.Mat().createAIJ([n * n, n * n], nnz=5, comm=PETSc.COMM_SELF)
    for i in range(n):
        for j in range(n):
            row = i * n + j
            A[row, row] = 4.0
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                if 0 <= i + di < n and 0 <= j + dj < n:
                    A[row, (i + di) * n + j + dj] = -1.0
    A.assemble()
    return A


@pytest.mark.parametrize("ordering", ["amd", "amf", "pord", "qamd"])
def test_mumps_uses_the_requested_ordering(ordering):
    """MUMPS reports (INFOG(7)) the ordering the scene asked for, and the solve is right.

    PETSc 3.18 silently drops an ICNTL(7) set on the factor before the
    analysis, so the workbench's "AMF" had been MUMPS's automatic choice
    (PORD on the headline mesh); this pins that the ordering now arrives.
    """
    A = _laplacian(20)
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(A)
    LinearSolver("mumps", ordering=ordering).configure(ksp)
    x_true = A.createVecRight()
    x_true.setArray(np.linspace(0.0, 1.0, x_true.getSize()))
    b, x = A.createVecLeft(), A.createVecRight()
    A.mult(x_true, b)
    ksp.solve(b, x)
    factor = ksp.getPC().getFactorMatrix()
    assert factor.getMumpsInfog(7) == MUMPS_ORDERINGS[ordering]
    assert factor.getMumpsIcntl(24) == 1  # null-pivot detection, set the other way, also arrives
    x.axpy(-1.0, x_true)
    assert x.norm() < 1e-10 * x_true.norm()
