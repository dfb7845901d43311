"""Shared helpers: run a scene in-process or as a command, and read its summary."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mpi4py import MPI

REPO = Path(__file__).resolve().parents[1]
WORKBENCH = [sys.executable, "-m", "workbench"]
HEADLINE = REPO / "runs" / "inflation.toml"
#: The environment for mpirun as root (and more ranks than cores) in tests.
MPI_ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
#: For runs that mpirun itself is asked to stop. On SIGTERM Open MPI 4.1's mpirun waits
#: odls_base_sigkill_timeout seconds (default 1), sends the ranks SIGTERM, waits as long again, then SIGKILLs
#: them: at 1 s a loaded machine can kill a rank mid-checkpoint. Not in MPI_ENV, because a rank that aborts
#: then keeps mpirun waiting twice the timeout.
SIGNALLED_MPI_ENV = dict(MPI_ENV, OMPI_MCA_odls_base_sigkill_timeout="10")

logging.disable(logging.INFO)  # the JIT compiler logs every build at INFO


def run_in_process(tmp_path: Path, overrides: list[str], scene_file: Path = HEADLINE) -> dict:
    """Run a scene through the same path as `workbench run`; return its summary."""
    from workbench.core.prepare import prepare
    from workbench.core.runner import run_scene

    prepared = prepare(scene_file, ["output.plots=false", "output.fields=false", *overrides])
    out = tmp_path / "out"
    run_scene(prepared.scene, prepared.study, out, MPI.COMM_WORLD, quiet=True, argv=["pytest"])
    return json.loads((out / "summary.json").read_text())


def command(args: list[str], ranks: int = 1, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run `python -m workbench ARGS`, under mpirun when ranks > 1."""
    prefix = ["mpirun", "-n", str(ranks)] if ranks > 1 else []
    return run_process(prefix + WORKBENCH + args, timeout=timeout)


def run_process(argv: list[str], timeout: float = 600, **options) -> subprocess.CompletedProcess:
    """subprocess.run in a session of its own (from REPO, MPI_ENV unless given), whose whole process group is
    killed on a timeout: mpirun's ranks and a ladder's level runs must not outlive a failed test."""
    options = {"cwd": REPO, "env": MPI_ENV, **options}
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                               **options)
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise
    return subprocess.CompletedProcess(argv, process.returncode, stdout, stderr)


def kill_session(process: subprocess.Popen) -> None:
    """SIGKILL every process of ``process``'s session (mpirun's ranks sit in process groups of their own in it) and
    wait until none is left."""
    def members() -> list[int]:
        listing = subprocess.run(["ps", "-s", str(process.pid), "-o", "pid="], capture_output=True, text=True)
        return [int(pid) for pid in listing.stdout.split()]

    for pid in members():
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    process.wait()
    while members():
        time.sleep(0.1)


