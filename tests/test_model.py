"""The nondimensional model (workbench.core.model): every scaled value against one derived by hand.

Hand values: mu = 20 MPa, rho = 1100 kg/m^3, R_I = 1 um give the time scale
gamma = sqrt(rho R_I^2 / mu) = sqrt(1100e-12 / 20e6) = 7.416198487e-9 s, the energy scale
mu R_I^3 = 2e-11 J, the force scale mu R_I^2 = 2e-5 N, the mass scale rho R_I^3 = 1.1e-15 kg;
nu = 0.48 gives beta = nu/(1 - 2 nu) = 0.48/0.04 = 12; R_O = 1.02 um gives R_O/R_I = 1.02.
"""

from __future__ import annotations

import math

import pytest

from conftest import REPO
from workbench.core.model import resolve
from workbench.core.scene_format import load_scene

RUNS = REPO / "runs"
GAMMA = 7.416198487095663e-9  # s
EXACT = 1e-12  # relative: the same arithmetic in other words


def close(value: float, expected: float, rel: float = EXACT) -> bool:
    return value == pytest.approx(expected, rel=rel, abs=0.0)


def _thesis_shell(model) -> None:
    """Scales, geometry and material of the thesis shell (R_O/R_I = 1.02, nu = 0.48, mu = 20 MPa)."""
    s = model.scales
    assert s.length_m == 1e-6 and s.stress_pa == 20e6
    assert close(s.time_s, 7.416198487e-9, rel=1e-9) and close(s.time_s, GAMMA)
    assert close(s.energy_j, 2e-11) and close(s.force_n, 2e-5) and close(s.mass_kg, 1.1e-15)
    assert close(model.geometry.outer_ratio, 1.02) and close(model.geometry.thickness, 0.02, rel=1e-9)
    assert close(model.material.beta, 12.0) and model.material.poisson_ratio == 0.48
    assert model.material.density == 1100.0 and model.material.formulation == "displacement"


def test_collapse():
    """runs/collapse.toml: released from p/mu = 0.01; time settings in units of gamma."""
    model = resolve(load_scene(RUNS / "collapse.toml"))
    _thesis_shell(model)
    g = model.geometry
    assert (g.sector, g.mesh_size, g.geometric_order, g.thickness_layers, g.imperfection) == ("octant", None, 2, 0, 0.0)
    assert g.rim_angle is None and g.support_angle is None and g.rim_refinement is None
    loads = model.loads
    assert close(loads.inner_pressure, 2e5 / 20e6) and close(loads.inner_pressure, 0.01)
    assert loads.outer_pressure == 0.0 and loads.rim_mode is None and loads.rim_traction is None
    assert model.effects.active == () and model.effects.far_field(0.3) == 0.0
    assert all(getattr(model.effects, name) is None
               for name in ("ambient", "gas", "liquid", "surface_tension", "ultrasound", "shell_viscosity"))
    n = model.numerics
    assert n.load_steps == 5 and n.element_degree == 2 and n.linear_solver == "mumps"
    assert n.eigen is None and loads.control is None  # rows of the modes and inflation studies
    t = n.time
    assert (t.end_time, t.end_periods, t.time_step, t.steps_per_period) == (None, 1.5, None, 100)
    assert t.rho_inf == 0.9 and t.adaptive is False and t.refactor_every == 30


def test_collapse_times_in_seconds_scale_by_gamma():
    """study.end_time and study.time_step in seconds become multiples of gamma."""
    model = resolve(load_scene(RUNS / "collapse.toml", ["study.end_time=1e-8", "study.time_step=1e-10",
                                                      "geometry.mesh_size=1.5e-7"]))
    assert close(model.numerics.time.end_time, 1.3483997, rel=1e-7)  # 1e-8 / 7.416198487e-9
    assert close(model.numerics.time.time_step, 0.013483997, rel=1e-7)
    assert close(model.geometry.mesh_size, 0.15)


def test_bubble_in_liquid():
    """runs/bubble_in_liquid.toml: ambient, gas and water, as fractions of mu (and mu gamma)."""
    model = resolve(load_scene(RUNS / "bubble_in_liquid.toml"))
    _thesis_shell(model)
    e = model.effects
    assert e.active == ("ambient", "gas", "liquid")
    assert close(e.ambient, 5.06625e-3)  # 101325 / 20e6
    assert e.gas.polytropic_index == 1.095 and close(e.gas.pressure, 5.06625e-3)  # no tension: P_g0 = P_0
    assert close(e.liquid.density_ratio, 1000 / 1100) and e.liquid.viscosity == 0.0
    assert e.surface_tension is None and e.ultrasound is None and e.shell_viscosity is None
    assert close(e.far_field(1.0), 5.06625e-3)
    assert model.loads.inner_pressure == 0.0
    eigen = model.numerics.eigen
    assert eigen.count == 12 and eigen.target is None and eigen.extra_targets == ()
    assert model.numerics.time is None  # no time stepping in the modes study
    assert model.numerics.load_steps == 1


