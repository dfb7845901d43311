"""Linear radial oscillation of an elastic shell with gas inside and liquid outside (SI units).

The independent reference of the effects: the exact linear breathing
motion of a thick, compressible, linear-elastic shell a <= R <= b, with a
polytropic gas in the cavity, an incompressible Newtonian liquid outside,
surface tensions on both faces, ambient pressure, Kelvin-Voigt shell
viscosity and acoustic forcing, by spherical Bessel functions; and its
thin-shell (Church/Hoff) limit.  No DOLFINx.

Equilibrium: the gas pressure P_g0 = P_0 + 2 gamma_1/a + 2 gamma_2/b
balances the ambient and Laplace pressures, so the shell carries only the
uniform hydrostatic stress -(P_0 + 2 gamma_2/b), whose effect on the
incremental stiffness is O(P_0/mu) relative and is neglected here.

Motion u(R) e^{i w t}: in the shell u = A j1(kR) + B y1(kR), k^2 = rho_s
w^2 / (lambda* + 2 mu*), with the viscoelastic moduli of a deviatoric
viscous stress 2 eta_s dev(D): mu* = mu + i w eta_s, lambda* = lambda -
(2/3) i w eta_s.  The radial stress sigma_rr = (lambda* + 2 mu*) u' +
2 lambda* u / R meets, linearised,

    at R = a:  sigma_rr = -p_g + 2 gamma_1/r:   sigma_rr - (3 kappa P_g0/a - 2 gamma_1/a^2) u = 0,
    at R = b:  sigma_rr = -p_L - 2 gamma_2/r:   sigma_rr - (rho_L b w^2 - 4 i w mu_L/b + 2 gamma_2/b^2) u = -P_A,

p_L = P_0 + rho_L (R R_tt + 3/2 R_t^2) + 4 mu_L R_t/R + P_A e^{i w t}
being the Rayleigh-Plesset liquid pressure at the wall (exact for radial
motion of an incompressible liquid).  A free oscillation is a root w of the
2x2 determinant; w = w_r + i delta decays as e^{-delta t}.

Thin-shell limit (mid radius R, thickness h; the plane-stress membrane of
biaxial modulus M* = 2 mu* (3 lambda* + 2 mu*)/(lambda* + 2 mu*) under the
equibiaxial strain u/R, viscous part to first order in eta_s; Hoff 2000 /
Church 1995 with the shell mass kept):

    (rho_L R + rho_s h) u_tt + (4 mu_L/R + (4 eta_s h/(3 R^2)) q^2) u_t
        + (3 kappa P_g0/R - 2 (gamma_1 + gamma_2)/R^2 + 2 M h/R^2) u = 0,
    M = 2 mu q, q = (3 lambda + 2 mu)/(lambda + 2 mu) = (1 + nu)/(1 - nu);

for nu = 1/2 (q = 3) and no shell mass or surface tension this is Hoff's
w^2 = (3 kappa P_0 + 12 mu h/R)/(rho_L R^2) with his damping 12 eta_s h/R^2;
with no shell it is Minnaert's frequency with surface tension.
"""

from __future__ import annotations

import cmath
import dataclasses
import math

import numpy as np
from scipy.optimize import brentq
from scipy.special import spherical_jn, spherical_yn

# Points of the scan that brackets the breathing root of the inviscid determinant.
_SCAN_POINTS = 4000


@dataclasses.dataclass(frozen=True)
class BubbleShell:
    """The shell and its surroundings, SI units; a zero turns the effect off (gas_index 0: no gas)."""

    inner_radius: float
    outer_radius: float
    shear_modulus: float
    poisson_ratio: float
    density: float
    shell_viscosity: float = 0.0
    gas_index: float = 0.0
    ambient_pressure: float = 0.0
    liquid_density: float = 0.0
    liquid_viscosity: float = 0.0
    inner_tension: float = 0.0
    outer_tension: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.inner_radius < self.outer_radius:
            raise ValueError(f"need 0 < inner_radius < outer_radius, got {self.inner_radius}, {self.outer_radius}")
        if not -1.0 < self.poisson_ratio < 0.5:
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {self.poisson_ratio}")
        for name in ("shear_modulus", "density"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("shell_viscosity", "gas_index", "ambient_pressure", "liquid_density", "liquid_viscosity",
                     "inner_tension", "outer_tension"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)}")

    @property
    def gas_pressure(self) -> float:
        """Equilibrium gas pressure P_g0 = P_0 + 2 gamma_1/a + 2 gamma_2/b in Pa."""
        return self.ambient_pressure + 2.0 * self.inner_tension / self.inner_radius \
            + 2.0 * self.outer_tension / self.outer_radius

    @property
    def lame_lambda(self) -> float:
        """Lame's lambda = 2 mu nu/(1 - 2 nu) in Pa."""
        return 2.0 * self.shear_modulus * self.poisson_ratio / (1.0 - 2.0 * self.poisson_ratio)

    def inviscid(self) -> BubbleShell:
        """The same bubble without shell or liquid viscosity."""
        return dataclasses.replace(self, shell_viscosity=0.0, liquid_viscosity=0.0)


def _moduli(bubble: BubbleShell, omega: complex) -> tuple[complex, complex]:
    """(lambda*, mu*) of the Kelvin-Voigt shell at angular frequency omega."""
    viscous = 1j * omega * bubble.shell_viscosity
    return bubble.lame_lambda - 2.0 / 3.0 * viscous, bubble.shear_modulus + viscous


