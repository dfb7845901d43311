"""Newton solves with PETSc SNES on DOLFINx-assembled forms, failing loudly.

Every solve reads the SNES and KSP converged reasons and checks det F > 0
at the quadrature points; a solve is only "converged" if all of these hold.
"""

from __future__ import annotations

import itertools
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import basix
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from workbench.fem import compat
from workbench.fem.coupling import LowRankOperator, configure_low_rank_ksp
from workbench.solvers.prefixes import unique_prefix


def _reason_names(enum) -> dict[int, str]:
    return {getattr(enum, name): name for name in dir(enum) if name.isupper()}


SNES_REASONS = _reason_names(PETSc.SNES.ConvergedReason)
KSP_REASONS = _reason_names(PETSc.KSP.ConvergedReason)
#: MUMPS fill-reducing orderings, by ICNTL(7) value, that Debian's MUMPS has (it is built without METIS and SCOTCH).
MUMPS_ORDERINGS = {"amd": 0, "amf": 2, "pord": 4, "qamd": 6, "auto": 7}
_FACTOR_PREFIXES = (f"workbench_lu_{n}_" for n in itertools.count())


@dataclass(frozen=True)
class LinearSolver:
    """A linear solver choice: direct (MUMPS, SuperLU_dist), GMRES with GAMG, or FGMRES with a p-multigrid.

    ``gmres-pmg`` (for meshes too large for a direct solve): FGMRES on the
    P2 system, preconditioned by a two-level multigrid, P2 -> P1 on the same
    mesh (interpolation of P1 into P2, zero at the Dirichlet dofs; Galerkin
    coarse operator P^T A P) with two SSOR sweeps on the P2 level and the P1
    level solved by MUMPS (the vertex DOFs: about a sixth). Measured in
    ``benchmarks/scaling.py``.
    """

    name: str = "mumps"
    rtol: float = 1e-10  # for the iterative choice only
    ordering: str = "amf"  # MUMPS only: a key of MUMPS_ORDERINGS (scene key solver.mumps_ordering)
    max_iterations: int = 500  # gmres-pmg only: FGMRES iterations per linear solve

    @property
    def needs_near_nullspace(self) -> bool:
        return self.name == "gmres-gamg"

    def configure(self, ksp: PETSc.KSP, space=None, bcs=(), symmetric: bool = False) -> None:
        """Set up ``ksp``; ``space`` (the displacement space) and its ``bcs`` are needed by gmres-pmg only.

        ``symmetric``: the operator is symmetric (the Hessian of an energy, with symmetric Dirichlet rows and
        columns), so MUMPS factors it by LDL^T with pivoting (indefinite allowed) from one triangle: on the
        headline's dynamic Jacobian a refactorisation 66 ms against LU's 86 ms, a solve 5.0 against 5.5 ms."""
        pc = ksp.getPC()
        if self.name in ("mumps", "superlu_dist"):
            ksp.setType("preonly")
            cholesky = symmetric and self.name == "mumps"
            pc.setType("cholesky" if cholesky else "lu")
            pc.setFactorSolverType(self.name)
            if self.name == "mumps":
                pc.setFactorSetUpSolverType()
                factor = pc.getFactorMatrix()
                # PETSc 3.18 drops an ICNTL(7) set on the factor before the analysis (it reads back 7, auto; measured
                # in benchmarks/inflation.py, column "linear solver"), so the ordering goes through the options
                # database, under a prefix of this factor's own.
                prefix = next(_FACTOR_PREFIXES)
                factor.setOptionsPrefix(prefix)
                PETSc.Options().setValue(f"{prefix}mat_mumps_icntl_7", MUMPS_ORDERINGS[self.ordering])
                factor.setMumpsIcntl(24, 1)  # detect null pivots instead of dividing by them
        elif self.name == "gmres-gamg":
            ksp.setType("gmres")
            ksp.setTolerances(rtol=self.rtol, max_it=2000)
            ksp.setGMRESRestart(200)
            pc.setType("gamg")
        elif self.name == "gmres-pmg":
            if space is None:
                raise ValueError("gmres-pmg needs the displacement space to build its P1 level")
            self._configure_pmg(ksp, space, bcs)
        else:
            raise ValueError(f"unknown linear solver {self.name!r}")

    def _configure_pmg(self, ksp: PETSc.KSP, space, bcs) -> None:
        ksp.setType("fgmres")  # right preconditioning: the tolerance is on the true residual
        ksp.setTolerances(rtol=self.rtol, atol=0.0, max_it=self.max_iterations)
        ksp.setGMRESRestart(_PMG_RESTART)
        pc = ksp.getPC()
        pc.setType("mg")
        pc.setMGLevels(2)
        pc.setMGInterpolation(1, p1_interpolation(space, bcs))
        smoother = pc.getMGSmoother(1)
        smoother.setType("richardson")
        smoother.getPC().setType("sor")  # symmetric SOR on each rank's block
        smoother.setTolerances(max_it=2)
        smoother.setNormType(PETSc.KSP.NormType.NONE)
        coarse = pc.getMGCoarseSolve()
        coarse.setType("preonly")
        coarse.getPC().setType("lu")
        coarse.getPC().setFactorSolverType("mumps")
        # petsc4py 3.18 has no PCMGSetGalerkin, and the coarse factor exists only at the first setup (after the
        # Galerkin product), so both go through the options database under this KSP's prefix (see mumps above).
        options, prefix = PETSc.Options(), ksp.getOptionsPrefix() or ""
        options.setValue(f"{prefix}pc_mg_galerkin", "both")
        options.setValue(f"{prefix}mg_coarse_mat_mumps_icntl_7", MUMPS_ORDERINGS[self.ordering])
        options.setValue(f"{prefix}mg_coarse_mat_mumps_icntl_24", 1)
        pc.setFromOptions()


