"""The linear shell-gas-liquid reference (workbench.references.bubble) against its limits.

This reference will judge the 3D effects (gas, liquid, surface tension,
viscosity, ultrasound), so each of its pieces is checked here against a
closed form derived independently of its Bessel-function determinant.
"""

import dataclasses
import math

import numpy as np
import pytest

from workbench.references import breathing
from workbench.references.bubble import (
    BubbleShell,
    breathing_frequency,
    forced_response,
    thin_shell_frequency,
)

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)

# The thesis shell (mu = 20 MPa, nu = 0.48, rho = 1100, 1 um, 2 % thick) with air and water.
IN_WATER = BubbleShell(1e-6, 1.02e-6, 20e6, 0.48, 1100.0, gas_index=1.095, ambient_pressure=101325.0,
                       liquid_density=1000.0)


def test_vacuum_limit_is_the_free_shell(verified):
    """Without gas, liquid or tension the root is the exact free-shell breathing frequency (2.154)."""
    vacuum = BubbleShell(1e-6, 1.02e-6, 20e6, 0.48, 1100.0)
    time_scale = math.sqrt(1100.0 * 1e-12 / 20e6)
    expected = breathing.breathing_frequency(1.02, 0.48) / time_scale
    assert breathing_frequency(vacuum).real == pytest.approx(expected, rel=1e-10)
    verified("references", "bubble model without gas, liquid or tension", "breathing frequency (rad/s)",
             breathing_frequency(vacuum).real, expected, "free-shell root of det M (2.154)", 1e-10)


def test_vanishing_shell_is_minnaert_with_surface_tension(verified):
    """A shell of zero thickness leaves a gas bubble: w^2 = (3 kappa P_g0 - 2 gamma/R)/(rho_L R^2)."""
    a, gamma = 1e-6, 0.072
    bubble = BubbleShell(a, a * (1 + 1e-6), 1e5, 0.3, 1000.0, gas_index=1.4, ambient_pressure=101325.0,
                         liquid_density=1000.0, inner_tension=gamma / 2, outer_tension=gamma / 2)
    gas_pressure = 101325.0 + 2 * gamma / a
    minnaert = math.sqrt((3 * 1.4 * gas_pressure - 2 * gamma / a) / (1000.0 * a**2))
    assert bubble.gas_pressure == pytest.approx(gas_pressure, rel=1e-5)
    assert breathing_frequency(bubble).real == pytest.approx(minnaert, rel=2e-5)
    verified("references", "bubble model, shell of zero thickness", "breathing frequency (rad/s)",
             breathing_frequency(bubble).real, minnaert, "Minnaert's with surface tension", 2e-5)


@pytest.mark.parametrize("thickness", [0.02, 0.005, 0.001])
def test_thin_shell_limit_is_first_order_in_thickness(thickness):
    """The exact root approaches the thin-shell (Church/Hoff) oscillator at O(h/R): |rel. diff.| < h/R."""
    bubble = dataclasses.replace(IN_WATER, outer_radius=(1 + thickness) * 1e-6, inner_tension=0.05, outer_tension=0.05)
    exact, thin = breathing_frequency(bubble).real, thin_shell_frequency(bubble).real
    assert 0 < exact / thin - 1 < thickness


def test_thesis_shell_in_water():
    """Water's added mass (rho_L R / rho_s h ~ 45) lowers the breathing frequency ~6x; the gas partly restores it."""
    in_water = breathing_frequency(IN_WATER).real
    vacuum = breathing_frequency(dataclasses.replace(IN_WATER, gas_index=0.0, liquid_density=0.0)).real
    mass_only = breathing_frequency(dataclasses.replace(IN_WATER, gas_index=0.0)).real
    assert mass_only / vacuum == pytest.approx(1 / math.sqrt(1 + 1000.0 * 1.01e-6 / (1100.0 * 0.02e-6)), rel=0.02)
    assert mass_only < in_water < vacuum
    assert in_water / (2 * math.pi) == pytest.approx(thin_shell_frequency(IN_WATER).real / (2 * math.pi), rel=0.02)


@pytest.mark.parametrize("eta", [0.01, 0.05])
def test_viscous_decay_rate_matches_thin_shell(eta):
    """Liquid and shell viscosity: the decay rate Im w of the exact root is the thin-shell c/(2m) to O(h/R)."""
    bubble = dataclasses.replace(IN_WATER, outer_radius=1.005e-6, liquid_viscosity=1e-3, shell_viscosity=eta)
    exact, thin = breathing_frequency(bubble), thin_shell_frequency(bubble)
    assert exact.imag > 0
    assert exact.imag == pytest.approx(thin.imag, rel=0.01)


def test_static_response_is_lame_with_gas():
    """At w -> 0 the forced response is the static Lame shell u = A R + B/R^2 with the gas as an inner spring."""
    bubble = dataclasses.replace(IN_WATER, inner_tension=0.03, outer_tension=0.04)
    a, b = bubble.inner_radius, bubble.outer_radius
    lam, mu, load = bubble.lame_lambda, bubble.shear_modulus, 1e3
    gas = 3 * bubble.gas_index * bubble.gas_pressure / a - 2 * bubble.inner_tension / a**2
    outer = 2 * bubble.outer_tension / b**2

    def row(R, spring):  # sigma_rr - spring u for u = R and u = 1/R^2
        return [3 * lam + 2 * mu - spring * R, -4 * mu / R**3 - spring / R**2]

    A, B = np.linalg.solve([row(a, gas), row(b, outer)], [0.0, -load])
    u_inner, u_outer = forced_response(bubble, 1e-3 * breathing_frequency(bubble).real, load)
    assert u_inner.real == pytest.approx(A * a + B / a**2, rel=1e-5)
    assert u_outer.real == pytest.approx(A * b + B / b**2, rel=1e-5)
    assert u_outer.real < 0


def test_resonance_peak_at_the_damped_root():
    """The forced amplitude |u(b)| peaks at sqrt(w_r^2 - delta^2) of the damped root (light damping)."""
    bubble = dataclasses.replace(IN_WATER, liquid_viscosity=1e-3)
    root = breathing_frequency(bubble)
    grid = root.real * np.linspace(0.8, 1.2, 801)
    amplitude = [abs(forced_response(bubble, w, 1.0)[1]) for w in grid]
    peak = grid[int(np.argmax(amplitude))]
    assert peak == pytest.approx(math.sqrt(root.real**2 - root.imag**2), rel=2e-3)
