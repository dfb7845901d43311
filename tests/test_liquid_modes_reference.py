"""The exact frequency equation of a hollow elastic sphere loaded by an incompressible liquid outside
(workbench.references.sphere_modes with liquid = rho_L/rho_s), against two independent references: the radial
bubble model of workbench.references.bubble for n = 0, and the membrane shell in a liquid in the thin limit."""

from __future__ import annotations

import math

import pytest

from workbench.references import bubble, sphere_modes

pytestmark = pytest.mark.fast

#: rho_L/rho_s of water around the thesis's shell (1000 and 1100 kg/m^3).
WATER = 1000.0 / 1100.0


@pytest.mark.parametrize("outer_ratio, nu, liquid", [(1.02, 0.48, WATER), (1.1, 0.3, 0.5), (1.5, 0.45, 3.0),
                                                     (1.002, 0.48, WATER)])
def test_breathing_in_a_liquid_is_the_radial_bubble_models_root(outer_ratio, nu, liquid, verified):
    """n = 0: the propagator's root equals bubble.py's, which builds its own 2x2 determinant from j_1, y_1 with the
    Rayleigh-Plesset wall pressure rho_L b w^2 u, in SI units (measured 4e-16 to 1.2e-13; asserted 1e-10), and the
    liquid lowers it by about the thin shell's added-mass factor sqrt(1 + rho_L R_O/(rho_s H)) (measured within
    1-8 %, the thick shells' own departure from a membrane)."""
    mu, rho_s, inner = 20e6, 1100.0, 1e-6
    shell = bubble.BubbleShell(inner_radius=inner, outer_radius=outer_ratio * inner, shear_modulus=mu,
                               poisson_ratio=nu, density=rho_s, liquid_density=liquid * rho_s)
    gamma = math.sqrt(rho_s * inner**2 / mu)
    exact = sphere_modes.spheroidal_frequencies(0, outer_ratio, nu, liquid=liquid)[0]
    assert exact == pytest.approx(bubble.breathing_frequency(shell).real * gamma, rel=1e-10)
    verified("liquid-modes", f"R_O/R_I = {outer_ratio}, nu = {nu}, rho_L/rho_s = {liquid:.4g}",
             "liquid-loaded breathing root omega gamma", exact, bubble.breathing_frequency(shell).real * gamma,
             "radial bubble model's own determinant (bubble.py, SI)", 1e-10)
    vacuum = sphere_modes.spheroidal_frequencies(0, outer_ratio, nu)[0]
    added_mass = math.sqrt(1.0 + liquid * outer_ratio / (outer_ratio - 1.0))
    assert vacuum / exact == pytest.approx(added_mass, rel=0.5 * (outer_ratio - 1.0) + 0.02)


@pytest.mark.parametrize("n", [0, 2, 3, 4])
def test_the_thin_limit_is_the_membrane_shell_in_a_liquid(n):
    """In water, Y_O = 1.004, 1.002, 1.001: the lowest root differs from the membrane shell with the liquid's added
    mass rho_L R_O/((n + 1) rho_s H) by O(H), the thin-shell theory's own error (measured 0.19-0.42 H, asserted
    below 0.6 H). For n <= 3 the difference halves with H (measured ratios 1.89-2.00), so it is not a constant
    offset such as a wrong 1/(n + 1); at n = 4 the bending the membrane leaves out, O(n^4 H^2), still shows
    (ratios 1.65 and 1.84), so only the bound is asserted there."""
    differences = []
    for outer_ratio in (1.004, 1.002, 1.001):
        exact = sphere_modes.spheroidal_frequencies(n, outer_ratio, 0.48, liquid=WATER)[0]
        lower, upper = sphere_modes.thin_shell_spheroidal_in_liquid(n, outer_ratio, 0.48, WATER)
        difference = abs(exact / (upper if n == 0 else lower) - 1.0)
        assert difference < 0.6 * (outer_ratio - 1.0), (outer_ratio, difference)
        differences.append(difference)
    if n <= 3:
        for coarse, fine in zip(differences, differences[1:]):
            assert 1.8 < coarse / fine < 2.2, differences


def test_a_liquid_lowers_every_degree_and_most_the_lowest():
    """The added mass per area rho_L R_O/(n + 1) falls with n: on the thesis's shell in water each degree's lowest
    root drops, n = 0 by a factor 6.8 and n = 6 by less than n = 2."""
    drops = []
    for n in (0, 2, 3, 4, 6):
        vacuum = sphere_modes.spheroidal_frequencies(n, 1.02, 0.48)[0]
        water = sphere_modes.spheroidal_frequencies(n, 1.02, 0.48, liquid=WATER)[0]
        drops.append(vacuum / water)
    assert all(drop > 1.5 for drop in drops) and drops[0] == pytest.approx(6.83, rel=1e-2)
    assert drops[1] > drops[2] > drops[3] > drops[4]


def test_a_negative_liquid_ratio_is_refused():
    with pytest.raises(ValueError, match="liquid = rho_L/rho_s must be >= 0"):
        sphere_modes.spheroidal_frequencies(2, 1.02, 0.48, liquid=-1.0)