#: gmres-pmg: FGMRES restart length (it keeps 2 x 50 vectors of the P2 size).
_PMG_RESTART = 50


def p1_interpolation(space, bcs) -> PETSc.Mat:
    """Interpolation of the P1 vector space on ``space``'s mesh into ``space``, zero rows at the ``bcs`` dofs.

    With the rows zero, every coarse correction keeps the Dirichlet values.
    """
    P = compat.interpolation_matrix(compat.vector_space(space.mesh, 1), space)
    P.zeroRows(compat.dirichlet_global_rows(space, bcs), diag=0.0)
    return P


@dataclass(frozen=True)
class NewtonSettings:
    """Tolerances on the nondimensional residual (stresses in mu, lengths in R_I)."""

    rtol: float = 1e-9
    atol: float = 1e-11
    max_iterations: int = 25
    line_search: str = "basic"  # full steps; the continuation cuts the load back on failure
    linear_solver: LinearSolver = field(default_factory=LinearSolver)
    quadrature_degree: int = 4
    refactor_every: int = 1  # reuse one Jacobian and its LU for this many Newton iterations, across solves (1: never)


@dataclass(frozen=True)
class SolveReport:
    converged: bool
    reason: str
    iterations: int
    linear_iterations: int
    residual_norm: float
    min_det_F: float
    seconds: float


@dataclass
class Timings:
    """Accumulated wall time (s) of the phases of a study, on this rank.

    ``phases`` holds the named parts of the run (``phase``): their wall seconds and, within them, the
    seconds of assembly and of the solver (factorisations, triangular solves, SNES and TS)."""

    compile: float = 0.0
    assemble_residual: float = 0.0
    assemble_jacobian: float = 0.0
    solve: float = 0.0
    residual_evaluations: int = 0
    jacobian_evaluations: int = 0
    phases: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {key: value for key, value in self.__dict__.items() if key != "phases"}

    @contextmanager
    def phase(self, name: str):
        """Time the block as the phase ``name`` (seconds add up over repeated blocks of one name)."""
        start, assembly, solve = time.perf_counter(), self.assemble_residual + self.assemble_jacobian, self.solve
        try:
            yield
        finally:
            entry = self.phases.setdefault(name, {"wall": 0.0, "assembly": 0.0, "solve": 0.0})
            entry["wall"] += time.perf_counter() - start
            entry["assembly"] += self.assemble_residual + self.assemble_jacobian - assembly
            entry["solve"] += self.solve - solve

    def add_phase(self, name: str, seconds: float) -> None:
        """A phase timed by its caller (no assembly or solver of its own)."""
        entry = self.phases.setdefault(name, {"wall": 0.0})
        entry["wall"] += seconds


