"""Tests of the exact free-vibration frequencies of the hollow sphere (sphere_modes.py).

Nondimensional as in breathing.py: lengths by R_I, stresses by mu, time by
gamma = sqrt(rho R_I^2 / mu) (c_T = 1, c_L = sqrt(2 beta + 2)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from forms.parameters import beta_from_poisson
from workbench.references.breathing import breathing_frequency, thickness_mode_frequencies
from workbench.references.sphere_modes import (
    classical_spheroidal_determinant,
    spheroidal_determinant,
    spheroidal_frequencies,
    spheroidal_mode,
    spheroidal_radial_functions,
    thin_shell_spheroidal,
    thin_shell_torsional,
    torsional_determinant,
    torsional_frequencies,
    torsional_mode,
    torsional_radial_function,
    zoelly_buckling_pressure,
)

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)

THESIS = dict(outer_ratio=1.02, nu=0.48)


def radial_root(low: float, high: float, outer_ratio: float, nu: float) -> float:
    """The root in (low, high) of the textbook radial frequency equation, written here from the displacement alone:
    u = A j_1(h r) + B y_1(h r), h = omega / c_L, sigma_rr = (lambda + 2) u' + 2 lambda u / r = 0 at r = 1 and Y_O."""
    from scipy.optimize import brentq
    from scipy.special import spherical_jn, spherical_yn

    lam = 2.0 * beta_from_poisson(nu)
    c_l = math.sqrt(lam + 2.0)

    def traction(z, h, r):
        return (lam + 2.0) * h * z(1, h * r, derivative=True) + 2.0 * lam * z(1, h * r) / r

    def determinant(omega):
        h = omega / c_l
        return (traction(spherical_jn, h, 1.0) * traction(spherical_yn, h, outer_ratio)
                - traction(spherical_yn, h, 1.0) * traction(spherical_jn, h, outer_ratio))

    return brentq(determinant, low, high, xtol=1e-14, rtol=1e-15)


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.1, 0.3), (1.5, 0.45), (1.001, 0.3)])
def test_n0_is_the_breathing_problem(outer_ratio: float, nu: float) -> None:
    """Spheroidal n = 0 equals breathing.breathing_frequency (and the next radial modes) to 1e-10.

    The n = 0 branch uses the P-potential columns of the general state
    matrix and the propagator formulation; breathing.py uses j1/y1 of the
    radial displacement and the classical 2x2 determinant.  Equal roots
    check the P column (U, S) and the wave speed.
    """
    ours = spheroidal_frequencies(0, outer_ratio, nu, 3)
    ref = [breathing_frequency(outer_ratio, nu)] + thickness_mode_frequencies(outer_ratio, nu, 2)
    np.testing.assert_allclose(ours, ref, rtol=1e-10)


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_torsional_thin_shell_limit(n: int) -> None:
    """For Y_O = 1.001 the lowest torsional n-mode is the membrane torsion omega^2 = (n - 1)(n + 2)/a^2 within 0.1%.

    Membrane torsion of a spherical sheet (Lamb) is independent of the
    Bessel determinant; agreement checks the shear-traction condition
    r (W/r)' = 0.  The error is O(H/a)^2, so it must also fall ~16x
    from H = 0.02 to H = 0.005.
    """
    w = torsional_frequencies(n, 1.001, 0.3)[0]
    rel = w / thin_shell_torsional(n, 1.001) - 1.0
    print(f"n={n}: omega = {w:.10g}, membrane {thin_shell_torsional(n, 1.001):.10g}, rel {rel:.2e}")
    assert abs(rel) < 1e-3
    e1, e2 = (torsional_frequencies(n, y, 0.3)[0] / thin_shell_torsional(n, y) - 1.0 for y in (1.02, 1.005))
    assert 12.0 < e1 / e2 < 20.0


def test_torsional_is_independent_of_nu() -> None:
    """Torsional modes are pure shear waves: the same roots for any nu (the API accepts nu only for uniformity)."""
    np.testing.assert_allclose(torsional_frequencies(3, 1.1, 0.1, 2), torsional_frequencies(3, 1.1, 0.49, 2), rtol=1e-13)


