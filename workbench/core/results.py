"""Relative errors of a study's results against its references, as summary.json's ``error`` entries hold them."""

from __future__ import annotations

from collections.abc import Iterable


def relative_error(value: float | None, reference: float | None) -> float | None:
    """|value - reference| / |reference|, or None when either was not measured (None)."""
    if value is None or reference is None:
        return None
    return abs(value - reference) / abs(reference)


def relative_errors(results: dict, reference: dict, keys: Iterable[str] | None = None) -> dict:
    """The relative error of ``results[key]`` against ``reference[key]`` for ``keys`` (default: the reference's)."""
    return {key: relative_error(results.get(key), reference[key]) for key in (reference if keys is None else keys)}
