"""Every DOLFINx-version-specific call, in one place (written for DOLFINx 0.5.2).

A later DOLFINx changes these names (``gmshio.model_to_mesh`` returns a
MeshData, ``fem.FunctionSpace`` becomes ``fem.functionspace``, ``form``
takes ``form_compiler_options``, ...): this module is the one edit.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import dolfinx.geometry
import dolfinx.io
import dolfinx.io.gmshio
import dolfinx.la
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

DOLFINX_VERSION = dolfinx.__version__

#: FFCx options used for every form; -O2 roughly halves JIT time against -O3
#: at no measurable cost in assembly for these kernels.
JIT_OPTIONS = {"cffi_extra_compile_args": ["-O2"], "cffi_libraries": ["m"]}
#: How long (s) a process waits for another process's compile of the same kernel before it looks at
#: the cache entry (FFCx's default, 10 s, is shorter than one compile on a loaded machine), and how
#: long it then waits for a compile that is really under way.
JIT_FIRST_WAIT, JIT_WAIT = 60, 600
_STALE_ENTRY = re.compile(r"remove (\S+\.c)\)")


def _jit(build: Callable[[dict], Any], comm: MPI.Comm, options: dict | None = None) -> Any:
    """``build(jit_params)`` that survives a cache entry left by a killed compile.

    FFCx claims a kernel by creating its empty ``.c`` file in the cache and marks it done with
    ``.c.cached``; a process killed in between leaves the claim behind, and every later process waits
    for it and fails. A claim still empty after ``JIT_FIRST_WAIT`` s is such a leftover (code
    generation writes the file within seconds): it is removed, with a warning, and the build retried.
    Under MPI rank 0 compiles and every rank raises together, so rank 0 decides for all.
    """
    params = dict(options or {})
    try:
        return build({**params, "timeout": JIT_FIRST_WAIT})
    except (TimeoutError, RuntimeError) as error:
        match = _STALE_ENTRY.search(" ".join(str(error).split())) if comm.rank == 0 else None
        if not comm.bcast(match is not None, root=0):
            raise
        entry = Path(match[1]) if match else None
        if entry is not None and entry.exists() and entry.stat().st_size == 0:
            entry.unlink(missing_ok=True)
            warnings.warn(f"removed a form-cache entry left by a killed compile ({entry}); compiling it again",
                          stacklevel=3)
    return build({**params, "timeout": JIT_WAIT})


def gmsh_model_to_mesh(model, comm: MPI.Comm, rank: int):
    """(mesh, cell_tags, facet_tags) from the gmsh model held on ``rank``."""
    return dolfinx.io.gmshio.model_to_mesh(model, comm, rank, gdim=3)


def vector_space(mesh, degree: int):
    """Continuous Lagrange vector space of the given degree."""
    element = ufl.VectorElement("Lagrange", mesh.ufl_cell(), degree)
    return _jit(lambda jit: dolfinx.fem.FunctionSpace(mesh, element, jit_params=jit), mesh.comm)


def scalar_space(mesh, family: str, degree: int):
    return _jit(lambda jit: dolfinx.fem.FunctionSpace(mesh, (family, degree), jit_params=jit), mesh.comm)


def _comm_of(expr) -> MPI.Comm:
    """The communicator of the mesh a UFL form, expression or (nested) list of forms is defined on."""
    if isinstance(expr, (list, tuple)):
        return next((comm for comm in map(_comm_of, expr) if comm is not None), MPI.COMM_WORLD)
    if expr is None:
        return None
    domain = expr.ufl_domain() if isinstance(expr, ufl.Form) else ufl.domain.extract_unique_domain(expr)
    return domain.ufl_cargo().comm


def compile_form(expr: ufl.Form):
    """JIT-compile a UFL form (fresh option dicts: DOLFINx 0.5 mutates its defaults)."""
    return _jit(lambda jit: dolfinx.fem.form(expr, form_compiler_params={}, jit_params=jit), _comm_of(expr), JIT_OPTIONS)


def interpolation_expression(expr, space) -> dolfinx.fem.Expression:
    """An expression to interpolate into ``space`` (at its interpolation points)."""
    points = space.element.interpolation_points()
    return _jit(lambda jit: dolfinx.fem.Expression(expr, points, jit_params=jit), space.mesh.comm)


def quadrature_expression(expr, points: np.ndarray) -> dolfinx.fem.Expression:
    """An expression evaluated at given reference points of every cell."""
    return _jit(lambda jit: dolfinx.fem.Expression(expr, points, jit_params=jit), _comm_of(expr))


def assemble_scalar(form, comm: MPI.Comm) -> float:
    """Assemble a compiled functional and sum it over all ranks."""
    return comm.allreduce(dolfinx.fem.assemble_scalar(form), op=MPI.SUM)


def create_vector(form) -> PETSc.Vec:
    return dolfinx.fem.petsc.create_vector(form)


def create_matrix(form) -> PETSc.Mat:
    return dolfinx.fem.petsc.create_matrix(form)


def assemble_residual(b: PETSc.Vec, residual, jacobian, bcs, x: PETSc.Vec) -> None:
    """b = residual(x) with homogeneous Dirichlet rows (Newton convention).

    The lifting b -= J (g - x) on the Dirichlet columns is skipped where it is zero, x already holding
    every prescribed value: a cell-by-cell assembly of the Jacobian's action that would add nothing."""
    with b.localForm() as b_local:
        b_local.set(0.0)
    dolfinx.fem.petsc.assemble_vector(b, residual)
    if not _holds_dirichlet_values(x, bcs):
        dolfinx.fem.petsc.apply_lifting(b, [jacobian], bcs=[bcs], x0=[x], scale=-1.0)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    dolfinx.fem.petsc.set_bc(b, bcs, x, -1.0)


