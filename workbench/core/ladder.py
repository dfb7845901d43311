"""What an accuracy ladder is: families of resolution levels and the quantity they are judged by.

A study declares its ladder (``Study.ladder``); ``workbench study accuracy``
(``workbench.core.accuracy``) runs it. No DOLFINx here.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Family:
    """Levels that vary one choice; ``size`` ("h" or "dt") is what the observed order is measured against."""

    name: str
    size: str
    levels: tuple[dict, ...]  # resolution settings, dotted key -> value (geometry.mesh_size in units of R_I)


@dataclass(frozen=True)
class Ladder:
    """The families of one study (the main one last, coarsest level first) and the quantity they are judged by."""

    quantity: str  # the summary's results key
    label: str
    reference: tuple[str, str]  # (summary reference name, key) of the exact or independent reference
    reference_text: str
    families: tuple[Family, ...]
    settings: tuple[str, ...] = ()  # key=value overrides of every level (and why, in ``settings_text``)
    settings_text: str = ""


H = "geometry.mesh_size"
STEPS = "study.steps_per_period"
P2_CURVED = {"solver.element_degree": 2, "geometry.geometric_order": 2}
P2_STRAIGHT = {"solver.element_degree": 2, "geometry.geometric_order": 1}
P1_STRAIGHT = {"solver.element_degree": 1, "geometry.geometric_order": 1}


def vary(key: str, values, **fixed) -> tuple[dict, ...]:
    """One level per value of ``key``, each with the ``fixed`` settings too."""
    return tuple({**fixed, key: value} for value in values)


def level_label(settings: dict) -> str:
    """Short text of a level's settings, e.g. ``P2 order=2 h=0.15``."""
    names = {H: "h", "solver.element_degree": "P", "geometry.geometric_order": "order", STEPS: "steps/T",
             "study.rho_inf": "rho_inf", "geometry.sector": ""}
    return " ".join(f"{names[key]}{'=' if names[key] not in ('P', '') else ''}{value}" for key, value in settings.items())
