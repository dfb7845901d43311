"""The stability-map study: which shapes of the shell grow under ultrasound in a liquid, over frequency and pressure.

The shell (no gas inside, stress-free at rest) sits in an inviscid liquid
whose far-field pressure is P_A sin(2 pi f t). On a grid of driving
frequencies f (``study.frequency_range``) and amplitudes P_A
(``study.amplitude_range``), ``study.points`` of each, the periodic radial
motion is found and each degree n in ``study.degrees`` linearised about it
(workbench/reduced/driven_shapes.py); a degree whose largest Floquet
multiplier exceeds 1 grows by that factor each period. No mesh: a 20 x 20 map
of fifteen degrees takes seconds a degree, and the points are shared among
the MPI ranks. The map marks where no periodic motion exists (near the
breathing resonance of an undamped shell the motion grows without bound, or
strains pass 50 %). Each degree's stress-free frequency in the liquid is
checked against the exact frequency equation, and the principal parametric
resonance f = 2 f_n is drawn on the map for the reader to find its tongue.
"""

from __future__ import annotations

import csv
import io
import math
import time

import numpy as np

from workbench.core.outputs import RunOutput
from workbench.core.results import relative_error
from workbench.core.scene import Scene
from workbench.core.schema import field, ge, gt, le
from workbench.reduced import driven_shapes, shape_stability
from workbench.reduced.floquet_scene import DEGREES, degree_range, liquid_ratio, require_driven_shell
from workbench.references import sphere_modes
from workbench.studies.base import Study


