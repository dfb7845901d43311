"""The thesis's compressible neo-Hookean shell (eq. 2.54) and its stresses.

Stresses are in units of the shear modulus mu:
    W/mu = 1/2 (tr(F F^T) - 3) + 1/(2 beta) (J^(-2 beta) - 1),  beta = nu/(1 - 2 nu).
"""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from forms.context import FormContext


@dataclass(frozen=True)
class NeoHookean:
    """Compressible neo-Hookean energy with Blatz's volumetric term (2.54)."""

    beta: float
    #: The residual is the derivative of an energy: its Jacobian (the energy's Hessian) is symmetric.
    symmetric_tangent = True

    def strain_energy(self, F):
        """W/mu as a UFL expression of the deformation gradient."""
        J = ufl.det(F)
        if self.beta == 0.0:  # nu = 0: the limit of (J^(-2 beta) - 1) / (2 beta) is -ln J
            volumetric = -ufl.ln(J)
        else:
            volumetric = (J ** (-2 * self.beta) - 1) / (2 * self.beta)
        return 0.5 * (ufl.tr(F * F.T) - 3) + volumetric

    def first_piola(self, F):
        """P/mu = dW/dF, by differentiation of the energy (2.61)."""
        F = ufl.variable(F)
        return ufl.diff(self.strain_energy(F), F)

    def cauchy(self, F):
        """tau/mu = J^-1 P F^T (2.89-2.92)."""
        return self.first_piola(F) * F.T / ufl.det(F)

    def residual(self, ctx: FormContext) -> ufl.Form:
        """Internal virtual work, int P : Grad v dX."""
        return ufl.inner(self.first_piola(ctx.F), ufl.grad(ctx.v)) * ctx.dx
