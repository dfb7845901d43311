"""The scene keys, checks and derived values the Floquet models share (the shape-stability and stability-map
studies, and the collapse study's periodic start)."""

from __future__ import annotations

from workbench.core.scene import Scene
from workbench.core.schema import field, ge, le

DEGREES = field("study.degrees", list, "1", (2, 16), ge(1), le(64),
                doc="shape-stability, stability-map: [first, last] spherical-harmonic degrees n whose Floquet "
                    "multipliers are computed")


def degree_range(scene: Scene) -> range:
    """The degrees of ``study.degrees`` = [first, last]; ValueError naming the key unless 2 <= first <= last, whole."""
    values = list(scene.study.degrees)
    if len(values) != 2 or any(value != int(value) for value in values) or not 2 <= values[0] <= values[1]:
        raise ValueError(f"{scene.source}: study.degrees: expected [first, last], whole numbers with 2 <= first <= last, "
                         f"got {values}")
    return range(int(values[0]), int(values[1]) + 1)


def liquid_ratio(scene: Scene) -> float:
    """rho_L / rho of the scene's liquid (0: vacuum)."""
    return scene.liquid.density / scene.material.density if scene.liquid is not None else 0.0


def require_driven_shell(scene: Scene, what: str) -> None:
    """The driven Floquet model's shell: in an inviscid liquid, stress-free at rest (no inner pressure); ValueError
    naming the key otherwise. ``what`` names the model in the message (e.g. "the stability map")."""
    source = scene.source
    if scene.liquid is None:
        raise ValueError(f"{source}: [liquid]: {what} is of a shell driven through a liquid; add a [liquid] table with "
                         "its density")
    if scene.liquid.viscosity:
        raise ValueError(f"{source}: liquid.viscosity: {what} models an inviscid liquid; set 0 or remove the key")
    if scene.load.inner_pressure:
        raise ValueError(f"{source}: load.inner_pressure: {what} drives the shell about its stress-free state; set 0")
