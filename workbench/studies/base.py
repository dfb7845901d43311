"""What a study is: one ``Study`` object per ``study.type``, declared at the end of its module.

A study owns its facts: the material models, optional effects and sectors it
accepts, the scene rows only it reads (``fields``), the summary reference
that solves the same model (``exact_reference``, checked by
``workbench.core.reference_check``), its accuracy ladder and target error
(``workbench.core.accuracy``; the presets come from the committed ladder
``docs/accuracy/<name>.json``), its plot function, ``validate`` and ``run``.
``workbench.studies.registry`` lists them. This is not a study module.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from forms.context import term_names
from workbench.core.ladder import Ladder
from workbench.core.scene import CLOSED_SECTORS

if TYPE_CHECKING:
    from workbench.core.outputs import RunOutput
    from workbench.core.scene import Scene
    from workbench.core.schema import Field


@dataclass(frozen=True, kw_only=True)
class Study:
    """One study: what it accepts, what it declares about itself, and how it runs.

    ``validate(scene)`` makes the cheap checks that need physics, before any output is written;
    ``run(scene, out)`` returns its part of summary.json. ``mixed``: it solves the mixed
    displacement-pressure form (``workbench.solvers.mixed``) that ``solver.formulation`` may resolve to
    near nu = 1/2. ``checkpoints``: it honours ``output.checkpoint_every`` and ``workbench run --resume``.
    ``meshed``: it builds a mesh (the cost estimate counts its cells and DOFs; a reduced model builds none).
    ``target_error``: the relative error of the ladder's quantity the standard preset must be within
    (with a factor 2 to spare)."""

    name: str
    models: tuple[str, ...]
    effects: tuple[str, ...]
    validate: Callable[[Scene], None]
    run: Callable[[Scene, RunOutput], dict]
    sectors: tuple[str, ...] = CLOSED_SECTORS
    mixed: bool = False
    checkpoints: bool = False
    meshed: bool = True
    fields: tuple[Field, ...] = ()
    exact_reference: str | None = None
    ladder: Ladder | None = None
    target_error: float | None = None
    plots: Callable[..., list[str]] | None = None


def study_summary(problem, results: dict, reference: dict, error: dict, files: list[str],
                  terms: tuple | None = None, **seconds: float) -> dict:
    """The part of summary.json every converged study writes; ``seconds`` adds study-specific timings
    (each a phase of ``timing`` too).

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
        "timing": {"mesh": problem.mesh_seconds, "forms": problem.timings.compile, **problem.timings.phases,
                   **{name: {"wall": value} for name, value in seconds.items()}},
        "files": files,
    }
