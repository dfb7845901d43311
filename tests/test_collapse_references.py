"""Tests of the collapse references: linear breathing vibration (breathing.py) and the
nonlinear radial elastodynamics (radial_dynamics.py).

All quantities nondimensional: lengths by R_I, stresses by mu, time by
gamma = sqrt(rho_0 R_I^2 / mu) (thesis sections 2.3 and 2.5).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.references.breathing import (
    breathing_frequency,
    collapse_time_linear,
    linear_modal_collapse_time,
    membrane_frequency,
    thesis_asymptotic_frequency,
    thesis_det_m,
    thesis_roots,
    thickness_mode_frequencies,
)
from workbench.references.radial import nonlinear_inflation
from workbench.references.radial_dynamics import radial_collapse, resolution_study
from workbench.references.radial_grid import radial_grid, static_inflation

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)

HEADLINE = dict(outer_ratio=1.02, nu=0.48)  # the thesis's collapse case


def test_thesis_collapse_time() -> None:
    """The thesis's headline linear collapse time t*_hat ~ 0.47 (nu = 0.48, Y_O = 1.02) is reproduced.

    It is the number chapter 2 ends on (~3.5 ns for mu = 20 MPa, rho = 1100,
    R_I = 1 um); any slip in the frequency equation or the time scale moves it.
    """
    t_star = collapse_time_linear(**HEADLINE)
    gamma = math.sqrt(1100.0 * 1e-6**2 / 20e6)
    print(f"omega_1 = {breathing_frequency(**HEADLINE):.12g}, t*_hat = {t_star:.12g}, t* = {t_star * gamma * 1e9:.4f} ns")
    assert abs(t_star - 0.47) < 0.01
    assert abs(t_star * gamma - 3.5e-9) < 0.1e-9


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.1, 0.3), (1.5, 0.45)])
def test_thesis_determinant_has_the_bessel_roots(outer_ratio: float, nu: float) -> None:
    """The roots of the thesis's closed form (2.155), transcribed literally, are the independent Bessel roots.

    breathing.py derives the frequency equation from j1/y1 and the linear
    traction-free conditions; (2.155) is the thesis's Mathematica reduction
    of (2.154) at s = i omega.  Equal roots (breathing and three thickness
    modes) confirm (2.155) and the alpha = 1/sqrt(2 beta + 2) it uses.
    """
    ours = [breathing_frequency(outer_ratio, nu)] + thickness_mode_frequencies(outer_ratio, nu, 3)
    theirs = thesis_roots(outer_ratio, nu, 4)
    print(f"Y_O={outer_ratio} nu={nu}: Bessel {ours}, (2.155) {theirs}")
    np.testing.assert_allclose(theirs, ours, rtol=1e-10)
    assert abs(thesis_det_m(ours[0], outer_ratio, nu)) < 1e-9 * abs(thesis_det_m(0.5 * ours[0], outer_ratio, nu))


@pytest.mark.parametrize("nu", [0.3, 0.48])
def test_membrane_limit(nu: float) -> None:
    """For a thin shell (Y_O = 1.001) omega_1 is the membrane value sqrt(4 (3 beta + 1)/(beta + 1))/R_mid within 0.1%.

    The membrane breathing frequency omega^2 = 2 E/((1 - nu) rho R^2) is
    derived independently of the Bessel determinant, so the thin-shell limit
    checks the determinant's boundary rows and the wave speed c = sqrt(2 beta + 2).
    """
    w1, wm = breathing_frequency(1.001, nu), membrane_frequency(1.001, nu)
    print(f"nu={nu}: omega_1 = {w1:.10g}, membrane {wm:.10g}, rel {w1 / wm - 1:.2e}")
    assert abs(w1 / wm - 1.0) < 1e-3


def test_thickness_modes_approach_thesis_asymptotics() -> None:
    """omega_n, n >= 2, approach the thesis's (2.157) (n - 1) pi c/(Y_O - 1), ever closer as n grows.

    (2.157) is the large-omega asymptote of (2.155); it says nothing about
    the breathing root n = 1 (it gives 0), which is why that root is found
    numerically.  The relative error must fall monotonically and be small.
    """
    for outer_ratio, nu in [(1.02, 0.48), (1.1, 0.3)]:
        roots = thickness_mode_frequencies(outer_ratio, nu, 6)
        rel = [roots[i] / thesis_asymptotic_frequency(i + 2, outer_ratio, nu) - 1.0 for i in range(6)]
        print(f"Y_O={outer_ratio} nu={nu}: omega_2.. = {[f'{r:.6g}' for r in roots]}, rel to (2.157) {[f'{r:.1e}' for r in rel]}")
        assert all(abs(b) < abs(a) for a, b in zip(rel, rel[1:]))
        assert abs(rel[0]) < 2e-3


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.1, 0.3)])
def test_discrete_static_state_matches_bvp(outer_ratio: float, nu: float) -> None:
    """The FE equilibrium that starts the collapse equals radial.nonlinear_inflation at p_hat = 0.01.

    The dynamics uses its own weak form (energy, follower-pressure work); the
    strong-form BVP shares only the constitutive law, so agreement checks the
    stresses, the tangent and the pressure term of the dynamics code.
    """
    disc = radial_grid(outer_ratio, nu)
    u = static_inflation(0.01, disc)
    ref = nonlinear_inflation(0.01, outer_ratio, nu)
    assert abs(u[0] / ref.inner_displacement - 1.0) < 1e-8
    assert abs(u[-1] / ref.outer_displacement - 1.0) < 1e-8


def test_small_load_collapse_is_linear_thin_shell() -> None:
    """At p_hat = 1e-5 the nonlinear collapse time of the thin shell is pi/(2 omega_1) within 1e-3.

    This joins the two references: the finite-strain dynamics in the small
    load limit must reproduce the thesis's linear collapse time.  The period
    must be 2 pi/omega_1 and the energy conserved (Verlet, drift < 1e-6).
    """
    m = radial_collapse(1e-5, **HEADLINE)
    t_lin = collapse_time_linear(**HEADLINE)
    w1 = breathing_frequency(**HEADLINE)
    print(f"t* = {m.collapse_time:.10g} (linear {t_lin:.10g}, rel {m.collapse_time / t_lin - 1:.2e}), "
          f"period {m.period:.10g} (2 pi/omega_1 {2 * math.pi / w1:.10g}), drift {m.energy_drift:.2e}, "
          f"{m.steps} steps, {m.runtime:.2f} s")
    assert abs(m.collapse_time / t_lin - 1.0) < 1e-3
    assert abs(m.outer_collapse_time / t_lin - 1.0) < 1e-3
    assert abs(m.period * w1 / (2 * math.pi) - 1.0) < 1e-4
    assert m.energy_drift < 1e-6


def test_small_load_collapse_is_linear_thick_shell() -> None:
    """At p_hat = 1e-5, Y_O = 1.1, nu = 0.3 the collapse time is the exact linear one (all harmonics).

    For this thicker, more compressible shell the release puts ~0.4% of the
    energy into thickness modes (omega_2/omega_1 ~ 23), whose ripple on
    y(1, t) moves the first zero crossing ~1.5e-3 below pi/(2 omega_1): the
    thesis's t* = pi/(2 omega_1) neglects it (its Table 2.1 is for a thin
    shell).  The modal superposition of the linear problem
    (linear_modal_collapse_time) includes it, and the dynamics must match that.
    The ripple is a train of reflected release waves (a kink in y(1, t) at
    each arrival), so the crossing converges slowly with the mesh: the
    default 2 elements are ~1.7e-4 off, 8 elements ~3e-5.
    """
    m = radial_collapse(1e-5, 1.1, 0.3, elements=8)
    t_lin = collapse_time_linear(1.1, 0.3)
    t_modal = linear_modal_collapse_time(1.1, 0.3, modes=200)
    print(f"t* = {m.collapse_time:.10g}, modal linear {t_modal:.10g} (rel {m.collapse_time / t_modal - 1:.2e}), "
          f"pi/(2 omega_1) {t_lin:.10g} (rel {m.collapse_time / t_lin - 1:.2e}), drift {m.energy_drift:.2e}")
    assert abs(m.collapse_time / t_modal - 1.0) < 1e-4
    assert abs(m.collapse_time / t_lin - 1.0) < 2e-3
    assert m.energy_drift < 1e-6


def test_headline_collapse_converged() -> None:
    """At p_hat = 0.01 (the thesis's headline load) the nonlinear collapse time is resolution-converged to 1e-5.

    Two runs, the second with twice the elements and half the time step,
    must agree; the value and its departure from the linear theory are printed.
    """
    study = resolution_study(0.01, **HEADLINE)
    m = study.fine
    t_lin = collapse_time_linear(**HEADLINE)
    print(f"p_hat=0.01: t* = {study.coarse.collapse_time:.10g} / {m.collapse_time:.10g} "
          f"(rel diff {study.rel_collapse_time:.1e}), linear {t_lin:.10g}, rel to linear {m.collapse_time / t_lin - 1:.4e}; "
          f"outer t* {m.outer_collapse_time:.10g}, period {m.period:.10g} (rel diff {study.rel_period:.1e}), "
          f"undershoot {m.min_inner_displacement:.8g} from {m.initial_inner_displacement:.8g}, "
          f"drift {study.coarse.energy_drift:.1e} / {m.energy_drift:.1e}, "
          f"runtime {study.coarse.runtime:.2f} s / {m.runtime:.2f} s")
    assert study.rel_collapse_time < 1e-5
    assert study.rel_outer_collapse_time < 1e-5
    assert study.rel_period < 1e-5
    assert m.energy_drift < 1e-6
    assert 0.0 > m.min_inner_displacement > -m.initial_inner_displacement
