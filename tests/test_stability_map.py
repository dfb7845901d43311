"""The driven shape-stability model and the stability-map study (workbench/reduced/driven_shapes.py, map_study.py).

Each test holds the driven model to a reference it was not built from: undriven, the exact liquid-loaded frequency
equation (references/sphere_modes.py); weakly driven, Mathieu's principal resonance, whose tongue opens at twice a
degree's frequency with a width and growth in proportion to the drive; at any drive, the explicit Stormer-Verlet
Floquet integration of every mode of the same shell (shape_stability.floquet_from, with RK4 for the radial motion:
another scheme, another step, no condensed modes), and RK4 for the periodicity of the radial motion itself.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import run_in_process, summaries_serial_and_two_ranks
from workbench.reduced import driven_shapes as driven
from workbench.reduced import shape_stability as shapes
from workbench.references import sphere_modes

THIN, NU = 1.02, 0.48
WATER = 1000.0 / 1100.0  # rho_L / rho of the thesis's shell
MU, TAU = 20e6, math.sqrt(1100 * 1e-12 / 20e6)  # Pa and s: the scene's shear modulus and time scale
SCENE = Path(__file__).resolve().parents[1] / "runs" / "stability_map.toml"


def dominant(multipliers: np.ndarray) -> complex:
    """The multiplier of largest modulus (the padding NaN left out)."""
    finite = multipliers[np.isfinite(multipliers)]
    return complex(finite[np.argmax(np.abs(finite))])


def multipliers_at(n: int, amplitudes_pa, omegas) -> np.ndarray:
    model = shapes.shape_model(n, THIN, NU, liquid=WATER)
    base = driven.driven_base(model.grid, WATER, np.asarray(amplitudes_pa, float) / MU, np.asarray(omegas, float))
    assert base.periodic.all()
    return driven.monodromy_multipliers(model, base)


@pytest.mark.fast
def test_an_undriven_shell_has_the_exact_liquid_loaded_frequencies(verified):
    """At zero drive every multiplier of degree 2 lies on the unit circle (measured |mu| - 1 up to 1.5e-14), and the
    lowest appears as exp(+-i omega_2 T) with omega_2 from the exact liquid-loaded frequency equation: phase error
    1.4e-9 of omega T (asserted 1e-6; the fourth-order steps at 256 a period)."""
    omega2 = sphere_modes.spheroidal_frequencies(2, THIN, NU, liquid=WATER)[0]
    drive = 2.06 * omega2
    multipliers = multipliers_at(2, [0.0], [drive])[0]
    finite = multipliers[np.isfinite(multipliers)]
    assert np.abs(finite) == pytest.approx(1.0, abs=1e-12)
    period = 2 * math.pi / drive
    wrapped = abs(math.remainder(omega2 * period, 2 * math.pi))
    angles = np.abs(np.angle(finite))
    nearest = angles[np.argmin(np.abs(angles - wrapped))]
    verified("stability-map", "undriven shell in water, drive at 2.06 omega_2", "degree-2 multiplier phase (rad)",
             nearest, wrapped, "omega_2 T of the exact liquid-loaded frequency equation (bound 1e-6 omega T)",
             1e-6 * omega2 * period, relative=False)


@pytest.mark.fast
def test_a_weak_drive_opens_the_principal_tongue_at_twice_the_shape_frequency(verified):
    """Mathieu's principal resonance: driven at f = 2 f_2 by 1 and 3 kPa, degree 2 grows with a real negative
    multiplier (the shape flips each period, at half the drive's frequency), and its excess growth is in proportion
    to the drive (measured 2.53e-3 and 7.62e-3, ratio 3.01; asserted 3 within 3 %); 1 % off that frequency, outside
    the narrow tongue, it is stable at 3 kPa (|mu| = 1 to 1e-9)."""
    omega2 = sphere_modes.spheroidal_frequencies(2, THIN, NU, liquid=WATER)[0]
    multipliers = multipliers_at(2, [1e3, 3e3, 3e3, 3e3], [2 * omega2, 2 * omega2, 1.98 * omega2, 2.02 * omega2])
    weak, strong = dominant(multipliers[0]), dominant(multipliers[1])
    for value in (weak, strong):
        assert value.real < -1.0 and abs(value.imag) < 1e-9
    verified("stability-map", "degree 2 driven at f = 2 f_2 by 1 and 3 kPa in water", "ratio of excess growth",
             (abs(strong) - 1) / (abs(weak) - 1), 3.0, "Mathieu's principal tongue: growth in proportion to the drive",
             0.03)
    assert 1e-3 < abs(weak) - 1 < 5e-3
    for row in (2, 3):
        assert abs(dominant(multipliers[row])) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.fast
def test_the_periodic_radial_motion_returns_under_an_independent_integrator():
    """The shooting's start state, integrated for one drive period by RK4 at 20 000 steps (shape_stability.RadialBase,
    not the implicit-midpoint steps that found it), returns to itself: measured 1.6e-6 of the motion's amplitude
    (asserted 1e-5), the two schemes' own errors in the thickness modes; and the start it was found from (the linear
    forced response, not periodic at 3 kPa) misses by 2.7e-3 of it (asserted 1e-3), so the check can fail."""
    omega2 = sphere_modes.spheroidal_frequencies(2, THIN, NU, liquid=WATER)[0]
    grid = shapes.shape_model(2, THIN, NU, liquid=WATER).grid
    amplitude, drive = 3e3 / MU, 2 * omega2
    base = driven.driven_base(grid, WATER, np.array([amplitude]), np.array([drive]))
    linear = np.hstack(driven.linear_response(grid, WATER, np.array([amplitude]), np.array([drive])))[0]
    rk4 = shapes.RadialBase(grid, WATER, (amplitude, drive))
    n, steps = grid.ndof, 20000
    h = 2 * math.pi / drive / steps
    misses = []
    for start in (base.start[0], linear):
        u, v = start[:n].copy(), start[n:].copy()
        for k in range(steps):
            u, v = rk4.step(u, v, h, k * h)
        misses.append(np.max(np.abs(np.hstack([u, v]) - start)) / np.max(np.abs(start)))
    assert misses[0] < 1e-5
    assert misses[1] > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("n, frequency, pressure, growth, rel", [
    (2, None, 3e3, None, 1e-3),  # the principal tongue of degree 2 (f = 2 f_2)
    (7, 7.894736842105263e6, 60e3, 31.2418, 2e-3),  # below the breathing resonance: compressed past buckling
    (14, 7.894736842105263e6, 20e3, 1.0, 1e-9),  # stable, close to its boundary
])
def test_multipliers_match_the_explicit_integration_of_every_mode(n, frequency, pressure, growth, rel):
    """The map's model (fourth-order Cayley steps, 256 a period, the thickness modes condensed) against Stormer-
    Verlet on all the degree's modes at half its stability limit (85 000 steps a period) about the RK4 radial motion
    from the same start: growth per period of degree 2 in its tongue 1.00762041 against 1.00762031 (1e-3 of the
    excess asserted), of degree 7 31.2254 against 31.2418 (5e-4, asserted 2e-3), and degree 14 stable in both, its
    multiplier's phase 0.857 against 0.865 rad (asserted 0.03). 31.2418 is the explicit model's own value."""
    omega2 = sphere_modes.spheroidal_frequencies(2, THIN, NU, liquid=WATER)[0]
    drive = 2 * omega2 if frequency is None else 2 * math.pi * frequency * TAU
    model = shapes.shape_model(n, THIN, NU, liquid=WATER)
    base = driven.driven_base(model.grid, WATER, np.array([pressure / MU]), np.array([drive]))
    mine = dominant(driven.monodromy_multipliers(model, base)[0])
    m = model.grid.ndof
    explicit = shapes.floquet_from(model, shapes.RadialBase(model.grid, WATER, (pressure / MU, drive)),
                                   base.start[0, :m], base.start[0, m:], 2 * math.pi / drive)
    reference = complex(explicit.multipliers[np.argmax(np.abs(explicit.multipliers))])
    if growth is not None:
        assert abs(reference) == pytest.approx(growth, rel=1e-4)
    if abs(reference) > 1 + 1e-6:
        assert (abs(mine) - 1) == pytest.approx(abs(reference) - 1, rel=rel)
        assert np.sign(mine.real) == np.sign(reference.real) and abs(mine.imag) < 1e-9 * abs(mine)
    else:  # every multiplier on the unit circle: the bending mode's is the one nearest the model's
        assert abs(mine) == pytest.approx(1.0, abs=1e-9)
        assert np.min(np.abs(np.abs(np.angle(explicit.multipliers)) - abs(np.angle(mine)))) < 0.03


@pytest.mark.fast
def test_the_study_writes_the_map_that_the_model_gives(tmp_path):
    """runs/stability_map.toml on a 3 x 2 grid over degrees 2-3 with f = 15.114 MHz (2 f_2) among the frequencies:
    the summary, stability_map.csv (12 digits) and the model called directly agree, degree 2 is unstable at its tongue
    and nowhere else here, every stress-free frequency passes the reference check, and both pictures are written."""
    omega2 = sphere_modes.spheroidal_frequencies(2, THIN, NU, liquid=WATER)[0]
    tongue = 2 * omega2 / (2 * math.pi * TAU)
    sets = ["study.degrees=[2, 3]", f"study.frequency_range=[{tongue - 3e6!r}, {tongue + 3e6!r}]", "study.points=[3, 2]",
            "study.amplitude_range=[5e3, 20e3]", "output.plots=true"]
    summary = run_in_process(tmp_path, sets, SCENE)
    with open(tmp_path / "out" / "stability_map.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 6 and all(row["periodic"] == "1" for row in rows)
    at_tongue = [row for row in rows if abs(float(row["frequency_Hz"]) - tongue) < 1.0]
    assert len(at_tongue) == 2
    direct = multipliers_at(2, [5e3, 20e3], [2 * omega2, 2 * omega2])
    for row, multipliers in zip(at_tongue, direct):
        assert float(row["growth_n2"]) == pytest.approx(abs(dominant(multipliers)), rel=1e-11)  # 12 digits
        assert float(row["growth_n2"]) > 1.001
    degree2 = summary["results"]["degrees"]["2"]
    assert degree2["unstable_points"] == 2 and degree2["lowest_unstable_amplitude_Pa"] == pytest.approx(5e3)
    assert degree2["at_frequency_Hz"] == pytest.approx(tongue, rel=1e-9)
    assert summary["reference_check"]["passed"] and summary["reference_check"]["error"] < 1e-7
    assert {"stability_map.png", "stability_map_degrees.png"} <= set(summary["files"])


@pytest.mark.fast
@pytest.mark.parametrize("sets, field", [
    (["study.degrees=[1, 4]"], "study.degrees"),
    (["load.inner_pressure=1e5"], "load.inner_pressure"),
    (["liquid.viscosity=1e-3"], "liquid.viscosity"),  # inviscid only: refused, never ignored
    (["study.frequency_range=[3e7, 2e6]"], "study.frequency_range"),
    (["study.amplitude_range=[5e3]"], "study.amplitude_range"),
    (["study.points=[20, 1]"], "study.points"),
    (["study.points=[20, 2.5]"], "study.points"),
    (["ultrasound.amplitude=1e5", "ultrasound.frequency=1e6"], "[ultrasound]"),  # the map sweeps the drive itself
])
def test_bad_input_is_refused_before_any_work(tmp_path, sets, field):
    """Each bad scene stops in prepare with a one-line error naming the field; no output directory is made."""
    from workbench.core.prepare import prepare

    with pytest.raises(ValueError, match=re.escape(field)):
        prepare(SCENE, sets)
    assert not (tmp_path / "out").exists()


@pytest.mark.fast
def test_a_map_without_a_liquid_is_refused(tmp_path):
    """The map is of a shell driven through a liquid: a scene without [liquid] is refused naming the table."""
    from workbench.core.prepare import prepare

    text = SCENE.read_text().split("[liquid]")[0]
    scene = tmp_path / "dry.toml"
    scene.write_text(text)
    with pytest.raises(ValueError, match=re.escape("[liquid]")):
        prepare(scene, [])


@pytest.mark.fast
@pytest.mark.mpi
def test_two_ranks_give_the_serial_map(tmp_path):
    """mpirun -n 2 shares the points between the ranks (a stride) and gathers them: every growth and the counts
    agree with the serial run (measured to round-off; asserted 1e-9)."""
    sets = ["study.degrees=[2, 4]", "study.points=[4, 3]"]
    summaries = summaries_serial_and_two_ranks(tmp_path, SCENE, sets)
    serial, parallel = summaries[1]["results"], summaries[2]["results"]
    assert parallel["periodic_points"] == serial["periodic_points"]
    for n in ("2", "3", "4"):
        assert parallel["degrees"][n]["unstable_points"] == serial["degrees"][n]["unstable_points"]
        assert parallel["degrees"][n]["largest_growth_per_period"] == pytest.approx(
            serial["degrees"][n]["largest_growth_per_period"], rel=1e-9)
