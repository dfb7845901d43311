"""The rupture study: the rim-loaded open shell released at t = 0, by TS alpha2."""

from __future__ import annotations

import csv
import json
import math

import pytest

from conftest import REPO, command, summaries_serial_and_two_ranks

RUPTURE = REPO / "runs" / "rupture.toml"
SHORT = ["geometry.mesh_size=1e-7", "study.load_steps=4", "study.end_periods=2", "study.steps_per_period=20",
         "output.snapshot_every=10"]


def test_rupture_conserves_energy_and_writes_a_time_series(tmp_path):
    """Acceptance: with rho_inf = 1 and no load left, K + W stays at the released strain energy to 1e-3 (measured
    9.3e-6, so 1e-4 is asserted too); history.csv has the 40 steps once each, up to the end time.

    The run also writes a field time series ParaView opens (one XDMF grid per
    snapshot: steps 0, 10, 20, 30, 40), the rim starts at the loaded equilibrium
    (opened by the rim tension) and moves back toward Theta_op. A wrong kinetic
    energy, a load left applied, or a damping integrator breaks the energy bound.
    """
    out = tmp_path / "out"
    args = ["run", str(RUPTURE), "--out", str(out), "--quiet"]
    for item in SHORT:
        args += ["--set", item]
    result = command(args)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] is True
    results = summary["results"]
    assert results["energy_drift"] < 1e-3  # the acceptance bound
    assert results["energy_drift"] < 1e-4, results["energy_drift"]  # measured 9.3e-6
    assert results["initial_strain_energy"] > 0
    with open(out / "history.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(row["step"]) for row in rows] == list(range(41))
    theta_op = 2 * math.pi / 3
    assert results["initial_rim_polar_angle"] > theta_op + 0.03  # opened by the rim tension
    assert results["final_rim_polar_angle"] < results["initial_rim_polar_angle"]
    assert float(rows[-1]["time"]) == pytest.approx(results["end_time"], rel=1e-9)
    xdmf = (out / "fields.xdmf").read_text()
    assert xdmf.count('<Time Value=') >= 5 * 9  # 5 snapshots of 9 fields
    assert (out / "rupture.png").exists()


@pytest.mark.mpi
def test_rupture_same_summary_under_mpi(tmp_path):
    """Serial and mpirun -n 2 follow the same unfolding (10 steps): rim angles and energies to round-off (measured
    5e-15), asserted 1e-10; the energy drift, a small difference of energies, 9.2e-10, asserted 1e-8."""
    sets = ["geometry.mesh_size=1e-7", "study.load_steps=2", "study.end_periods=0.5", "study.steps_per_period=20",
            "output.fields=false"]
    summaries = summaries_serial_and_two_ranks(tmp_path, RUPTURE, sets)
    for key, value in summaries[1]["results"].items():
        rel = 1e-8 if key == "energy_drift" else 1e-10
        assert summaries[2]["results"][key] == pytest.approx(value, rel=rel, abs=1e-14), key


def test_rupture_of_the_inflated_shell_with_the_pressure_kept(tmp_path):
    """The self-equilibrated inflated open shell loses its rim traction, the pressure stays: the hole opens.

    The energy balance counts the pressure's work (its power integrated in
    time): K + W - W_p stays at the released strain energy to 5e-3 while the
    pressure puts in more than the initial energy (measured 3.5e-3 at 20 steps
    per period, 2.2e-3 at 80: a part that does not shrink with the step, see
    the README). A sign error in the power doubles W_p instead (drift ~ 10).
    """
    equilibrated = REPO / "runs" / "open_angle_equilibrated.toml"
    out = tmp_path / "out"
    args = ["run", str(equilibrated), "--out", str(out), "--quiet"]
    for item in ["study.type=rupture", "study.release_pressure=false", "study.rho_inf=1.0", "study.end_periods=0.5",
                 "study.steps_per_period=20", "geometry.mesh_size=1e-7", "study.load_steps=3", "output.fields=false",
                 "output.plots=false"]:
        args += ["--set", item]
    result = command(args)
    assert result.returncode == 0, result.stderr
    results = json.loads((out / "summary.json").read_text())["results"]
    assert results["energy_drift"] < 5e-3
    assert results["final_rim_polar_angle"] < 2 * math.pi / 3 - 0.1  # the cut hoop tension pulls the rim back north


def test_rupture_killed_and_resumed_is_the_uninterrupted_run(tmp_path, spawn):
    """A long unfolding run on a shared machine can be killed: SIGKILL after a checkpoint, then --resume,
    gives the uninterrupted run's rim angles and energy (round-off, asserted 1e-9) and a history with every step
    0..30 once (1.5 periods of 20 steps): a history cut short at the kill, or a step written twice, fails. Full Newton to round-off (a
    Jacobian every iteration, step tolerance 0), so that the resumed run repeats the uninterrupted one; with the
    default reuse and tolerance they agree to that tolerance, which moves the small energy drift by 2e-5 of itself."""
    import signal
    import subprocess

    from conftest import WORKBENCH, wait_for_checkpoint

    sets = SHORT + ["study.rho_inf=0.9", "study.end_periods=1.5", "output.checkpoint_every=5", "output.plots=false",
                    "study.newton_step_tolerance=0", "study.refactor_every=1"]
    args = []
    for item in sets:
        args += ["--set", item]
    full, killed = tmp_path / "full", tmp_path / "killed"
    assert command(["run", str(RUPTURE), "--out", str(full), "--quiet", *args]).returncode == 0
    process = spawn(WORKBENCH + ["run", str(RUPTURE), "--out", str(killed), "--quiet", *args],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for_checkpoint(killed, 10, process)
    process.send_signal(signal.SIGKILL)
    assert process.wait() == -signal.SIGKILL  # killed mid-run, not finished
    assert not (killed / "summary.json").exists()
    resumed = command(["run", str(RUPTURE), "--out", str(killed), "--quiet", "--resume", *args])
    assert resumed.returncode == 0, resumed.stderr
    expected, got = (json.loads((d / "summary.json").read_text())["results"] for d in (full, killed))
    for key in ("final_rim_polar_angle", "min_rim_polar_angle", "max_rim_polar_angle", "initial_strain_energy",
                "energy_drift", "end_time"):
        assert got[key] == pytest.approx(expected[key], rel=1e-9), key  # round-off: passes at 1e-10
    assert got["steps"] == expected["steps"] == 30

    def history(directory):
        with open(directory / "history.csv", newline="") as handle:
            return list(csv.DictReader(handle))

    rows, full_rows = history(killed), history(full)
    assert [int(row["step"]) for row in rows] == list(range(31))
    # the energy of every step, the restored ones and the recomputed ones, to the 12 digits history.csv keeps
    for row, full_row in zip(rows, full_rows):
        assert float(row["total_energy"]) == pytest.approx(float(full_row["total_energy"]), rel=1e-10), row["step"]
