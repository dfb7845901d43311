"""Shape stability of the shell about its radially symmetric state: frequencies, buckling and Floquet multipliers.

A model independent of the 3D mesh: the equations of the compressible neo-Hookean shell (the workbench's
W = (I1 - 3)/2 + (J^(-2 beta) - 1)/(2 beta), units of mu) linearised about a radially symmetric state r(R), exact
in angle (one spherical-harmonic degree n at a time) and discretised in the radius by the Lagrange elements of
references/radial_grid.py. Nondimensional as there: lengths by R_I, stresses by mu, time by gamma = sqrt(rho R_I^2 / mu).

Derivation (here, not from the thesis). About the state with deformation gradient F0 = diag(lam_r, lam_t, lam_t)
in the spherical basis, a perturbation du has the energy 1/2 int Grad du : A : Grad du dV with A = d^2 W / dF^2 at
F0 (initial-stress terms included),

    A_iJkL = d_ik d_JL + 2 beta j F0^-1_Ji F0^-1_Lk + j F0^-1_Jk F0^-1_Li,   j = det(F0)^(-2 beta).

Spheroidal perturbations of degree n, axisymmetric without loss of generality (the state is spherically symmetric,
so every order m has the same operators): du = U(R) P_n(cos Theta) e_R + V(R) dP_n/dTheta e_Theta, whose gradient
has the five components

    G_RR = U' P,  G_RTheta = (U - V) P_Theta / R,  G_ThetaR = V' P_Theta,
    G_ThetaTheta = (V P_ThetaTheta + U P) / R,  G_PhiPhi = (U P + V P_Theta cot Theta) / R,

all polynomial in x = cos Theta (P_Theta^2 = (1 - x^2) P_n'^2, P_ThetaTheta = -x P_n' + (1 - x^2) P_n'',
P_Theta cot Theta = -x P_n'), so that the angular integrals are exact by Gauss-Legendre quadrature in x with n + 2
points. The mass is int (U^2 P^2 + V^2 P_Theta^2) R^2 dR dx; the liquid's added mass (linear potential flow outside
the outer face, the pressure rho_L R_O a''/(n + 1) on a normal displacement a P_n) adds (rho_L / rho) Y_O^3 / (n + 1)
int P^2 dx to the outer radial node. A follower pressure on a face adds p times the Hessian of the volume the face
encloses (exact: the volume of a surface of revolution is a cubic in the face's displacement). Everything is per
2 pi of azimuth.

Floquet: about the 1D nonlinear free motion u(R, t) released from the
inflated state (references/radial_grid.py's energy; in a liquid, with the
Rayleigh-Plesset pressure on the outer face), the perturbation obeys
(M(t) q')' + K_eff(t) q = 0 (``floquet``; ``floquet_from`` about any radial motion, driven or free). Over one
period T of the base motion (first to third zero crossing of the inner displacement) the monodromy matrix maps
(q, M q') at 0 to T; its eigenvalues are the Floquet multipliers, and a degree whose largest |multiplier| exceeds 1
grows by that factor per period. Stormer-Verlet on the perturbation keeps the multipliers of a stable degree on
the unit circle (the scheme is symplectic). The 1D base motion rings with its own thickness modes, so it is
periodic only to the extent that they are small; the multipliers are those of the breathing period.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre as npleg
from scipy.linalg import eigh

from workbench.references import sphere_modes
from workbench.references.radial_dynamics import hermite_roots
from workbench.references.radial_grid import RadialGrid, radial_grid, static_inflation

#: Radial grid: elements of this thickness (R_I) at most, of degree DEGREE. On the thesis's shell (one element)
#: the n = 2-14 frequencies come to 4e-9 of the exact ones; on R_O/R_I = 1.5 (five elements) n = 2-12 to 2e-7.
ELEMENT_THICKNESS, DEGREE = 0.1, 4
#: Verlet step as a fraction of its stability limit 2 / omega_max.
CFL = 0.5

def _angular(n: int) -> dict[str, np.ndarray]:
    """P_n, P_Theta, P_ThetaTheta and P_Theta cot Theta at the Gauss points in x = cos Theta, and the weights."""
    x, w = npleg.leggauss(n + 2)
    c = np.zeros(n + 1)
    c[n] = 1.0
    dP, d2P = npleg.legval(x, npleg.legder(c)), npleg.legval(x, npleg.legder(c, 2))
    s2 = 1.0 - x ** 2
    return {"P": npleg.legval(x, c), "Pt": -np.sqrt(s2) * dP, "Ptt": -x * dP + s2 * d2P, "Pcot": -x * dP, "w": w}


#: The five components of Grad du, in this order: RR, RTheta, ThetaR, ThetaTheta, PhiPhi; the diagonal ones and the
#: direction (0 radial, 1 and 2 hoop) of each.
_DIAGONAL = np.array([0, 3, 4])
_DIRECTION = np.array([0, 1, 1])
#: The (c, d) pairs where A can be nonzero: the identity, the diagonal components among themselves, RTheta-ThetaR.
_PAIRS = np.array(sorted({(c, c) for c in range(5)} | {(int(c), int(d)) for c in _DIAGONAL for d in _DIAGONAL} | {(1, 2), (2, 1)}))


def _tangent(lam_r: np.ndarray, lam_t: np.ndarray, beta: float) -> np.ndarray:
    """A between the five components at each point: the identity (d_ik d_JL), 2 beta j / (f_i f_k) between the
    diagonal components, and j / (f_i f_J) between a component (i, J) and its transpose (J, i) (a diagonal one is
    its own), with f = (lam_r, lam_t, lam_t) and j = (lam_r lam_t^2)^(-2 beta)."""
    j = (lam_r * lam_t ** 2) ** (-2.0 * beta)
    inverse = np.stack([1.0 / lam_r, 1.0 / lam_t], axis=-1)[..., _DIRECTION]  # 1/f of the diagonal components
    A = np.zeros(lam_r.shape + (5, 5))
    A[..., range(5), range(5)] = 1.0
    A[..., _DIAGONAL[:, None], _DIAGONAL[None, :]] += 2.0 * beta * j[..., None, None] * inverse[..., :, None] \
        * inverse[..., None, :]
    A[..., _DIAGONAL, _DIAGONAL] += j[..., None] * inverse ** 2
    A[..., 1, 2] += j / (lam_r * lam_t)
    A[..., 2, 1] += j / (lam_r * lam_t)
    return A


@dataclass(frozen=True, eq=False)
class ShapeModel:
    """The degree-n operators on a radial grid: K(u) and M on the 2 N nodal values (U then V), per 2 pi."""

    n: int
    nu: float
    grid: RadialGrid
    shell_mass: np.ndarray  # (2N, 2N)
    liquid: float  # rho_L / rho outside (0: vacuum)
    _norm: float  # int P_n^2 dx
    _blocks: np.ndarray  # (radial points x pairs, (2N)^2): int over angle of w B_c^T B_d for each pair (c, d) of _PAIRS

    @property
    def size(self) -> int:
        return self.shell_mass.shape[0]

    @property
    def outer_node(self) -> int:
        """The index of U at the outer face (the liquid loads its normal motion)."""
        return self.grid.ndof - 1

    def liquid_mass(self, y: float) -> float:
        """The liquid's added mass on the outer face's normal motion at current radius y: rho_L y^3 / (n + 1) int P^2."""
        return self.liquid * y ** 3 / (self.n + 1) * self._norm

    def mass_at(self, y: float) -> np.ndarray:
        """M with the liquid's added mass of the outer face at radius y."""
        mass = self.shell_mass.copy()
        mass[self.outer_node, self.outer_node] += self.liquid_mass(y)
        return mass

    @property
    def mass(self) -> np.ndarray:
        """M about the stress-free state."""
        return self.mass_at(self.grid.outer_ratio)

    def stiffness(self, u: np.ndarray | None = None) -> np.ndarray:
        """K about the radial state of nodal displacement u (the grid's dofs; default the stress-free state); u may be
        a batch (..., ndof) of states, giving (..., 2N, 2N)."""
        u = np.zeros(self.grid.ndof) if u is None else u
        e_r, e_t = self.grid.strains(u)
        A = _tangent(1.0 + e_r, 1.0 + e_t, self.grid.beta)[..., _PAIRS[:, 0], _PAIRS[:, 1]]
        return (A.reshape(A.shape[:-2] + (-1,)) @ self._blocks).reshape(u.shape[:-1] + (self.size, self.size))

    def pressure_stiffness(self, face: str, y: float) -> np.ndarray:
        """Hessian in (U, V) of the volume enclosed by ``face`` ("inner" or "outer") at current radius y, per 2 pi,
        on the face's two nodal values: a follower pressure p inside it adds -p times this, outside +p times it."""
        node = 0 if face == "inner" else self.grid.ndof - 1
        H = _volume_hessian(self.n, y)
        K = np.zeros((self.size, self.size))
        index = [node, self.grid.ndof + node]
        K[np.ix_(index, index)] = H
        return K


