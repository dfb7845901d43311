"""A schema engine for TOML files of tables of typed keys: rows, conversion, checks, overrides, suggestions.

A schema is data: sections (tables) with a one-line doc each, and one ``Field`` row per dotted key
(type, unit, default, checks, doc, and an optional ``when`` condition on an earlier key). The engine
converts and checks a parsed file against the rows, applies ``key=value`` overrides, suggests the key
a misspelt one meant, and makes one frozen dataclass per section. It knows nothing of shells or
studies: the scene's rows and its rules between keys live in ``workbench.core.scene``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import operator
import re
import tomllib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from workbench.core.failures import InputError


class SceneError(InputError):
    """An invalid scene file or override; ``str(err)`` is one line naming the file and the key."""


def error(source: str, where: str, reason: str) -> SceneError:
    """The one-line error ``<source>: <where>: <reason>``."""
    return SceneError(f"{source}: {where}: {reason}")


class Reject(Exception):
    """A value failed its field's type or checks; the message is the reason."""


class Sentinel:
    """A default that is not a value; its text is what the reference shows."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return self.text


REQUIRED = Sentinel("required")
FILE_STEM = Sentinel("file stem")


def _with_unit(value: Any, unit: str) -> str:
    return f"{value!r}" if unit in ("", "1") else f"{value!r} {unit}"


_OPS: dict[str, tuple[Callable[[Any, Any], bool], str]] = {
    ">": (operator.gt, "greater than"),
    ">=": (operator.ge, "at least"),
    "<": (operator.lt, "less than"),
    "<=": (operator.le, "at most"),
}


@dataclasses.dataclass(frozen=True)
class Bound:
    """``value <op> ref``: ref is a number, or the dotted key of an earlier field."""

    op: str
    ref: float | str

    def describe(self) -> str:
        """The bound as the reference shows it, e.g. ``> 0``."""
        ref = f"`{self.ref}`" if isinstance(self.ref, str) else repr(self.ref)
        return f"{self.op} {ref}"

    def violation(self, value: Any, values: dict[str, Any], unit: str) -> str | None:
        """Why value breaks the bound, or None; values holds the fields checked so far."""
        test, words = _OPS[self.op]
        if isinstance(self.ref, str):
            limit = values[self.ref]
            target = f"{self.ref} ({_with_unit(limit, unit)})"
        else:
            limit = self.ref
            target = repr(limit)
        return None if test(value, limit) else f"must be {words} {target}, got {value!r}"


@dataclasses.dataclass(frozen=True)
class Pattern:
    """A text value must match regex in full; text says so in words."""

    regex: str
    text: str

    def describe(self) -> str:
        """The rule as the reference shows it."""
        return self.text

    def violation(self, value: str, values: dict[str, Any], unit: str) -> str | None:
        """Why value does not match, or None."""
        return None if re.fullmatch(self.regex, value) else f"must be {self.text}, got {value!r}"


def gt(ref: float | str) -> Bound:
    """value > ref."""
    return Bound(">", ref)


def ge(ref: float | str) -> Bound:
    """value >= ref."""
    return Bound(">=", ref)


def lt(ref: float | str) -> Bound:
    """value < ref."""
    return Bound("<", ref)


def le(ref: float | str) -> Bound:
    """value <= ref."""
    return Bound("<=", ref)


@dataclasses.dataclass(frozen=True)
class Field:
    """One key of the schema. kind is float, int, bool, str, list (of numbers), or a tuple of allowed values."""

    key: str
    kind: type | tuple[Any, ...]
    unit: str
    default: Any
    checks: tuple[Bound | Pattern, ...]
    doc: str
    when: tuple[str, tuple[Any, ...]] | None = None

    def applies(self, values: dict[str, Any]) -> bool:
        """Whether the key belongs in a scene whose earlier fields are ``values``."""
        return self.when is None or values.get(self.when[0]) in self.when[1]

    @property
    def section(self) -> str:
        """The table the key lives in."""
        return self.key.partition(".")[0]

    @property
    def name(self) -> str:
        """The key inside its table; also the dataclass attribute name."""
        return self.key.partition(".")[2]

    @property
    def type(self) -> type:
        """The Python type of the value."""
        return type(self.kind[0]) if isinstance(self.kind, tuple) else self.kind


def field(key: str, kind: type | tuple[Any, ...], unit: str, default: Any,
          *checks: Bound | Pattern, doc: str, when: tuple[str, tuple[Any, ...]] | None = None) -> Field:
    """One schema row; ``when=(key, values)`` makes it apply only when that earlier key is one of values."""
    return Field(key, kind, unit, default, checks, doc, when)


# ------------------------------------------------------------------ messages

def describe(value: Any) -> str:
    """A parsed TOML value in words, for messages: ``integer 3``, ``string 'x'``, ``a table``."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, int):
        return f"integer {value}"
    if isinstance(value, float):
        return f"float {value!r}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return f"{type(value).__name__} {value}"


