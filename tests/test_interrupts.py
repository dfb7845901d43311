"""Resume integrity and interrupts: a checkpoint continues only its own scene and mesh, whatever happened to
resolved_scene.toml; a damaged checkpoint is named in one line; Ctrl-C (SIGINT) stops a checkpointing time
loop like SIGTERM and ends any other run with an interrupted summary; exit status 130, never a traceback."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
from mpi4py import MPI

from conftest import HEADLINE, REPO, WORKBENCH, command, wait_for_checkpoint
from workbench.core.failures import Interrupted

COLLAPSE = REPO / "runs" / "collapse.toml"
#: The coarse collapse of test_restart: 30 steps, a checkpoint every 5 (the last of step 30), each step solved to the
#: schema's default Newton tolerance (1e-10 |u|): a resumed run agrees with the uninterrupted one to that tolerance,
#: which the 1e-7 bounds below are for (the headline scene sets 1e-8).
SETS = ["geometry.mesh_size=1.5e-7", "study.load_steps=2", "study.end_periods=0.3", "output.plots=false",
        "output.checkpoint_every=5", "output.snapshot_every=4", "study.newton_step_tolerance=1e-10"]
LAST = "step0000030.rank0.npz"


def _args(out, *extra, scene=COLLAPSE, sets=SETS):
    args = ["run", str(scene), "--out", str(out)]
    for item in sets:
        args += ["--set", item]
    return args + list(extra)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """An uninterrupted coarse collapse, its final checkpoint at step 30: the directory and its summary."""
    out = tmp_path_factory.mktemp("interrupts") / "full"
    result = command(_args(out, "--quiet"))
    assert result.returncode == 0, result.stderr
    return out, json.loads((out / "summary.json").read_text())


@pytest.fixture
def run(finished, tmp_path):
    """A copy of the finished run to damage."""
    return shutil.copytree(finished[0], tmp_path / "run")


def _no_traceback(result) -> None:
    assert "Traceback" not in result.stdout + result.stderr, result.stdout + result.stderr


def _refused(result, run, *words) -> None:
    """Refused before any work: exit 2, one line on stderr with ``words``, the finished run's summary untouched."""
    _no_traceback(result)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert all(word in lines[0] for word in words), lines[0]
    assert json.loads((run / "summary.json").read_text())["converged"] is True


def _failed(result, run, *words) -> None:
    """Refused when the checkpoint is read: exit 1, a failed summary whose one-line failure has ``words``."""
    _no_traceback(result)
    assert result.returncode == 1, result.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["converged"] is False and "\n" not in summary["failure"]
    assert all(word in summary["failure"] for word in words), summary["failure"]
    assert f"error: {summary['failure']}" in (run / "run.log").read_text()


@pytest.mark.fast
def test_a_changed_scene_never_resumes_whatever_resolved_scene_toml_says(run):
    """The scene's hash in latest.json decides: resolved_scene.toml edited to the new scene, or deleted, only
    loses the names of the keys that differ. The same scene still resumes with the file deleted."""
    from workbench.core.prepare import prepare

    changed = SETS + ["study.end_periods=0.4"]
    _refused(command(_args(run, "--quiet", "--resume", sets=changed)), run, "differs", "study.end_periods")
    (run / "resolved_scene.toml").write_text(prepare(COLLAPSE, changed).scene.to_toml())
    _refused(command(_args(run, "--quiet", "--resume", sets=changed)), run, "differs", "latest.json",
             "resolved_scene.toml was changed")
    (run / "resolved_scene.toml").unlink()
    _refused(command(_args(run, "--quiet", "--resume", sets=changed)), run, "differs", "latest.json",
             "resolved_scene.toml is missing")
    result = command(_args(run, "--quiet", "--resume"))
    assert result.returncode == 0, result.stderr


def _truncate_latest(run):
    path = run / "checkpoint" / "latest.json"
    path.write_text(path.read_text()[:40])


def _garbage_latest(run):
    (run / "checkpoint" / "latest.json").write_bytes(b"\x00\xff not json")


def _older_latest(run):
    path = run / "checkpoint" / "latest.json"
    meta = json.loads(path.read_text())
    del meta["scene_sha256"]
    path.write_text(json.dumps(meta))


def _remove_rank_file(run):
    (run / "checkpoint" / LAST).unlink()


def _garbage_rank_file(run):
    (run / "checkpoint" / LAST).write_bytes(b"PK\x03\x04 truncated")