def _holds_dirichlet_values(x: PETSc.Vec, bcs) -> bool:
    """Whether x equals every condition's value at its owned dofs on all ranks (collective). Only constant
    values are compared: a condition with a Function value counts as not held."""
    held = True
    values = x.array_r
    for bc in bcs:
        g = bc.value
        if not isinstance(g, dolfinx.cpp.fem.Constant_float64) or np.size(g.value) != 1:
            held = False
            break
        dofs, owned = bc.dof_indices()
        if np.any(values[dofs[:owned]] != float(g.value)):
            held = False
            break
    return bool(x.comm.tompi4py().allreduce(held, op=MPI.LAND))


def assemble_vector(form) -> PETSc.Vec:
    """A compiled linear form assembled with no boundary conditions, ghost contributions summed."""
    b = dolfinx.fem.petsc.assemble_vector(form)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    return b


def zero_dirichlet_rows(b: PETSc.Vec, bcs) -> None:
    """b = 0 on the (homogeneous) Dirichlet dofs."""
    dolfinx.fem.petsc.set_bc(b, bcs)


def assemble_jacobian(A: PETSc.Mat, jacobian, bcs, diagonal: float = 1.0) -> None:
    """A = jacobian with identity rows and columns on Dirichlet dofs."""
    A.zeroEntries()
    dolfinx.fem.petsc.assemble_matrix(A, jacobian, bcs=bcs, diagonal=diagonal)
    A.assemble()


def assemble_matrix(form, bcs=(), diagonal: float = 1.0) -> PETSc.Mat:
    A = dolfinx.fem.petsc.assemble_matrix(form, bcs=list(bcs), diagonal=diagonal)
    A.assemble()
    return A


def dirichlet_zero(space, dofs: np.ndarray):
    """Homogeneous Dirichlet condition on the given dofs of a (sub)space."""
    return dolfinx.fem.dirichletbc(PETSc.ScalarType(0), dofs, space)


def dirichlet_constant(space, dofs: np.ndarray, value: dolfinx.fem.Constant):
    """Dirichlet condition u = value (a Constant the caller may change between solves) on the given dofs."""
    return dolfinx.fem.dirichletbc(value, dofs, space)


def dirichlet_function(value, dofs: np.ndarray):
    """Dirichlet condition u = value (a Function of the whole space, changeable between solves) on the given dofs."""
    return dolfinx.fem.dirichletbc(value, dofs)


