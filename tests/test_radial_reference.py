"""Tests of the 1D radial reference solutions (workbench/references/radial.py).

All quantities nondimensional: lengths by R_I, stresses by mu (thesis section 2.3).
"""

from __future__ import annotations

import numpy as np
import pytest

from workbench.references.radial import (
    RadialState,
    beta_from_poisson,
    limit_pressure,
    linear_inflation,
    nonlinear_inflation,
)

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)

HEADLINE = dict(p_hat=0.01, outer_ratio=1.02, nu=0.48)  # the thesis's inflation case


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def _thesis_298_residual(Y: np.ndarray, y: np.ndarray, dy: np.ndarray, ddy: np.ndarray, beta: float) -> np.ndarray:
    """LHS - RHS of the thesis's (2.98), transcribed literally."""
    J2b = (dy * y**2 / Y**2) ** (2 * beta)
    lhs = ddy * (dy**2 * J2b + 1 + 2 * beta)
    rhs = (4 * beta * dy / Y - 4 * beta * dy**2 / y + 2 * dy / Y - 2 * dy**2 / y) + J2b * (
        2 * y * dy**2 / Y**2 - 2 * dy**3 / Y
    )
    return lhs - rhs


def _lame_sphere(p: float, outer_ratio: float, nu: float, r: np.ndarray):
    """Lame's thick sphere (mu = 1, lambda = 2 beta): u = a r + b / r^2, sigma_rr(1) = -p, sigma_rr(Y_O) = 0."""
    mu, lam = 1.0, 2.0 * beta_from_poisson(nu)
    # sigma_rr(r) = (3 lam + 2 mu) a - 4 mu b / r^3
    M = np.array([[3 * lam + 2 * mu, -4 * mu], [3 * lam + 2 * mu, -4 * mu / outer_ratio**3]])
    a, b = np.linalg.solve(M, [-p, 0.0])
    u = a * r + b / r**2
    s_rr = (3 * lam + 2 * mu) * a - 4 * mu * b / r**3
    s_tt = (3 * lam + 2 * mu) * a + 2 * mu * b / r**3
    return u, s_rr, s_tt, 3 * a


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.1, 0.3)])
def test_bvp_and_shooting_agree(outer_ratio: float, nu: float, verified) -> None:
    """The (y, P_r) solve_bvp route and the shooting on the thesis's ODE (2.98) agree.

    They share nothing but the constitutive law, so agreement to 1e-8 checks
    both the derived first-order system and the thesis's (2.98)-(2.100); a
    sign or exponent slip in either, or a loose solver tolerance, breaks it.
    """
    a = nonlinear_inflation(0.01, outer_ratio, nu, method="bvp")
    b = nonlinear_inflation(0.01, outer_ratio, nu, method="shooting")
    d_in = _rel(a.inner_displacement, b.inner_displacement)
    d_out = _rel(a.outer_displacement, b.outer_displacement)
    print(f"Y_O={outer_ratio} nu={nu}: inner {a.inner_displacement:.12g} vs {b.inner_displacement:.12g} "
          f"(rel {d_in:.2e}), outer {a.outer_displacement:.12g} vs {b.outer_displacement:.12g} (rel {d_out:.2e})")
    assert d_in < 1e-8
    verified("references", f"p/mu = 0.01, R_O/R_I = {outer_ratio}, nu = {nu}", "1D inner displacement (solve_bvp)",
             a.inner_displacement, b.inner_displacement, "shooting on the thesis's (2.98)", 1e-8)
    assert d_out < 1e-8
    np.testing.assert_allclose(a.y, b.y, rtol=1e-10, atol=0)


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.1, 0.3)])
def test_bvp_solution_satisfies_thesis_equations(outer_ratio: float, nu: float) -> None:
    """The solve_bvp solution of this module's own system satisfies the thesis's (2.98)-(2.100).

    This is the 'checked two ways' requirement: (2.98) is evaluated literally
    with y' = J Y^2 / y^2 from the state and y'' by finite differences, and the
    BCs (2.99), (2.100) at the faces; the Cauchy equilibrium in the current
    configuration, d tau_rr/dy + 2 (tau_rr - tau_tt)/y = 0 ((2.122) in statics),
    is checked as well.  A wrong ODE or BC in either the module or the thesis
    transcription would leave an O(1) residual.
    """
    beta = beta_from_poisson(nu)
    p = 0.01
    s = nonlinear_inflation(p, outer_ratio, nu, n=4001)
    Y, y = s.Y, s.y
    dy = s.J * Y**2 / y**2
    ddy = np.gradient(dy, Y, edge_order=2)
    res = _thesis_298_residual(Y, y, dy, ddy, beta)
    scale = np.max(np.abs(ddy * (dy**2 * (dy * y**2 / Y**2) ** (2 * beta) + 1 + 2 * beta)))
    print(f"Y_O={outer_ratio}: max |(2.98) residual| / max |LHS| = {np.max(np.abs(res)) / scale:.2e}")
    assert np.max(np.abs(res)) < 1e-6 * scale

    # y' from finite differences of y agrees with the stress-derived y'.
    np.testing.assert_allclose(np.gradient(y, Y, edge_order=2), dy, rtol=1e-8)

    J1 = y[0] ** 2 * dy[0]
    assert abs(J1 ** (-2 * beta) - p * J1 - dy[0] ** 2) < 1e-9  # (2.99)
    assert abs(dy[-1] - (outer_ratio / y[-1]) ** (2 * beta / (beta + 1))) < 1e-9  # (2.100)
    assert abs(s.tau_rr[0] + p) < 1e-9
    assert abs(s.tau_rr[-1]) < 1e-9

    eq = np.gradient(s.tau_rr, y, edge_order=2) + 2 * (s.tau_rr - s.tau_tt) / y
    assert np.max(np.abs(eq)) < 1e-6 * np.max(np.abs(np.gradient(s.tau_rr, y)))


