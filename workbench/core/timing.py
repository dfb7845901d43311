"""Where a run's time went: summary.json's ``timing`` and its log line.

A study reports the wall seconds of its mesh, its forms (JIT compilation) and its phases (the load
ramp, the time steps, an eigen-solve, ...; workbench.solvers.newton.Timings.phase), each phase with its
seconds of assembly and of the solver and the rest (``other``: recording, checks, Python). The runner
adds the rest of the study (``other``), the optional outputs written after summary.json (``outputs``:
fields, plots) and the run's ``total``. Every number is the largest over the ranks.
"""

from __future__ import annotations

import numpy as np
from mpi4py import MPI


def complete(timing: dict, study_seconds: float) -> dict:
    """``timing`` of a study with each phase's ``other`` and the study's unaccounted ``other`` filled in."""
    out = dict(timing)
    accounted = timing.get("mesh", 0.0) + timing.get("forms", 0.0)
    for name, part in timing.items():
        if isinstance(part, dict):
            phase = dict(part)
            if "assembly" in part:
                phase["other"] = part["wall"] - part["assembly"] - part["solve"]
            out[name] = phase
            accounted += part["wall"]
    out["other"] = max(study_seconds - accounted, 0.0)
    return out


def largest_over_ranks(timing: dict, comm) -> dict:
    """Every number of ``timing``, the largest over the ranks (collective; the same keys on every rank)."""
    flat = [(name, key) for name, part in timing.items() for key in (part if isinstance(part, dict) else [None])]
    local = np.array([timing[name][key] if key else timing[name] for name, key in flat], dtype=float)
    largest = np.empty_like(local)
    comm.Allreduce(local, largest, op=MPI.MAX)
    out: dict = {}
    for (name, key), value in zip(flat, largest):
        if key is None:
            out[name] = float(value)
        else:
            out.setdefault(name, {})[key] = float(value)
    return out


def describe(timing: dict) -> str:
    """One line: each part's seconds, a phase's assembly and solver in brackets."""
    parts = []
    for name, part in timing.items():
        if name == "total":
            continue
        if isinstance(part, dict):
            inner = ", ".join(f"{key} {part[key]:.1f}" for key in ("assembly", "solve", "other") if key in part)
            parts.append(f"{name.replace('_', '-')} {part['wall']:.1f} s" + (f" ({inner})" if inner else ""))
        else:
            parts.append(f"{name} {part:.1f} s")
    return f"time: {', '.join(parts)}; total {timing.get('total', 0.0):.1f} s"
