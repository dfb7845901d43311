"""Physical checks several studies share, run on the scene before any meshing or output.

Each raises a one-line ValueError that names the scene key and what to try,
or returns a value the study reports (the limit pressure, the time window).
The open-shell loads' closed-form axial resultant lives here too: whether a
static equilibrium exists is decided from it.
"""

from __future__ import annotations

import math

import numpy as np

from workbench.core.model import Model, formulation
from workbench.core.scene import Scene
from workbench.references import radial, sphere_modes
from workbench.solvers.dynamics import MIN_TRACKED_RHO_INF
from workbench.solvers.mixed import MIXED_FROM_POISSON

#: Relative size below which the declared open-shell loads' axial resultant counts as zero.
ZERO_RESULTANT = 1e-9


def require_inner_pressure_only(scene: Scene) -> None:
    """The inflation and collapse references (2.117, 2.98-2.100, det M) know an inner pressure only."""
    if scene.load.outer_pressure:
        raise ValueError(f"load.outer_pressure: the {scene.study.type} study compares with references for an inner "
                         f"pressure only; an outer pressure is for study.type = \"buckling\" or \"modes\"")


def check_below_limit(scene: Scene) -> tuple[float, float]:
    """(p_max/mu, inner stretch there) from 1D; refuse a pressure-controlled load above it, or a compressive one
    past the classical buckling pressure (the spherical references then describe an unstable state)."""
    p_cr = sphere_modes.zoelly_buckling_pressure(scene.outer_ratio, scene.material.poisson_ratio)
    if scene.pressure_ratio <= -p_cr:
        raise ValueError(
            f"load.inner_pressure: p/mu = {scene.pressure_ratio:.4g} is compressive, {-scene.pressure_ratio / p_cr:.3g} times the "
            f"classical buckling pressure p_cr/mu = {p_cr:.4g} of this sphere: the spherical state the {scene.study.type} study "
            f"and its references follow is unstable there. Keep p above {-p_cr * scene.material.shear_modulus:.4g} Pa, or "
            f"find the buckling load with study.type = \"buckling\" (an outer pressure)")
    try:
        p_max, stretch = radial.limit_pressure(scene.outer_ratio, scene.material.poisson_ratio)
    except RuntimeError as failure:  # scipy's BVP solver, at its tolerance, has no solution for ultrathin shells
        raise ValueError(f"geometry.outer_radius: the 1D reference the {scene.study.type} study checks its load against "
                         f"and compares with does not solve this shell ((R_O - R_I)/R_I = {scene.outer_ratio - 1:.3g}; it solves "
                         f"shells down to about 5e-4): {failure}") from None
    if scene.pressure_ratio >= p_max:
        raise ValueError(
            f"load.inner_pressure: p/mu = {scene.pressure_ratio:.4g} is at or above the limit pressure "
            f"p_max/mu = {p_max:.4g} of this shell (reached at inner stretch {stretch:.3f}); under pressure "
            f"control no equilibrium exists past it. Lower the pressure below {p_max * scene.material.shear_modulus:.4g} Pa, "
            f"or {past_the_limit(scene, stretch)}"
        )
    return p_max, stretch


def past_the_limit(scene: Scene, stretch: float) -> str:
    """How to follow the shell past its limit point: the inflation study under volume control."""
    how = (f"study.type = \"inflation\" with study.control = \"volume\", study.target_stretch > {stretch:.3f} (the inner "
           f"stretch to reach) and load.inner_pressure = 0, as in runs/limit_point.toml")
    if scene.study.type == "inflation":
        return f"to go past the limit point use volume control: {how}"
    return f"to trace the states past the limit point run {how} (the {scene.study.type} study starts from a pressure-controlled equilibrium)"


def limit_hint(scene: Scene) -> str:
    """What a failed pressure ramp says about the limit point: how close the target is to the 1D limit pressure."""
    if scene.pressure_ratio < 0:
        p_cr = sphere_modes.zoelly_buckling_pressure(scene.outer_ratio, scene.material.poisson_ratio)
        return (f"the inner pressure is compressive (p/mu = {scene.pressure_ratio:.4g}, {-scene.pressure_ratio / p_cr:.3g} times "
                f"the classical buckling pressure p_cr/mu = {p_cr:.4g} of this sphere): past p_cr the spherical state is unstable "
                f"and the shell buckles or inverts; study.type = \"buckling\" follows an outer pressure to its buckling load")
    if scene.effects_active:
        return "near the limit pressure of the shell pressure control has no solution"
    p_max, stretch = radial.limit_pressure(scene.outer_ratio, scene.material.poisson_ratio)
    share = scene.pressure_ratio / p_max
    if share < 0.9:
        return f"the target p/mu is {share:.0%} of the limit pressure p_max/mu = {p_max:.4g}"
    return (f"the target p/mu = {scene.pressure_ratio:.4g} is {share:.1%} of the limit pressure p_max/mu = "
            f"{p_max:.6g} (1D, at inner stretch {stretch:.3f}): near the limit point pressure control loses its "
            f"solution (the tangent becomes singular), so the limit was probably reached; {past_the_limit(scene, stretch)}")


