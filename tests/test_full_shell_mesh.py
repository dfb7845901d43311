"""The full shell's mesh (geometry/shell.py, ``sector="full"``) is closed, conforming and as fine as eight octants.

Built from mirror images of the octant, its inner face did not close (int N ds = 0.013 at h = 0.15 R_I, 0.70
at 0.3 R_I, for R_O/R_I = 1.02): the mirrored radial edges were meshed with a node in mid-thickness and
curving folded the cells there, so the run was refused. These tests mesh it with the workbench's builder
at the mesh sizes the scenes use, thin and thick, and measure it with DOLFINx as the studies do.
"""

from __future__ import annotations

import math

import dolfinx.mesh
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from geometry.shell import GROUPS, build_shell, check_closed_faces
from workbench.core.failures import StudyFailure
from workbench.fem import compat

pytestmark = pytest.mark.fast

THIN, THICK = 1.02, 1.5
SIZES = (0.3, 0.2, 0.15, 0.1)  # units of R_I
#: Reference points (DOLFINx's tetrahedron) where each curved cell's Jacobian determinant is sampled.
SAMPLES = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5], [0.5, 0.5, 0],
                    [0.5, 0, 0.5], [0, 0.5, 0.5], [0.25, 0.25, 0.25], [0.1, 0.1, 0.1], [0.7, 0.1, 0.1],
                    [0.1, 0.7, 0.1], [0.1, 0.1, 0.7]], dtype=float)


def element_size(h: float, outer_ratio: float) -> float:
    """The element size gmsh makes (units of R_I): h, capped at the octant's point size, a tenth of its
    bounding-box diagonal (sqrt(3) R_O / 10); the full shell's points get that size too."""
    return min(h, math.sqrt(3) * outer_ratio / 10)


def _integral(shell, integrand) -> float:
    return compat.assemble_scalar(compat.compile_form(integrand), shell.mesh.comm)


@pytest.fixture(scope="module")
def meshes():
    """The full shells (and octants), built once per (R_O/R_I, h)."""
    built = {}

    def get(ratio: float, h: float, sector: str = "full"):
        if (ratio, h, sector) not in built:
            built[ratio, h, sector] = build_shell(MPI.COMM_WORLD, ratio, sector=sector, mesh_size=h)
        return built[ratio, h, sector]

    return get


CASES = [(ratio, h) for ratio in (THIN, THICK) for h in SIZES]


@pytest.mark.parametrize(("ratio", "h"), CASES)
def test_the_faces_close(meshes, ratio, h):
    """int N ds over the inner and over the outer face is 0 to 1e-10 of the face's area (measured 3e-15 at most).

    A face that does not close makes a follower pressure on it a net force: the former full shell at
    h = 0.15 R_I was pushed sideways by 5.5e-3 R_I. Round-off of the sum over ~1e4 facets is ~1e-15."""
    shell = meshes(ratio, h)
    ds = ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags)
    normal = ufl.FacetNormal(shell.mesh)
    for name in ("inner", "outer"):
        area = _integral(shell, 1.0 * ds(GROUPS[name]))
        net = np.array([_integral(shell, normal[i] * ds(GROUPS[name])) for i in range(3)])
        assert np.linalg.norm(net) < 1e-10 * area, name


@pytest.mark.parametrize(("ratio", "h"), CASES)
def test_the_face_areas_and_the_volume_are_the_spheres(meshes, ratio, h):
    """Face areas 4 pi R^2 to 0.02 (s / R)^4, s the element size; volume 4/3 pi (R_O^3 - R_I^3) to 2e-4.

    Order-2 cells put the faces within O(s^3) of the sphere and their area within O((s/R)^4): measured
    (0.6-1.0) 1e-2 (s/R)^4, e.g. 9.0e-6 (inner, R_O/R_I = 1.02, s = 0.177 R_I), 4.4e-6 (0.15 R_I), 9.7e-7
    (0.1 R_I). The volume is measured within 6.4e-5 of the shell's (1.02 at s = 0.177 R_I; the faces' O(s^4)
    errors over a thickness of 0.02 R_I) and 5e-6 for R_O/R_I = 1.5. A missing octant, a gap or an overlap
    between octants, or a folded cell (counted twice: the former mesh was 5.8 % too large at h = 0.3 R_I)
    would miss by far more."""
    shell = meshes(ratio, h)
    ds = ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags)
    size = element_size(h, ratio)
    for name, radius in (("inner", 1.0), ("outer", ratio)):
        area = _integral(shell, 1.0 * ds(GROUPS[name]))
        assert abs(area / (4 * math.pi * radius ** 2) - 1) < 0.02 * (size / radius) ** 4, name
    volume = _integral(shell, 1.0 * ufl.dx(domain=shell.mesh))
    assert volume == pytest.approx(4 / 3 * math.pi * (ratio ** 3 - 1), rel=2e-4)