def shape_model(n: int, outer_ratio: float, nu: float, liquid: float = 0.0, elements: int | None = None,
                degree: int = DEGREE) -> ShapeModel:
    """The degree-n (n >= 1) spheroidal model of the shell 1 <= Y <= outer_ratio, Poisson ratio nu; ``liquid`` is
    rho_L / rho of a liquid outside (0: vacuum); ``elements`` through the thickness (default: ELEMENT_THICKNESS)."""
    if n < 1:
        raise ValueError(f"shape degree n must be >= 1 (n = 0 is the radial motion itself), got {n}")
    if elements is None:
        elements = math.ceil((outer_ratio - 1.0) / ELEMENT_THICKNESS - 1e-9)
    grid = radial_grid(outer_ratio, nu, elements, degree)
    ang = _angular(n)
    N, Yq = grid.ndof, grid.Yq
    zero = np.zeros_like(grid.Nq)
    # Per radial point: (component, radial operator on U, on V), times the angular function of each.
    G = grid.Nq / Yq[:, None]
    rows = [
        ((grid.Dq, zero), ("P", None)),  # RR: U' P
        ((G, -G), ("Pt", "Pt")),  # RTheta: (U - V) P_Theta / R
        ((zero, grid.Dq), (None, "Pt")),  # ThetaR: V' P_Theta
        ((G, G), ("P", "Ptt")),  # ThetaTheta: (U P + V P_ThetaTheta) / R
        ((G, G), ("P", "Pcot")),  # PhiPhi: (U P + V P_Theta cot Theta) / R
    ]
    nq, nx = Yq.size, ang["w"].size
    B = np.zeros((nq, nx, 5, 2 * N))
    for c, ((on_u, on_v), (f_u, f_v)) in enumerate(rows):
        if f_u:
            B[:, :, c, :N] = on_u[:, None, :] * ang[f_u][None, :, None]
        if f_v:
            B[:, :, c, N:] = on_v[:, None, :] * ang[f_v][None, :, None]
    weights = (grid.wq * Yq ** 2)[:, None] * ang["w"][None, :]
    norm = float(np.sum(ang["w"] * ang["P"] ** 2))
    mass = np.zeros((2 * N, 2 * N))
    mass[:N, :N] = grid.M * norm
    mass[N:, N:] = grid.M * np.sum(ang["w"] * ang["Pt"] ** 2)
    blocks = np.einsum("qx,qxki,qxkj->qkij", weights, B[:, :, _PAIRS[:, 0]], B[:, :, _PAIRS[:, 1]])
    return ShapeModel(n, nu, grid, mass, liquid, norm, blocks.reshape(nq * len(_PAIRS), -1))


