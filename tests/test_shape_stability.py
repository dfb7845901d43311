"""The shape-stability model (workbench/reduced/shape_stability.py) against exact and independent references.

The model linearises the nonlinear shell about a radially symmetric state, exact in angle and discretised in the
radius. Each test holds one of its limits to a reference it was not built from: about the stress-free state the
exact frequency equation of the hollow sphere (references/sphere_modes.py, in vacuum and in a liquid); held static
under outer pressure, Zoelly's thin-shell buckling load (and, in test_modes.py, the 3D buckling study); about the
free radial motion, the Floquet multipliers of an undisturbed shell, which must be the linear frequencies.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import run_in_process, summaries_serial_and_two_ranks
from workbench.reduced import shape_stability as shapes
from workbench.references import sphere_modes

THIN, THICK, NU = 1.02, 1.5, 0.48
WATER = 1000.0 / 1100.0  # rho_L / rho of the thesis's shell


def positive_frequencies(model, **kwargs) -> np.ndarray:
    values = shapes.frequencies_squared(model, **kwargs)
    return np.sqrt(values[values > 1e-8])


@pytest.mark.fast
@pytest.mark.parametrize("ratio, nu", [(THIN, NU), (THICK, 0.3)])
@pytest.mark.parametrize("n", [2, 3, 4, 6, 12])
def test_stress_free_frequencies_are_the_exact_ones(ratio, nu, n, verified):
    """About the stress-free state the two lowest spheroidal frequencies of each degree are the roots of the exact
    frequency equation. Measured: up to 1.5e-9 relative on the thin shell (one element), 1.6e-7 on the thick one (five
    elements; n = 12 the largest); asserted 1e-6, far inside the 0.1 % a Floquet result needs."""
    model = shapes.shape_model(n, ratio, nu)
    exact = sphere_modes.spheroidal_frequencies(n, ratio, nu, count=2)
    assert positive_frequencies(model)[:2] == pytest.approx(exact, rel=1e-6)
    for branch, computed, root in zip(("lower", "upper"), positive_frequencies(model)[:2], exact):
        verified("shape-stability", f"stress-free, R_O/R_I = {ratio}, nu = {nu}", f"n = {n} {branch} omega gamma",
                 computed, root, "exact frequency equation (sphere_modes.py)", 1e-6)


@pytest.mark.fast
@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_liquid_added_mass_gives_the_exact_liquid_loaded_frequencies(n):
    """Water outside the thesis's shell: the added mass rho_L R_O/(n + 1) on the outer face's normal motion gives
    the roots of the exact frequency equation with the liquid's pressure at the outer face (measured 3.5e-10; the
    n = 2 frequency falls to 0.29 of the one in vacuum, so a missing or doubled added mass fails by far)."""
    model = shapes.shape_model(n, THIN, NU, liquid=WATER)
    exact = sphere_modes.spheroidal_frequencies(n, THIN, NU, count=2, liquid=WATER)
    assert positive_frequencies(model)[:2] == pytest.approx(exact, rel=1e-6)


@pytest.mark.fast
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


@pytest.mark.fast
def test_static_limit_is_zoellys_buckling_within_thin_shell_accuracy(verified):
    """Held static at the radial equilibrium under outer follower pressure, the lowest degree to lose stability is
    n = 12 at 1.027 times Zoelly's thin-shell p_cr = 2E(H/R)^2/sqrt(3(1 - nu^2)) (thin-shell theory neglects
    O(H/R) terms; thin-shell theory's degree is 12.4). A grid of twice the degree gives the same load to 1e-6."""
    zoelly = sphere_modes.zoelly_buckling_pressure(THIN, NU)
    pressure, degree = shapes.buckling_pressure(THIN, NU, range(2, 20), 1.5 * zoelly)
    assert degree == 12
    assert 1.0 < pressure / zoelly < 1.05
    verified("shape-stability", "held static under outer follower pressure", "buckling pressure p_cr/mu (n = 12)",
             pressure, zoelly, "Zoelly's thin-shell p_cr (asserted above it, thin-shell theory's O(H/R))", 0.05)
    finer, _ = shapes.buckling_pressure(THIN, NU, range(12, 13), 1.5 * zoelly, elements=2, degree=4)
    assert pressure == pytest.approx(finer, rel=1e-6)


