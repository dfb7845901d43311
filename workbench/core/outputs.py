"""A run's output directory: atomic files, per-step history, fields, provenance, log.

Only rank 0 writes files other than the collective field files. Every file
but the field files is written to a temporary name and renamed, so a killed
run never leaves a half-written summary or history.

A result directory is marked as the workbench's own by a MARKER file. A run
writes into a new or empty directory, or into one that holds an earlier
result: that result is first moved to the first free numbered sibling
``<dir>.1``, ``<dir>.2``, ... and never deleted. A non-empty directory
without the marker is the user's and is refused, untouched.
"""

from __future__ import annotations

import csv
import datetime
import io
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import h5py
import numpy as np
from mpi4py import MPI

from workbench.core.child_processes import Call
from workbench.core.failures import InputError
from workbench.fem import compat

SOURCE_ROOT = Path(__file__).resolve().parent.parent

#: The file that marks a directory as a workbench result (it holds the date the directory was claimed).
MARKER = ".workbench-result"


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as handle:
        handle.write(data.encode() if isinstance(data, str) else data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def to_json(data: dict) -> str:
    return json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n"


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


class Log:
    """Progress to stdout and run.log, from rank 0 only."""

    def __init__(self, comm: MPI.Comm, path: Path | None = None, quiet: bool = False):
        self.comm = comm
        self.quiet = quiet
        self._file = open(path, "a", buffering=1) if (path is not None and comm.rank == 0) else None

    def __call__(self, message: str) -> None:
        if self.comm.rank != 0:
            return
        stamp = datetime.datetime.now().strftime("%H:%M:%S")
        if not self.quiet:
            print(message, flush=True)
        if self._file is not None:
            self._file.write(f"{stamp} {message}\n")

    def detail(self, message: str) -> None:
        """To run.log only (a failed writer's traceback): the terminal gets the one-line warning."""
        if self._file is not None:
            self._file.write(f"{message}\n")

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


class History:
    """Per-step rows kept in memory and rewritten atomically as CSV and HDF5.

    A rewrite costs time in proportion to the rows, so ``append`` rewrites only once the run has spent
    REWRITE_SPACING times the last rewrite's cost since it: the rewrites stay under 1/REWRITE_SPACING of the
    run time however long the history grows (rewriting it at every step is quadratic in the steps).
    ``flush`` writes now; the runner flushes every history when the study ends or fails, a checkpoint before
    it is written.
    """

    #: a rewrite waits this many times its own last cost
    REWRITE_SPACING = 20.0

    def __init__(self, directory: Path, comm: MPI.Comm, name: str = "history"):
        self.csv_path = directory / f"{name}.csv"
        self.h5_path = directory / f"{name}.h5"
        self.comm = comm
        self.rows: list[dict] = []
        self._written = 0  # rows on disk
        self._next_rewrite = 0.0  # time.perf_counter() after which append rewrites

    def append(self, row: dict) -> None:
        self.rows.append(row)
        if time.perf_counter() >= self._next_rewrite:
            self.flush()

    def column(self, key: str) -> np.ndarray:
        return np.array([row[key] for row in self.rows])

    def restore(self, last_step: int) -> None:
        """Reload the rows written so far (a resumed run) up to and including ``last_step``, and rewrite the files."""
        with open(self.csv_path, newline="") as handle:
            keys = next(csv.reader(handle))
        with h5py.File(self.h5_path, "r") as h5:
            columns = {key: h5[key][()] for key in keys}
        count = int(np.searchsorted(columns["step"], last_step, side="right"))
        self.rows = [{key: columns[key][i].item() for key in keys} for i in range(count)]
        self.flush()

    def flush(self) -> None:
        """Rewrite the CSV and HDF5 files with every row (rank 0; nothing to do if they are current)."""
        if self.comm.rank != 0 or not self.rows or self._written == len(self.rows):
            return
        start = time.perf_counter()
        keys = list(self.rows[0])
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=keys)
        writer.writeheader()
        writer.writerows({k: f"{row[k]:.12g}" if isinstance(row[k], float) else row[k] for k in keys} for row in self.rows)
        write_atomic(self.csv_path, text.getvalue())
        tmp = self.h5_path.with_name(f".{self.h5_path.name}.tmp{os.getpid()}")
        with h5py.File(tmp, "w") as h5:
            for key in keys:
                h5.create_dataset(key, data=self.column(key))
        os.replace(tmp, self.h5_path)
        self._written = len(self.rows)
        self._next_rewrite = time.perf_counter() + self.REWRITE_SPACING * (time.perf_counter() - start)


