"""Classify a shell's mode shape: rigid, torsional or spheroidal, its degree n and radial participation.

The displacement on the outer face is fitted, by least squares, with the
vector spherical harmonics up to degree ``MAX_DEGREE``:
    radial      Y_nm e_r,
    spheroidal  grad_s Y_nm          (with the radial part: the spheroidal family),
    toroidal    e_r x grad_s Y_nm    (the torsional family).
The family and degree holding the largest share of the fitted field name the
mode. The radial participation is int (u . e_R)^2 dV / int |u|^2 dV.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ufl
from scipy.special import sph_harm

from workbench.fem import compat
from workbench.fem.discretisation import Discretisation

MAX_DEGREE = 16
_FD_STEP = 1e-5


@dataclass(frozen=True)
class ModeClass:
    kind: str  # "rigid", "torsional" or "spheroidal"
    degree: int  # spherical-harmonic degree n
    degree_share: float  # share of the fitted field in that family and degree
    radial_participation: float


def real_harmonic(n: int, m: int, points: np.ndarray) -> np.ndarray:
    """Real spherical harmonic Y_nm at the directions of ``points`` (N x 3)."""
    r = np.linalg.norm(points, axis=1)
    polar = np.arccos(np.clip(points[:, 2] / r, -1.0, 1.0))
    azimuth = np.arctan2(points[:, 1], points[:, 0])
    y = sph_harm(abs(m), n, azimuth, polar)
    if m > 0:
        return np.sqrt(2) * (-1) ** m * y.real
    if m < 0:
        return np.sqrt(2) * (-1) ** m * y.imag
    return y.real


def _surface_gradient(n: int, m: int, unit: np.ndarray) -> np.ndarray:
    """grad_s Y_nm on the unit sphere: the tangential gradient of the solid harmonic r^n Y_nm."""
    gradient = np.empty_like(unit)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = _FD_STEP
        plus, minus = unit + step, unit - step
        solid = lambda x: np.linalg.norm(x, axis=1) ** n * real_harmonic(n, m, x)  # noqa: E731
        gradient[:, axis] = (solid(plus) - solid(minus)) / (2 * _FD_STEP)
    return gradient - np.sum(gradient * unit, axis=1)[:, None] * unit


class HarmonicBasis:
    """Vector spherical harmonics up to ``max_degree`` at fixed points, factorised once for many fits."""

    def __init__(self, points: np.ndarray, max_degree: int = MAX_DEGREE):
        unit = points / np.linalg.norm(points, axis=1)[:, None]
        columns, self.labels = [], []
        for n in range(max_degree + 1):
            for m in range(-n, n + 1):
                y = real_harmonic(n, m, unit)
                columns.append((y[:, None] * unit).ravel())
                self.labels.append(("spheroidal", n))
                if n == 0:
                    continue
                grad = _surface_gradient(n, m, unit)
                columns.append(grad.ravel())
                self.labels.append(("spheroidal", n))
                columns.append(np.cross(unit, grad).ravel())
                self.labels.append(("torsional", n))
        self.basis = np.column_stack(columns)
        self._q, self._r = np.linalg.qr(self.basis)
        self._groups = {label: [i for i, lab in enumerate(self.labels) if lab == label] for label in set(self.labels)}

    def shares(self, values: np.ndarray) -> dict[tuple[str, int], float]:
        """Share of |values|^2 carried by each (family, degree) of the least-squares fit."""
        target = values.ravel()
        coefficients = np.linalg.solve(self._r, self._q.T @ target)
        total = float(target @ target)
        shares = {}
        for label, idx in self._groups.items():
            part = self.basis[:, idx] @ coefficients[idx]
            shares[label] = float(part @ part) / total if total > 0 else 0.0
        return shares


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
            points = np.concatenate(points)
            if disc.shell.sector == "octant":
                points, _ = mirror_octant(points, points)
            self._basis = HarmonicBasis(points)

    def classify(self, vector, omega: float) -> ModeClass:
        comm = self.disc.comm
        vector.copy(self.mode.vector)
        compat.scatter_forward(self.mode)
        radial = compat.assemble_scalar(self._radial, comm) / compat.assemble_scalar(self._total, comm)
        values = self.mode.x.array.reshape(-1, 3)[self._nodes]
        samples = comm.gather(values, root=0)
        result = None
        if comm.rank == 0:
            samples = np.concatenate(samples)
            if self.disc.shell.sector == "octant":
                _, samples = mirror_octant(samples, samples)
            shares = self._basis.shares(samples)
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
