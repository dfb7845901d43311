"""Gmsh builders for spherical shells.

All lengths are nondimensional, in units of the inner radius R_I: the inner
face is the unit sphere and the outer face has radius ``outer_ratio`` =
R_O / R_I. Gmsh runs on rank 0 only; the mesh is then distributed by DOLFINx.

Entities are never picked by number: every face is identified once, here,
by its geometry, and handed on as a named physical group (``GROUPS``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gmsh
import numpy as np
import ufl
from mpi4py import MPI

from workbench.core.failures import StudyFailure
from workbench.fem import compat

#: Physical group tags, by name. Facet groups and the single cell group.
GROUPS: dict[str, int] = {
    "shell": 1,
    "inner": 1,
    "outer": 2,
    "symmetry_x": 3,  # the plane x = 0 (normal along x)
    "symmetry_y": 4,
    "symmetry_z": 5,
    "rim": 6,  # the cut face of an open shell (geometry/open_shell.py)
}
SECTORS = ("octant", "full")
#: The symmetry planes each sector is bounded by.
SECTOR_PLANES = {"octant": ("symmetry_x", "symmetry_y", "symmetry_z"), "full": (), "open-quarter": ("symmetry_x", "symmetry_y")}


@dataclass(frozen=True)
class MeshReport:
    """What a user should know about a mesh before trusting its answer."""

    cells: int
    nodes: int
    min_quality: float  # 12 (3V)^(2/3) / sum(l^2): 1 for a regular tetrahedron
    mean_quality: float
    elements_through_thickness: float  # thickness / median radial extent of a cell
    cells_on_one_face: int  # slivers with all four vertices on the inner or on the outer sphere (wrong face normals)
    mesh_size: float  # target edge length, in units of R_I
    geometric_order: int
    sector: str

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ShellMesh:
    """A distributed shell mesh with its named facet groups."""

    mesh: object  # dolfinx.mesh.Mesh
    cell_tags: object
    facet_tags: object
    report: MeshReport
    sector: str
    outer_ratio: float

    def facets(self, name: str) -> np.ndarray:
        """Local indices of the facets in the named group."""
        return self.facet_tags.find(GROUPS[name])

    @property
    def symmetry_planes(self) -> tuple[str, ...]:
        return SECTOR_PLANES[self.sector]


def default_mesh_size(outer_ratio: float) -> float:
    """Automatic in-plane element size (units of R_I) for P2 on curved cells.

    Four thicknesses, capped at 0.15 R_I: one element through the thickness
    of a thin shell, which P2 on order-2 geometry resolves (see benchmarks).
    """
    return min(4.0 * (outer_ratio - 1.0), 0.15)


def build_shell(
    comm: MPI.Comm,
    outer_ratio: float,
    *,
    sector: str = "octant",
    mesh_size: float | None = None,
    geometric_order: int = 2,
) -> ShellMesh:
    """Mesh the shell 1 <= |X| <= outer_ratio with tetrahedra.

    ``sector="octant"`` meshes x, y, z >= 0 with the three symmetry planes as
    groups; ``"full"`` meshes the whole shell as eight conforming octants, so
    the poles and the points on the axes are mesh vertices.
    """
    if sector not in SECTORS:
        raise ValueError(f"sector must be one of {SECTORS}, got {sector!r}")
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio must exceed 1, got {outer_ratio}")
    h = default_mesh_size(outer_ratio) if mesh_size is None else mesh_size

    def build() -> None:
        _build_occ_shell(outer_ratio, sector)
        name_groups(outer_ratio)

    return mesh_model(comm, build, outer_ratio, sector, h, geometric_order)


def mesh_model(comm: MPI.Comm, build, outer_ratio: float, sector: str, h: float, geometric_order: int) -> ShellMesh:
    """Run ``build()`` (geometry, named groups, optional size fields) on rank 0, mesh it, distribute it."""

    def build_and_mesh() -> None:
        build()
        set_mesh_sizes(h)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.model.mesh.generate(3)
        gmsh.model.mesh.setOrder(geometric_order)
        if sector == "full" and geometric_order > 1:
            _unfold_curved_cells()

    return distribute(comm, build_and_mesh, lambda: _report(outer_ratio, h, geometric_order, sector), sector, outer_ratio)


def set_mesh_sizes(h: float) -> None:
    """Gmsh's element size between h/4 and h (units of R_I), not refined by curvature."""
    gmsh.option.setNumber("Mesh.MeshSizeMax", h)
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.25 * h)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)


def distribute(comm: MPI.Comm, build, describe, sector: str, outer_ratio: float) -> ShellMesh:
    """Run ``build()`` on rank 0 (it leaves a meshed gmsh model with named groups) and distribute the mesh;
    ``describe()`` (on rank 0, after the build) gives its MeshReport."""
    report = None
    gmsh.initialize()
    try:
        if comm.rank == 0:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.add("shell")
            build()
            report = describe()
        mesh, cell_tags, facet_tags = compat.gmsh_model_to_mesh(gmsh.model, comm, 0)
        if comm.rank == 0:
            gmsh.model.remove()
    finally:
        gmsh.finalize()
    report = comm.bcast(report, root=0)
    shell = ShellMesh(mesh, cell_tags, facet_tags, report, sector, outer_ratio)
    if sector == "full":
        check_closed_faces(shell)
    return shell


