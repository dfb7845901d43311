"""The whole scene format and its loaders: the common rows of workbench.core.scene plus each study's own.

A study declares the ``study.*`` rows only it reads (``Study.fields``); this module, above the studies,
assembles them with the common rows into the schema, generates the section dataclasses, and reads,
overrides, fills in presets and validates scene files. workbench.core.scene (below the studies) holds the
rows, the rules and the Scene type the studies import, so the format depends on the studies and never the
other way round.
"""

from __future__ import annotations

import dataclasses
import functools
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from forms.parameters import beta_from_poisson
from workbench.core.presets import apply_preset
from workbench.core.scene import (
    COMMON_STUDY_ROWS,
    EFFECTS,
    ROWS_AFTER_STUDY,
    ROWS_BEFORE_STUDY,
    SECTIONS,
    Scene,
    check_rules,
)
from workbench.core.schema import REQUIRED, Field, SceneError, Schema, describe, field
from workbench.studies.registry import STUDIES


def _study_rows() -> tuple[Field, ...]:
    """study.type, the common study.* rows, then each study's own rows in registry order.

    A study's row applies only to the studies that list it, unless it has a condition of its own."""
    owners: dict[str, list[str]] = {}
    rows: dict[str, Field] = {}
    for study in STUDIES:
        for row in study.fields:
            if rows.setdefault(row.key, row) != row:
                raise ValueError(f"study {study.name!r} declares {row.key} unlike another study does")
            owners.setdefault(row.key, []).append(study.name)
    owned = tuple(row if row.when else dataclasses.replace(row, when=("study.type", tuple(owners[key])))
                  for key, row in rows.items())
    names = tuple(study.name for study in STUDIES)
    return (field("study.type", names, "", REQUIRED, doc="which study to run"), *COMMON_STUDY_ROWS, *owned)


@functools.cache
def schema() -> Schema:
    """The scene schema: every section and row, in the order they are checked (assembled on first use)."""
    return Schema(SECTIONS, (*ROWS_BEFORE_STUDY, *_study_rows(), *ROWS_AFTER_STUDY), optional=EFFECTS)


# ------------------------------------------------------- generated dataclasses

def _beta(material: Any) -> float | None:
    """ν/(1−2ν) = λ/(2μ), dimensionless; None for a model without ν."""
    return None if material.poisson_ratio is None else beta_from_poisson(material.poisson_ratio)


def _rebuild(section: str, values: dict[str, Any]) -> Any:
    """A section's instance from its values: how pickle reaches the section classes, made on first use."""
    return _classes()[section](**values)


def _reducer(section: str):
    def reduce(self: Any) -> tuple:
        return _rebuild, (section, {f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
    return reduce


@functools.cache
def _classes() -> dict[str, type]:
    """One frozen dataclass per section but [scene] (whose keys are Scene's own attributes)."""
    return {
        section: schema().section_class(section, __name__, __reduce__=_reducer(section),
                                         **({"beta": property(_beta)} if section == "material" else {}))
        for section in SECTIONS
        if section != "scene"
    }


def scene_from_dict(raw: dict[str, Any], source: str = "<dict>",
                    overrides: Sequence[str] = ()) -> Scene:
    """Validate a parsed scene (nested tables, as from tomllib) after applying key=value overrides."""
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: expected a table of sections, got {describe(raw)}")
    rules = schema()
    raw, origins = rules.apply_overrides(raw, overrides, source)
    rules.check_structure(raw, source)
    raw = apply_preset(raw, source, origins, rules.by_key)
    values = rules.values(raw, source, origins)
    check_rules(values, raw, source)
    sections = {
        section: cls(**{f.name: values[f.key] for f in rules.rows(section)})
        if section not in EFFECTS or section in raw else None
        for section, cls in _classes().items()
    }
    top = {f.name: values[f.key] for f in rules.rows("scene")}
    return Scene(**top, **sections, source=Path(source))


def load_scene(path: str | Path, overrides: Sequence[str] = ()) -> Scene:
    """Read, override and validate a scene file; raise SceneError with a one-line message."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{source}: no such scene file") from None
    except UnicodeDecodeError:
        raise SceneError(f"{source}: not UTF-8 text") from None
    except OSError as exc:
        raise SceneError(f"{source}: cannot read: {exc.strerror}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: invalid TOML: {' '.join(str(exc).split())}") from None
    return scene_from_dict(raw, source, overrides)
