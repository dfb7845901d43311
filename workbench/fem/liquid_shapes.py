"""The liquid's added mass of every non-spherical shape: the potential flow's Dirichlet-to-Neumann map.

An incompressible, inviscid liquid outside the sphere r = R_O, moved by the outer face's normal displacement
u_n = sum a_nm Y_nm (real harmonics orthonormal on the unit sphere, a_nm = b_nm(u)/R_O^2 with
b_nm(v) = int Y_nm cof(F) N . v dA), presses on the face with p = sum rho_L R_O a_nm''/(n + 1) Y_nm (linear
potential flow; workbench.references.sphere_modes.liquid_added_stiffness). Its virtual work is
sum rho_L/((n + 1) R_O) b_nm(u'') b_nm(v): a mass of rank one per harmonic, added to the modal mass as (c, b)
pairs (workbench.fem.coupling.LowRankOperator) and never assembled into a matrix. n = 0 is the Rayleigh-Plesset
term forms.liquid.Liquid already carries; this module gives degrees 1 to ``max_degree``. On an octant only the
harmonics even about the three planes (n, m even, cosine) reach the symmetric fields: the sector's functional is
1/8 of the sphere's, so each pair's weight is copies times the sphere's.

It neglects what linear potential flow leaves out: shape amplitudes comparable with R_O (the map is that of the
reference sphere), viscous boundary layers and the liquid's compressibility (radiation).
"""

from __future__ import annotations

import math

from petsc4py import PETSc

from forms.volume import weighted_pressure_load
from workbench.fem import compat
from workbench.fem.discretisation import Discretisation
from workbench.post.modeshapes import real_harmonics

#: The automatic max_degree: degrees up to pi R_O / h (two P2 elements a wavelength), at most this.
MAX_AUTOMATIC_DEGREE = 16


def automatic_max_degree(outer_ratio: float, mesh_size: float) -> int:
    """The highest degree a mesh of element size ``mesh_size`` (units R_I) resolves on the outer face, capped."""
    return max(1, min(MAX_AUTOMATIC_DEGREE, int(math.pi * outer_ratio / mesh_size)))


def sector_harmonics(sector: str, max_degree: int) -> list[tuple[int, int]]:
    """The (n, m), 1 <= n <= max_degree, whose shapes the sector holds: all on the full shell, the even ones
    (n, m even, m >= 0) on the octant."""
    if sector == "full":
        return [(n, m) for n in range(1, max_degree + 1) for m in range(-n, n + 1)]
    if sector == "octant":
        return [(n, m) for n in range(2, max_degree + 1, 2) for m in range(0, n + 1, 2)]
    raise ValueError(f"the liquid's shape added mass needs a closed shell (octant or full), not {sector!r}")


def shape_added_mass(disc: Discretisation, density_ratio: float, outer_radius: float,
                     max_degree: int) -> list[tuple[float, PETSc.Vec]]:
    """(c, b) pairs of the added mass of degrees 1..max_degree on the outer face of radius ``outer_radius`` (R_I):
    c = rho_L/rho copies/((n + 1) R_O), b = b_nm with the Dirichlet rows zeroed."""
    space = compat.scalar_space(disc.shell.mesh, "Lagrange", disc.degree)
    weight = compat.function(space, "harmonic")
    form = compat.compile_form(weighted_pressure_load(disc.ctx, "outer", weight))
    values, _ = real_harmonics(space.tabulate_dof_coordinates(), max_degree)
    pairs = []
    for n, m in sector_harmonics(disc.shell.sector, max_degree):
        weight.x.array[:] = values[:, n * n + n + m]
        b = compat.assemble_vector(form)
        compat.zero_dirichlet_rows(b, disc.bcs)
        pairs.append((density_ratio * disc.sector_copies / ((n + 1) * outer_radius), b))
    return pairs
