"""A driven 3D run's start on the periodic motion of its drive, and each degree's Floquet growth about that motion.

Under ultrasound in an inviscid liquid a shell released from rest carries its
free breathing beside the periodic motion for ever (nothing damps it), and
its shapes are driven by both: combination resonances that the Floquet model
of the periodic motion (driven_shapes, the stability map) does not have. With
``study.start = "periodic"`` the collapse study starts the 3D shell on the
periodic motion instead: the 1D radial grid's state at t = 0, found by
shooting as for the map, laid on the mesh as the radial field u_r(|X|) X/|X|
with its velocity and acceleration. The same model gives each degree's
Floquet multipliers about that motion; the summary sets them beside the 3D
run's degree amplitudes, seeded by ``study.shape_noise`` far above the mesh's
own forcing (1e-9..1e-6 R_I): a degree grows in the run when its largest
amplitude in the last drive period is GROWTH_FACTOR times that in the first,
and its growth a period is the slope of the logarithm of each period's
largest amplitude over the run's second half.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from workbench.core.failures import StudyFailure
from workbench.core.scene import Scene
from workbench.reduced import driven_shapes, shape_stability
from workbench.reduced.floquet_scene import liquid_ratio, require_driven_shell
from workbench.references.radial_grid import RadialGrid

#: A degree grows in the 3D run when its largest amplitude in the last drive period exceeds that in the first this
#: many times. A stable degree's seeded motion beats (its Floquet solutions have unequal axes, and the mesh forces it
#: too) by less away from a tongue's edge (by 1.3 at 23 MHz, 40 kPa, half a MHz from degree 4's).
GROWTH_FACTOR = 3.0
#: A degree Floquet calls unstable is decided by a run only if its multiplier grows by this over the run's periods:
#: the seed's share in the growing Floquet solution is below one (about half in the runs of the docs).
DECIDABLE = 9.0
#: The fewest whole drive periods in the fit of the growth a period (the run's second half).
FIT_CYCLES = 4
#: The effects the periodic start's 1D model has: the liquid (inviscid) and its far field.
START_EFFECTS = ("liquid", "ultrasound")


@dataclass(frozen=True)
class PeriodicStart:
    """The periodic radial motion's state at t = 0 on the 1D grid (nondimensional), and Floquet's growth a period."""

    grid: RadialGrid
    u: np.ndarray  # (ndof,) displacement at the grid's nodes
    v: np.ndarray  # velocity
    a: np.ndarray  # acceleration
    period: float  # T = 2 pi / omega of the drive
    growth: dict[int, float]  # degree n -> the largest |Floquet multiplier|


def check(scene: Scene) -> None:
    """A periodic start needs the drive and the 1D model's effects only; ValueError naming the key otherwise."""
    what = 'study.start = "periodic"'
    if scene.ultrasound is None:
        raise ValueError(f"{scene.source}: study.start: \"periodic\" starts the shell on the periodic motion of its "
                         "drive; add an [ultrasound] table, or use study.start = \"rest\"")
    require_driven_shell(scene, what)
    others = [name for name in scene.effects_active if name not in START_EFFECTS]
    if others:
        raise ValueError(f"{scene.source}: {', '.join(f'[{n}]' for n in others)}: {what} finds the periodic motion "
                         "of the shell in an inviscid liquid under ultrasound alone; remove the table or start at rest")