def _axes(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The map's frequencies (Hz) and amplitudes (Pa)."""
    f_count, p_count = (int(value) for value in scene.study.points)
    return np.linspace(*scene.study.frequency_range, f_count), np.linspace(*scene.study.amplitude_range, p_count)


def validate(scene: Scene) -> None:
    """An inviscid liquid around a shell at rest, increasing ranges and whole point counts."""
    degree_range(scene)
    require_driven_shell(scene, "the stability map")
    source = scene.source
    for key, unit in (("frequency_range", "Hz"), ("amplitude_range", "Pa")):
        values = list(getattr(scene.study, key))
        if len(values) != 2 or not values[0] < values[1]:
            raise ValueError(f"{source}: study.{key}: expected [lowest, highest] in {unit}, lowest < highest, "
                             f"got {values}")
    if scene.study.frequency_range[0] <= 0:
        raise ValueError(f"{source}: study.frequency_range: frequencies must be > 0 Hz, got "
                         f"{list(scene.study.frequency_range)}")
    points = list(scene.study.points)
    if len(points) != 2 or any(value != int(value) or not 2 <= value <= 200 for value in points):
        raise ValueError(f"{source}: study.points: expected [frequencies, amplitudes], whole numbers from 2 to 200, "
                         f"got {points}")


def map_plot(path, frequencies: np.ndarray, amplitudes: np.ndarray, degrees: list[int], growth: np.ndarray,
             periodic: np.ndarray, resonances: dict[int, float], breathing: float) -> list[str]:
    """stability_map.png: at each (f, P_A) the fastest-growing degree (colour; white: every degree stable, grey: no
    periodic motion) and f = 2 f_n marked for each degree; stability_map_degrees.png: each degree's own unstable
    region, coloured by its growth per period.

    ``growth`` is (degrees, amplitudes, frequencies); frequencies in MHz and amplitudes in kPa."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from workbench.post.plots import _save, plt

    finite = growth[np.isfinite(growth)]
    growth = np.where(np.isinf(growth), max(finite.max(initial=1.0), 10.0), growth)  # diverging: drawn as the fastest
    unstable = growth > 1.0 + shape_stability.STABLE_EXCESS
    fastest = np.where(unstable.any(axis=0), np.array(degrees)[np.argmax(np.where(unstable, growth, 0.0), axis=0)],
                       np.nan)
    fastest[~periodic] = np.nan
    colours = plt.get_cmap("turbo", len(degrees))
    cmap = ListedColormap([colours(i) for i in range(len(degrees))])
    norm = BoundaryNorm(np.arange(degrees[0] - 0.5, degrees[-1] + 1.0), cmap.N)
    fig, ax = plt.subplots(figsize=(8.5, 5.5))
    ax.set_facecolor("white")
    ax.pcolormesh(frequencies, amplitudes, np.where(periodic, np.nan, 1.0), cmap=ListedColormap(["0.75"]),
                  shading="nearest")
    mesh = ax.pcolormesh(frequencies, amplitudes, fastest, cmap=cmap, norm=norm, shading="nearest")
    for index, n in enumerate(degrees):
        if frequencies[0] <= resonances[n] <= frequencies[-1]:
            ax.axvline(resonances[n], ymax=0.04, color=colours(index), lw=2)
    ax.axvline(breathing, color="k", ls=":", lw=1, label=f"breathing resonance {breathing:.3g} MHz")
    ax.set_xlabel("driving frequency f (MHz)")
    ax.set_ylabel("acoustic pressure amplitude P_A (kPa)")
    ax.set_title("Shape stability under ultrasound: the fastest-growing degree (white: stable, grey: no periodic "
                 "motion)\nticks at the foot: f = 2 f_n, each degree's principal parametric resonance", fontsize=9)
    fig.colorbar(mesh, ax=ax, ticks=degrees, label="fastest-growing degree n")
    ax.legend(loc="upper right", fontsize=8)
    main = _save(fig, path)
    columns = min(5, len(degrees))
    rows = math.ceil(len(degrees) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(2.6 * columns, 2.2 * rows + 0.6), sharex=True, sharey=True,
                             squeeze=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        level = np.where(unstable & periodic, np.log10(growth), np.nan)
    top = max(float(np.nanmax(level)), 1e-3) if np.isfinite(level).any() else 1.0
    for index, n in enumerate(degrees):
        panel = axes.flat[index]
        panel.pcolormesh(frequencies, amplitudes, np.where(periodic, np.nan, 1.0), cmap=ListedColormap(["0.75"]),
                         shading="nearest")
        shaded = panel.pcolormesh(frequencies, amplitudes, level[index], cmap="magma_r", vmin=0.0, vmax=top,
                                  shading="nearest")
        if frequencies[0] <= resonances[n] <= frequencies[-1]:
            panel.axvline(resonances[n], color="tab:blue", ls="--", lw=0.8)
        panel.set_title(f"n = {n}", fontsize=9)
    for panel in axes.flat[len(degrees):]:
        panel.set_visible(False)
    for panel in axes[-1]:
        panel.set_xlabel("f (MHz)")
    for panel in axes[:, 0]:
        panel.set_ylabel("P_A (kPa)")
    fig.colorbar(shaded, ax=axes, label="log10 growth per period (blank: stable, grey: no periodic motion)")
    fig.suptitle("Each degree's unstable region (dashed: f = 2 f_n)", fontsize=10)
    degrees_path = path.with_name("stability_map_degrees.png")
    return [main, _save(fig, degrees_path)]


def _share(count: int, comm) -> np.ndarray:
    """The indices of the points this rank computes: a stride, so every rank gets low and high frequencies alike."""
    return np.arange(comm.rank, count, comm.size)


def run(scene: Scene, out: RunOutput) -> dict:
    """The map: the growth per period of each degree at each point; returns the summary part."""
    ratio, nu, liquid, tau, mu = (scene.outer_ratio, scene.material.poisson_ratio, liquid_ratio(scene),
                                  scene.time_scale, scene.material.shear_modulus)
    frequencies, amplitudes = _axes(scene)
    degrees = list(degree_range(scene))
    steps = int(scene.study.steps_per_cycle)
    F, P = np.meshgrid(frequencies, amplitudes)
    mine = _share(F.size, out.comm)
    out.log(f"stability map: {frequencies.size} frequencies {frequencies[0] / 1e6:.4g}-{frequencies[-1] / 1e6:.4g} "
            f"MHz x {amplitudes.size} amplitudes {amplitudes[0] / 1e3:.4g}-{amplitudes[-1] / 1e3:.4g} kPa, degrees "
            f"{degrees[0]}-{degrees[-1]}, in a liquid of rho_L/rho = {liquid:.4g}, {steps} steps a cycle")
    start = time.perf_counter()
    grid = shape_stability.shape_model(degrees[0], ratio, nu, liquid=liquid).grid
    base = driven_shapes.driven_base(grid, liquid, P.ravel()[mine] / mu, 2.0 * math.pi * F.ravel()[mine] * tau,
                                     steps=steps)
    base_seconds = time.perf_counter() - start
    periodic = _gather(out.comm, mine, base.periodic.astype(float), F.size) > 0.5
    strain = _gather(out.comm, mine, base.amplitude, F.size)
    out.log(f"  periodic radial motion at {int(periodic.sum())} of {F.size} points ({base_seconds:.1f} s)")
    growth, exact, errors, results = [], {}, {}, {}
    for n in degrees:
        model = shape_stability.shape_model(n, ratio, nu, liquid=liquid)
        multipliers = driven_shapes.monodromy_multipliers(model, base)
        local = np.nanmax(np.abs(multipliers), axis=1, initial=0.0)
        local[~np.isfinite(multipliers).any(axis=1)] = np.inf  # a mode held quasi-static lost its stiffness: diverges
        local[~base.periodic] = np.nan
        g = _gather(out.comm, mine, local, F.size)
        growth.append(g.reshape(P.shape))
        values = shape_stability.frequencies_squared(model)
        omega = float(np.sqrt(values[values > 1e-8][0]))
        exact[str(n)] = sphere_modes.spheroidal_frequencies(n, ratio, nu, liquid=liquid)[0]
        errors[str(n)] = relative_error(omega, exact[str(n)])
        unstable = periodic & (g > 1.0 + shape_stability.STABLE_EXCESS)
        lowest = float(P.ravel()[unstable].min()) if unstable.any() else None
        results[str(n)] = {
            "unstable_points": int(unstable.sum()), "diverging_points": int(np.isinf(g).sum()),
            "largest_growth_per_period": float(np.nanmax(np.where(np.isinf(g), np.nan, g))),
            "lowest_unstable_amplitude_Pa": lowest,
            "at_frequency_Hz": float(F.ravel()[unstable][np.argmin(P.ravel()[unstable])]) if unstable.any() else None,
            "resonance_Hz": 2.0 * exact[str(n)] / (2.0 * math.pi * tau)}
        out.log(f"  n = {n}: unstable at {int(unstable.sum())} points"
                + (f", from {lowest / 1e3:.4g} kPa (at {results[str(n)]['at_frequency_Hz'] / 1e6:.4g} MHz)" if lowest
                   else "") + f"; stress-free f_n {exact[str(n)] / (2 * math.pi * tau) / 1e6:.4g} MHz "
                f"(model within {errors[str(n)]:.1e})")
    seconds = time.perf_counter() - start
    growth = np.array(growth)
    _write_map(out, F, P, periodic, strain, degrees, growth)
    files = ["stability_map.csv"]
    breathing = sphere_modes.spheroidal_frequencies(0, ratio, nu, liquid=liquid)[0] / (2 * math.pi * tau)
    if scene.output.plots and out.comm.rank == 0:
        files.extend(map_plot(out.path("stability_map.png"), frequencies / 1e6, amplitudes / 1e3, degrees, growth,
                              periodic.reshape(P.shape), {n: results[str(n)]["resonance_Hz"] / 1e6 for n in degrees}, breathing / 1e6))
    out.log(f"map of {F.size} points, {len(degrees)} degrees in {seconds:.1f} s on {out.comm.size} rank(s)")
    summary = {"points": int(F.size), "periodic_points": int(periodic.sum()), "breathing_resonance_Hz": breathing,
               "degrees": results}
    return {"converged": True, "dofs": grid.ndof, "results": summary,
            "reference": {"stress_free": {"omega": exact}}, "error": {"stress_free": errors},
            "timings_s": {"base": base_seconds, "map": seconds},
            "timing": {"base": {"wall": base_seconds}, "map": {"wall": seconds}}, "files": files}


def _gather(comm, mine: np.ndarray, values: np.ndarray, count: int) -> np.ndarray:
    """The full array of ``count`` values from every rank's share."""
    full = np.zeros(count)
    for indices, part in comm.allgather((mine, values)):
        full[indices] = part
    return full


def _write_map(out: RunOutput, F: np.ndarray, P: np.ndarray, periodic: np.ndarray, strain: np.ndarray,
               degrees: list[int], growth: np.ndarray) -> None:
    """stability_map.csv: a row a point, the growth per period of each degree (empty where no periodic motion)."""
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(["frequency_Hz", "amplitude_Pa", "periodic", "inner_displacement_amplitude"]
                    + [f"growth_n{n}" for n in degrees])
    flat = growth.reshape(len(degrees), -1)
    for k in range(F.size):
        writer.writerow([f"{F.ravel()[k]:.9g}", f"{P.ravel()[k]:.9g}", int(periodic[k]),
                         f"{strain[k]:.6g}" if periodic[k] else ""]
                        + [f"{flat[i, k]:.12g}" if periodic[k] else "" for i in range(len(degrees))])
    out.write_text("stability_map.csv", text.getvalue())


STUDY = Study(
    name="stability-map", models=("neo-hookean",), effects=("liquid",), validate=validate, run=run, plots=map_plot,
    exact_reference="stress_free", meshed=False,
    fields=(
        DEGREES,
        field("study.frequency_range", list, "Hz", (2e6, 30e6), gt(0),
              doc="stability-map: [lowest, highest] driving frequency f of the map"),
        field("study.amplitude_range", list, "Pa", (5e3, 100e3), ge(0),
              doc="stability-map: [lowest, highest] acoustic pressure amplitude P_A of the map"),
        field("study.points", list, "1", (20, 20), ge(2), le(200),
              doc="stability-map: [frequencies, amplitudes], the number of each on the map's grid"),
        field("study.steps_per_cycle", int, "1", driven_shapes.STEPS_PER_PERIOD, ge(32), le(8192),
              doc="stability-map: time steps a driving cycle (each three implicit-midpoint substeps, fourth order)"),
    ))
