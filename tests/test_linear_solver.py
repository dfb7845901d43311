"""The scene's linear solver reaches PETSc (workbench.solvers.newton.LinearSolver): MUMPS with its ordering, and
SuperLU_dist and GMRES with GAMG giving MUMPS's inflation."""

from __future__ import annotations

import numpy as np
import pytest
from petsc4py import PETSc

from conftest import run_in_process
from workbench.solvers.newton import MUMPS_ORDERINGS, LinearSolver, NewtonSolver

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


#: A thicker shell (R_O/R_I = 1.1) than the headline's, where GAMG needs about 60 GMRES iterations a solve
#: (on the 2 % shell about 600 to rtol 1e-10): h = 0.2 R_I, one load step to p/mu = 0.001, full Newton.
THICK = ["geometry.mesh_size=2e-7", "geometry.outer_radius=1.1e-6", "study.load_steps=1", "load.inner_pressure=2e4",
         "solver.refactor_every=1"]


def _solve_with(tmp_path, monkeypatch, name: str) -> tuple[dict, list[tuple]]:
    """The thick shell's inflation with ``name``; its results and, per Newton solve, (Newton iterations,
    linear iterations, the KSP type, the factor package or None)."""
    solves = []
    solve = NewtonSolver.solve

    def recorded(self):
        report = solve(self)
        pc = self.snes.getKSP().getPC()
        solves.append((report.iterations, report.linear_iterations, self.snes.getKSP().getType(),
                       pc.getFactorSolverType() if pc.getType() == "lu" else pc.getType()))
        return report

    with monkeypatch.context() as patch:
        patch.setattr(NewtonSolver, "solve", recorded)
        summary = run_in_process(tmp_path / name, [*THICK, f'solver.linear_solver="{name}"'])
    assert summary["converged"] is True
    return summary["results"], solves


def test_superlu_dist_and_gamg_solve_the_inflation_mumps_solves(tmp_path, monkeypatch):
    """Only MUMPS ever solved in a test: the scene's other choices must reach PETSc (the factor package is
    superlu_dist; GAMG runs GMRES, many Krylov iterations per Newton iteration where LU takes one) and give
    MUMPS's answer: to 1e-9 for the direct solver (measured 5e-12, round-off), and for GAMG within what its
    tolerances allow (linear solves to rtol 1e-10 inside Newton's 1e-9 on the residual: asserted 1e-8, measured
    3e-12). A preconditioner that did not reach the KSP, or an iteration limit taken for convergence, fails here."""
    reference, lu = _solve_with(tmp_path, monkeypatch, "mumps")
    assert [kind for *_, kind in lu] == ["mumps"] and all(linear == newton for newton, linear, *_ in lu)
    for name, tolerance in (("superlu_dist", 1e-9), ("gmres-gamg", 1e-8)):
        results, solves = _solve_with(tmp_path, monkeypatch, name)
        ((newton, linear, ksp, kind),) = solves
        if name == "superlu_dist":
            assert (ksp, kind) == ("preonly", "superlu_dist") and linear == newton
        else:
            assert (ksp, kind) == ("gmres", "gamg") and linear > 10 * newton
        for key, value in reference.items():
            if isinstance(value, float):
                assert results[key] == pytest.approx(value, rel=tolerance, abs=1e-15), (name, key)
