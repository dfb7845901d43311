"""Rim loads of the open shell (thesis 3.70), each its own term on the facet group ``rim``."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from forms.context import FormContext
from forms.loads import FollowerPressure


@dataclass(frozen=True)
class RimTension:
    """Normal Cauchy traction tau_nn = tension on the deformed rim, shear-free (3.70).

    The traction is +tension n on the current rim face (pulling it open), the
    follower pressure -tension: nominal traction tension J F^-T N.
    ``tension`` is a UFL constant in units of mu.
    """

    tension: object  # dolfinx.fem.Constant

    def residual(self, ctx: FormContext) -> ufl.Form:
        return FollowerPressure("rim", -self.tension).residual(ctx)


@dataclass(frozen=True)
class RimNominalTraction:
    """Dead nominal traction P_t(|X|) N on the reference rim.

    With P_t the nominal hoop stress of a spherically symmetric state this is
    P N, the traction the removed cap exerted on the cut (P N = P_t e_Theta).
    ``hoop`` is a scalar Function of the reference position, units of mu.
    """

    hoop: object  # dolfinx.fem.Function

    def residual(self, ctx: FormContext) -> ufl.Form:
        return -self.hoop * ufl.dot(ctx.N, ctx.v) * ctx.ds_group("rim")