def require_volume_control_scope(scene: Scene) -> None:
    """Volume control makes the inner pressure an unknown; it traces the bare shell (no effects)."""
    if scene.load.inner_pressure:
        raise ValueError("load.inner_pressure: under study.control = \"volume\" the inner pressure is solved for "
                         "(the cavity volume is prescribed by study.target_stretch); set it to 0")
    if scene.solver.linear_solver not in ("mumps", "superlu_dist"):
        raise ValueError(f"solver.linear_solver: volume control factorises the bordered (indefinite) matrix of the "
                         f"displacement and the pressure; use \"mumps\" or \"superlu_dist\", not {scene.solver.linear_solver!r}")
    if scene.effects_active:
        raise ValueError(f"{', '.join(f'[{n}]' for n in scene.effects_active)}: study.control = \"volume\" traces the "
                         f"bare shell's pressure-volume curve (its 1D reference has no effects); remove the table or "
                         f"use pressure control")


def check_checkpoints(scene: Scene) -> None:
    """Checkpoints restart exactly only with fixed steps and rho_inf >= 1e-3 (see workbench.solvers.dynamics)."""
    if not scene.output.checkpoint_every:
        return
    if scene.study.time_adapt != "none":
        raise ValueError(f"{scene.source}: output.checkpoint_every: checkpoints need fixed time steps "
                         f"(study.time_adapt = \"none\"); an adaptive step's error history is not restartable")
    if scene.study.rho_inf < MIN_TRACKED_RHO_INF:
        raise ValueError(f"{scene.source}: output.checkpoint_every: checkpoints need study.rho_inf >= "
                         f"{MIN_TRACKED_RHO_INF} (now {scene.study.rho_inf}): at 0 the step cannot be told apart from "
                         f"TS's start-up half steps, which a restart replays")


def time_settings(model: Model, omega_1: float) -> tuple[float, float]:
    """(time step, end time), nondimensional, from the model's time stepping (a given time, or linear periods
    of ``omega_1``); refuses a step that is not shorter than the end time."""
    period = 2 * math.pi / omega_1
    stepping = model.numerics.time
    end = stepping.end_time if stepping.end_time is not None else stepping.end_periods * period
    dt = stepping.time_step if stepping.time_step is not None else period / stepping.steps_per_period
    if dt >= end:
        tau = model.scales.time_s
        raise ValueError(f"study.time_step: the step ({dt * tau:.3g} s) must be shorter than the end time "
                         f"({end * tau:.3g} s)")
    return dt, end


def rim_tension_ratio(scene: Scene) -> float:
    """p_hat of (3.70): the rim's Cauchy tension over mu."""
    return scene.load.rim_traction / scene.material.shear_modulus


def axial_resultant(scene: Scene) -> dict:
    """Axial force of the declared open-shell loads on the whole shell, units of mu R_I^2, closed form.

    Rim tension t on the reference rim (area pi (Y_O^2 - 1) sin Theta_op),
    along e_Theta whose z part is -sin Theta_op: -pi t (Y_O^2 - 1) sin^2.
    Inner pressure p on the open inner face: +pi p sin^2 (reference area; the
    current area for the self-equilibrated state, y(1)^2 times it). The
    self-equilibrated rim carries -2 pi sin^2 int_1^Y_O R P_t dR, which the
    1D equilibrium d(R^2 P_r)/dR = 2 R P_t makes exactly minus the pressure's.
    """
    sin2 = math.sin(scene.geometry.rim_angle) ** 2
    p_hat = scene.pressure_ratio
    if scene.load.rim_mode == "displacement":  # the held rim reacts to whatever else is applied
        return {"rim": 0.0, "inner_pressure": math.pi * p_hat * sin2, "total": 0.0}
    if scene.load.rim_mode == "traction":
        rim = -math.pi * rim_tension_ratio(scene) * (scene.outer_ratio ** 2 - 1.0) * sin2
        pressure = math.pi * p_hat * sin2
    else:
        state = radial.nonlinear_inflation(p_hat, scene.outer_ratio, scene.material.poisson_ratio, n=2001)
        rim = -2.0 * math.pi * sin2 * float(np.trapz(state.Y * state.nominal_hoop, state.Y))
        pressure = math.pi * p_hat * state.y[0] ** 2 * sin2
    return {"rim": rim, "inner_pressure": pressure, "total": rim + pressure}


