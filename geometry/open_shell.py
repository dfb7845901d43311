"""Gmsh builder for the open (cap-removed) shell of thesis chapter 3.

The reference shell is 1 <= |X| <= outer_ratio (units of R_I) with the polar
angle Theta (from the north pole, +z) limited to Theta <= rim_angle: the cap
around the south pole is removed, the opening angle is pi - rim_angle. The
problem is axisymmetric, so one quarter (x, y >= 0) is meshed, bounded by the
symmetry planes x = 0 and y = 0 (sector ``"open-quarter"``). The cut face
Theta = rim_angle is the group ``rim``.

The shell is built as two conforming latitude bands split at Theta =
support_angle, so the circle bounding the polar support patch of the inner
face (``workbench/fem/discretisation.py``) is made of mesh edges, and the north
pole is a mesh vertex. The in-plane size is graded from h / rim_refinement
on the rim to h at ``GRADING_DISTANCE`` from it. Gmsh's optimiser is run on
more cells than by default (``OPTIMIZE_THRESHOLD``): a shell one element thick
otherwise keeps an occasional sliver with all four vertices on one sphere,
whose curved facets get wrong normals (3 % off in the pressure resultant);
a mesh that still has one is refused.
"""

from __future__ import annotations

import math

import gmsh
from mpi4py import MPI

from geometry.shell import GROUPS, ShellMesh, default_mesh_size, mesh_model, name_groups
from workbench.core.failures import StudyFailure

SECTOR = "open-quarter"
#: Distance (units of R_I) from the rim over which the element size grows back to h.
GRADING_DISTANCE = 0.3
#: Gmsh Mesh.OptimizeThreshold: cells below this quality are optimised (gmsh's default is 0.3).
OPTIMIZE_THRESHOLD = 0.5


def build_open_shell(
    comm: MPI.Comm,
    outer_ratio: float,
    rim_angle: float,
    *,
    support_angle: float,
    mesh_size: float | None = None,
    rim_refinement: float = 3.0,
    geometric_order: int = 2,
) -> ShellMesh:
    """Mesh the quarter open shell Theta <= rim_angle (rad) with tetrahedra; groups inner, outer, rim, symmetry_x|y."""
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio must exceed 1, got {outer_ratio}")
    if not 0.0 < support_angle < rim_angle < math.pi:
        raise ValueError(f"need 0 < support_angle < rim_angle < pi, got {support_angle}, {rim_angle}")
    h = default_mesh_size(outer_ratio) if mesh_size is None else mesh_size

    def build() -> None:
        _build_bands(outer_ratio, rim_angle, support_angle)
        name_groups(outer_ratio, planes="xy", other="rim")
        _grade_toward_rim(h, h / rim_refinement)
        gmsh.option.setNumber("Mesh.OptimizeThreshold", OPTIMIZE_THRESHOLD)

    shell = mesh_model(comm, build, outer_ratio, SECTOR, h, geometric_order)
    if shell.report.cells_on_one_face:
        raise StudyFailure(f"the open-shell mesh has {shell.report.cells_on_one_face} sliver cell(s) with all vertices on one "
                           f"face, whose normals are wrong; change geometry.mesh_size slightly (now {h:.4g} R_I)")
    return shell


def _build_bands(outer_ratio: float, rim_angle: float, support_angle: float) -> None:
    """Two annular sectors of the meridian plane y = 0 (Theta in [0, support_angle] and
    [support_angle, rim_angle]) revolved a quarter turn about the z axis, then fragmented
    so the two bands share their interface. The rim is the revolved ray Theta = rim_angle (a cone)."""
    occ = gmsh.model.occ
    centre = occ.addPoint(0, 0, 0)
    angles = (0.0, support_angle, rim_angle)
    points = {(radius, i): occ.addPoint(radius * math.sin(a), 0, radius * math.cos(a))
              for radius in (1.0, outer_ratio) for i, a in enumerate(angles)}
    rays = [occ.addLine(points[1.0, i], points[outer_ratio, i]) for i in range(3)]
    faces = []
    for i in (0, 1):
        inner = occ.addCircleArc(points[1.0, i], centre, points[1.0, i + 1])
        outer = occ.addCircleArc(points[outer_ratio, i + 1], centre, points[outer_ratio, i])
        loop = occ.addCurveLoop([inner, rays[i + 1], outer, rays[i]])
        faces.append((2, occ.addPlaneSurface([loop])))
    revolved = occ.revolve(faces, 0, 0, 0, 0, 0, 1, math.pi / 2)
    bands = [entity for entity in revolved if entity[0] == 3]
    occ.fragment(bands[:1], bands[1:])
    occ.remove([(0, centre)])
    occ.synchronize()


def _grade_toward_rim(h: float, h_rim: float) -> None:
    """Element size h_rim on the rim face, growing linearly to h at GRADING_DISTANCE from it."""
    rim = gmsh.model.getEntitiesForPhysicalGroup(2, GROUPS["rim"])
    field = gmsh.model.mesh.field
    distance = field.add("Distance")
    field.setNumbers(distance, "FacesList", list(rim))
    threshold = field.add("Threshold")
    field.setNumber(threshold, "InField", distance)
    field.setNumber(threshold, "SizeMin", h_rim)
    field.setNumber(threshold, "SizeMax", h)
    field.setNumber(threshold, "DistMin", 0.0)
    field.setNumber(threshold, "DistMax", GRADING_DISTANCE)
    field.setAsBackgroundMesh(threshold)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
