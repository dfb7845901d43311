"""Times read off an oscillation history: zero crossings, collapse time, period."""

from __future__ import annotations

import numpy as np


def zero_crossings(t: np.ndarray, x: np.ndarray) -> list[float]:
    """Times where x changes sign, by linear interpolation between samples.

    At a zero crossing of a breathing oscillation the curvature of x(t) is
    near zero, so the interpolation error is far below dt^2.
    """
    crossings = []
    for i in range(len(x) - 1):
        if x[i] == 0.0 and i > 0:
            crossings.append(float(t[i]))
        elif x[i] * x[i + 1] < 0:
            crossings.append(float(t[i] + (t[i + 1] - t[i]) * x[i] / (x[i] - x[i + 1])))
    return crossings


def oscillation_metrics(t: np.ndarray, inner: np.ndarray, outer: np.ndarray) -> dict:
    """Collapse times (first return to zero displacement), period and undershoot.

    The period is the time from the first to the third crossing of the inner
    displacement; a value that the history is too short to show is None.
    """
    inner_crossings = zero_crossings(t, inner)
    outer_crossings = zero_crossings(t, outer)
    return {
        "collapse_time": inner_crossings[0] if inner_crossings else None,
        "outer_collapse_time": outer_crossings[0] if outer_crossings else None,
        "period": inner_crossings[2] - inner_crossings[0] if len(inner_crossings) >= 3 else None,
        "min_inner_displacement": float(np.min(inner)),
    }