def periodic_start(scene: Scene, degrees: range, log) -> PeriodicStart:
    """The periodic motion under the scene's ultrasound and each of ``degrees``' Floquet growth about it; StudyFailure
    if the drive has no periodic motion (near the breathing resonance of an undamped shell, or strains past 50 %)."""
    start_time = time.perf_counter()
    ratio, nu, liquid = scene.outer_ratio, scene.material.poisson_ratio, liquid_ratio(scene)
    mu, tau = scene.material.shear_modulus, scene.time_scale
    amplitude = np.array([scene.ultrasound.amplitude / mu])
    omega = np.array([2.0 * math.pi * scene.ultrasound.frequency * tau])
    grid = shape_stability.shape_model(degrees[0], ratio, nu, liquid=liquid).grid
    base = driven_shapes.driven_base(grid, liquid, amplitude, omega)
    if not base.periodic[0]:
        raise StudyFailure(f"study.start = \"periodic\": the drive ({scene.ultrasound.amplitude:.4g} Pa at "
                           f"{scene.ultrasound.frequency:.4g} Hz) has no periodic radial motion the shooting finds "
                           "(near the breathing resonance the undamped shell's response grows without bound, or its "
                           "strains pass 50 %); the stability map marks such points; start at rest")
    u, v = np.split(base.start[0], 2)
    growth = {}
    for n in degrees:
        multipliers = driven_shapes.monodromy_multipliers(shape_stability.shape_model(n, ratio, nu, liquid=liquid),
                                                          base)[0]
        growth[n] = float(np.nanmax(np.abs(multipliers))) if np.isfinite(multipliers).any() else math.inf
    unstable = {n: g for n, g in growth.items() if g > 1.0 + shape_stability.STABLE_EXCESS}
    log(f"starting on the periodic motion of the drive (the 1D radial grid's, by shooting: inner displacement "
        f"{u[0]:+.4g} R_I at t = 0, amplitude {base.amplitude[0]:.4g} R_I); Floquet about it, degrees "
        f"{degrees[0]}..{degrees[-1]}: " + (", ".join(f"n = {n} grows {g:.4g} a period" for n, g in unstable.items())
                                           if unstable else "all stable")
        + f" ({time.perf_counter() - start_time:.1f} s)")
    acceleration = shape_stability.RadialBase(grid, liquid, (amplitude[0], omega[0])).acceleration(u, v, 0.0)
    return PeriodicStart(grid, u, v, acceleration, float(base.period[0]), growth)


def envelope(t: np.ndarray, amplitude: np.ndarray, period: float) -> np.ndarray:
    """The largest value of ``amplitude``(t) in each whole period from t = 0."""
    cycle = np.floor(t / period * (1 + 1e-12)).astype(int)
    return np.array([amplitude[cycle == k].max() for k in range(int(cycle.max()))])


def fitted_growth(peaks: np.ndarray) -> float | None:
    """Growth a period of an envelope ``peaks``: exp of the slope of log(peaks) over its second half; None with
    fewer than 2 FIT_CYCLES periods or a zero amplitude."""
    last = peaks[peaks.size // 2:]
    if peaks.size < 2 * FIT_CYCLES or not np.all(last > 0):
        return None
    return float(math.exp(np.polyfit(np.arange(last.size), np.log(last), 1)[0]))


def comparison(start: PeriodicStart, t: np.ndarray, degrees: dict[int, np.ndarray], log) -> dict:
    """Each degree's Floquet growth a drive period beside the 3D run's (``degrees``: amplitude histories by degree,
    of the degrees the run's sector admits): whether each side says it grows, and whether the two verdicts agree
    for every degree the run is long enough to decide; logs the degrees either side calls growing."""
    rows = {}
    for n, floquet in start.growth.items():
        unstable = floquet > 1.0 + shape_stability.STABLE_EXCESS
        row = rows[str(n)] = {"floquet_growth_per_period": floquet, "floquet_unstable": bool(unstable),
                              "fitted_growth_per_period": None, "growth_in_run": None, "grows_in_run": None,
                              "decided": False}
        if n not in degrees:  # the run's sector does not admit the degree (an octant's odd ones)
            if unstable:
                log(f"degree {n}: Floquet {floquet:.4g} a drive period; the run's sector does not admit the degree")
            continue
        peaks = envelope(t, degrees[n], start.period)
        if peaks.size < 2 * FIT_CYCLES:
            continue
        factor = float(peaks[-1] / peaks[0])
        row.update(fitted_growth_per_period=fitted_growth(peaks), growth_in_run=factor,
                   grows_in_run=factor > GROWTH_FACTOR,
                   decided=bool(not unstable or floquet ** (peaks.size - 1) >= DECIDABLE))
        if unstable or row["grows_in_run"]:
            log(f"degree {n}: Floquet {floquet:.4g} a drive period ({floquet ** (peaks.size - 1):.3g} over the run's "
                f"{peaks.size - 1} periods), the run {row['fitted_growth_per_period']:.4g} a period over its second "
                f"half ({factor:.3g} over the run)" + ("" if row["decided"] else "; too slow for the run to decide"))
    decided = [row for row in rows.values() if row["decided"]]
    report = {"period": start.period, "degrees": rows,
              "agree": bool(decided) and all(row["floquet_unstable"] == row["grows_in_run"] for row in decided),
              "unstable_degrees": [int(n) for n, row in rows.items() if row["floquet_unstable"]],
              "growing_degrees": [int(n) for n, row in rows.items() if row["grows_in_run"]]}
    log(f"Floquet against the run: {'every degree decided on the same side' if report['agree'] else 'the verdicts differ'}"
        f" (unstable by Floquet: {report['unstable_degrees'] or 'none'}; growing in the run: "
        f"{report['growing_degrees'] or 'none'})")
    return report
