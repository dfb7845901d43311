"""The liquid-crystal shell Rayleigh-Plesset model (thesis ch. 4, appendix A), SI units, no PETSc.

A thin incompressible shell R_1 <= r <= R_2 of a nematic/smectic-A liquid
crystal (director radial, Leslie combination alpha = 4/3 (alpha_1 + alpha_5 +
alpha_6), splay constant K_1) holds a polytropic gas and sits in a Newtonian
liquid (rho_L, mu_L) at ambient pressure P_0, driven by P_A sin(omega t).
Shell incompressibility (4.14): R_2^3 - R_1^3 = R_o2^3 - R_o1^3. The motion
obeys (4.44),

    R_1 R_1'' (1 - b R_1/R_2) + R_1'^2 (3/2 - b (4 R_1 R_2^3 - R_1^4)/(2 R_2^4))
      = [P_g (R_o1/R_1)^(3 kappa) - 2 gamma_1/R_1 - 2 gamma_2/R_2 - P_0 - P_A sin(omega t)
         - a_eff (R_1'/R_1 - R_2'/R_2) + s_K 4 K_1 (1/R_1^2 - 1/R_2^2) - 4 mu_L R_2'/R_2] / rho_S,

b = (rho_S - rho_L)/rho_S, P_g the equilibrium gas pressure (A.17) with the
same sign of the K_1 term, so R_1 = R_o1 at rest is an equilibrium:

    P_g = P_0 + 2 gamma_1/R_o1 + 2 gamma_2/R_o2 - s_K 4 K_1 (1/R_o1^2 - 1/R_o2^2).

Two variants (``equation``):

- ``thesis``: (4.44) as printed: a_eff = alpha, s_K = -1.
- ``corrected``: a_eff = alpha + 2 alpha_4, s_K = +1. The Leslie stress
  (4.1) has tau_rr = (alpha_1 + alpha_4 + alpha_5 + alpha_6) dv/dr; the
  isotropic alpha_4 part is divergence free (the thesis shows it) but its
  interface stress tau_rr(R_1) - tau_rr(R_2) = -2 alpha_4 (R_1'/R_1 -
  R_2'/R_2) enters (4.38)-(4.40) and is dropped in (4.43) (for a Newtonian
  shell alpha_4 = 2 mu_s, which gives Church's 4 mu_s term). The splay
  stress integrates to +4 K_1 (1/R_1^2 - 1/R_2^2) in (4.34)-(4.35) but enters
  (4.43) with a minus sign; the splay energy 16 pi K_1 (R_2 - R_1) falls as
  the bubble grows (the shell thins), so it pushes outward: the plus sign of
  (4.35) is the one that conserves energy.

Linearising R_1 = R_o1 (1 + x), R_2 = R_o2 (1 + (R_o1/R_o2)^3 x) gives
(4.49)-(4.50): x'' + 2 gamma_d x' + omega_0^2 x = -P_A sin(omega t) / m
with m = rho_S R_o1^2 (1 - b R_o1/R_o2) (the minus sign of (4.49); (4.50)
prints +P(t)), gamma_d from (4.51), omega_0 from (4.53)-(4.55).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

EQUATIONS = ("thesis", "corrected")

#: A radius, velocity or time: a float, a complex (complex-step differentiation) or an array of them.
Value = float | complex | np.ndarray


@dataclasses.dataclass(frozen=True)
class LCShell:
    """Parameters of the model, SI units (radii at rest)."""

    inner_radius: float  # R_o1, m
    outer_radius: float  # R_o2, m
    shell_density: float  # rho_S, kg/m^3
    leslie_viscosity: float  # alpha = 4/3 (alpha_1 + alpha_5 + alpha_6), Pa s
    splay_constant: float  # K_1, N
    polytropic_index: float  # kappa, 1
    ambient_pressure: float  # P_0, Pa
    liquid_density: float  # rho_L, kg/m^3
    liquid_viscosity: float = 0.0  # mu_L, Pa s
    inner_tension: float = 0.0  # gamma_1, N/m
    outer_tension: float = 0.0  # gamma_2, N/m
    amplitude: float = 0.0  # P_A, Pa
    frequency: float = 0.0  # f, Hz
    isotropic_viscosity: float = 0.0  # alpha_4, Pa s (corrected equation only)
    equation: str = "thesis"

    def __post_init__(self) -> None:
        if self.equation not in EQUATIONS:
            raise ValueError(f"equation must be one of {EQUATIONS}, got {self.equation!r}")
        if not 0.0 < self.inner_radius < self.outer_radius:
            raise ValueError(f"need 0 < inner_radius < outer_radius, got {self.inner_radius}, {self.outer_radius}")

    @property
    def splay_sign(self) -> float:
        """s_K: -1 as printed in (4.43)-(4.44), +1 as in (4.35)."""
        return -1.0 if self.equation == "thesis" else 1.0

    @property
    def shell_viscosity(self) -> float:
        """a_eff in Pa s: alpha (thesis), alpha + 2 alpha_4 (corrected)."""
        return self.leslie_viscosity + (2.0 * self.isotropic_viscosity if self.equation == "corrected" else 0.0)

    @property
    def density_contrast(self) -> float:
        """b = (rho_S - rho_L)/rho_S, 1."""
        return (self.shell_density - self.liquid_density) / self.shell_density

    @property
    def angular_frequency(self) -> float:
        """omega = 2 pi f of the forcing, rad/s."""
        return 2.0 * math.pi * self.frequency


def outer_radius(p: LCShell, r1: Value) -> Value:
    """R_2 from R_1 by shell incompressibility (4.14), m (real or complex R_1)."""
    return (r1**3 + p.outer_radius**3 - p.inner_radius**3) ** (1.0 / 3.0)


def splay_pressure(p: LCShell, r1: Value, r2: Value) -> Value:
    """s_K 4 K_1 (1/R_1^2 - 1/R_2^2), Pa: the splay stress across the shell, positive outward."""
    return p.splay_sign * 4.0 * p.splay_constant * (1.0 / r1**2 - 1.0 / r2**2)


def equilibrium_gas_pressure(p: LCShell) -> float:
    """P_g of (A.17) with this variant's splay sign, Pa: the gas pressure that holds R_1 = R_o1 at rest."""
    a, b = p.inner_radius, p.outer_radius
    return (p.ambient_pressure + 2.0 * p.inner_tension / a + 2.0 * p.outer_tension / b
            - splay_pressure(p, a, b))


