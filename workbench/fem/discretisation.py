"""From a shell mesh to a displacement space, its constraints and measures.

Rigid-body motion is removed in one of two ways, both reaction-free for the
self-equilibrated loads of a closed shell:

- octant: the symmetry planes (u . e_x = 0 on x = 0, and so on);
- full shell: a 3-2-1 support at three points of the inner face on the axes,
  N = (0, 0, 1): u_x = u_y = 0; S = (0, 0, -1): u_x = u_y = 0;
  E = (1, 0, 0): u_y = u_z = 0. These six conditions fix the six rigid
  modes (they are independent) and a spherically symmetric displacement
  satisfies them exactly, so they pin the gauge without loading the shell;
  ``tests/test_inflation.py`` checks that the full shell gives the octant's
  answer;
- open quarter (``geometry/open_shell.py``): the planes x = 0 and y = 0
  leave the axial translation, which the open-angle study removes with
  ``axial_support`` (a declared support patch, or the pole point as a gauge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ufl
from mpi4py import MPI

from forms import FormContext
from geometry.shell import GROUPS, ShellMesh
from workbench.fem import compat

_AXIS = {"symmetry_x": 0, "symmetry_y": 1, "symmetry_z": 2}
#: (point on the inner face, constrained components), the 3-2-1 support.
_POINT_SUPPORTS = (
    ((0.0, 0.0, 1.0), (0, 1)),
    ((0.0, 0.0, -1.0), (0, 1)),
    ((1.0, 0.0, 0.0), (1, 2)),
)


@dataclass
class Discretisation:
    """A displacement field on a shell with its constraints and measures."""

    shell: ShellMesh
    V: object  # dolfinx.fem.FunctionSpace (vector Lagrange)
    u: object  # dolfinx.fem.Function
    bcs: list
    ctx: FormContext
    degree: int
    quadrature_degree: int

    @property
    def dofs(self) -> int:
        return compat.global_size(self.V)

    @property
    def comm(self):
        return self.shell.mesh.comm

    @property
    def sector_copies(self) -> int:
        """How many copies of the meshed sector make the whole shell."""
        return {"octant": 8, "open-quarter": 4, "full": 1}[self.shell.sector]


def discretise(shell: ShellMesh, degree: int, quadrature_degree: int) -> Discretisation:
    """Vector Lagrange space of ``degree``, constraints, and measures of ``quadrature_degree``."""
    V = compat.vector_space(shell.mesh, degree)
    u = compat.function(V, "displacement")
    metadata = {"quadrature_degree": quadrature_degree}
    dx = ufl.Measure("dx", domain=shell.mesh, metadata=metadata)
    ds = ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags, metadata=metadata)
    ctx = FormContext(u=u, v=ufl.TestFunction(V), dx=dx, ds=ds, groups=GROUPS)
    bcs = _symmetry_bcs(shell, V) if shell.symmetry_planes else _point_support_bcs(shell, V)
    return Discretisation(shell, V, u, bcs, ctx, degree, quadrature_degree)


def _symmetry_bcs(shell: ShellMesh, V) -> list:
    bcs = []
    for plane in shell.symmetry_planes:
        sub = V.sub(_AXIS[plane])
        dofs = compat.locate_facet_dofs(sub, shell.facets(plane))
        bcs.append(compat.dirichlet_zero(sub, dofs))
    return bcs


def _point_support_bcs(shell: ShellMesh, V) -> list:
    """The 3-2-1 support at the inner-face nodes in the directions of _POINT_SUPPORTS (the innermost node on each
    axis ray, so a radially perturbed mesh, geometry.imperfection, is held at the same points)."""
    tol = 1e-8
    bcs = []
    found = 0
    for point, components in _POINT_SUPPORTS:
        direction = np.array(point)[:, None]
        radii = []

        def on_ray(x: np.ndarray, direction: np.ndarray = direction, radii: list = radii) -> np.ndarray:
            radius = np.linalg.norm(x, axis=0)
            mask = np.linalg.norm(x / radius - direction, axis=0) < tol
            radii.extend(radius[mask])
            return mask

        compat.locate_sub_dofs_geometrical(V.sub(components[0]), on_ray)
        inner = shell.mesh.comm.allreduce(min(radii, default=np.inf), op=MPI.MIN)
        for component in components:
            sub = V.sub(component)
            dofs = compat.locate_sub_dofs_geometrical(
                sub, lambda x, direction=direction, inner=inner: (
                    np.linalg.norm(x / np.linalg.norm(x, axis=0) - direction, axis=0) < tol)
                & (np.abs(np.linalg.norm(x, axis=0) - inner) < tol))
            found += compat.count_owned(V, dofs)
            bcs.append(compat.dirichlet_zero(sub, dofs))
    found = shell.mesh.comm.allreduce(found)
    if found != 6:
        raise RuntimeError(f"the 3-2-1 support found {found} of its 6 point dofs: the poles and (1, 0, 0) must be mesh vertices")
    return bcs


def axial_support(disc: Discretisation, polar_angle: float, value=None) -> tuple[object, np.ndarray]:
    """u_z = 0 (or ``value``, a Constant) on the inner face within ``polar_angle`` (rad) of the north pole;
    0 means the pole point alone.

    Returns the condition and its dofs (local, in the parent space), whose
    residual entries are the support's reaction. Raises if no dof is found.
    """
    sub = disc.V.sub(2)
    cos_limit = np.cos(polar_angle) - 1e-9

    def patch(x: np.ndarray) -> np.ndarray:
        radius = np.linalg.norm(x, axis=0)
        return (np.abs(radius - 1.0) < 1e-8) & (x[2] >= cos_limit * radius)

    dofs = compat.locate_sub_dofs_geometrical(sub, patch)
    if disc.comm.allreduce(compat.count_owned(disc.V, dofs)) == 0:
        raise RuntimeError(f"no inner-face node within {polar_angle} rad of the north pole: the pole must be a mesh vertex")
    bc = compat.dirichlet_zero(sub, dofs) if value is None else compat.dirichlet_constant(sub, dofs, value)
    return bc, dofs
