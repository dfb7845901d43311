"""The liquid-crystal shell Rayleigh-Plesset model (thesis ch. 4): ODE, linear theory, study, trends."""

from __future__ import annotations

import dataclasses
import json
import math

import h5py
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import REPO, command, run_in_process, summaries_serial_and_two_ranks
from workbench.core.scene_format import load_scene
from workbench.core.schema import SceneError
from workbench.reduced import lc_shell
from workbench.reduced.rayleigh_plesset import integrate, shell_model
from workbench.studies import registry

SCENE = REPO / "runs" / "lc_shell.toml"
TRENDS = REPO / "runs" / "lc_trends.toml"
ALPHA_4_MBBA = 0.0826  # Pa s


def fig42(**changes) -> lc_shell.LCShell:
    """The Fig 4.2 parameter set of runs/lc_shell.toml, with changes."""
    return dataclasses.replace(shell_model(load_scene(SCENE)), **changes)


def scipy_radau(p: lc_shell.LCShell, end: float, x0: float, t_eval: np.ndarray | None = None):
    """The same right-hand side by an independent integrator (scipy Radau, tight tolerances)."""
    return solve_ivp(lambda t, y: lc_shell.rhs(p, t, y), (0.0, end), [p.inner_radius * (1 + x0), 0.0], method="Radau",
                     rtol=1e-11, atol=[1e-11 * p.inner_radius, 1e-11 * p.inner_radius * 3e7],
                     jac=lambda t, y: lc_shell.rhs_jacobian(p, t, y), t_eval=t_eval, dense_output=t_eval is None)


def linearised(p: lc_shell.LCShell) -> tuple[float, float]:
    """(omega_0^2, 2 gamma_d) by central differences of the ODE's own acceleration about R_o1: a reference that does
    not use the closed forms (4.51)-(4.55)."""
    r0 = p.inner_radius
    h_r, h_v = 1e-6 * r0, 1e-6 * r0 * 3e7
    stiffness = -(lc_shell.acceleration(p, 0.0, r0 + h_r, 0.0) - lc_shell.acceleration(p, 0.0, r0 - h_r, 0.0)) / (2 * h_r)
    damping = -(lc_shell.acceleration(p, 0.0, r0, h_v) - lc_shell.acceleration(p, 0.0, r0, -h_v)) / (2 * h_v)
    return stiffness, damping


@pytest.mark.fast
@pytest.mark.parametrize("equation", lc_shell.EQUATIONS)
def test_linearisation_of_the_ode_gives_the_closed_forms(equation):
    """omega_0^2 and 2 gamma_d of (4.51)-(4.55) must be what a finite-difference linearisation of the ODE
    itself gives about R_o1 (K_1 raised 1000x so its terms count); the thesis variant must also equal the
    literal (4.53)-(4.55). This is the check of the thesis's algebra from (4.44) to (4.50)."""
    p = fig42(equation=equation, amplitude=0.0, splay_constant=6e-9, isotropic_viscosity=ALPHA_4_MBBA)
    r0 = p.inner_radius
    h_r, h_v = 1e-6 * r0, 1e-6 * r0 * 3e7
    stiffness = -(lc_shell.acceleration(p, 0.0, r0 + h_r, 0.0) - lc_shell.acceleration(p, 0.0, r0 - h_r, 0.0)) / (2 * h_r)
    damping = -(lc_shell.acceleration(p, 0.0, r0, h_v) - lc_shell.acceleration(p, 0.0, r0, -h_v)) / (2 * h_v)
    assert abs(lc_shell.acceleration(p, 0.0, r0, 0.0)) < 1e-9 * stiffness * r0  # R_o1 at rest is an equilibrium
    assert stiffness == pytest.approx(lc_shell.natural_angular_frequency(p) ** 2, rel=1e-7)
    assert damping == pytest.approx(2 * lc_shell.damping_coefficient(p), rel=1e-7)
    assert lc_shell.rhs_jacobian(p, 0.0, [r0, 0.0])[1] == pytest.approx([-stiffness, -damping], rel=1e-7)
    literal = lc_shell.thesis_natural_frequency(p)
    if equation == "thesis":
        assert lc_shell.natural_frequency(p) == pytest.approx(literal, rel=1e-12)
    else:  # the splay sign moves f_0 by 16 K_1 (1/R_o1^2 - ...) ~ 1e-3 relative at this K_1
        assert abs(lc_shell.natural_frequency(p) / literal - 1) > 3e-4