def check_closed_faces(shell: ShellMesh) -> None:
    """Refuse a full-shell mesh whose inner or outer face does not close: int N ds must vanish on a closed face.

    Measured with the former mirrored construction (see _build_occ_shell) at h = 0.15 R_I (R_O/R_I = 1.02):
    |int N ds| = 0.013 on the inner face, and a follower pressure on it pushed the shell sideways by 5.5e-3 R_I,
    a wrong answer without an error. Folded curved cells do the same (see _unfold_curved_cells); the faces of
    today's construction close to 3e-15 of their area."""
    ds = ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags)
    normal = ufl.FacetNormal(shell.mesh)
    for name in ("inner", "outer"):
        area = compat.assemble_scalar(compat.compile_form(1.0 * ds(GROUPS[name])), shell.mesh.comm)
        net = math.sqrt(sum(compat.assemble_scalar(compat.compile_form(normal[i] * ds(GROUPS[name])), shell.mesh.comm) ** 2
                            for i in range(3)))
        if net > 1e-8 * area:
            raise StudyFailure(
                f"the full-shell mesh's {name} face does not close: its normals integrate to {net:.3g} (0 on a closed "
                f"face, area {area:.4g}), so a pressure on it would push the shell sideways (min cell quality "
                f"{shell.report.min_quality:.3g}, {shell.report.mesh_size:.4g} R_I); a smaller geometry.mesh_size "
                "curves the cells less")


def _build_occ_shell(outer_ratio: float, sector: str) -> None:
    """The sector's OCC model: the octant x, y, z >= 0, or the full shell as that octant and seven rigid
    rotations of it, fragmented into eight conforming volumes.

    Rotations, not mirror images: ``occ.symmetrize`` is a general transform, which turns the spheres, planes,
    circles and lines into B-splines and trimmed curves. Gmsh meshes a curve that is not a straight line with
    at least Mesh.MinimumCurveNodes = 3 nodes, so each of the three mirrored radial edges (on the negative
    axes, R_O - R_I long) got a node in mid-thickness; the flat tetrahedra around it folded over once curved,
    and the inner face's normals integrated to 0.013 (h = 0.15 R_I, R_O/R_I = 1.02) instead of 0.

    The full shell's points get the octant's size: gmsh gives a point without one a tenth of the model's
    bounding-box diagonal, which caps the element size (at 0.177 R_I for R_O/R_I = 1.02) and is twice as
    large for the whole sphere; so at every mesh size the full shell is as fine as eight octants.
    """
    occ = gmsh.model.occ
    quarter = math.pi / 2
    outer = occ.addSphere(0, 0, 0, outer_ratio, angle1=0, angle2=quarter, angle3=quarter)
    inner = occ.addSphere(0, 0, 0, 1.0, angle1=0, angle2=quarter, angle3=quarter)
    octant, _ = occ.cut([(3, outer)], [(3, inner)])
    if sector == "full":
        occ.synchronize()
        box = gmsh.model.getBoundingBox(-1, -1)
        point_size = math.dist(box[:3], box[3:]) / 10
        pieces = list(octant)
        for turns in (1, 2, 3):  # about z: the four octants with z >= 0
            turned = occ.copy(octant)
            occ.rotate(turned, 0, 0, 0, 0, 0, 1, turns * quarter)
            pieces += turned
        lower = occ.copy(pieces)  # half a turn about x: (x, y, z) -> (x, -y, -z), the four with z <= 0
        occ.rotate(lower, 0, 0, 0, 1, 0, 0, math.pi)
        occ.fragment(pieces[:1], pieces[1:] + lower)
    occ.synchronize()
    if sector == "full":
        gmsh.model.mesh.setSize(gmsh.model.getEntities(0), point_size)


#: Where a curved tetrahedron's Jacobian is sampled for folds (gmsh's reference coordinates): its four vertices,
#: six mid-edge nodes, centroid, and a point near each vertex.
_FOLD_SAMPLES = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5], [0.5, 0.5, 0],
                          [0.5, 0, 0.5], [0, 0.5, 0.5], [0.25, 0.25, 0.25], [0.1, 0.1, 0.1], [0.7, 0.1, 0.1],
                          [0.1, 0.7, 0.1], [0.1, 0.1, 0.7]], dtype=float)


def _folded_cells() -> int:
    """How many of gmsh's tetrahedra have a Jacobian determinant <= 0 at one of ``_FOLD_SAMPLES``."""
    folded = 0
    for cell_type in gmsh.model.mesh.getElementTypes(3):
        _, det, _ = gmsh.model.mesh.getJacobians(cell_type, _FOLD_SAMPLES.ravel())
        folded += int(np.count_nonzero(det.reshape(-1, len(_FOLD_SAMPLES)).min(axis=1) <= 0))
    return folded


