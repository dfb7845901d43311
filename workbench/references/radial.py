"""Reference solutions for the spherically symmetric inflation of the shell.

Thesis chapter 2: a compressible neo-Hookean (Blatz) shell (2.54),

    W/mu = 1/2 (tr(F F^T) - 3) + 1/(2 beta) (J^(-2 beta) - 1),  beta = nu / (1 - 2 nu),

inflated by a follower pressure p on its inner face, outer face traction-free.

Nondimensionalisation (2.93)-(2.99): lengths by the reference inner radius
R_I (Y = R/R_I in [1, Y_O], y = r/R_I), stresses by the shear modulus mu
(p_hat = p/mu, tau_hat = tau/mu).  For y(Y) the principal stretches are
lam_r = y', lam_t = y/Y and J = y' y^2 / Y^2; the nominal (first Piola)
stresses are P_r = lam_r - J^(-2 beta)/lam_r, P_t = lam_t - J^(-2 beta)/lam_t,
and the Cauchy stresses tau_rr = P_r lam_r / J, tau_tt = P_t lam_t / J.

Three solutions are provided:

* ``linear_inflation``: the thesis's linearised solution (2.117)-(2.119)
  (Lame's thick sphere with Lame lambda = 2 beta mu);
* ``nonlinear_inflation(method="bvp")``: ``scipy.integrate.solve_bvp`` on the
  first-order system in (y, P_r) derived here from equilibrium in the
  reference configuration, dP_r/dY + 2 (P_r - P_t)/Y = 0, with
  P_r(1) = -p_hat y(1)^2 (follower pressure, (2.86)) and P_r(Y_O) = 0;
* ``nonlinear_inflation(method="shooting")``: the thesis's own second-order
  ODE (2.98) integrated from Y = 1 with y'(1) from (2.99), y(1) adjusted
  until (2.100) holds at Y_O.

``limit_pressure`` gives the maximum of p_hat over the inner stretch y(1)
(the limit point of pressure control), ``inflation_pressures`` the whole
pressure-stretch curve through it (displacement control).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.optimize import brentq, minimize_scalar

from forms.parameters import beta_from_poisson

_MAX_NODES = 100_000
# The shooting scan steps the trial inner displacement by this factor.
_SCAN_FACTOR = 1.1
# Largest inner stretch y(1) any scan goes to before giving up.
_MAX_STRETCH = 20.0


@dataclass(frozen=True, eq=False)
class RadialState:
    """A radial deformation sampled on a grid of Y (all quantities nondimensional).

    Y: reference radius R/R_I; y: current radius r/R_I; tau_rr, tau_tt: Cauchy
    radial and hoop stresses over mu; J: volume ratio; p_hat: inner pressure
    over mu; outer_ratio: Y_O = R_O/R_I; nu: Poisson's ratio.
    """

    Y: np.ndarray
    y: np.ndarray
    tau_rr: np.ndarray
    tau_tt: np.ndarray
    J: np.ndarray
    p_hat: float
    outer_ratio: float
    nu: float

    @property
    def inner_displacement(self) -> float:
        """(r - R)/R_I on the inner face, y(1) - 1."""
        return float(self.y[0] - self.Y[0])

    @property
    def outer_displacement(self) -> float:
        """(r - R)/R_I on the outer face, y(Y_O) - Y_O."""
        return float(self.y[-1] - self.Y[-1])

    @property
    def nominal_hoop(self) -> np.ndarray:
        """Nominal (first Piola) hoop stress P_t = tau_tt J / lam_t, lam_t = y/Y.

        The force per reference area on a meridional cut."""
        return self.tau_tt * self.J * self.Y / self.y

    @property
    def cavity_volume_ratio(self) -> float:
        """Cavity volume over its reference value, y(1)^3."""
        return float(self.y[0] ** 3)


def _check_shell(outer_ratio: float, nu: float) -> float:
    """Validate Y_O and nu and return beta."""
    beta = beta_from_poisson(nu)
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio Y_O = R_O/R_I must exceed 1, got {outer_ratio}")
    return beta


def _check_input(p_hat: float, outer_ratio: float, nu: float, n: int) -> float:
    """Validate the common arguments and return beta."""
    beta = _check_shell(outer_ratio, nu)
    if not np.isfinite(p_hat):
        raise ValueError(f"p_hat must be finite, got {p_hat}")
    if n < 2:
        raise ValueError(f"n must be at least 2, got {n}")
    return beta


def _linear_coefficients(outer_ratio: float, beta: float) -> tuple[float, float]:
    """A and B of (2.115)-(2.116): y = Y + p_hat (A / Y^2 + B Y)."""
    c3 = outer_ratio**3 - 1.0
    return outer_ratio**3 / (4.0 * c3), 1.0 / ((6.0 * beta + 2.0) * c3)


def linear_inflation(p_hat: float, outer_ratio: float, nu: float, n: int = 201) -> RadialState:
    """Linearised inflation, thesis (2.117)-(2.119), on n points of Y in [1, Y_O].

    y is (2.117), tau_rr (2.118), tau_tt (2.119); J is the linearised volume
    ratio (2.102), J = 1 + p_hat (f' + 2 f / Y), consistent to first order
    with the stresses (not det F of the returned y).
    """
    beta = _check_input(p_hat, outer_ratio, nu, n)
    A, B = _linear_coefficients(outer_ratio, beta)
    Y = np.linspace(1.0, outer_ratio, n)
    c3 = outer_ratio**3 - 1.0
    f = A / Y**2 + B * Y
    df = -2.0 * A / Y**3 + B
    return RadialState(
        Y=Y,
        y=Y + p_hat * f,
        tau_rr=p_hat * (Y**3 - outer_ratio**3) / (Y**3 * c3),
        tau_tt=p_hat * (outer_ratio**3 / (2.0 * Y**3 * c3) + 1.0 / c3),
        J=1.0 + p_hat * (df + 2.0 * f / Y),
        p_hat=p_hat,
        outer_ratio=outer_ratio,
        nu=nu,
    )


def _radial_stretch(P: np.ndarray, y: np.ndarray, Y: np.ndarray, beta: float) -> np.ndarray:
    """Invert P_r = s - (Y/y)^(4 beta) s^-(2 beta + 1) for the radial stretch s = y' > 0.

    With m = (Y/y)^(2 beta/(beta+1)) (the traction-free stretch, cf. (2.100))
    and s = m sigma this is sigma - sigma^-k = P/m, k = 2 beta + 1 > 0, whose
    left side increases monotonically; the root is bracketed by
    [1, 1 + q] for q = P/m >= 0 and [(1 - q)^(-1/k), 1] for q < 0 and found
    by Newton's method on log(sigma), safeguarded by bisection.
    """
    k = 2.0 * beta + 1.0
    m = (Y / y) ** (2.0 * beta / (beta + 1.0))
    q = P / m
    lo = np.where(q >= 0.0, 0.0, -np.log1p(-np.minimum(q, 0.0)) / k)
    hi = np.where(q >= 0.0, np.log1p(np.maximum(q, 0.0)), 0.0)
    u = 0.5 * (lo + hi)
    for _ in range(200):
        h = np.exp(u) - np.exp(-k * u) - q
        lo = np.where(h < 0.0, u, lo)
        hi = np.where(h > 0.0, u, hi)
        u_new = u - h / (np.exp(u) + k * np.exp(-k * u))
        u_new = np.where((u_new > lo) & (u_new < hi), u_new, 0.5 * (lo + hi))
        done = not np.any(np.abs(u_new - u) > 4.0 * np.finfo(float).eps * (1.0 + np.abs(u)))
        u = u_new
        if done:
            break
    return m * np.exp(u)


def _state(Y: np.ndarray, y: np.ndarray, dy: np.ndarray, p_hat: float, outer_ratio: float, nu: float) -> RadialState:
    """Cauchy stresses (2.91)-(2.92) and exact J = y' y^2 / Y^2 of a deformation y(Y)."""
    beta = beta_from_poisson(nu)
    J = dy * y**2 / Y**2
    Jm = J ** (-2.0 * beta)
    return RadialState(
        Y=Y,
        y=y,
        tau_rr=(dy**2 - Jm) / J,
        tau_tt=((y / Y) ** 2 - Jm) / J,
        J=J,
        p_hat=p_hat,
        outer_ratio=outer_ratio,
        nu=nu,
    )


def _solve_radial_bvp(
    beta: float,
    outer_ratio: float,
    inner_bc: Callable[[np.ndarray], float],
    mesh: np.ndarray,
    guess: np.ndarray,
    tol: float,
    outer_bc: Callable[[np.ndarray], float] = lambda zb: zb[1],
) -> Any:
    """solve_bvp for z = (y, P_r) on [1, Y_O]; inner_bc(z(1)) = 0 and outer_bc(z(Y_O)) = 0 (default P_r = 0).

    Returns the scipy solution, or None when the solver did not converge.
    """

    def rhs(Y: np.ndarray, z: np.ndarray) -> np.ndarray:
        y, P = z
        s = _radial_stretch(P, y, Y, beta)
        J = s * y**2 / Y**2
        P_t = y / Y - J ** (-2.0 * beta) * Y / y
        return np.vstack([s, -2.0 * (P - P_t) / Y])

    def bc(za: np.ndarray, zb: np.ndarray) -> np.ndarray:
        return np.array([inner_bc(za), outer_bc(zb)])

    with np.errstate(all="ignore"):
        sol = solve_bvp(rhs, bc, mesh, guess, tol=tol, max_nodes=_MAX_NODES)
        if sol.status != 0 or not np.all(np.isfinite(sol.y)) or np.any(sol.y[0] <= 0.0):
            return None
        if np.any(~np.isfinite(rhs(sol.x, sol.y))):
            return None
    return sol


def _bvp_state(sol: Any, beta: float, p_hat: float, outer_ratio: float, nu: float, n: int) -> RadialState:
    """Sample a (y, P_r) solution of the BVP on n points of Y."""
    Y = np.linspace(1.0, outer_ratio, n)
    y, P = sol.sol(Y)
    return _state(Y, y, _radial_stretch(P, y, Y, beta), p_hat, outer_ratio, nu)


def _nonlinear_bvp(p_hat: float, outer_ratio: float, nu: float, beta: float, tol: float, n: int) -> RadialState:
    """Pressure control: P_r(1) = -p_hat y(1)^2, P_r(Y_O) = 0, linear solution as guess."""
    lin = linear_inflation(p_hat, outer_ratio, nu, n)
    guess = np.vstack([lin.y, lin.tau_rr * lin.y**2 / lin.Y**2])
    sol = _solve_radial_bvp(beta, outer_ratio, lambda za: za[1] + p_hat * za[0] ** 2, lin.Y, guess, tol)
    if sol is None:
        raise RuntimeError(
            f"solve_bvp did not converge for p_hat={p_hat}, Y_O={outer_ratio}, nu={nu}; "
            f"p_hat={p_hat} is probably above the limit pressure (see limit_pressure)"
        )
    return _bvp_state(sol, beta, p_hat, outer_ratio, nu, n)


def bubble_equilibrium(
    p_hat: float, outer_ratio: float, nu: float, *, gas_pressure: float = 0.0, kappa: float = 1.0,
    ambient: float = 0.0, inner_tension: float = 0.0, outer_tension: float = 0.0, tol: float = 1e-10, n: int = 201,
) -> RadialState:
    """Finite-strain equilibrium with a gas, ambient pressure and surface tensions (all over mu, lengths R_I).

    Boundary conditions on the Cauchy radial stress (P_r = tau_rr y^2/Y^2):
    tau_rr(1) = -(p_hat + p_g - 2 gamma_1/y(1)), p_g = gas_pressure y(1)^(-3 kappa)
    (the polytropic gas referred to the undeformed cavity; 0: no gas), and
    tau_rr(Y_O) = -(ambient + 2 gamma_2/y(Y_O)). The reference of the gas,
    surface-tension and ambient effects of the 3D studies.
    """
    beta = _check_input(p_hat, outer_ratio, nu, n)

    def inner_bc(za: np.ndarray) -> float:
        y1 = za[0]
        return za[1] + (p_hat + gas_pressure * y1 ** (-3.0 * kappa) - 2.0 * inner_tension / y1) * y1**2

    def outer_bc(zb: np.ndarray) -> float:
        y2 = zb[0]
        return zb[1] + (ambient + 2.0 * outer_tension / y2) * y2**2 / outer_ratio**2

    lin = linear_inflation(p_hat, outer_ratio, nu, n)
    guess = np.vstack([lin.y, lin.tau_rr * lin.y**2 / lin.Y**2])
    sol = _solve_radial_bvp(beta, outer_ratio, inner_bc, lin.Y, guess, tol, outer_bc)
    if sol is None:
        raise RuntimeError(f"solve_bvp did not converge for the bubble equilibrium at p_hat={p_hat}, Y_O={outer_ratio}, nu={nu}")
    return _bvp_state(sol, beta, p_hat, outer_ratio, nu, n)


def _thesis_rhs(beta: float) -> Callable[[float, np.ndarray], np.ndarray]:
    """(y, y')' from the thesis's ODE (2.98), solved for y''."""

    def rhs(Y: float, z: np.ndarray) -> np.ndarray:
        y, dy = z
        J2b = (dy * y**2 / Y**2) ** (2.0 * beta)
        right = (4.0 * beta * dy / Y - 4.0 * beta * dy**2 / y + 2.0 * dy / Y - 2.0 * dy**2 / y) + J2b * (
            2.0 * y * dy**2 / Y**2 - 2.0 * dy**3 / Y
        )
        return np.array([dy, right / (dy**2 * J2b + 1.0 + 2.0 * beta)])

    return rhs


def _inner_slope(y1: float, p_hat: float, beta: float) -> float:
    """y'(1) from the thesis's inner condition (2.99) for a given y(1).

    (2.99) divided by y'(1) is (y1^2 s)^(-2 beta)/s - p_hat y1^2 - s = 0,
    strictly decreasing in s > 0. It is solved in logarithms,
    -2 beta ln(y1^2 s) - ln s - ln(p_hat y1^2 + s) = 0 (the same sign where
    p_hat y1^2 + s > 0, and the left side positive elsewhere), because the
    power overflows at beta ~ 2500 (nu = 0.4999) as soon as the bracket is
    widened; the bracket is widened until it changes sign.
    """

    def g(s: float) -> float:
        rest = p_hat * y1**2 + s
        if rest <= 0.0:
            return math.inf
        return -2.0 * beta * math.log(y1**2 * s) - math.log(s) - math.log(rest)

    lo, hi = 0.5, 2.0
    while g(lo) <= 0.0:
        lo *= 0.5
    while g(hi) >= 0.0:
        hi *= 2.0
    return brentq(g, lo, hi, xtol=1e-15, rtol=4.0 * np.finfo(float).eps)


def _shoot(y1: float, p_hat: float, outer_ratio: float, beta: float, t_eval: np.ndarray | None = None) -> Any:
    """Integrate (2.98) from Y = 1 with y(1) = y1, y'(1) from (2.99); None if it breaks down."""
    with np.errstate(all="ignore"):
        dy1 = _inner_slope(y1, p_hat, beta)
        sol = solve_ivp(
            _thesis_rhs(beta), (1.0, outer_ratio), [y1, dy1], method="DOP853",
            rtol=1e-12, atol=1e-14, t_eval=t_eval,
        )
    if sol.status != 0 or not np.all(np.isfinite(sol.y)) or np.any(sol.y <= 0.0):
        return None
    return sol


def _outer_mismatch(y1: float, p_hat: float, outer_ratio: float, beta: float) -> float:
    """y'(Y_O) - (Y_O/y(Y_O))^(2 beta/(beta+1)), the residual of (2.100); nan if the shot fails."""
    sol = _shoot(y1, p_hat, outer_ratio, beta)
    if sol is None:
        return np.nan
    y_o, dy_o = sol.y[:, -1]
    return dy_o - (outer_ratio / y_o) ** (2.0 * beta / (beta + 1.0))


def _nonlinear_shooting(p_hat: float, outer_ratio: float, nu: float, beta: float, tol: float, n: int) -> RadialState:
    """Find y(1) by brentq so that the shot from (2.99) satisfies (2.100).

    The trial inner displacement is stepped geometrically (factor 1.1) from
    half the linear one; the first sign change of the (2.100) residual
    brackets the root on the stable (pressure-controlled) branch.
    """
    if p_hat == 0.0:
        Y = np.linspace(1.0, outer_ratio, n)
        return _state(Y, Y, np.ones_like(Y), p_hat, outer_ratio, nu)
    A, B = _linear_coefficients(outer_ratio, beta)
    d = 0.5 * p_hat * (A + B)
    a, fa = 1.0 + d, _outer_mismatch(1.0 + d, p_hat, outer_ratio, beta)
    bracket = None
    while np.isfinite(fa) and abs(d) < _MAX_STRETCH and 1.0 + d > 0.0:
        d *= _SCAN_FACTOR
        b, fb = 1.0 + d, _outer_mismatch(1.0 + d, p_hat, outer_ratio, beta)
        if np.isfinite(fb) and np.sign(fb) != np.sign(fa):
            bracket = (a, b)
            break
        a, fa = b, fb
    if bracket is None:
        raise RuntimeError(
            f"shooting found no y(1) satisfying (2.100) for p_hat={p_hat}, Y_O={outer_ratio}, nu={nu}; "
            f"p_hat={p_hat} is probably above the limit pressure (see limit_pressure)"
        )
    y1 = brentq(_outer_mismatch, *bracket, args=(p_hat, outer_ratio, beta), xtol=tol * 1e-3, rtol=4.0 * np.finfo(float).eps)
    Y = np.linspace(1.0, outer_ratio, n)
    sol = _shoot(y1, p_hat, outer_ratio, beta, t_eval=Y)
    return _state(Y, sol.y[0], sol.y[1], p_hat, outer_ratio, nu)


def nonlinear_inflation(
    p_hat: float, outer_ratio: float, nu: float, *, method: str = "bvp", tol: float = 1e-10, n: int = 201
) -> RadialState:
    """Finite-strain inflation under inner pressure p_hat = p/mu, sampled on n points of Y in [1, Y_O].

    method "bvp": solve_bvp (tolerance tol) on the (y, P_r) system of this module,
    started from the linear solution.  method "shooting": the thesis's ODE
    (2.98) from Y = 1 with (2.99) (solve_ivp, rtol 1e-12), y(1) found by
    brentq to an absolute tolerance of 1e-3 tol so that (2.100) holds.
    J is the exact det F.  Raises ValueError for bad input and RuntimeError
    when no solution is found (p_hat above the limit pressure).
    """
    beta = _check_input(p_hat, outer_ratio, nu, n)
    if method == "bvp":
        return _nonlinear_bvp(p_hat, outer_ratio, nu, beta, tol, n)
    if method == "shooting":
        return _nonlinear_shooting(p_hat, outer_ratio, nu, beta, tol, n)
    raise ValueError(f"method must be 'bvp' or 'shooting', got {method!r}")


class StretchControl:
    """Displacement control of the 1D shell: p_hat = -P_r(1)/y(1)^2 for a prescribed inner stretch y(1).

    Each stretch's BVP (y(1) given, P_r(Y_O) = 0) is started from the solved
    stretch nearest to it (the linear solution for the first)."""

    def __init__(self, outer_ratio: float, nu: float):
        self.outer_ratio, self.nu = outer_ratio, nu
        self.beta = _check_shell(outer_ratio, nu)
        A, B = _linear_coefficients(outer_ratio, self.beta)
        self._linear = linear_inflation(0.05 / (A + B), outer_ratio, nu)
        self._solved: dict[float, Any] = {}

    def pressure(self, stretch: float) -> float:
        """p_hat at inner stretch y(1) = ``stretch`` (RuntimeError if the BVP fails)."""
        if stretch == 1.0:
            return 0.0
        if self._solved:
            near = min(self._solved, key=lambda s: abs(s - stretch))
            mesh = self._solved[near].x
            y0, P0 = self._solved[near].sol(mesh)
            guess = np.vstack([np.cbrt(y0**3 + stretch**3 - near**3), P0])
        else:
            lin = self._linear
            mesh = lin.Y
            guess = np.vstack([lin.y, lin.tau_rr * lin.y**2 / lin.Y**2])
        sol = _solve_radial_bvp(self.beta, self.outer_ratio, lambda za: za[0] - stretch, mesh, guess, 1e-10)
        if sol is None:
            raise RuntimeError(
                f"displacement-controlled BVP failed at y(1)={stretch} for Y_O={self.outer_ratio}, nu={self.nu}"
            )
        self._solved[stretch] = sol
        return float(-sol.y[1, 0] / stretch**2)


def inflation_pressures(stretches, outer_ratio: float, nu: float) -> np.ndarray:
    """p_hat = p/mu of the 1D equilibrium at each inner stretch y(1) (the pressure-volume curve, both branches).

    Displacement control: solved in increasing order of stretch, each from its
    nearest solved neighbour, so that the curve is followed through the limit point."""
    pressure = StretchControl(outer_ratio, nu).pressure
    stretches = np.asarray(stretches, dtype=float)
    out = np.empty_like(stretches)
    for i in np.argsort(stretches):
        out[i] = pressure(float(stretches[i]))
    return out


def limit_pressure(outer_ratio: float, nu: float) -> tuple[float, float]:
    """Maximum inner pressure p_hat_max = p_max/mu and the inner stretch y(1) at which it occurs.

    Displacement control (``StretchControl``): the stretch is stepped
    (continuation from the nearest solved stretch) until p_hat decreases, and
    the maximum is refined by minimize_scalar (bounded) on the last three steps.
    """
    pressure = StretchControl(outer_ratio, nu).pressure
    stretches = [1.0, 1.05]
    pressures = [0.0, pressure(1.05)]
    while pressures[-1] >= pressures[-2]:
        stretches.append(1.0 + (stretches[-1] - 1.0) * 1.2)
        if stretches[-1] > _MAX_STRETCH:
            raise RuntimeError(f"no limit point of p_hat(y(1)) up to y(1)={_MAX_STRETCH} for Y_O={outer_ratio}, nu={nu}")
        pressures.append(pressure(stretches[-1]))
    res = minimize_scalar(
        lambda s: -pressure(s), bounds=(stretches[-3], stretches[-1]), method="bounded", options={"xatol": 1e-8}
    )
    return float(-res.fun), float(res.x)
