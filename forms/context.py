"""What every term needs to build its contribution, and the sum of terms."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Protocol

import ufl


@dataclass(frozen=True)
class FormContext:
    """Unknown, test function and measures of one discretised shell.

    Lengths are in units of R_I and stresses in units of mu throughout.
    ``ds`` carries the facet groups of ``geometry.shell.GROUPS``.
    """

    u: object  # dolfinx.fem.Function, displacement
    v: object  # ufl.TestFunction
    dx: ufl.Measure
    ds: ufl.Measure
    groups: dict

    @property
    def F(self):
        """Deformation gradient I + Grad u."""
        return ufl.Identity(3) + ufl.grad(self.u)

    @property
    def N(self):
        """Outward unit normal of the reference configuration."""
        return ufl.FacetNormal(self.u.function_space.mesh)

    def ds_group(self, name: str) -> ufl.Measure:
        return self.ds(self.groups[name])


class Term(Protocol):
    """A load or effect: its residual contribution, or None when it adds nothing."""

    def residual(self, ctx: FormContext) -> ufl.Form | None: ...


def residual(terms: Iterable[Term], ctx: FormContext) -> ufl.Form:
    """Sum of the declared terms' residuals; raises if nothing contributes."""
    forms = [form for form in (term.residual(ctx) for term in terms) if form is not None]
    if not forms:
        raise ValueError("the scene declares no term that contributes to the residual")
    return sum(forms[1:], forms[0])


def term_names(terms: Iterable[Term]) -> list[str]:
    """The terms' class names, with the face for the face terms (e.g. ``FollowerPressure(inner)``)."""
    return [type(t).__name__ + (f"({t.group})" if hasattr(t, "group") else "") for t in terms]