def _default_sigint() -> None:
    """In a spawned child: SIGINT as a terminal delivers it. A test suite started in the background by a shell
    without job control (nohup ... &, cron) inherits SIGINT ignored, and the child would ignore Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def spawn():
    """subprocess.Popen in a session of its own (from REPO, MPI_ENV unless given), SIGINT at its default; whatever
    of it still runs when the test ends, passed or failed, is killed, so a failed wait cannot leave a run or mpirun's
    ranks behind."""
    sessions = []

    def start(argv: list[str], **options) -> subprocess.Popen:
        options = {"cwd": REPO, "env": MPI_ENV, **options, "start_new_session": True, "preexec_fn": _default_sigint}
        sessions.append(subprocess.Popen(argv, **options))
        return sessions[-1]

    yield start
    for process in sessions:
        kill_session(process)


@pytest.fixture(autouse=True)
def _fresh_petsc_options():
    """Remove the options a test's solvers left in PETSc's global database, so none reaches a later test."""
    yield
    from petsc4py import PETSc

    options = PETSc.Options()
    for name in options.getAll():
        if name.startswith("workbench_"):
            options.delValue(name)


@pytest.fixture
def headline():
    return HEADLINE


def summaries_serial_and_two_ranks(tmp_path: Path, scene_file: Path, sets: list[str]) -> dict[int, dict]:
    """Run a scene serially and under mpirun -n 2 (quiet, no plots); the two summaries by rank count."""
    summaries = {}
    for ranks in (1, 2):
        out = tmp_path / f"n{ranks}"
        args = ["run", str(scene_file), "--out", str(out), "--set", "output.plots=false"]
        for item in sets:
            args += ["--set", item]
        result = command(args, ranks=ranks)
        assert result.returncode == 0, result.stderr
        assert result.stdout.count("done in") == 1  # progress from rank 0 only
        summaries[ranks] = json.loads((out / "summary.json").read_text())
    return summaries


def wait_for_checkpoint(out: Path, step: int, process: subprocess.Popen) -> dict:
    """Poll a running case until its checkpoint/latest.json names a step >= ``step``; its metadata."""
    path = out / "checkpoint" / "latest.json"
    deadline = time.time() + 300
    while time.time() < deadline and process.poll() is None:
        if path.is_file():
            meta = json.loads(path.read_text())
            if meta["step"] >= step:
                return meta
        time.sleep(0.02)
    raise AssertionError(f"no checkpoint at step {step} (exit status {process.poll()})")


def assert_finite_outputs(directory: Path) -> int:
    """Every number a run wrote under ``directory`` (JSON, CSV, HDF5) is finite; the count of files scanned.

    Hard cases use this: a run may fail, but it must never write NaN or Inf."""
    import csv
    import math

    import h5py
    import numpy as np

    def reject(token: str):
        raise AssertionError(f"{path}: non-finite number {token}")

    scanned = 0
    for path in sorted(Path(directory).rglob("*")):
        if path.suffix == ".json":
            json.loads(path.read_text(), parse_constant=reject)
        elif path.suffix == ".csv":
            for row in csv.reader(path.read_text().splitlines()):
                for cell in row:
                    try:
                        value = float(cell)
                    except ValueError:
                        continue
                    assert math.isfinite(value), f"{path}: non-finite value {cell!r}"
        elif path.suffix == ".h5":
            with h5py.File(path, "r") as h5:
                def check(name, item, path=path):
                    if isinstance(item, h5py.Dataset) and np.issubdtype(item.dtype, np.floating):
                        assert np.isfinite(item[()]).all(), f"{path}:{name}: NaN or Inf"
                h5.visititems(check)
        else:
            continue
        scanned += 1
    return scanned


def assert_png(path: Path) -> None:
    """A real PNG image of a plot's size, not an empty or truncated file."""
    import matplotlib.image

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width, _ = matplotlib.image.imread(path).shape
    assert height > 200 and width > 300


#: The entries the ``verified`` fixture recorded this session (only while WORKBENCH_VERIFICATION_OUT is set).
_VERIFIED: list[dict] = []


@pytest.fixture
def verified(request):
    """Hold a computed value to its independent reference, and record it for the verification report.

    ``verified(study, case, quantity, computed, reference, reference_text, tolerance, relative=True)`` asserts
    the error (|c - r| / |r|, or |c - r| with relative=False) is at most ``tolerance`` and returns it; when
    WORKBENCH_VERIFICATION_OUT names a file, the entry and the test's node id are written there at the end of
    the session (``workbench.core.verification_report``, which renders docs/verification.md from them)."""
    from workbench.core.verification_report import OUT_VARIABLE, verification_entry

    def check(study: str, case: str, quantity: str, computed: float, reference: float, reference_text: str,
              tolerance: float, relative: bool = True) -> float:
        entry = verification_entry(study, case, quantity, computed, reference, reference_text, tolerance, relative)
        assert entry["error"] <= tolerance, (f"{case}: {quantity} {computed!r} against {reference!r} "
                                             f"({reference_text}): {entry['error_kind']} error {entry['error']:.3e} "
                                             f"above {tolerance:.1e}")
        if os.environ.get(OUT_VARIABLE):
            _VERIFIED.append({**entry, "test": request.node.nodeid})
        return entry["error"]

    return check


def pytest_sessionfinish(session, exitstatus):
    """Write the ``verified`` entries to the file WORKBENCH_VERIFICATION_OUT names (atomically); there are entries
    only while it is set, and no file when no test recorded."""
    if _VERIFIED:
        from workbench.core.verification_report import OUT_VARIABLE, write_entries

        write_entries(Path(os.environ[OUT_VARIABLE]), _VERIFIED)