@pytest.mark.fast
def test_corrected_equation_differs_from_the_thesis_and_conserves_energy():
    """The two corrections are real: alpha_4 = 0.0826 Pa s (MBBA) raises gamma_d of the Fig 4.2 set by 45 %;
    and only the corrected splay sign conserves the physical energy (kinetic + gas + surface + splay (4.31) +
    ambient) of inviscid unforced motion, which also checks the inertia terms of (4.36)."""
    thesis, corrected = (fig42(equation=e, isotropic_viscosity=ALPHA_4_MBBA) for e in lc_shell.EQUATIONS)
    ratio = lc_shell.damping_coefficient(corrected) / lc_shell.damping_coefficient(thesis)
    assert ratio == pytest.approx(linearised(corrected)[1] / linearised(thesis)[1], rel=1e-8)  # the ODEs' own damping
    assert ratio == pytest.approx(1.4518, abs=1e-3)  # regression value, measured on the Fig 4.2 set; checked by the line above
    drift = {}
    for p in (thesis, corrected):
        p = dataclasses.replace(p, amplitude=0.0, leslie_viscosity=0.0, isotropic_viscosity=0.0, liquid_viscosity=0.0,
                                splay_constant=6e-9)
        solution = scipy_radau(p, 1e-6, 0.05, t_eval=np.linspace(0.0, 1e-6, 400))
        energy = lc_shell.energy(p, solution.y[0], solution.y[1])
        drift[p.equation] = np.ptp(energy) / (energy[0] - lc_shell.energy(p, p.inner_radius, 0.0))
    assert drift["corrected"] < 1e-8
    assert drift["thesis"] > 1e-2


@pytest.mark.fast
def test_petsc_ts_matches_scipy_radau_on_the_same_rhs():
    """The study's TSROSW integration of the forced Fig 4.2 motion (60 % radius swings) must follow an
    independent integrator to 1e-6 R_o1 over 5 forcing periods; a wrong Jacobian, scaling or step control shows."""
    p = fig42()
    end = 5 / p.frequency
    motion = integrate(p, end, 0.0, 1e-9, 0.05, "test")
    reference = scipy_radau(p, end, 0.0).sol(motion.t)[0]
    assert np.max(np.abs(motion.r1 - reference)) / p.inner_radius < 1e-6
    assert motion.r1.max() / p.inner_radius - 1 > 0.4  # the comparison is over a large, nonlinear motion


@pytest.mark.fast
def test_weak_forcing_follows_the_closed_form_linear_response():
    """At P_A = 10 Pa the ODE must follow the closed-form linear oscillator (4.49) from rest, sign of the
    forcing included ((4.50) prints +P(t), which would be the mirror image): difference <= 1e-3 of the amplitude."""
    p = fig42(amplitude=10.0)
    motion = integrate(p, 8 / p.frequency, 0.0, 1e-10, 0.05, "test")
    x = motion.r1 / p.inner_radius - 1
    linear = lc_shell.linear_response(p, motion.t)
    assert np.max(np.abs(x - linear)) < 1e-3 * np.max(np.abs(linear))
    linear_ode = solve_ivp(lambda t, y: [y[1], -2 * lc_shell.damping_coefficient(p) * y[1]
                                         - lc_shell.natural_angular_frequency(p) ** 2 * y[0]
                                         - p.amplitude * math.sin(p.angular_frequency * t) / lc_shell.modal_mass(p)],
                           (0, motion.t[-1]), [0.0, 0.0], rtol=1e-11, atol=1e-16, t_eval=motion.t, method="DOP853")
    assert np.max(np.abs(linear_ode.y[0] - linear)) < 1e-6 * np.max(np.abs(linear))


