"""Plots in the spirit of the thesis's figures, with the references overlaid; titles from the model (nondimensional)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from workbench.core.model import Model  # noqa: E402
from workbench.core.outputs import write_atomic  # noqa: E402
from workbench.references import radial  # noqa: E402


def gather_profile(functions: list, comm) -> dict | None:
    """Nodal R, r, J and stresses of the output fields (FieldWriter.functions), gathered on rank 0."""
    displacement, J, tau_rr, tau_hoop = functions
    space = J.function_space
    owned = space.dofmap.index_map.size_local
    X = space.tabulate_dof_coordinates()[:owned]
    u = displacement.x.array.reshape(-1, 3)[:owned]
    local = {
        "R": np.linalg.norm(X, axis=1),
        "r": np.linalg.norm(X + u, axis=1),
        "J": J.x.array[:owned].copy(),
        "tau_rr": tau_rr.x.array[:owned].copy(),
        "tau_hoop": tau_hoop.x.array[:owned].copy(),
    }
    gathered = comm.gather(local, root=0)
    if comm.rank != 0:
        return None
    return {key: np.concatenate([part[key] for part in gathered]) for key in local}


def _save(fig, path: Path) -> str:
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    write_atomic(path, tmp.read_bytes())
    tmp.unlink()
    return path.name


def inflation_plots(directory: Path, model: Model, history, profile: dict, linear, nonlinear) -> list[str]:
    """Through-thickness profiles (Figs 2.6, 2.8, 2.9 and J) and, for an inner pressure alone, the load curve.

    ``linear`` is None for a scene with effects: its 1D reference ``nonlinear`` carries them."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    p_hat, nu, ratio = model.loads.inner_pressure, model.material.poisson_ratio, model.geometry.outer_ratio
    title = f"p/mu = {p_hat:.4g}, nu = {nu}, R_O/R_I = {ratio:.4g}"
    panels = [
        (axes[0, 0], "R", profile["r"] - profile["R"], lambda s: (s.Y, s.y - s.Y),
         "reference radius R / R_I", "radial displacement (r - R) / R_I (Fig 2.6)"),
        (axes[0, 1], "r", profile["tau_rr"], lambda s: (s.y, s.tau_rr), "current radius r / R_I", "radial Cauchy stress / mu (Fig 2.8)"),
        (axes[1, 0], "r", profile["tau_hoop"], lambda s: (s.y, s.tau_tt), "current radius r / R_I", "hoop Cauchy stress / mu (Fig 2.9)"),
        (axes[1, 1], "R", profile["J"], lambda s: (s.Y, s.J), "reference radius R / R_I", "J = det F (density ratio rho_0 / rho)"),
    ]
    for ax, abscissa, values, curve, xlabel, ylabel in panels:
        ax.plot(profile[abscissa], values, ".", ms=2, alpha=0.4, color="tab:blue", label="3D nodes")
        ax.plot(*curve(nonlinear), "-", color="k", lw=1.5, label="1D nonlinear (2.98-2.100)")
        if linear is not None:
            ax.plot(*curve(linear), "--", color="tab:red", lw=1.2, label="linear (2.117-2.119)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    names = [_save(fig, directory / "inflation_profiles.png")]
    if linear is None:
        return names

    fig, ax = plt.subplots(figsize=(6, 4.5))
    loads = np.linspace(0, p_hat, 21)[1:]
    ax.plot([0, *[radial.nonlinear_inflation(p, ratio, nu).inner_displacement for p in loads]], [0, *loads], "k-",
            label="1D nonlinear")
    ax.plot([0, *[radial.linear_inflation(p, ratio, nu).inner_displacement for p in loads]], [0, *loads], "--",
            color="tab:red", label="linear (2.117)")
    ax.plot(history.column("inner_radial_displacement"), history.column("pressure_ratio"), "o", color="tab:blue",
            label="3D, converged steps")
    ax.set_xlabel("inner radial displacement (r - R) / R_I")
    ax.set_ylabel("p / mu")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title, fontsize=9)
    names.append(_save(fig, directory / "load_curve.png"))
    return names


