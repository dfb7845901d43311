"""The 1D radial discretisation of the shell: energy, grid, static inflation and discrete spectrum.

The compressible neo-Hookean (Blatz) shell of radial.py in spherically symmetric states r(R),
nondimensional: Y = R/R_I in [1, Y_O], y = r/R_I, stresses by mu. radial_dynamics.py integrates its
free motion in time; this module holds what a state and its operators need.

Discretisation (derived here, not taken from the thesis).  The unknown is the
displacement u(Y, t) = y - Y (so that small strains are not computed as
differences of numbers near 1), in continuous Lagrange finite elements of
degree `degree` on `elements` equal elements of [1, Y_O] (Gauss-Lobatto
nodes inside each element).  Per 4 pi (all energies here are total energies
over 4 pi mu R_I^3):

    kinetic   T = 1/2 int u_t^2 Y^2 dY = 1/2 v^T M v,
    strain    V = int W(e_r, e_t) Y^2 dY,   e_r = u', e_t = u/Y,
    pressure  -p_hat (y(1)^3 - 1)/3   (the follower pressure on the closed cavity is conservative),

integrated by Gauss-Legendre quadrature (degree + 5 points per element).
Hamilton's principle gives M u_tt = -f(u), f = dV/du =
int (P_r du' + 2 P_t du/Y) Y^2 dY with P_r = dW/dlam_r = lam_r - J^(-2 beta)/lam_r,
P_t = 1/2 dW/dlam_t = lam_t - J^(-2 beta)/lam_t (consistent mass M; no lumping).
The initial state is the exact discrete equilibrium f(u) = p_hat (1 + u_1)^2 e_1
solved by Newton's method on this same discretisation (so nothing but the
release moves the shell at t = 0; ``static_inflation`` returns it and a test
compares it with radial.nonlinear_inflation).

The strain energy is evaluated without cancellation for small strains,

    W = e_r^2/2 + e_t^2 + phi(e_r) + 2 phi(e_t) + psi(-2 beta L)/(2 beta),
    L = log J,  phi(e) = e - log(1 + e) >= 0,  psi(x) = exp(x) - 1 - x >= 0,

with phi and psi by their Taylor series for small arguments, so that the
energy drift is meaningful at p_hat = 1e-5 (where V ~ 1e-11).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre as npleg
from scipy.linalg import eigh

from forms.parameters import beta_from_poisson

DEFAULT_ELEMENTS = 2
DEFAULT_DEGREE = 4


# --- constitutive law, cancellation-free --------------------------------------------------------


def _phi(e: np.ndarray) -> np.ndarray:
    """e - log(1 + e), accurate to rounding for all e > -1 (series for |e| < 0.25)."""
    e = np.asarray(e, dtype=float)
    out = e - np.log1p(e)
    small = np.abs(e) < 0.25
    if np.any(small):
        x = e[small]
        acc = np.zeros_like(x)
        for k in range(40, 1, -1):  # sum_{k>=2} (-1)^k x^k / k, Horner from the top
            acc = acc * x + (-1.0) ** k / k
        out[small] = acc * x * x
    return out


def _psi(x: np.ndarray) -> np.ndarray:
    """exp(x) - 1 - x, accurate to rounding (series for |x| < 0.5)."""
    x = np.asarray(x, dtype=float)
    out = np.expm1(x) - x
    small = np.abs(x) < 0.5
    if np.any(small):
        z = x[small]
        acc = np.zeros_like(z)
        for k in range(25, 1, -1):  # sum_{k>=2} z^k / k!
            acc = acc * z + 1.0 / math.factorial(k)
        out[small] = acc * z * z
    return out


def strain_energy_density(e_r: np.ndarray, e_t: np.ndarray, beta: float) -> np.ndarray:
    """W/mu for lam_r = 1 + e_r, lam_t = 1 + e_t (both hoop directions), free of small-strain cancellation."""
    L = np.log1p(e_r) + 2.0 * np.log1p(e_t)
    return 0.5 * e_r**2 + e_t**2 + _phi(e_r) + 2.0 * _phi(e_t) + _psi(-2.0 * beta * L) / (2.0 * beta)


def _stresses(e_r: np.ndarray, e_t: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Nominal stresses P_r = dW/dlam_r and P_t = 1/2 dW/dlam_t."""
    m = np.expm1(-2.0 * beta * (np.log1p(e_r) + 2.0 * np.log1p(e_t)))  # J^(-2 beta) - 1
    return (e_r * (2.0 + e_r) - m) / (1.0 + e_r), (e_t * (2.0 + e_t) - m) / (1.0 + e_t)


