"""The model's optional effects as form terms, in the units of the 3D studies.

Each declared effect (``workbench.core.model.Effects``: ambient pressure,
gas, surface tension, liquid, ultrasound, shell viscosity) becomes one term
of forms/; an absent one builds nothing. Units: stresses over mu, lengths
over R_I, time over gamma = sqrt(rho_0 R_I^2/mu), densities over rho_0.

At rest the liquid's wall pressure is its far-field pressure P_0, so the
static studies (inflation, modes) carry P_0 as a follower pressure on the
outer face; the dynamic study carries it inside the liquid term instead
(with the ultrasound), never both.
"""

from __future__ import annotations

from forms.gas import Gas
from forms.liquid import Liquid
from forms.loads import FollowerPressure
from forms.surface_tension import SurfaceTension
from forms.viscosity import ShellViscosity
from forms.volume import enclosed_volume
from workbench.core.model import Effects
from workbench.fem import compat


def _ambient(effects: Effects, disc) -> tuple:
    if effects.ambient is None:
        return ()
    return (FollowerPressure("outer", compat.constant(disc.shell.mesh, effects.ambient)),)


def _gas_and_tension(effects: Effects, disc) -> tuple:
    mesh = disc.shell.mesh
    terms = []
    if effects.gas:
        p0 = effects.gas.pressure
        form = compat.compile_form(enclosed_volume(disc.ctx, "inner", disc.sector_copies, deformed=False))
        cavity = compat.assemble_scalar(form, disc.comm)  # the discrete reference cavity: p_g = P_g0 at u = 0
        terms.append(Gas(compat.constant(mesh, p0), effects.gas.polytropic_index, cavity, disc.sector_copies,
                         compat.constant(mesh, p0)))
    if effects.surface_tension:
        for group, gamma in (("inner", effects.surface_tension.inner), ("outer", effects.surface_tension.outer)):
            if gamma:
                terms.append(SurfaceTension(group, compat.constant(mesh, gamma)))
    return tuple(terms)


def static_terms(effects: Effects, disc) -> tuple:
    """The effects that act at rest: ambient pressure, gas (referred to the undeformed cavity) and surface tension."""
    return _ambient(effects, disc) + _gas_and_tension(effects, disc)


def magnitudes(terms: tuple) -> list:
    """The Constants that set the size of the static effects (ambient and reference gas pressure, tensions).

    A quasistatic study ramps them with its load factor, from the stress-free
    shell to the full effects."""
    attribute = {FollowerPressure: "pressure", Gas: "pressure0", SurfaceTension: "tension"}
    return [getattr(term, attribute[type(term)]) for term in terms if type(term) in attribute]


def liquid_term(effects: Effects, disc, velocity, acceleration) -> Liquid | None:
    """The liquid outside (its far field: ambient and ultrasound), or None when absent."""
    if effects.liquid is None:
        return None
    return Liquid(effects.liquid.density_ratio, effects.liquid.viscosity, effects.far_field, disc.sector_copies,
                  velocity, acceleration, compat.constant(disc.shell.mesh, effects.far_field(0.0)))


def dynamic_terms(effects: Effects, disc, velocity, acceleration) -> tuple:
    """All declared effects for elastodynamics; with a liquid the ambient pressure is its far field."""
    liquid = liquid_term(effects, disc, velocity, acceleration)
    terms = (_ambient(effects, disc) if liquid is None else (liquid,)) + _gas_and_tension(effects, disc)
    if effects.shell_viscosity is not None:
        terms += (ShellViscosity(effects.shell_viscosity, velocity),)
    return terms
