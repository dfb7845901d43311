"""Classify a shell's mode shape: rigid, torsional or spheroidal, its degree n and radial participation.

The displacement on the outer face is fitted, by least squares at the face's nodes, with the vector spherical
harmonics up to degree ``MAX_DEGREE``:
    radial      Y_nm e_r,
    spheroidal  grad_s Y_nm          (with the radial part: the spheroidal family),
    toroidal    e_r x grad_s Y_nm    (the torsional family).
The family and degree holding the largest share of the fitted field name the mode. The radial participation is
int (u . e_R)^2 dV / int |u|^2 dV.

The fit is solved in two smaller fits that together are the whole one: the radial columns are normal to the
tangential ones at every point, so the field's radial and tangential parts are fitted apart. An octant's field,
extended to the sphere by its mirror symmetries (mirror_octant), is orthogonal on the mirrored points to every
harmonic of another parity, whose coefficients are then zero: only the mirror-symmetric harmonics are fitted, on
the octant's points. Each fit is solved by its normal equations (the Gram matrix's Cholesky factor, once).

The harmonics and their surface gradients are polynomials in the unit vector (x, y, z): the normalised associated
Legendre functions over sin^m(polar), by their three-term recurrence in z, times Re or Im (x + iy)^m; no angles,
so no pole is special.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import ufl
from scipy.special import sph_harm

from workbench.fem import compat
from workbench.fem.discretisation import Discretisation

MAX_DEGREE = 16


@dataclass(frozen=True)
class ModeClass:
    kind: str  # "rigid", "torsional" or "spheroidal"
    degree: int  # spherical-harmonic degree n
    degree_share: float  # share of the fitted field in that family and degree
    radial_participation: float


def _legendre(m: int, max_degree: int, z: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """q_n^m(z) for n = m..max_degree, the 4 pi-normalised associated Legendre function over (1 - z^2)^(m/2)
    (no Condon-Shortley phase), and dq/dz: two lists of arrays like z."""
    sectoral = 1.0 / math.sqrt(4 * math.pi) * math.prod(math.sqrt((2 * k + 1) / (2 * k)) for k in range(1, m + 1))
    q, dq = [np.full_like(z, sectoral)], [np.zeros_like(z)]
    if max_degree > m:
        factor = math.sqrt(2 * m + 3)
        q.append(factor * z * q[0])
        dq.append(np.full_like(z, factor * sectoral))
    for n in range(m + 2, max_degree + 1):
        a = math.sqrt((4 * n * n - 1) / (n * n - m * m))
        b = math.sqrt(((n - 1) ** 2 - m * m) / (4 * (n - 1) ** 2 - 1))
        dq.append(a * (q[-1] + z * dq[-1] - b * dq[-2]))
        q.append(a * (z * q[-1] - b * q[-2]))
    return q, dq


def _unit(points: np.ndarray) -> np.ndarray:
    return points / np.linalg.norm(points, axis=1)[:, None]


def real_harmonic(n: int, m: int, points: np.ndarray) -> np.ndarray:
    """Real spherical harmonic Y_nm at the directions of ``points`` (N x 3), by scipy's sph_harm (real_harmonics
    gives them all, to round-off the same, with their gradients)."""
    r = np.linalg.norm(points, axis=1)
    polar = np.arccos(np.clip(points[:, 2] / r, -1.0, 1.0))
    azimuth = np.arctan2(points[:, 1], points[:, 0])
    y = sph_harm(abs(m), n, azimuth, polar)
    if m > 0:
        return np.sqrt(2) * (-1) ** m * y.real
    if m < 0:
        return np.sqrt(2) * (-1) ** m * y.imag
    return y.real


def real_harmonics(points: np.ndarray, max_degree: int = MAX_DEGREE,
                   with_gradients: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Every real_harmonic Y_nm, n <= max_degree, at the directions of ``points`` (N x 3) and its surface gradient on
    the unit sphere: arrays N x K and 3 x N x K, column n^2 + n + m (K = (max_degree + 1)^2); None for the gradients
    without ``with_gradients``. Orthonormal on the unit sphere: sqrt(2) Re Y_n^m for m > 0, sqrt(2) Im Y_n^|m| for
    m < 0, Y_n^m without the Condon-Shortley phase."""
    unit = _unit(points)
    x, y, z = unit.T
    w = x + 1j * y
    count = (max_degree + 1) ** 2
    values = np.empty((len(unit), count))
    gradients = np.empty((3, len(unit), count)) if with_gradients else None
    lower = np.zeros_like(w)  # w^(m-1)
    power = np.ones_like(w)  # w^m
    for m in range(max_degree + 1):
        q, dq = _legendre(m, max_degree, z)
        # grad of q(z) w^m: (q m w^(m-1), i q m w^(m-1), q' w^m); Re and Im give the cos and sin harmonics
        dx, dz = m * lower, power
        parts = [(0, np.real)] if m == 0 else [(m, np.real), (-m, np.imag)]
        scale = 1.0 if m == 0 else math.sqrt(2)
        for k, n in enumerate(range(m, max_degree + 1)):
            for signed, part in parts:
                column = n * n + n + signed
                values[:, column] = scale * q[k] * part(power)
                if gradients is None:
                    continue
                gradients[0, :, column] = scale * q[k] * part(dx)
                gradients[1, :, column] = scale * q[k] * part(1j * dx)
                gradients[2, :, column] = scale * dq[k] * part(dz)
        lower, power = power, power * w
    if gradients is None:
        return values, None
    radial = np.einsum("in,inj->nj", unit.T, gradients)
    gradients -= unit.T[:, :, None] * radial[None]
    return values, gradients


