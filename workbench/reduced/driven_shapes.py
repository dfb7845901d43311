"""Parametric shape stability of the shell driven by ultrasound in a liquid, many driving states at once.

The base state is the periodic radial motion of the shell (no gas inside)
under the far-field pressure P_A sin(omega t) of an inviscid liquid: the 1D
radial grid of references/radial_grid.py with the Rayleigh-Plesset pressure
on the outer face (shape_stability.RadialBase's equations), of period
T = 2 pi / omega. An undamped driven shell has no transient that dies out, so
the periodic motion is found by shooting: Newton's method on the state at
t = 0 such that one period returns it, from the linear forced response.

Each degree n is then linearised about that motion exactly as in
shape_stability.floquet (the same operators, the same liquid terms, plus the
far-field pressure in the outer face's follower load), and its monodromy over
one period gives the Floquet multipliers. The degree's modes far above the
drive (the shell's thickness modes) follow quasi-statically and are condensed
out. Both the base motion and the perturbation take a fixed number of steps a
period, each a triple jump of implicit-midpoint substeps (fourth order): the
step is unconditionally stable, so the thickness modes (frequencies some
thousand times the breathing one) do not set it, and on the linear
Hamiltonian perturbation each substep is the Cayley map, symplectic, so a
stable degree's multipliers stay on the unit circle. Every function takes a
batch of driving states (one per row) and steps them together.

Nondimensional as shape_stability: lengths by R_I, pressures by mu, time by
gamma = sqrt(rho R_I^2 / mu).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

from workbench.reduced.shape_stability import ShapeModel, effective_stiffness
from workbench.references.radial_grid import RadialGrid

#: Steps a driving period (base motion and perturbation).
STEPS_PER_PERIOD = 256
#: Each step is three implicit-midpoint substeps of these fractions of it (Yoshida's triple jump: symmetric, so of
#: fourth order, and symplectic on the perturbation). The states where the shell is close to buckling make K_eff a
#: near cancellation whose error the second-order midpoint rule alone amplifies (a multiplier phase 0.2 rad off at
#: 512 steps a period).
_CUBE_ROOT_TWO = 2.0 ** (1.0 / 3.0)
SUBSTEPS = (1.0 / (2.0 - _CUBE_ROOT_TWO), -_CUBE_ROOT_TWO / (2.0 - _CUBE_ROOT_TWO), 1.0 / (2.0 - _CUBE_ROOT_TWO))
#: A degree's modes of frequency above this times the drive's follow the shell quasi-statically (condensed): they
#: miss only the dynamic correction (omega_drive / omega)^2 < 1.6 % of their response and the parametric resonances
#: of order above 2 x this; the step then resolves every dynamic mode (omega h <= 2 pi x this / steps, 0.2 at 256).
QUASI_STATIC = 8.0
#: Newton's method on each step stops when the update is below this times the larger of the step's increment and
#: the displacement.
STEP_TOLERANCE = 1e-12
#: Shooting stops when one period returns the state to this, relative to the motion's amplitude (and at the
#: coarse start, to COARSE_TOLERANCE).
SHOOTING_TOLERANCE = 1e-10
COARSE_TOLERANCE = 1e-6
#: A driven motion whose radial or hoop strain passes this anywhere is outside the map (far past the buckling and
#: rupture strains of any shell the map is for, and where J^(-2 beta) makes the steps ill-conditioned).
MAX_STRAIN = 0.5


@dataclass(frozen=True)
class DrivenBase:
    """The periodic radial motions of a batch of driving states, at the midpoints of the substeps."""

    period: np.ndarray  # (B,) T = 2 pi / omega
    start: np.ndarray  # (B, 2 ndof) the periodic motion's (u, v) at t = 0
    fractions: np.ndarray  # (S,) each substep's length as a fraction of the period
    u: np.ndarray  # (S, B, ndof) displacement at the substep midpoints
    v: np.ndarray  # (S, B, ndof) velocity there
    a: np.ndarray  # (S, B, ndof) acceleration over each substep
    far_field: np.ndarray  # (S, B) P_inf / mu at the midpoints
    periodic: np.ndarray  # (B,) bool: shooting converged, every strain below MAX_STRAIN
    amplitude: np.ndarray  # (B,) the largest |u| at the inner face over the period


def _far_field(amplitude: np.ndarray, omega: np.ndarray, t: float) -> np.ndarray:
    """P_inf / mu = P_A sin(omega t) of each row at time t."""
    return amplitude * np.sin(omega * t)


@np.errstate(invalid="ignore", over="ignore", divide="ignore")  # a row past det F = 0 turns NaN, and is marked
def _step(grid: RadialGrid, liquid: float, u: np.ndarray, v: np.ndarray, h: np.ndarray, far: np.ndarray,
          tangent: tuple[np.ndarray, np.ndarray] | None = None):
    """One implicit-midpoint step of the radial motion for each row, (u, v) -> (u + D, 2 D / h - v) with D solving
    M_eff(mid) a = F(mid, D / h) at mid = u + D / 2, a = (2 D / h - 2 v) / h, by Newton's method on the rows still
    iterating. ``far`` is P_inf / mu at the midpoint. Returns the end (u, v), each row's converged flag, the
    midpoint acceleration a and, given ``tangent`` = (du, dv) (rows, ndof, m), its image under the step's exact
    derivative."""
    hh = h[:, None]
    far = np.broadcast_to(far, h.shape)
    delta = hh * v
    converged, broken = np.zeros(h.shape, dtype=bool), np.zeros(h.shape, dtype=bool)
    active = np.arange(h.size)
    for _ in range(30):  # Newton's method on the rows still iterating
        residual, parts = _step_residual(grid, liquid, u[active], v[active], delta[active], hh[active], far[active])
        jacobian, bad = _step_jacobian(grid, liquid, delta[active], hh[active], parts)
        bad |= ~np.all(np.isfinite(residual), axis=1)
        broken[active[bad]] = True
        active, residual, jacobian = active[~bad], residual[~bad], jacobian[~bad]
        correction = -np.linalg.solve(jacobian, residual[..., None])[..., 0]
        delta[active] += correction
        scale = np.maximum(np.max(np.abs(delta[active]), axis=1), np.max(np.abs(u[active]), axis=1))
        done = np.max(np.abs(correction), axis=1) <= STEP_TOLERANCE * np.maximum(scale, 1e-30)
        converged[active[done]] = True
        active = active[~done]
        if active.size == 0:
            break
    delta[broken] = np.nan
    end_v = 2.0 * delta / hh - v
    if tangent is None:
        return u + delta, end_v, converged, (end_v - v) / hh
    _, parts = _step_residual(grid, liquid, u, v, delta, hh, far)
    jacobian, _ = _step_jacobian(grid, liquid, delta, hh, parts)
    stiffness, mass, by_y = parts[3:]
    du, dv = tangent
    by_u = stiffness.copy()  # mid = u + D / 2 moves one for one with u
    by_u[:, -1, -1] += by_y
    d_delta = -np.linalg.solve(jacobian, by_u @ du - 2.0 / hh[:, :, None] * mass @ dv)
    return u + delta, end_v, converged, (end_v - v) / hh, (du + d_delta, 2.0 * d_delta / hh[:, :, None] - dv)


def _step_residual(grid: RadialGrid, liquid: float, u: np.ndarray, v: np.ndarray, delta: np.ndarray,
                   hh: np.ndarray, far: np.ndarray):
    """The step's residual M_eff a + f(mid) + the outer face's terms, and what its Jacobian needs: (mid, rate,
    acceleration, K(mid), M_eff, d/dy of the outer face's terms liquid (y^3 a_O + 3/2 y^2 v_O^2) + P_inf y^2)."""
    mid = u + 0.5 * delta
    rate = delta / hh
    acceleration = (2.0 * rate - 2.0 * v) / hh
    y = grid.outer_ratio + mid[:, -1]
    residual = acceleration @ grid.M + grid.internal_force(mid)
    residual[:, -1] += liquid * (y ** 3 * acceleration[:, -1] + 1.5 * y ** 2 * rate[:, -1] ** 2) + far * y ** 2
    by_y = liquid * (3.0 * y ** 2 * acceleration[:, -1] + 3.0 * y * rate[:, -1] ** 2) + 2.0 * far * y
    stiffness = grid.stiffness(mid)
    mass = np.broadcast_to(grid.M, stiffness.shape).copy()
    mass[:, -1, -1] += liquid * y ** 3
    return residual, (mid, rate, acceleration, stiffness, mass, by_y)


def _step_jacobian(grid: RadialGrid, liquid: float, delta: np.ndarray, hh: np.ndarray, parts
                   ) -> tuple[np.ndarray, np.ndarray]:
    """d residual / d D, and the rows that cannot be stepped (inadmissible or not finite: given the identity)."""
    mid, rate, _, stiffness, mass, by_y = parts
    y = grid.outer_ratio + mid[:, -1]
    jacobian = 2.0 / hh[:, :, None] ** 2 * mass + 0.5 * stiffness
    jacobian[:, -1, -1] += 0.5 * by_y + liquid * 3.0 * y ** 2 * rate[:, -1] / hh[:, 0]
    broken = ~(_admissible(grid, mid) & np.all(np.isfinite(jacobian), axis=(1, 2)))
    jacobian[broken] = np.eye(grid.ndof)
    return jacobian, broken


def _substeps(steps: int) -> np.ndarray:
    """The substeps' lengths as fractions of the period: ``steps`` triple jumps."""
    return np.tile(np.array(SUBSTEPS), steps) / steps


def _period_map(grid: RadialGrid, liquid: float, u: np.ndarray, v: np.ndarray, amplitude: np.ndarray,
                omega: np.ndarray, steps: int, record: bool = False, tangent: bool = False):
    """Integrate one driving period from (u, v) at t = 0 for each row: the end state, whether every step converged
    and stayed admissible, with ``record`` the midpoint states (u, v, a, P_inf) of every substep, and with
    ``tangent`` the derivative of the end state (u, v) by the start state (rows, 2 ndof, 2 ndof)."""
    period = 2.0 * np.pi / omega
    ok = np.ones(u.shape[0], dtype=bool)
    history = []
    n = grid.ndof
    derivative = (np.broadcast_to(np.eye(n, 2 * n), (u.shape[0], n, 2 * n)).copy(),
                  np.broadcast_to(np.eye(n, 2 * n, n), (u.shape[0], n, 2 * n)).copy()) if tangent else None
    t = 0.0
    for fraction in _substeps(steps):
        far = _far_field(amplitude, omega, (t + 0.5 * fraction) * period)
        end_u, end_v, converged, acceleration, *rest = _step(grid, liquid, u, v, fraction * period, far, derivative)
        derivative = rest[0] if rest else None
        ok &= converged & np.all(np.isfinite(end_u), axis=1)
        if record:
            history.append((0.5 * (u + end_u), 0.5 * (v + end_v), acceleration, far))
        u, v = end_u, end_v
        t += fraction
    ok &= _admissible(grid, u)
    recorded = tuple(np.stack(part) for part in zip(*history)) if record else None
    return u, v, ok, recorded, (np.concatenate(derivative, axis=1) if tangent else None)


def _admissible(grid: RadialGrid, u: np.ndarray) -> np.ndarray:
    """Rows whose strains stay below MAX_STRAIN in magnitude everywhere (so det F > 0 with room to spare)."""
    with np.errstate(invalid="ignore"):
        e_r, e_t = grid.strains(u)
        return np.all((np.abs(e_r) < MAX_STRAIN) & (np.abs(e_t) < MAX_STRAIN), axis=1)


def linear_response(grid: RadialGrid, liquid: float, amplitude: np.ndarray, omega: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The state at t = 0 of the forced linear response u = U sin(omega t) to P_A sin(omega t) on the outer face,
    (K0 - omega^2 M0) U = -P_A Y_O^2 e_O about the stress-free state: (u, v) = (0, omega U)."""
    mass = grid.M.copy()
    mass[-1, -1] += liquid * grid.outer_ratio ** 3
    K0 = grid.stiffness(np.zeros(grid.ndof))
    load = np.zeros((amplitude.size, grid.ndof))
    load[:, -1] = -amplitude * grid.outer_ratio ** 2
    U = np.linalg.solve(K0[None] - omega[:, None, None] ** 2 * mass[None], load[..., None])[..., 0]
    return np.zeros_like(U), omega[:, None] * U


def driven_base(grid: RadialGrid, liquid: float, amplitude: np.ndarray, omega: np.ndarray,
                steps: int = STEPS_PER_PERIOD) -> DrivenBase:
    """The periodic radial motion under P_inf = P_A sin(omega t) for each (P_A / mu, omega) pair, by shooting from
    the linear forced response (first at a quarter of the steps, which brings it close at a quarter of the cost);
    rows whose shooting does not converge are marked not ``periodic``."""
    amplitude, omega = np.asarray(amplitude, float), np.asarray(omega, float)
    u0, v0 = linear_response(grid, liquid, amplitude, omega)
    z = np.hstack([u0, v0])
    if steps >= 64:
        coarse, found, _ = _shoot(grid, liquid, amplitude, omega, z, steps // 4, COARSE_TOLERANCE)
        z[found] = coarse[found]
    z, periodic, (u, v, a, far) = _shoot(grid, liquid, amplitude, omega, z, steps, SHOOTING_TOLERANCE)
    return DrivenBase(2.0 * np.pi / omega, z, _substeps(steps), u, v, a, far, periodic,
                      np.max(np.abs(np.nan_to_num(u[:, :, 0])), axis=0))


def _shoot(grid: RadialGrid, liquid: float, amplitude: np.ndarray, omega: np.ndarray, z: np.ndarray, steps: int,
           tolerance: float, iterations: int = 12) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Newton's method on the start states z (B, 2 ndof) for one period to return them to ``tolerance`` relative:
    the start states, which rows are periodic, and each periodic row's recorded period (u, v, a, P_inf at the
    substep midpoints; NaN for the others), from the pass that found it periodic."""
    z = z.copy()
    B, n = amplitude.size, grid.ndof
    count = len(_substeps(steps))
    record = [np.full((count, B, n), np.nan), np.full((count, B, n), np.nan), np.full((count, B, n), np.nan),
              np.full((count, B), np.nan)]
    done, admissible = np.zeros(B, dtype=bool), np.ones(B, dtype=bool)
    for _ in range(iterations):
        active = np.flatnonzero(~done & admissible)
        if active.size == 0:
            break
        za = z[active]
        end_u, end_v, ok, recorded, derivative = _period_map(grid, liquid, za[:, :n], za[:, n:], amplitude[active],
                                                             omega[active], steps, record=True, tangent=True)
        mismatch = np.hstack([end_u, end_v]) - za
        jacobian = derivative - np.eye(2 * n)
        ok &= np.all(np.isfinite(jacobian), axis=(1, 2)) & np.all(np.isfinite(mismatch), axis=1)
        admissible[active[~ok]] = False
        scale = np.max(np.abs(za), axis=1)
        periodic = ok & (np.max(np.abs(mismatch), axis=1) <= tolerance * scale)  # the shell at rest: 0 <= 0
        for full, part in zip(record, recorded):
            full[:, active[periodic]] = part[:, periodic]
        done[active[periodic]] = True
        going = ok & ~periodic
        z[active[going]] = za[going] + np.linalg.solve(jacobian[going], -mismatch[going][..., None])[..., 0]
    return z, done & admissible, record


def monodromy_multipliers(model: ShapeModel, base: DrivenBase) -> np.ndarray:
    """The Floquet multipliers (B, 2 x 2N, NaN-padded) of degree n about each row's periodic motion: all NaN where
    the motion is not periodic, or where a condensed mode loses its stiffness.

    In the stress-free modes Phi of degree n (with the liquid's added mass), those of frequency omega_k above
    QUASI_STATIC times the drive's (the shell's thickness modes, and at high n its stretching branch) follow the
    shell quasi-statically: their inertia is dropped and they are condensed out of the stiffness,
    K_r = K_dd - K_dc K_cc^-1 K_cd (K_xy the blocks of Phi^T K_eff(t) Phi). A step need then only follow the
    dynamic modes (no aliasing of a mode the step cannot resolve onto a spurious resonance with the drive). Their
    Hamiltonian equations c' = M_r(t)^-1 p, p' = -K_r(t) c (M_r = Phi_d^T M(t) Phi_d) take Cayley steps at the
    base's midpoints, (M + h^2/4 K) c1 = (M - h^2/4 K) c0 + h p0, p1 = p0 - h/2 K (c0 + c1)."""
    size = model.size
    multipliers = np.full((base.periodic.size, 2 * size), np.nan, dtype=complex)
    values, modes = eigh(model.stiffness(), model.mass)
    omega = np.sqrt(np.maximum(values, 0.0))
    dynamic = np.maximum(np.searchsorted(omega, QUASI_STATIC * 2.0 * np.pi / base.period, side="right"), 1)
    for m in np.unique(dynamic[base.periodic]):
        rows = np.flatnonzero(base.periodic & (dynamic == m))
        multipliers[rows, :2 * m] = _condensed_multipliers(model, base, rows, modes, m)
    return multipliers


def _condensed_multipliers(model: ShapeModel, base: DrivenBase, rows: np.ndarray, modes: np.ndarray, m: int
                           ) -> np.ndarray:
    """The multipliers of ``rows`` with the first m of ``modes`` dynamic (see ``monodromy_multipliers``); NaN for a
    row whose condensed block K_cc stops being positive definite."""
    grid = model.grid
    period = base.period[rows][:, None, None]
    volume = model.pressure_stiffness("outer", 1.0)  # the volume Hessian is linear in the radius
    dynamic = modes[:, :m]
    shell_mass = dynamic.T @ model.shell_mass @ dynamic
    outer = dynamic[model.outer_node]  # the outer face's normal motion in each dynamic mode
    Q = np.broadcast_to(np.eye(m, 2 * m), (rows.size, m, 2 * m)).copy()
    P = np.broadcast_to(np.eye(m, 2 * m, m), (rows.size, m, 2 * m)).copy()
    stiff = np.ones(rows.size, dtype=bool)
    for k, fraction in enumerate(base.fractions):
        h = fraction * period
        u = base.u[k, rows]
        K = modes.T @ effective_stiffness(model, u, base.v[k, rows], base.a[k, rows], base.far_field[k, rows],
                                          volume) @ modes
        if m < modes.shape[1]:
            condensed = K[:, m:, m:]
            try:
                np.linalg.cholesky(condensed)  # positive definite: the common case, cheaply
            except np.linalg.LinAlgError:
                stiff &= np.linalg.eigvalsh(condensed)[:, 0] > 0.0
            K = K[:, :m, :m] - K[:, :m, m:] @ np.linalg.solve(condensed, K[:, m:, :m])
        M = shell_mass + model.liquid_mass(grid.outer_ratio + u[:, -1])[:, None, None] * np.outer(outer, outer)
        Kh = 0.25 * h ** 2 * K
        Q_new = np.linalg.solve(M + Kh, (M - Kh) @ Q + h * P)
        P = P - 0.5 * h * K @ (Q + Q_new)
        Q = Q_new
    multipliers = np.linalg.eigvals(np.concatenate([Q, P], axis=1))
    multipliers[~stiff] = np.nan
    return multipliers