@pytest.mark.parametrize("damage, words", [
    pytest.param(_truncate_latest, ["latest.json", "is not valid JSON"], marks=pytest.mark.fast, id="truncated-latest"),
    pytest.param(_garbage_latest, ["latest.json", "is not valid JSON"], id="garbage-latest"),
    pytest.param(_older_latest, ["latest.json", "has no scene_sha256"], id="latest-without-scene-hash"),
    pytest.param(_remove_rank_file, [LAST, "is missing"], marks=pytest.mark.fast, id="missing-rank-file"),
    pytest.param(_garbage_rank_file, [LAST, "is not a valid npz file"], id="garbage-rank-file"),
])
def test_a_damaged_checkpoint_is_refused_before_any_work_in_one_line(run, damage, words):
    """Every file of the checkpoint is checked before any work (no array is read); the line names the file."""
    damage(run)
    _refused(command(_args(run, "--quiet", "--resume")), run, "--resume", *words)


def test_a_rank_file_of_the_wrong_shape_fails_the_run_in_one_line(run):
    """Damage only reading the arrays shows (a valid archive, a short array) is a failed summary, not a traceback."""
    path = run / "checkpoint" / LAST
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    arrays["v"] = arrays["v"][:-3]
    np.savez(path, **arrays)
    _failed(command(_args(run, "--quiet", "--resume")), run, LAST, "wrong shape")


def test_a_checkpoint_of_another_mesh_fails_the_run_naming_what_differs(run):
    """The mesh fingerprint in latest.json is compared when the checkpoint is read (the same scene may mesh
    differently with another Gmsh); here its cell count is made wrong."""
    path = run / "checkpoint" / "latest.json"
    meta = json.loads(path.read_text())
    cells = meta["mesh"]["cells"]
    meta["mesh"]["cells"] = cells + 1
    path.write_text(json.dumps(meta))
    _failed(command(_args(run, "--quiet", "--resume")), run, "mesh", f"cells {cells + 1} in the checkpoint, {cells} here")


def _history_steps(out) -> list[int]:
    with open(out / "history.csv", newline="") as handle:
        return [int(row["step"]) for row in csv.DictReader(handle)]


def _messages(log) -> list[str]:
    """The messages of run.log, without their time stamps."""
    return [line.split(" ", 1)[1] for line in log.read_text().splitlines()]


def _interrupt(process: subprocess.Popen, signum: int = signal.SIGINT) -> tuple[str, str]:
    process.send_signal(signum)
    return process.communicate(timeout=300)


