"""PETSc options prefixes that are never reused within a process."""

from __future__ import annotations

import itertools

_numbers = itertools.count()


def unique_prefix(kind: str) -> str:
    """``workbench_<kind>_<n>_`` with a new n on every call.

    A prefix made from ``id()`` repeats once its object is freed, and the new solver would inherit the options
    the freed one left in PETSc's global options database (a lagged Jacobian, say)."""
    return f"workbench_{kind}_{next(_numbers)}_"