def collapse_plots(directory: Path, model: Model, history, motion, linear: dict, linear_static) -> list[str]:
    """Inner and outer displacement against time (Figs 2.12-2.14) and the energy history; ``motion`` (1D) may be None."""
    t = history.column("time")
    omega = linear["breathing_frequency"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True, gridspec_kw={"height_ratios": [3, 3, 2]})
    for ax, face in zip(axes, ("inner", "outer")):
        ax.plot(t, history.column(f"{face}_radial_displacement"), "-", color="tab:blue", lw=2, label="3D")
        if motion is not None:
            ax.plot(motion.t, getattr(motion, f"{face}_displacement"), "--", color="k", lw=1.2, label="1D nonlinear")
        amplitude = getattr(linear_static, f"{face}_displacement")
        ax.plot(t, amplitude * np.cos(omega * t), ":", color="tab:red", lw=1.5,
                label="linear breathing mode, u_lin(0) cos(omega_1 t)")
        ax.axhline(0, color="grey", lw=0.5)
        ax.set_ylabel(f"{face} (r - R) / R_I")
        ax.grid(alpha=0.3)
    axes[0].axvline(linear["collapse_time"], color="tab:red", lw=0.8, ls=":", label="linear collapse time")
    if motion is not None:
        axes[0].axvline(motion.collapse_time, color="k", lw=0.8, ls="--", label="1D nonlinear collapse time")
    axes[0].legend(fontsize=8)
    axes[2].semilogy(t, history.column("inner_spread"), color="tab:purple")
    axes[2].set_ylabel("RMS non-spherical\n(r - R) / R_I, inner")
    axes[2].grid(alpha=0.3)
    axes[2].set_xlabel(f"t / gamma  (gamma = sqrt(rho R_I^2 / mu) = {model.scales.time_s:.4g} s)")
    fig.suptitle(f"collapse from p/mu = {model.loads.inner_pressure:.4g}, nu = {model.material.poisson_ratio}, "
                 f"R_O/R_I = {model.geometry.outer_ratio:.4g}")
    names = [_save(fig, directory / "collapse.png")]

    fig, ax = plt.subplots(figsize=(8, 4))
    for key, label in (("kinetic_energy", "kinetic"), ("strain_energy", "strain"), ("total_energy", "total")):
        ax.plot(t, history.column(key), label=label)
    ax.set_xlabel("t / gamma")
    ax.set_ylabel("energy / (mu R_I^3)")
    ax.grid(alpha=0.3)
    ax.legend()
    names.append(_save(fig, directory / "energy.png"))
    return names