def _volume_hessian(n: int, y: float) -> np.ndarray:
    """Hessian of the volume / 2 pi enclosed by the sphere of radius y displaced by a P_n e_R + b dP_n/dTheta e_Theta,
    in (a, b). The volume of the surface of revolution, -1/2 int s^2 dz/dTheta dTheta (s, z its cylindrical radius
    and height), is a cubic in (a, b), so central differences of step h give its Hessian at 0 exactly."""
    theta, w = npleg.leggauss(4 * n + 16)
    theta, w = 0.5 * math.pi * (theta + 1.0), 0.5 * math.pi * w
    c = np.zeros(n + 1)
    c[n] = 1.0
    x = np.cos(theta)
    P, Pt = npleg.legval(x, c), -np.sin(theta) * npleg.legval(x, npleg.legder(c))
    Ptt = -x * npleg.legval(x, npleg.legder(c)) + np.sin(theta) ** 2 * npleg.legval(x, npleg.legder(c, 2))

    def volume(a: float, b: float) -> float:
        r, dr = y + a * P, a * Pt  # radial position and its Theta-derivative
        t, dt = b * Pt, b * Ptt  # tangential displacement and its Theta-derivative
        s = r * np.sin(theta) + t * np.cos(theta)
        dz = dr * np.cos(theta) - r * np.sin(theta) - dt * np.sin(theta) - t * np.cos(theta)
        return float(-0.5 * np.sum(w * s ** 2 * dz))

    h = 0.1 * y  # any step is exact for a cubic; a large one keeps the differences clear of rounding
    H = np.empty((2, 2))
    H[0, 0] = (volume(h, 0) + volume(-h, 0) - 2 * volume(0, 0)) / h ** 2
    H[1, 1] = (volume(0, h) + volume(0, -h) - 2 * volume(0, 0)) / h ** 2
    H[0, 1] = H[1, 0] = (volume(h, h) - volume(h, -h) - volume(-h, h) + volume(-h, -h)) / (4 * h ** 2)
    return H


