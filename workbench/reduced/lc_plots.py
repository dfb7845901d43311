"""Plots of the liquid-crystal shell model: Fig 4.2 (forced R_1(t)), the free decay, and the trends (Figs 4.3-4.7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench.post.plots import _save, plt
from workbench.reduced import lc_shell


def rayleigh_plesset_plots(directory: Path, p: lc_shell.LCShell, forced, free: lc_shell.LCShell, decay, fit: dict) -> list[str]:
    """lc_forced.png (nonlinear vs linear R_1(t) of p, Fig 4.2) when forced, and lc_free_decay.png (model free) with its fit."""
    names = []
    r0 = p.inner_radius
    if forced is not None:
        fig, ax = plt.subplots(figsize=(9, 4.5))
        t = np.linspace(0.0, forced.t[-1], 4000)
        ax.plot(forced.t * 1e6, (forced.r1 - r0) * 1e9, "-", color="tab:blue", lw=1.5, label="nonlinear (4.44), PETSc TSROSW")
        ax.plot(t * 1e6, r0 * lc_shell.linear_response(p, t) * 1e9, "--", color="tab:red", lw=1.2,
                label="linear (4.49), closed form")
        _finish(ax, "t (us)", "R_1 - R_o1 (nm)", f"{p.equation} equation: P_A = {p.amplitude / 1e3:.4g} kPa, "
                f"f = {p.frequency / 1e6:.4g} MHz, f_0 = {lc_shell.natural_frequency(p) / 1e6:.4g} MHz (Fig 4.2)")
        names.append(_save(fig, directory / "lc_forced.png"))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    x = decay.r1 / r0 - 1.0
    envelope = fit["amplitude"] * np.exp(-fit["decay_rate"] * decay.t)
    ax.plot(decay.t * 1e6, x, ".", ms=2, color="tab:blue", label="nonlinear (4.44), accepted TS steps")
    ax.plot(decay.t * 1e6, lc_shell.linear_response(free, decay.t, x[0]), "--", color="tab:red", lw=1,
            label="linear (4.49)")
    ax.plot(decay.t * 1e6, envelope, ":", color="k", lw=1,
            label=f"fit: f = {fit['angular_frequency'] / 2e6 / np.pi:.5g} MHz, decay {fit['decay_rate']:.4g} 1/s")
    ax.plot(decay.t * 1e6, -envelope, ":", color="k", lw=1)
    _finish(ax, "t (us)", "R_1 / R_o1 - 1", f"free decay, {p.equation} equation: linear f_d = "
            f"{lc_shell.damped_angular_frequency(p) / 2e6 / np.pi:.5g} MHz, gamma_d = {lc_shell.damping_coefficient(p):.4g} 1/s")
    names.append(_save(fig, directory / "lc_free_decay.png"))
    return names


def trend_plot(path: Path, x: np.ndarray, curves: dict[str, np.ndarray], xlabel: str, ylabel: str, title: str,
               base: float | None = None) -> str:
    """One trend figure: each curve against x; the base scene's value marked."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for (label, y), style in zip(curves.items(), ("-", "--", ":")):
        ax.plot(x, y, style, lw=1.5, label=label)
    if base is not None:
        ax.axvline(base, color="grey", lw=0.8, ls=":", label="Fig 4.2 set")
    _finish(ax, xlabel, ylabel, title)
    return _save(fig, path)


def _finish(ax, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