def _symmetric(n: int, m: int) -> tuple[bool, bool]:
    """Whether Y_nm's spheroidal and its toroidal fields are symmetric about the planes x, y, z = 0.

    Y_nm has parity (-1)^(n+|m|) in z; in y even (m >= 0) or odd (m < 0); in x (-1)^m (m >= 0) or -(-1)^m.
    Y e_r and grad_s Y share Y's symmetry; e_r x grad_s Y, a pseudo-vector, has the opposite one: so the
    spheroidal fields need Y even in all three (n, m even, m >= 0), the toroidal ones Y odd (n odd, m < 0 even)."""
    return n % 2 == 0 and m % 2 == 0 and m >= 0, n % 2 == 1 and m % 2 == 0 and m < 0


class _NormalEquations:
    """Least squares for a fixed matrix A (rows x columns): the Gram matrix and its Cholesky factor, formed once."""

    def __init__(self, matrix: np.ndarray):
        self.matrix = matrix
        self.gram = matrix.T @ matrix
        try:
            self._factor = scipy.linalg.cho_factor(self.gram)
        except np.linalg.LinAlgError as error:
            raise ValueError(f"{matrix.shape[1]} harmonics are not independent at these points (too few points, "
                             f"{matrix.shape[0]} rows)") from error

    def solve(self, target: np.ndarray) -> np.ndarray:
        return scipy.linalg.cho_solve(self._factor, self.matrix.T @ target)

    def norm_squared(self, coefficients: np.ndarray, idx: np.ndarray) -> float:
        """|A[:, idx] c[idx]|^2."""
        part = coefficients[idx]
        return float(part @ self.gram[np.ix_(idx, idx)] @ part)


class HarmonicBasis:
    """The least-squares fit by vector spherical harmonics up to ``max_degree`` at fixed points (N x 3, any length
    unit), set up once for many fields. ``octant``: the points are one octant's, and the fit is that of each field's
    extension by mirror_octant on the mirrored points."""

    def __init__(self, points: np.ndarray, max_degree: int = MAX_DEGREE, octant: bool = False):
        self.unit = _unit(points)
        values, gradients = real_harmonics(self.unit, max_degree)
        radial, spheroidal, torsional = [], [], []  # (column, degree)
        for n in range(max_degree + 1):
            for m in range(-n, n + 1):
                keep_spheroidal, keep_torsional = _symmetric(n, m) if octant else (True, True)
                column = n * n + n + m
                if keep_spheroidal:
                    radial.append((column, n))
                if keep_spheroidal and n > 0:
                    spheroidal.append((column, n))
                if keep_torsional and n > 0:
                    torsional.append((column, n))
        self.labels = [("spheroidal", n) for n in range(max_degree + 1)] + [("torsional", n) for n in range(1, max_degree + 1)]
        self._radial = _NormalEquations(values[:, [c for c, _ in radial]])
        # tangential components in a frame (e1, e2) of each tangent plane: grad_s Y is (g1, g2), e_r x grad_s Y is (-g2, g1)
        self._frame = _tangent_frame(self.unit)
        g1, g2 = (np.einsum("in,inj->nj", e.T, gradients) for e in self._frame)
        s, t = [c for c, _ in spheroidal], [c for c, _ in torsional]
        self._tangential = _NormalEquations(np.block([[g1[:, s], -g2[:, t]], [g2[:, s], g1[:, t]]]))
        radial_degrees = np.array([n for _, n in radial])
        tangential = [("spheroidal", n) for _, n in spheroidal] + [("torsional", n) for _, n in torsional]
        self._groups = {}  # label: (its radial columns, its tangential columns)
        for kind, n in self.labels:
            r = np.flatnonzero(radial_degrees == n) if kind == "spheroidal" else np.array([], dtype=int)
            self._groups[kind, n] = r, np.array([i for i, label in enumerate(tangential) if label == (kind, n)], dtype=int)

    def shares(self, values: np.ndarray) -> dict[tuple[str, int], float]:
        """Share of |values|^2 (values N x 3, at the points) carried by each (family, degree) of the fit."""
        radial = np.sum(values * self.unit, axis=1)
        tangential = np.concatenate([np.sum(values * e, axis=1) for e in self._frame])
        total = float(np.sum(values * values))
        if total <= 0:
            return dict.fromkeys(self.labels, 0.0)
        c_radial, c_tangential = self._radial.solve(radial), self._tangential.solve(tangential)
        return {label: (self._radial.norm_squared(c_radial, r) + self._tangential.norm_squared(c_tangential, t)) / total
                for label, (r, t) in self._groups.items()}