@pytest.mark.fast
def test_floquet_multipliers_of_an_undisturbed_shell_are_its_linear_frequencies(verified):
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
        nearest = angles[np.argmin(np.abs(angles - abs(wrapped)))]
        verified("shape-stability", "Floquet, released from a vanishing load", f"multiplier phase of n = 2 at "
                 f"omega = {omega:.4g} (rad)", nearest, abs(wrapped), "omega T of the exact frequency equation (bound 1e-3 omega T)",
                 1e-3 * omega * result.period, relative=False)


@pytest.mark.slow
def test_floquet_in_water_of_an_undisturbed_shell_gives_the_liquid_loaded_frequencies():
    """In water and released from a vanishing load: the base period is the liquid-loaded breathing period of the exact
    equation (measured 5e-6, the 1D grid's own error), every multiplier lies on the unit circle (7e-13), and the
    three lowest degree-2 frequencies of the exact liquid-loaded equation reappear as exp(+-i omega T) (measured
    5e-10, 3.7e-8 and 2.7e-4 of omega T). This checks the added mass that follows the moving outer face and the
    Stormer-Verlet step with a time-dependent mass in their zero-amplitude limit."""
    model = shapes.shape_model(2, THIN, NU, liquid=WATER)
    result = shapes.floquet(model, inner_pressure=1e-9)
    breathing = sphere_modes.spheroidal_frequencies(0, THIN, NU, liquid=WATER)[0]
    assert result.period == pytest.approx(2 * math.pi / breathing, rel=3e-5)
    assert np.abs(result.multipliers) == pytest.approx(1.0, abs=1e-9)
    angles = np.abs(np.angle(result.multipliers))
    for omega in sphere_modes.spheroidal_frequencies(2, THIN, NU, count=3, liquid=WATER):
        wrapped = math.remainder(omega * result.period, 2 * math.pi)
        assert np.min(np.abs(angles - abs(wrapped))) < 1e-3 * omega * result.period


@pytest.mark.slow
def test_floquet_growth_of_the_headline_release_is_degree_fourteen():
    """The thesis's shell released from p = 0.01 mu: degree 2 is stable over a period (|mu| = 1), degree 14 grows
    fastest of 12, 14 and 16 (measured 75.5, 190.4 and 140.7 a period), the degree that dominates the 3D headline
    run's shape motion (an independent, mesh-based result), by a real positive multiplier: it diverges while the
    shell is compressed, as a buckling mode does, rather than resonating. The step is converged: at half the step the growth of
    degree 14 moves by 6.6e-5 of itself (asserted 1e-4). 190.4 is this model's own value, pinned as a regression (1 %)."""
    results = {n: shapes.floquet(shapes.shape_model(n, THIN, NU), inner_pressure=0.01) for n in (2, 12, 14, 16)}
    growth = {n: result.growth_per_period for n, result in results.items()}
    assert results[14].resonance == "harmonic"  # a real positive multiplier: divergence while compressed
    assert growth[2] == pytest.approx(1.0, abs=1e-9)
    assert growth[14] > max(growth[12], growth[16])
    assert growth[14] == pytest.approx(190.4, rel=0.01)
    halved = shapes.floquet(shapes.shape_model(14, THIN, NU), inner_pressure=0.01, cfl=0.5 * shapes.CFL)
    assert halved.growth_per_period == pytest.approx(growth[14], rel=1e-4)


@pytest.mark.fast
def test_the_small_release_grows_degree_six_by_subharmonic_parametric_resonance():
    """Released from p = 1e-3 mu the thesis's shell is statically stable at every radius it passes (degree 6's
    omega^2 > 0 held at the inflated and at the equally compressed radius), yet over 50 periods its degree-6 shape
    grows in 3D: the Floquet model says why. Degree 6 is the one whose frequency is half the breathing one (1.683
    against 3.341 / 2, asserted 2 %), and its largest multiplier is real and negative (measured -1.277 a period):
    the shape flips sign each period, the principal parametric resonance, not buckling. Degree 4, 7 % below the
    half frequency, lies outside the resonance band at this amplitude (|mu| = 1)."""
    from workbench.references.breathing import breathing_frequency

    six = shapes.shape_model(6, THIN, NU)
    assert min(shapes.loaded_frequencies_squared(six, inner_pressure=1e-3)[0],
               shapes.loaded_frequencies_squared(six, outer_pressure=1e-3)[0]) > 0
    assert positive_frequencies(six)[0] == pytest.approx(breathing_frequency(THIN, NU) / 2, rel=0.02)
    resonant = shapes.floquet(six, inner_pressure=1e-3)
    assert resonant.resonance == "subharmonic" and 1.1 < resonant.growth_per_period < 1.5
    assert shapes.floquet(shapes.shape_model(4, THIN, NU), inner_pressure=1e-3).resonance == "stable"


