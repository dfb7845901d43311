"""A JSON Schema of scene files, docs/scene.schema.json, generated from the scene schema so TOML editors check scenes as they are typed.

``scene_json_schema()`` turns the rows of ``workbench.core.scene_format.schema()`` (the common rows and every
study's own) into a JSON Schema; ``make docs`` writes it with ``write_scene_json_schema`` and ``.taplo.toml``
associates ``runs/**/*.toml`` with it (taplo, Even Better TOML). Each key carries its type, choices, numeric
bounds (exclusive where the workbench's check is strict), default, and a title and description giving the
unit, the default and the rules the schema cannot state.

Like the loader, the schema refuses: an unknown table or key (``additionalProperties: false``), a value of the
wrong type, a bad choice, a number out of its numeric bounds, a missing required key, a key given where its
condition (``Field.when``: another key's value, its default when absent) does not hold, an effect table
without the tables it needs, [gas] in an open shell, an odd imperfection degree on the octant, a
``solver.accuracy`` preset for a study without measured presets; and, like ``workbench check``, a material
model, sector or effect table outside the study's scope.

It cannot state, and the workbench still checks: bounds against another key (``geometry.outer_radius >
geometry.inner_radius``, each named in the key's description); the double-precision scales and the thinnest
meshed shell (``workbench.core.scene.check_scales``); a key that differs from the preset of
``solver.accuracy``; integers written as floats (JSON Schema's ``integer`` admits ``2.0``, the workbench does
not); non-finite numbers; and each study's own ``validate`` (the mixed form's limits, the tables the reduced
model needs, the physics).

Dialect: the file declares draft 2020-12 but uses only keywords that mean the same in draft 7 (no ``$ref``,
``$defs``, ``dependentRequired``, ``prefixItems``, ``unevaluatedProperties``): taplo's validator is built
without the 2019-09 and 2020-12 drafts and reads every schema as draft 7.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from workbench.core.presets import with_presets
from workbench.core.scene import CLOSED_SECTORS, EFFECT_NEEDS, EFFECTS
from workbench.core.scene_format import schema
from workbench.core.schema import FILE_STEM, REQUIRED, Bound, Field, Pattern, Schema, Sentinel
from workbench.studies.registry import STUDIES

DIALECT = "https://json-schema.org/draft/2020-12/schema"

_TYPES = {float: "number", int: "integer", bool: "boolean", str: "string", list: "array"}
_BOUND_KEYWORDS = {">": "exclusiveMinimum", ">=": "minimum", "<": "exclusiveMaximum", "<=": "maximum"}


def _text(value: Any) -> str:
    """A value as it is written in the file (strings quoted, true/false), for descriptions."""
    return json.dumps(list(value) if isinstance(value, tuple) else value, ensure_ascii=False)


def _checks(checks: tuple[Bound | Pattern, ...]) -> dict[str, Any]:
    """The JSON Schema keywords of a row's checks that name no other key."""
    out: dict[str, Any] = {}
    for check in checks:
        if isinstance(check, Pattern):
            out["pattern"] = f"^(?:{check.regex})$"  # JSON Schema patterns are searched, the workbench's matched in full
        elif not isinstance(check.ref, str):
            out[_BOUND_KEYWORDS[check.op]] = check.ref
    return out


def _description(row: Field) -> str:
    """The row's doc with its unit, default, condition and the bounds against other keys the schema leaves to the workbench."""
    parts = [row.doc[0].upper() + row.doc[1:].rstrip(".") + "."]
    if row.unit not in ("", "1"):
        parts.append(f"Unit: {row.unit}.")
    if row.default is REQUIRED:
        parts.append("Required." if row.when is None else "Required where it applies.")
    elif row.default is FILE_STEM:
        parts.append("Default: the scene file's name without `.toml`.")
    else:
        parts.append(f"Default: {_text(row.default)}.")
    if row.when is not None:
        key, allowed = row.when
        parts.append(f"Only when `{key}` is {' or '.join(map(_text, allowed))}.")
    relative = [check.describe() for check in row.checks if isinstance(check, Bound) and isinstance(check.ref, str)]
    if relative:
        parts.append(f"Must be {' and '.join(relative)}: checked by the workbench, not by this schema.")
    return " ".join(parts)


def _key_schema(row: Field) -> dict[str, Any]:
    """The JSON Schema of one key's value: type, choices, numeric bounds, default, title and description."""
    out: dict[str, Any] = {"title": row.key if row.unit in ("", "1") else f"{row.key} [{row.unit}]",
                           "description": _description(row), "type": _TYPES[row.type]}
    if isinstance(row.kind, tuple):
        out["enum"] = list(row.kind)
    if row.type is list:
        out["items"] = {"type": "number", **_checks(row.checks)}
    else:
        out.update(_checks(row.checks))
    if not isinstance(row.default, Sentinel):
        out["default"] = list(row.default) if isinstance(row.default, tuple) else row.default
    return out


def _in_section(section: str, table: dict[str, Any], present: bool = True) -> dict[str, Any]:
    """A whole-file schema that applies ``table`` to the [section] table; ``present`` also requires the table."""
    return {**({"required": [section]} if present else {}), "properties": {section: table}}


