"""The layered (radially extruded) shell mesh of geometry/layered_shell.py: conforming, curved, correctly named."""

from __future__ import annotations

import math

import pytest
import ufl
from mpi4py import MPI

from geometry.layered_shell import automatic_layers, build_layered_shell
from geometry.shell import GROUPS
from workbench.fem import compat

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)


@pytest.mark.parametrize("layers", [1, 3])
def test_layered_octant_has_the_shell_volume_and_face_areas(layers):
    """Volume and face areas of the curved layered octant are the exact ones to 1e-5 (order-2 cells; measured
    1.5e-6 volume, 9.7e-7 inner face, 1.9e-7 symmetry plane).

    A non-conforming split of the prisms would leave gaps or overlaps (wrong volume), a wrong face group would
    give a wrong area, and mid-edge nodes off the spheres would miss the exact areas by far more than 1e-5."""
    ratio = 1.02
    shell = build_layered_shell(MPI.COMM_WORLD, ratio, sector="octant", mesh_size=0.1, layers=layers)
    assert shell.report.cells_on_one_face == 0
    assert shell.report.elements_through_thickness == pytest.approx(layers)
    ds = ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags)
    one = compat.constant(shell.mesh, 1.0)

    def integral(measure) -> float:
        return compat.assemble_scalar(compat.compile_form(one * measure), shell.mesh.comm)

    assert integral(ufl.dx(domain=shell.mesh)) == pytest.approx(math.pi / 6 * (ratio ** 3 - 1), rel=1e-5)
    assert integral(ds(GROUPS["inner"])) == pytest.approx(math.pi / 2, rel=1e-5)
    assert integral(ds(GROUPS["outer"])) == pytest.approx(math.pi / 2 * ratio ** 2, rel=1e-5)
    for plane in ("symmetry_x", "symmetry_y", "symmetry_z"):  # a quarter annulus each
        assert integral(ds(GROUPS[plane])) == pytest.approx(math.pi / 4 * (ratio ** 2 - 1), rel=1e-4)


def test_automatic_layers_only_for_ultrathin_shells_with_automatic_size():
    """The layered mesh is the automatic choice below 0.01 R_I thickness only, and never overrides a given size."""
    assert automatic_layers(1.002, None) == 1
    assert automatic_layers(1.02, None) == 0
    assert automatic_layers(1.002, 0.05) == 0