SCENE = Path(__file__).resolve().parents[1] / "runs" / "shape_stability.toml"


@pytest.mark.fast
def test_the_study_reports_each_degree_and_checks_its_grid(tmp_path):
    """runs/shape_stability.toml over degrees 13-14: each degree's growth and rate in the summary and floquet.csv
    agree with the model called directly, the period is the 1D motion's, and the stress-free frequency of every
    degree is checked against the exact equation (the reference check passes, at about 4e-9)."""
    import csv

    summary = run_in_process(tmp_path, ["study.degrees=[13, 14]"], SCENE)
    results = summary["results"]
    direct = shapes.floquet(shapes.shape_model(14, THIN, NU), inner_pressure=0.01)
    assert results["degrees"]["14"]["growth_per_period"] == pytest.approx(direct.growth_per_period, rel=1e-12)
    assert results["period"] == pytest.approx(direct.period, rel=1e-12)
    assert results["fastest_degree"] == 14 and results["unstable_degrees"] == [13, 14]
    assert summary["reference_check"]["passed"] and summary["reference_check"]["error"] < 1e-7
    assert summary["cost_estimate"]["cells"] is None  # no mesh
    with open(tmp_path / "out" / "floquet.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(row["degree"]) for row in rows] == [13, 14]
    assert float(rows[1]["growth_per_period"]) == pytest.approx(direct.growth_per_period, rel=1e-11)


@pytest.mark.fast
@pytest.mark.parametrize("sets, field", [
    (["study.degrees=[1, 4]"], "study.degrees"),
    (["study.degrees=[6, 4]"], "study.degrees"),
    (["load.inner_pressure=0"], "load.inner_pressure"),
    (["load.inner_pressure=5e6"], "load.inner_pressure"),  # above the limit pressure
    (["liquid.density=1000", "liquid.viscosity=1e-3"], "liquid.viscosity"),  # inviscid only: refused, never ignored
    (["ambient.pressure=1e5"], "[ambient]"),  # no ambient pressure in the base motion
])
def test_bad_input_is_refused_before_any_work(tmp_path, sets, field):
    """Each bad scene stops in prepare with a one-line error naming the field; no output directory is made."""
    from workbench.core.prepare import prepare

    with pytest.raises(ValueError, match=re.escape(field)):
        prepare(SCENE, sets)
    assert not (tmp_path / "out").exists()


@pytest.mark.fast
@pytest.mark.mpi
def test_two_ranks_give_the_serial_multipliers(tmp_path):
    """mpirun -n 2 gives the serial answer: every rank computes the same 1D model and rank 0 writes. LAPACK's results
    differ at round-off between the two launches (its threads), and reach the base period through the eigenvalue
    that sets its step: the growth agrees to 1.6e-12 (measured; asserted 1e-10, as the other two-rank tests), the
    stress-free frequency, an eigenvalue of the thin shell's ill-conditioned pencil, to 2.3e-10 (asserted 1e-9, far
    below its 4e-9 error against the exact equation), the verdicts exactly."""
    summaries = summaries_serial_and_two_ranks(tmp_path, SCENE, ["study.degrees=[6, 6]"])
    serial, parallel = summaries[1]["results"], summaries[2]["results"]
    for key, rel in (("growth_per_period", 1e-10), ("growth_rate", 1e-10), ("stress_free_omega", 1e-9)):
        assert parallel["degrees"]["6"][key] == pytest.approx(serial["degrees"]["6"][key], rel=rel), key
    assert parallel["unstable_degrees"] == serial["unstable_degrees"] == [6]