def locate_facet_dofs(space, facets: np.ndarray, tdim: int = 2) -> np.ndarray:
    return dolfinx.fem.locate_dofs_topological(space, tdim, facets)


def locate_sub_dofs_geometrical(sub, marker) -> np.ndarray:
    """Dofs (numbered in the parent space) of a vector component where ``marker(x)``."""
    collapsed, _ = sub.collapse()
    return dolfinx.fem.locate_dofs_geometrical((sub, collapsed), marker)[0]


def count_owned(space, dofs: np.ndarray) -> int:
    """How many of these local (unrolled) dofs this rank owns."""
    return int(np.count_nonzero(dofs < space.dofmap.index_map.size_local * space.dofmap.index_map_bs))


def function(space, name: str):
    f = dolfinx.fem.Function(space)
    f.name = name
    return f


def constant(mesh, value: float) -> dolfinx.fem.Constant:
    return dolfinx.fem.Constant(mesh, PETSc.ScalarType(value))


def mesh_geometry_degree(mesh) -> int:
    return mesh.geometry.cmap.degree


def xdmf_file(comm: MPI.Comm, path: str, mode: str = "w"):
    return dolfinx.io.XDMFFile(comm, path, mode)


def vtk_file(comm: MPI.Comm, path: str, mode: str = "w"):
    return dolfinx.io.VTKFile(comm, path, mode)


def xdmf_stores_fields(function) -> bool:
    """Whether XDMFFile.write_function can store functions on ``function``'s mesh (collective).

    DOLFINx 0.5.2's XDMF writer evaluates each function at every cell's geometry nodes by pulling the node back
    to the reference cell with Newton's method, which fails (a RuntimeError on the ranks holding such cells) on
    strongly curved coarse cells; VTKFile stores the dofs directly. The same evaluation is tried here on every
    rank, and the answer agreed, so no rank enters a collective write that another rank leaves."""
    mesh = function.function_space.mesh
    if mesh_geometry_degree(mesh) == 1:
        return True
    dofmap = mesh.geometry.dofmap
    cells = np.arange(mesh.topology.index_map(mesh.topology.dim).size_local, dtype=np.int32)
    nodes = dofmap.array.reshape(len(dofmap.offsets) - 1, -1)[cells]  # one cell type: equal-length rows
    try:
        function.eval(mesh.geometry.x[nodes.ravel()], np.repeat(cells, nodes.shape[1]))
        fine = True
    except RuntimeError:
        fine = False
    return mesh.comm.allreduce(fine, op=MPI.LAND)


def interpolation_matrix(coarse, fine) -> PETSc.Mat:
    """The matrix interpolating ``coarse``-space coefficients into ``fine`` (same mesh), rows in fine's layout."""
    P = dolfinx.cpp.fem.petsc.interpolation_matrix(coarse._cpp_object, fine._cpp_object)
    P.assemble()
    return P


def dirichlet_global_rows(space, bcs) -> np.ndarray:
    """Global (unrolled) row numbers of the owned dofs of ``space`` that the ``bcs`` constrain."""
    first = space.dofmap.index_map.local_range[0] * space.dofmap.index_map_bs
    rows = [dofs[:ghost] for dofs, ghost in (bc.dof_indices() for bc in bcs)]
    return (np.concatenate(rows) if rows else np.zeros(0, dtype=np.int32)).astype(PETSc.IntType) + first


def global_size(space) -> int:
    return space.dofmap.index_map.size_global * space.dofmap.index_map_bs


def orthonormalize(vectors: list) -> None:
    dolfinx.la.orthonormalize(vectors)


def scatter_forward(function) -> None:
    function.x.scatter_forward()


