"""A small shape imperfection of the shell: a radial Legendre perturbation of the mesh.

Every geometry node X (of the cell geometry, curved cells included) is moved
radially to X (1 + w(X) / |X|), w = amplitude P_n(cos Theta), Theta the polar
angle from +z: the whole wall is offset by the same w, so the thickness is
kept and the mid-surface is no longer a sphere. Points on the z axis and in
the coordinate planes stay there (an octant keeps its symmetry planes; for
even n it also keeps the symmetry about z = 0, which an octant needs).
"""

from __future__ import annotations

import numpy as np
from scipy.special import eval_legendre


def legendre_offset(points: np.ndarray, amplitude: float, degree: int) -> np.ndarray:
    """Radial offset amplitude P_n(cos Theta) at ``points`` (N x 3), in the points' length unit."""
    radius = np.linalg.norm(points, axis=1)
    return amplitude * eval_legendre(degree, points[:, 2] / radius)


def perturb_mesh(mesh, amplitude: float, degree: int) -> None:
    """Move every geometry node of ``mesh`` radially by ``legendre_offset`` (amplitude in units of R_I), in place.

    Each rank moves its own nodes, ghosts included, by the same function of the
    coordinates, so the distributed geometry stays consistent."""
    x = mesh.geometry.x
    radius = np.linalg.norm(x, axis=1)
    x *= (1.0 + legendre_offset(x, amplitude, degree) / radius)[:, None]