def frequencies_squared(model: ShapeModel, u: np.ndarray | None = None, load: np.ndarray | None = None) -> np.ndarray:
    """omega^2 of K(u) (+ ``load``, a pressure stiffness) against M, ascending (negative: unstable)."""
    K = model.stiffness(u)
    if load is not None:
        K = K + load
    return eigh(K, model.mass, eigvals_only=True)


def static_state(grid: RadialGrid, inner_pressure: float = 0.0, outer_pressure: float = 0.0,
                 max_iterations: int = 40) -> np.ndarray:
    """The radial equilibrium under follower pressures p/mu on the faces: f(u) = p_i y_1^2 e_1 - p_o y_N^2 e_N, by
    Newton's method from the inflated (or stress-free) state; ValueError if it does not converge (a limit point)."""
    u = static_inflation(inner_pressure, grid) if inner_pressure else np.zeros(grid.ndof)
    if not outer_pressure:
        return u
    Y_O = grid.outer_ratio
    for _ in range(max_iterations):
        r = grid.internal_force(u)
        r[0] -= inner_pressure * (1.0 + u[0]) ** 2
        r[-1] += outer_pressure * (Y_O + u[-1]) ** 2
        K = grid.stiffness(u)
        K[0, 0] -= 2.0 * inner_pressure * (1.0 + u[0])
        K[-1, -1] += 2.0 * outer_pressure * (Y_O + u[-1])
        du = np.linalg.solve(K, -r)
        u = u + du
        if np.linalg.norm(du) <= 1e-14 * max(np.linalg.norm(u), 1e-300):
            return u
    raise ValueError(f"the radial equilibrium at outer pressure p/mu = {outer_pressure:.4g} did not converge")


def loaded_frequencies_squared(model: ShapeModel, inner_pressure: float = 0.0, outer_pressure: float = 0.0
                               ) -> np.ndarray:
    """omega^2 of degree n held static at the radial equilibrium under the given follower pressures (p/mu)."""
    u = static_state(model.grid, inner_pressure, outer_pressure)
    load = -inner_pressure * model.pressure_stiffness("inner", 1.0 + u[0]) \
        + outer_pressure * model.pressure_stiffness("outer", model.grid.outer_ratio + u[-1])
    return frequencies_squared(model, u, load)