def needs_support(resultant: dict) -> bool:
    """Whether the resultant is nonzero relative to the loads that make it."""
    return abs(resultant["total"]) > ZERO_RESULTANT * (abs(resultant["rim"]) + abs(resultant["inner_pressure"]))


def check_open_shell_loads(scene: Scene) -> None:
    """Refuse open-shell loads with no static solution (a net axial force without support), or that conflict."""
    load = scene.load
    if load.outer_pressure:
        raise ValueError("load.outer_pressure: the open-angle study loads the rim and the inner face only; remove it")
    if load.rim_mode != "displacement" and load.rim_closing_angle:
        raise ValueError("load.rim_closing_angle: applies to rim_mode = \"displacement\" only; remove it")
    if load.rim_mode == "displacement":
        for key in ("inner_pressure", "rim_traction"):
            if getattr(load, key):
                raise ValueError(f"load.{key}: rim displacement control is for traction-free faces (its reaction's "
                                 f"work is checked against the strain energy); set it to 0")
        if load.support != "none":
            raise ValueError("load.support: under rim displacement control the rim holds the shell; set it to \"none\"")
        return
    if load.rim_mode == "self-equilibrated":
        if load.rim_traction:
            raise ValueError("load.rim_traction: the self-equilibrated rim carries the removed cap's traction from the "
                             "1D full-shell solution at load.inner_pressure; remove load.rim_traction or use rim_mode = \"traction\"")
        if load.support != "none":
            raise ValueError("load.support: a self-equilibrated open shell needs no support (its axial translation is "
                             "fixed at the north pole without load); a support patch would carry load; set it to \"none\"")
        check_below_limit(scene)
        return
    resultant = axial_resultant(scene)
    if load.support == "none" and needs_support(resultant):
        F = resultant["total"]
        newtons = F * scene.material.shear_modulus * scene.geometry.inner_radius ** 2
        raise ValueError(
            f"load.support: no static equilibrium exists: the declared loads have a net axial force "
            f"F_z = {F:.4g} mu R_I^2 ({newtons:.3g} N) on the shell (rim tension {resultant['rim']:.4g}, inner "
            f"pressure {resultant['inner_pressure']:.4g}), and an unsupported body under a net force accelerates "
            f"instead of coming to rest. Remedies: declare a support (load.support = \"pole-patch\"), load the "
            f"rim with the traction the removed cap carried (load.rim_mode = \"self-equilibrated\"), or prescribe "
            f"the rim's closing angle and read the hoop stress as its reaction (load.rim_mode = \"displacement\")")


def refuse_unsupported(scene: Scene, supported: bool) -> None:
    """A one-line ValueError when the scene resolves to the mixed form and the study (or its options) lacks it."""
    if formulation(scene) != "mixed":
        return
    why = (f"solver.formulation = \"auto\" chooses it for material.poisson_ratio = {scene.material.poisson_ratio} "
           f">= {MIXED_FROM_POISSON}" if scene.solver.formulation == "auto" else "solver.formulation = \"mixed\"")
    if not supported:
        raise ValueError(f"{scene.source}: solver.formulation: study {scene.study.type!r} has no mixed displacement-pressure form "
                         f"({why}); it is in the inflation and modes studies; set solver.formulation = "
                         f"\"displacement\" (locks as nu -> 1/2) or lower material.poisson_ratio below {MIXED_FROM_POISSON}")
    if scene.effects_active:
        raise ValueError(f"{scene.source}: solver.formulation: the mixed form ({why}) is built for the bare shell; "
                         f"{', '.join(f'[{n}]' for n in scene.effects_active)} need solver.formulation = \"displacement\"")
    if scene.solver.element_degree != 2:
        raise ValueError(f"{scene.source}: solver.element_degree: the mixed form ({why}) pairs P2 displacements with a "
                         f"P1 pressure (P1/P1 is not inf-sup stable); use 2, or solver.formulation = \"displacement\"")
    if scene.solver.linear_solver not in ("mumps", "superlu_dist"):
        raise ValueError(f"{scene.source}: solver.linear_solver: the mixed form ({why}) is a saddle-point system for a direct solve; use \"mumps\" or "
                         f"\"superlu_dist\", or solver.formulation = \"displacement\"")