def spectrum_plot(directory: Path, model: Model, modes: list[dict], omega_exact: float, exact_groups: list[dict]) -> list[str]:
    """omega against degree n, by kind (marker size: radial participation), exact values and breathing root marked."""
    fig, ax = plt.subplots(figsize=(8, 5))
    styles = {"spheroidal": ("o", "tab:blue"), "torsional": ("s", "tab:orange"), "rigid": ("x", "grey")}
    for kind, (marker, color) in styles.items():
        chosen = [m for m in modes if m["kind"] == kind]
        if chosen:
            ax.scatter([m["degree"] for m in chosen], [m["omega"] for m in chosen], marker=marker, color=color,
                       label=f"3D {kind}", s=[20 + 60 * m["radial_participation"] for m in chosen])
    exact = [g for g in exact_groups if g.get("exact_omega")]
    if exact:
        ax.scatter([g["degree"] for g in exact], [g["exact_omega"] for g in exact], marker="_", s=400, color="k",
                   label="exact hollow sphere (Lamb)")
    ax.axhline(omega_exact, color="k", ls="--", lw=1, label=f"exact breathing root of det M, omega = {omega_exact:.5g}")
    ax.set_xlabel("spherical-harmonic degree n")
    ax.set_ylabel("omega  (time unit sqrt(rho R_I^2 / mu))")
    ax.set_title(f"modes of nu = {model.material.poisson_ratio}, R_O/R_I = {model.geometry.outer_ratio:.4g} ({model.geometry.sector}); "
                 f"marker size: radial participation", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return [_save(fig, directory / "spectrum.png")]


def buckling_plot(directory: Path, model: Model, levels: list[dict], p_cr: float, p_zoelly: float) -> list[str]:
    """Lowest omega^2 of the tangent stiffness against the outer pressure, with Zoelly's value."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot([lv["pressure_ratio"] for lv in levels], [lv["lowest_omega_squared"] for lv in levels], "o-",
            label="3D: lowest omega^2 about the loaded state")
    ax.axhline(0, color="grey", lw=0.8)
    ax.axvline(p_zoelly, color="tab:red", ls="--", label=f"Zoelly p_cr/mu = {p_zoelly:.4g}")
    ax.axvline(p_cr, color="k", ls=":", label=f"3D p_cr/mu = {p_cr:.4g}")
    ax.set_xlabel("outer pressure p / mu")
    ax.set_ylabel("lowest omega^2 (t in units of sqrt(rho R_I^2/mu))")
    ax.set_title(f"buckling under external pressure: nu = {model.material.poisson_ratio}, R_O/R_I = {model.geometry.outer_ratio:.4g}",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return [_save(fig, directory / "buckling.png")]


def open_angle_plots(directory: Path, model: Model, table: np.ndarray, full_shell) -> list[str]:
    """theta - Theta, r - R and the Cauchy stresses along the meridian y = 0 against Theta (thesis ch. 3).

    ``table`` has the columns of ``workbench.fem.open_shell_fields.COLUMNS``; nodes are coloured by
    their depth in the shell. ``full_shell`` (a RadialState or None) adds the 1D
    inflation's inner and outer values, which a self-equilibrated shell must reproduce.
    """
    R, Theta, r, theta = table[:, 0], table[:, 1], table[:, 2], table[:, 3]
    depth = (R - 1.0) / model.geometry.thickness
    panels = [(theta - Theta, "theta - Theta (rad)", None), (r - R, "(r - R) / R_I", "u"),
              (table[:, 4], "tau_rr / mu", "tau_rr"), (table[:, 5], "tau_thth / mu", "tau_tt"),
              (table[:, 6], "tau_phph / mu", "tau_tt"), (table[:, 7], "tau_rth / mu", None)]
    fig, axes = plt.subplots(2, 3, figsize=(16, 8))
    fig.subplots_adjust(wspace=0.35, hspace=0.3)
    for ax, (values, label, reference) in zip(axes.flat, panels):
        points = ax.scatter(np.degrees(Theta), values, c=depth, s=6, cmap="viridis", vmin=0, vmax=1)
        if full_shell is not None and reference is not None:
            ends = {"u": full_shell.y - full_shell.Y, "tau_rr": full_shell.tau_rr, "tau_tt": full_shell.tau_tt}[reference]
            for index, style in ((0, "--"), (-1, ":")):
                ax.axhline(ends[index], color="k", ls=style, lw=1,
                           label=f"full shell (1D), {'inner' if index == 0 else 'outer'} face")
            ax.legend(fontsize=7)
        ax.axvline(np.degrees(model.geometry.rim_angle), color="r", lw=0.8)
        ax.set_xlabel("reference polar angle Theta (deg); red: the rim")
        ax.set_ylabel(label)
    fig.colorbar(points, ax=axes, label="(R - R_I) / (R_O - R_I)")
    fig.suptitle(f"open shell, Theta_op = {np.degrees(model.geometry.rim_angle):.1f} deg, rim mode {model.loads.rim_mode}, "
                 f"p/mu = {model.loads.inner_pressure:.4g}, R_O/R_I = {model.geometry.outer_ratio:.4g}")
    return [_save(fig, directory / "open_angle_meridian.png")]


def rupture_plot(directory: Path, model: Model, history) -> list[str]:
    """Rim polar angle and the energies against time after the release."""
    t = history.column("time")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    top.plot(t, np.degrees(history.column("rim_polar_angle")), label="3D, mean over the rim")
    top.axhline(np.degrees(model.geometry.rim_angle), color="k", ls="--", lw=1, label="reference Theta_op")
    top.set_ylabel("rim polar angle theta (deg)")
    top.legend()
    for key, label in (("kinetic_energy", "kinetic"), ("strain_energy", "strain"), ("total_energy", "total")):
        bottom.plot(t, history.column(key), label=label)
    bottom.set_xlabel("time t / gamma")
    bottom.set_ylabel("energy / (mu R_I^3)")
    bottom.legend()
    fig.suptitle(f"rupture: open shell released at t = 0, Theta_op = {np.degrees(model.geometry.rim_angle):.1f} deg, "
                 f"rho_inf = {model.numerics.time.rho_inf}")
    return [_save(fig, directory / "rupture.png")]


def pressure_volume_plot(directory: Path, model: Model, history, limit: tuple[float, float] | None,
                         limit_1d: tuple[float, float]) -> list[str]:
    """The volume-controlled pressure-stretch curve with the 1D one and both limit points (pressure_volume.png)."""
    stretch = history.column("inner_stretch")
    order = np.argsort(stretch)
    fine = np.linspace(1.0, stretch.max(), 200)
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.plot(fine, radial.inflation_pressures(fine, model.geometry.outer_ratio, model.material.poisson_ratio), "-",
            color="tab:orange", label="1D nonlinear (scipy, displacement control)")
    ax.plot(stretch[order], history.column("pressure_ratio")[order], "o", ms=4, color="tab:blue",
            label="3D, volume control")
    ax.plot(*limit_1d, "x", ms=10, color="tab:orange", label=f"1D limit p_max/mu = {limit_1d[1]:.6g}")
    if limit:
        ax.plot(*limit, "+", ms=12, color="tab:blue", label=f"3D limit p_max/mu = {limit[1]:.6g} at s = {limit[0]:.4f}")
    ax.set_xlabel("inner stretch s = (V / V_0)^(1/3)")
    ax.set_ylabel("p / mu")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"R_O/R_I = {model.geometry.outer_ratio:.4g}, nu = {model.material.poisson_ratio}: pressure-volume curve",
                 fontsize=9)
    return [_save(fig, directory / "pressure_volume.png")]
