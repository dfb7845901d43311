"""The Scene reference, docs/scene_reference.md, generated from the scene schema so the two cannot drift.

``make docs`` writes ``reference_markdown()`` there; tests/test_cli.py checks that the file is current.
"""

from __future__ import annotations

from typing import Any

import tomli_w

from workbench.core.scene import DERIVED, EFFECT_NEEDS, EFFECTS
from workbench.core.scene_format import schema
from workbench.core.schema import Field, Sentinel


def _toml_value(value: Any) -> str:
    if isinstance(value, (list, tuple)):  # on one line, for a table cell
        return "[" + ", ".join(map(_toml_value, value)) + "]"
    return tomli_w.dumps({"v": value}).partition("=")[2].strip()


def _allowed(field: Field) -> str:
    if isinstance(field.kind, tuple):
        return ", ".join(f"`{_toml_value(v)}`" for v in field.kind)
    if field.type is bool:
        return "`true`, `false`"
    rules = " and ".join(check.describe() for check in field.checks)
    if field.type is list:
        return f"a list of numbers, each {rules}" if rules else "a list of numbers"
    return rules or {float: "any finite number", int: "any integer", str: "any text"}[field.type]


def _condition(field: Field) -> str:
    if field.when is None:
        return ""
    key, allowed = field.when
    return f" (only when `{key}` is {' or '.join(f'`{_toml_value(v)}`' for v in allowed)})"


def _default(field: Field) -> str:
    return repr(field.default) if isinstance(field.default, Sentinel) else f"`{_toml_value(field.default)}`"


_PREAMBLE = """\
Scene files (`runs/*.toml`) are TOML with the tables below; any other table or key is an error.
Plain numbers are SI base units (m, Pa, kg/m^3, s; unit `1` means dimensionless), so write
`20e6`, not `"20 MPa"`. Nondimensional values are derived from these inputs and reported,
never assumed. Any key can be overridden with `--set section.key=value`; the value is read as
TOML, or as bare text if it is not valid TOML, and is validated like the file."""


def reference_markdown() -> str:
    """The "Scene reference" documentation, generated from the schema."""
    rules = schema()
    lines = ["# Scene reference", "", _PREAMBLE, ""]
    for section, doc in rules.sections.items():
        if section in EFFECTS:
            doc += " Optional: the effect is simulated only when this table is present."
            doc += "".join(f" Needs [{need}]." for need in EFFECT_NEEDS.get(section, ()))
            doc += " Needs a closed shell (`geometry.sector` octant or full)." if section == "gas" else ""
        lines += [f"## [{section}]", "", doc, "",
                  "| Key | Unit | Default | Allowed | Meaning |", "|---|---|---|---|---|"]
        lines += [f"| `{f.key}` | {f.unit or '—'} | {_default(f)} | {_allowed(f)} | {f.doc}{_condition(f)} |"
                  for f in rules.rows(section)]
        lines.append("")
    lines += ["## Derived values", "",
              "Computed from the inputs and reported by every run (attributes of the loaded scene).", "",
              "| Name | Unit | Meaning |", "|---|---|---|"]
    lines += [f"| `{key}` | {unit} | {meaning} |" for key, unit, meaning in DERIVED]
    return "\n".join(lines) + "\n"