@pytest.mark.fast
def test_fig42_study_free_decay_matches_linear_theory(tmp_path, verified):
    """Acceptance: for the Fig 4.2 set the reported f_0 and t_relax are the closed forms, and the nonlinear
    free decay from 1e-3 gives the frequency within 0.5 % of f_0 (measured 0.24 %: the damping's own shift) and
    0.05 % of the damped linear frequency (measured 4.9e-5), and the decay rate within 1e-3 of gamma_d (measured
    8.4e-5); history and plots are written."""
    summary = run_in_process(tmp_path, ["output.plots=true"], SCENE)
    r, ref, err = summary["results"], summary["reference"], summary["error"]
    p = fig42()
    assert summary["converged"] is True
    # The independent check: f_0 and t_relax = 2 / (2 gamma_d) from a central-difference linearisation of the ODE's
    # own acceleration about R_o1 (measured 3e-11 and 1e-14 from the reported closed forms; asserted 1e-8).
    stiffness, damping = linearised(p)
    assert r["natural_frequency_hz"] == pytest.approx(math.sqrt(stiffness) / (2 * math.pi), rel=1e-8)
    assert r["relaxation_time_s"] == pytest.approx(2 / damping, rel=1e-8)
    linearisation = "central-difference linearisation of the ODE"
    verified("lc-shell", "Fig 4.2 parameters", "f_0 (Hz), closed form (4.51)-(4.55)", r["natural_frequency_hz"],
             math.sqrt(stiffness) / (2 * math.pi), linearisation, 1e-8)
    verified("lc-shell", "Fig 4.2 parameters", "t_relax (s), closed form", r["relaxation_time_s"], 2 / damping,
             linearisation, 1e-8)
    assert r["natural_frequency_hz"] == pytest.approx(lc_shell.natural_frequency(p), rel=1e-12)
    # Regression values, measured on runs/lc_shell.toml (the thesis quotes 5.03 MHz); the independent check is the
    # linearisation above.
    assert r["natural_frequency_hz"] == pytest.approx(5.03728e6, rel=1e-5)
    assert r["relaxation_time_s"] == pytest.approx(4.54067e-7, rel=1e-5)
    assert r["damping_coefficient"] == pytest.approx(damping / 2, rel=1e-8)
    assert abs(r["nonlinear_small_amplitude_frequency_hz"] / r["natural_frequency_hz"] - 1) < 0.005
    assert err["linear"]["frequency_vs_damped"] < 5e-4, err
    assert abs(r["free_decay_rate"] / r["damping_coefficient"] - 1) < 1e-3, err
    verified("lc-shell", "Fig 4.2 parameters, nonlinear free decay from 1e-3", "fitted decay rate (1/s)",
             r["free_decay_rate"], r["damping_coefficient"], "closed-form gamma_d", 1e-3)
    assert ref["linear"]["decay_rate"] == r["damping_coefficient"]
    assert 1.5e-6 < r["max_radius"] < 1.7e-6 and 0.4e-6 < r["min_radius"] < 0.6e-6  # Fig 4.2: large, nonlinear swings
    out = tmp_path / "out"
    with h5py.File(out / "history.h5") as h5:
        assert {"time_s", "inner_radius_m", "outer_radius_m", "inner_velocity_m_s", "gas_pressure_pa"} <= set(h5)
        assert h5["inner_radius_m"][:].max() == r["max_radius"]
        assert np.allclose(h5["outer_radius_m"][:] ** 3 - h5["inner_radius_m"][:] ** 3, 1e-18 - 0.996e-6 ** 3, rtol=1e-9)
    assert (out / "free_decay.csv").exists() and (out / "lc_forced.png").exists() and (out / "lc_free_decay.png").exists()


