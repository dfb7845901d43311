"""One way from a scene file to a run: load, find the study, check its scope, validate, estimate the cost, resolve the model.

The command line (``run``, ``check``), sweeps, accuracy ladders, benchmarks and the tests all start
here, so a scene that one of them accepts every other accepts too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from workbench.core.cost import Cost, estimate, refuse_large
from workbench.core.model import Model, resolve
from workbench.core.scene import Scene
from workbench.core.scene_format import load_scene
from workbench.studies import registry
from workbench.studies.base import Study


@dataclass(frozen=True)
class Prepared:
    """A validated scene, the study that runs it, its resolved nondimensional model and the estimated cost of its run."""

    scene: Scene
    study: Study
    model: Model
    cost: Cost


def prepare(path: str | Path, overrides: Sequence[str] = (), allow_large: bool = False) -> Prepared:
    """load -> study -> check scope -> study.validate -> estimate the cost -> resolve the model; raises SceneError/ValueError.

    Every error is one line naming the file and the key (SceneError is a ValueError). A run this machine could not
    finish (workbench.core.cost.refuse_large) is refused here, before anything is meshed, unless ``allow_large``."""
    scene = load_scene(path, overrides)
    study = registry.study(scene.study.type)
    registry.check_scope(scene, study)
    study.validate(scene)
    cost = estimate(scene, meshed=study.meshed)
    if not allow_large:
        refuse_large(scene, cost)
    return Prepared(scene, study, resolve(scene), cost)
