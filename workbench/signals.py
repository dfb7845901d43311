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


def damped_oscillation_fit(t: np.ndarray, x: np.ndarray) -> dict:
    """Least-squares fit x ~ A exp(-lambda t) cos(Omega t + phi) + c of a free decay about 0.

    The starting guess comes from the data alone: Omega from the mean spacing
    of the zero crossings, lambda from the drop of the largest |x| between the
    first and the last half of the record. Returns angular frequency Omega
    and decay rate lambda (in 1/[t]), amplitude, phase, offset and the RMS residual.
    """
    from scipy.optimize import curve_fit

    crossings = zero_crossings(t, x)
    if len(crossings) < 4:
        raise ValueError(f"a free decay needs at least 4 zero crossings to fit, found {len(crossings)}")
    omega = np.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])
    first, last = t < crossings[1], t > crossings[-2]
    decay = np.log(np.abs(x[first]).max() / np.abs(x[last]).max()) / (t[last].mean() - t[first].mean())

    def model(time, amplitude, rate, frequency, phase, offset):
        return amplitude * np.exp(-rate * time) * np.cos(frequency * time + phase) + offset

    guess = (x[0], max(decay, 0.0), omega, 0.0, 0.0)
    values, _ = curve_fit(model, t, x, p0=guess, maxfev=20000)
    amplitude, rate, frequency, phase, offset = (float(v) for v in values)
    residual = float(np.sqrt(np.mean((model(t, *values) - x) ** 2)))
    return {"angular_frequency": frequency, "decay_rate": rate, "amplitude": amplitude, "phase": phase,
            "offset": offset, "rms_residual": residual}
