"""Surface tension of a face: the ``surface_tension`` effect."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from forms.context import FormContext
from forms.volume import current_normal


@dataclass(frozen=True)
class SurfaceTension:
    """Surface energy gamma |cof(F) N| dA of the deformed face ``group`` (gamma in units of mu R_I).

    Its variation is the Laplace pressure 2 gamma/r of a sphere, exactly; no
    pressure is prescribed."""

    group: str
    tension: object  # dolfinx Constant: gamma/(mu R_I)

    def energy(self, ctx: FormContext) -> ufl.Form:
        n = current_normal(ctx)
        return self.tension * ufl.sqrt(ufl.dot(n, n)) * ctx.ds_group(self.group)

    def residual(self, ctx: FormContext) -> ufl.Form:
        return ufl.derivative(self.energy(ctx), ctx.u, ctx.v)