def _holds(rules: Schema, key: str, allowed: tuple[Any, ...]) -> dict[str, Any]:
    """A whole-file schema met when ``key`` resolves to one of ``allowed``: the value given, else its default."""
    row = rules.by_key[key]
    one_of = {"properties": {row.name: {"enum": list(allowed)}}}
    if isinstance(row.default, Sentinel) or row.default not in allowed:
        return _in_section(row.section, {"required": [row.name], **one_of})
    if row.when is not None or row.section in rules.optional:
        raise ValueError(f"{key}: a condition on a conditional or optional key whose default meets it has no form here")
    return _in_section(row.section, one_of, present=False)


def _conditional(rules: Schema, rows: list[Field]) -> dict[str, Any]:
    """Where the rows' common condition holds their keys may be given (and must, if required); elsewhere they must not."""
    section = rows[0].section
    key, allowed = rows[0].when
    out: dict[str, Any] = {"description": f"[{section}] keys that apply only when `{key}` is {' or '.join(map(_text, allowed))}.",
                           "if": _holds(rules, key, allowed),
                           "else": _in_section(section, {"properties": {row.name: False for row in rows}}, present=False)}
    required = [row.name for row in rows if row.default is REQUIRED]
    if required:
        out["then"] = _in_section(section, {"required": required})
    return out


def _conditions(rules: Schema) -> list[dict[str, Any]]:
    """One if-then-else per condition and table, in schema order."""
    groups: dict[tuple, list[Field]] = {}
    for row in rules.fields:
        if row.when is not None:
            groups.setdefault((row.section, row.when), []).append(row)
    return [_conditional(rules, rows) for rows in groups.values()]


def _section_schema(rules: Schema, section: str) -> dict[str, Any]:
    """One table: its keys, the keys required wherever the table is, and no other key."""
    rows = rules.rows(section)
    doc = rules.sections[section]
    if section in EFFECTS:
        doc += " Optional: the effect is simulated only when this table is present."
    out: dict[str, Any] = {"title": f"[{section}]", "description": doc, "type": "object",
                           "properties": {row.name: _key_schema(row) for row in rows}, "additionalProperties": False}
    required = [row.name for row in rows if row.default is REQUIRED and row.when is None]
    if required:
        out["required"] = required
    return out


def _rules_between_keys(rules: Schema) -> list[dict[str, Any]]:
    """workbench.core.scene.check_rules, the preset's study and the studies' scope, as whole-file schemas."""
    out: list[dict[str, Any]] = [{"description": f"[{effect}] needs {', '.join(f'[{n}]' for n in needs)}, the medium it acts through.",
                                  "if": {"required": [effect]}, "then": {"required": list(needs)}}
                                 for effect, needs in EFFECT_NEEDS.items()]
    out.append({"description": "[gas] needs a closed shell: `geometry.sector` octant or full.",
                "if": {"required": ["gas"]}, "then": _holds(rules, "geometry.sector", CLOSED_SECTORS)})
    imperfect = _in_section("geometry", {"required": ["imperfection"], "properties": {"imperfection": {"not": {"const": 0}}}})
    out.append({"description": "The octant's symmetry plane z = 0 admits only an even `geometry.imperfection_degree`.",
                "if": {"allOf": [_holds(rules, "geometry.sector", ("octant",)), imperfect]},
                "then": _in_section("geometry", {"properties": {"imperfection_degree": {"multipleOf": 2}}}, present=False)})
    presets = tuple(name for name in rules.by_key["solver.accuracy"].kind if name)
    out.append({"description": "A `solver.accuracy` preset needs a study with measured presets.",
                "if": _holds(rules, "solver.accuracy", presets), "then": _holds(rules, "study.type", with_presets())})
    for study in STUDIES:
        scope = [_holds(rules, "material.model", study.models), _holds(rules, "geometry.sector", study.sectors)]
        scope += [{"properties": {effect: False}} for effect in EFFECTS if effect not in study.effects]
        out.append({"description": f"The scope of study {study.name!r}: its material models, sectors and effect tables.",
                    "if": _holds(rules, "study.type", (study.name,)), "then": {"allOf": scope}})
    return out


def scene_json_schema() -> dict[str, Any]:
    """The JSON Schema of a scene file: the tables, then the conditions and the rules between keys."""
    rules = schema()
    sections = {section: _section_schema(rules, section) for section in rules.sections}
    tables = {"type": "object", "properties": sections, "additionalProperties": False,
              "required": [name for name, table in sections.items() if name not in rules.optional and "required" in table]}
    return {"$schema": DIALECT, "title": "Workbench scene file",
            "description": "A scene (runs/*.toml): one run of the shelled-microbubble workbench; the Scene reference is "
                           "docs/scene_reference.md. Plain numbers are SI base units. Generated by "
                           "workbench.core.scene_json_schema, whose docstring lists what the workbench checks beyond it.",
            "allOf": [tables, *_conditions(rules), *_rules_between_keys(rules)]}


def scene_json_schema_text() -> str:
    """scene_json_schema() as the shipped file holds it: indent 2, sorted keys, a newline at the end."""
    return json.dumps(scene_json_schema(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def write_scene_json_schema(path: str | Path) -> Path:
    """Write the JSON Schema to ``path`` (docs/scene.schema.json) through a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(scene_json_schema_text(), encoding="utf-8")
    os.replace(tmp, path)
    return path
