"""Relative errors of a study's results against its references, as summary.json's ``error`` entries hold them.

Against a zero reference (a zero load's displacement, say) a relative error does not exist: the absolute
error is reported instead, under the key ``<key>_absolute``, in the units of the quantity.
"""

from __future__ import annotations

from collections.abc import Iterable

#: The suffix of an error entry that is absolute because its reference is zero.
ABSOLUTE = "_absolute"


def relative_error(value: float | None, reference: float | None) -> float | None:
    """|value - reference| / |reference| (|value - reference| for a zero reference), or None when either was
    not measured (None)."""
    if value is None or reference is None:
        return None
    return abs(value - reference) / (abs(reference) or 1.0)


def relative_errors(results: dict, reference: dict, keys: Iterable[str] | None = None) -> dict:
    """The relative error of ``results[key]`` against ``reference[key]`` for ``keys`` (default: the reference's);
    a zero reference's entry is the absolute error, named ``key + ABSOLUTE``."""
    return {key + (ABSOLUTE if reference[key] == 0 else ""): relative_error(results.get(key), reference[key])
            for key in (reference if keys is None else keys)}


def error_text(errors: dict, key: str) -> str:
    """``error 1.2e-05`` for a relative error of ``key``, ``absolute error 3e-17`` for one against zero."""
    if key in errors:
        return "error n/a" if errors[key] is None else f"error {errors[key]:.2e}"
    return f"absolute error {errors[key + ABSOLUTE]:.2e}"