def _unfold_curved_cells() -> None:
    """Curve the cells again where curving them (setOrder) folded some: gmsh's elastic analogy, which keeps the
    nodes of the faces on their spheres and moves the interior high-order nodes; then, if a fold is left,
    gmsh's high-order optimizer. A mesh without folds is left as it is.

    A folded cell flips its facet normal, so a face with folded cells need not close. Measured on the full
    shell, cells folded by curving / left after the elastic analogy: R_O/R_I = 1.02, none at h <= 0.15 R_I,
    22 / 0 at 0.18-0.7 R_I (one mesh: the size is capped), 987 / 0 at 1.0 R_I; R_O/R_I = 1.01, 1369 / 0 at
    0.15 R_I (where the optimizer alone took 115 s); R_O/R_I = 1.05, 1.1, 1.5 and 3, none from 0.1 R_I to
    R_O. Cells fold where they are 10-50 thicknesses wide and their curved faces bow by a good part of the
    thickness.
    """
    if not _folded_cells():
        return
    gmsh.model.mesh.optimize("HighOrderElastic")
    if _folded_cells():
        try:
            gmsh.model.mesh.optimize("HighOrder")
        except Exception:  # gmsh raises a bare Exception when it cannot reach its target; check_closed_faces judges the result
            pass


def name_groups(outer_ratio: float, planes: str = "xyz", other: str | None = None) -> None:
    """Classify each boundary face by its geometry and name it (``other``: the name of any remaining face)."""
    volumes = [tag for _, tag in gmsh.model.getEntities(3)]
    gmsh.model.addPhysicalGroup(3, volumes, GROUPS["shell"])
    gmsh.model.setPhysicalName(3, GROUPS["shell"], "shell")
    boundary = gmsh.model.getBoundary([(3, v) for v in volumes], combined=True, oriented=False)
    members: dict[str, list[int]] = {name: [] for name in ("inner", "outer", "symmetry_x", "symmetry_y", "symmetry_z", "rim")}
    for _, tag in boundary:
        members[_classify_face(tag, outer_ratio, planes, other)].append(tag)
    for name, tags in members.items():
        if tags:
            gmsh.model.addPhysicalGroup(2, tags, GROUPS[name])
            gmsh.model.setPhysicalName(2, GROUPS[name], name)


def _classify_face(tag: int, outer_ratio: float, planes: str = "xyz", other: str | None = None) -> str:
    """Name a face from a point in its interior: sphere by radius, plane by its zero coordinate, else ``other``."""
    lo, hi = gmsh.model.getParametrizationBounds(2, tag)
    point = np.array(gmsh.model.getValue(2, tag, [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2]))
    radius = np.linalg.norm(point)
    tol = 1e-7 * outer_ratio
    if abs(radius - 1.0) < tol:
        return "inner"
    if abs(radius - outer_ratio) < tol:
        return "outer"
    x_min, y_min, z_min, x_max, y_max, z_max = gmsh.model.getBoundingBox(2, tag)
    for axis, (a, b) in zip("xyz", ((x_min, x_max), (y_min, y_max), (z_min, z_max))):
        if axis in planes and abs(a) < tol and abs(b) < tol:
            return f"symmetry_{axis}"
    if other is not None:
        return other
    raise RuntimeError(f"gmsh face {tag} is neither spherical nor a symmetry plane (point {point})")


def _report(outer_ratio: float, h: float, order: int, sector: str) -> MeshReport:
    """Shape quality and elements through the thickness from the linear vertices."""
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    xyz = np.empty((int(node_tags.max()) + 1, 3))
    xyz[node_tags.astype(np.int64)] = coords.reshape(-1, 3)
    elem_types, _, elem_nodes = gmsh.model.mesh.getElements(3)
    nodes_per_cell = gmsh.model.mesh.getElementProperties(elem_types[0])[3]
    vertices = elem_nodes[0].reshape(-1, nodes_per_cell)[:, :4].astype(np.int64)
    p = xyz[vertices]
    edges = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    sum_l2 = sum(np.sum((p[:, i] - p[:, j]) ** 2, axis=1) for i, j in edges)
    volume = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))) / 6
    quality = 12 * (3 * volume) ** (2 / 3) / sum_l2
    radii = np.linalg.norm(p, axis=2)
    radial_extent = radii.max(axis=1) - radii.min(axis=1)
    tol = 1e-7 * outer_ratio
    on_one_face = np.all(np.abs(radii - 1.0) < tol, axis=1) | np.all(np.abs(radii - outer_ratio) < tol, axis=1)
    return MeshReport(
        cells=len(vertices),
        nodes=len(node_tags),
        min_quality=float(quality.min()),
        mean_quality=float(quality.mean()),
        elements_through_thickness=float((outer_ratio - 1.0) / np.median(radial_extent)),
        cells_on_one_face=int(np.count_nonzero(on_one_face)),
        mesh_size=h,
        geometric_order=order,
        sector=sector,
    )