def _tangents(e_r: np.ndarray, e_t: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Second derivatives of W in (e_r, e_t): W_rr, W_rt, W_tt."""
    lr, lt = 1.0 + e_r, 1.0 + e_t
    j = (lr * lt**2) ** (-2.0 * beta)
    return 1.0 + (2.0 * beta + 1.0) * j / lr**2, 4.0 * beta * j / (lr * lt), 2.0 + 2.0 * (4.0 * beta + 1.0) * j / lt**2


# --- discretisation -----------------------------------------------------------------------------


def _gll_nodes(degree: int) -> np.ndarray:
    """Gauss-Lobatto-Legendre points on [-1, 1]."""
    if degree == 1:
        return np.array([-1.0, 1.0])
    inner = npleg.legroots(npleg.legder([0.0] * degree + [1.0]))
    return np.concatenate([[-1.0], np.sort(inner), [1.0]])


def _lagrange_coefficients(degree: int) -> np.ndarray:
    """The Lagrange basis on the GLL points through the Legendre Vandermonde matrix: column i holds the Legendre
    coefficients of basis function i on [-1, 1]."""
    return np.linalg.inv(npleg.legvander(_gll_nodes(degree), degree))


@dataclass(frozen=True, eq=False)
class RadialGrid:
    """Lagrange P_degree elements on [1, Y_O] with the quadrature operators of the energy.

    nodes: the global nodes (Y); Yq, wq: quadrature points and weights;
    Nq, Dq: values and Y-derivatives of the basis at the quadrature points
    (nq x ndof); M: consistent mass int N_i N_j Y^2 dY.
    """

    outer_ratio: float
    beta: float
    elements: int
    degree: int
    nodes: np.ndarray
    Yq: np.ndarray
    wq: np.ndarray
    Nq: np.ndarray
    Dq: np.ndarray
    M: np.ndarray

    @property
    def ndof(self) -> int:
        return self.nodes.size

    def strains(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e_r, e_t) at the quadrature points; u may be (ndof,) or a batch (..., ndof), one state per row."""
        return u @ self.Dq.T, (u @ self.Nq.T) / self.Yq

    def internal_force(self, u: np.ndarray) -> np.ndarray:
        """f(u) = dV/du; u may be (ndof,) or a batch (..., ndof), one state per row."""
        e_r, e_t = self.strains(u)
        P_r, P_t = _stresses(e_r, e_t, self.beta)
        wY2 = self.wq * self.Yq**2
        return (wY2 * P_r) @ self.Dq + (wY2 * 2.0 * P_t / self.Yq) @ self.Nq

    def stiffness(self, u: np.ndarray) -> np.ndarray:
        """Tangent stiffness d f / d u; u may be (ndof,) or a batch (..., ndof), giving (..., ndof, ndof)."""
        e_r, e_t = self.strains(u)
        W = np.concatenate(_tangents(e_r, e_t, self.beta), axis=-1)
        return (W @ self._stiffness_blocks).reshape(u.shape[:-1] + (self.ndof, self.ndof))

    @functools.cached_property
    def _stiffness_blocks(self) -> np.ndarray:
        """(3 nq, ndof^2): w Y^2 times the products D_i D_j, D_i G_j + G_i D_j and G_i G_j at each quadrature point
        (G = N / Y), the stiffness's coefficients of W_rr, W_rt and W_tt there."""
        wY2 = (self.wq * self.Yq**2)[:, None, None]
        D, G = self.Dq, self.Nq / self.Yq[:, None]
        DG = D[:, :, None] * G[:, None, :]
        blocks = (D[:, :, None] * D[:, None, :], DG + DG.transpose(0, 2, 1), G[:, :, None] * G[:, None, :])
        return np.concatenate([(wY2 * b).reshape(self.Yq.size, -1) for b in blocks])

    def strain_energy(self, u: np.ndarray) -> np.ndarray | float:
        """V = int W Y^2 dY (per 4 pi mu R_I^3); u (ndof,) or a batch (..., ndof)."""
        e_r, e_t = self.strains(u)
        return strain_energy_density(e_r, e_t, self.beta) @ (self.wq * self.Yq**2)

    def kinetic_energy(self, v: np.ndarray) -> np.ndarray | float:
        """T = 1/2 v^T M v (per 4 pi mu R_I^3); v (ndof,) or a batch (..., ndof)."""
        return 0.5 * np.sum(v * (v @ self.M), axis=-1)

    def values_at(self, u: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """The field of nodal values u (ndof,) at the radii Y (clipped to [1, Y_O]): its Lagrange interpolant."""
        Y = np.clip(np.asarray(Y, dtype=float), 1.0, self.outer_ratio)
        length = (self.outer_ratio - 1.0) / self.elements
        element = np.minimum(((Y - 1.0) / length).astype(int), self.elements - 1)
        xi = 2.0 * (Y - 1.0 - element * length) / length - 1.0
        basis = npleg.legvander(xi, self.degree) @ _lagrange_coefficients(self.degree)  # (points, degree + 1)
        local = u[element[:, None] * self.degree + np.arange(self.degree + 1)]
        return np.sum(basis * local, axis=1)


def radial_grid(outer_ratio: float, nu: float, elements: int = DEFAULT_ELEMENTS, degree: int = DEFAULT_DEGREE) -> RadialGrid:
    """Build the P_degree Lagrange discretisation of [1, Y_O] with `elements` equal elements."""
    beta = beta_from_poisson(nu)
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio Y_O = R_O/R_I must exceed 1, got {outer_ratio}")
    if elements < 1 or degree < 1:
        raise ValueError(f"need elements >= 1 and degree >= 1, got {elements}, {degree}")
    xi = _gll_nodes(degree)
    coef = _lagrange_coefficients(degree)
    xq, wq_ref = npleg.leggauss(degree + 5)
    phi = npleg.legvander(xq, degree) @ coef
    dphi = np.column_stack([npleg.legval(xq, npleg.legder(coef[:, i])) for i in range(degree + 1)])
    edges = np.linspace(1.0, outer_ratio, elements + 1)
    ndof = elements * degree + 1
    nq = xq.size
    Nq = np.zeros((elements * nq, ndof))
    Dq = np.zeros((elements * nq, ndof))
    Yq = np.empty(elements * nq)
    wq = np.empty(elements * nq)
    nodes = np.empty(ndof)
    for e in range(elements):
        a, b = edges[e], edges[e + 1]
        half = 0.5 * (b - a)
        rows = slice(e * nq, (e + 1) * nq)
        cols = slice(e * degree, e * degree + degree + 1)
        Nq[rows, cols] = phi
        Dq[rows, cols] = dphi / half
        Yq[rows] = 0.5 * (a + b) + half * xq
        wq[rows] = half * wq_ref
        nodes[cols] = 0.5 * (a + b) + half * xi
    nodes[0], nodes[-1] = 1.0, outer_ratio
    M = Nq.T @ ((wq * Yq**2)[:, None] * Nq)
    return RadialGrid(outer_ratio, beta, elements, degree, nodes, Yq, wq, Nq, Dq, M)


def discrete_frequencies(disc: RadialGrid, u: np.ndarray | None = None) -> np.ndarray:
    """Angular frequencies sqrt(eig(K(u), M)) of the linearisation about u (default the stress-free state)."""
    K = disc.stiffness(np.zeros(disc.ndof) if u is None else u)
    lam = eigh(K, disc.M, eigvals_only=True)
    return np.sqrt(np.maximum(lam, 0.0))


def _newton(p_hat: float, disc: RadialGrid, u: np.ndarray, max_iter: int) -> np.ndarray | None:
    """Plain Newton on f(u) = p_hat (1 + u_1)^2 e_1 from u; None if it does not converge."""
    u = u.copy()
    for _ in range(max_iter):
        with np.errstate(all="ignore"):
            r = disc.internal_force(u)
            r[0] -= p_hat * (1.0 + u[0]) ** 2
            K = disc.stiffness(u)
        K[0, 0] -= 2.0 * p_hat * (1.0 + u[0])
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(K))):
            return None
        du = np.linalg.solve(K, -r)
        u += du
        if np.linalg.norm(du) <= 1e-14 * np.linalg.norm(u):
            return u
    return None


def static_inflation(p_hat: float, disc: RadialGrid, max_iter: int = 30) -> np.ndarray:
    """Discrete equilibrium f(u) = p_hat (1 + u_1)^2 e_1 (follower pressure), nodal u = y - Y.

    Newton's method from u = 0, stopped when the update is below 1e-14 |u|
    (the residual is then at rounding level, ~1e-10 of the load); if it fails,
    load continuation in 2, 4, ... equal increments.  RuntimeError if even 64
    increments fail (p_hat above the limit pressure).
    """
    u0 = np.zeros(disc.ndof)
    if p_hat == 0.0:
        return u0
    increments = 1
    while increments <= 64:
        u = u0
        for k in range(1, increments + 1):
            u = _newton(p_hat * k / increments, disc, u, max_iter)
            if u is None:
                break
        if u is not None:
            return u
        increments *= 2
    raise RuntimeError(f"static Newton did not converge for p_hat={p_hat}; above the limit pressure?")
