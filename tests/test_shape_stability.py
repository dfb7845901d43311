"""The shape-stability model (workbench/reduced/shape_stability.py) against exact and independent references.

The model linearises the nonlinear shell about a radially symmetric state, exact in angle and discretised in the
radius. Each test holds one of its limits to a reference it was not built from: about the stress-free state the
exact frequency equation of the hollow sphere (references/sphere_modes.py, in vacuum and in a liquid); held static
under outer pressure, Zoelly's thin-shell buckling load (and, in test_modes.py, the 3D buckling study); about the
free radial motion, the Floquet multipliers of an undisturbed shell, which must be the linear frequencies.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.reduced import shape_stability as shapes
from workbench.references import sphere_modes

pytestmark = pytest.mark.fast

THIN, THICK, NU = 1.02, 1.5, 0.48
WATER = 1000.0 / 1100.0  # rho_L / rho of the thesis's shell


def positive_frequencies(model, **kwargs) -> np.ndarray:
    values = shapes.frequencies_squared(model, **kwargs)
    return np.sqrt(values[values > 1e-8])


@pytest.mark.parametrize("ratio, nu", [(THIN, NU), (THICK, 0.3)])
@pytest.mark.parametrize("n", [2, 3, 4, 6, 12])
def test_stress_free_frequencies_are_the_exact_ones(ratio, nu, n):
    """About the stress-free state the two lowest spheroidal frequencies of each degree are the roots of the exact
    frequency equation. Measured: up to 1.5e-9 relative on the thin shell (one element), 1.6e-7 on the thick one (five
    elements; n = 12 the largest); asserted 1e-6, far inside the 0.1 % a Floquet result needs."""
    model = shapes.shape_model(n, ratio, nu)
    exact = sphere_modes.spheroidal_frequencies(n, ratio, nu, count=2)
    assert positive_frequencies(model)[:2] == pytest.approx(exact, rel=1e-6)


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_liquid_added_mass_gives_the_exact_liquid_loaded_frequencies(n):
    """Water outside the thesis's shell: the added mass rho_L R_O/(n + 1) on the outer face's normal motion gives
    the roots of the exact frequency equation with the liquid's pressure at the outer face (measured 3.5e-10; the
    n = 2 frequency falls to 0.29 of the one in vacuum, so a missing or doubled added mass fails by far)."""
    model = shapes.shape_model(n, THIN, NU, liquid=WATER)
    exact = sphere_modes.spheroidal_frequencies(n, THIN, NU, count=2, liquid=WATER)
    assert positive_frequencies(model)[:2] == pytest.approx(exact, rel=1e-6)


def test_volume_hessian_is_that_of_a_sphere_under_its_own_normal_motion():
    """The pressure stiffness's volume Hessian: for n = 1 a normal displacement a P_1 with the tangential b dP_1/dTheta
    = -a (b = a) is a rigid translation, which encloses the same volume, so the Hessian annihilates (1, 1); and a
    normal displacement alone adds int y a^2 P^2 (the second order of int (y + a P)^3 / 3), per 2 pi."""
    H = shapes._volume_hessian(1, 1.3)
    assert H @ np.array([1.0, 1.0]) == pytest.approx([0.0, 0.0], abs=1e-10)
    for n in (2, 5):
        x, w = np.polynomial.legendre.leggauss(20)
        P = np.polynomial.legendre.legval(x, [0] * n + [1])
        assert shapes._volume_hessian(n, 1.3)[0, 0] == pytest.approx(2 * 1.3 * np.sum(w * P ** 2), rel=1e-9)


def test_static_limit_is_zoellys_buckling_within_thin_shell_accuracy():
    """Held static at the radial equilibrium under outer follower pressure, the lowest degree to lose stability is
    n = 12 at 1.027 times Zoelly's thin-shell p_cr = 2E(H/R)^2/sqrt(3(1 - nu^2)) (thin-shell theory neglects
    O(H/R) terms; thin-shell theory's degree is 12.4). A grid of twice the degree gives the same load to 1e-6."""
    zoelly = sphere_modes.zoelly_buckling_pressure(THIN, NU)
    pressure, degree = shapes.buckling_pressure(THIN, NU, range(2, 20), 1.5 * zoelly)
    assert degree == 12
    assert 1.0 < pressure / zoelly < 1.05
    finer, _ = shapes.buckling_pressure(THIN, NU, range(12, 13), 1.5 * zoelly, elements=2, degree=4)
    assert pressure == pytest.approx(finer, rel=1e-6)


def test_floquet_multipliers_of_an_undisturbed_shell_are_its_linear_frequencies():
    """Released from a vanishing load the shell does not move: every multiplier lies on the unit circle (measured
    ||mu| - 1| up to 9e-13) and the lowest three degree-2 frequencies reappear as exp(+-i omega T): phase errors of
    2.7e-9 and 5e-8 of omega T for the two shape modes, 3.2e-4 for the thickness mode at omega = 157 (velocity
    Verlet's (omega h)^2 error at this step); asserted 1e-3."""
    model = shapes.shape_model(2, THIN, NU)
    result = shapes.floquet(model, inner_pressure=1e-9)
    assert np.abs(result.multipliers) == pytest.approx(1.0, abs=1e-9)
    angles = np.abs(np.angle(result.multipliers))
    for omega in sphere_modes.spheroidal_frequencies(2, THIN, NU, count=3):
        wrapped = math.remainder(omega * result.period, 2 * math.pi)
        assert np.min(np.abs(angles - abs(wrapped))) < 1e-3 * omega * result.period


@pytest.mark.slow
def test_floquet_growth_of_the_headline_release_is_degree_fourteen():
    """The thesis's shell released from p = 0.01 mu: degree 2 is stable over a period (|mu| = 1), degree 14 grows
    fastest of 12, 14 and 16 (measured 75.5, 190.4 and 140.7 a period), the degree that dominates the 3D headline
    run's shape motion (an independent, mesh-based result). The step is converged: at half the step the growth of
    degree 14 moves by 6.6e-5 of itself (asserted 1e-4). 190.4 is this model's own value, pinned as a regression (1 %)."""
    growth = {n: shapes.floquet(shapes.shape_model(n, THIN, NU), inner_pressure=0.01).growth_per_period
              for n in (2, 12, 14, 16)}
    assert growth[2] == pytest.approx(1.0, abs=1e-9)
    assert growth[14] > max(growth[12], growth[16])
    assert growth[14] == pytest.approx(190.4, rel=0.01)
    halved = shapes.floquet(shapes.shape_model(14, THIN, NU), inner_pressure=0.01, cfl=0.5 * shapes.CFL)
    assert halved.growth_per_period == pytest.approx(growth[14], rel=1e-4)
