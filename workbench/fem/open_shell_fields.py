"""The open shell in the thesis's variables (chapter 3): spherical components along a meridian.

Reference position X = R (sin Theta cos phi, sin Theta sin phi, cos Theta),
current x = X + u = r e_r. The basis is that of the current position:
e_r = x / |x|, e_phi = (-sin phi, cos phi, 0) with phi the reference azimuth
(axisymmetry keeps x in the meridian plane of X), e_theta = e_phi x e_r.
theta = atan2(|x_perp|, x_z) is the current polar angle, the thesis's
theta(R, Theta). Stresses are Cauchy, in units of mu; lengths in R_I.
"""

from __future__ import annotations

import numpy as np
import ufl

from forms.material import NeoHookean
from workbench.fem import compat
from workbench.fem.discretisation import Discretisation
from workbench.fem.fields import FieldWriter

#: Column names of the meridian table, in order.
COLUMNS = ("R", "Theta", "r", "theta", "tau_rr", "tau_thth", "tau_phph", "tau_rth")


def polar_angle(x):
    """Polar angle from +z of a position, in [0, pi], finite on the axis."""
    return ufl.atan_2(ufl.sqrt(x[0] ** 2 + x[1] ** 2), x[2])


def spherical_stresses(disc: Discretisation, material: NeoHookean) -> dict:
    """UFL tau_rr, tau_thth, tau_phph, tau_rth (units of mu) in the current spherical basis."""
    X = ufl.SpatialCoordinate(disc.shell.mesh)
    x = X + disc.u
    e_r = x / ufl.sqrt(ufl.dot(x, x))
    phi = ufl.atan_2(X[1], X[0])
    e_phi = ufl.as_vector((-ufl.sin(phi), ufl.cos(phi), 0.0))
    e_theta = ufl.cross(e_phi, e_r)
    tau = material.cauchy(disc.ctx.F)
    return {
        "tau_rr": ufl.dot(e_r, tau * e_r),
        "tau_thth": ufl.dot(e_theta, tau * e_theta),
        "tau_phph": ufl.dot(e_phi, tau * e_phi),
        "tau_rth": ufl.dot(e_r, tau * e_theta),
    }


class OpenShellFields(FieldWriter):
    """The FieldWriter's fields plus the spherical stress components and theta - Theta, for ParaView."""

    def __init__(self, disc: Discretisation, material: NeoHookean, directory, name: str = "fields"):
        super().__init__(disc, material, directory, name)
        mesh = disc.shell.mesh
        scalar = compat.scalar_space(mesh, "Lagrange", compat.mesh_geometry_degree(mesh))
        X = ufl.SpatialCoordinate(mesh)
        extra = {f"cauchy_{key[4:]}_over_mu": expr for key, expr in spherical_stresses(disc, material).items()}
        extra["theta_minus_Theta"] = polar_angle(X + disc.u) - polar_angle(X)
        self._targets += [(compat.function(scalar, name), compat.interpolation_expression(expr, scalar))
                          for name, expr in extra.items()]

    def meridian(self, functions: list) -> np.ndarray | None:
        """COLUMNS at the field nodes on the meridian plane y = 0 (x >= 0), sorted by Theta, on rank 0 (None elsewhere)."""
        displacement, _, _, _, tau_rr, tau_thth, tau_phph, tau_rth, _ = functions
        space = tau_rr.function_space
        owned = space.dofmap.index_map.size_local
        X = space.tabulate_dof_coordinates()[:owned]
        on_plane = np.abs(X[:, 1]) < 1e-10
        X = X[on_plane]
        x = X + displacement.x.array.reshape(-1, 3)[:owned][on_plane]
        local = np.column_stack([
            np.linalg.norm(X, axis=1), np.arctan2(X[:, 0], X[:, 2]),
            np.linalg.norm(x, axis=1), np.arctan2(x[:, 0], x[:, 2]),
            *(f.x.array[:owned][on_plane] for f in (tau_rr, tau_thth, tau_phph, tau_rth)),
        ])
        parts = self.disc.comm.gather(local, root=0)
        if self.disc.comm.rank != 0:
            return None
        table = np.concatenate(parts)
        return table[np.lexsort((table[:, 0], table[:, 1]))]
