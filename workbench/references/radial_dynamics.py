"""Nonlinear radial elastodynamics of the shell: the collapse after the inner pressure is removed.

Thesis section 2.5, (2.120)-(2.131): the compressible neo-Hookean (Blatz)
shell of radial.py,

    W/mu = 1/2 (lam_r^2 + 2 lam_t^2 - 3) + (J^(-2 beta) - 1)/(2 beta),  J = lam_r lam_t^2,

in spherically symmetric motion r(R, t), nondimensional: Y = R/R_I in
[1, Y_O], y = r/R_I, stresses by mu, time by gamma = sqrt(rho_0 R_I^2/mu)
(so the reference density is 1).  The shell starts at rest in the inflated
equilibrium under the follower inner pressure p_hat and at t = 0 the pressure
is removed: both faces are traction free from then on.

The discretisation in the radius (energy, grid, static inflation, spectrum) is radial_grid.py's.

Time integration: velocity Stormer-Verlet (symplectic, second order) with a
fixed step.  It is explicit, so the step must resolve the highest discrete
mode omega_max (thickness modes are ~250x the breathing frequency for
Y_O = 1.02 already in the continuum, and the discrete spectrum goes further):
dt <= cfl * 2/omega_max, omega_max the square root of the largest
generalised eigenvalue of the tangent stiffness and M, taken over the
initial state, the stress-free state and the mirrored state -u_0 (the shell
undershoots to about that), cfl = 0.5 by default.  Second bound: the sudden
release of a surface load puts energy into every mode (a fraction ~ 3e-5 of
it into the first thickness mode for Y_O = 1.02, ~ 4e-3 for Y_O = 1.1), and
Verlet's energy error in a mode omega oscillates with relative amplitude
(omega dt)^2/4, so dt is also capped where the energy-weighted sum of these
predicts a drift of energy_tol (2.5e-7 by default; the measured drift sits at
the prediction).  For Y_O = 1.02, nu = 0.48 at the defaults (2 elements of
degree 4) omega_max ~ 1.2e4 (the continuum thickness modes are omega_n ~
800 (n - 1)), the energy bound gives dt ~ 4.3e-5, ~ 6.5e4 steps for 1.5
periods (~1 s); the breathing mode,
which carries the collapse time, has a phase error ~ (omega_1 dt)^2/24 ~ 1e-9,
but the thickness-mode ripple on y(1, t) (relative ~ 1e-5) makes the first
zero crossing depend on their phases: collapse times agree to a few 1e-6
between resolutions.  The zero crossings of
y(1, t) - 1 are located inside a step by the cubic Hermite interpolant of the
step's end positions and velocities (Verlet's natural dense output).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import brentq

from .breathing import breathing_frequency
from .radial_grid import DEFAULT_DEGREE, DEFAULT_ELEMENTS, RadialGrid, discrete_frequencies, radial_grid, static_inflation

DEFAULT_CFL = 0.5
DEFAULT_ENERGY_TOL = 2.5e-7


# --- the collapse ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RadialMotion:
    """Free radial motion after the release (nondimensional; time in gamma = sqrt(rho_0 R_I^2/mu)).

    t: the time steps; inner_displacement y(1, t) - 1 and outer_displacement
    y(Y_O, t) - Y_O at them; kinetic and strain: energies over 4 pi mu R_I^3
    (total over the shell); collapse_time: first downward zero crossing of
    the inner displacement (Hermite-interpolated in the step),
    outer_collapse_time the same for the outer displacement (nan if none
    within the run); period: time from the first to the third zero crossing
    of the inner displacement (nan if the run is too short);
    min_inner_displacement: the smallest sampled inner displacement (the
    undershoot below the stress-free radius); energy_drift:
    max |E(t) - E(0)| / E(0), E = kinetic + strain; dt, steps, omega_max:
    the Verlet step, its count and the highest discrete frequency it was
    chosen against; elements, degree: the discretisation; runtime: seconds.
    """

    t: np.ndarray
    inner_displacement: np.ndarray
    outer_displacement: np.ndarray
    kinetic: np.ndarray
    strain: np.ndarray
    collapse_time: float
    outer_collapse_time: float
    period: float
    min_inner_displacement: float
    energy_drift: float
    p_hat: float
    outer_ratio: float
    nu: float
    initial_inner_displacement: float
    dt: float
    steps: int
    omega_max: float
    elements: int
    degree: int
    runtime: float = field(default=0.0)


def _energy_step(disc: RadialGrid, u0: np.ndarray, energy_tol: float) -> float:
    """The Verlet step whose predicted relative energy oscillation, released from u0, is energy_tol.

    For a linear mode omega velocity Verlet conserves 1/2 v^2 + 1/2 omega^2
    (1 - (omega dt/2)^2) x^2 exactly, so the true energy of that mode
    oscillates by the fraction (omega dt)^2/4.  The release is the sudden
    removal of the load f(u0) (a force on the inner node only), so mode n
    (stress-free linearisation, M-orthonormal phi_n) receives the energy
    e_n = (phi_n . f)^2/(2 omega_n^2), and the drift is bounded by
    dt^2 sum(e_n omega_n^2)/(4 sum(e_n)).  (Measured drifts sit at this bound.)
    """
    lam, phi = eigh(disc.stiffness(np.zeros(disc.ndof)), disc.M)
    proj2 = (phi.T @ disc.internal_force(u0)) ** 2
    e = 0.5 * proj2 / np.maximum(lam, np.finfo(float).tiny)
    if not np.sum(e) > 0.0:
        return math.inf
    return math.sqrt(4.0 * energy_tol * np.sum(e) / np.sum(0.5 * proj2))


def _hermite_cubic(tau: float, x0: float, x1: float, m0: float, m1: float) -> float:
    """The cubic Hermite interpolant at tau in [0, 1] of end values x0, x1 and scaled slopes m0, m1."""
    t2, t3 = tau * tau, tau * tau * tau
    return (2 * t3 - 3 * t2 + 1) * x0 + (t3 - 2 * t2 + tau) * m0 + (-2 * t3 + 3 * t2) * x1 + (t3 - t2) * m1


def hermite_roots(t: np.ndarray, x: np.ndarray, v: np.ndarray, direction: int = 0) -> list[float]:
    """Zero crossings of the piecewise cubic Hermite interpolant of (t, x, x' = v).

    direction -1: downward only, +1 upward only, 0 both.  Only steps whose
    end values change sign (or reach 0 from a nonzero value) are searched.
    """
    s = np.sign(x)
    idx = np.nonzero((s[:-1] != 0.0) & (s[:-1] != s[1:]))[0]
    out = []
    for i in idx:
        if direction and np.sign(x[i + 1] - x[i]) != direction:
            continue
        h = t[i + 1] - t[i]
        x0, x1, m0, m1 = x[i], x[i + 1], v[i] * h, v[i + 1] * h

        if x1 == 0.0:
            out.append(float(t[i + 1]))
        else:
            out.append(float(t[i] + h * brentq(_hermite_cubic, 0.0, 1.0, args=(x0, x1, m0, m1), xtol=1e-15)))
    return out


def radial_collapse(
    p_hat: float,
    outer_ratio: float,
    nu: float,
    *,
    end_time: float | None = None,
    elements: int = DEFAULT_ELEMENTS,
    degree: int = DEFAULT_DEGREE,
    cfl: float = DEFAULT_CFL,
    energy_tol: float = DEFAULT_ENERGY_TOL,
) -> RadialMotion:
    """Release the shell from the discrete equilibrium at p_hat and integrate the free motion to end_time.

    end_time defaults to 1.5 linear periods 2 pi/omega_1 (three zero crossings
    of the inner displacement, so the period is measured).  The Verlet step
    is the smaller of cfl * 2/omega_max (stability) and the step whose
    predicted energy oscillation is energy_tol (see the module docstring),
    shortened so that an integer number of steps ends at end_time.
    """
    if not 0.0 < cfl < 1.0:
        raise ValueError(f"cfl must lie in (0, 1) (Verlet is stable for omega dt < 2), got {cfl}")
    start = time.perf_counter()
    disc = radial_grid(outer_ratio, nu, elements, degree)
    u = static_inflation(p_hat, disc)
    if end_time is None:
        end_time = 1.5 * 2.0 * math.pi / breathing_frequency(outer_ratio, nu)
    omega_max = max(discrete_frequencies(disc, w)[-1] for w in (u, np.zeros_like(u), -u))
    dt_max = min(cfl * 2.0 / omega_max, _energy_step(disc, u, energy_tol))
    steps = max(1, math.ceil(end_time / dt_max))
    dt = end_time / steps

    beta = disc.beta
    B = np.vstack([disc.Dq, disc.Nq / disc.Yq[:, None]])
    wY2 = disc.wq * disc.Yq**2
    C = -np.linalg.solve(disc.M, B.T * np.concatenate([wY2, 2.0 * wY2])[None, :])
    nq = disc.Yq.size
    two_beta = 2.0 * beta

    def accel(u: np.ndarray) -> np.ndarray:
        s = B @ u
        log_stretch = np.log1p(s)
        m = np.expm1(-two_beta * (log_stretch[:nq] + 2.0 * log_stretch[nq:]))
        m = np.concatenate([m, m])
        return C @ ((s * (2.0 + s) - m) / (1.0 + s))

    U = np.empty((steps + 1, disc.ndof))
    V = np.empty((steps + 1, disc.ndof))
    v = np.zeros_like(u)
    a = accel(u)
    U[0], V[0] = u, v
    half = 0.5 * dt
    for n in range(1, steps + 1):
        v = v + half * a
        u = u + dt * v
        a = accel(u)
        v = v + half * a
        U[n], V[n] = u, v
    if not np.all(np.isfinite(U)):
        raise RuntimeError("Verlet integration blew up (step above the stability limit?)")
    t = dt * np.arange(steps + 1)

    kinetic = np.empty(steps + 1)
    strain = np.empty(steps + 1)
    chunk = 4096
    for i in range(0, steps + 1, chunk):
        kinetic[i : i + chunk] = disc.kinetic_energy(V[i : i + chunk])
        strain[i : i + chunk] = disc.strain_energy(U[i : i + chunk])
    E = kinetic + strain
    E0 = E[0]
    drift = float(np.max(np.abs(E - E0)) / E0) if E0 > 0 else 0.0

    inner, outer = U[:, 0], U[:, -1]
    down_inner = hermite_roots(t, inner, V[:, 0], direction=-1)
    down_outer = hermite_roots(t, outer, V[:, -1], direction=-1)
    crossings = hermite_roots(t, inner, V[:, 0], direction=0)
    return RadialMotion(
        t=t,
        inner_displacement=inner.copy(),
        outer_displacement=outer.copy(),
        kinetic=kinetic,
        strain=strain,
        collapse_time=down_inner[0] if down_inner else math.nan,
        outer_collapse_time=down_outer[0] if down_outer else math.nan,
        period=crossings[2] - crossings[0] if len(crossings) >= 3 else math.nan,
        min_inner_displacement=float(inner.min()),
        energy_drift=drift,
        p_hat=p_hat,
        outer_ratio=outer_ratio,
        nu=nu,
        initial_inner_displacement=float(U[0, 0]),
        dt=dt,
        steps=steps,
        omega_max=float(omega_max),
        elements=elements,
        degree=degree,
        runtime=time.perf_counter() - start,
    )


@dataclass(frozen=True)
class ResolutionStudy:
    """Two runs of radial_collapse, the second with `refine` times the elements and half the step.

    rel_* are |fine - coarse| / |fine| of the collapse time, the outer collapse
    time, the period and the undershoot.
    """

    coarse: RadialMotion
    fine: RadialMotion
    rel_collapse_time: float
    rel_outer_collapse_time: float
    rel_period: float
    rel_min_inner_displacement: float


def resolution_study(
    p_hat: float,
    outer_ratio: float,
    nu: float,
    *,
    elements: int = DEFAULT_ELEMENTS,
    degree: int = DEFAULT_DEGREE,
    cfl: float = DEFAULT_CFL,
    energy_tol: float = DEFAULT_ENERGY_TOL,
    refine: int = 2,
    end_time: float | None = None,
) -> ResolutionStudy:
    """Run at (elements, cfl, energy_tol) and (refine * elements, cfl/2, energy_tol/4) and compare.

    The second run has at least twice the elements and half the time step of the first.
    """
    a = radial_collapse(
        p_hat, outer_ratio, nu, end_time=end_time, elements=elements, degree=degree, cfl=cfl, energy_tol=energy_tol
    )
    b = radial_collapse(
        p_hat, outer_ratio, nu, end_time=end_time, elements=refine * elements, degree=degree,
        cfl=0.5 * cfl, energy_tol=0.25 * energy_tol,
    )

    def rel(x: float, y: float) -> float:
        return abs(x - y) / abs(y)

    return ResolutionStudy(
        coarse=a,
        fine=b,
        rel_collapse_time=rel(a.collapse_time, b.collapse_time),
        rel_outer_collapse_time=rel(a.outer_collapse_time, b.outer_collapse_time),
        rel_period=rel(a.period, b.period),
        rel_min_inner_displacement=rel(a.min_inner_displacement, b.min_inner_displacement),
    )