class NewtonSolver:
    """SNES Newton with line search for residual(u) = 0 under homogeneous Dirichlet bcs.

    ``coupling`` (a workbench.fem.coupling.GlobalCoupling) holds volume-coupled
    terms: their pressures are updated before every residual, and their
    rank-one Jacobian parts make the operator a shell matrix solved by GMRES
    preconditioned with the direct solve of the sparse part.
    """

    #: True after a failed solve when Jacobians are lagged: the next solve builds its own
    _jacobian_stale = False

    def __init__(self, residual_form: ufl.Form, u, bcs: list, settings: NewtonSettings, timings: Timings,
                 coupling=None):
        self.u = u
        self.coupling = coupling
        self.bcs = bcs
        self.settings = settings
        self.timings = timings
        comm = u.function_space.mesh.comm
        start = time.perf_counter()
        self._residual = compat.compile_form(residual_form)
        self._jacobian = compat.compile_form(ufl.derivative(residual_form, u, ufl.TrialFunction(u.function_space)))
        self._det_F = QuadratureMin(ufl.det(ufl.Identity(3) + ufl.grad(u)), u.function_space.mesh, settings.quadrature_degree)
        timings.compile += time.perf_counter() - start
        self._b = compat.create_vector(self._residual)
        self._A = compat.create_matrix(self._jacobian)
        self._x = self._b.duplicate()
        self.snes = newton_snes(comm, settings, unique_prefix("newton"))
        self.snes.setFunction(self._assemble_residual, self._b)
        if coupling:
            self._operator = LowRankOperator(self._A)
            self.snes.setJacobian(self._assemble_jacobian, self._operator.as_matrix(), self._A)
            self.snes.setFromOptions()
            configure_low_rank_ksp(self.snes.getKSP(), settings.linear_solver)
        else:
            self.snes.setJacobian(self._assemble_jacobian, self._A)
            self.snes.setFromOptions()
            settings.linear_solver.configure(self.snes.getKSP(), u.function_space, bcs)
        if settings.linear_solver.needs_near_nullspace:
            self._A.setNearNullSpace(rigid_body_modes(u.function_space, self._b))

    def _assemble_residual(self, snes, x: PETSc.Vec, b: PETSc.Vec) -> None:
        start = time.perf_counter()
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        self._vector_to_fields(x)
        if self.coupling:
            self.coupling.update()
        compat.assemble_residual(b, self._residual, self._jacobian, self.bcs, x)
        self.timings.assemble_residual += time.perf_counter() - start
        self.timings.residual_evaluations += 1

    def _fields_to_vector(self, x: PETSc.Vec) -> None:
        """The unknown fields into the SNES vector (a mixed solver has more than u)."""
        self.u.vector.copy(x)

    def _vector_to_fields(self, x: PETSc.Vec) -> None:
        """The SNES vector into the unknown fields, ghosts updated."""
        x.copy(self.u.vector)
        compat.scatter_forward(self.u)

    def _assemble_jacobian(self, snes, x: PETSc.Vec, A: PETSc.Mat, P: PETSc.Mat) -> None:
        start = time.perf_counter()
        compat.assemble_jacobian(P, self._jacobian, self.bcs)
        if self.coupling:
            self._operator.pairs = self.coupling.rank_one()
        self.timings.assemble_jacobian += time.perf_counter() - start
        self.timings.jacobian_evaluations += 1

    def solve(self) -> SolveReport:
        """One Newton solve from the current u; u holds the last iterate afterwards."""
        start = time.perf_counter()
        self._fields_to_vector(self._x)
        assembly_before = self.timings.assemble_residual + self.timings.assemble_jacobian
        fresh = self._jacobian_stale  # the lagged Jacobian was built at a failed solve's iterates: not again
        if fresh:
            lag_jacobian(self.snes.getOptionsPrefix(), 1)
            self.snes.setFromOptions()
        snes_reason, reason = run_snes(self.snes, self._x)
        self._vector_to_fields(self._x)
        norm = self.snes.getFunctionNorm()
        min_det = self._det_F.evaluate()
        converged = snes_reason > 0 and np.isfinite(norm)
        if not min_det > 0.0:
            inverted = f"det F = {min_det:.3g} <= 0 at a quadrature point (an element inverted)"
            reason = inverted if converged else f"{reason}; at the last iterate {inverted}"
            converged = False
        if fresh:
            lag_jacobian(self.snes.getOptionsPrefix(), self.settings.refactor_every)
            self.snes.setFromOptions()
        self._jacobian_stale = not converged and self.settings.refactor_every > 1
        elapsed = time.perf_counter() - start
        assembly = self.timings.assemble_residual + self.timings.assemble_jacobian - assembly_before
        self.timings.solve += elapsed - assembly
        return SolveReport(
            converged=converged,
            reason=reason,
            iterations=self.snes.getIterationNumber(),
            linear_iterations=self.snes.getLinearSolveIterations(),
            residual_norm=float(norm),
            min_det_F=min_det,
            seconds=elapsed,
        )