@pytest.mark.fast
def test_corrected_study_decays_at_its_own_rate(tmp_path):
    """The corrected equation's ODE (alpha_4 kept) must decay at its own gamma_d, 45 % above the thesis's,
    so the difference between the variants is in the nonlinear model, not only in a formula (measured 7.8e-5
    from it, asserted 1e-3)."""
    summary = run_in_process(tmp_path, ["study.equation=corrected", f"material.isotropic_viscosity={ALPHA_4_MBBA}",
                                        "study.forcing_periods=1"], SCENE)
    r = summary["results"]
    corrected = fig42(equation="corrected", isotropic_viscosity=ALPHA_4_MBBA)
    assert r["damping_coefficient"] == pytest.approx(linearised(corrected)[1] / 2, rel=1e-8)  # the ODE's own damping
    # Regression value, measured on runs/lc_shell.toml with the corrected equation; the independent check is the line above.
    assert r["damping_coefficient"] == pytest.approx(3.19726e6, rel=1e-5)
    assert abs(r["free_decay_rate"] / r["damping_coefficient"] - 1) < 1e-3


@pytest.mark.fast
def test_vanishing_shell_is_rayleigh_plesset_with_surface_tension(tmp_path):
    """K_1 = 0, alpha = 0 and a 1e-6 nm shell: the ODE must be the Rayleigh-Plesset equation with surface
    tension gamma_1 + gamma_2 (checked at arbitrary states), f_0 Minnaert's with surface tension, and the
    study's free decay must oscillate at that frequency and decay at 2 mu_L/(rho_L R^2)."""
    radius, kappa, p0, rho_l, mu_l, sigma = 1e-6, 1.095, 101325.0, 1000.0, 1e-3, 0.144
    p = fig42(inner_radius=radius * (1 - 1e-9), leslie_viscosity=0.0, splay_constant=0.0, amplitude=3e4)
    for t, r1, v1 in ((1e-8, 0.8e-6, 3.0), (3e-8, 1.3e-6, -5.0), (7e-8, 1.0e-6, 0.5)):
        p_gas = (p0 + 2 * sigma / radius) * (radius / r1) ** (3 * kappa)
        far = p0 + p.amplitude * math.sin(p.angular_frequency * t)
        classic = ((p_gas - 2 * sigma / r1 - 4 * mu_l * v1 / r1 - far) / rho_l - 1.5 * v1**2) / r1
        assert lc_shell.acceleration(p, t, r1, v1) == pytest.approx(classic, rel=1e-6)
    minnaert = math.sqrt((3 * kappa * (p0 + 2 * sigma / radius) - 2 * sigma / radius) / (rho_l * radius**2))
    assert lc_shell.natural_angular_frequency(p) == pytest.approx(minnaert, rel=1e-6)
    summary = run_in_process(tmp_path, [f"geometry.inner_radius={radius * (1 - 1e-9)!r}", "material.leslie_viscosity=0",
                                        "material.splay_constant=0", "study.forcing_periods=1"], SCENE)
    gamma = 2 * mu_l / (rho_l * radius**2)
    fitted = 2 * math.pi * summary["results"]["nonlinear_small_amplitude_frequency_hz"]
    assert fitted == pytest.approx(math.sqrt(minnaert**2 - gamma**2), rel=5e-4)
    assert summary["results"]["free_decay_rate"] == pytest.approx(gamma, rel=0.01)