def lowest_deforming(model: ShapeModel, outer_pressure: float) -> float:
    """The lowest omega^2 of degree n at the radial equilibrium under outer pressure p/mu, past n = 1's
    translation (which stays at 0)."""
    values = loaded_frequencies_squared(model, outer_pressure=outer_pressure)
    return float(values[1] if model.n == 1 else values[0])


def buckling_pressure(outer_ratio: float, nu: float, degrees: range, upper: float, elements: int | None = None,
                      degree: int = DEGREE) -> tuple[float, int]:
    """The smallest outer follower pressure p/mu (below ``upper``) at which a degree in ``degrees`` has omega^2 = 0,
    and that degree, by bisection on the sign of its lowest omega^2 (to 1e-10 of p)."""
    best = (math.inf, -1)
    for n in degrees:
        model = shape_model(n, outer_ratio, nu, elements=elements, degree=degree)
        if lowest_deforming(model, upper) > 0:
            continue
        low, high = 0.0, upper
        while high - low > 1e-10 * high:
            mid = 0.5 * (low + high)
            low, high = (mid, high) if lowest_deforming(model, mid) > 0 else (low, mid)
        best = min(best, (high, n))
    if not math.isfinite(best[0]):
        raise ValueError(f"no degree in {degrees.start}..{degrees.stop - 1} buckles below p/mu = {upper}")
    return best


#: A degree is stable when its largest |multiplier| is below 1 + this (round-off of the monodromy's eigenvalues).
STABLE_EXCESS = 1e-6
#: A multiplier with |Im| below this fraction of its modulus is real.
REAL_MULTIPLIER = 1e-6


@dataclass(frozen=True)
class FloquetResult:
    """The multipliers of one degree over one period of the base motion."""

    n: int
    period: float  # nondimensional, of the base motion
    multipliers: np.ndarray  # complex, the monodromy matrix's eigenvalues
    steps: int
    mode: np.ndarray  # (q, M q') at t = 0 of the largest multiplier's Floquet solution (its eigenvector, unit norm)
    mode_inner: np.ndarray  # that solution's inner radial displacement U(1, t) at t = k period / steps, k = 0..steps

    @property
    def growth_per_period(self) -> float:
        """The largest |multiplier|: the factor a degree-n shape grows by in one period (1: stable)."""
        return float(np.max(np.abs(self.multipliers)))

    @property
    def growth_rate(self) -> float:
        """log(growth per period) / period, per gamma."""
        return math.log(self.growth_per_period) / self.period

    @property
    def resonance(self) -> str:
        """What the largest multiplier says: "stable" (on the unit circle); "subharmonic" (real and negative: the
        shape flips sign each period, so it oscillates at half the base frequency, the principal parametric
        resonance); "harmonic" (real and positive: at the base frequency, or a static divergence); "combination"
        (a complex pair: two frequencies of the degree summing to the base frequency's multiple)."""
        if self.growth_per_period < 1 + STABLE_EXCESS:
            return "stable"
        dominant = self.multipliers[np.argmax(np.abs(self.multipliers))]
        if abs(dominant.imag) > REAL_MULTIPLIER * abs(dominant):
            return "combination"
        return "subharmonic" if dominant.real < 0 else "harmonic"


