"""An incompressible Newtonian liquid outside the shell: the ``liquid`` effect (and ``ultrasound``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import ufl

from forms.context import FormContext
from forms.volume import enclosed_volume, unit_pressure_load


@dataclass(frozen=True)
class Liquid:
    """The Rayleigh-Plesset wall pressure as a follower pressure on the outer face (units of mu, R_I, gamma).

    p_L = rho_L (R R_tt + 3/2 R_t^2) + 4 mu_L R_t / R + P_inf(t), with R the
    equivalent radius (3 V/(4 pi))^(1/3) of the volume V enclosed by the
    deformed outer face; in terms of V, p_L = rho_L (V_tt/(4 pi R) - R_t^2/2)
    + 4 mu_L R_t/R + P_inf, R_t = V_t/(4 pi R^2). V, V_t and V_tt are global
    scalars assembled from u, u_t, u_tt (V_tt includes the second variation
    of V in the direction u_t). Exact for breathing (radial) motion of an
    incompressible liquid; for non-spherical motion it sees only the volume
    change (no added mass or radiation of the n >= 1 shapes).

    The Jacobian adds the rank-one mass rho_L copies/(4 pi R) b b^T (times
    the integrator's acceleration shift) and damping 4 mu_L copies/(4 pi R^3)
    b b^T (times the velocity shift), b the unit outer pressure load; the
    smaller convective parts are left to Newton.
    """

    density: float  # rho_L / rho_0
    viscosity: float  # mu_L / (mu gamma)
    far_field: Callable[[float], float]  # P_inf(t)/mu, t nondimensional
    copies: int
    velocity: object  # dolfinx Function u_t
    acceleration: object  # dolfinx Function u_tt
    pressure: object  # dolfinx Constant: current p_L/mu

    group = "outer"

    def residual(self, ctx: FormContext) -> ufl.Form:
        return self.pressure * unit_pressure_load(ctx, self.group)

    def scalars(self, ctx: FormContext) -> dict[str, ufl.Form]:
        volume = enclosed_volume(ctx, self.group, self.copies)
        rate = ufl.derivative(volume, ctx.u, self.velocity)
        second = ufl.derivative(volume, ctx.u, self.acceleration) + ufl.derivative(rate, ctx.u, self.velocity)
        return {"outer_volume": volume, "outer_volume_rate": rate, "outer_volume_acceleration": second}

    @staticmethod
    def radius(values: dict[str, float]) -> float:
        """Equivalent radius of the outer face, units R_I."""
        return (3.0 * values["outer_volume"] / (4.0 * math.pi)) ** (1.0 / 3.0)

    @staticmethod
    def motion(values: dict[str, float]) -> tuple[float, float, float]:
        """(R, R_t, R_tt) of the outer face's equivalent sphere from V, V_t, V_tt (V = 4/3 pi R^3)."""
        R = Liquid.radius(values)
        R_t = values["outer_volume_rate"] / (4.0 * math.pi * R**2)
        return R, R_t, (values["outer_volume_acceleration"] / (4.0 * math.pi * R) - 2.0 * R_t**2) / R

    def wall_pressure(self, values: dict[str, float], time: float) -> float:
        """p_L/mu at the wall from V, V_t, V_tt."""
        R, R_t, R_tt = self.motion(values)
        inertial = self.density * (R * R_tt + 1.5 * R_t**2)
        return inertial + 4.0 * self.viscosity * R_t / R + self.far_field(time)

    def update(self, values: dict[str, float], time: float) -> None:
        self.pressure.value = self.wall_pressure(values, time)

    def stiffness_rank_one(self, values: dict[str, float]) -> list[tuple[float, str]]:
        return []

    def damping_rank_one(self, values: dict[str, float]) -> list[tuple[float, str]]:
        R = self.radius(values)
        return [(4.0 * self.viscosity * self.copies / (4.0 * math.pi * R**3), self.group)] if self.viscosity else []

    def mass_rank_one(self, values: dict[str, float]) -> list[tuple[float, str]]:
        return [(self.density * self.copies / (4.0 * math.pi * self.radius(values)), self.group)]