@dataclass(frozen=True)
class DeferredOutput:
    """An optional output (fields, plots, tables) written after summary.json holds the answer.

    ``write()`` returns the names of the files it wrote; a ``collective``
    writer is called on every rank (the field files), the others on rank 0 only.
    """

    name: str
    write: Callable[[], list[str]]
    collective: bool = False


class Background(Protocol):
    """Work in a child process: for an optional output ``wait()`` returns its files (or raises); ``cancel()``
    stops it and removes what it left."""

    def wait(self) -> list[str]: ...

    def cancel(self) -> None: ...


class RunOutput:
    """The output directory of one run."""

    def __init__(self, directory: Path, comm: MPI.Comm, quiet: bool = False, resume: bool = False):
        self.directory = Path(directory)
        self.comm = comm
        self.resume = resume  # continue the run in directory from its checkpoint: keep its files
        claim = on_rank_0(comm, lambda: claim_directory(self.directory, resume))
        self.log = Log(comm, self.directory / "run.log", quiet=quiet)
        if claim:
            self.log(claim)
        self._histories: list[History] = []
        self._deferred: list[DeferredOutput] = []
        self._background: list[tuple[str, Background]] = []  # (name, what runs) of start_background, not collected yet
        self._children: list[Call] = []  # of track_child
        self.warnings: list[str] = []  # what a run did otherwise than asked (summary.json's ``warnings``)

    def path(self, name: str) -> Path:
        return self.directory / name

    def write_text(self, name: str, text: str) -> None:
        if self.comm.rank == 0:
            write_atomic(self.path(name), text)

    def write_json(self, name: str, data: dict) -> None:
        self.write_text(name, to_json(data))

    def warn(self, message: str) -> None:
        """Log ``message`` as a warning and keep it for summary.json."""
        self.warnings.append(message)
        self.log(f"warning: {message}")

    def history(self, name: str = "history") -> History:
        history = History(self.directory, self.comm, name)
        self._histories.append(history)
        return history

    def flush_histories(self) -> None:
        """Write every history of this run to disk (the runner calls it when the study ends, however it ends)."""
        for history in self._histories:
            history.flush()

    def defer(self, name: str, write: Callable[[], list[str]], collective: bool = False) -> None:
        """Queue an optional output; the runner writes it once summary.json holds the study's answer."""
        self._deferred.append(DeferredOutput(name, write, collective))

    def start_background(self, name: str, start: Callable[[], Background | None]) -> None:
        """Start an optional output now, on rank 0, in a child process that runs beside the rest of the run
        (work a rank does alone leaves it a core: the other ranks sleep meanwhile, sleeping_barrier);
        write_deferred collects it after the deferred outputs. ``start()`` returns a Background, or None for
        nothing to collect; if it raises, the output is noted as not written, as a failed deferred output is
        (rank 0 keeps the warnings of summary.json)."""
        if self.comm.rank != 0:
            return
        try:
            running = start()
        except Exception as error:  # noqa: BLE001 - an optional output must never cost the answer
            self.log.detail(traceback.format_exc().rstrip())
            self.warn(f"{name} not written ({type(error).__name__}: {error}); the results in summary.json stand")
            return
        if running is not None:
            self._background.append((name, running))

    def track_child(self, child: Call) -> None:
        """A child process the study will collect itself (its 1D reference), to be stopped if the run fails."""
        self._children.append(child)

    def cancel_background(self) -> None:
        """Stop every background output and tracked child still running (the study failed or was stopped: nothing
        will collect them)."""
        for _, running in self._background:
            running.cancel()
        for child in self._children:
            child.cancel()
        self._background.clear()
        self._children.clear()

    def write_deferred(self) -> tuple[list[str], list[str]]:
        """Write the queued outputs in order, then collect the background ones: (the files written, the run's
        warnings, with one for each writer that failed).

        A failing writer is logged (with its traceback) and skipped, never fatal: the answer is already on
        disk. A collective writer's failure on any rank is reported on every rank (rank 0 writes the summary)."""
        files: list[str] = []
        waits = [DeferredOutput(name, running.wait) for name, running in self._background]
        for output in self._deferred + waits:
            if output.collective:
                sleeping_barrier(self.comm)
            failure = None
            if output.collective or self.comm.rank == 0:
                try:
                    files += output.write()
                except Exception as error:  # noqa: BLE001 - an optional output must never cost the answer
                    failure = f"{type(error).__name__}: {error}"
                    self.log.detail(traceback.format_exc().rstrip())
            if output.collective:
                failure = next((f for f in self.comm.allgather(failure) if f is not None), None)
            if failure is not None:
                self.warn(f"{output.name} not written ({failure}); the results in summary.json stand")
        sleeping_barrier(self.comm)
        self._deferred.clear()
        self._background.clear()
        return files, list(self.warnings)


