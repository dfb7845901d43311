"""The shape-stability study: which degrees grow about the shell's free radial motion, by Floquet multipliers.

The shell is released at rest from its equilibrium at ``load.inner_pressure``
(the collapse study's initial state) and moves radially (the 1D nonlinear
motion); each degree n in ``study.degrees`` is linearised about that motion
(workbench/reduced/shape_stability.py) and its multipliers over one period
say how much it grows a period. No mesh: a degree costs seconds in vacuum,
a minute in water (whose added mass makes the period seven times longer).
With ``[liquid]`` the outer face carries the inviscid liquid's added mass and
Plesset's pressure about the moving shell; a viscous liquid is refused. Each
degree's stress-free frequency is checked against the exact frequency
equation (with the liquid's pressure), which tells whether the radial grid
resolves it.
"""

from __future__ import annotations

import csv
import io
import time

import numpy as np

from workbench.core.outputs import RunOutput
from workbench.core.results import relative_error
from workbench.core.scene import Scene
from workbench.reduced import shape_stability
from workbench.reduced.floquet_scene import DEGREES, degree_range, liquid_ratio
from workbench.references import sphere_modes
from workbench.studies.base import Study


def validate(scene: Scene) -> None:
    """A released inflated shell below the limit pressure, and a range of deforming degrees [first, last]."""
    degree_range(scene)
    if scene.liquid is not None and scene.liquid.viscosity:
        raise ValueError(f"{scene.source}: liquid.viscosity: the shape-stability study models an inviscid liquid; "
                         "set 0 or remove the key")
    if not scene.load.inner_pressure > 0:
        raise ValueError(f"{scene.source}: load.inner_pressure: the shape-stability study releases the shell from its "
                         "inflated state; give an inner pressure > 0 Pa")
    grid = shape_stability.shape_model(2, scene.outer_ratio, scene.material.poisson_ratio).grid
    try:
        shape_stability.static_state(grid, inner_pressure=scene.pressure_ratio)
    except (RuntimeError, np.linalg.LinAlgError) as error:
        raise ValueError(f"{scene.source}: load.inner_pressure: the radial equilibrium does not exist ({error})") from None


def growth_plot(path, degrees: list[int], growth: list[float], pressure_ratio: float) -> str:
    """floquet.png: the growth per period of each degree (log scale), 1 marking neutral stability."""
    from workbench.post.plots import _save, plt

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(degrees, growth, "o-", color="tab:blue")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="neutral (|multiplier| = 1)")
    ax.set_xlabel("degree n")
    ax.set_ylabel("growth per period (largest |Floquet multiplier|)")
    ax.set_title(f"Shape stability about the radial motion released from p/mu = {pressure_ratio:.3g}")
    ax.set_xticks(degrees)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def run(scene: Scene, out: RunOutput) -> dict:
    """Multipliers of each degree; returns the summary part."""
    ratio, nu, p_hat, liquid = scene.outer_ratio, scene.material.poisson_ratio, scene.pressure_ratio, liquid_ratio(scene)
    tau = scene.time_scale
    degrees = degree_range(scene)
    out.log(f"degrees {degrees.start}-{degrees.stop - 1} about the radial motion released from p/mu = {p_hat:.6g}, "
            + (f"in a liquid of rho_L/rho = {liquid:.4g}" if liquid else "in vacuum"))
    start = time.perf_counter()
    rows, results, exact, errors = [], {}, {}, {}
    period = None
    for n in degrees:
        model = shape_stability.shape_model(n, ratio, nu, liquid=liquid)
        values = shape_stability.frequencies_squared(model)
        omega = float(np.sqrt(values[values > 1e-8][0]))
        exact[str(n)] = sphere_modes.spheroidal_frequencies(n, ratio, nu, liquid=liquid)[0]
        errors[str(n)] = relative_error(omega, exact[str(n)])
        result = shape_stability.floquet(model, p_hat)
        period = result.period
        results[str(n)] = {"growth_per_period": result.growth_per_period, "growth_rate": result.growth_rate,
                           "growth_rate_per_s": result.growth_rate / tau, "stable": result.resonance == "stable",
                           "resonance": result.resonance, "stress_free_omega": omega, "steps": result.steps}
        rows.append((n, result.growth_per_period, result.growth_rate, result.resonance, omega))
        out.log(f"  n = {n}: growth {result.growth_per_period:.6g} a period (rate {result.growth_rate:.4g} per gamma, "
                f"{result.resonance}), "
                f"stress-free omega {omega:.6g} (exact {exact[str(n)]:.6g}), {result.steps} steps")
    seconds = time.perf_counter() - start
    unstable = [n for n in degrees if not results[str(n)]["stable"]]
    fastest = max(degrees, key=lambda n: results[str(n)]["growth_per_period"])
    out.log(f"released from p/mu = {p_hat:.6g}: period {period:.6g} ({period * tau * 1e9:.4g} ns); "
            + (f"unstable degrees {unstable}, the fastest n = {fastest} (x{results[str(fastest)]['growth_per_period']:.4g} "
               f"a period)" if unstable else "every degree stable"))
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(["degree", "growth_per_period", "growth_rate", "resonance", "stress_free_omega"])
    writer.writerows([n, f"{g:.12g}", f"{r:.12g}", kind, f"{w:.12g}"] for n, g, r, kind, w in rows)
    out.write_text("floquet.csv", text.getvalue())
    files = ["floquet.csv"]
    if scene.output.plots and out.comm.rank == 0:
        files.append(growth_plot(out.path("floquet.png"), list(degrees), [row[1] for row in rows], p_hat))
    summary_results = {"period": period, "period_s": period * tau, "degrees": results, "unstable_degrees": unstable,
                       "fastest_degree": fastest, "fastest_growth_per_period": results[str(fastest)]["growth_per_period"]}
    return {"converged": True, "dofs": model.size, "results": summary_results,
            "reference": {"stress_free": {"omega": exact}}, "error": {"stress_free": errors},
            "timings_s": {"floquet": seconds}, "timing": {"floquet": {"wall": seconds}}, "files": files}


STUDY = Study(
    name="shape-stability", models=("neo-hookean",), effects=("liquid",), validate=validate, run=run, plots=growth_plot,
    exact_reference="stress_free", meshed=False,
    fields=(DEGREES,))