def newton_snes(comm, settings: NewtonSettings, prefix: str) -> PETSc.SNES:
    """A newtonls SNES with the settings' tolerances and line search under its own options prefix."""
    snes = PETSc.SNES().create(comm)
    snes.setOptionsPrefix(prefix)
    PETSc.Options().setValue(f"{prefix}snes_linesearch_type", settings.line_search)
    snes.setType("newtonls")
    snes.setTolerances(rtol=settings.rtol, atol=settings.atol, stol=0.0, max_it=settings.max_iterations)
    snes.setMaxLinearSolveFailures(1)
    if settings.refactor_every > 1:  # PETSc's persistent lagged Jacobian (modified Newton, same tolerances)
        lag_jacobian(prefix, settings.refactor_every)
    return snes


def lag_jacobian(prefix: str, every: int) -> None:
    """Set the options of the SNES under ``prefix`` to reuse one Jacobian for ``every`` Newton iterations,
    across solves (1: a fresh one at every iteration); takes effect at the SNES's next setFromOptions."""
    options = PETSc.Options()
    options.setValue(f"{prefix}snes_lag_jacobian", every)
    options.setValue(f"{prefix}snes_lag_jacobian_persists", every > 1)


def run_snes(snes: PETSc.SNES, x: PETSc.Vec) -> tuple[int, str]:
    """Solve from x (left at the last iterate); the SNES converged reason and its name, with the KSP's if the
    linear solve failed. A PETSc error (e.g. a factorisation PETSc raises on) is a failure, reason -1."""
    try:
        snes.solve(None, x)
    except PETSc.Error as error:
        return -1, f"PETSc error {error.ierr} in the linear solve"
    snes_reason = snes.getConvergedReason()
    reason = SNES_REASONS.get(snes_reason, str(snes_reason))
    if snes_reason == PETSc.SNES.ConvergedReason.DIVERGED_LINEAR_SOLVE:
        ksp_reason = snes.getKSP().getConvergedReason()
        reason += f" (KSP: {KSP_REASONS.get(ksp_reason, ksp_reason)})"
    return snes_reason, reason


def rigid_body_modes(V, template: PETSc.Vec) -> PETSc.NullSpace:
    """The six rigid-body modes of a vector space: GAMG's near null space for elasticity."""
    owned = V.dofmap.index_map.size_local
    x = V.tabulate_dof_coordinates()[:owned]
    modes = [template.duplicate() for _ in range(6)]
    columns = [np.zeros((owned, 3)) for _ in range(6)]
    for axis in range(3):
        columns[axis][:, axis] = 1.0
    columns[3][:, 0], columns[3][:, 1] = -x[:, 1], x[:, 0]
    columns[4][:, 1], columns[4][:, 2] = -x[:, 2], x[:, 1]
    columns[5][:, 2], columns[5][:, 0] = -x[:, 0], x[:, 2]
    for mode, column in zip(modes, columns):
        mode.setArray(column.ravel())
    compat.orthonormalize(modes)
    return PETSc.NullSpace().create(vectors=modes)


class QuadratureMin:
    """Global minimum of a scalar UFL expression over the quadrature points."""

    def __init__(self, expr, mesh, degree: int):
        points, _ = basix.make_quadrature(basix.CellType.tetrahedron, degree)
        self._expression = compat.quadrature_expression(expr, points)
        self._cells = np.arange(mesh.topology.index_map(3).size_local, dtype=np.int32)
        self._comm = mesh.comm

    def evaluate(self) -> float:
        values = self._expression.eval(self._cells)
        local = np.min(values) if values.size else np.inf
        if np.isnan(values).any():
            local = -np.inf
        return self._comm.allreduce(float(local), op=MPI.MIN)