def _tangent_frame(unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal e1, e2 (N x 3) with e2 = e_r x e1 normal to each unit vector e_r (N x 3)."""
    axis = np.zeros_like(unit)
    axis[np.arange(len(unit)), np.argmin(np.abs(unit), axis=1)] = 1.0
    e1 = _unit(np.cross(axis, unit))
    return e1, np.cross(unit, e1)


def mirror_octant(points: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extend an octant field to the whole sphere by its three mirror symmetries.

    A field symmetric about the plane x = 0 has u_x odd and u_y, u_z even in x
    (likewise for y and z), so each octant's copy is the sign pattern applied
    to both the points and the components. On the whole sphere the harmonics
    are orthogonal, which the octant alone does not give.
    """
    signs = np.array([(sx, sy, sz) for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)], dtype=float)
    return np.concatenate([points * s for s in signs]), np.concatenate([values * s for s in signs])


class ModeClassifier:
    """Compiled radial-participation forms and the outer-face sampling of one discretisation."""

    def __init__(self, disc: Discretisation, rigid_omega: float):
        self.disc = disc
        self.rigid_omega = rigid_omega
        self.mode = compat.function(disc.V, "mode")
        X = ufl.SpatialCoordinate(disc.shell.mesh)
        e_R = X / ufl.sqrt(ufl.dot(X, X))
        dx = disc.ctx.dx
        self._radial = compat.compile_form(ufl.dot(self.mode, e_R) ** 2 * dx)
        self._total = compat.compile_form(ufl.dot(self.mode, self.mode) * dx)
        V = disc.V
        owned_nodes = V.dofmap.index_map.size_local
        dofs = compat.locate_facet_dofs(V, disc.shell.facets("outer"))
        self._nodes = dofs[dofs < owned_nodes]
        points = disc.comm.gather(V.tabulate_dof_coordinates()[self._nodes], root=0)
        self._basis = None
        if disc.comm.rank == 0:
            self._basis = HarmonicBasis(np.concatenate(points), octant=disc.shell.sector == "octant")

    def classify(self, vector, omega: float) -> ModeClass:
        comm = self.disc.comm
        vector.copy(self.mode.vector)
        compat.scatter_forward(self.mode)
        radial = compat.assemble_scalar(self._radial, comm) / compat.assemble_scalar(self._total, comm)
        values = self.mode.x.array.reshape(-1, 3)[self._nodes]
        samples = comm.gather(values, root=0)
        result = None
        if comm.rank == 0:
            shares = self._basis.shares(np.concatenate(samples))
            (kind, degree), share = max(shares.items(), key=lambda item: item[1])
            family = sum(v for (k, _), v in shares.items() if k == kind)
            if abs(omega) < self.rigid_omega:
                kind = "rigid"
            result = ModeClass(kind, degree, share / family if family > 0 else 0.0, float(radial))
        return comm.bcast(result, root=0)


def group_modes(modes: list[dict], tolerance: float = 2e-3) -> list[dict]:
    """Group consecutive modes of one kind and degree whose frequencies agree to ``tolerance`` (all rigid modes: one group)."""
    groups: list[dict] = []
    for mode in modes:
        last = groups[-1] if groups else None
        same_family = last is not None and last["kind"] == mode["kind"] and last["degree"] == mode["degree"]
        if same_family and (mode["kind"] == "rigid"
                            or abs(mode["omega"] - last["omega"]) <= tolerance * abs(last["omega"])):
            last["multiplicity"] += 1
            last["omega_spread"] = max(last["omega_spread"], abs(mode["omega"] - last["omega"]))
            continue
        groups.append({"kind": mode["kind"], "degree": mode["degree"], "omega": mode["omega"],
                       "frequency_hz": mode["frequency_hz"], "multiplicity": 1, "omega_spread": 0.0})
    return groups
