"""Layered (radially extruded) meshes of closed shells, for shells much thinner than the element size.

Gmsh's unstructured volume mesher fills a shell of thickness t with elements
of in-plane size h >> t by sliver tetrahedra (quality 0.002-0.02 at
h = 20-40 t), and the answer then depends erratically on h (measured at
R_O/R_I = 1.002: 2e-6, 0.36 %, 1 % and 71 % errors of the inflation at
h = 0.04, 0.05, 0.06, 0.08 R_I). Here the inner face alone is meshed by gmsh
(triangles of size h), and every triangle is extruded radially into
``layers`` prisms, each split into three tetrahedra by the global vertex
numbering (so the split is conforming). Every cell then spans one layer of
the thickness with all its vertices on two spheres, so no cell lies on one
face. With ``geometric_order = 2`` each edge's mid-node is placed in
spherical coordinates (the mean radius along the mean direction): edges in
a face lie on that sphere. The groups are those of ``geometry/shell.py``.
"""

from __future__ import annotations

import gmsh
import numpy as np
from mpi4py import MPI

from geometry.shell import GROUPS, SECTOR_PLANES, ShellMesh, _build_occ_shell, _classify_face, _report, distribute, set_mesh_sizes

#: Shells thinner than this (units of R_I) get the layered mesh when the mesh size is automatic.
LAYERED_BELOW_THICKNESS = 0.01
#: The automatic in-plane size of that layered mesh (units of R_I): measured at R_O/R_I = 1.002 and 1.004,
#: one layer, 3 780 P2 dofs: inflation 2.8e-5 and breathing frequency 1.2e-5 off their exact references.
LAYERED_MESH_SIZE = 0.15


def automatic_layers(outer_ratio: float, mesh_size: float | None) -> int:
    """Layers of the automatic mesh: 1 for a shell thinner than LAYERED_BELOW_THICKNESS with no mesh size given,
    else 0 (gmsh's unstructured mesh; its default size, 4 thicknesses, would need about a million dofs at
    R_O/R_I = 1.002, and at 20-40 thicknesses its slivers make the answer erratic)."""
    return 1 if mesh_size is None and outer_ratio - 1.0 < LAYERED_BELOW_THICKNESS else 0


#: gmsh element types and their edges (vertex pairs) in gmsh's node order.
_TET, _TET10, _TRI, _TRI6 = 4, 11, 2, 9
_TET_EDGES = ((0, 1), (1, 2), (0, 2), (0, 3), (2, 3), (1, 3))
_TRI_EDGES = ((0, 1), (1, 2), (0, 2))


def build_layered_shell(comm: MPI.Comm, outer_ratio: float, *, sector: str, mesh_size: float, layers: int,
                        geometric_order: int = 2) -> ShellMesh:
    """Mesh 1 <= |X| <= outer_ratio (units of R_I) as ``layers`` extruded layers of tetrahedra of in-plane size ``mesh_size``."""
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio must exceed 1, got {outer_ratio}")
    if layers < 1:
        raise ValueError(f"layers must be at least 1, got {layers}")

    def build() -> None:
        points, triangles = _inner_surface(outer_ratio, sector, mesh_size)
        gmsh.model.remove()
        gmsh.model.add("layered shell")
        _add_layered_model(points, triangles, outer_ratio, layers, geometric_order, sector)

    return distribute(comm, build, lambda: _report(outer_ratio, mesh_size, geometric_order, sector), sector, outer_ratio)


