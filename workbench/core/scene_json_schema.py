"""JSON Schemas of scene and sweep files, docs/scene.schema.json and docs/sweep.schema.json, generated from the
workbench's own descriptions of the two formats so TOML editors check the files as they are typed.

``scene_json_schema()`` turns the rows of ``workbench.core.scene_format.schema()`` (the common rows and every
study's own) into a JSON Schema; ``sweep_json_schema()`` turns the key tables of ``workbench.core.sweep``
(``SWEEP_FIELDS`` and the others) into one. ``make docs`` writes both with ``write_json_schemas`` and
``.taplo.toml`` associates ``runs/**/*.toml`` with the first, the sweep files with the second (taplo, Even
Better TOML). Each scene key carries its type, choices, numeric bounds (exclusive where the workbench's check is
strict), default, and a title and description giving the unit, the default and the rules the schema cannot
state.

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

The sweep schema refuses, like ``workbench.core.sweep.load_sweep``: an unknown table or key, a value of the
wrong type, a bad ``sweep.parallel``, ``sweep.ranks_per_case`` below 1, both or neither of ``sweep.base`` and
[[sweep.bases]], nothing to sweep, a swept key that is no scene key, an empty list of values, and a swept value
the key refuses alone (its type, choices, numeric bounds). It leaves to the workbench, which checks every case
before any runs: [zip] lists of equal lengths, a key both in [grid] and [zip], the base scene files, the
``set`` overrides, and each case as a scene (the conditions, the rules between keys, the study's scope).

Dialect: each file declares draft 2020-12 but uses only keywords that mean the same in draft 7 (no ``$ref``,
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
from workbench.core.sweep import PLOT_FIELDS, SWEEP_FIELDS, SWEEP_TABLES, SweepKey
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


def _sweep_table(where: str, doc: str, keys: dict[str, SweepKey], array: bool = False) -> dict[str, Any]:
    """One table of a sweep file ([where], or [[where]] for an array's) from its keys: their types, docs, choices and
    least values, the tables of an array, the keys required, and no other key."""
    properties: dict[str, Any] = {}
    for name, key in keys.items():
        value: dict[str, Any] = {"title": name, "description": key.doc, "type": key.type if isinstance(key.type, str) else list(key.type)}
        if key.choices:
            value["enum"] = list(key.choices)
        if key.minimum is not None:
            value["minimum"] = key.minimum
        if isinstance(key.items, dict):
            value["items"] = _sweep_table(f"{where}.{name}", key.doc, key.items, array=True)
        elif key.items is not None:
            value["items"] = {"type": key.items}
        properties[name] = value
    out: dict[str, Any] = {"title": f"[[{where}]]" if array else f"[{where}]", "description": doc, "type": "object",
                           "properties": properties, "additionalProperties": False}
    required = [name for name, key in keys.items() if key.required]
    if required:
        out["required"] = required
    return out


def _swept_values(section: str, rules: Schema) -> dict[str, Any]:
    """[grid] or [zip]: scene keys, no other, to non-empty lists of values each of which the key admits alone."""
    keys = {}
    for row in rules.fields:
        value = _key_schema(row)
        title = value.pop("title")
        for said in ("description", "default"):  # said once, by the scene schema
            value.pop(said, None)
        keys[row.key] = {"title": title, "description": f"Values of `{row.key}`, one a case: {row.doc.rstrip('.')}.",
                         "type": "array", "minItems": 1, "items": value}
    return {"title": f"[{section}]", "description": SWEEP_TABLES[section], "type": "object", "properties": keys,
            "additionalProperties": False}


def sweep_json_schema() -> dict[str, Any]:
    """The JSON Schema of a sweep file: the tables, then the rules between them (a base, something to sweep)."""
    rules = schema()
    sections = {"sweep": _sweep_table("sweep", SWEEP_TABLES["sweep"], SWEEP_FIELDS), "grid": _swept_values("grid", rules),
                "zip": _swept_values("zip", rules), "plot": _sweep_table("plot", SWEEP_TABLES["plot"], PLOT_FIELDS)}
    tables = {"type": "object", "properties": sections, "additionalProperties": False, "required": ["sweep"]}
    one_base = {"description": "Either `sweep.base` or [[sweep.bases]], not both.",
                "if": _in_section("sweep", {"required": ["bases"]}),
                "then": _in_section("sweep", {"properties": {"base": False}}), "else": _in_section("sweep", {"required": ["base"]})}
    something = {"description": "Something to sweep: a [grid] or a [zip] with a key.",
                 "if": {"not": _in_section("zip", {"minProperties": 1})}, "then": _in_section("grid", {"minProperties": 1})}
    return {"$schema": DIALECT, "title": "Workbench sweep file",
            "description": "A sweep (runs/sweep_*.toml, runs/trend_*.toml): runs of one or more base scenes over lists or grids "
                           "of scene key values, read by `workbench sweep`. Generated by workbench.core.scene_json_schema, "
                           "whose docstring lists what the workbench checks beyond it.",
            "allOf": [tables, one_base, something]}


def json_schema_text(json_schema: dict[str, Any]) -> str:
    """A schema as the shipped files hold it: indent 2, sorted keys, a newline at the end."""
    return json.dumps(json_schema, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


#: The shipped schema files (in docs/) and the generator of each.
SCHEMA_FILES = {"scene.schema.json": scene_json_schema, "sweep.schema.json": sweep_json_schema}


def write_json_schemas(directory: str | Path) -> list[Path]:
    """Write every schema of SCHEMA_FILES into ``directory`` (docs/), each through a temporary file and a rename."""
    written = []
    for name, generate in SCHEMA_FILES.items():
        path = Path(directory) / name
        tmp = path.with_name(f".{name}.tmp{os.getpid()}")
        tmp.write_text(json_schema_text(generate()), encoding="utf-8")
        os.replace(tmp, path)
        written.append(path)
    return written
