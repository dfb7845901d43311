"""The optional effects (gas, ambient pressure, surface tension, liquid) in the 3D studies.

Each effect is checked against a reference computed without DOLFINx: the 1D
finite-strain equilibrium with the effect's boundary condition
(references/radial.py bubble_equilibrium) for the static ones, and the linear
shell-gas-liquid frequency equation (references/bubble.py) for the modes.
"""

from __future__ import annotations

import csv
import math

import pytest

from conftest import HEADLINE, REPO, command, run_in_process, summaries_serial_and_two_ranks
from workbench.references import breathing

MODES = REPO / "runs" / "modes.toml"
BUBBLE = REPO / "runs" / "bubble_in_liquid.toml"
GAS = ["ambient.pressure=101325.0", "gas.polytropic_index=1.095"]
# gamma = 0.5 N/m on a 1 um face is a Laplace pressure of 1 MPa = 0.05 mu: far above the 1D/3D agreement.
TENSION = ["surface_tension.inner=0.5", "surface_tension.outer=0.5"]


def test_scene_without_effects_builds_none(tmp_path):
    """The headline inflation builds the energy and the inner pressure only: no effect is compiled or assembled."""
    summary = run_in_process(tmp_path, [])
    assert summary["effects_active"] == []
    assert summary["terms_built"] == ["NeoHookean", "FollowerPressure(inner)"]


def test_surface_tension_is_the_laplace_pressure(tmp_path):
    """The variation of the surface energy gamma |cof F N| is the Young-Laplace pressure 2 gamma/r, exactly.

    The 3D shell with surface energies on both faces matches the 1D
    equilibrium whose boundary conditions are tau_rr = -(p - 2 gamma_1/r)
    and -(2 gamma_2/r); the tension moves the answer by ~2 % of itself, 300x
    the tolerance (measured 5.8e-6 on both faces, asserted 6e-5).
    """
    summary = run_in_process(tmp_path, TENSION)
    assert summary["effects_active"] == ["surface_tension"]
    assert "SurfaceTension(inner)" in summary["terms_built"] and "SurfaceTension(outer)" in summary["terms_built"]
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        assert summary["error"]["radial_1d"][key] < 6e-5, summary["error"]


def test_gas_ambient_and_tension_equilibrium(tmp_path):
    """Gas (a global, volume-coupled pressure), ambient pressure and tension together match the 1D equilibrium.

    The gas and the tensions enter Newton's Jacobian exactly (a rank-one term and the surface energies' second
    variation), so with a fresh Jacobian every iteration each load step converges quadratically: measured 3
    iterations at every step, asserted at most 3. The inner displacement is the 1D equilibrium's (measured 5.3e-6,
    asserted 6e-5), and the reported gas pressure is P_g0 (V_0/V)^kappa of the 1D solution's cavity
    (V/V_0 = (1 + u_1D)^3): measured 3.7e-7, asserted 4e-6.
    """
    summary = run_in_process(tmp_path, GAS + TENSION + ["study.load_steps=4", "solver.refactor_every=1"])
    results = summary["results"]
    assert summary["effects_active"] == ["ambient", "gas", "surface_tension"]
    assert summary["error"]["radial_1d"]["inner_radial_displacement"] < 6e-5, summary["error"]
    rows = list(csv.DictReader((tmp_path / "out" / "history.csv").read_text().splitlines()))
    assert len(rows) == 4 and all(int(row["newton_iterations"]) <= 3 for row in rows), [r["newton_iterations"] for r in rows]
    gas_pressure0 = 101325.0 + 2 * 0.5 / 1e-6 + 2 * 0.5 / 1.02e-6  # P_0 + the two Laplace pressures
    inner_1d = summary["reference"]["radial_1d"]["inner_radial_displacement"]
    assert results["gas_pressure_pa"] == pytest.approx(gas_pressure0 * (1 + inner_1d) ** (-3 * 1.095), rel=4e-6)


@pytest.mark.fast
def test_the_gas_jacobian_is_exact(tmp_path):
    """The gas is a rank-one term of Newton's Jacobian; exact, each load step of a coarse gas-filled inflation
    with a fresh Jacobian every iteration converges in 4 Newton iterations (measured 4 at every step, the
    quadratic convergence to the tolerance from the previous step). A rank-one term 30 % off takes 5, and
    without it more: asserted at most 4 at every step."""
    summary = run_in_process(tmp_path, GAS + ["study.load_steps=4", "geometry.mesh_size=1.2e-7", "solver.refactor_every=1"])
    assert summary["converged"] and summary["error"]["radial_1d"]["inner_radial_displacement"] < 5e-4  # measured 4.4e-5
    rows = list(csv.DictReader((tmp_path / "out" / "history.csv").read_text().splitlines()))
    assert len(rows) == 4 and all(int(row["newton_iterations"]) <= 4 for row in rows), [r["newton_iterations"] for r in rows]


