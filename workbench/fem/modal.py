"""The stiffness and mass forms of a modal problem K phi = omega^2 M phi about the current state."""

from __future__ import annotations

import ufl

from forms import residual
from forms.inertia import Inertia
from workbench.fem import compat
from workbench.fem.discretisation import Discretisation


def modal_forms(disc: Discretisation, terms: tuple) -> tuple:
    """(compiled tangent stiffness of ``terms``, compiled mass form, constraints) of a modal problem.

    The mass form is the inertia term's linearisation in the acceleration;
    an octant keeps its symmetry planes, the full shell is left free.
    """
    du = ufl.TrialFunction(disc.V)
    stiffness = ufl.derivative(residual(terms, disc.ctx), disc.u, du)
    acceleration = compat.function(disc.V, "acceleration")
    mass = ufl.derivative(Inertia(acceleration).residual(disc.ctx), acceleration, du)
    bcs = disc.bcs if disc.shell.sector == "octant" else []
    return compat.compile_form(stiffness), compat.compile_form(mass), bcs
