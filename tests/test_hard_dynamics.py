"""Hard cases of the collapse dynamics: long runs and dynamic buckling.

Stable means: the right answer, or a clear flag or stop; never a quiet wrong number, never NaN. Each run
directory is scanned for non-finite numbers. Scenes in runs/hard/.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from conftest import REPO, assert_finite_outputs, run_in_process
from workbench.post.timeseries import damped_oscillation_fit, zero_crossings
from workbench.references.generalised_alpha import discrete_mode

HARD = REPO / "runs" / "hard"


def history(tmp_path) -> dict[str, np.ndarray]:
    """history.csv of the run in tmp_path/out, by column."""
    rows = list(csv.DictReader((tmp_path / "out" / "history.csv").read_text().splitlines()))
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}


def breathing_reference(summary: dict, rho_inf: float) -> tuple[float, float, float]:
    """(1D nonlinear angular frequency, generalised-alpha's discrete frequency and decay rate of it at the run's step)."""
    omega = 2 * math.pi / summary["reference"]["radial_1d"]["period"]
    frequency, decay = discrete_mode(rho_inf, omega, summary["results"]["time_step"])
    return omega, frequency, decay


def windowed_residual(t: np.ndarray, x: np.ndarray, omega: float, windows: int) -> np.ndarray:
    """RMS of x minus its least-squares breathing fit (cos, sin at omega and 2 omega, offset) in equal time windows."""
    edges = np.linspace(t[0], t[-1], windows + 1)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (t >= lo) & (t <= hi)
        tw, xw = t[inside], x[inside]
        columns = np.column_stack([np.cos(omega * tw), np.sin(omega * tw), np.cos(2 * omega * tw),
                                   np.sin(2 * omega * tw), np.ones_like(tw)])
        coefficients, *_ = np.linalg.lstsq(columns, xw, rcond=None)
        out.append(np.sqrt(np.mean((xw - columns @ coefficients) ** 2)))
    return np.array(out)


@pytest.mark.hard
def test_fifty_periods_at_rho_inf_one_keep_energy_and_phase(tmp_path):
    """50 breathing periods without numerical damping: the energy error stays bounded and the phase is exact.

    rho_inf = 1 is the trapezoidal rule: exact energy for a linear system; for the nonlinear shell an
    error O((omega dt)^2) times the size of the nonlinear terms, the strain amplitude eps. Measured
    0.4 (omega dt)^2 eps at p/mu = 1e-4 and at 1e-3 alike (1.39e-5 and 1.46e-4 at 25 steps a period,
    and 9.3e-6 at 100 steps, 1e-3: the (omega dt)^2 scaling); asserted: below (omega dt)^2 eps, and
    no secular growth (the last 10 periods' worst error no larger than the first 10 periods').
    The breathing frequency fitted over the whole run is the 1D nonlinear one times the trapezoidal
    rule's own dispersion (2 atan(omega dt / 2) / dt, references/generalised_alpha.py): measured 3.3e-5
    from it (0.5 % from the uncorrected 1D one), asserted 1e-4, so a wrong period or a phase that slips
    over the run shows. The non-spherical motion (the breathing mode of the coarse octant mesh couples
    to bending modes of degree 12 near its frequency) stays bounded, under 3 % of the breathing amplitude
    (measured 1.9 %) and no larger in the second half, and the modal check at the most compressed state
    finds the shell stable.
    """
    summary = run_in_process(tmp_path, [], HARD / "long_energy.toml")
    assert summary["converged"] is True
    assert assert_finite_outputs(tmp_path / "out") >= 3
    h = history(tmp_path)
    t, energy, inner = h["time"], h["total_energy"], h["inner_radial_displacement"]
    omega_1 = summary["reference"]["linear"]["breathing_frequency"]
    period, dt = 2 * math.pi / omega_1, summary["results"]["time_step"]
    error = np.abs(energy - energy[0]) / energy[0]
    assert error.max() < (omega_1 * dt) ** 2 * abs(inner[0])
    assert error[t >= t[-1] - 10 * period].max() <= error[t <= 10 * period].max()
    omega, discrete, decay = breathing_reference(summary, 1.0)
    assert decay == 0.0
    fit = damped_oscillation_fit(t, inner)
    assert abs(fit["angular_frequency"] - discrete) / discrete < 1e-4
    assert abs(fit["angular_frequency"] - omega) / omega > 1e-3  # the dispersion is resolved, not within tolerance
    assert abs(fit["decay_rate"]) < 1e-5
    assert len(zero_crossings(t, inner)) >= 99
    spread, second_half = h["inner_spread"], t > t[-1] / 2
    assert spread.max() < 0.03 * abs(inner[0])
    assert spread[second_half].max() <= spread[~second_half].max()
    check = summary["results"]["non_spherical"]["modal_check"]
    assert check["unstable"] is False and check["lowest_omega_squared"] > 0 and check["negative_eigenvalues"] == 0


@pytest.mark.hard
def test_fifty_periods_at_rho_inf_below_one_damp_the_unresolved_modes(tmp_path):
    """50 periods with rho_inf = 0.8: the release's unresolved ringing decays, the energy decays monotonically.

    The release puts energy into the thickness modes (omega dt = 60), which show at the step points as
    a high-frequency ringing: the energy jumps by up to 0.6 % from step to step in the first steps
    (generalised-alpha's energy at the step points is not monotone for an unresolved mode). Measurable
    decay: (1) the per-period maxima of the total energy fall every period (measured: each by at least
    1.3e-4 of it), and after the first period no step raises the energy by more than 1e-4 of it
    (measured 4.4e-5, the breathing mode's own exchange); (2) the high-frequency residual of the inner
    displacement, what a least-squares fit of the breathing oscillation (cos and sin at its frequency and
    twice it, an offset) leaves in each period, falls by 10x after the first period (measured 7.2e-8 to
    6.8e-9 R_I) and never returns above a third of it (measured 1.7e-8, from the bounded non-spherical
    exchange); (3) the breathing mode keeps generalised-alpha's own frequency and decay rate for its
    omega dt (references/generalised_alpha.py): measured 3.3e-5 and 2.3 % from them, asserted 1e-4 and 10 %.
    """
    summary = run_in_process(tmp_path, [], HARD / "long_damped.toml")
    assert summary["converged"] is True
    assert assert_finite_outputs(tmp_path / "out") >= 3
    h = history(tmp_path)
    t, energy, inner = h["time"], h["total_energy"], h["inner_radial_displacement"]
    period = 2 * math.pi / summary["reference"]["linear"]["breathing_frequency"]
    periods = int(round(t[-1] / period))
    maxima = np.array([energy[(t >= k * period) & (t < (k + 1) * period)].max() for k in range(periods)])
    assert np.all(np.diff(maxima) < 0)
    assert np.max(np.diff(energy)[t[1:] > period]) / energy[0] < 1e-4
    omega, discrete, decay = breathing_reference(summary, 0.8)
    residual = windowed_residual(t, inner, discrete, periods)
    assert residual[1:10].max() < residual[0] / 10
    assert residual[1:].max() < residual[0] / 3
    fit = damped_oscillation_fit(t, inner)
    assert abs(fit["angular_frequency"] - discrete) / discrete < 1e-4
    assert fit["decay_rate"] == pytest.approx(decay, rel=0.1)


@pytest.mark.hard
def test_full_shell_with_an_imperfection_buckles_and_is_flagged(tmp_path):
    """The headline shell (p/mu = 0.01) compressed past its buckling threshold: the growth is reported, not hidden.

    Full shell with a P_6 imperfection of 2 % of the thickness. The compressive swing (hoop strain about
    5 %) is far past the static buckling strain (about 0.7 %, Zoelly p_cr/mu = 1.5e-3). The workbench
    must record the degree amplitudes of the inner face and see the seeded degree grow (measured 41x
    from its minimum in the compression) to stand above its unseeded neighbours n = 5, 7 (which grow
    from the mesh's 1e-6 R_I; measured 15x), flag the run (non-spherical RMS above 1 % of the initial
    displacement; measured at t = 1.22), report no spherical value read after the flag, and the modal
    check at the most compressed state must find negative eigenvalues of the tangent stiffness (measured
    691, the lowest omega^2 = -76 at n >= 16). The collapse time, read before the flag, is still the
    1D one (0.5 %; measured 8e-4).
    """
    summary = run_in_process(tmp_path, [], HARD / "buckling_full.toml")
    assert summary["converged"] is True
    assert assert_finite_outputs(tmp_path / "out") >= 3
    results = summary["results"]
    growth = results["non_spherical"]
    assert growth["flagged"] is True
    assert growth["seeded_degree"] == 6
    seeded = growth["degrees"]["6"]
    assert seeded["growth_factor"] > 10
    assert seeded["max"] > 5 * max(growth["degrees"][n]["max"] for n in ("5", "7"))
    assert growth["flag_time"] < summary["results"]["steps"] * results["time_step"]
    check = growth["modal_check"]
    assert check["unstable"] is True and check["lowest_omega_squared"] < 0 and check["negative_eigenvalues"] > 0
    assert results["collapse_time"] is not None, "the collapse precedes the flag: it must be read and checked"
    assert results["collapse_time"] < growth["flag_time"]
    assert summary["error"]["radial_1d"]["collapse_time"] < 5e-3  # measured 8e-4
    assert results["period"] is None
    h = history(tmp_path)
    assert h["inner_degree_6"].max() == pytest.approx(seeded["max"], rel=1e-9)
    rms = np.sqrt(sum(h[f"inner_degree_{n}"] ** 2 for n in range(1, 17)))
    assert np.all(rms <= h["inner_spread"] * 1.01)  # the degrees n <= 16 are a part of the whole spread (Measures)
    assert rms[0] == pytest.approx(h["inner_spread"][0], rel=1e-2)  # at release it is all the seeded degree


@pytest.mark.fast
def test_imperfection_keys_are_checked_before_meshing():
    """An odd-degree imperfection on an octant (not symmetric about z = 0) and one on the open shell are refused in one line."""
    from workbench.core.scene_format import load_scene
    from workbench.core.schema import SceneError

    with pytest.raises(SceneError, match=r"geometry.imperfection_degree: an odd degree \(5\)"):
        load_scene(REPO / "runs" / "collapse.toml", ["geometry.imperfection=0.01", "geometry.imperfection_degree=5"])
    with pytest.raises(SceneError, match=r"geometry.imperfection: applies only when geometry.sector"):
        load_scene(REPO / "runs" / "open_angle.toml", ["geometry.imperfection=0.01"])
    assert load_scene(REPO / "runs" / "collapse.toml", ["geometry.sector=full", "geometry.imperfection=0.01",
                                                        "geometry.imperfection_degree=5"]).geometry.imperfection == 0.01