class RadialBase:
    """The 1D free radial motion in a liquid of density ratio ``liquid`` outside (0: vacuum), by RK4.

    Per 4 pi mu R_I^3 the liquid's kinetic energy is liquid y_O^3 v_O^2 / 2 (incompressible potential flow,
    y_O the outer radius), so Lagrange's equations are (M + liquid y_O^3 e e^T) a = -f(u) - 3/2 liquid
    y_O^2 v_O^2 e, e the outer node: the Rayleigh-Plesset pressure liquid (y_O a_O + 3/2 v_O^2) on the outer face."""

    def __init__(self, grid: RadialGrid, liquid: float, drive: tuple[float, float] = (0.0, 0.0)):
        self.grid, self.liquid = grid, liquid
        self.drive = drive  # (P_A / mu, omega): the far-field pressure P_A sin(omega t) on the outer face
        self._inverse = np.linalg.inv(grid.M)

    def far_field(self, t: float) -> float:
        """P_inf / mu at time t."""
        return self.drive[0] * math.sin(self.drive[1] * t)

    def acceleration(self, u: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        """a from Lagrange's equations at time t; the liquid's rank-one mass by Sherman-Morrison on M^-1."""
        force = -self.grid.internal_force(u)
        y = self.grid.outer_ratio + u[-1]
        force[-1] -= self.far_field(t) * y ** 2
        a = self._inverse @ force
        if not self.liquid:
            return a
        column = self._inverse[:, -1]
        a -= 1.5 * self.liquid * y ** 2 * v[-1] ** 2 * column
        m = self.liquid * y ** 3
        return a - m * a[-1] / (1.0 + m * column[-1]) * column

    def step(self, u: np.ndarray, v: np.ndarray, h: float, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """One classical Runge-Kutta step of size h from time t."""
        k1u, k1v = v, self.acceleration(u, v, t)
        k2u, k2v = v + 0.5 * h * k1v, self.acceleration(u + 0.5 * h * k1u, v + 0.5 * h * k1v, t + 0.5 * h)
        k3u, k3v = v + 0.5 * h * k2v, self.acceleration(u + 0.5 * h * k2u, v + 0.5 * h * k2v, t + 0.5 * h)
        k4u, k4v = v + h * k3v, self.acceleration(u + h * k3u, v + h * k3v, t + h)
        return (u + h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u),
                v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))

    def period(self, u0: np.ndarray, h: float, estimate: float) -> float:
        """The period of the motion released at rest from u0: its inner displacement's first to third zero crossing
        (cubic Hermite in each step), integrated at step h for at most four times ``estimate``."""
        t, inner, velocity = [0.0], [u0[0]], [0.0]
        u, v = u0.copy(), np.zeros_like(u0)
        for k in range(1, math.ceil(4.0 * estimate / h) + 1):
            u, v = self.step(u, v, h)
            t.append(k * h), inner.append(u[0]), velocity.append(v[0])
            if k % 500 == 0 or k * h >= 4.0 * estimate:
                crossings = hermite_roots(np.array(t), np.array(inner), np.array(velocity))
                if len(crossings) >= 3:
                    return crossings[2] - crossings[0]
        raise ValueError(f"the radial motion did not complete a period in {4.0 * estimate:.4g} (four linear periods)")


@functools.lru_cache(maxsize=64)
def release_period(inner_pressure: float, outer_ratio: float, nu: float, elements: int, degree: int,
                   liquid: float) -> float:
    """The period of the radial motion released at rest from the equilibrium at inner pressure p/mu, on the grid
    (elements, degree), in a liquid of density ratio ``liquid``: the same for every degree, so computed once. RK4
    at a quarter of the grid's own Verlet limit 2 / omega_max (of the inflated and compressed states)."""
    grid = radial_grid(outer_ratio, nu, elements, degree)
    u0 = static_inflation(inner_pressure, grid)
    omega_max = max(math.sqrt(max(eigh(grid.stiffness(w), grid.M, eigvals_only=True)[-1], 0.0))
                    for w in (u0, np.zeros_like(u0), -u0))
    linear = sphere_modes.spheroidal_frequencies(0, outer_ratio, nu, liquid=liquid)[0]
    return RadialBase(grid, liquid).period(u0, 0.25 * 2.0 / omega_max, 2.0 * math.pi / linear)