@pytest.mark.parametrize("nu", [0.3, 0.48])
@pytest.mark.parametrize("n", [2, 3])
def test_spheroidal_thin_shell_branches(n: int, nu: float) -> None:
    """At Y_O = 1.005 the two lowest n-roots are the thin-shell lower and upper branches.

    thin_shell_spheroidal (Hayek's bending-corrected Wilkinson equation at the
    mid-surface radius) is a two-dimensional theory derived independently
    of the 3-D Bessel solution; its error for fixed small n is O(H/a)^2
    (times n^2), ~ 2e-4 here, so 1e-3 is a safe bound (observed ~3e-5); the
    pure membrane equation (Lamb) misses bending, O(n^4 H^2/a^2)-relative in
    the lower branch, still well under 1%.  The O(H^2) scaling is checked
    between Y_O = 1.02 and 1.005 (ratio 16 for exact H^2).
    """
    exact = spheroidal_frequencies(n, 1.005, nu, 2)
    kraus = thin_shell_spheroidal(n, 1.005, nu)
    membrane = thin_shell_spheroidal(n, 1.005, nu, bending=False)
    rel = [e / k - 1.0 for e, k in zip(exact, kraus)]
    rel_m = [e / m - 1.0 for e, m in zip(exact, membrane)]
    print(f"n={n} nu={nu}: exact {exact}, thin {kraus}, rel {rel}, membrane rel {rel_m}")
    assert max(map(abs, rel)) < 1e-3
    assert max(map(abs, rel_m)) < 1e-2
    rel_thick = [e / k - 1.0 for e, k in zip(spheroidal_frequencies(n, 1.02, nu, 2), thin_shell_spheroidal(n, 1.02, nu))]
    for a, b in zip(rel_thick, rel):
        assert 12.0 < a / b < 20.0


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.3, 0.3)])
def test_n1_excludes_rigid_translation(outer_ratio: float, nu: float) -> None:
    """n = 1: the first returned root is nonzero, the upper thin-shell branch; D ~ omega^2 below it, no sign change.

    The rigid translation is the zero of D at omega = 0; the scan must
    neither report it nor miss a root between it and the first real mode.
    """
    w1 = spheroidal_frequencies(1, outer_ratio, nu)[0]
    grid = np.linspace(1e-2, 0.999 * w1, 2000)
    d = spheroidal_determinant(grid, 1, outer_ratio, nu)
    assert np.all(np.sign(d) == np.sign(d[0]))
    small = spheroidal_determinant(np.array([1e-2, 2e-2]), 1, outer_ratio, nu)
    assert abs(small[1] / small[0] - 4.0) < 1e-3
    if outer_ratio < 1.05:
        assert abs(w1 / thin_shell_spheroidal(1, outer_ratio, nu)[1] - 1.0) < 1e-3


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.5, 0.3)])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_roots_are_sign_changes_of_both_determinants(n: int, outer_ratio: float, nu: float) -> None:
    """Each root is a sign change of the propagator determinant and of the textbook 4x4 traction determinant.

    The two determinants are differently scaled functions with the same
    zeros; a sign change of the unscaled classical one within 1e-8 of the
    root shows the root is not an artefact of the column scaling.
    """
    for w in spheroidal_frequencies(n, outer_ratio, nu, 3):
        lo, hi = w * (1.0 - 1e-8), w * (1.0 + 1e-8)
        assert spheroidal_determinant(lo, n, outer_ratio, nu) * spheroidal_determinant(hi, n, outer_ratio, nu) < 0.0
        below, above = (classical_spheroidal_determinant(w, n, outer_ratio, nu) for w in (lo, hi))
        assert below * above < 0.0


def _derivative(f, r: float, k: float = 1.0) -> float:
    """Sixth-order central difference, step h = 2e-3/max(1, k) for wavenumber k: truncation ~ (h k)^6/140 ~ 5e-19,
    rounding ~ 1e-13 max(1, k) relative to |f|.

    (Complex-step differentiation is not usable: scipy's complex spherical
    Bessel functions are accurate only to ~1e-16 absolutely in the imaginary part.)
    """
    h = 2e-3 / max(1.0, k)
    c = (-1.0 / 60.0, 3.0 / 20.0, -3.0 / 4.0, 0.0, 3.0 / 4.0, -3.0 / 20.0, 1.0 / 60.0)
    return sum(ci * float(np.real(f(r + (i - 3) * h))) for i, ci in enumerate(c) if ci) / h