def test_gas_stiffens_the_breathing_mode(tmp_path):
    """Gas alone adds the radial stiffness 3 kappa P_g0 / R_I on the inner face (per area, linearised).

    The 3D mode agrees with the exact frequency equation with the gas
    boundary condition (measured 1.15e-4, asserted 1e-3), and its shift of omega^2 from the vacuum
    shell with the first-order (Rayleigh-quotient) shift of that stiffness on
    the vacuum breathing mode (1 %; measured 0.3 %, the second order).
    """
    base = run_in_process(tmp_path / "vacuum", [], MODES)["results"]["breathing_frequency"]
    summary = run_in_process(tmp_path / "gas", GAS, MODES)
    assert summary["error"]["bubble_linear"]["breathing_frequency"] < 1e-3
    omega = summary["results"]["breathing_frequency"]
    stiffness = 3 * 1.095 * 101325.0 / 20e6  # 3 kappa P_g0 / R_I over mu / R_I
    shift = breathing.inner_spring_shift(1.02, 0.48, stiffness)
    assert omega**2 - base**2 == pytest.approx(shift, rel=0.01)


def test_bubble_in_water_breathing_frequency(tmp_path):
    """runs/bubble_in_liquid.toml: the 3D breathing mode with gas and water is within 1 % of the exact linear reference.

    The liquid's added mass rho_L R (45 times the shell's rho_s h) enters the
    mass matrix as a rank-one term; without it the mode would sit at the
    vacuum frequency, 6.6 times higher. Measured 2.2e-4 from the exact reference (asserted 2e-3); the
    thin-shell oscillator is a model O(h/R) = 2 % away (measured 4.6e-3), so 2 % is its bound.
    """
    summary = run_in_process(tmp_path, [], BUBBLE)
    results = summary["results"]
    assert summary["effects_active"] == ["ambient", "gas", "liquid"]
    assert summary["error"]["bubble_linear"]["breathing_frequency"] < 2e-3, summary["error"]
    assert summary["error"]["thin_shell"]["breathing_frequency"] < 0.02
    assert results["stable"] is True
    assert results["shift_from_vacuum"] < -0.8
    assert results["breathing_collapse_time_s"] > 6 * results["vacuum_breathing_collapse_time_s"]
    hz = results["breathing_frequency_hz"]
    time_scale = math.sqrt(1100 * 1e-6**2 / 20e6)  # sqrt(rho R_I^2 / mu) of runs/bubble_in_liquid.toml
    assert hz == pytest.approx(results["breathing_frequency"] / (2 * math.pi * time_scale), rel=1e-12)


@pytest.mark.fast
def test_effect_a_study_does_not_simulate_is_refused():
    """`workbench check` refuses a declared effect the study does not simulate, and ultrasound without a liquid."""
    result = command(["check", str(HEADLINE), "--set", "liquid.density=1000"])
    assert result.returncode == 2 and "[liquid]: study 'inflation' does not simulate this effect" in result.stderr
    result = command(["check", str(HEADLINE), "--set", "ultrasound.amplitude=1e4", "--set", "ultrasound.frequency=1e6"])
    assert result.returncode == 2 and "needs the [liquid] table" in result.stderr


COLLAPSE = REPO / "runs" / "collapse.toml"
IN_WATER_COLLAPSE = ["study.type=\"collapse\"", "output.fields=false"]
#: In-plane 0.12 R_I: the breathing motion has no in-plane variation, so this coarse mesh keeps it to ~1e-5.
COARSE = ["geometry.mesh_size=1.2e-7"]


def test_small_collapse_in_water_is_the_linear_mode(tmp_path):
    """A small-amplitude collapse in water (gas inside) returns to rest at a quarter of the linear breathing period.

    The liquid's wall pressure (Rayleigh-Plesset) is assembled from the
    volume the outer face encloses and its rates, and its added mass enters
    the time integrator's Jacobian as a rank-one term; the collapse time is
    within 0.5 % (the acceptance) of pi/(2 omega) of the shell-gas-liquid reference (measured
    1.7e-4, asserted 2e-3), 6.6 times the vacuum shell's.
    """
    summary = run_in_process(tmp_path, IN_WATER_COLLAPSE + COARSE + ["load.inner_pressure=2000", "study.end_periods=0.6"],
                             BUBBLE)
    assert summary["converged"], summary.get("failure")
    assert {"Liquid(outer)", "Gas(inner)"} <= set(summary["terms_built"])
    assert "FollowerPressure(outer)" not in summary["terms_built"]  # the liquid carries the ambient pressure
    assert summary["error"]["bubble_linear"]["collapse_time"] < 2e-3, summary["error"]
    results = summary["results"]
    scale = math.sqrt(1100 * 1e-6**2 / 20e6)  # the time unit sqrt(rho R_I^2 / mu) of runs/bubble_in_liquid.toml
    assert results["collapse_time_s"] == pytest.approx(results["collapse_time"] * scale, rel=1e-12)
    assert results["collapse_time"] > 6 * breathing.collapse_time_linear(1.02, 0.48)  # the vacuum shell's


