"""Initial states of a 3D run: a radially symmetric state of the 1D radial grid laid on the shell's mesh, and a
declared shape noise (every degree seeded at a given amplitude) to add to it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from workbench.fem import compat
from workbench.post.modeshapes import real_harmonics
from workbench.references.radial_grid import RadialGrid
from workbench.solvers.dynamics import DynamicsState

#: The seed of the shape noise's random harmonic coefficients: the same noise on every rank and in every run.
NOISE_SEED = 20260101


def radial_field(V, grid: RadialGrid, values: np.ndarray) -> np.ndarray:
    """The owned DOF values on the vector space V of w(X) = u_r(|X|) X / |X|, u_r the grid's field of nodal
    ``values`` (X and w in units of R_I)."""
    field = compat.function(V, "radial")

    def radial(x: np.ndarray) -> np.ndarray:
        r = np.linalg.norm(x, axis=0)
        return grid.values_at(values, r) / r * x

    field.interpolate(radial)
    return field.vector.array.copy()


def radial_start(disc, velocity, grid: RadialGrid, u: np.ndarray, v: np.ndarray, a: np.ndarray,
                 time_step: float) -> DynamicsState:
    """The dynamic state at t = 0 of the radial motion (u, u_t, u_tt) on the grid, laid on ``disc``'s mesh; sets
    disc.u and ``velocity`` (a dolfinx Function) to it."""
    fields = [radial_field(disc.V, grid, x) for x in (u, v, a)]
    for function, owned in zip((disc.u, velocity), fields):
        function.vector.array[:] = owned
        compat.scatter_forward(function)
    return DynamicsState(step=0, time=0.0, time_step=time_step, u=fields[0], v=fields[1], a=fields[2])


def shape_noise(V, amplitude: float, degrees: range) -> np.ndarray:
    """The owned DOF values on V of the radial displacement w(X) = sum_nm c_nm Y_nm(X/|X|) X/|X| (uniform through
    the thickness) of every degree in ``degrees``, each of RMS ``amplitude`` over the sphere (units R_I): the
    coefficients c_n of a degree point in a random direction (NOISE_SEED), with |c_n| = amplitude sqrt(4 pi)."""
    rng = np.random.default_rng(NOISE_SEED)
    coefficients = np.zeros((degrees[-1] + 1) ** 2)
    for n in degrees:
        direction = rng.standard_normal(2 * n + 1)
        coefficients[n * n:(n + 1) ** 2] = amplitude * math.sqrt(4.0 * math.pi) * direction / np.linalg.norm(direction)
    field = compat.function(V, "noise")

    def radial(x: np.ndarray) -> np.ndarray:
        harmonics, _ = real_harmonics(x.T, degrees[-1], with_gradients=False)
        return (harmonics @ coefficients) / np.linalg.norm(x, axis=0) * x

    field.interpolate(radial)
    return field.vector.array.copy()


def add_shape_noise(disc, state: DynamicsState | None, amplitude: float, degrees: range) -> DynamicsState | None:
    """Add the shape noise of ``amplitude`` (R_I) in each of ``degrees`` to disc.u, and to the start ``state`` if
    there is one (a start at rest has none: the run starts from disc.u)."""
    noise = shape_noise(disc.V, amplitude, degrees)
    disc.u.vector.array[:] += noise
    compat.scatter_forward(disc.u)
    return dataclasses.replace(state, u=state.u + noise) if state is not None else None


def zonal_shape(V, grid: RadialGrid, radial: np.ndarray, tangential: np.ndarray, degree: int) -> np.ndarray:
    """The owned DOF values on V of w(X) = U(|X|) Y(X/|X|) X/|X| + W(|X|) grad_1 Y(X/|X|), Y the zonal harmonic of
    ``degree`` about z times sqrt(4 pi) (RMS 1 over the sphere) and grad_1 its gradient on the unit sphere; U, W the
    grid's fields of nodal values ``radial``, ``tangential`` (the shape-stability model's U P_n e_R + V dP_n/dTheta
    e_Theta, X and w in units of R_I)."""
    column = degree * degree + degree
    field = compat.function(V, "shape")

    def shape(x: np.ndarray) -> np.ndarray:
        r = np.linalg.norm(x, axis=0)
        harmonics, gradients = real_harmonics(x.T, degree)
        scale = math.sqrt(4.0 * math.pi)
        return scale * (grid.values_at(radial, r) * harmonics[:, column] / r * x
                        + grid.values_at(tangential, r) * gradients[:, :, column])

    field.interpolate(shape)
    return field.vector.array.copy()


def add_zonal_shape(disc, velocity, grid: RadialGrid, degree: int, shape: tuple[np.ndarray, np.ndarray],
                    rate: tuple[np.ndarray, np.ndarray], amplitude: float) -> np.ndarray:
    """Add ``amplitude`` (R_I) times the zonal shape of (U, W) nodal values ``shape`` to disc.u (see zonal_shape),
    and set ``velocity`` (a dolfinx Function, at rest before) to the same of ``rate`` (per gamma); returns the
    velocity's owned values, for a start from disc.u."""
    disc.u.vector.array[:] += amplitude * zonal_shape(disc.V, grid, *shape, degree)
    rates = amplitude * zonal_shape(disc.V, grid, *rate, degree)
    velocity.vector.array[:] = rates
    for function in (disc.u, velocity):
        compat.scatter_forward(function)
    return rates
