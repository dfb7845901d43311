"""A 3D run under ultrasound started on the periodic motion of its drive, seeded with shape noise, and set beside
the Floquet model (workbench/reduced/driven_start.py, workbench/fem/radial_state.py, the collapse study).

The 3D shell is held to references it was not built from: the 1D radial motion integrated by RK4 (not the shooting's
implicit steps, not the 3D mesh), the degree amplitudes the inner face's harmonic fit measures for the declared
noise, and, for the growth, the stability map's verdict on each side of a boundary.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import run_in_process, summaries_serial_and_two_ranks
from workbench.reduced import driven_shapes, driven_start
from workbench.reduced import shape_stability as shapes
from workbench.references.radial_grid import radial_grid

SCENE = Path(__file__).resolve().parents[1] / "runs" / "ultrasound_periodic.toml"
WATER = 1000.0 / 1100.0
MU, TAU = 20e6, math.sqrt(1100 * 1e-12 / 20e6)  # Pa and s: the scene's shear modulus and time scale
#: A coarse octant (in-plane 0.12 R_I): the breathing motion has no in-plane variation.
COARSE_OCTANT = ["geometry.sector=\"octant\"", "geometry.mesh_size=1.2e-7"]


def drive_settings(frequency: float, periods: float, steps: int = 40, pressure: float = 40e3) -> list[str]:
    """A drive of ``pressure`` (Pa) at ``frequency`` (Hz) for ``periods`` drive periods of ``steps`` steps each."""
    return [f"ultrasound.amplitude={pressure}", f"ultrasound.frequency={frequency}",
            f"study.end_time={periods / frequency}", f"study.time_step={1.0 / (steps * frequency)}"]


def history(summary_dir: Path) -> dict[str, np.ndarray]:
    with open(summary_dir / "history.csv") as handle:
        rows = list(csv.DictReader(handle))
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}


@pytest.mark.fast
def test_the_grid_field_is_its_lagrange_interpolant():
    """values_at reproduces a polynomial of the elements' degree exactly (P4 on each of two elements: to 1e-14)
    at any radius, and clips radii outside the shell to its faces (a curved mesh's nodes sit within 1e-16 of them)."""
    grid = radial_grid(1.02, 0.48, 2, 4)
    field = lambda y: y ** 4 - 3.0 * y ** 3 + y  # noqa: E731
    radii = np.linspace(1.0, 1.02, 37)
    assert grid.values_at(field(grid.nodes), radii) == pytest.approx(field(radii), abs=1e-14)
    assert grid.values_at(field(grid.nodes), np.array([0.999, 1.021])) == pytest.approx(field(np.array([1.0, 1.02])),
                                                                                         abs=1e-14)


@pytest.mark.fast
def test_the_comparison_reads_growth_from_the_envelope():
    """On a synthetic subharmonic growing by 1.1 a period beside a steady forced part 100 times smaller at the start,
    the fit over the second half returns 1.1 to 1e-3 and the degree grows in the run; a bounded beat (two
    frequencies, whose half-run slope is 0.97) does not grow; the verdicts agree with Floquet's only where they
    should, and a multiplier too slow to show in the run's periods is left undecided."""
    period = 2.0
    t = np.linspace(0.0, 30 * period, 30 * 40 + 1)
    growing = 1e-5 * 1.1 ** (t / period) * np.abs(np.sin(math.pi * t / period)) + 1e-7 * np.abs(np.sin(2 * math.pi * t / period))
    beat = 1e-5 * np.abs(np.sin(2.0 * t) + 0.7 * np.sin(2.37 * t))
    peaks = driven_start.envelope(t, growing, period)
    assert peaks.size == 30
    assert driven_start.fitted_growth(peaks) == pytest.approx(1.1, rel=1e-3)
    assert driven_start.fitted_growth(peaks[:7]) is None

    def report(growth: dict[int, float]) -> dict:
        start = driven_start.PeriodicStart(None, None, None, None, period, growth)
        return driven_start.comparison(start, t, {2: growing, 3: beat}, lambda line: None)

    right = report({2: 1.1, 3: 1.0})
    assert right["agree"] and right["growing_degrees"] == [2] and right["unstable_degrees"] == [2]
    assert right["degrees"]["2"]["growth_in_run"] == pytest.approx(1.1 ** 29, rel=0.05)
    assert not report({2: 1.0, 3: 1.0})["agree"]  # the run grows where Floquet is stable
    assert not report({2: 1.1, 3: 1.1})["agree"]  # Floquet grows where the run does not
    slow = report({2: 1.1, 3: 1.05})  # 1.05^29 = 4.1 < DECIDABLE: the beat cannot refute it
    assert slow["agree"] and not slow["degrees"]["3"]["decided"]


@pytest.mark.fast
def test_the_3d_shell_follows_the_periodic_motion_it_starts_on(tmp_path, verified):
    """Started on the periodic motion (40 kPa at 23 MHz, no point of any tongue), the 3D shell's inner face follows
    the 1D motion that RK4 integrates from the same start to 0.5 % of its amplitude at every step for two periods
    (measured 0.22 %: the coarse octant's own breathing frequency). Released from rest under the same drive, it
    carries its free breathing beside the forced motion and departs from it by more than its amplitude (measured
    2.2 times): what the periodic start removes."""
    frequency, pressure = 23e6, 40e3
    grid = shapes.shape_model(2, 1.02, 0.48, liquid=WATER).grid
    amplitude, omega = pressure / MU, 2 * math.pi * frequency * TAU
    base = driven_shapes.driven_base(grid, WATER, np.array([amplitude]), np.array([omega]))
    u, v = np.split(base.start[0], 2)
    rk4 = shapes.RadialBase(grid, WATER, (amplitude, omega))
    period, substeps = 2 * math.pi / omega, 12000  # RK4 below the thickness modes' stability limit
    h = period / substeps
    reference = [u[0]]
    for k in range(2 * substeps):
        u, v = rk4.step(u, v, h, k * h)
        reference.append(u[0])
    reference = np.array(reference)
    size = np.max(np.abs(reference))
    departures = {}
    for start in ("periodic", "rest"):
        summary = run_in_process(tmp_path / start, COARSE_OCTANT + drive_settings(frequency, 2) +
                                 [f"study.start=\"{start}\"", "study.shape_noise=0"], SCENE)
        assert summary["converged"], summary.get("failure")
        rows = history(tmp_path / start / "out")
        at = np.interp(rows["time"], np.arange(reference.size) * h, reference)
        departures[start] = float(np.max(np.abs(rows["inner_radial_displacement"] - at)) / size)
    verified("stability-map", "3D octant in water started on the periodic motion, 40 kPa at 23 MHz, 2 periods",
             "largest departure of the inner face (fraction of the amplitude)", departures["periodic"], 0.0,
             "the 1D radial motion integrated by RK4 from the same start", 5e-3, relative=False)
    assert departures["rest"] > 0.3, departures


@pytest.mark.fast
def test_the_declared_shape_noise_is_what_the_harmonic_fit_measures(tmp_path):
    """On the full shell each degree 2..N is seeded at study.shape_noise (RMS over the sphere): the inner face's
    least-squares harmonic fit (at the face's nodes, where the interpolated noise is exact) reads every one at t = 0
    as declared (measured to 1e-12, asserted 1e-6: a wrong normalisation or a degree's content landing in another
    fails), and degree 1 (a translation, not seeded) at 2e-13 of it: the noise a growth is fitted from is the one
    declared."""
    noise = 1e-11
    summary = run_in_process(tmp_path, ["geometry.mesh_size=2e-7", "study.shape_noise=1e-11", "study.start=\"rest\"",
                                        *drive_settings(23e6, 0.1, steps=20)], SCENE)
    assert summary["converged"], summary.get("failure")
    top = summary["results"]["liquid_max_degree"]
    first = {key: values[0] for key, values in history(tmp_path / "out").items()}
    seeded = np.array([first[f"inner_degree_{n}"] for n in range(2, min(top, 16) + 1)]) / (noise / 1e-6)
    assert seeded == pytest.approx(1.0, abs=1e-6), seeded
    assert first["inner_degree_1"] < 1e-6 * noise / 1e-6


@pytest.mark.fast
@pytest.mark.parametrize("sets, field", [
    (["liquid.viscosity=1e-3"], "liquid.viscosity"),  # the periodic start's 1D model is inviscid: refused
    (["load.inner_pressure=1e4"], "load.inner_pressure"),
    (["study.shape_noise=5e-9"], "study.shape_noise"),  # a quarter of the thickness is not a seed
    (["study.start=\"resting\""], "study.start"),
    (["surface_tension.outer=0.05"], "[surface_tension]"),
])
def test_bad_input_is_refused_before_any_work(tmp_path, sets, field):
    """Each bad scene stops in prepare with a one-line error naming the field; no output directory is made."""
    from workbench.core.prepare import prepare

    with pytest.raises(ValueError, match=re.escape(field)):
        prepare(SCENE, sets)
    assert not (tmp_path / "out").exists()


@pytest.mark.fast
def test_a_periodic_start_without_a_drive_is_refused(tmp_path):
    """study.start = "periodic" needs the drive whose motion it starts on: a scene without [ultrasound] is refused
    naming the key."""
    from workbench.core.prepare import prepare

    scene = tmp_path / "undriven.toml"
    scene.write_text(re.sub(r"\[ultrasound\][^\[]*", "", SCENE.read_text()))
    with pytest.raises(ValueError, match=re.escape("study.start")):
        prepare(scene, [])


@pytest.mark.fast
def test_a_drive_without_periodic_motion_stops_with_the_reason(tmp_path):
    """At 100 kPa beside the breathing resonance (10.5 MHz) the undamped shell has no periodic motion: the run stops
    before meshing and says why and what to do."""
    summary = run_in_process(tmp_path, COARSE_OCTANT + drive_settings(10.5e6, 1, pressure=1e5), SCENE)
    assert summary["converged"] is False
    assert "no periodic radial motion" in summary["failure"] and "start at rest" in summary["failure"]


@pytest.mark.fast
@pytest.mark.mpi
def test_two_ranks_give_the_serial_periodic_start(tmp_path):
    """The periodic start and the noise are laid on each rank's part of the mesh: the inner face's motion and every
    degree amplitude after a period agree with the serial run (to the 12 digits history.csv holds; asserted 1e-6)."""
    summaries_serial_and_two_ranks(tmp_path, SCENE, COARSE_OCTANT + drive_settings(23e6, 1))
    serial, parallel = (history(tmp_path / f"n{ranks}") for ranks in (1, 2))
    assert parallel["inner_radial_displacement"] == pytest.approx(serial["inner_radial_displacement"], rel=1e-6,
                                                                  abs=1e-6 * np.max(np.abs(serial["inner_radial_displacement"])))
    for n in (2, 4, 6):
        key = f"inner_degree_{n}"
        assert parallel[key][-1] == pytest.approx(serial[key][-1], rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("frequency, unstable", [(22e6, [4]), (23e6, [])])
def test_3d_runs_lie_on_the_maps_side_of_degree_fours_tongue(tmp_path, frequency, unstable):
    """The octant in water at 40 kPa, started on the periodic motion with every degree seeded at 1e-5 R_I, for 30
    drive periods: at 22 MHz, inside degree 4's principal tongue (the map: 1.1013 a period, every other degree
    stable), degree 4 grows by 14 and by 1.1004 a period over the second half, within 0.2 % of the multiplier
    (asserted 0.5 %, a twentieth of its excess; without Plesset's moving-sphere terms the run gave 1.070); at
    23 MHz, beside the tongue (the map: every degree stable), no degree grows beyond its seeded beat (degree 4 by
    1.3 at most). Both runs' verdicts agree with the map's for every degree the octant admits."""
    summary = run_in_process(tmp_path, drive_settings(frequency, 30) + ["geometry.sector=\"octant\"", "geometry.mesh_size=0"],
                             SCENE)  # the octant's default mesh, h = 0.08 R_I
    assert summary["converged"], summary.get("failure")
    report = summary["results"]["floquet"]
    assert report["agree"], report
    assert report["unstable_degrees"] == unstable and report["growing_degrees"] == unstable
    for n in unstable:
        row = report["degrees"][str(n)]
        assert row["fitted_growth_per_period"] == pytest.approx(row["floquet_growth_per_period"], rel=5e-3)
