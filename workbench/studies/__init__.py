"""The studies a scene can ask for, by ``study.type``.

Each study module has ``validate(scene)`` (cheap checks that need physics,
run before any output is written), ``run(scene, out) -> dict`` (its part
of summary.json), ``MODELS``, the ``material.model`` values it can solve, and
``EFFECTS``, the optional effects (scene tables such as ``[gas]``) it
simulates; a scene declaring any other is refused. ``SECTORS``, if defined,
lists the ``geometry.sector`` values it meshes (default: the closed shells);
``MIXED = True`` says it solves the mixed displacement-pressure form
(``workbench.solvers.mixed``) that ``solver.formulation`` may resolve to near nu = 1/2.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from forms.context import term_names
from workbench.solvers.mixed import refuse_unsupported
from workbench.core.scene import CLOSED_SECTORS

STUDIES = {"inflation": "workbench.studies.inflation", "collapse": "workbench.studies.collapse",
           "modes": "workbench.studies.modes", "buckling": "workbench.studies.buckling",
           "open-angle": "workbench.studies.open_angle", "rupture": "workbench.studies.rupture",
           "rayleigh-plesset": "workbench.reduced.rayleigh_plesset", "lc-trends": "workbench.reduced.lc_trends"}


def study_module(name: str) -> ModuleType:
    """The module that implements study ``name`` (a ``study.type``)."""
    return importlib.import_module(STUDIES[name])


def check_scope(scene, study: ModuleType) -> None:
    """Refuse a material model the study cannot solve, or declared effects it does not simulate (never ignore one)."""
    if scene.material.model not in study.MODELS:
        raise ValueError(f"{scene.source}: material.model: study {scene.study.type!r} solves "
                         f"{' or '.join(map(repr, study.MODELS))}, not {scene.material.model!r}")
    sectors = getattr(study, "SECTORS", CLOSED_SECTORS)
    if scene.geometry.sector not in sectors:
        raise ValueError(f"{scene.source}: geometry.sector: study {scene.study.type!r} meshes "
                         f"{' or '.join(map(repr, sectors))}, not {scene.geometry.sector!r}")
    refuse_unsupported(scene, supported=getattr(study, "MIXED", False))
    unsupported = [name for name in scene.effects_active if name not in study.EFFECTS]
    if unsupported:
        supported = ", ".join(f"[{name}]" for name in study.EFFECTS) or "none"
        raise ValueError(f"{scene.source}: {', '.join(f'[{n}]' for n in unsupported)}: study {scene.study.type!r} "
                         f"does not simulate this effect (it simulates: {supported}); remove the table or choose another study")


def study_summary(problem, results: dict, reference: dict, error: dict, files: list[str],
                  terms: tuple | None = None, **seconds: float) -> dict:
    """The part of summary.json every converged study writes; ``seconds`` adds study-specific timings.

    ``terms``, the form terms the study built, are listed by name under ``terms_built``."""
    return {
        "converged": True,
        "terms_built": term_names(terms) if terms is not None else None,
        "formulation": getattr(problem, "formulation", "displacement"),
        "dofs": problem.disc.dofs,
        "mesh": problem.disc.shell.report.as_dict(),
        "results": results,
        "reference": reference,
        "error": error,
        "timings_s": {"mesh": problem.mesh_seconds, **problem.timings.as_dict(), **seconds},
        "files": files,
    }