def _did_you_mean(matches: Sequence[str]) -> str:
    return f" (did you mean {matches[0]}?)" if matches else ""


_NUMBER_WITH_UNIT = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*")
_PREFIXES = {"": 1.0, "G": 1e9, "M": 1e6, "k": 1e3, "c": 1e-2, "m": 1e-3,
             "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "n": 1e-9}


def _unit_hint(value: Any, unit: str) -> str:
    """A hint for a number written as text, e.g. '20 MPa' where Pa is expected."""
    match = isinstance(value, str) and _NUMBER_WITH_UNIT.fullmatch(value)
    if not match:
        return ""
    number, written = float(match[1]), match[2]
    if not written:
        return "; write the number without quotes"
    units = "dimensionless" if unit == "1" else unit
    prefix = written.removesuffix(unit) if unit != "1" and written.endswith(unit) else None
    if prefix in _PREFIXES:
        return f"; plain numbers are SI base units ({units}), so write {number * _PREFIXES[prefix]:.12g}"
    return f"; plain numbers are SI base units ({units}), so convert and drop the unit"


def not_a_table(source: str, section: str, value: Any) -> SceneError:
    """The error for a section given as something other than a table."""
    return error(source, section, f"expected a table [{section}], got {describe(value)}")


def from_override(key: str, origins: dict[str, str]) -> str:
    """`` (from override '<text>')`` when key was set on the command line, else empty."""
    return f" (from override {origins[key]!r})" if key in origins else ""


# ---------------------------------------------------------------- conversion

def convert(field: Field, value: Any) -> Any:
    """value as the field's Python type, or raise Reject."""
    expected = field.type
    if expected is list:
        if not isinstance(value, list):
            raise Reject(f"expected a list of numbers in {field.unit}, got {describe(value)}")
        return tuple(convert(dataclasses.replace(field, kind=float), item) for item in value)
    if expected is float:
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            what = "a number" if field.unit == "1" else f"a number in {field.unit}"
            raise Reject(f"expected {what}, got {describe(value)}{_unit_hint(value, field.unit)}")
        if not math.isfinite(value):
            raise Reject(f"must be a finite number, got {value!r}")
        value = float(value)
    elif expected is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise Reject(f"expected an integer, got {describe(value)}{_unit_hint(value, field.unit)}")
        value = int(value)
    elif not isinstance(value, expected):
        noun = {bool: "true or false", str: "a string"}[expected]
        raise Reject(f"expected {noun}, got {describe(value)}")
    if isinstance(field.kind, tuple) and value not in field.kind:
        close = difflib.get_close_matches(value, field.kind, n=1) if isinstance(value, str) else []
        allowed = ", ".join(map(repr, field.kind))
        raise Reject(f"must be one of {allowed}, got {value!r}{_did_you_mean([repr(c) for c in close])}")
    return value


def _override_value(text: str, field: Field) -> Any:
    """The value of a key=value override: TOML if it parses, else the bare text."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text.strip()
    if set(parsed) != {"v"} or (field.type is str and not isinstance(parsed["v"], str)):
        return text.strip()
    return parsed["v"]


def copy_tables(raw: dict[str, Any]) -> dict[str, Any]:
    """raw with each table copied, so filling it leaves the caller's dict alone."""
    return {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}


# ---------------------------------------------------------------- the schema

class Schema:
    """Sections (name -> doc, in file order) and their rows; ``optional`` sections exist only when given.

    Rows are checked in order, so a ``when`` condition or a bound may name only an earlier key. The same
    Field listed twice is kept once; two different rows for one key are an error."""

    def __init__(self, sections: dict[str, str], fields: Iterable[Field], optional: Iterable[str] = ()) -> None:
        self.sections = dict(sections)
        self.optional = tuple(optional)
        self.by_key: dict[str, Field] = {}
        for row in fields:
            if self.by_key.setdefault(row.key, row) != row:
                raise ValueError(f"two different schema rows for {row.key}")
        self.fields: tuple[Field, ...] = tuple(self.by_key.values())

    def rows(self, section: str) -> tuple[Field, ...]:
        """The rows of one section, in order."""
        return tuple(f for f in self.fields if f.section == section)

    def suggest_key(self, key: str) -> str:
        """`` (did you mean <key>?)`` for the known key a misspelt one most likely meant, or empty."""
        section, _, name = key.rpartition(".")
        same_name = [f.key for f in self.fields if f.name == name]
        in_section = difflib.get_close_matches(name, [f.name for f in self.fields if f.section == section], n=1)
        anywhere = difflib.get_close_matches(key, list(self.by_key), n=1)
        return _did_you_mean(same_name or [f"{section}.{m}" for m in in_section] or anywhere)

    def suggest_section(self, section: str) -> str:
        """`` (did you mean ...?)`` for an unknown section: a key of that name, or a close section."""
        same_name = [f.key for f in self.fields if f.name == section]
        return _did_you_mean(same_name or difflib.get_close_matches(section, list(self.sections), n=1))

    def check_structure(self, raw: dict[str, Any], source: str) -> None:
        """Refuse unknown sections, sections that are not tables, and unknown keys."""
        for section, table in raw.items():
            if section not in self.sections:
                raise error(source, section, f"unknown section{self.suggest_section(section)}")
            if not isinstance(table, dict):
                raise not_a_table(source, section, table)
            for name in table:
                key = f"{section}.{name}"
                if key not in self.by_key:
                    raise error(source, key, f"unknown key{self.suggest_key(key)}")

    def values(self, raw: dict[str, Any], source: str, origins: dict[str, str]) -> dict[str, Any]:
        """Every field's value by dotted key: given values converted, defaults filled, all checked.

        A row whose ``when`` does not hold is None (and an error if given); the rows of an absent optional
        section are left out. origins holds the override text by key, quoted in errors."""
        values: dict[str, Any] = {}
        for row in self.fields:
            if row.section in self.optional and row.section not in raw:
                continue
            table = raw.get(row.section, {})
            try:
                if not row.applies(values):
                    if row.name in table:
                        key, allowed = row.when
                        raise Reject(f"applies only when {key} is {' or '.join(map(repr, allowed))}, "
                                     f"not {values[key]!r}; remove it")
                    value = None
                elif row.name in table:
                    value = convert(row, table[row.name])
                elif row.default is REQUIRED:
                    raise error(source, row.section, f"missing required key {row.key}")
                elif row.default is FILE_STEM:
                    value = Path(source).stem
                else:
                    value = row.default
                for check in row.checks if value is not None else ():
                    for item in (value if isinstance(value, tuple) and row.type is list else (value,)):
                        if reason := check.violation(item, values, row.unit):
                            raise Reject(reason)
            except Reject as reject:
                raise error(source, row.key, f"{reject}{from_override(row.key, origins)}") from None
            values[row.key] = value
        return values

    def apply_overrides(self, raw: dict[str, Any], overrides: Sequence[str],
                        source: str) -> tuple[dict[str, Any], dict[str, str]]:
        """A copy of raw with the ``key=value`` overrides set, and the override text by dotted key."""
        raw = copy_tables(raw)
        origins: dict[str, str] = {}
        for text in overrides:
            key, sep, value = text.partition("=")
            key = key.strip()
            if not sep:
                raise error(source, f"override {text!r}", "expected key=value")
            row = self.by_key.get(key)
            if row is None:
                raise error(source, f"override {text!r}", f"unknown key {key}{self.suggest_key(key)}")
            table = raw.setdefault(row.section, {})
            if not isinstance(table, dict):
                raise not_a_table(source, row.section, table)
            table[row.name] = _override_value(value, row)
            origins[key] = text
        return raw, origins

    def section_class(self, section: str, module: str, **namespace: Any) -> type:
        """A frozen dataclass named after the section, one attribute per row; namespace adds members."""
        rows = [(f.name, f.type) for f in self.rows(section)]
        cls = dataclasses.make_dataclass(section.title(), rows, frozen=True, namespace=namespace)
        cls.__module__ = module
        cls.__doc__ = self.sections[section]
        return cls