def test_every_effect_scaled():
    """Tensions by mu R_I, viscosities by mu gamma, the drive frequency by 1/gamma; P_g0 includes the Laplace jumps."""
    model = resolve(load_scene(RUNS / "bubble_in_liquid.toml", [
        "surface_tension.inner=0.05", "surface_tension.outer=0.04", "liquid.viscosity=1e-3",
        "ultrasound.amplitude=1e5", "ultrasound.frequency=1e6", "shell_viscosity.viscosity=0.5",
        "study.target_frequency=2e8", "study.extra_targets=[1e9]"]))
    e = model.effects
    # P_g0 = 101325 + 2 (0.05)/1e-6 + 2 (0.04)/1.02e-6 = 101325 + 1e5 + 78431.3725 Pa
    assert close(e.gas.pressure, 279756.37254902 / 20e6, rel=1e-11)
    assert close(e.surface_tension.inner, 2.5e-3) and close(e.surface_tension.outer, 2e-3)  # gamma / (20e6 * 1e-6)
    assert close(e.liquid.viscosity, 1e-3 / (20e6 * GAMMA)) and close(e.liquid.viscosity, 6.741999e-3, rel=1e-6)
    assert close(e.shell_viscosity, 3.3709993, rel=1e-7)  # 0.5 / (20e6 * 7.416e-9)
    assert close(e.ultrasound.amplitude, 5e-3) and close(e.ultrasound.angular_frequency, 0.04659735, rel=1e-7)
    assert close(e.far_field(10.0), e.ambient + 5e-3 * math.sin(0.46597349), rel=1e-7)
    eigen = model.numerics.eigen
    assert close(eigen.target, 9.3194699, rel=1e-7) and close(eigen.extra_targets[0], 46.597349, rel=1e-7)


def test_open_angle_equilibrated():
    """runs/open_angle_equilibrated.toml: the open quarter shell's rim and support settings."""
    model = resolve(load_scene(RUNS / "open_angle_equilibrated.toml"))
    _thesis_shell(model)
    g = model.geometry
    assert g.sector == "open-quarter" and close(g.rim_angle, 2 * math.pi / 3)
    assert g.support_angle == 0.1 and g.rim_refinement == 3.0
    assert g.thickness_layers is None and g.imperfection is None and g.imperfection_degree is None
    loads = model.loads
    assert close(loads.inner_pressure, 0.01) and loads.rim_mode == "self-equilibrated"
    assert loads.rim_traction == 0.0 and loads.rim_closing_angle == 0.0 and loads.support == "none"
    assert close(resolve(load_scene(RUNS / "open_angle_equilibrated.toml", [
        "load.rim_mode=traction", "load.rim_traction=4e5"])).loads.rim_traction, 0.02)


def test_liquid_crystal_shell():
    """runs/lc_shell.toml has no shear modulus: no stress or time scale, only the values that exist."""
    model = resolve(load_scene(RUNS / "lc_shell.toml"))
    s = model.scales
    assert s.length_m == 0.996e-6 and s.stress_pa is None and s.time_s is None
    assert s.energy_j is None and s.force_n is None
    assert close(s.mass_kg, 1060 * 0.996e-6 ** 3) and close(s.mass_kg, 1.0473308e-15, rel=1e-7)
    assert close(model.geometry.outer_ratio, 1.0040160643, rel=1e-10)  # 1 / 0.996
    assert model.material.beta is None and model.material.poisson_ratio is None
    assert model.material.density == 1060.0 and model.material.formulation == "displacement"
    assert model.loads.inner_pressure is None and model.loads.outer_pressure is None
    e = model.effects
    assert e.active == ("ambient", "gas", "liquid", "surface_tension", "ultrasound")
    assert e.ambient is None and e.gas is None and e.liquid is None and e.ultrasound is None
    assert model.numerics.time is None and model.numerics.eigen is None


def test_near_incompressible_resolves_to_mixed():
    """solver.formulation = "auto" is the mixed form from nu = 0.495 up, and an explicit choice stays."""
    assert resolve(load_scene(RUNS / "inflation.toml", ["material.poisson_ratio=0.499"])).material.formulation == "mixed"
    assert resolve(load_scene(RUNS / "inflation.toml", ["solver.formulation=mixed"])).material.formulation == "mixed"
    model = resolve(load_scene(RUNS / "inflation.toml", ["material.poisson_ratio=0.499", "solver.formulation=displacement"]))
    assert model.material.formulation == "displacement" and close(model.material.beta, 249.5)
