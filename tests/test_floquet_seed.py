"""The released shell seeded with the growing Floquet solution of one degree (workbench/reduced/release_mode.py,
workbench/fem/radial_state.py, the collapse study), and its 3D growth a period against the Floquet multiplier.

The 3D run is held to the shape-stability model it was not built from (exact in angle, a radial grid of P4
elements, no mesh): the seed's amplitude and kinetic energy as the inner face's harmonic fit and the 3D energy
read them, and the growth a period as the multiplier, converging with the mesh.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import run_in_process, summaries_serial_and_two_ranks
from test_periodic_start import history
from workbench.reduced import release_mode

COLLAPSE = Path(__file__).resolve().parents[1] / "runs" / "collapse.toml"
SEED = ["study.floquet_seed_degree={degree}", "study.floquet_seed_amplitude={amplitude}"]


def seeded(degree: int, amplitude: float) -> list[str]:
    """The scene keys of a seed of ``degree`` at the inner-face RMS ``amplitude`` (m)."""
    return [item.format(degree=degree, amplitude=amplitude) for item in SEED]


@pytest.mark.fast
def test_the_comparison_reads_the_floquet_growth_over_the_range_and_a_period():
    """A synthetic Floquet solution mu^(t/T) |p(t)|, p periodic with a zero inside the period, beside a forced part
    1e-4 of it: over a linear range of 1.4 periods the growth to its end and the median A(t + T)/A(t) both give
    Floquet's to 1e-3; a range of 0.9 periods (water's case: no period) gives the rate alone; a multiplier 15 %
    off is outside the agreement; a range too short for the solution to grow tenfold gives no reading and says
    what to change."""
    period, mu = 1.9, 190.0
    t = np.linspace(0.0, 1.5 * period, 151)
    solution = mu ** (t / period) * np.abs(np.cos(2 * math.pi * t / period) + 0.3)
    amplitude = 1e-6 * (solution + 1e-4 * np.abs(np.sin(9.0 * t)))

    def mode(multiplier: float) -> release_mode.ReleaseMode:
        within = t[t <= period * (1 + 1e-12)]
        own = multiplier ** (within / period) * np.abs(np.cos(2 * math.pi * within / period) + 0.3) / 1.3
        return release_mode.ReleaseMode(14, None, None, None, None, None, complex(multiplier), period,
                                        np.vstack([within, own]))

    report = release_mode.comparison(mode(mu), t, amplitude, 1.4 * period, lambda line: None)
    assert report["readings"] == 41  # t + T <= 1.4 T: t <= 0.4 T, 40 intervals of T / 100
    assert report["fitted_growth_per_period"] == pytest.approx(mu, rel=1e-3)
    assert report["growth_in_range"] == pytest.approx(report["floquet_growth_in_range"], rel=1e-3)
    assert report["floquet_growth_in_range"] == pytest.approx(solution[140] / solution[0], rel=1e-3)
    assert abs(report["rate_difference"]) < 1e-3 and report["agree"]
    water = release_mode.comparison(mode(mu), t, amplitude, 0.9 * period, lambda line: None)
    assert water["fitted_growth_per_period"] is None and abs(water["rate_difference"]) < 1e-3 and water["agree"]
    assert not release_mode.comparison(mode(mu / 0.85), t, amplitude, 1.4 * period, lambda line: None)["agree"]
    lines = []
    short = release_mode.comparison(mode(mu), t, amplitude, 0.05 * period, lines.append)
    assert short["growth_rate"] is None and short["agree"] is None
    assert "raise study.end_periods" in lines[-1]


@pytest.mark.fast
def test_the_seed_is_the_declared_floquet_solution(tmp_path):
    """On the coarse full shell the seed of degree 4 at 1e-3 R_I (inner-face RMS) is what the inner face's harmonic
    fit reads at t = 0, beside what the same run unseeded reads there (the inflation's mesh-forced content, 7e-6 R_I
    a degree at h = 0.2 R_I): the seeded degree within that content of the declared amplitude, every other degree
    unchanged by the seed to 1e-3 of it; and the 3D kinetic energy at t = 0 (the unseeded run is at rest) is that
    of the seed's velocity through the thickness on the radial grid, radial and tangential,
    2 pi a^2 (U'^T M U' + n (n + 1) W'^T M W') (measured 1.1e-3, asserted 1e-2: the coarse mesh's interpolation;
    the tangential part is 14 % of it)."""
    degree, amplitude = 4, 1e-9
    coarse = ["geometry.sector=\"full\"", "geometry.mesh_size=2e-7", "study.end_periods=0.3"]
    first = {}
    for name, seed in (("seeded", seeded(degree, amplitude)), ("unseeded", [])):
        summary = run_in_process(tmp_path / name, coarse + seed, COLLAPSE)
        assert summary["converged"], summary.get("failure")
        first[name] = {key: values[0] for key, values in history(tmp_path / name / "out").items()}
    seeded_run, mesh = first["seeded"], first["unseeded"]
    a = amplitude / 1e-6
    key = f"inner_degree_{degree}"
    assert abs(seeded_run[key] - a) <= mesh[key] + 1e-6 * a, (seeded_run[key], mesh[key])
    for n in (m for m in range(1, 17) if m != degree):
        assert seeded_run[f"inner_degree_{n}"] == pytest.approx(mesh[f"inner_degree_{n}"], abs=1e-3 * a)
    from workbench.core.prepare import prepare

    mode = release_mode.release_mode(prepare(COLLAPSE, [*coarse, *seeded(degree, amplitude)]).scene, lambda line: None)
    assert mode.growth_until(mode.period) == pytest.approx(abs(mode.multiplier), rel=1e-9)  # the eigen-solution
    M = mode.grid.M
    kinetic = 2 * math.pi * a ** 2 * (mode.radial_rate @ M @ mode.radial_rate
                                      + degree * (degree + 1) * mode.tangential_rate @ M @ mode.tangential_rate)
    assert mesh["kinetic_energy"] == 0.0
    assert seeded_run["kinetic_energy"] == pytest.approx(kinetic, rel=1e-2)


@pytest.mark.fast
@pytest.mark.parametrize("sets, field", [
    (seeded(15, 2e-12) + ["geometry.sector=\"octant\""], "study.floquet_seed_degree"),  # odd: not in an octant
    (seeded(1, 2e-12) + ["geometry.sector=\"full\""], "study.floquet_seed_degree"),  # a translation, not a shape
    (seeded(17, 2e-12) + ["geometry.sector=\"full\""], "study.floquet_seed_degree"),  # beyond the harmonic fit
    (seeded(14, 0.0), "study.floquet_seed_amplitude"),
    (seeded(14, 5e-9), "study.floquet_seed_amplitude"),  # a quarter of the thickness is not a seed
    (seeded(14, 2e-12) + ["liquid.density=1000", "liquid.viscosity=1e-3"], "liquid.viscosity"),
    (seeded(14, 2e-12) + ["ambient.pressure=1e5"], "[ambient]"),
])
def test_bad_input_is_refused_before_any_work(tmp_path, sets, field):
    """Each bad seed stops in prepare with a one-line error naming the field; no output directory is made."""
    from workbench.core.prepare import prepare

    with pytest.raises(ValueError, match=re.escape(field)):
        prepare(COLLAPSE, sets)
    assert not (tmp_path / "out").exists()


@pytest.mark.fast
@pytest.mark.mpi
def test_two_ranks_give_the_serial_seeded_growth(tmp_path):
    """The seed is laid on each rank's part of the mesh: the seeded degree's amplitude after 0.6 periods (the compressed half-cycle) agrees
    with the serial run (to the 12 digits history.csv holds; asserted 1e-6)."""
    summaries_serial_and_two_ranks(tmp_path, COLLAPSE, ["geometry.mesh_size=1.2e-7", "study.end_periods=0.6",
                                                        "output.fields=false", *seeded(14, 2e-12)])
    serial, parallel = (history(tmp_path / f"n{ranks}") for ranks in (1, 2))
    assert parallel["inner_degree_14"][-1] == pytest.approx(serial["inner_degree_14"][-1], rel=1e-6)
    assert parallel["inner_degree_14"][-1] > 3 * serial["inner_degree_14"][0]  # it grew: the seed is in the motion


@pytest.mark.slow
def test_the_seeded_headline_grows_by_the_floquet_multiplier(tmp_path, verified):
    """The headline octant released with degree 14's growing Floquet solution at 2e-6 R_I: its amplitude grows by
    A(t + T)/A(t) = 187.1 (median over the first quarter period, before the flag ends the linear range) at
    h = 0.05 R_I against the multiplier 190.4 (asserted 3 %), and by 167.7 at the scene's h = 0.08 R_I: the
    difference falls 7 times for a 1.6 times finer mesh (asserted more than 4), the h^4 of P2 frequencies. From
    the mesh's own seed the same degree's growth a period ranges from 50 to 830 in the first period."""
    errors = {}
    for size in (8e-8, 5e-8):
        summary = run_in_process(tmp_path / f"h{size:g}", [f"geometry.mesh_size={size}", *seeded(14, 2e-12)],
                                 COLLAPSE)
        assert summary["converged"], summary.get("failure")
        report = summary["results"]["floquet_seed"]
        assert report["readings"] >= 20, report
        errors[size] = abs(report["relative_difference"])
    verified("collapse", "headline octant seeded with degree 14's growing Floquet solution, h = 0.05 R_I",
             "growth a period of degree 14, median A(t + T)/A(t)", report["fitted_growth_per_period"],
             report["floquet_growth_per_period"], "the Floquet multiplier (shape-stability model)", 3e-2)
    assert errors[5e-8] < errors[8e-8] / 4, errors


@pytest.mark.slow
def test_the_seeded_headline_in_water_grows_at_the_floquet_solutions_rate(tmp_path, verified):
    """In water the shell buckles in its first compression (the flag near t = 5.8, the period 12.9), so no period
    is read: the octant released with degree 14's growing Floquet solution (1.2e7 a period, subharmonic) at 1e-6 R_I
    grows by 154 to t = 5.66 against the solution's 183, a rate of 0.890 per gamma against 0.920 (-3.3 %; +2.1 % at
    h = 0.05 R_I; asserted 5 %)."""
    summary = run_in_process(tmp_path, ["liquid.density=1000", "study.end_time=4.2e-8", *seeded(14, 1e-12)], COLLAPSE)
    assert summary["converged"], summary.get("failure")
    report = summary["results"]["floquet_seed"]
    assert report["fitted_growth_per_period"] is None  # no period in the linear range
    assert report["floquet_growth_in_range"] > 100, report
    verified("collapse", "headline octant in water seeded with degree 14's growing Floquet solution, to t = 5.66",
             "growth rate of degree 14 over the linear range (per gamma)", report["growth_rate"],
             report["floquet_growth_rate"], "the Floquet solution's (shape-stability model, in water)", 5e-2)
