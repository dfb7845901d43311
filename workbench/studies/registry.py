"""The studies a scene can ask for (``study.type``), in the order the scene reference lists them.

Adding a study is one module that ends with ``STUDY = Study(...)``
(``workbench.studies.base``), its scene file under ``runs/``, and one line in
``MODULES``. Every study module is imported here; the modules that need the
studies (the scene format, presets, cli, runner, sweep, accuracy) sit above it.
"""

from __future__ import annotations

import importlib

from workbench.core.checks import refuse_unsupported
from workbench.studies.base import Study

MODULES = (
    "workbench.studies.inflation",
    "workbench.studies.collapse",
    "workbench.studies.modes",
    "workbench.studies.buckling",
    "workbench.studies.open_angle",
    "workbench.studies.rupture",
    "workbench.reduced.rayleigh_plesset",
    "workbench.reduced.lc_trends",
    "workbench.reduced.shape_study",
    "workbench.reduced.map_study",
)

STUDIES: tuple[Study, ...] = tuple(importlib.import_module(name).STUDY for name in MODULES)
_BY_NAME = {s.name: s for s in STUDIES}


def study(name: str) -> Study:
    """The study whose ``study.type`` is ``name``."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"no study {name!r} (the studies: {', '.join(map(repr, _BY_NAME))})") from None


def check_scope(scene, study: Study) -> None:
    """Refuse a material model the study cannot solve, or declared effects it does not simulate (never ignore one)."""
    if scene.material.model not in study.models:
        raise ValueError(f"{scene.source}: material.model: study {scene.study.type!r} solves "
                         f"{' or '.join(map(repr, study.models))}, not {scene.material.model!r}")
    if scene.geometry.sector not in study.sectors:
        raise ValueError(f"{scene.source}: geometry.sector: study {scene.study.type!r} meshes "
                         f"{' or '.join(map(repr, study.sectors))}, not {scene.geometry.sector!r}")
    refuse_unsupported(scene, supported=study.mixed)
    unsupported = [name for name in scene.effects_active if name not in study.effects]
    if unsupported:
        supported = ", ".join(f"[{name}]" for name in study.effects) or "none"
        raise ValueError(f"{scene.source}: {', '.join(f'[{n}]' for n in unsupported)}: study {scene.study.type!r} "
                         f"does not simulate this effect (it simulates: {supported}); remove the table or choose another study")
