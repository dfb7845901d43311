"""A released shell seeded with the growing Floquet solution of one degree, and its 3D growth beside the multiplier.

From the mesh's own forcing (or ``study.shape_noise``) a degree's amplitude is
a mix of its Floquet solutions: the growing one, the decaying one and the
neutral ones of its thickness modes. At the headline load a degree grows by
about 200 a period, so the linear range (from the mesh's 1e-7 R_I to the
flag's 1 % of the breathing amplitude) holds 1.5 periods, and in the first
the mix is far from the growing solution alone: the growth a period, read at
equal phases, ranges from 50 to 830 for the full shell's degree 15 (Floquet:
205). With ``study.floquet_seed_degree`` the collapse study starts the shell on
the growing solution itself, displacement and velocity through the thickness
from the shape-stability model (reduced/shape_stability.py) on the zonal
harmonic of that degree, at the inner-face RMS ``study.floquet_seed_amplitude``.
Its amplitude then grows by the multiplier over every period, A(t + T) = mu
A(t) at every t, which the comparison reads at each recorded step while
t + T is before the non-spherical flag (the end of the linear range).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from workbench.core.scene import Scene
from workbench.post.nonspherical import MAX_DEGREE
from workbench.reduced import shape_stability
from workbench.reduced.floquet_scene import liquid_ratio
from workbench.references.radial_grid import RadialGrid, static_inflation

#: The 3D growth a period agrees with the multiplier within this relative difference.
AGREEMENT = 0.1
#: The fewest steps of the run at which the growth a period is read.
FEWEST_READINGS = 5
#: The effects the shape-stability model of the release has: an inviscid liquid.
SEED_EFFECTS = ("liquid",)


@dataclass(frozen=True)
class ReleaseMode:
    """The growing Floquet solution of one degree at release (t = 0), on the shape model's radial grid, R_I and
    gamma units: radial U and tangential W nodal values and their rates, scaled to U = 1 at the inner face."""

    degree: int
    grid: RadialGrid
    radial: np.ndarray
    tangential: np.ndarray
    radial_rate: np.ndarray
    tangential_rate: np.ndarray
    multiplier: complex  # the largest Floquet multiplier
    period: float  # of the 1D radial motion


def check(scene: Scene) -> None:
    """A seed the release's shape-stability model has, of a degree the run records and its sector admits;
    ValueError naming the key otherwise."""
    degree, source = scene.study.floquet_seed_degree, scene.source
    if not degree:
        return
    if not scene.study.floquet_seed_amplitude > 0:
        raise ValueError(f"{source}: study.floquet_seed_amplitude: study.floquet_seed_degree = {degree} seeds that "
                         "degree's growing Floquet solution at this RMS radial displacement of the inner face; give "
                         "one > 0 m")
    if not 2 <= degree <= MAX_DEGREE:
        raise ValueError(f"{source}: study.floquet_seed_degree: {degree} is not a shape degree the run's harmonic fit "
                         f"measures; give 2..{MAX_DEGREE} (0: no seed)")
    if scene.geometry.sector == "octant" and degree % 2:
        raise ValueError(f"{source}: study.floquet_seed_degree: the zonal harmonic of an odd degree ({degree}) is not "
                         "symmetric about z = 0, which the octant's symmetry plane imposes; use an even degree or "
                         "geometry.sector = \"full\"")
    if scene.study.start != "rest" or not scene.load.inner_pressure > 0:
        raise ValueError(f"{source}: study.floquet_seed_degree: the seed is the growing solution about the free "
                         "motion released at rest from the inflated state; use study.start = \"rest\" with "
                         "load.inner_pressure > 0")
    others = [name for name in scene.effects_active if name not in SEED_EFFECTS]
    if others:
        raise ValueError(f"{source}: {', '.join(f'[{n}]' for n in others)}: study.floquet_seed_degree's model is of "
                         "the shell released in vacuum or an inviscid liquid; remove the table or the seed")
    if scene.liquid is not None and scene.liquid.viscosity:
        raise ValueError(f"{source}: liquid.viscosity: study.floquet_seed_degree's model is of an inviscid liquid; "
                         "set 0 or remove the seed")


def release_mode(scene: Scene, log) -> ReleaseMode:
    """The growing Floquet solution of study.floquet_seed_degree about the radial motion released from the scene's
    inflated state (shape_stability.floquet)."""
    start = time.perf_counter()
    degree, p_hat = scene.study.floquet_seed_degree, scene.pressure_ratio
    model = shape_stability.shape_model(degree, scene.outer_ratio, scene.material.poisson_ratio,
                                        liquid=liquid_ratio(scene))
    result = shape_stability.floquet(model, p_hat)
    q, p = np.split(result.mode, 2)
    u0 = static_inflation(p_hat, model.grid)
    rate = np.linalg.solve(model.mass_at(model.grid.outer_ratio + u0[-1]), p)
    q, rate = (q / q[0]).real, (rate / q[0]).real  # a real multiplier's solution is real up to this factor
    multiplier = complex(result.multipliers[np.argmax(np.abs(result.multipliers))])
    log(f"Floquet seed: degree {degree}'s growing solution about the release ({result.resonance}, "
        f"{result.growth_per_period:.4g} a period of {result.period:.5g}; inner radial rate {rate[0]:.4g} per gamma at "
        f"t = 0) at an inner-face RMS of {scene.study.floquet_seed_amplitude:.3g} m "
        f"({time.perf_counter() - start:.1f} s)")
    ndof = model.grid.ndof
    return ReleaseMode(degree, model.grid, q[:ndof], q[ndof:], rate[:ndof], rate[ndof:], multiplier, result.period)


def comparison(mode: ReleaseMode, t: np.ndarray, amplitude: np.ndarray, linear_until: float, log) -> dict:
    """The 3D growth a period A(t + T) / A(t) of the seeded degree (``amplitude``: its inner-face history) at every
    recorded t with t + T <= ``linear_until`` (the flag time, or the run's end), beside the multiplier: the
    geometric median, the range, and whether the median agrees within AGREEMENT."""
    floquet = abs(mode.multiplier)
    readings = t[t + mode.period <= linear_until * (1 + 1e-12)]
    report = {"degree": mode.degree, "period": mode.period, "floquet_growth_per_period": floquet,
              "fitted_growth_per_period": None, "growth_range": None, "readings": int(readings.size),
              "relative_difference": None, "agree": None}
    if readings.size < FEWEST_READINGS or not np.all(amplitude > 0):
        log(f"Floquet seed: {readings.size} steps have t + T before t = {linear_until:.4g} (the end of the linear "
            f"range); {FEWEST_READINGS} are needed to read the growth a period: raise study.end_periods or lower "
            "study.floquet_seed_amplitude")
        return report
    ratios = np.exp(np.interp(readings + mode.period, t, np.log(amplitude))) / amplitude[:readings.size]
    fitted = float(math.exp(np.median(np.log(ratios))))
    difference = fitted / floquet - 1.0
    report.update(fitted_growth_per_period=fitted, growth_range=[float(ratios.min()), float(ratios.max())],
                  relative_difference=difference, agree=bool(abs(difference) <= AGREEMENT))
    log(f"Floquet seed: degree {mode.degree} grows {fitted:.4g} a period in the run (median of A(t + T)/A(t) at "
        f"{readings.size} steps, range {ratios.min():.4g}..{ratios.max():.4g}), Floquet {floquet:.4g}: "
        f"{difference:+.2%}" + ("" if report["agree"] else f", outside {AGREEMENT:.0%}"))
    return report
