"""The thesis's linearised open-shell equations against an exact solution of linear elasticity."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.references import open_linear

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)

BETA = 12.0


def _homogeneous_strain(Y, T):
    """u = (x, y, -2 z): u_r = Y (sin^2 - 2 cos^2), u_theta = 3 Y sin cos, so f and g = u_theta / Y with their derivatives."""
    s, c = np.sin(T), np.cos(T)
    f = Y * (s ** 2 - 2 * c ** 2)
    return {"f": f, "f_Y": s ** 2 - 2 * c ** 2, "f_T": 6 * Y * s * c, "f_YY": 0 * Y, "f_TT": 6 * Y * np.cos(2 * T),
            "f_YT": 6 * s * c, "g": 1.5 * np.sin(2 * T) + 0 * Y, "g_T": 3 * np.cos(2 * T) + 0 * Y,
            "g_TT": -6 * np.sin(2 * T) + 0 * Y}


@pytest.fixture
def grid():
    return np.meshgrid(np.linspace(1.0, 1.1, 5), np.linspace(0.3, 2.5, 23), indexing="ij")


def test_radial_equation_holds_and_printed_angular_equation_does_not(grid):
    """The homogeneous strain u = (x, y, -2z) is an exact solution with g = g(Theta).

    (3.89) vanishes for it, the corrected angular equation vanishes, and the
    printed (3.105) leaves exactly -Y g: its g csc^2 coefficient has 1 + 2 beta + cos^2
    where equilibrium gives 2 beta + 2 cos^2.
    """
    Y, T = grid
    d = _homogeneous_strain(Y, T)
    radial, scale = open_linear.radial_equation(Y, T, d, BETA)
    assert np.max(np.abs(radial) / scale) < 1e-13
    corrected, scale = open_linear.angular_equation(Y, T, d, BETA, corrected=True)
    assert np.max(np.abs(corrected) / scale) < 1e-13
    printed, _ = open_linear.angular_equation(Y, T, d, BETA)
    assert np.allclose(printed, -Y * d["g"], rtol=1e-12, atol=1e-12)


def test_linearised_stresses_are_those_of_linear_elasticity(grid):
    """(3.106)/(3.107) for the homogeneous strain: sigma = 2 eps + 2 beta tr(eps) I with eps = diag(1, 1, -2) (Cartesian).

    tr eps = 0, so sigma = 2 eps: sigma_rr = 2 (sin^2 - 2 cos^2), sigma_thth = 2 (cos^2 - 2 sin^2).
    """
    Y, T = grid
    d = _homogeneous_strain(Y, T)
    s2, c2 = np.sin(T) ** 2, np.cos(T) ** 2
    assert np.allclose(open_linear.radial_stress(Y, T, d, BETA), 2 * (s2 - 2 * c2), atol=1e-12)
    assert np.allclose(open_linear.hoop_stress(Y, T, d, BETA), 2 * (c2 - 2 * s2), atol=1e-12)


def test_grid_derivatives_are_second_order():
    """Away from the grid's edges (where second derivatives are first order) differences converge at rate 2 to the exact ones."""
    errors = []
    for n in (23, 45):
        Y, T = np.meshgrid(np.linspace(1.0, 1.1, 5), np.linspace(0.3, 2.5, n), indexing="ij")
        exact = _homogeneous_strain(Y, T)
        d = open_linear.grid_derivatives(Y[:, 0], T[0], exact["f"], exact["g"])
        inner = (slice(1, -1), slice(2, -2))
        errors.append({key: np.max(np.abs(d[key] - exact[key])[inner]) for key in ("f_T", "f_TT", "f_YT", "g_T", "g_TT")})
        assert np.max(np.abs(d["g_Y"])) < 1e-12
        assert np.max(np.abs(d["f_Y"] - exact["f_Y"])) < 1e-12  # f is linear in Y
    for key, coarse in errors[0].items():
        assert coarse / errors[1][key] > 3.5, key


def test_unconstrained_equations_hold_for_a_translation(grid):
    """u = e_z (f = cos Theta, g = -sin Theta / Y) is exact but has g depending on Y, which the thesis excludes.

    The equations with the g_Y terms (linear elasticity) vanish for it; the
    thesis's constrained (3.89) does not, so a 3D solution is judged by both.
    """
    Y, T = grid
    s, c = np.sin(T), np.cos(T)
    d = {"f": c + 0 * Y, "f_Y": 0 * Y, "f_T": -s + 0 * Y, "f_YY": 0 * Y, "f_TT": -c + 0 * Y, "f_YT": 0 * Y,
         "g": -s / Y, "g_T": -c / Y, "g_TT": s / Y, "g_Y": s / Y ** 2, "g_YY": -2 * s / Y ** 3, "g_YT": c / Y ** 2}
    for equation in (open_linear.radial_equation, open_linear.angular_equation):
        kwargs = {"corrected": True} if equation is open_linear.angular_equation else {}
        residual, scale = equation(Y, T, d, BETA, unconstrained=True, **kwargs)
        assert np.max(np.abs(residual) / scale) < 1e-13
    constrained, scale = open_linear.radial_equation(Y, T, d, BETA)
    assert np.max(np.abs(constrained) / scale) > 0.1