def test_small_load_limit_equals_linear() -> None:
    """At p_hat = 1e-6 the nonlinear solution reduces to the linearised one (2.117)-(2.119).

    For the thick shell (Y_O = 1.1) the relative difference is below 1e-5.
    For the thin shell (Y_O = 1.02) the first nonlinear correction is about
    19 p_hat relative (about 1.9e-5 at p_hat = 1e-6), so there the test checks
    that the difference is O(p_hat): it shrinks tenfold from p_hat = 1e-5 to 1e-6.
    A wrong A or B in (2.115)-(2.116), or a wrong linearisation, breaks both.
    """
    p = 1e-6
    thick_nl, thick_lin = nonlinear_inflation(p, 1.1, 0.3), linear_inflation(p, 1.1, 0.3)
    for attr in ("inner_displacement", "outer_displacement"):
        assert _rel(getattr(thick_nl, attr), getattr(thick_lin, attr)) < 1e-5
    np.testing.assert_allclose(thick_nl.y - thick_nl.Y, thick_lin.y - thick_lin.Y, rtol=1e-5)
    np.testing.assert_allclose(thick_nl.tau_rr, thick_lin.tau_rr, rtol=1e-5, atol=1e-5 * p)
    np.testing.assert_allclose(thick_nl.tau_tt, thick_lin.tau_tt, rtol=1e-5)
    np.testing.assert_allclose(thick_nl.J, thick_lin.J, rtol=1e-10)

    rel = {}
    for q in (1e-5, 1e-6):
        nl, lin = nonlinear_inflation(q, 1.02, 0.48), linear_inflation(q, 1.02, 0.48)
        rel[q] = _rel(nl.inner_displacement, lin.inner_displacement)
    print(f"thin shell: rel diff {rel[1e-5]:.3e} at 1e-5, {rel[1e-6]:.3e} at 1e-6")
    assert rel[1e-6] < 3e-5
    assert rel[1e-5] / rel[1e-6] == pytest.approx(10.0, rel=0.01)


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.1, 0.3), (1.5, -0.2)])
def test_linear_solution_is_lame_sphere(outer_ratio: float, nu: float) -> None:
    """(2.117)-(2.119) equal Lame's thick-walled sphere with mu and lambda = 2 beta mu.

    Lame's solution is written independently above; a transcription error in
    (2.115)-(2.119) (e.g. a misplaced beta) would break this.
    """
    p = 0.01
    s = linear_inflation(p, outer_ratio, nu)
    u, s_rr, s_tt, dilatation = _lame_sphere(p, outer_ratio, nu, s.Y)
    np.testing.assert_allclose(s.y - s.Y, u, rtol=1e-12)
    np.testing.assert_allclose(s.tau_rr, s_rr, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(s.tau_tt, s_tt, rtol=1e-12)
    np.testing.assert_allclose(s.J, 1 + dilatation, rtol=1e-14)  # linearised J (2.102)


def test_headline_load_is_not_small() -> None:
    """At the thesis's p_hat = 0.01 on a Y_O = 1.02 shell, finite strain matters.

    The thesis linearises because p_hat = 0.01 << 1, but the thin-shell
    strains are ~p_hat/(Y_O - 1); the measured nonlinear-vs-linear difference
    of the displacements is about 26%. The independent checks of the nonlinear
    solution are test_bvp_and_shooting_agree (two solvers, 1e-8) and
    test_bvp_solution_satisfies_thesis_equations; the numbers here are
    regression values on top of them.
    """
    nl, lin = nonlinear_inflation(**HEADLINE), linear_inflation(**HEADLINE)
    d_in = _rel(nl.inner_displacement, lin.inner_displacement)
    d_out = _rel(nl.outer_displacement, lin.outer_displacement)
    print(f"inner: nonlinear {nl.inner_displacement:.10f}, linear {lin.inner_displacement:.10f}, rel {d_in:.4f}")
    print(f"outer: nonlinear {nl.outer_displacement:.10f}, linear {lin.outer_displacement:.10f}, rel {d_out:.4f}")
    assert d_in > 0.01 and d_out > 0.01
    # Regression values, measured on the headline shell (bvp); the independent checks are named in the docstring.
    assert d_in == pytest.approx(0.260408, abs=1e-5)
    assert d_out == pytest.approx(0.263844, abs=1e-5)
    assert nl.cavity_volume_ratio == pytest.approx(nl.y[0] ** 3)


def test_limit_pressure_thin_shell() -> None:
    """The limit pressure of the Y_O = 1.02, nu = 0.48 shell.

    Checks its order of magnitude (between 0.5 and 2 times Y_O - 1), that the
    thin incompressible membrane estimate 2 (H/R) (lam^-1 - lam^-7) at
    lam = 7^(1/6) (about 1.24 (Y_O - 1)) agrees within 10%, that a pressure
    just below the limit is solved by both methods on the rising branch, and
    that 1.05 p_max is reported as above the limit.  A wrong inner BC (dead
    instead of follower load) or a bad maximisation would break it.
    """
    Y_O, nu = 1.02, 0.48
    p_max, stretch = limit_pressure(Y_O, nu)
    lam = 7 ** (1 / 6)
    thin = 2 * (Y_O - 1) * (1 / lam - lam**-7)
    print(f"p_max = {p_max:.8f} at y(1) = {stretch:.6f}; thin membrane {thin:.6f}; ratio {p_max / thin:.4f}")
    assert 0.5 * (Y_O - 1) < p_max < 2 * (Y_O - 1)
    assert p_max == pytest.approx(thin, rel=0.1)
    assert 1.3 < stretch < 1.5
    for method in ("bvp", "shooting"):
        below = nonlinear_inflation(0.995 * p_max, Y_O, nu, method=method)
        assert 1.0 < below.y[0] < stretch
        with pytest.raises(RuntimeError, match="limit pressure"):
            nonlinear_inflation(1.05 * p_max, Y_O, nu, method=method)


def test_bad_input_and_trivial_load() -> None:
    """Bad nu, Y_O or method raise ValueError; p_hat = 0 gives the undeformed shell."""
    for nu in (-1.0, 0.5, 0.7):
        with pytest.raises(ValueError, match="nu"):
            nonlinear_inflation(0.01, 1.02, nu)
        with pytest.raises(ValueError, match="nu"):
            beta_from_poisson(nu)
    for Y_O in (1.0, 0.9):
        with pytest.raises(ValueError, match="outer_ratio"):
            nonlinear_inflation(0.01, Y_O, 0.3)
        with pytest.raises(ValueError, match="outer_ratio"):
            limit_pressure(Y_O, 0.3)
    with pytest.raises(ValueError, match="method"):
        nonlinear_inflation(0.01, 1.02, 0.3, method="newton")
    for method in ("bvp", "shooting"):
        s = nonlinear_inflation(0.0, 1.02, 0.48, method=method)
        assert isinstance(s, RadialState)
        np.testing.assert_allclose(s.y, s.Y, atol=1e-14)
        np.testing.assert_allclose(s.tau_rr, 0.0, atol=1e-12)