def test_shell_viscosity_decay_rate(tmp_path):
    """Kelvin-Voigt shell viscosity: the free breathing oscillation decays at the rate of the damped linear root.

    eta_s = 5 mPa s on the thesis shell in vacuum gives a decay rate ~5 % of
    the frequency; the rate fitted to 2.6 periods of the 3D oscillation is
    within 2 % of Im(omega) of the viscoelastic frequency equation (measured
    0.28 %: the fit over 2.6 periods), and the damped collapse time pi/2 + atan(delta/w) over w within 5e-4
    (measured 4.3e-5).
    """
    summary = run_in_process(tmp_path, COARSE + ["shell_viscosity.viscosity=0.005", "load.inner_pressure=2000",
                                        "study.end_periods=2.6", "study.steps_per_period=60"], COLLAPSE)
    assert summary["terms_built"] == ["NeoHookean", "ShellViscosity", "Inertia"]
    error = summary["error"]["bubble_linear"]
    assert error["decay_rate"] < 0.02, error
    assert error["collapse_time"] < 5e-4, error
    linear = summary["reference"]["bubble_linear"]
    assert linear["decay_rate"] > 0.04 * linear["breathing_frequency"]


@pytest.mark.parametrize("ratio", [1.0, 1.3])
def test_ultrasound_follows_the_linear_resonance_curve(tmp_path, ratio):
    """Weak ultrasound (1 kPa) on the bubble in viscous water: the forced amplitude is the linear steady response.

    Driven from rest at the breathing frequency and 30 % above it, the
    forced part of the inner displacement (fitted with the free transient of
    the damped linear root) matches |u(a)| of the linear forced response
    within 1 % at resonance (measured 0.10 %) and 2 % 30 % above it (measured 0.69 %: the off-resonance
    amplitude is several times smaller, the transient's share larger), so the check follows the resonance curve.
    """
    from workbench.core.scene_format import load_scene
    from workbench.core.spherical import bubble_reference
    from workbench.references.bubble import breathing_frequency, forced_response

    water = ["liquid.viscosity=1e-3", "load.inner_pressure=0", "ultrasound.amplitude=1000"]
    bubble = bubble_reference(load_scene(BUBBLE, water + ["ultrasound.frequency=1e6"]))
    frequency = ratio * breathing_frequency(bubble).real / (2 * math.pi)
    summary = run_in_process(tmp_path, IN_WATER_COLLAPSE + COARSE + water + [
        f"ultrasound.frequency={frequency}", "study.end_periods=3", "study.steps_per_period=60"], BUBBLE)
    assert summary["error"]["bubble_linear"]["forced_amplitude_m"] < (0.01 if ratio == 1.0 else 0.02), summary["error"]
    resonant = abs(forced_response(bubble, 2 * math.pi * frequency / ratio, 1000.0)[0])
    assert summary["results"]["forced_amplitude_m"] < resonant * (1.0 if ratio == 1.0 else 0.5) * 1.02


@pytest.mark.mpi
def test_bubble_in_water_two_ranks(tmp_path):
    """The volume-coupled terms allreduce their volumes and rank-one products: 2 ranks give the serial modes to
    round-off (measured 1.0e-13), asserted 1e-11."""
    summaries = summaries_serial_and_two_ranks(tmp_path, BUBBLE, ["output.fields=false"])
    serial, parallel = (summaries[n]["results"]["breathing_frequency"] for n in (1, 2))
    assert parallel == pytest.approx(serial, rel=1e-11)


def test_collapse_in_water_at_the_thesis_load_stops_at_buckling(tmp_path):
    """At p = 0.01 mu the water's momentum drives the thin shell past its buckling load after the first return.

    The run must not return a spherical answer past that point: it stops
    with the failed step, says that the non-spherical motion had grown (the
    shell was buckling), and writes no results.
    """
    summary = run_in_process(tmp_path, IN_WATER_COLLAPSE + ["load.inner_pressure=2e5", "study.end_periods=1.3"], BUBBLE)
    assert summary["converged"] is False and "results" not in summary
    assert "buckling" in summary["failure"] and "non-spherical motion had grown" in summary["failure"]
