"""Linear radial (breathing) free vibration of the shell, and the linear collapse time.

Thesis section 2.5: linearising the collapse problem about the stress-free
state, y = Y + p_hat g(Y, t), gives the radial wave equation (2.138)

    g_tt = c^2 (g_YY + 2 g_Y / Y - 2 g / Y^2),   c^2 = 2 beta + 2,

(nondimensional: lengths by R_I, stresses by mu, time by gamma =
sqrt(rho_0 R_I^2 / mu); c is the longitudinal wave speed of Lame
lambda = 2 beta mu over sqrt(mu/rho_0)), with the traction-free conditions
(2.141)-(2.142): the linear radial stress (2 beta + 2) g_Y + 4 beta g / Y
vanishes at Y = 1 and Y = Y_O.  A free vibration g = u(Y) cos(omega t) has
u = A j1(k Y) + B y1(k Y), k = omega / c (spherical Bessel functions of
order 1), and the two conditions give a 2x2 determinant; its roots are the
radial natural frequencies omega_1 < omega_2 < ...  omega_1 is the breathing
mode (for a thin shell the membrane value below), omega_n, n >= 2, the
thickness (standing P-wave) modes.  The thesis's collapse time is
t*_hat = pi / (2 omega_1) (end of section 2.5).

Thin-shell (membrane) limit, derived here: a spherical membrane of radius R,
thickness h under equibiaxial strain u/R carries the tension
N = E h / (1 - nu) u / R (biaxial modulus E/(1 - nu)); the radial balance
rho h u_tt = -2 N / R gives omega^2 = 2 E / ((1 - nu) rho R^2).  With
E = 2 mu (1 + nu) and nu = beta / (2 beta + 1) this is, nondimensionally,

    omega_m^2 = 4 (1 + nu) / (1 - nu) / R^2 = 4 (3 beta + 1) / ((beta + 1) R^2),

R the mid-surface radius (1 + Y_O)/2.  (A formula without the factor 4,
2 (3 beta + 1)/(beta + 1), is off by sqrt(2): for nu = 0.48 it would give
t* ~ 0.66 instead of the thesis's 0.47.)

``thesis_det_m`` is the thesis's closed form (2.155) of det M(i omega),
transcribed literally with alpha = 1/sqrt(2 beta + 2) (defined just after
(2.143)); it is i times a real function, returned as that real function.  It
is a nonzero multiple of the Bessel determinant here, so it has the same
roots; the thesis's asymptotic (2.157), omega_n ~ (n - 1) pi c / (Y_O - 1),
describes the thickness modes n >= 2 only (it gives 0 for n = 1).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.special import spherical_jn, spherical_yn

from forms.parameters import beta_from_poisson

# Scan points per expected root spacing when bracketing roots.
_SCAN_PER_SPACING = 64


def _check(outer_ratio: float, nu: float) -> float:
    beta = beta_from_poisson(nu)
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio Y_O = R_O/R_I must exceed 1, got {outer_ratio}")
    return beta


def wave_speed(nu: float) -> float:
    """Nondimensional longitudinal wave speed c = sqrt(2 beta + 2) (in units of sqrt(mu/rho_0))."""
    return math.sqrt(2.0 * beta_from_poisson(nu) + 2.0)


def membrane_frequency(outer_ratio: float, nu: float) -> float:
    """Thin-membrane breathing frequency sqrt(4 (3 beta + 1)/(beta + 1)) / R_mid, R_mid = (1 + Y_O)/2."""
    beta = _check(outer_ratio, nu)
    return math.sqrt(4.0 * (3.0 * beta + 1.0) / (beta + 1.0)) / (0.5 * (1.0 + outer_ratio))


def bessel_det(omega: float | np.ndarray, outer_ratio: float, nu: float) -> float | np.ndarray:
    """Frequency determinant from u = A j1(kY) + B y1(kY), k = omega/c, scaled by k (finite, nonzero at omega -> 0).

    Row Y: the radial stress over c^2, u'(Y) + (2 beta/(beta + 1)) u(Y)/Y, of
    each basis function.  The factor k removes the 1/k growth of the
    determinant at small k (there is no static free solution, so no root at 0).
    """
    beta = _check(outer_ratio, nu)
    a = 2.0 * beta / (beta + 1.0)
    k = np.asarray(omega, dtype=float) / math.sqrt(2.0 * beta + 2.0)

    def row(Y: float) -> tuple[np.ndarray, np.ndarray]:
        x = k * Y
        bj = k * spherical_jn(1, x, derivative=True) + a * spherical_jn(1, x) / Y
        by = k * spherical_yn(1, x, derivative=True) + a * spherical_yn(1, x) / Y
        return bj, by

    j_in, y_in = row(1.0)
    j_out, y_out = row(outer_ratio)
    d = k * (j_in * y_out - y_in * j_out)
    return float(d) if np.ndim(d) == 0 else d


def thesis_det_m(omega: float | np.ndarray, outer_ratio: float, nu: float) -> float | np.ndarray:
    """Imaginary part of the thesis's (2.155), det M(i omega), transcribed literally (the real part is 0).

    alpha^2 = 1/(2 beta + 2) as defined after (2.143).
    """
    beta = _check(outer_ratio, nu)
    w = np.asarray(omega, dtype=float)
    Yo = outer_ratio
    al = 1.0 / math.sqrt(2.0 * beta + 2.0)
    h = Yo - 1.0
    first = -2.0 * h * (2.0 + Yo * al**2 * (1.0 + beta) * w**2) * np.cos(h * al * w) / (
        Yo**3 * al**3 * (1.0 + beta) ** 2 * w**3
    )
    second = (
        (8.0 - 4.0 * al**2 * (1.0 - 2.0 * Yo + beta + Yo**2 * (1.0 + beta)) * w**2
         + 2.0 * Yo**2 * al**4 * (1.0 + beta) ** 2 * w**4)
        * np.sin(h * al * w)
        / (2.0 * Yo**3 * al**4 * (1.0 + beta) ** 2 * w**4)
    )
    d = first + second
    return float(d) if np.ndim(d) == 0 else d


def thesis_asymptotic_frequency(n: int, outer_ratio: float, nu: float) -> float:
    """The thesis's (2.157): omega_n ~ (n - 1) pi sqrt(2 beta + 2)/(Y_O - 1) (meaningful for n >= 2 only)."""
    _check(outer_ratio, nu)
    return (n - 1) * math.pi * wave_speed(nu) / (outer_ratio - 1.0)


