"""Closed forms for the incompressible neo-Hookean thick sphere: the nu -> 1/2 limit of the shell.

Lengths in R_I, stresses in mu, time in gamma = sqrt(rho_0 R_I^2 / mu).

Inflation (derived here): incompressibility makes r^3 - R^3 = lam_a^3 - 1,
lam_a = r(1) the inner stretch, and the hoop stretch lam = r/R obeys
dr/r = -d lam / (lam (lam^3 - 1)). The radial equilibrium
d tau_rr/dr = 2 (tau_tt - tau_rr)/r with tau_tt - tau_rr = lam^2 - lam^-4,
tau_rr = -p on the inner face and 0 on the outer, integrates to

    p/mu = (2/lam_b + 1/(2 lam_b^4)) - (2/lam_a + 1/(2 lam_a^4)),
    lam_b = r(Y_O)/Y_O,  r(Y_O) = (Y_O^3 + lam_a^3 - 1)^(1/3).

Breathing (linear, derived here): u = U/R^2 is the only incompressible radial
field; its kinetic energy 2 pi U_t^2 (1 - 1/Y_O) and strain energy
8 pi U^2 (1 - Y_O^-3) give

    omega^2 = 4 (1 - Y_O^-3) / (1 - Y_O^-1).

The compressible references (workbench.references.radial, .breathing) must
approach both as nu -> 1/2.
"""

from __future__ import annotations

import math

from scipy.optimize import brentq

#: The inner stretch is searched up to this value (the limit point of a thin shell is near 1.38).
_MAX_STRETCH = 20.0


def _check(outer_ratio: float) -> None:
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio Y_O = R_O/R_I must exceed 1, got {outer_ratio}")


def outer_radius(inner_stretch: float, outer_ratio: float) -> float:
    """Current outer radius r(Y_O)/R_I for an inner stretch r(1) (volume conserved)."""
    return (outer_ratio ** 3 + inner_stretch ** 3 - 1.0) ** (1.0 / 3.0)


def inflation_pressure(inner_stretch: float, outer_ratio: float) -> float:
    """p/mu holding the incompressible sphere at inner stretch r(1)/R_I."""
    _check(outer_ratio)

    def potential(lam: float) -> float:
        return 2.0 / lam + 0.5 / lam ** 4

    return potential(outer_radius(inner_stretch, outer_ratio) / outer_ratio) - potential(inner_stretch)


def inflation(p_hat: float, outer_ratio: float) -> tuple[float, float]:
    """(inner, outer) radial displacements (r - R)/R_I under p/mu = p_hat, on the stable (pre-limit) branch.

    The stretch is stepped by 1 % from 1 until the pressure passes p_hat
    (raising if the pressure falls first: p_hat above the limit pressure) and
    the root is refined by brentq.
    """
    if not p_hat > 0.0:
        raise ValueError(f"p_hat must be positive, got {p_hat}")
    low, stretch = 1.0, 1.01
    while inflation_pressure(stretch, outer_ratio) < p_hat:
        if inflation_pressure(stretch, outer_ratio) < inflation_pressure(low, outer_ratio) or stretch > _MAX_STRETCH:
            raise ValueError(f"p_hat = {p_hat} is above the limit pressure of the incompressible sphere Y_O = {outer_ratio}")
        low, stretch = stretch, stretch * 1.01
    inner = brentq(lambda lam: inflation_pressure(lam, outer_ratio) - p_hat, low, stretch, xtol=1e-15, rtol=1e-15)
    return inner - 1.0, outer_radius(inner, outer_ratio) - outer_ratio


def breathing_frequency(outer_ratio: float) -> float:
    """Linear breathing frequency omega (units 1/gamma) of the incompressible sphere."""
    _check(outer_ratio)
    return math.sqrt(4.0 * (1.0 - outer_ratio ** -3) / (1.0 - 1.0 / outer_ratio))
