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

A shell that breathes while its shapes move (a collapse, a drive) sees the potential flow about the moving sphere
R(t) (Plesset): the pressure rho_L/(n + 1) (R a'' + 3 R' a' - (n - 1) R'' a) Y_nm on the face, a the shape's
amplitude (ShapeLoading). Its last two terms couple the shapes to the breathing motion at the order of its
amplitude, the order at which that motion pumps them parametrically: without them a parametric growth rate is
wrong at leading order (25 % of the log-growth a period in the driven shell's tongues).

It neglects what linear potential flow leaves out: shape amplitudes comparable with R_O (the map is that of the
reference sphere), viscous boundary layers and the liquid's compressibility (radiation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from petsc4py import PETSc

from forms.liquid import Liquid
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


@dataclass(frozen=True)
class ShapeLoading:
    """The liquid's load on the shapes about the breathing sphere, for the time integration: on the outer face of
    equivalent radius R(t) (forms.liquid.Liquid.motion) the pressure rho_L/(n + 1) (R a'' + 3 R' a' - (n - 1) R'' a)
    Y_nm, whose virtual work on the current area R^2 is, with b = b_nm about the reference sphere (b(u) = a R_O^2),
    c (R/R_O)^3 [b(u'') + 3 R'/R b(u') - (n - 1) R''/R b(u)] b(v). Without the breathing motion's values (no liquid
    term: a test of the shapes alone) it is the reference sphere's mass c b(u'') b(v)."""

    pairs: list  # (c, b) of shape_added_mass about the reference sphere
    degrees: np.ndarray  # n of each pair
    outer_radius: float  # R_O (R_I)

    def factors(self, values: dict[str, float] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each pair's coefficients of b(u''), b(u') and b(u) at the breathing motion's ``values`` (V, V_t, V_tt)."""
        mass = np.array([c for c, _ in self.pairs])
        if not values or "outer_volume_acceleration" not in values:
            return mass, np.zeros_like(mass), np.zeros_like(mass)
        R, R_t, R_tt = Liquid.motion(values)
        mass = mass * (R / self.outer_radius) ** 3
        return mass, 3.0 * R_t / R * mass, -(self.degrees - 1) * R_tt / R * mass


def shape_loading(disc: Discretisation, density_ratio: float, outer_radius: float, max_degree: int) -> ShapeLoading:
    """The ShapeLoading of degrees 1..max_degree about the reference sphere of radius ``outer_radius`` (R_I)."""
    pairs = shape_added_mass(disc, density_ratio, outer_radius, max_degree, deformed=False)
    degrees = np.array([n for n, _ in sector_harmonics(disc.shell.sector, max_degree)], dtype=float)
    return ShapeLoading(pairs, degrees, outer_radius)
