"""Trends of the liquid-crystal shell's linear theory (thesis Figs 4.3-4.7).

From the scene's parameter set (the Fig 4.2 set in ``runs/lc_trends.toml``)
one parameter is varied at a time over its ``study.*_range``: relaxation
time 1/gamma_d (4.51)-(4.52) against alpha (Fig 4.3), rho_S (Fig 4.4) and
the thickness at fixed R_o2 (Fig 4.5, with the thin-shell limit (4.56)),
natural frequency f_0 (4.53) against gamma = gamma_1 = gamma_2 (Fig 4.6) and
rho_S (Fig 4.7). Each figure gets a CSV and a PNG with the thesis's equation
and the corrected one side by side. Closed forms only: no ODE, no mesh.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Callable

import numpy as np

from workbench.core.outputs import RunOutput
from workbench.core.results import relative_error
from workbench.core.scene import Scene
from workbench.core.schema import field, ge, gt, le
from workbench.reduced import lc_plots, lc_shell
from workbench.reduced.lc_scene import require_environment, shell_model
from workbench.studies.base import Study


@dataclasses.dataclass(frozen=True)
class Trend:
    """One figure: the varied parameter, how it changes the model, and the quantity plotted."""

    name: str
    figure: str
    range_key: str
    column: str
    label: str
    scale: float
    vary: Callable[[lc_shell.LCShell, float], lc_shell.LCShell]
    quantity: str
    quantity_label: str
    quantity_scale: float

    def values(self, p: lc_shell.LCShell, x: np.ndarray) -> np.ndarray:
        """The quantity (SI) at each x."""
        function = {"relaxation_time_s": lc_shell.relaxation_time, "natural_frequency_hz": lc_shell.natural_frequency}
        return np.array([function[self.quantity](self.vary(p, value)) for value in x])


def _thickness(p: lc_shell.LCShell, h: float) -> lc_shell.LCShell:
    return dataclasses.replace(p, inner_radius=p.outer_radius - h)


TRENDS = (
    Trend("relaxation_vs_viscosity", "4.3", "study.viscosity_range", "alpha_pa_s", "alpha = 4/3 (alpha_1 + alpha_5 + alpha_6) (Pa s)",
          1.0, lambda p, v: dataclasses.replace(p, leslie_viscosity=v), "relaxation_time_s", "t_relax (ns)", 1e9),
    Trend("relaxation_vs_shell_density", "4.4", "study.density_range", "shell_density_kg_m3", "rho_S (kg/m^3)",
          1.0, lambda p, v: dataclasses.replace(p, shell_density=v), "relaxation_time_s", "t_relax (ns)", 1e9),
    Trend("relaxation_vs_thickness", "4.5", "study.thickness_range", "thickness_m", "R_o2 - R_o1 (nm)",
          1e9, _thickness, "relaxation_time_s", "t_relax (ns)", 1e9),
    Trend("frequency_vs_surface_tension", "4.6", "study.tension_range", "surface_tension_n_m", "gamma_1 = gamma_2 (N/m)",
          1.0, lambda p, v: dataclasses.replace(p, inner_tension=v, outer_tension=v), "natural_frequency_hz", "f_0 (MHz)", 1e-6),
    Trend("frequency_vs_shell_density", "4.7", "study.density_range", "shell_density_kg_m3", "rho_S (kg/m^3)",
          1.0, lambda p, v: dataclasses.replace(p, shell_density=v), "natural_frequency_hz", "f_0 (MHz)", 1e-6),
)


def _grid(scene: Scene, key: str) -> np.ndarray:
    first, last = getattr(scene.study, key.partition(".")[2])
    return np.linspace(first, last, scene.study.trend_points)


def _models(scene: Scene) -> dict[str, lc_shell.LCShell]:
    return {equation: shell_model(scene, equation) for equation in lc_shell.EQUATIONS}


def validate(scene: Scene) -> None:
    """Environment present; each range [first, last] increasing, thicknesses below R_o2, f_0 defined everywhere."""
    require_environment(scene)
    for key in sorted({trend.range_key for trend in TRENDS}):
        values = getattr(scene.study, key.partition(".")[2])
        if len(values) != 2 or not values[0] < values[1]:
            raise ValueError(f"{scene.source}: {key}: expected [first, last] with first < last, got {list(values)}")
    if scene.study.thickness_range[1] >= scene.geometry.outer_radius:
        raise ValueError(f"{scene.source}: study.thickness_range: the thickest shell must be thinner than "
                         f"geometry.outer_radius ({scene.geometry.outer_radius:g} m)")
    for trend in TRENDS:
        for equation, p in _models(scene).items():
            if trend.quantity == "natural_frequency_hz" and not np.all(np.isfinite(trend.values(p, _grid(scene, trend.range_key)))):
                raise ValueError(f"{scene.source}: {trend.range_key}: the {equation} equation has no restoring pressure "
                                 f"(f_0 undefined) somewhere in the range of Fig {trend.figure}")


def _direction(y: np.ndarray) -> str:
    steps = np.diff(y)
    return "increasing" if np.all(steps > 0) else "decreasing" if np.all(steps < 0) else "non-monotonic"


def run(scene: Scene, out: RunOutput) -> dict:
    """Write one CSV and one PNG per figure; returns the summary part."""
    models = _models(scene)
    base = models["thesis"]
    files: list[str] = []
    results: dict = {"base": {"natural_frequency_hz": lc_shell.natural_frequency(base),
                              "relaxation_time_s": lc_shell.relaxation_time(base),
                              "damping_coefficient": lc_shell.damping_coefficient(base)}}
    for trend in TRENDS:
        x = _grid(scene, trend.range_key)
        curves = {equation: trend.values(p, x) for equation, p in models.items()}
        quantity, unit = trend.quantity.rsplit("_", 1)
        columns = {trend.column: x, **{f"{quantity}_{eq}_{unit}": y for eq, y in curves.items()}}
        plotted = {f"{eq} equation": y * trend.quantity_scale for eq, y in curves.items()}
        if trend.name == "relaxation_vs_thickness":
            thin = np.array([base.liquid_density * (base.outer_radius - h) ** 2 / (2 * base.liquid_viscosity) for h in x])
            columns["relaxation_time_thin_limit_s"] = thin
            plotted["thin-shell limit (4.56), rho_L R_o1^2 / (2 mu_L)"] = thin * trend.quantity_scale
        text = io.StringIO()
        writer = csv.writer(text)
        writer.writerow(columns)
        writer.writerows([f"{v:.12g}" for v in row] for row in zip(*columns.values()))
        stem = f"fig{trend.figure.replace('.', '_')}_{trend.name}"
        out.write_text(f"{stem}.csv", text.getvalue())
        files.append(f"{stem}.csv")
        base_x = {"study.viscosity_range": base.leslie_viscosity, "study.density_range": base.shell_density,
                  "study.thickness_range": base.outer_radius - base.inner_radius,
                  "study.tension_range": base.inner_tension}[trend.range_key]
        if scene.output.plots and out.comm.rank == 0:
            files.append(lc_plots.trend_plot(out.path(f"{stem}.png"), x * trend.scale, plotted, trend.label,
                                             trend.quantity_label, f"Fig {trend.figure}: {trend.quantity_label} against {trend.label}",
                                             base_x * trend.scale))
        results[trend.name] = {
            "figure": trend.figure, "parameter": trend.column, "first": float(x[0]), "last": float(x[-1]),
            **{f"{eq}_{end}": float(y[index]) for eq, y in curves.items() for end, index in (("first", 0), ("last", -1))},
            **{f"{eq}_direction": _direction(y) for eq, y in curves.items()},
            **{f"{eq}_relative_change": float(y[-1] / y[0] - 1.0) for eq, y in curves.items()},
        }
        out.log(f"Fig {trend.figure} {trend.name}: " + "; ".join(
            f"{eq} {y[0] * trend.quantity_scale:.5g} -> {y[-1] * trend.quantity_scale:.5g} ({_direction(y)})"
            for eq, y in curves.items()))
    thin_h = scene.study.thickness_range[0]
    thin_model = _thickness(base, thin_h)
    limit = base.liquid_density * thin_model.inner_radius ** 2 / (2 * base.liquid_viscosity)
    reference = {"thin_shell_limit": {"relaxation_time_s": limit, "thickness_m": thin_h}}
    error = {"thin_shell_limit": {"relaxation_time_s": relative_error(lc_shell.relaxation_time(thin_model), limit)}}
    return {"converged": True, "dofs": 0, "results": results, "reference": reference, "error": error,
            "timings_s": {}, "files": files}


STUDY = Study(
    name="lc-trends", models=("liquid-crystal",), effects=("ambient", "gas", "liquid", "surface_tension"),
    validate=validate, run=run, plots=lc_plots.trend_plot,
    fields=(
        field("study.trend_points", int, "1", 41, ge(3), le(10000), doc="lc-trends: points along each parameter range"),
        field("study.viscosity_range", list, "Pa s", (0.0, 0.2), ge(0),
              doc="lc-trends: [first, last] Leslie combination α of Fig 4.3"),
        field("study.density_range", list, "kg/m^3", (900.0, 1300.0), gt(0),
              doc="lc-trends: [first, last] shell density ρ_S of Figs 4.4 and 4.7"),
        field("study.thickness_range", list, "m", (1e-9, 50e-9), gt(0),
              doc="lc-trends: [first, last] shell thickness R_o2 − R_o1 of Fig 4.5 (R_o2 fixed)"),
        field("study.tension_range", list, "N/m", (0.0, 0.1), ge(0),
              doc="lc-trends: [first, last] surface tension γ = γ_1 = γ_2 of Fig 4.6"),
    ))