@pytest.mark.fast
@pytest.mark.parametrize("equation", lc_shell.EQUATIONS)
def test_equilibrium_without_forcing_stays_put(tmp_path, equation):
    """P_A = 0 from R_o1 at rest: the radius must stay at R_o1 (to 1e-9; rounding gives 5e-11), which holds
    only if the equilibrium gas pressure (A.17) carries the same K_1 sign as the ODE (with K_1 = 6e-9 N the
    other sign would shift the rest radius by 4e-4)."""
    summary = run_in_process(tmp_path, ["ultrasound.amplitude=0", f"study.equation={equation}",
                                        "study.forcing_periods=5", "material.splay_constant=6e-9"], SCENE)
    r0 = 0.996e-6
    assert abs(summary["results"]["max_radius"] / r0 - 1) < 1e-9
    assert abs(summary["results"]["min_radius"] / r0 - 1) < 1e-9
    p = fig42(equation=equation, splay_constant=6e-9, amplitude=0.0)
    wrong = dataclasses.replace(p, equation=lc_shell.EQUATIONS[equation == "thesis"])
    mismatch = lc_shell.equilibrium_gas_pressure(wrong) - lc_shell.equilibrium_gas_pressure(p)
    assert abs(mismatch) / lc_shell.stiffness(p) > 1e-4  # the rest-radius shift the other sign would give


@pytest.mark.fast
@pytest.mark.parametrize("sets, key", [
    (["geometry.inner_radius=1e-6"], "geometry.outer_radius"),
    (["material.leslie_viscosity=-0.01"], "material.leslie_viscosity"),
    (["liquid.viscosity=-1e-3"], "liquid.viscosity"),
    (["gas.polytropic_index=0"], "gas.polytropic_index"),
    (["material.isotropic_viscosity=0.08"], "material.isotropic_viscosity"),
    (["material.shear_modulus=1e6"], "material.shear_modulus"),
    (["gas.polytropic_index=0.1"], "gas.polytropic_index"),
    (["material.leslie_viscosity=100"], "material.leslie_viscosity"),
])
def test_bad_parameters_are_refused_naming_the_key(sets, key):
    """R_1 >= R_2, negative viscosities, kappa <= 0, alpha_4 with the thesis's equation, a neo-Hookean
    constant, no restoring pressure, an overdamped shell: a one-line error naming the key, before any run."""
    with pytest.raises((SceneError, ValueError)) as error:
        scene = load_scene(SCENE, sets)
        study = registry.study(scene.study.type)
        registry.check_scope(scene, study)
        study.validate(scene)
    assert key in str(error.value) and "\n" not in str(error.value)


@pytest.mark.fast
def test_missing_gas_table_exits_2_without_traceback(tmp_path):
    """The command line must refuse a scene without [gas] with exit status 2 and a message naming [gas]."""
    text = SCENE.read_text().replace("[gas]\npolytropic_index = 1.095  # 1; kappa\n", "")
    scene = tmp_path / "no_gas.toml"
    scene.write_text(text)
    result = command(["check", str(scene)])
    assert result.returncode == 2
    assert "[gas]" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.fast
def test_forcing_that_collapses_the_bubble_fails_cleanly(tmp_path):
    """P_A = 3 MPa drives R_1 below study.min_radius_ratio: a StudyFailure (exit 1), converged false, a
    message saying what happened and what to change, and no results (no NaN) in the summary."""
    summary = run_in_process(tmp_path, ["ultrasound.amplitude=3e6"], SCENE)
    assert summary["converged"] is False
    assert "collapses the bubble" in summary["failure"] and "ultrasound.amplitude" in summary["failure"]
    assert "results" not in summary
    assert "NaN" not in (tmp_path / "out" / "summary.json").read_text()


@pytest.mark.mpi
def test_two_ranks_give_the_serial_summary(tmp_path):
    """The ODE runs redundantly on every rank: mpirun -n 2 must give the serial numbers, written once."""
    summaries = summaries_serial_and_two_ranks(tmp_path, SCENE, ["study.forcing_periods=3"])
    serial, parallel = summaries[1]["results"], summaries[2]["results"]
    assert summaries[2]["ranks"] == 2
    for key, value in serial.items():
        assert parallel[key] == (pytest.approx(value, rel=1e-12) if isinstance(value, float) else value), key


