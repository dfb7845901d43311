"""The scene's optional effects as form terms, in the units of the 3D studies.

Each effect table of the scene ([ambient], [gas], [surface_tension],
[liquid], [ultrasound], [shell_viscosity]) becomes one term of forms/; an
absent table builds nothing. Units: stresses over mu, lengths over R_I, time
over gamma = sqrt(rho_0 R_I^2/mu), densities over rho_0.

At rest the liquid's wall pressure is its far-field pressure P_0, so the
static studies (inflation, modes) carry P_0 as a follower pressure on the
outer face; the dynamic study carries it inside the liquid term instead
(with the ultrasound), never both.
"""

from __future__ import annotations

import math

from forms.gas import Gas
from forms.liquid import Liquid
from forms.loads import FollowerPressure
from forms.surface_tension import SurfaceTension
from forms.volume import enclosed_volume
from forms.viscosity import ShellViscosity
from workbench.fem import compat
from workbench.references.bubble import BubbleShell
from workbench.core.scene import Scene


def gas_pressure(scene: Scene) -> float:
    """Equilibrium gas pressure P_g0 = P_0 + 2 gamma_1/R_I + 2 gamma_2/R_O in Pa (at the undeformed cavity)."""
    ambient = scene.ambient.pressure if scene.ambient else 0.0
    tension = scene.surface_tension
    if tension is None:
        return ambient
    return ambient + 2 * tension.inner / scene.geometry.inner_radius + 2 * tension.outer / scene.geometry.outer_radius


def far_field(scene: Scene):
    """P_inf(t)/mu of the liquid, t nondimensional: ambient plus ultrasound, as the scene declares."""
    mu = scene.material.shear_modulus
    ambient = scene.ambient.pressure / mu if scene.ambient else 0.0
    if scene.ultrasound is None:
        return lambda t: ambient
    amplitude = scene.ultrasound.amplitude / mu
    omega = 2 * math.pi * scene.ultrasound.frequency * scene.time_scale
    return lambda t: ambient + amplitude * math.sin(omega * t)


def _ambient(scene: Scene, disc) -> tuple:
    if scene.ambient is None:
        return ()
    return (FollowerPressure("outer", compat.constant(disc.shell.mesh, scene.ambient.pressure / scene.material.shear_modulus)),)


def _gas_and_tension(scene: Scene, disc) -> tuple:
    mesh, mu, R_I = disc.shell.mesh, scene.material.shear_modulus, scene.geometry.inner_radius
    terms = []
    if scene.gas:
        p0 = gas_pressure(scene) / mu
        form = compat.compile_form(enclosed_volume(disc.ctx, "inner", disc.sector_copies, deformed=False))
        cavity = compat.assemble_scalar(form, disc.comm)  # the discrete reference cavity: p_g = P_g0 at u = 0
        terms.append(Gas(compat.constant(mesh, p0), scene.gas.polytropic_index, cavity, disc.sector_copies,
                         compat.constant(mesh, p0)))
    if scene.surface_tension:
        for group, gamma in (("inner", scene.surface_tension.inner), ("outer", scene.surface_tension.outer)):
            if gamma:
                terms.append(SurfaceTension(group, compat.constant(mesh, gamma / (mu * R_I))))
    return tuple(terms)


def static_terms(scene: Scene, disc) -> tuple:
    """The effects that act at rest: ambient pressure, gas (referred to the undeformed cavity) and surface tension."""
    return _ambient(scene, disc) + _gas_and_tension(scene, disc)


def magnitudes(terms: tuple) -> list:
    """The Constants that set the size of the static effects (ambient and reference gas pressure, tensions).

    A quasistatic study ramps them with its load factor, from the stress-free
    shell to the full effects."""
    attribute = {FollowerPressure: "pressure", Gas: "pressure0", SurfaceTension: "tension"}
    return [getattr(term, attribute[type(term)]) for term in terms if type(term) in attribute]


def liquid_term(scene: Scene, disc, velocity, acceleration) -> Liquid | None:
    """The liquid outside (its far field: ambient and ultrasound), or None without [liquid]."""
    if scene.liquid is None:
        return None
    mu, tau = scene.material.shear_modulus, scene.time_scale
    return Liquid(scene.liquid.density / scene.material.density, scene.liquid.viscosity / (mu * tau), far_field(scene),
                  disc.sector_copies, velocity, acceleration, compat.constant(disc.shell.mesh, far_field(scene)(0.0)))


def dynamic_terms(scene: Scene, disc, velocity, acceleration) -> tuple:
    """All declared effects for elastodynamics; with [liquid] the ambient pressure is its far field."""
    liquid = liquid_term(scene, disc, velocity, acceleration)
    terms = (_ambient(scene, disc) if liquid is None else (liquid,)) + _gas_and_tension(scene, disc)
    if scene.shell_viscosity:
        eta = scene.shell_viscosity.viscosity / (scene.material.shear_modulus * scene.time_scale)
        terms += (ShellViscosity(eta, velocity),)
    return terms


def bubble_reference(scene: Scene) -> BubbleShell:
    """The scene's shell and effects as the linear spherically symmetric reference (SI)."""
    g, m = scene.geometry, scene.material
    tension = scene.surface_tension
    return BubbleShell(
        g.inner_radius, g.outer_radius, m.shear_modulus, m.poisson_ratio, m.density,
        shell_viscosity=scene.shell_viscosity.viscosity if scene.shell_viscosity else 0.0,
        gas_index=scene.gas.polytropic_index if scene.gas else 0.0,
        ambient_pressure=scene.ambient.pressure if scene.ambient else 0.0,
        liquid_density=scene.liquid.density if scene.liquid else 0.0,
        liquid_viscosity=scene.liquid.viscosity if scene.liquid else 0.0,
        inner_tension=tension.inner if tension else 0.0,
        outer_tension=tension.outer if tension else 0.0,
    )
