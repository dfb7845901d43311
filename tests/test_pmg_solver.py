"""The large-mesh linear solver, gmres-pmg (workbench.solvers.newton.LinearSolver): FGMRES + P2 -> P1 multigrid."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from conftest import HEADLINE, summaries_serial_and_two_ranks
from forms import residual
from workbench.core.model import resolve
from workbench.core.scene_format import load_scene
from workbench.fem import compat
from workbench.fem.measures import Measures
from workbench.fem.problem import ShellProblem, build
from workbench.solvers.newton import MUMPS_ORDERINGS, LinearSolver, NewtonSettings, NewtonSolver, Timings, p1_interpolation

#: The headline inflation on a coarse mesh (h = 0.15 R_I, one load step): a few thousand DOFs, seconds per run.
COARSE = ["geometry.mesh_size=1.5e-7", "study.load_steps=1"]
RESULTS = ("inner_radial_displacement", "outer_radial_displacement", "cavity_volume_ratio")


def _problem(*overrides: str) -> ShellProblem:
    scene = load_scene(HEADLINE, ["output.plots=false", "output.fields=false", *COARSE, *overrides])
    return build(resolve(scene), MPI.COMM_WORLD, lambda line: None)


def _ramped(*overrides: str):
    """The coarse problem ramped to the scene's load (every step converged) and its final measures."""
    problem = _problem(*overrides)
    problem.ramp(lambda line: None)
    return problem, Measures(problem.disc).evaluate()


def test_p1_interpolation_matches_dolfinx_interpolation_and_is_zero_on_the_symmetry_planes():
    """P maps a P1 field's coefficients to those of its P2 interpolant (DOLFINx's Function.interpolate), except on
    the constrained dofs, where it gives 0.

    The multigrid's coarse corrections are P e; a wrong P (layout, block
    size, missing Dirichlet rows) would give a preconditioner that converges
    slowly or moves the symmetry-plane dofs. (On curved cells a P1 field is
    not linear in x, so the P2 interpolant of the P1 field is the reference.)
    """
    disc = _problem().disc
    V1 = compat.vector_space(disc.V.mesh, 1)
    P = p1_interpolation(disc.V, disc.bcs)

    def linear(x):
        return np.vstack([1.0 + 2.0 * x[0] - x[2], 0.5 * x[1] + 3.0 * x[2], -x[0] + x[1] + 0.25])

    coarse, fine = compat.function(V1, "coarse"), compat.function(disc.V, "fine")
    coarse.interpolate(linear)
    fine.interpolate(coarse)
    y = fine.vector.duplicate()
    P.mult(coarse.vector, y)
    rows = compat.dirichlet_global_rows(disc.V, disc.bcs)
    assert MPI.COMM_WORLD.allreduce(len(rows)) > 100  # the normal components on the three planes
    expected = fine.vector.copy()
    expected.setValues(rows, np.zeros(len(rows)))
    expected.assemble()
    y.axpy(-1.0, expected)
    assert y.norm(PETSc.NormType.INFINITY) < 1e-12


def test_pmg_gives_the_mumps_answer_with_the_scenes_coarse_ordering():
    """gmres-pmg's inflation equals MUMPS's to the solver tolerance; its P1-level MUMPS uses the scene's ordering.

    The preconditioner is approximate (about 80 FGMRES iterations per Newton
    iteration on this mesh), so the answer is as good as the Krylov tolerance
    (1e-10) and Newton's: the two agree to 1e-8, far below this mesh's error
    against the 1D solution (checked to be the same). The ordering (amd, not
    the default) must reach the coarse factor through the options database.
    """
    direct = _ramped("solver.linear_solver=mumps")
    problem, iterative = _ramped("solver.linear_solver=gmres-pmg", "solver.mumps_ordering=amd")
    assert all(step.report.linear_iterations > 5 * step.report.iterations for step in problem.steps)  # not exact
    for key in RESULTS:
        assert getattr(iterative, key) == pytest.approx(getattr(direct[1], key), rel=1e-8, abs=0.0), key
    coarse = problem.solver.snes.getKSP().getPC().getMGCoarseSolve().getPC().getFactorMatrix()
    assert coarse.getMumpsInfog(7) == MUMPS_ORDERINGS["amd"]
    assert coarse.getMumpsIcntl(24) == 1


def test_a_diverged_pmg_solve_fails_the_newton_step_loudly():
    """An FGMRES that reaches its iteration limit (5, at a tolerance of 1e-300) leaves the Newton solve unconverged,
    saying why (the continuation then cuts the load back and finally stops the study)."""
    problem = _problem()
    problem.pressure.value = 0.01
    settings = NewtonSettings(linear_solver=LinearSolver("gmres-pmg", rtol=1e-300, max_iterations=5))
    disc = problem.disc
    solver = NewtonSolver(residual(problem.terms, disc.ctx), disc.u, disc.bcs, settings, Timings())
    report = solver.solve()
    assert not report.converged
    assert report.reason == "DIVERGED_LINEAR_SOLVE (KSP: DIVERGED_MAX_IT)" and report.linear_iterations == 5


@pytest.mark.mpi
def test_pmg_two_ranks_gives_the_serial_answer(tmp_path):
    """Under mpirun -n 2 (SOR on each rank's block, the P1 level by parallel MUMPS) the answer is the serial one."""
    summaries = summaries_serial_and_two_ranks(tmp_path, HEADLINE, [*COARSE, "solver.linear_solver=gmres-pmg",
                                                                    "output.fields=false"])
    for key in RESULTS:
        assert summaries[2]["results"][key] == pytest.approx(summaries[1]["results"][key], rel=1e-8, abs=0.0), key
