"""A released shell seeded with the growing Floquet solution of one degree, and its 3D growth beside Floquet's.

From the mesh's own forcing (or ``study.shape_noise``) a degree's amplitude is
a mix of its Floquet solutions: the growing one, the decaying one and the
neutral ones of its thickness modes. At the headline load a degree grows by
about 200 a period, so the linear range (from the mesh's 1e-7 R_I to the
flag's 1 % of the breathing amplitude) holds 1.3 periods, and in the first
the mix is far from the growing solution alone: the growth a period, read at
equal phases, ranges from 50 to 830 for the full shell's degree 15 (Floquet:
205). With ``study.floquet_seed_degree`` the collapse study starts the shell on
the growing solution itself, displacement and velocity through the thickness
from the shape-stability model (reduced/shape_stability.py) on the zonal
harmonic of that degree, at the inner-face RMS ``study.floquet_seed_amplitude``.
Its amplitude then follows the Floquet solution, A(t) / A(0) = |U(t) / U(0)|,
which grows by the multiplier over every period. ``comparison`` reads that
growth over the linear range (the one reading in water, where the shell
buckles before a period ends) and, where the range is longer than a period,
A(t + T) / A(t) at every step.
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

#: The 3D growth agrees with Floquet's within this relative difference (of the rates over the linear range; of the
#: growth a period and the multiplier).
AGREEMENT = 0.1
#: The fewest steps of the run at which the growth a period is read.
FEWEST_READINGS = 5
#: The growth of the Floquet solution by the end of the linear range from which its rate is read.
RANGE_GROWTH = 10.0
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
    trajectory: np.ndarray  # (2, steps + 1): times over one period and the solution's |U| at the inner face there

    def growth_until(self, t: float) -> float:
        """The Floquet solution's growth |U(t)| / |U(0)| at the inner face (multiplier^k times its value in the
        period, past the first)."""
        periods, phase = divmod(t, self.period)
        return abs(self.multiplier) ** periods * float(np.interp(phase, *self.trajectory))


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
    times = np.linspace(0.0, result.period, result.steps + 1)
    trajectory = np.vstack([times, np.abs(result.mode_inner / result.mode_inner[0])])
    return ReleaseMode(degree, model.grid, q[:ndof], q[ndof:], rate[:ndof], rate[ndof:], multiplier, result.period,
                       trajectory)


def comparison(mode: ReleaseMode, t: np.ndarray, amplitude: np.ndarray, linear_until: float, log) -> dict:
    """The seeded degree's 3D growth (``amplitude``: its inner-face history at times ``t``) beside Floquet's, read in
    the linear range, t <= ``linear_until`` (the flag time, or the run's end), two ways:

    - over the range: A(t_L) / A(0) at its last step t_L and the rate log(A(t_L) / A(0)) / t_L, beside the Floquet
      solution's growth by t_L (a period of it is the multiplier). A run whose range is shorter than a period (in
      water the shell buckles in its first compression) has this reading alone; it is read once Floquet's growth
      by t_L is RANGE_GROWTH;
    - a period: A(t + T) / A(t) at every step with t + T in the range, their geometric median and range beside the
      multiplier.

    ``agree``: each reading the run has is within AGREEMENT (the rates' relative difference; the median's)."""
    floquet = abs(mode.multiplier)
    report = {"degree": mode.degree, "period": mode.period, "floquet_growth_per_period": floquet,
              "linear_until": None, "growth_in_range": None, "floquet_growth_in_range": None,
              "growth_rate": None, "floquet_growth_rate": None, "rate_difference": None,
              "fitted_growth_per_period": None, "growth_range": None, "readings": 0, "relative_difference": None,
              "agree": None}
    inside = np.nonzero(t <= linear_until * (1 + 1e-12))[0]
    last = int(inside[-1])
    expected = mode.growth_until(t[last])
    if not (expected >= RANGE_GROWTH and np.all(amplitude[:last + 1] > 0)):
        log(f"Floquet seed: the Floquet solution grows by {expected:.3g} by t = {t[last]:.4g}, the end of the linear "
            f"range; {RANGE_GROWTH:g} is needed to read a rate: raise study.end_periods or lower "
            "study.floquet_seed_amplitude")
        return report
    growth = float(amplitude[last] / amplitude[0])
    rate, floquet_rate = math.log(growth) / t[last], math.log(expected) / t[last]
    report.update(linear_until=float(t[last]), growth_in_range=growth, floquet_growth_in_range=expected,
                  growth_rate=rate, floquet_growth_rate=floquet_rate, rate_difference=rate / floquet_rate - 1.0)
    log(f"Floquet seed: degree {mode.degree} grows by {growth:.4g} to t = {t[last]:.4g} in the run, the Floquet "
        f"solution by {expected:.4g}: a rate of {rate:.4g} per gamma against {floquet_rate:.4g} "
        f"({report['rate_difference']:+.2%})")
    readings = t[:last + 1][t[:last + 1] + mode.period <= t[last] * (1 + 1e-12)]
    differences = [report["rate_difference"]]
    if readings.size >= FEWEST_READINGS:
        ratios = np.exp(np.interp(readings + mode.period, t, np.log(amplitude))) / amplitude[:readings.size]
        fitted = float(math.exp(np.median(np.log(ratios))))
        report.update(fitted_growth_per_period=fitted, growth_range=[float(ratios.min()), float(ratios.max())],
                      readings=int(readings.size), relative_difference=fitted / floquet - 1.0)
        differences.append(report["relative_difference"])
        log(f"Floquet seed: degree {mode.degree} grows {fitted:.4g} a period in the run (median of A(t + T)/A(t) at "
            f"{readings.size} steps, range {ratios.min():.4g}..{ratios.max():.4g}), Floquet {floquet:.4g}: "
            f"{report['relative_difference']:+.2%}")
    report["agree"] = bool(all(abs(d) <= AGREEMENT for d in differences))
    if not report["agree"]:
        log(f"Floquet seed: the run's growth of degree {mode.degree} differs from Floquet's by more than {AGREEMENT:.0%}")
    return report