def test_sigint_checkpoints_the_time_loop_then_resumes_to_the_uninterrupted_answer(tmp_path, finished, spawn):
    """Ctrl-C after the checkpoint of step 5: the loop checkpoints its current step and stops (exit 130, an
    interrupted summary naming SIGINT and --resume, the history up to that step); --resume then gives the
    uninterrupted collapse time and every step once. The two agree to the time steps' Newton tolerance, not
    to round-off (the resumed run builds its Jacobians at other iterates; round-off is tests/test_restart.py's
    case): measured 6.3e-9 apart, 1e-7 asserted, against the time step's own error of 7e-4."""
    out = tmp_path / "int"
    process = spawn(WORKBENCH + _args(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_checkpoint(out, 5, process)
    stdout, stderr = _interrupt(process)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stdout + stderr and "KeyboardInterrupt" not in stdout + stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["converged"] is False and "results" not in summary
    assert "SIGINT" in summary["failure"] and "--resume" in summary["failure"]
    assert [message for message in _messages(out / "run.log") if "interrupted" in message] == [f"error: {summary['failure']}"]
    stopped = json.loads((out / "checkpoint" / "latest.json").read_text())["step"]
    assert 5 <= stopped < 30 and (out / "checkpoint" / f"step{stopped:07d}.rank0.npz").is_file()
    assert _history_steps(out) == list(range(stopped + 1))
    result = command(_args(out, "--quiet", "--resume"))
    assert result.returncode == 0, result.stderr
    resumed = json.loads((out / "summary.json").read_text())["results"]
    expected = finished[1]["results"]
    assert resumed["collapse_time"] == pytest.approx(expected["collapse_time"], rel=1e-7)
    assert resumed["energy_drift"] == pytest.approx(expected["energy_drift"], rel=1e-7)
    assert _history_steps(out) == list(range(31))


@pytest.mark.fast
@pytest.mark.parametrize("signum, status, name", [(signal.SIGINT, 130, "SIGINT (Ctrl-C)"), (signal.SIGTERM, 3, "SIGTERM")])
def test_a_signal_outside_a_checkpointing_loop_ends_with_an_interrupted_summary(tmp_path, signum, status, name, spawn):
    """Ctrl-C or SIGTERM (Ctrl-C to mpirun arrives as SIGTERM) during the load ramp of an inflation (no
    checkpoints): exit 130 or 3, one line in the log saying where, an interrupted summary, the history of the
    steps done on disk, no traceback."""
    out = tmp_path / "ramp"
    sets = ["geometry.mesh_size=1.5e-7", "study.load_steps=400", "output.plots=false", "output.fields=false"]
    process = spawn(WORKBENCH + _args(out, scene=HEADLINE, sets=sets), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                    text=True)
    log = out / "run.log"
    deadline = time.time() + 300
    # two load steps logged: the first one's history row is recorded (a step is logged, then recorded), so the
    # signal cannot fall between a step's log line and its row
    while not (log.is_file() and log.read_text().count("load factor") >= 2):
        assert process.poll() is None and time.time() < deadline, f"no load step logged (exit status {process.poll()})"
        time.sleep(0.02)
    stdout, stderr = _interrupt(process, signum)
    assert process.returncode == status, stderr
    assert "Traceback" not in stdout + stderr and "KeyboardInterrupt" not in stdout + stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["converged"] is False and "results" not in summary
    assert summary["failure"].startswith(f"interrupted by {name} during ") and "no checkpoint" in summary["failure"]
    assert [message for message in _messages(log) if "interrupted" in message] == [f"error: {summary['failure']}"]
    assert 1 <= len(_history_steps(out)) < 400


def _stub(tmp_path, run):
    """Run the headline scene in-process with its study's ``run`` replaced; the status and the summary."""
    from workbench.core.prepare import prepare
    from workbench.core.runner import run_scene

    prepared = prepare(HEADLINE, ["output.plots=false", "output.fields=false"])
    study = dataclasses.replace(prepared.study, run=run)
    status = run_scene(prepared.scene, study, tmp_path / "out", MPI.COMM_WORLD, quiet=True, argv=["pytest"])
    return status, json.loads((tmp_path / "out" / "summary.json").read_text())


@pytest.mark.fast
def test_the_runner_turns_ctrl_c_into_an_interrupted_summary_even_after_gmsh_disabled_it(tmp_path):
    """Importing gmsh sets SIGINT to kill the process outright; during a run Ctrl-C raises KeyboardInterrupt
    again (so meshing ends in a summary too), and the handler is put back afterwards."""
    seen = []

    def interrupted(scene, out):
        seen.append(signal.getsignal(signal.SIGINT))
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, signal.SIG_DFL)  # what `import gmsh` leaves
    try:
        status, summary = _stub(tmp_path, interrupted)
        assert signal.getsignal(signal.SIGINT) == signal.SIG_DFL
    finally:
        signal.signal(signal.SIGINT, previous)
    assert len(seen) == 1 and callable(seen[0]) and seen[0] not in (signal.SIG_DFL, signal.SIG_IGN)
    assert status == 130 == Interrupted("", signal.SIGINT).exit_status
    assert Interrupted("", signal.SIGTERM).exit_status == 3
    assert summary["interrupted"] is True and summary["converged"] is False
    assert "SIGINT (Ctrl-C) during interrupted (tests/test_interrupts.py:" in summary["failure"]


@pytest.mark.fast
def test_ctrl_c_during_the_optional_outputs_keeps_the_answer(tmp_path):
    def plots() -> list[str]:
        raise KeyboardInterrupt

    def answered(scene, out):
        out.defer("plots", plots)
        return {"converged": True, "results": {"answer": 1.0}}

    status, summary = _stub(tmp_path, answered)
    assert status == 130
    assert summary["converged"] is True and summary["results"] == {"answer": 1.0} and "interrupted" not in summary
    assert len(summary["warnings"]) == 1 and "interrupted by SIGINT" in summary["warnings"][0]


@pytest.mark.fast
@pytest.mark.parametrize("status", [3, 130])
def test_a_sweep_stops_at_an_interrupted_case_with_its_status(tmp_path, monkeypatch, status):
    """A case stopped by SIGTERM (3) or Ctrl-C (130): the sweep runs no further case, writes its tables and
    exits with that status, not 1 (a rerun continues)."""
    from workbench.core import runner
    from workbench.core.sweep import load_sweep, run_sweep

    source = tmp_path / "two.toml"
    source.write_text(f'[sweep]\nbase = "{HEADLINE}"\n\n[grid]\n"material.poisson_ratio" = [0.3, 0.4]\n')
    calls = []
    monkeypatch.setattr(runner, "run_scene", lambda *args, **kwargs: calls.append(args[2]) or status)
    assert run_sweep(load_sweep(source), tmp_path / "out", MPI.COMM_WORLD, say=lambda message: None) == status
    assert len(calls) == 1 and (tmp_path / "out" / "sweep.csv").is_file()