def _roots(func, outer_ratio: float, nu: float, count: int) -> list[float]:
    """The lowest `count` positive roots of func(omega), bracketed by a uniform scan, refined by brentq.

    Up to the first root the scan step is 1/64 of the smaller of the membrane
    frequency and the thickness-mode spacing S = pi c/(Y_O - 1); after it,
    1/64 of S.  The roots above the breathing one are spaced by about S (by
    at least 0.7 S even for Y_O = 2), so no pair of roots falls between two
    scan points.
    """
    thickness_spacing = math.pi * wave_speed(nu) / (outer_ratio - 1.0)
    step = min(membrane_frequency(outer_ratio, nu), thickness_spacing) / _SCAN_PER_SPACING
    roots: list[float] = []
    w_prev = 1e-3 * step
    f_prev = func(w_prev)
    while len(roots) < count:
        if roots:
            step = thickness_spacing / _SCAN_PER_SPACING
        grid = w_prev + step * np.arange(1, 1025)
        for w, f in zip(grid, func(grid)):
            if f_prev == 0.0:
                roots.append(float(w_prev))
            elif np.sign(f) != np.sign(f_prev):
                roots.append(brentq(func, w_prev, w, xtol=1e-14 * w, rtol=4.0 * np.finfo(float).eps))
            w_prev, f_prev = w, f
            if len(roots) >= count or (len(roots) == 1 and step < thickness_spacing / _SCAN_PER_SPACING):
                break
    return roots[:count]


def breathing_frequency(outer_ratio: float, nu: float) -> float:
    """Lowest nonzero root omega_1 of the exact radial frequency equation (nondimensional angular frequency)."""
    return _roots(lambda w: bessel_det(w, outer_ratio, nu), outer_ratio, nu, 1)[0]


def collapse_time_linear(outer_ratio: float, nu: float) -> float:
    """The thesis's linear collapse time t*_hat = pi / (2 omega_1) (in units of gamma = sqrt(rho_0 R_I^2/mu))."""
    return math.pi / (2.0 * breathing_frequency(outer_ratio, nu))


def thickness_mode_frequencies(outer_ratio: float, nu: float, count: int) -> list[float]:
    """omega_2, ..., omega_{count+1}: the `count` radial frequencies after the breathing one."""
    if count < 0:
        raise ValueError(f"count must be non-negative, got {count}")
    return _roots(lambda w: bessel_det(w, outer_ratio, nu), outer_ratio, nu, count + 1)[1:]


def thesis_roots(outer_ratio: float, nu: float, count: int) -> list[float]:
    """The lowest `count` positive roots of the thesis's (2.155) (same scan and brentq as the Bessel roots)."""
    return _roots(lambda w: thesis_det_m(w, outer_ratio, nu), outer_ratio, nu, count)