def _boundary_matrix(bubble: BubbleShell, omega: complex) -> np.ndarray:
    """Rows: the inner and outer linearised traction conditions applied to (j1(kR), y1(kR))."""
    lam, mu = _moduli(bubble, omega)
    k = omega * cmath.sqrt(bubble.density / (lam + 2.0 * mu))
    a, b = bubble.inner_radius, bubble.outer_radius
    inner_stiffness = 3.0 * bubble.gas_index * bubble.gas_pressure / a - 2.0 * bubble.inner_tension / a**2
    outer_stiffness = (bubble.liquid_density * b * omega**2 - 4j * omega * bubble.liquid_viscosity / b
                       + 2.0 * bubble.outer_tension / b**2)
    rows = []
    for R, stiffness in ((a, inner_stiffness), (b, outer_stiffness)):
        x = k * R
        row = []
        for bessel in (spherical_jn, spherical_yn):
            u = bessel(1, x)
            du = k * bessel(1, x, derivative=True)
            row.append((lam + 2.0 * mu) * du + 2.0 * lam * u / R - stiffness * u)
        rows.append(row)
    return np.array(rows, dtype=complex)


def frequency_determinant(bubble: BubbleShell, omega: complex) -> complex:
    """det of the 2x2 boundary matrix, scaled by k a / mu^2 to stay O(1) as omega -> 0."""
    lam, mu = _moduli(bubble, omega)
    k = omega * cmath.sqrt(bubble.density / (lam + 2.0 * mu))
    return complex(np.linalg.det(_boundary_matrix(bubble, omega))) * k * bubble.inner_radius / bubble.shear_modulus**2


def thin_shell_coefficients(bubble: BubbleShell) -> tuple[float, float, float]:
    """(mass, damping, stiffness) per unit area of the thin-shell oscillator m u_tt + c u_t + s u = 0 (SI)."""
    R = 0.5 * (bubble.inner_radius + bubble.outer_radius)
    h = bubble.outer_radius - bubble.inner_radius
    q = (1.0 + bubble.poisson_ratio) / (1.0 - bubble.poisson_ratio)
    mass = bubble.liquid_density * R + bubble.density * h
    damping = 4.0 * bubble.liquid_viscosity / R + 4.0 * bubble.shell_viscosity * h * q**2 / (3.0 * R**2)
    stiffness = (3.0 * bubble.gas_index * bubble.gas_pressure / R
                 - 2.0 * (bubble.inner_tension + bubble.outer_tension) / R**2
                 + 4.0 * bubble.shear_modulus * q * h / R**2)
    return mass, damping, stiffness


def thin_shell_frequency(bubble: BubbleShell) -> complex:
    """Complex angular frequency w_r + i delta (rad/s) of the thin-shell oscillator, under-damped branch."""
    mass, damping, stiffness = thin_shell_coefficients(bubble)
    delta = damping / (2.0 * mass)
    return cmath.sqrt(stiffness / mass - delta**2) + 1j * delta


def breathing_frequency(bubble: BubbleShell) -> complex:
    """The exact breathing root w_r + i delta (rad/s): the lowest root of frequency_determinant.

    The inviscid root is real: bracketed by a scan from 0.02 to 5 times the
    thin-shell estimate (stopping short of the first thickness mode) and
    refined by brentq.  With viscosity, Newton's method in the complex plane
    (secant steps) starts from it.
    """
    inviscid = bubble.inviscid()
    estimate = abs(thin_shell_frequency(inviscid))
    lam, mu = bubble.lame_lambda, bubble.shear_modulus
    thickness_mode = math.pi * math.sqrt((lam + 2.0 * mu) / bubble.density) / (bubble.outer_radius - bubble.inner_radius)
    grid = np.linspace(0.02 * estimate, min(5.0 * estimate, 0.5 * thickness_mode), _SCAN_POINTS)

    def real_det(w: float) -> float:
        return frequency_determinant(inviscid, w).real

    values = np.array([real_det(w) for w in grid])
    sign_change = np.nonzero(np.sign(values[1:]) != np.sign(values[:-1]))[0]
    if sign_change.size == 0:
        raise ValueError("no breathing root between 0.02 and 5 times the thin-shell estimate: the shell is "
                         "unstable (surface tension beats the gas and shell stiffness) or too soft through its thickness")
    i = int(sign_change[0])
    root = brentq(real_det, grid[i], grid[i + 1], xtol=1e-15 * grid[i], rtol=4.0 * np.finfo(float).eps)
    if bubble == inviscid:
        return complex(root)
    return _complex_root(lambda w: frequency_determinant(bubble, w), complex(root, thin_shell_frequency(bubble).imag))


def _complex_root(func, start: complex, tol: float = 1e-13, max_iter: int = 100) -> complex:
    """A root of the analytic func near start, by secant iterations in the complex plane."""
    w0, w1 = start, start * (1.0 + 1e-4)
    f0, f1 = func(w0), func(w1)
    for _ in range(max_iter):
        if f1 == f0:
            break
        w0, w1, f0 = w1, w1 - f1 * (w1 - w0) / (f1 - f0), f1
        f1 = func(w1)
        if abs(w1 - w0) <= tol * abs(w1):
            return w1
    raise ValueError(f"complex breathing root did not converge from {start}")


def forced_response(bubble: BubbleShell, omega: float, amplitude: float) -> tuple[complex, complex]:
    """Complex amplitudes (u(a), u(b)) in m of the steady response to a far-field pressure P_A e^{i w t} (Pa).

    A positive far-field pressure compresses: at low frequency u < 0."""
    matrix = _boundary_matrix(bubble, omega)
    coeffs = np.linalg.solve(matrix, np.array([0.0, -amplitude], dtype=complex))
    lam, mu = _moduli(bubble, omega)
    k = omega * cmath.sqrt(bubble.density / (lam + 2.0 * mu))
    return tuple(complex(coeffs[0] * spherical_jn(1, k * R) + coeffs[1] * spherical_yn(1, k * R))
                 for R in (bubble.inner_radius, bubble.outer_radius))
