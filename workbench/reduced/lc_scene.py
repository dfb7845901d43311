"""The liquid-crystal shell model's parameters from a scene, and the scene tables it cannot do without.

Shared by the two studies of the reduced model (rayleigh-plesset, lc-trends); SI units throughout.
"""

from __future__ import annotations

from workbench.core.scene import Scene
from workbench.reduced import lc_shell

_NEEDED = {"gas": "the polytropic gas inside (kappa)", "ambient": "the ambient pressure P_0",
           "liquid": "the liquid outside (rho_L, mu_L)"}


def shell_model(scene: Scene, equation: str | None = None) -> lc_shell.LCShell:
    """The model's parameters from a scene ([surface_tension], [ultrasound] absent: zero)."""
    tension, sound = scene.surface_tension, scene.ultrasound
    return lc_shell.LCShell(
        inner_radius=scene.geometry.inner_radius, outer_radius=scene.geometry.outer_radius,
        shell_density=scene.material.density, leslie_viscosity=scene.material.leslie_viscosity,
        splay_constant=scene.material.splay_constant, isotropic_viscosity=scene.material.isotropic_viscosity,
        polytropic_index=scene.gas.polytropic_index, ambient_pressure=scene.ambient.pressure,
        liquid_density=scene.liquid.density, liquid_viscosity=scene.liquid.viscosity,
        inner_tension=tension.inner if tension else 0.0, outer_tension=tension.outer if tension else 0.0,
        amplitude=sound.amplitude if sound else 0.0, frequency=sound.frequency if sound else 0.0,
        equation=equation or scene.study.equation,
    )


def require_environment(scene: Scene) -> None:
    """The gas, ambient and liquid tables the model cannot do without."""
    for name, what in _NEEDED.items():
        if getattr(scene, name) is None:
            raise ValueError(f"{scene.source}: [{name}]: study {scene.study.type!r} needs the [{name}] table, {what}")
