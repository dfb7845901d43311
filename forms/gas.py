"""A polytropic gas filling the cavity: the ``gas`` effect."""

from __future__ import annotations

import math
from dataclasses import dataclass

import ufl

from forms.context import FormContext
from forms.volume import enclosed_volume, unit_pressure_load


@dataclass(frozen=True)
class Gas:
    """p_g = P_g0 (V_0/V)^kappa on the inner face, following it (units of mu, lengths R_I).

    V, the current cavity volume, is a global quantity: ``pressure`` is a
    Constant that the solver sets from V before each residual (``update``);
    the exact Jacobian adds the rank-one stiffness c b b^T with
    b = d(residual of a unit inner pressure)/dv and c = kappa p_g copies / V
    (``stiffness_rank_one``), since dV/du = -copies b.
    """

    pressure0: object  # dolfinx Constant: P_g0/mu at the reference cavity volume (ramped by quasistatic studies)
    kappa: float
    volume0: float  # V_0, the whole reference cavity, units R_I^3
    copies: int
    pressure: object  # dolfinx Constant: current p_g/mu

    group = "inner"

    def residual(self, ctx: FormContext) -> ufl.Form:
        return self.pressure * unit_pressure_load(ctx, self.group)

    def scalars(self, ctx: FormContext) -> dict[str, ufl.Form]:
        return {"cavity_volume": enclosed_volume(ctx, self.group, self.copies)}

    def pressure_at(self, volume: float) -> float:
        """p_g/mu at cavity volume V (units R_I^3)."""
        if not volume > 0.0 or not math.isfinite(volume):
            raise FloatingPointError(f"cavity volume {volume:.6g} R_I^3 is not positive: the shell has inverted")
        return float(self.pressure0.value) * (self.volume0 / volume) ** self.kappa

    def update(self, values: dict[str, float], time: float) -> None:
        self.pressure.value = self.pressure_at(values["cavity_volume"])

    def stiffness_rank_one(self, values: dict[str, float]) -> list[tuple[float, str]]:
        volume = values["cavity_volume"]
        return [(self.kappa * self.pressure_at(volume) * self.copies / volume, self.group)]

    def damping_rank_one(self, values: dict[str, float]) -> list[tuple[float, str]]:
        return []

    def mass_rank_one(self, values: dict[str, float]) -> list[tuple[float, str]]:
        return []