def sleeping_barrier(comm: MPI.Comm, poll_s: float = 0.005) -> None:
    """A barrier whose waiting ranks sleep: Open MPI's blocking calls poll at full speed, so ranks waiting while
    rank 0 writes the plots would keep their cores from the pictures' pvbatch."""
    if comm.size == 1:
        return
    request = comm.Ibarrier()
    while not request.Test():
        time.sleep(poll_s)


def claim_directory(directory: Path, resume: bool = False, keep: bool = False) -> str:
    """Make ``directory`` this run's (rank 0): create it, or move an earlier result in it aside; returns what
    was done with an earlier result ("" if none). Raises InputError, before anything is changed, for a path
    that is a file, the working directory or above it, not writable, or a non-empty directory that is not a
    workbench result. ``resume``: the directory must hold a result, continued in place; ``keep``: a result
    in it is continued in place (a sweep's cases)."""
    directory = Path(directory)
    where = f"--out {directory}"
    if directory.exists() and not directory.is_dir():
        raise InputError(f"{where}: is a file, not a directory; name a new or empty directory")
    if Path.cwd().resolve().is_relative_to(directory.resolve()):
        raise InputError(f"{where}: is the working directory or above it; name a new or empty directory for the results")
    entries = sorted(p.name for p in directory.iterdir()) if directory.is_dir() else []
    ours = MARKER in entries
    if resume:
        if not ours:
            raise InputError(f"{where}: --resume: holds no workbench result ({MARKER} missing)")
        return ""
    if entries and not ours:
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise InputError(f"{where}: is not empty ({shown}) and is not a workbench result ({MARKER} missing); it is "
                         f"left untouched: name a new or empty directory")
    existing = next(p for p in (directory.resolve(), *directory.resolve().parents) if p.exists())
    if existing.is_dir() and not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{where}: {existing} is not writable; name a directory you can write to")
    kept = ""
    try:
        if entries and not keep:
            number = 1
            while directory.with_name(f"{directory.name}.{number}").exists():
                number += 1
            sibling = directory.with_name(f"{directory.name}.{number}")
            directory.rename(sibling)
            kept = f"the earlier result in {directory} is kept as {sibling}"
        directory.mkdir(parents=True, exist_ok=True)
        stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        write_atomic(directory / MARKER, to_json({"workbench": "result directory", "created": stamp}))
    except OSError as error:
        raise InputError(f"{where}: cannot write there ({error.strerror or error}); name a directory you can write to") from None
    return kept


def on_rank_0(comm: MPI.Comm, action: Callable[[], str]) -> str:
    """Run ``action`` on rank 0 and give its result, or raise its InputError, on every rank (no rank waits)."""
    result: tuple[str, str | None] = ("", None)
    if comm.rank == 0:
        try:
            result = (action(), None)
        except InputError as error:
            result = ("", str(error))
    result = comm.bcast(result, root=0)
    if result[1] is not None:
        raise InputError(result[1])
    return result[0]


def provenance(comm: MPI.Comm, argv: list[str] | None = None) -> dict:
    """Versions, git commit, ranks, date and command line of this run."""
    import gmsh
    import petsc4py
    import slepc4py
    from petsc4py import PETSc

    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join(argv if argv is not None else sys.argv),
        "ranks": comm.size,
        "host": platform.node(),
        "python": platform.python_version(),
        "dolfinx": compat.DOLFINX_VERSION,
        "petsc": ".".join(map(str, PETSc.Sys.getVersion())),
        "petsc4py": petsc4py.__version__,
        "slepc4py": slepc4py.__version__,
        "gmsh": gmsh.__version__,
        "git_commit": _git_commit(),
    }


def _git_commit() -> str:
    try:
        commit = subprocess.run(
            ["git", "-C", str(SOURCE_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(SOURCE_ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (commit + ("-dirty" if dirty else "")) if commit else "unknown"
