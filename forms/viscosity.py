"""Kelvin-Voigt viscosity of the shell: the ``shell_viscosity`` effect."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from forms.context import FormContext


@dataclass(frozen=True)
class ShellViscosity:
    """Viscous Cauchy stress 2 eta_s dev(D), D = sym(Grad u_t F^-1), added to the elastic stress.

    D, the rate of deformation, is objective, so the stress is frame
    indifferent at finite strain. ``viscosity`` is eta_s/(mu gamma); the
    nominal stress J sigma F^-T enters the virtual work over the reference.
    """

    viscosity: float
    velocity: object  # dolfinx Function u_t

    def residual(self, ctx: FormContext) -> ufl.Form:
        F = ctx.F
        D = ufl.sym(ufl.grad(self.velocity) * ufl.inv(F))
        sigma = 2.0 * self.viscosity * ufl.dev(D)
        nominal = ufl.det(F) * sigma * ufl.inv(F).T
        return ufl.inner(nominal, ufl.grad(ctx.v)) * ctx.dx