@pytest.mark.parametrize("outer_ratio, nu", [(1.02, 0.48), (1.5, 0.3)])
@pytest.mark.parametrize("n", [0, 1, 2, 3, 6])
def test_spheroidal_mode_is_traction_free_and_solves_navier(n: int, outer_ratio: float, nu: float) -> None:
    """At each returned root the mode's U, V satisfy both boundary conditions to 1e-8 and the Navier equation.

    Tractions are recomputed from U, V alone (finite-difference derivatives,
    S = lambda div u + 2 U', T = V' - V/r + U/r, div u = U' + 2U/r - L V/r),
    not from the closed-form traction entries of the module, and the
    Navier equation (lambda + 2) D' + L C/r + omega^2 U = 0,
    (lambda + 2) D/r + (r C)'/r + omega^2 V = 0 with C = ((rV)' - U)/r
    (differentiating D and r C once more) checks the
    displacement columns themselves.
    """
    lam = 2.0 * beta_from_poisson(nu)
    L = n * (n + 1)
    for w in spheroidal_frequencies(n, outer_ratio, nu, 2):
        c = spheroidal_mode(n, w, outer_ratio, nu)
        U = lambda r: spheroidal_radial_functions(n, w, c, r, nu)[0]
        V = lambda r: spheroidal_radial_functions(n, w, c, r, nu)[1]

        def fields(r: float) -> tuple[float, ...]:
            u, v = float(np.real(U(r))), float(np.real(V(r)))
            du, dv = _derivative(U, r, w), (_derivative(V, r, w) if n else 0.0)
            D = du + 2.0 * u / r - L * v / r
            return u, v, lam * D + 2.0 * du, dv - v / r + u / r, D, (v + r * dv - u) / r

        scale = max(abs(fields(1.0)[0]), abs(fields(1.0)[1]))
        for r in (1.0, outer_ratio):
            _, _, S, T, _, _ = fields(r)
            assert abs(S) < 1e-8 * scale, (n, w, r, S)
            if n:
                assert abs(T) < 1e-8 * scale, (n, w, r, T)
        r = 0.5 * (1.0 + outer_ratio)
        u, v, _, _, D, C = fields(r)
        Dp = _derivative(lambda s: fields(s)[4], r, w)
        rCp = _derivative(lambda s: s * fields(s)[5], r, w)
        res_r = (lam + 2.0) * Dp + L * C / r + w**2 * u
        res_t = (lam + 2.0) * D / r + rCp / r + w**2 * v
        size = (lam + 2.0) * abs(Dp) + abs(rCp) + w**2 * scale  # scale: max(|U|, |V|) at r = 1
        assert abs(res_r) < 1e-5 * size and (n == 0 or abs(res_t) < 1e-5 * size), (n, w, res_r, res_t, size)


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_torsional_mode_is_traction_free(n: int) -> None:
    """At each returned torsional root W' - W/r vanishes at both faces to 1e-8 (finite-difference W'),
    and the outer traction of the mode free at r = 1 changes sign across the root."""
    for outer_ratio in (1.02, 1.5):
        for w in torsional_frequencies(n, outer_ratio, 0.3, 2):
            c = torsional_mode(n, w, outer_ratio)
            W = lambda r: torsional_radial_function(n, w, c, r)
            for r in (1.0, outer_ratio):
                assert abs(_derivative(W, r, w) - float(np.real(W(r))) / r) < 1e-8 * abs(float(np.real(W(1.0)))), (n, w, r)
            lo, hi = w * (1 - 1e-9), w * (1 + 1e-9)
            assert torsional_determinant(lo, n, outer_ratio) * torsional_determinant(hi, n, outer_ratio) < 0.0


def test_zoelly_is_the_minimum_over_wavelength() -> None:
    """zoelly_buckling_pressure is min over k of 2/R (D k^2 + E H/(R^2 k^2)), D = E H^3/(12 (1 - nu^2)).

    That minimum is the classical derivation (membrane compression
    N = p R/2 against bending plus curvature stiffness at the mid-surface
    radius R); it checks the transcription of the closed form and its units
    (E = 2 mu (1 + nu)).
    """
    for outer_ratio, nu in [(1.02, 0.48), (1.01, 0.3)]:
        H, R, E = outer_ratio - 1.0, 0.5 * (1.0 + outer_ratio), 2.0 * (1.0 + nu)
        D = E * H**3 / (12.0 * (1.0 - nu**2))
        res = minimize_scalar(lambda t: 2.0 / R * (D * math.exp(2 * t) + E * H / (R**2 * math.exp(2 * t))),
                              bracket=(0.0, 5.0), tol=1e-12)
        assert abs(zoelly_buckling_pressure(outer_ratio, nu) / res.fun - 1.0) < 1e-9


def test_thesis_shell_values(verified) -> None:
    """Print the thesis shell's (nu = 0.48, Y_O = 1.02) lowest modes; check the breathing 3.34105 and n = 2 branches.

    These are the numbers a 3-D FE eigen-solve of the thesis shell must
    reproduce (n = 2 lower branch ~1.2007, upper ~5.5106, torsion ~1.9800).
    """
    breathing = spheroidal_frequencies(0, **THESIS)[0]
    lower, upper = spheroidal_frequencies(2, **THESIS, count=2)
    tors = torsional_frequencies(2, **THESIS)[0]
    print(f"breathing {breathing:.8f}; n=2 spheroidal {lower:.8f}, {upper:.8f}; n=2 torsional {tors:.8f}; "
          f"Zoelly p_cr/mu {zoelly_buckling_pressure(**THESIS):.6e}")
    for n in range(1, 7):
        print(f"n={n}: spheroidal {spheroidal_frequencies(n, **THESIS, count=2)}, torsional {torsional_frequencies(n, **THESIS)}")
    assert breathing == pytest.approx(radial_root(3.0, 3.7, **THESIS), rel=1e-10)  # the textbook equation, by scipy
    verified("references", "thesis shell (R_O/R_I = 1.02, nu = 0.48)", "breathing root of the propagator (n = 0)",
             breathing, radial_root(3.0, 3.7, **THESIS), "textbook radial frequency equation (j_1, y_1, brentq)", 1e-10)
    assert abs(breathing - 3.34105) < 1e-5  # regression value, measured on the thesis shell; checked by the line above
    thin = thin_shell_spheroidal(2, **THESIS)
    assert abs(lower / thin[0] - 1.0) < 1e-3 and abs(upper / thin[1] - 1.0) < 1e-3
    assert abs(tors / thin_shell_torsional(2, THESIS["outer_ratio"]) - 1.0) < 1e-3