def evaluate_at_points(function, points: np.ndarray) -> np.ndarray:
    """Values (n, block size) of ``function`` at points (n, 3), on every rank; each point is evaluated in an owned cell.

    Raises ValueError if a point lies in no cell of the mesh.
    """
    mesh = function.function_space.mesh
    comm = mesh.comm
    tree = dolfinx.geometry.BoundingBoxTree(mesh, mesh.topology.dim)
    colliding = dolfinx.geometry.compute_colliding_cells(mesh, dolfinx.geometry.compute_collisions(tree, points), points)
    owned = mesh.topology.index_map(mesh.topology.dim).size_local
    index, cells = [], []
    for i in range(len(points)):
        mine = [cell for cell in colliding.links(i) if cell < owned]
        if mine:
            index.append(i)
            cells.append(mine[0])
    values = np.zeros((len(points), function.function_space.dofmap.index_map_bs))
    found = np.zeros(len(points))
    if index:
        values[index] = function.eval(points[index], np.array(cells, dtype=np.int32))
        found[index] = 1.0
    values, found = comm.allreduce(values, op=MPI.SUM), comm.allreduce(found, op=MPI.SUM)
    if np.any(found == 0):
        raise ValueError(f"{int(np.count_nonzero(found == 0))} point(s) lie outside the mesh, e.g. {points[found == 0][0]}")
    return values / found[:, None]


def tutorial_newton(residual_form: ufl.Form, u, bcs: list):
    """DOLFINx 0.5's own NonlinearProblem and NewtonSolver, as its tutorial builds them (benchmarks/baseline.py)."""
    import dolfinx.nls.petsc

    problem = dolfinx.fem.petsc.NonlinearProblem(residual_form, u, bcs)
    return problem, dolfinx.nls.petsc.NewtonSolver(u.function_space.mesh.comm, problem)


def create_vector_block(forms: list) -> PETSc.Vec:
    """A ghosted block vector for a list of compiled linear forms (one block per field, owned dofs first)."""
    return dolfinx.fem.petsc.create_vector_block(forms)


def create_matrix_block(forms: list) -> PETSc.Mat:
    """A monolithic matrix for a rectangular list of lists of compiled bilinear forms (None: an empty block)."""
    return dolfinx.fem.petsc.create_matrix_block(forms)


def assemble_residual_block(b: PETSc.Vec, residuals: list, jacobians: list, bcs, x: PETSc.Vec) -> None:
    """Block b = residual(x) with homogeneous Dirichlet rows (Newton convention), ghosts summed."""
    with b.localForm() as b_local:
        b_local.set(0.0)
    dolfinx.fem.petsc.assemble_vector_block(b, residuals, jacobians, bcs=bcs, x0=x, scale=-1.0)


def assemble_matrix_block(A: PETSc.Mat, forms: list, bcs, diagonal: float = 1.0) -> None:
    """A = the block forms with ``diagonal`` on Dirichlet rows and columns."""
    A.zeroEntries()
    dolfinx.fem.petsc.assemble_matrix_block(A, forms, bcs=bcs, diagonal=diagonal)
    A.assemble()


def block_to_functions(x: PETSc.Vec, functions: list) -> None:
    """Copy a block vector's owned parts into the functions (in block order) and update their ghosts."""
    maps = [(f.function_space.dofmap.index_map, f.function_space.dofmap.index_map_bs) for f in functions]
    for f, part in zip(functions, dolfinx.cpp.la.petsc.get_local_vectors(x, maps)):
        f.x.array[:len(part)] = part
        f.x.scatter_forward()


def functions_to_block(functions: list, x: PETSc.Vec) -> None:
    """Copy the functions' owned values into a block vector (in block order) and update its ghosts."""
    maps = [(f.function_space.dofmap.index_map, f.function_space.dofmap.index_map_bs) for f in functions]
    owned = [f.x.array[:m.size_local * bs] for f, (m, bs) in zip(functions, maps)]
    dolfinx.cpp.la.petsc.scatter_local_vectors(x, owned, maps)
    x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)


def first_block(x: PETSc.Vec, function) -> PETSc.Vec:
    """The first block of a (not necessarily ghosted) block vector as a vector of ``function``'s space."""
    space = function.function_space
    size = space.dofmap.index_map.size_local * space.dofmap.index_map_bs
    part = function.vector.copy()
    part.array[:] = x.array_r[:size]
    part.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    return part
