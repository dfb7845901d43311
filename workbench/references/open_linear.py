"""The thesis's linearised open-shell equations (3.89), (3.105)-(3.110), evaluated for given f and g.

The thesis writes the deformation as y = Y + p_hat f(Y, Theta) and
theta = Theta + p_hat g(Theta) (the kinematic constraint: g does not depend
on Y); p_hat = 1 here, f and g are the displacement fields per unit load.
Every function takes ``d``, a dict of arrays of f and g and their
derivatives: f, f_Y, f_T, f_YY, f_TT, f_YT, g, g_T, g_TT (T for Theta), and
returns the equation's residual with its scale (the sum of the absolute
values of its terms), so a residual is judged against what it balances.

(3.105) as printed has one term too many: linear elasticity's angular
equilibrium with u_r = f, u_theta = Y g gives -Y (2 beta + 2 cos^2 Theta) g
csc^2 Theta where the thesis has -Y (1 + 2 beta + cos^2 Theta) g csc^2
Theta, i.e. an extra -Y g. The homogeneous strain u = (x, y, -2 z) (f = Y
(sin^2 - 2 cos^2), g = 3/2 sin 2 Theta, an exact solution) satisfies (3.89)
and the corrected equation, and leaves -Y g in (3.105)
(``tests/test_open_linear.py``). ``angular_equation(corrected=True)`` is that
correction. ``unconstrained=True`` adds the terms of g_Y (g depending on Y,
which the constraint forbids and a 3D solution has): with it both equations
are linear elasticity's equilibrium for u_r = f, u_theta = Y g(Y, Theta).
"""

from __future__ import annotations

import numpy as np


def radial_equation(Y: np.ndarray, T: np.ndarray, d: dict, beta: float,
                    unconstrained: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(3.89) moved to one side (plus -(2 beta + 1) Y^2 (g_YT + cot g_Y) if ``unconstrained``): (residual, scale)."""
    cot = 1.0 / np.tan(T)
    terms = [(4 * beta + 4) * d["f"], -(4 * beta + 4) * Y * d["f_Y"], -cot * d["f_T"], -d["f_TT"],
             -2 * Y ** 2 * (beta + 1) * d["f_YY"], 2 * Y * d["g"] * cot, 2 * Y * d["g_T"]]
    if unconstrained:
        terms += [-(2 * beta + 1) * Y ** 2 * d["g_YT"], -(2 * beta + 1) * Y ** 2 * cot * d["g_Y"]]
    return sum(terms), sum(np.abs(t) for t in terms)


def angular_equation(Y: np.ndarray, T: np.ndarray, d: dict, beta: float, corrected: bool = False,
                     unconstrained: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(3.105) as printed, or with its g csc^2 coefficient corrected to 2 beta + 2 cos^2 Theta
    (and, if ``unconstrained``, plus 4 Y^2 g_Y + Y^3 g_YY): (residual, scale)."""
    cot, csc2 = 1.0 / np.tan(T), 1.0 / np.sin(T) ** 2
    coefficient = 2 * beta + 2 * np.cos(T) ** 2 if corrected else 1 + 2 * beta + np.cos(T) ** 2
    terms = [-Y * coefficient * d["g"] * csc2, 2 * Y * (1 + beta) * cot * d["g_T"], 2 * Y * (1 + beta) * d["g_TT"],
             4 * (1 + beta) * d["f_T"], Y * (1 + 2 * beta) * d["f_YT"]]
    if unconstrained:
        terms += [4 * Y ** 2 * d["g_Y"], Y ** 3 * d["g_YY"]]
    return sum(terms), sum(np.abs(t) for t in terms)


def radial_stress(Y: np.ndarray, T: np.ndarray, d: dict, beta: float) -> np.ndarray:
    """tau_yy / p_hat from (3.106); (3.109) sets it to 0 on Y = 1 and Y = Y_O."""
    return 4 * beta * d["f"] / Y + (2 * beta + 2) * d["f_Y"] + 2 * beta * d["g_T"] + 2 * beta * d["g"] / np.tan(T)


def hoop_stress(Y: np.ndarray, T: np.ndarray, d: dict, beta: float) -> np.ndarray:
    """tau_thth / p_hat from (3.107); (3.110) sets it to 1 on the rim Theta = Theta_op."""
    return (4 * beta + 2) * d["f"] / Y + 2 * beta * d["f_Y"] + (2 * beta + 2) * d["g_T"] + 2 * beta * d["g"] / np.tan(T)


def grid_derivatives(Y: np.ndarray, T: np.ndarray, f: np.ndarray, g: np.ndarray) -> dict:
    """The dict ``d`` from f, g sampled on the grid Y (rows) x T (columns), by differences: second order except
    for second derivatives on the two outermost rows or columns (first order there)."""
    f_Y, f_T = np.gradient(f, Y, T, edge_order=2)
    g_Y, g_T = np.gradient(g, Y, T, edge_order=2)
    return {"f": f, "f_Y": f_Y, "f_T": f_T, "f_YY": np.gradient(f_Y, Y, axis=0, edge_order=2),
            "f_TT": np.gradient(f_T, T, axis=1, edge_order=2), "f_YT": np.gradient(f_Y, T, axis=1, edge_order=2),
            "g": g, "g_T": g_T, "g_TT": np.gradient(g_T, T, axis=1, edge_order=2), "g_Y": g_Y,
            "g_YY": np.gradient(g_Y, Y, axis=0, edge_order=2), "g_YT": np.gradient(g_Y, T, axis=1, edge_order=2)}