def floquet(model: ShapeModel, inner_pressure: float, cfl: float = CFL) -> FloquetResult:
    """The Floquet multipliers of degree n about the free radial motion released at rest from the equilibrium
    at inner pressure p/mu (the collapse study's initial state), over one period of that motion.

    With p = M(t) q' the perturbation is Hamiltonian, p' = -K_eff(t) q, q' = M(t)^-1 p: the liquid's added mass
    follows the outer radius y(t), whose rate is Plesset's 3 y' a' term, and K_eff adds to the shell's K(u(t)) the
    base pressure p0 = liquid (y y'' + 3/2 y'^2) as a follower pressure on the outer face and Plesset's
    -(n - 1) y'' a term (the liquid's pressure perturbation is rho_L (y a'' + 3 y' a' - (n - 1) y'' a)/(n + 1),
    derived from the linearised potential flow about the moving sphere). Stormer-Verlet on (q, p) keeps the
    multipliers of a stable degree on the unit circle; the base motion comes from RK4 at half the step, which
    is ``cfl`` times Verlet's stability limit 2 / omega_max."""
    grid = model.grid
    u0 = static_inflation(inner_pressure, grid)
    period = release_period(inner_pressure, grid.outer_ratio, model.nu, grid.elements, grid.degree, model.liquid)
    return floquet_from(model, RadialBase(grid, model.liquid), u0, np.zeros_like(u0), period, cfl)


def floquet_from(model: ShapeModel, base: RadialBase, u0: np.ndarray, v0: np.ndarray, period: float,
                 cfl: float = CFL) -> FloquetResult:
    """The Floquet multipliers of degree n over ``period`` of the radial motion ``base`` from (u0, v0) at t = 0, by
    Stormer-Verlet (see ``floquet``) at ``cfl`` times its stability limit in the states u0, 0 and -u0."""
    grid = model.grid
    omega_max = max(math.sqrt(max(frequencies_squared(model, w)[-1], 0.0)) for w in (u0, np.zeros_like(u0), -u0))
    omega_max = max(omega_max, *(math.sqrt(max(eigh(grid.stiffness(w), grid.M, eigvals_only=True)[-1], 0.0))
                                 for w in (u0, -u0)))
    steps = math.ceil(period / (cfl * 2.0 / omega_max))
    h = period / steps
    volume = model.pressure_stiffness("outer", 1.0)  # the volume Hessian is linear in y

    def stiffness_at(u: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return effective_stiffness(model, u, v, base.acceleration(u, v, t), base.far_field(t), volume)

    size = model.size
    X = np.hstack([np.eye(size), np.zeros((size, size))])  # perturbation positions of the 2 size columns
    P = np.hstack([np.zeros((size, size)), np.eye(size)])  # and momenta
    u, v = u0.copy(), v0.copy()
    K = stiffness_at(u, v, 0.0)
    inner = [X[0].copy()]  # the inner radial displacement of every column's solution, step by step
    for k in range(steps):
        P = P - 0.5 * h * K @ X
        u, v = base.step(u, v, 0.5 * h, k * h)
        X = X + h * np.linalg.solve(model.mass_at(grid.outer_ratio + u[-1]), P)
        u, v = base.step(u, v, 0.5 * h, (k + 0.5) * h)
        K = stiffness_at(u, v, (k + 1) * h)
        P = P - 0.5 * h * K @ X
        inner.append(X[0].copy())
    multipliers, vectors = np.linalg.eig(np.vstack([X, P]))
    mode = vectors[:, np.argmax(np.abs(multipliers))]
    return FloquetResult(model.n, period, multipliers, steps, mode, np.array(inner) @ mode)


def effective_stiffness(model: ShapeModel, u: np.ndarray, v: np.ndarray, a: np.ndarray, far_field: np.ndarray,
                        volume: np.ndarray) -> np.ndarray:
    """K_eff of degree n about radial states (batch, ndof) of velocity v and acceleration a: the shell's K(u), the
    outer face's follower load at the wall pressure P_inf + liquid (y a_O + 3/2 v_O^2) (volume: the outer face's
    volume Hessian at unit radius) and Plesset's -(n - 1) y'' a term of the liquid's pressure perturbation."""
    K = model.stiffness(u)
    y = model.grid.outer_ratio + u[..., -1]
    wall = np.asarray(far_field, float) + model.liquid * (y * a[..., -1] + 1.5 * v[..., -1] ** 2)
    K = K + (wall * y)[..., None, None] * volume
    if model.liquid:
        K[..., model.outer_node, model.outer_node] -= (model.n - 1) * model.liquid_mass(y) / y * a[..., -1]
    return K