def _inner_surface(outer_ratio: float, sector: str, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of gmsh's surface mesh of the inner face of the sector's shell."""
    _build_occ_shell(outer_ratio, sector)
    set_mesh_sizes(h)
    gmsh.model.mesh.generate(2)
    faces = [tag for _, tag in gmsh.model.getEntities(2) if _classify_face(tag, outer_ratio, "xyz", "other") == "inner"]
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    xyz = np.zeros((int(node_tags.max()) + 1, 3))
    xyz[node_tags.astype(np.int64)] = coords.reshape(-1, 3)
    triangles = np.vstack([gmsh.model.mesh.getElementsByType(_TRI, face)[1].reshape(-1, 3) for face in faces]).astype(np.int64)
    used, triangles = np.unique(triangles, return_inverse=True)
    points = xyz[used]
    return points / np.linalg.norm(points, axis=1)[:, None], triangles.reshape(-1, 3)


def _prism_tetrahedra(triangles: np.ndarray, nodes: int, layers: int) -> np.ndarray:
    """Tetrahedra (vertex indices) of the triangles extruded through ``layers``; layer k's vertex of node i is k nodes + i."""
    ordered = np.sort(triangles, axis=1)  # the split v0 < v1 < v2 makes every quad face's diagonal start at its lowest vertex
    cells = []
    for k in range(layers):
        v = ordered + k * nodes
        w = v + nodes
        cells += [np.column_stack([v[:, 0], v[:, 1], v[:, 2], w[:, 2]]),
                  np.column_stack([v[:, 0], v[:, 1], w[:, 1], w[:, 2]]),
                  np.column_stack([v[:, 0], w[:, 0], w[:, 1], w[:, 2]])]
    return np.vstack(cells)


def _boundary_faces(tets: np.ndarray) -> np.ndarray:
    """The triangles that belong to one tetrahedron only."""
    faces = np.vstack([tets[:, [0, 1, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 3]], tets[:, [1, 2, 3]]])
    keys = np.sort(faces, axis=1)
    _, index, counts = np.unique(keys, axis=0, return_index=True, return_counts=True)
    return faces[index[counts == 1]]


def _face_group(x: np.ndarray, outer_ratio: float, planes: tuple[str, ...]) -> np.ndarray:
    """The group name of each boundary triangle from its three vertices (x: faces x 3 x 3)."""
    tol = 1e-9 * outer_ratio
    radius = np.linalg.norm(x, axis=2)
    names = np.full(len(x), "", dtype=object)
    names[np.all(np.abs(radius - 1.0) < tol, axis=1)] = "inner"
    names[np.all(np.abs(radius - outer_ratio) < tol, axis=1)] = "outer"
    for plane in planes:
        names[np.all(np.abs(x[:, :, "xyz".index(plane[-1])]) < tol, axis=1)] = plane
    if np.any(names == ""):
        raise RuntimeError("a boundary face of the layered shell is neither spherical nor on a symmetry plane")
    return names


def _mid_nodes(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mid-edge nodes in spherical coordinates: mean radius along the mean direction."""
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    direction = a + b
    radius = 0.5 * (np.linalg.norm(a, axis=1) + np.linalg.norm(b, axis=1))
    return direction * (radius / np.linalg.norm(direction, axis=1))[:, None]


def _add_layered_model(points: np.ndarray, triangles: np.ndarray, outer_ratio: float, layers: int, order: int,
                       sector: str) -> None:
    """The layered mesh as a discrete gmsh model with the named groups of geometry/shell.py."""
    n = len(points)
    radii = np.linspace(1.0, outer_ratio, layers + 1)
    radii[-1] = outer_ratio
    x = np.vstack([r * points for r in radii])
    tets = _prism_tetrahedra(triangles, n, layers)
    faces = _boundary_faces(tets)
    names = _face_group(x[faces], outer_ratio, SECTOR_PLANES[sector])
    if order == 2:
        pairs = np.sort(tets[:, _TET_EDGES].reshape(-1, 2), axis=1)
        edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
        tet_mid = inverse.reshape(-1, 6) + len(x)
        keys = edges[:, 0] * len(x) + edges[:, 1]  # sorted, as np.unique returns them
        face_pairs = np.sort(faces[:, _TRI_EDGES], axis=2)
        face_mid = np.searchsorted(keys, face_pairs[..., 0] * len(x) + face_pairs[..., 1]) + len(x)
        x = np.vstack([x, _mid_nodes(x, edges)])
        cells, boundary, cell_type, face_type = np.hstack([tets, tet_mid]), np.hstack([faces, face_mid]), _TET10, _TRI6
    elif order == 1:
        cells, boundary, cell_type, face_type = tets, faces, _TET, _TRI
    else:
        raise ValueError(f"geometric_order must be 1 or 2, got {order}")
    volume = gmsh.model.addDiscreteEntity(3)
    gmsh.model.mesh.addNodes(3, volume, np.arange(1, len(x) + 1), x.ravel())
    gmsh.model.mesh.addElementsByType(volume, cell_type, [], (cells + 1).ravel())
    gmsh.model.addPhysicalGroup(3, [volume], GROUPS["shell"])
    for name in ("inner", "outer", *SECTOR_PLANES[sector]):
        surface = gmsh.model.addDiscreteEntity(2)
        gmsh.model.mesh.addElementsByType(surface, face_type, [], (boundary[names == name] + 1).ravel())
        gmsh.model.addPhysicalGroup(2, [surface], GROUPS[name])
        gmsh.model.setPhysicalName(2, GROUPS[name], name)
