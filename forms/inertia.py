"""Inertia as a term: present only in dynamic studies, so a quasistatic scene never builds a mass form."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from forms.context import FormContext


@dataclass(frozen=True)
class Inertia:
    """rho_0 u_tt . v over the reference volume.

    ``acceleration`` is a Function holding u_tt. With time in units of
    gamma = sqrt(rho_0 R_I^2 / mu) the nondimensional density is 1;
    ``density`` scales it for shells whose density differs from the scale's.
    """

    acceleration: object  # dolfinx.fem.Function
    density: float = 1.0
    #: Its Jacobian, the mass matrix times the acceleration's shift, is symmetric.
    symmetric_tangent = True

    def residual(self, ctx: FormContext) -> ufl.Form:
        return self.density * ufl.dot(self.acceleration, ctx.v) * ctx.dx

    def kinetic_energy(self, ctx: FormContext, velocity) -> ufl.Form:
        """1/2 rho_0 |u_t|^2 integrated over the reference volume."""
        return 0.5 * self.density * ufl.dot(velocity, velocity) * ctx.dx
