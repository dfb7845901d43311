"""Volume control: Newton on the displacement and the inner pressure with the cavity volume prescribed.

The residual of the inflated shell is R(u, p) = R_0(u) + p b(u), b the
residual of a unit follower pressure on the inner face (forms/volume.py).
Under volume control p is an unknown and the constraint is

    h(u) = (V_target - V(u)) / copies = 0,

V the cavity volume of the whole shell. Since dV/du = -copies b, the
Jacobian of (R, h) is the symmetric bordered matrix

    [ K    b ]
    [ b^T  0 ],   K = dR/du at fixed p, the tangent of pressure control.

K is singular at the limit pressure, where its null vector (the inflation
mode) changes the volume: the bordered matrix stays regular there. It is
assembled as one sparse matrix (the pressure's row and column dense, owned
by the last rank) and factorised by the scene's direct solver; eliminating p
through K^-1 instead would divide by K's vanishing eigenvalue.

The limit point, the largest pressure of a traced p(s) (s = (V/V_0)^(1/3),
the cavity's inner stretch), is refined by successive parabolic
interpolation (``refine_limit``): a parabola through the best three states,
a solve at its vertex, until the vertex moves less than ``STRETCH_TOL``.

Units: lengths R_I, stresses (and p) mu, volumes R_I^3.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import ufl
from petsc4py import PETSc

from forms.volume import enclosed_volume, unit_pressure_load
from workbench.core.failures import StudyFailure
from workbench.fem import compat
from workbench.solvers.continuation import Step
from workbench.solvers.newton import NewtonSettings, QuadratureMin, SolveReport, Timings, newton_snes, run_snes
from workbench.solvers.prefixes import unique_prefix

#: The refinement stops when the parabola's vertex moves less than this in stretch (p then to ~1e-12 relative).
STRETCH_TOL = 1e-6
MAX_REFINEMENTS = 8


class LimitPointError(StudyFailure):
    """A refinement solve near the limit point did not converge."""


class VolumeControlSolver:
    """SNES Newton on (u, p) for R(u, p) = 0 and V(u) = ``target_volume`` (whole shell, R_I^3).

    ``pressure`` is the Constant (p/mu) of the inner follower pressure in
    ``residual_form``. The committed state (u, p) changes only when a solve
    converges; ``solve`` starts from it, so a failed solve leaves it as it was.
    """

    def __init__(self, residual_form: ufl.Form, u, pressure, disc, settings: NewtonSettings, timings: Timings):
        self.u = u
        self.pressure = pressure
        self.bcs = disc.bcs
        self.settings = settings
        self.timings = timings
        self.copies = disc.sector_copies
        self._comm = comm = disc.comm
        start = time.perf_counter()
        self._residual = compat.compile_form(residual_form)
        self._jacobian = compat.compile_form(ufl.derivative(residual_form, u, ufl.TrialFunction(u.function_space)))
        self._volume = compat.compile_form(enclosed_volume(disc.ctx, "inner", self.copies))
        self._load = compat.compile_form(unit_pressure_load(disc.ctx, "inner"))
        self._det_F = QuadratureMin(ufl.det(disc.ctx.F), disc.shell.mesh, settings.quadrature_degree)
        timings.compile += time.perf_counter() - start
        self.reference_volume = compat.assemble_scalar(
            compat.compile_form(enclosed_volume(disc.ctx, "inner", self.copies, deformed=False)), comm)
        self.target_volume = self.reference_volume
        self._b = compat.create_vector(self._residual)
        self._A = compat.create_matrix(self._jacobian)
        self._owned = self._b.getLocalSize()
        self._last = comm.rank == comm.size - 1
        self._size = self._b.getSize()
        local = self._owned + int(self._last)
        self._X = PETSc.Vec().createMPI((local, self._size + 1), comm=comm)
        self._X.array[: self._owned] = u.vector.array_r
        if self._last:
            self._X.array[-1] = float(pressure.value)
        self._F = self._X.duplicate()
        self._M = None  # the bordered matrix, preallocated at the first Jacobian (K's sparsity is known then)
        self._assemble_jacobian(None, self._X, None, None)
        self.snes = newton_snes(comm, settings, unique_prefix("volume"))
        self.snes.setFunction(self._assemble_residual, self._F)
        self.snes.setJacobian(self._assemble_jacobian, self._M)
        self.snes.setFromOptions()
        settings.linear_solver.configure(self.snes.getKSP())

    # --- state ---------------------------------------------------------------------------------

    def _load_state(self, X: PETSc.Vec) -> None:
        """u and the pressure Constant from the extended vector X."""
        self.u.vector.array[:] = X.array_r[: self._owned]
        self.u.vector.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        self.pressure.value = self._comm.bcast(float(X.array_r[-1]) if self._last else None, root=self._comm.size - 1)

    def state(self) -> PETSc.Vec:
        """A copy of the committed (u, p)."""
        return self._X.copy()

    def restore(self, state: PETSc.Vec) -> None:
        """Make ``state`` (from ``state()``) the committed (u, p)."""
        state.copy(self._X)
        self._load_state(self._X)

    # --- SNES callbacks ------------------------------------------------------------------------

    def _assemble_residual(self, snes, X: PETSc.Vec, F: PETSc.Vec) -> None:
        start = time.perf_counter()
        self._load_state(X)
        compat.assemble_residual(self._b, self._residual, self._jacobian, self.bcs, self.u.vector)
        volume = compat.assemble_scalar(self._volume, self._comm)
        f = F.array
        f[: self._owned] = self._b.array_r
        if self._last:
            f[-1] = (self.target_volume - volume) / self.copies
        self.timings.assemble_residual += time.perf_counter() - start
        self.timings.residual_evaluations += 1

    def _assemble_jacobian(self, snes, X: PETSc.Vec, J: PETSc.Mat, P: PETSc.Mat) -> None:
        start = time.perf_counter()
        self._load_state(X)
        compat.assemble_jacobian(self._A, self._jacobian, self.bcs)
        load = compat.assemble_vector(self._load)
        compat.zero_dirichlet_rows(load, self.bcs)
        self._fill_bordered(load)
        self.timings.assemble_jacobian += time.perf_counter() - start
        self.timings.jacobian_evaluations += 1

    def _fill_bordered(self, load: PETSc.Vec) -> None:
        """M = [[K, b], [b^T, 0]] from the assembled K (self._A) and b (``load``, zero on Dirichlet rows)."""
        indptr, columns, values = self._A.getValuesCSR()
        rows = indptr.size - 1
        counts = np.diff(indptr)
        first, _ = self._A.getOwnershipRange()
        border = self._size  # global index of the pressure
        b = load.array_r
        new_indptr = np.concatenate([[0], np.cumsum(counts + 1)]).astype(PETSc.IntType)
        old_at = np.arange(columns.size) + np.repeat(np.arange(rows), counts)
        new_columns = np.empty(columns.size + rows, dtype=PETSc.IntType)
        new_values = np.empty(columns.size + rows)
        new_columns[old_at], new_values[old_at] = columns, values
        new_columns[new_indptr[1:] - 1], new_values[new_indptr[1:] - 1] = border, b
        own = np.arange(first, first + rows, dtype=PETSc.IntType)
        if self._last:  # the pressure's row, this rank's columns; the other ranks add theirs
            new_indptr = np.append(new_indptr, new_indptr[-1] + rows).astype(PETSc.IntType)
            new_columns, new_values = np.concatenate([new_columns, own]), np.concatenate([new_values, b])
        if self._M is None:
            self._M = self._preallocate(new_indptr, new_columns, first)
        M = self._M
        M.zeroEntries()
        M.setValuesCSR(new_indptr, new_columns, new_values, addv=PETSc.InsertMode.ADD_VALUES)
        if not self._last:
            M.setValues([border], own, b, addv=PETSc.InsertMode.ADD_VALUES)
        M.assemble()

    def _preallocate(self, indptr: np.ndarray, columns: np.ndarray, first: int) -> PETSc.Mat:
        """The bordered matrix with the sparsity of K plus a dense pressure row and column (CSR of the local rows)."""
        local = self._owned + int(self._last)
        mine = (columns >= first) & (columns < first + local)
        row_of = np.repeat(np.arange(local), np.diff(indptr))
        diagonal = np.bincount(row_of, weights=mine, minlength=local).astype(int)
        off = np.diff(indptr) - diagonal
        if self._last:  # the pressure's row: every column but its own diagonal, the other ranks' off the block
            off[-1] = self._size - self._owned
        nnz = (diagonal.astype(PETSc.IntType), off.astype(PETSc.IntType))
        M = PETSc.Mat().createAIJ(((local, self._size + 1), (local, self._size + 1)), nnz=nnz, comm=self._comm)
        M.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
        return M

    # --- the solve -----------------------------------------------------------------------------

    def solve(self) -> SolveReport:
        """One Newton solve from the committed (u, p) to V = target_volume; committed only if it converged."""
        start = time.perf_counter()
        assembly_before = self.timings.assemble_residual + self.timings.assemble_jacobian
        X = self._X.copy()
        snes_reason, reason = run_snes(self.snes, X)
        self._load_state(X)
        norm = self.snes.getFunctionNorm()
        min_det = self._det_F.evaluate()
        converged = snes_reason > 0 and np.isfinite(norm)
        if converged and not min_det > 0.0:
            converged, reason = False, f"det F = {min_det:.3g} <= 0 at a quadrature point"
        if converged:
            X.copy(self._X)
        else:
            self._load_state(self._X)
        elapsed = time.perf_counter() - start
        self.timings.solve += elapsed - (self.timings.assemble_residual + self.timings.assemble_jacobian - assembly_before)
        return SolveReport(converged=converged, reason=reason, iterations=self.snes.getIterationNumber(),
                           linear_iterations=self.snes.getLinearSolveIterations(), residual_norm=float(norm),
                           min_det_F=min_det, seconds=elapsed)

    @property
    def pressure_ratio(self) -> float:
        """p/mu of the committed state."""
        return self._comm.bcast(float(self._X.array_r[-1]) if self._last else None, root=self._comm.size - 1)


def parabola_vertex(s: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """(s, p) at the vertex of the parabola through three points (s_i, p_i)."""
    a, b, c = np.polyfit(s, p, 2)
    if not a < 0.0:
        raise ValueError(f"the three points {list(zip(s, p))} do not bound a maximum")
    vertex = -b / (2 * a)
    return float(vertex), float(np.polyval([a, b, c], vertex))


def refine_limit(solver: VolumeControlSolver, states: dict, pressures: dict[float, float],
                 on_solve: Callable[[float, Step], None], log) -> tuple[float, float] | None:
    """(stretch, p/mu) of the largest pressure, refined by successive parabolic interpolation; None if the
    largest traced pressure is at an end of the trace (the limit point was not passed).

    ``states`` and ``pressures`` map the traced stretches to ``solver.state()`` and p/mu; ``on_solve(stretch,
    step)`` is called after each converged refinement solve (it may add that state to ``states``)."""
    stretches = sorted(states)
    pressures = dict(pressures)
    top = max(range(len(stretches)), key=lambda i: pressures[stretches[i]])
    if top in (0, len(stretches) - 1):
        return None
    points = stretches[top - 1: top + 2]
    for _ in range(MAX_REFINEMENTS):
        vertex, _ = parabola_vertex(np.array(points), np.array([pressures[s] for s in points]))
        if min(abs(vertex - s) for s in points) < STRETCH_TOL:
            break
        nearest = min(points, key=lambda s: abs(s - vertex))
        solver.restore(states[nearest])
        solver.target_volume = solver.reference_volume * vertex ** 3
        report = solver.solve()
        if not report.converged:
            raise LimitPointError(f"the refinement solve at inner stretch {vertex:.8g} (near the limit point) failed: "
                                  f"{report.reason} after {report.iterations} Newton iterations; the traced curve is in "
                                  f"history.csv. Try more study.load_steps")
        on_solve(vertex, Step(0.0, report, 0))
        pressures[vertex] = solver.pressure_ratio
        points = sorted(sorted(points + [vertex], key=lambda s: -pressures[s])[:3])
        log(f"  limit point refinement: stretch {vertex:.8f}, p/mu = {pressures[vertex]:.10g} "
            f"({report.iterations} Newton iterations)")
    best = max(points, key=lambda s: pressures[s])
    return best, pressures[best]