def gas_pressure(p: LCShell, r1: Value) -> Value:
    """Polytropic gas pressure (A.15) at inner radius R_1, Pa."""
    return equilibrium_gas_pressure(p) * (p.inner_radius / r1) ** (3.0 * p.polytropic_index)


def forcing(p: LCShell, t: Value) -> Value:
    """P_A sin(omega t), Pa."""
    return p.amplitude * np.sin(p.angular_frequency * t)


def acceleration(p: LCShell, t: Value, r1: Value, v1: Value) -> Value:
    """R_1'' in m/s^2 from (4.44) at time t, inner radius R_1 (m), velocity R_1' (m/s); complex-step safe."""
    r2 = outer_radius(p, r1)
    v2 = r1**2 * v1 / r2**2
    b = p.density_contrast
    pressure = (gas_pressure(p, r1) - 2.0 * p.inner_tension / r1 - 2.0 * p.outer_tension / r2
                - p.ambient_pressure - forcing(p, t))
    stress = (pressure - p.shell_viscosity * (v1 / r1 - v2 / r2) + splay_pressure(p, r1, r2)
              - 4.0 * p.liquid_viscosity * v2 / r2)
    convective = v1**2 * (1.5 - b * (4.0 * r1 * r2**3 - r1**4) / (2.0 * r2**4))
    return (stress / p.shell_density - convective) / (r1 * (1.0 - b * r1 / r2))


def rhs(p: LCShell, t: float, y: np.ndarray) -> np.ndarray:
    """d/dt (R_1, R_1') = (R_1', R_1''): the first-order form of (4.44)."""
    return np.array([y[1], acceleration(p, t, y[0], y[1])])


def rhs_jacobian(p: LCShell, t: float, y: np.ndarray) -> np.ndarray:
    """d rhs / d (R_1, R_1') by complex-step differentiation (exact to rounding, no subtraction)."""
    y = np.asarray(y, dtype=float)
    jac = np.zeros((2, 2))
    for j in range(2):
        h = 1e-30 * max(abs(y[j]), 1e-30)
        shifted = y.astype(complex)
        shifted[j] += 1j * h
        jac[:, j] = rhs(p, t, shifted).imag / h
    return jac


# ------------------------------------------------------------------ linear theory

def modal_mass(p: LCShell) -> float:
    """m = rho_S R_o1^2 (1 - b R_o1/R_o2), kg/m: the coefficient of x'' in (4.49)."""
    return p.shell_density * p.inner_radius**2 * (1.0 - p.density_contrast * p.inner_radius / p.outer_radius)


def damping_coefficient(p: LCShell) -> float:
    """gamma_d of (4.51) with this variant's shell viscosity, 1/s."""
    s3 = (p.inner_radius / p.outer_radius) ** 3
    return (p.shell_viscosity * (1.0 - s3) + 4.0 * p.liquid_viscosity * s3) / (2.0 * modal_mass(p))


def relaxation_time(p: LCShell) -> float:
    """t_relax = 1/gamma_d (4.52), s (infinite without damping)."""
    gamma = damping_coefficient(p)
    return math.inf if gamma == 0.0 else 1.0 / gamma


def stiffness(p: LCShell) -> float:
    """k with omega_0^2 = k/m, Pa: the coefficient of x in the linearised (4.49)."""
    a, b = p.inner_radius, p.outer_radius
    s3 = (a / b) ** 3
    return (3.0 * p.polytropic_index * equilibrium_gas_pressure(p) - 2.0 * p.inner_tension / a
            - 2.0 * p.outer_tension * s3 / b + p.splay_sign * 8.0 * p.splay_constant * (1.0 / a**2 - s3 / b**2))


