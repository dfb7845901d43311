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


def forced_response_fit(t: np.ndarray, x: np.ndarray, drive: float, free: complex) -> dict:
    """Amplitude and phase of the steady forced part of x(t) under a drive sin(drive t).

    Linear least squares on x ~ A cos(drive t) + B sin(drive t) + e^(-delta t)
    (C cos(w t) + D sin(w t)) + c, the transient being the free mode of
    complex frequency ``free`` = w + i delta (known, e.g. from a linear
    reference), so the forced amplitude can be read before the transient has
    died out. Returns the amplitude hypot(A, B), the phase of the response
    relative to sin(drive t), and the RMS residual.
    """
    w, delta = free.real, free.imag
    decay = np.exp(-delta * t)
    columns = np.column_stack([np.cos(drive * t), np.sin(drive * t), decay * np.cos(w * t), decay * np.sin(w * t),
                               np.ones_like(t)])
    coefficients, *_ = np.linalg.lstsq(columns, x, rcond=None)
    a, b = coefficients[:2]
    residual = float(np.sqrt(np.mean((columns @ coefficients - x) ** 2)))
    return {"amplitude": float(np.hypot(a, b)), "phase": float(np.arctan2(a, b)), "rms_residual": residual}