def _mode_shape(omega: float, Y: np.ndarray, outer_ratio: float, beta: float) -> np.ndarray:
    """Radial mode u(Y) = a j1(kY) + b y1(kY) satisfying the inner traction-free condition (unnormalised)."""
    a = 2.0 * beta / (beta + 1.0)
    k = omega / math.sqrt(2.0 * beta + 2.0)
    bj = k * spherical_jn(1, k, derivative=True) + a * spherical_jn(1, k)
    by = k * spherical_yn(1, k, derivative=True) + a * spherical_yn(1, k)
    return by * spherical_jn(1, k * Y) - bj * spherical_yn(1, k * Y)


def inner_spring_shift(outer_ratio: float, nu: float, stiffness: float) -> float:
    """First-order change of omega_1^2 from a radial spring on the inner face (nondimensional).

    A spring of ``stiffness`` per unit reference area (e.g. a gas, 3 kappa
    P_g0 / R_I) adds stiffness u(1)^2 to the Rayleigh quotient of the
    breathing mode u(Y), whose mass is int u^2 Y^2 dY (per steradian, density
    1): d(omega^2) = stiffness u(1)^2 / int_1^Y_O u^2 Y^2 dY, Gauss-Legendre
    quadrature. Exact to first order in the spring.
    """
    beta = _check(outer_ratio, nu)
    omega = breathing_frequency(outer_ratio, nu)
    x, w = np.polynomial.legendre.leggauss(64)
    half = 0.5 * (outer_ratio - 1.0)
    Y = 1.0 + half * (x + 1.0)
    u = _mode_shape(omega, Y, outer_ratio, beta)
    u1 = _mode_shape(omega, np.array([1.0]), outer_ratio, beta)[0]
    return stiffness * u1**2 / (half * w @ (u**2 * Y**2))


def linear_modal_inner_displacement(t: np.ndarray, outer_ratio: float, nu: float, modes: int = 400) -> np.ndarray:
    """Exact linear collapse g(1, t) per unit p_hat, by superposition of `modes` radial modes.

    The linear problem (2.138)-(2.142) with g(Y, 0) = f(Y) = A/Y^2 + B Y (the
    linear inflation (2.115)-(2.117)) and g_t(Y, 0) = 0 is
    g = sum_n a_n u_n(Y) cos(omega_n t), the u_n orthogonal under the
    weight Y^2 (the operator comes from a quadratic energy with natural
    boundary conditions); a_n = int f u_n Y^2 / int u_n^2 Y^2 by
    Gauss-Legendre quadrature.  Written as f(1) - sum a_n u_n(1)(1 - cos), so
    t = 0 is exact; the truncated tail is O(1/modes) of the thickness-mode
    part.  This is the thesis's (2.166) with all harmonics.
    """
    beta = _check(outer_ratio, nu)
    c3 = outer_ratio**3 - 1.0
    A, B = outer_ratio**3 / (4.0 * c3), 1.0 / ((6.0 * beta + 2.0) * c3)
    omegas = [breathing_frequency(outer_ratio, nu)] + thickness_mode_frequencies(outer_ratio, nu, modes - 1)
    x, w = np.polynomial.legendre.leggauss(4 * modes + 64)
    half = 0.5 * (outer_ratio - 1.0)
    Y = 1.0 + half * (x + 1.0)
    w = half * w * Y**2
    f = A / Y**2 + B * Y
    t = np.asarray(t, dtype=float)
    out = np.full(t.shape, A + B)
    for om in omegas:
        u = _mode_shape(om, Y, outer_ratio, beta)
        u1 = _mode_shape(om, np.array([1.0]), outer_ratio, beta)[0]
        out -= (w @ (f * u)) / (w @ (u * u)) * u1 * (1.0 - np.cos(om * t))
    return out


def linear_modal_collapse_time(outer_ratio: float, nu: float, modes: int = 400) -> float:
    """First zero of linear_modal_inner_displacement: the exact linear collapse time with all harmonics.

    Bracketed within [0.5, 1.5] pi/(2 omega_1) by a scan of 400 points, refined by brentq.
    """
    t1 = collapse_time_linear(outer_ratio, nu)
    grid = np.linspace(0.5 * t1, 1.5 * t1, 401)
    g = linear_modal_inner_displacement(grid, outer_ratio, nu, modes)
    i = int(np.nonzero(np.sign(g[1:]) != np.sign(g[:-1]))[0][0])
    return brentq(lambda s: float(linear_modal_inner_displacement(np.array([s]), outer_ratio, nu, modes)[0]),
                  grid[i], grid[i + 1], xtol=1e-14)