@pytest.mark.fast
def test_trends_scene_writes_figures_4_3_to_4_7(tmp_path):
    """Figs 4.3-4.7: one CSV and PNG each; the base values equal the Fig 4.2 study's; directions as the thesis
    states them (t_relax down with alpha and thickness, barely up with rho_S; f_0 up with gamma, barely down
    with rho_S); the thin-shell relaxation time tends to rho_L R^2/(2 mu_L) (4.56)."""
    summary = run_in_process(tmp_path, ["output.plots=true"], TRENDS)
    r = summary["results"]
    out = tmp_path / "out"
    assert len(list(out.glob("fig4_*.csv"))) == 5 and len(list(out.glob("fig4_*.png"))) == 5
    assert r["base"]["natural_frequency_hz"] == pytest.approx(lc_shell.natural_frequency(fig42()), rel=1e-12)
    assert r["relaxation_vs_viscosity"]["thesis_direction"] == "decreasing"
    assert r["relaxation_vs_thickness"]["thesis_direction"] == "decreasing"
    assert r["relaxation_vs_shell_density"]["thesis_direction"] == "increasing"
    assert 0 < r["relaxation_vs_shell_density"]["thesis_relative_change"] < 0.005
    assert r["frequency_vs_surface_tension"]["thesis_direction"] == "increasing"
    assert r["frequency_vs_shell_density"]["thesis_direction"] == "decreasing"
    assert -0.002 < r["frequency_vs_shell_density"]["thesis_relative_change"] < 0
    rows = (out / "fig4_5_relaxation_vs_thickness.csv").read_text().splitlines()
    assert rows[0] == "thickness_m,relaxation_time_thesis_s,relaxation_time_corrected_s,relaxation_time_thin_limit_s"
    thin = dataclasses.replace(fig42(), inner_radius=1e-6 - 1e-13)
    assert lc_shell.relaxation_time(thin) == pytest.approx(1000 * thin.inner_radius**2 / 2e-3, rel=1e-3)
    assert json.loads((out / "summary.json").read_text())["converged"] is True


@pytest.mark.fast
def test_damped_cosine_fit_recovers_known_values():
    """The free-decay fit must recover the frequency and decay rate of an exact damped cosine sampled at
    uneven (adaptive-step-like) times to 1e-8, from a start guess made from the data alone."""
    from workbench.post.timeseries import damped_oscillation_fit

    t = np.sort(np.random.default_rng(1).uniform(0.0, 12.0, 3000))
    fit = damped_oscillation_fit(t, 1e-3 * np.exp(-0.3 * t) * np.cos(5.0 * t + 0.2))
    assert fit["angular_frequency"] == pytest.approx(5.0, rel=1e-8)
    assert fit["decay_rate"] == pytest.approx(0.3, rel=1e-8)


@pytest.mark.fast
def test_without_surface_tension_and_ultrasound(tmp_path):
    """[surface_tension] and [ultrasound] are optional: absent, the tensions are zero and only the free decay
    runs (its range gives max/min radius); f_0 is the closed form with gamma = 0 and the fit agrees with it."""
    text = SCENE.read_text()
    for table in ("[surface_tension]\ninner = 0.072             # N/m; gamma_1\nouter = 0.072             # N/m; gamma_2\n",
                  "[ultrasound]\namplitude = 1e5           # Pa; P_A = 100 kPa\nfrequency = 5e6           # Hz; f = 5 MHz\n"):
        assert table in text
        text = text.replace(table, "")
    scene = tmp_path / "bare.toml"
    scene.write_text(text)
    summary = run_in_process(tmp_path, [], scene)
    r = summary["results"]
    p = fig42(inner_tension=0.0, outer_tension=0.0, amplitude=0.0, frequency=0.0)
    assert summary["effects_active"] == ["ambient", "gas", "liquid"]
    assert r["natural_frequency_hz"] == pytest.approx(lc_shell.natural_frequency(p), rel=1e-12)
    assert abs(r["nonlinear_small_amplitude_frequency_hz"] / r["damped_frequency_hz"] - 1) < 5e-4
    assert r["max_radius"] == pytest.approx(0.996e-6 * 1.001, rel=1e-9) and "forced_steps" not in r
