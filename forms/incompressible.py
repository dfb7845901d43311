"""The thesis's neo-Hookean shell (2.54) in a mixed displacement-pressure form, for nu near 1/2.

The volumetric energy U(J) = (J^(-2 beta) - 1)/(2 beta) is replaced by its
Legendre transform in the pressure-like unknown q = -U'(J) = J^(-2 beta - 1)
(q = 1 in the stress-free state), written as q = exp(s) so that every real s
is admissible:

    Pi(u, s) = int 1/2 (tr(F F^T) - 3) - e^s J + (1 + 1/(2 beta)) e^(a s) - 1/(2 beta) dX,
    a = 2 beta / (2 beta + 1).

Stationarity in s gives J = exp(-s/(2 beta + 1)), i.e. q = J^(-2 beta - 1),
and eliminating s gives back the thesis energy, so the two forms have the
same solutions; stationarity in u gives P/mu = F - e^s J F^-T. No power of J
is ever evaluated: the only exponentials are of s (overflowing only for a
mean stress of e^700 mu) and of -s/(2 beta + 1), so no Newton iterate can
overflow however far J strays, and beta -> infinity is the incompressible
limit Pi = int 1/2 (I1 - 3) - e^s (J - 1) with a finite, well-posed pressure.
Stresses are in units of mu, lengths in R_I.
"""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from forms.context import FormContext


@dataclass(frozen=True)
class MixedNeoHookean:
    """The energy (2.54) with the pressure as its own field: ``s`` (a Function), ``q`` its test function."""

    beta: float
    s: object  # dolfinx.fem.Function, log of the pressure-like unknown q = J^(-2 beta - 1)
    q: object  # ufl.TestFunction of the pressure space

    @property
    def _a(self) -> float:
        return 2 * self.beta / (2 * self.beta + 1)

    def volume_ratio(self):
        """The J the pressure prescribes, exp(-s/(2 beta + 1)) (equal to det F at a solution)."""
        return ufl.exp(-self.s / (2 * self.beta + 1))

    def strain_energy(self, F):
        """The mixed energy density Pi/mu at (F, s); equal to W/mu of (2.54) at a solution."""
        J = ufl.det(F)
        return (0.5 * (ufl.tr(F * F.T) - 3) - ufl.exp(self.s) * J
                + (1 + 1 / (2 * self.beta)) * ufl.exp(self._a * self.s) - 1 / (2 * self.beta))

    def first_piola(self, F):
        """P/mu = F - e^s J F^-T."""
        return F - ufl.exp(self.s) * ufl.det(F) * ufl.inv(F).T

    def cauchy(self, F):
        """tau/mu = J^-1 P F^T."""
        return self.first_piola(F) * F.T / ufl.det(F)

    def residual(self, ctx: FormContext) -> ufl.Form:
        """Internal virtual work int P : Grad v dX (the displacement equation)."""
        return ufl.inner(self.first_piola(ctx.F), ufl.grad(ctx.v)) * ctx.dx

    def constraint(self, ctx: FormContext) -> ufl.Form:
        """The pressure equation dPi/ds [q] = int (e^(a s) - e^s J) q dX = 0, i.e. J = exp(-s/(2 beta + 1))."""
        return (ufl.exp(self._a * self.s) - ufl.exp(self.s) * ufl.det(ctx.F)) * self.q * ctx.dx
