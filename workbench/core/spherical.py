"""The spherically symmetric references of a scene's closed shell, which several studies compare with.

``radial_references``: the linear (2.117-2.119) and nonlinear 1D
(2.98-2.100) inflation at the model's load, the 1D one carrying the static
effects (gas, ambient pressure, Laplace pressures) when the model has
them; ``rest_displacements``: the state those effects hold the unloaded
shell in; ``bubble_reference``: the shell and its effects as the linear
shell-gas-liquid model in SI (from the scene's own values), whose breathing
root the dynamic and modal studies compare with. None of these uses DOLFINx.
"""

from __future__ import annotations

import dataclasses

from workbench.core.model import Model
from workbench.core.scene import Scene
from workbench.references import radial
from workbench.references.bubble import BubbleShell


def radial_references(model: Model) -> tuple[radial.RadialState | None, radial.RadialState]:
    """The linear (2.117-2.119) and nonlinear 1D (2.98-2.100) solutions of the model's load.

    With effects the 1D solution carries them (gas, ambient pressure, Laplace
    pressures) and there is no linear one (None)."""
    args = (model.loads.inner_pressure, model.geometry.outer_ratio, model.material.poisson_ratio)
    effects = model.effects
    if not effects.active:
        return radial.linear_inflation(*args), radial.nonlinear_inflation(*args)
    tension = effects.surface_tension
    return None, radial.bubble_equilibrium(
        *args,
        gas_pressure=effects.gas.pressure if effects.gas else 0.0,
        kappa=effects.gas.polytropic_index if effects.gas else 1.0,
        ambient=effects.ambient if effects.ambient is not None else 0.0,
        inner_tension=tension.inner if tension else 0.0,
        outer_tension=tension.outer if tension else 0.0,
    )


def rest_displacements(model: Model) -> tuple[float, float]:
    """(inner, outer) radial displacement / R_I of the rest state the shell oscillates about: 0 in vacuum;
    with effects, the 1D equilibrium under them (ambient, gas and Laplace pressures) without the load."""
    if not model.effects.active:
        return 0.0, 0.0
    unloaded = dataclasses.replace(model, loads=dataclasses.replace(model.loads, inner_pressure=0.0))
    state = radial_references(unloaded)[1]
    return state.inner_displacement, state.outer_displacement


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
