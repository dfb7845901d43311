"""Volumes bounded by the deformed faces, and the load vector of a unit follower pressure.

The volume-coupled effects (gas, liquid) depend on a global quantity, the
volume a face encloses; these are the UFL pieces they share. ``copies`` is
the number of sectors that make the whole shell (8 for an octant, 1 for the
full shell): the symmetry planes pass through the centre, so they add
nothing to the flux x . n that gives the volume.
"""

from __future__ import annotations

import ufl

from forms.context import FormContext


def current_normal(ctx: FormContext):
    """cof(F) N = J F^-T N: the current area-weighted normal per reference area."""
    F = ctx.F
    return ufl.det(F) * ufl.inv(F).T * ctx.N


def enclosed_volume(ctx: FormContext, group: str, copies: int, deformed: bool = True) -> ufl.Form:
    """Volume enclosed by the face ``group`` (units R_I^3), whole shell; deformed or reference.

    (1/3) int x . n da over the face, with n pointing away from the centre:
    the reference normal of the outer face does, that of the inner face
    points into the cavity, hence the sign."""
    X = ufl.SpatialCoordinate(ctx.u.function_space.mesh)
    sign = -1.0 if group == "inner" else 1.0
    flux = ufl.dot(X + ctx.u, current_normal(ctx)) if deformed else ufl.dot(X, ctx.N)
    return sign * copies / 3.0 * flux * ctx.ds_group(group)


def unit_pressure_load(ctx: FormContext, group: str) -> ufl.Form:
    """int cof(F) N . v dA over ``group``: the residual of a unit follower pressure on the face.

    It is also d(enclosed volume)/du per sector copy (with the sign of enclosed_volume)."""
    return ufl.dot(current_normal(ctx), ctx.v) * ctx.ds_group(group)


def weighted_pressure_load(ctx: FormContext, group: str, weight, deformed: bool = True) -> ufl.Form:
    """int w cof(F) N . v dA over ``group``: the load of a follower pressure distributed as the scalar field w
    (``deformed=False``: int w N . v dA, on the reference face)."""
    return weight * ufl.dot(current_normal(ctx) if deformed else ctx.N, ctx.v) * ctx.ds_group(group)