def natural_angular_frequency(p: LCShell) -> float:
    """omega_0 = sqrt(k/m), rad/s; NaN when k <= 0 (no restoring pressure)."""
    k = stiffness(p)
    return math.sqrt(k / modal_mass(p)) if k > 0 else math.nan


def natural_frequency(p: LCShell) -> float:
    """f_0 = omega_0/(2 pi), Hz."""
    return natural_angular_frequency(p) / (2.0 * math.pi)


def damped_angular_frequency(p: LCShell) -> float:
    """sqrt(omega_0^2 - gamma_d^2), rad/s: the frequency of a linear free decay; NaN if overdamped."""
    disc = natural_angular_frequency(p) ** 2 - damping_coefficient(p) ** 2
    return math.sqrt(disc) if disc > 0 else math.nan


def thesis_natural_frequency(p: LCShell) -> float:
    """(4.53)-(4.55) transcribed literally, Hz (the thesis variant's f_0 by the thesis's own algebra)."""
    a, b, k1, kappa = p.inner_radius, p.outer_radius, p.splay_constant, p.polytropic_index
    g1, g2 = p.inner_tension, p.outer_tension
    n = (3 * kappa * a * b**5 * (p.ambient_pressure + 2 * g1 / a + 2 * g2 / b) - 2 * g1 * b**5 - 2 * g2 * a**4 * b
         + (12 * kappa - 8) * k1 * b**5 / a + 8 * k1 * a**4 - 12 * kappa * k1 * b**3 * a)
    d = p.shell_density * a**3 * b**5 - (p.shell_density - p.liquid_density) * a**4 * b**4
    return math.sqrt(n / d) / (2.0 * math.pi)


def linear_response(p: LCShell, t: np.ndarray, x0: float = 0.0, v0: float = 0.0) -> np.ndarray:
    """x(t) = R_1/R_o1 - 1 of the linear oscillator (4.49) in closed form, from x(0) = x0, x'(0) = v0 (1/s).

    Underdamped only (gamma_d < omega_0): particular solution of the forcing
    -P_A sin(omega t)/m plus the decaying homogeneous part.
    """
    gamma, wd, w = damping_coefficient(p), damped_angular_frequency(p), p.angular_frequency
    if not wd > 0:
        raise ValueError("the linear model is overdamped (gamma_d >= omega_0); no oscillatory closed form")
    w0 = natural_angular_frequency(p)
    phasor = -p.amplitude / modal_mass(p) / complex(w0**2 - w**2, 2.0 * gamma * w) if p.amplitude else 0j
    t = np.asarray(t, dtype=float)
    particular = (phasor * np.exp(1j * w * t)).imag
    c = x0 - phasor.imag
    d = (v0 - w * phasor.real + gamma * c) / wd
    return particular + np.exp(-gamma * t) * (c * np.cos(wd * t) + d * np.sin(wd * t))


def energy(p: LCShell, r1: Value, v1: Value) -> Value:
    """The physical energy, J: kinetic + gas + surface + splay + ambient work.

    T = 2 pi R_1^4 R_1'^2 (rho_S (1/R_1 - 1/R_2) + rho_L/R_2) for v = R_1^2 R_1'/r^2;
    gas P_g V_o^kappa V^(1-kappa)/(kappa - 1) (log form for kappa = 1);
    4 pi (gamma_1 R_1^2 + gamma_2 R_2^2); splay 16 pi K_1 (R_2 - R_1), the
    energy (4.31) K_1 (div n)^2 = 4 K_1/r^2 over the shell; P_0 (4/3) pi R_2^3.
    Unforced inviscid motion of the corrected equation conserves it; the
    thesis's equation does not when K_1 > 0 (its splay force has the wrong sign).
    """
    r2 = outer_radius(p, r1)
    kinetic = 2.0 * math.pi * r1**4 * v1**2 * (p.shell_density * (1.0 / r1 - 1.0 / r2) + p.liquid_density / r2)
    volume, volume_0 = 4.0 / 3.0 * math.pi * r1**3, 4.0 / 3.0 * math.pi * p.inner_radius**3
    pg, kappa = equilibrium_gas_pressure(p), p.polytropic_index
    if kappa == 1.0:
        gas = -pg * volume_0 * np.log(volume / volume_0)
    else:
        gas = pg * volume_0**kappa * volume ** (1.0 - kappa) / (kappa - 1.0)
    surface = 4.0 * math.pi * (p.inner_tension * r1**2 + p.outer_tension * r2**2)
    splay = 16.0 * math.pi * p.splay_constant * (r2 - r1)
    return kinetic + gas + surface + splay + p.ambient_pressure * 4.0 / 3.0 * math.pi * r2**3
