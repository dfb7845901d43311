"""Surface loads, each its own term."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from forms.context import FormContext
from forms.volume import unit_pressure_load


@dataclass(frozen=True)
class FollowerPressure:
    """Pressure p on a face, following the deformation (2.85).

    Cauchy traction -p n on the current face, i.e. nominal traction
    -p J F^-T N on the reference face. ``pressure`` is a UFL constant in
    units of mu, positive pushing on the face (inflating from the cavity).
    """

    group: str
    pressure: object  # dolfinx.fem.Constant

    def residual(self, ctx: FormContext) -> ufl.Form:
        return self.pressure * unit_pressure_load(ctx, self.group)
