"""Checkpoint and restart of the collapse study: SIGKILL then --resume = uninterrupted, SIGTERM, refusals."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import xml.etree.ElementTree as ElementTree

import h5py
import pytest

from conftest import REPO, SIGNALLED_MPI_ENV, WORKBENCH, command, wait_for_checkpoint

COLLAPSE = REPO / "runs" / "collapse.toml"
#: 30 steps of a coarse thesis shell: collapse at step ~27, a checkpoint every 5 steps, fields every 4.
#: Full Newton solved to round-off (a Jacobian every iteration, step tolerance 0): the restart is then exact to
#: round-off, which these tests check. With the default reuse and tolerance a resumed run's Jacobians are built
#: at other iterates than the uninterrupted run's, and the two agree to the Newton tolerance instead.
SETS = ["geometry.mesh_size=1.5e-7", "study.load_steps=2", "study.end_periods=0.3", "output.plots=false",
        "output.checkpoint_every=5", "output.snapshot_every=4", "study.newton_step_tolerance=0", "study.refactor_every=1"]


def _args(out, *extra):
    args = ["run", str(COLLAPSE), "--out", str(out), "--quiet"]
    for item in SETS:
        args += ["--set", item]
    return args + list(extra)


def _start(spawn, out, ranks: int = 1) -> subprocess.Popen:
    prefix = ["mpirun", "-n", str(ranks)] if ranks > 1 else []
    return spawn(prefix + WORKBENCH + _args(out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def terminate_ranks(process: subprocess.Popen) -> None:
    """SIGTERM to the run's ranks themselves, as a batch system sends it to every task of a job. (Signalling mpirun
    instead makes Open MPI follow its SIGTERM with a SIGKILL one second later, which a loaded machine can let
    arrive before the ranks have checkpointed.)"""
    ids = subprocess.run(["ps", "-s", str(process.pid), "-o", "pid=,comm="], capture_output=True, text=True).stdout
    ranks = [int(pid) for pid, name in (line.split(None, 1) for line in ids.splitlines()) if name.strip() != "mpirun"]
    assert ranks, ids
    for pid in ranks:
        os.kill(pid, signal.SIGTERM)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("restart") / "full"
    result = command(_args(out))
    assert result.returncode == 0, result.stderr
    return out, json.loads((out / "summary.json").read_text())


def _history_rows(out) -> list[dict]:
    with open(out / "history.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def _history_steps(out) -> list[int]:
    return [int(row["step"]) for row in _history_rows(out)]


def _series_times(out) -> dict[str, list[float]]:
    """Times of each field's XDMF series, over fields.xdmf and its continuations fields.from_step<N>.xdmf;
    every HDF5 dataset they name must exist, and each continuation has its own mesh."""
    series: dict[str, list[float]] = {}
    for path in sorted(out.glob("fields*.xdmf"), key=lambda p: (len(p.name), p.name)):
        root = ElementTree.parse(path).getroot()
        with h5py.File(path.with_suffix(".h5"), "r") as h5:
            assert "Mesh/mesh/geometry" in h5
            for grid in root.iter("Grid"):
                if grid.get("CollectionType") == "Temporal":
                    series.setdefault(grid.get("Name"), []).extend(float(g.find("Time").get("Value")) for g in grid)
                    for item in grid.iter("DataItem"):
                        assert item.text.split(":", 1)[1] in h5
    return series


@pytest.mark.mpi
def test_sigkill_then_resume_gives_the_uninterrupted_collapse(tmp_path, uninterrupted, spawn):
    """Killed (SIGKILL) after the checkpoint of step 15, resumed on two ranks: the uninterrupted serial collapse time.

    The restart is exact to round-off (measured 8e-14 serially, 3e-14 on two
    ranks; the acceptance asks 1e-6): TSALPHA2's acceleration is restored, not
    re-estimated (a naive restart from u and u_t alone is 1e-4 off after five
    steps), and the values are matched to the dofs by coordinates, so another
    rank count (or partition) resumes too. The history has every step once, with the
    uninterrupted values (1e-6; the period is beyond these 0.3 periods), and
    the field series are valid and continued without duplicated times.
    """
    full_out, full_summary = uninterrupted
    out = tmp_path / "killed"
    process = _start(spawn, out)
    wait_for_checkpoint(out, 15, process)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (out / "summary.json").exists()
    result = command(_args(out, "--resume"), ranks=2)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in ("collapse_time", "outer_collapse_time", "min_inner_displacement", "energy_drift"):
        # round-off (the collapse time: 8e-14); 1e-9 leaves room for the energy drift, a difference of energies
        assert summary["results"][key] == pytest.approx(full_summary["results"][key], rel=1e-9), key
    got, expected = summary["results"]["collapse_time"], full_summary["results"]["collapse_time"]
    assert abs(got / expected - 1) < 1e-12, f"restart error {abs(got / expected - 1):.1e}"  # round-off, not just 1e-6
    assert _history_steps(out) == list(range(31))
    # the restored steps and the recomputed ones, to the 12 digits history.csv keeps
    for row, full_row in zip(_history_rows(out), _history_rows(full_out)):
        for key in ("time", "inner_radial_displacement", "total_energy"):
            assert float(row[key]) == pytest.approx(float(full_row[key]), rel=1e-10, abs=1e-15), (row["step"], key)
    resumed, full = _series_times(out), _series_times(full_out)
    assert resumed.keys() == full.keys() and len(resumed) == 4
    for name, times in resumed.items():
        assert times == pytest.approx(full[name], rel=1e-12)
        assert all(b > a for a, b in zip(times, times[1:]))  # no duplicated time


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [1, 2])
def test_sigterm_checkpoints_and_stops_then_resumes(tmp_path, uninterrupted, ranks, spawn):
    """SIGTERM (a batch system's warning, to every rank) makes the run checkpoint its current step and stop.

    The exit status is 3 (mpirun passes the ranks' on); the summary says it was interrupted, holds
    no results and tells how to resume; --resume on the same ranks then
    finishes with the collapse time of the uninterrupted serial run (1e-6:
    two ranks give the serial answer too).
    """
    out = tmp_path / "term"
    process = _start(spawn, out, ranks)
    wait_for_checkpoint(out, 5, process)
    if ranks == 1:
        process.send_signal(signal.SIGTERM)
    else:
        terminate_ranks(process)
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 3, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["converged"] is False and "results" not in summary
    assert "--resume" in summary["failure"] and "SIGTERM" in summary["failure"]
    stopped = json.loads((out / "checkpoint" / "latest.json").read_text())["step"]
    assert _history_steps(out) == list(range(stopped + 1))  # the checkpoint is of the last recorded step
    result = command(_args(out, "--resume"), ranks=ranks)
    assert result.returncode == 0, result.stderr
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed["results"]["collapse_time"] == pytest.approx(uninterrupted[1]["results"]["collapse_time"], rel=1e-6)


@pytest.mark.mpi
def test_sigterm_to_mpirun_reaches_the_ranks_in_time_to_checkpoint(tmp_path, spawn):
    """SIGTERM to mpirun (Ctrl-C or a batch system that signals mpirun, not srun's tasks), with Open MPI's kill
    delay raised as the cluster guide says: mpirun forwards SIGTERM 10 s later and the ranks checkpoint the step
    they are on and stop, with an interrupted summary and a history ending at that step.

    The run is 3 periods (about 300 steps), so it cannot finish in the 10 s before the signal arrives.
    """
    out = tmp_path / "mpirun"
    process = spawn(["mpirun", "-n", "2", *WORKBENCH, *_args(out, "--set", "study.end_periods=3")],
                    env=SIGNALLED_MPI_ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    first = wait_for_checkpoint(out, 5, process)["step"]
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=300)
    assert process.returncode != 0, stderr  # mpirun's own status after it stopped its ranks
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and "SIGTERM" in summary["failure"] and "--resume" in summary["failure"]
    stopped = json.loads((out / "checkpoint" / "latest.json").read_text())["step"]
    assert first < stopped < 300, (first, stopped)  # checkpointed where the signal arrived, not at the kill
    assert _history_steps(out) == list(range(stopped + 1))


def test_resume_refusals_are_clear_and_cheap(tmp_path, uninterrupted):
    """--resume without a checkpoint or with another scene: exit 2, one line naming why.

    Also refused before any work: checkpoints with rho_inf = 0 (the step's stage
    time is that of TS's start-up, which a restart replays) or with an adaptive step.
    """
    result = command(_args(tmp_path / "none", "--resume"))
    assert result.returncode == 2 and "no checkpoint" in result.stderr
    done = uninterrupted[0]
    result = command(_args(done, "--resume", "--set", "study.end_periods=0.4"))
    assert result.returncode == 2 and "study.end_periods" in result.stderr
    for setting, words in (("study.rho_inf=0.0", "study.rho_inf >= 0.001"), ("study.time_adapt=basic", "fixed time steps")):
        result = command(["check", str(COLLAPSE), "--set", "output.checkpoint_every=5", "--set", setting])
        assert result.returncode == 2 and words in result.stderr
