"""What generalised-alpha does to one undamped linear mode: its discrete frequency and decay per step.

Chung & Hulbert (1993), J. Appl. Mech. 60, 371: for u'' + omega^2 u = 0 with
step h, the scheme (their convention, the balance taken at t_{n+1-alpha})

    (1 - a_m) a_{n+1} + a_m a_n + omega^2 ((1 - a_f) u_{n+1} + a_f u_n) = 0,
    u_{n+1} = u_n + h v_n + h^2 ((1/2 - beta) a_n + beta a_{n+1}),
    v_{n+1} = v_n + h ((1 - gamma) a_n + gamma a_{n+1}),

    a_m = (2 rho_inf - 1)/(rho_inf + 1), a_f = rho_inf/(rho_inf + 1),
    gamma = 1/2 - a_m + a_f, beta = (1 - a_m + a_f)^2 / 4,

maps (u, h v, h^2 a) by a 3x3 amplification matrix. Its complex pair
|lambda| e^(+-i Omega_h) gives the discrete angular frequency Omega_h / h and
the decay rate -ln|lambda| / h of the mode. rho_inf = 1 is the trapezoidal
rule (average acceleration): |lambda| = 1, Omega_h = 2 atan(omega h / 2).
numpy only; derived here, independently of PETSc's TSALPHA2 parameters.
"""

from __future__ import annotations

import math

import numpy as np


def amplification_matrix(rho_inf: float, omega_h: float) -> np.ndarray:
    """The matrix mapping (u, h v, h^2 a) over one step of a mode with omega h = ``omega_h``."""
    a_m = (2 * rho_inf - 1) / (rho_inf + 1)
    a_f = rho_inf / (rho_inf + 1)
    gamma = 0.5 - a_m + a_f
    beta = 0.25 * (1 - a_m + a_f) ** 2
    w2 = omega_h ** 2
    # unknowns x = (u, h v, h^2 a); rows: balance, displacement update, velocity update
    new = np.array([[(1 - a_f) * w2, 0.0, 1 - a_m],
                    [1.0, 0.0, -beta],
                    [0.0, 1.0, -gamma]])
    old = np.array([[-a_f * w2, 0.0, -a_m],
                    [1.0, 1.0, 0.5 - beta],
                    [0.0, 1.0, 1 - gamma]])
    return np.linalg.solve(new, old)


def discrete_mode(rho_inf: float, omega: float, h: float) -> tuple[float, float]:
    """(discrete angular frequency, decay rate), both per unit time, of a mode omega integrated with step h."""
    eigenvalues = np.linalg.eigvals(amplification_matrix(rho_inf, omega * h))
    principal = eigenvalues[np.argmax(np.abs(eigenvalues.imag))]
    return abs(math.atan2(principal.imag, principal.real)) / h, -math.log(abs(principal)) / h
