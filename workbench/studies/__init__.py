"""The studies a scene can ask for, by ``study.type``.

Each study module has ``validate(scene)`` (cheap checks that need physics,
run before any output is written) and ``run(scene, out) -> dict`` (its part
of summary.json).
"""

from __future__ import annotations

import importlib
from types import ModuleType

STUDIES = {"inflation": "workbench.studies.inflation", "collapse": "workbench.studies.collapse",
           "modes": "workbench.studies.modes", "buckling": "workbench.studies.buckling"}


def study_module(name: str) -> ModuleType:
    return importlib.import_module(STUDIES[name])


def study_summary(problem, results: dict, reference: dict, error: dict, files: list[str], **seconds: float) -> dict:
    """The part of summary.json every converged study writes; ``seconds`` adds study-specific timings."""
    return {
        "converged": True,
        "dofs": problem.disc.dofs,
        "mesh": problem.disc.shell.report.as_dict(),
        "results": results,
        "reference": reference,
        "error": error,
        "timings_s": {"mesh": problem.mesh_seconds, **problem.timings.as_dict(), **seconds},
        "files": files,
    }
