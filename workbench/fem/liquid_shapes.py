"""The liquid's added mass of every non-spherical shape: the potential flow's Dirichlet-to-Neumann map.

An incompressible, inviscid liquid outside the sphere r = R_O, moved by the outer face's normal displacement
u_n = sum a_nm Y_nm (real harmonics orthonormal on the unit sphere, a_nm = b_nm(u)/R_O^2 with
b_nm(v) = int Y_nm cof(F) N . v dA), presses on the face with p = sum rho_L R_O a_nm''/(n + 1) Y_nm (linear
potential flow; workbench.references.sphere_modes.liquid_added_stiffness). Its virtual work is
sum rho_L/((n + 1) R_O) b_nm(u'') b_nm(v): a mass of rank one per harmonic, added to the mass (modal, or of a time step) as (c, b)
pairs (workbench.fem.coupling.LowRankOperator) and never assembled into a matrix. n = 0 is the Rayleigh-Plesset
term forms.liquid.Liquid already carries; this module gives degrees 1 to ``max_degree``. On an octant only the
harmonics even about the three planes (n, m even, cosine) reach the symmetric fields: the sector's functional is
1/8 of the sphere's, so each pair's weight is copies times the sphere's. The modes study builds the terms about its
(prestressed) state, the collapse about the reference sphere R_O (``deformed=False``), which the shell oscillates about.

It neglects what linear potential flow leaves out: shape amplitudes comparable with R_O (the map is that of the
reference sphere), viscous boundary layers and the liquid's compressibility (radiation).
"""

from __future__ import annotations

from petsc4py import PETSc

from forms.volume import weighted_pressure_load
from geometry.shell import default_mesh_size
from workbench.core.liquid_degrees import automatic_max_degree, sector_harmonics
from workbench.core.model import Model
from workbench.fem import compat
from workbench.fem.discretisation import Discretisation
from workbench.post.modeshapes import real_harmonics


def max_degree(model: Model) -> int:
    """liquid.max_degree, or every degree the scene's mesh resolves on the outer face (automatic_max_degree)."""
    if model.effects.liquid.max_degree:
        return model.effects.liquid.max_degree
    ratio = model.geometry.outer_ratio
    return automatic_max_degree(ratio, model.geometry.mesh_size or default_mesh_size(ratio), model.geometry.sector)


def shape_added_mass(disc: Discretisation, density_ratio: float, outer_radius: float, max_degree: int,
                     deformed: bool = True) -> list[tuple[float, PETSc.Vec]]:
    """(c, b) pairs of the added mass of degrees 1..max_degree on the outer face of radius ``outer_radius`` (R_I):
    c = rho_L/rho copies/((n + 1) R_O), b = b_nm with the Dirichlet rows zeroed; about the current state, or with
    ``deformed=False`` about the reference face (b_nm(v) = int Y_nm N . v dA)."""
    space = compat.scalar_space(disc.shell.mesh, "Lagrange", disc.degree)
    weight = compat.function(space, "harmonic")
    form = compat.compile_form(weighted_pressure_load(disc.ctx, "outer", weight, deformed))
    values, _ = real_harmonics(space.tabulate_dof_coordinates(), max_degree, with_gradients=False)
    pairs = []
    for n, m in sector_harmonics(disc.shell.sector, max_degree):
        weight.x.array[:] = values[:, n * n + n + m]
        b = compat.assemble_vector(form)
        compat.zero_dirichlet_rows(b, disc.bcs)
        pairs.append((density_ratio * disc.sector_copies / ((n + 1) * outer_radius), b))
    return pairs