@pytest.mark.parametrize(("ratio", "h"), CASES)
def test_the_mesh_is_conforming_and_unfolded(meshes, ratio, h):
    """Every facet lies on one cell (then it is on the inner or the outer face, and named so) or on two; each
    face is one closed surface (Euler characteristic V - E + F = 2); no curved cell is folded.

    Non-conforming octant interfaces would leave unnamed one-cell facets; a face in pieces or with a hole
    changes V - E + F; a folded cell (Jacobian determinant changing sign inside it) flips the normals."""
    shell = meshes(ratio, h)
    mesh = shell.mesh
    assert mesh.comm.size == 1  # the facet counts below are of one process's mesh
    mesh.topology.create_connectivity(2, 3)
    mesh.topology.create_connectivity(2, 0)
    cells_of_facet = np.diff(mesh.topology.connectivity(2, 3).offsets)
    assert set(np.unique(cells_of_facet)) == {1, 2}
    inner, outer = shell.facets("inner"), shell.facets("outer")
    assert len(np.intersect1d(inner, outer)) == 0
    assert np.array_equal(np.flatnonzero(cells_of_facet == 1), np.union1d(inner, outer))
    assert set(np.unique(shell.facet_tags.values)) == {GROUPS["inner"], GROUPS["outer"]}
    facet_vertices = mesh.topology.connectivity(2, 0).array.reshape(-1, 3)
    for name, facets in (("inner", inner), ("outer", outer)):
        triangles = facet_vertices[facets]
        edges = np.unique(np.sort(triangles[:, [0, 1, 1, 2, 0, 2]].reshape(-1, 2), axis=1), axis=0)
        assert len(np.unique(triangles)) - len(edges) + len(triangles) == 2, name
    cells = np.arange(mesh.topology.index_map(3).size_local, dtype=np.int32)
    det = compat.quadrature_expression(ufl.JacobianDeterminant(mesh), SAMPLES).eval(cells).reshape(len(cells), -1)
    assert np.all(det.min(axis=1) * det.max(axis=1) > 0)


@pytest.mark.parametrize(("ratio", "h"), CASES)
def test_the_full_shell_is_as_fine_as_eight_octants_and_as_good(meshes, ratio, h):
    """The full shell has 8 times the octant's cells to 5 % (measured within 1.4 %), and its minimum cell
    quality is above 0.02 for R_O/R_I = 1.02 and 0.3 for 1.5.

    With gmsh's default point size (a tenth of the model's diagonal, twice the octant's for the whole sphere)
    the full shell at h = 0.3 R_I was half as fine as the octant at the same h, so its answers differed.
    Measured minimum quality (12 (3V)^(2/3) / sum l^2): 1.02, 0.030 at h = 0.15 R_I (the octant's 0.035: gmsh's
    slivers with two vertices on each face, one element through a thin shell) and 0.16-0.17 at the other
    sizes; 1.5, 0.37-0.41."""
    full, octant = meshes(ratio, h), meshes(ratio, h, "octant")
    assert full.report.cells == pytest.approx(8 * octant.report.cells, rel=0.05)
    assert full.report.min_quality > (0.02 if ratio == THIN else 0.3)


def test_a_face_that_does_not_close_is_refused(meshes):
    """check_closed_faces refuses a full shell whose inner face has a hole (here: three facets left out of its
    group), with the reason: the check that stops a wrong answer without an error must still fire."""
    shell = meshes(THIN, 0.3)
    tags = shell.facet_tags
    holed = np.setdiff1d(tags.indices, shell.facets("inner")[:3])
    values = tags.values[np.isin(tags.indices, holed)]
    broken = type(shell)(shell.mesh, shell.cell_tags, dolfinx.mesh.meshtags(shell.mesh, 2, holed, values),
                         shell.report, shell.sector, shell.outer_ratio)
    with pytest.raises(StudyFailure, match="inner face does not close"):
        check_closed_faces(broken)
