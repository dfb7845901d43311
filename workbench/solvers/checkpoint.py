"""Restart checkpoints of a dynamic run, in ``<out>/checkpoint/``.

A checkpoint is one ``step<N>.rank<r>.npz`` per rank (the rank's owned
values of u, u_t and u_tt, nondimensional, with the coordinates of its dofs
to recognise the same partition) and ``latest.json`` (step, time, time step,
ranks), written by rank 0 only after every rank's file is complete. Each file
is written to a temporary name and renamed, and the previous checkpoint's
files are deleted only after ``latest.json`` names the new one, so a kill at
any moment leaves one complete checkpoint.

A restart may use another number of ranks (or get another partition of the
same mesh, which DOLFINx does not guarantee to repeat): values are matched to
the dofs by their coordinates.
"""

from __future__ import annotations

import json
import os
import signal
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np
from mpi4py import MPI
from scipy.spatial import cKDTree

from workbench.core.failures import Interrupted, StudyFailure
from workbench.core.outputs import to_json, write_atomic
from workbench.solvers.dynamics import DynamicsState, Elastodynamics

DIRECTORY = "checkpoint"
LATEST = "latest.json"


class CheckpointError(StudyFailure):
    """A checkpoint cannot be read back into this run (other partition, missing file)."""


def latest(directory: Path) -> dict | None:
    """The description of the newest complete checkpoint under run directory ``directory``, or None."""
    path = Path(directory) / DIRECTORY / LATEST
    return json.loads(path.read_text()) if path.is_file() else None


def check_resumable(directory: Path, scene_toml: str) -> dict:
    """Refuse (ValueError, one line) a --resume that cannot continue: no checkpoint, or another scene."""
    directory = Path(directory)
    meta = latest(directory)
    if meta is None:
        raise ValueError(f"{directory}: --resume: no checkpoint in {directory / DIRECTORY} (the run wrote none; "
                         f"checkpoints need output.checkpoint_every > 0)")
    saved = directory / "resolved_scene.toml"
    if saved.is_file() and saved.read_text() != scene_toml:
        old, new = _dotted(tomllib.loads(saved.read_text())), _dotted(tomllib.loads(scene_toml))
        changed = sorted(key for key in old.keys() | new.keys() if old.get(key) != new.get(key))
        raise ValueError(f"{directory}: --resume: the scene differs from the checkpointed run's in "
                         f"{', '.join(changed)}; resume with the same scene and --set values")
    return meta


def _dotted(tables: dict) -> dict:
    return {f"{section}.{key}": value for section, table in tables.items() for key, value in table.items()}


class Checkpoints:
    """Writes and reads the checkpoints of one run; ``coordinates`` are this rank's owned dof coordinates."""

    def __init__(self, run_directory: Path, comm: MPI.Comm, coordinates: np.ndarray):
        self.directory = Path(run_directory) / DIRECTORY
        self.comm = comm
        self.coordinates = coordinates
        if comm.rank == 0:
            self.directory.mkdir(exist_ok=True)
        comm.barrier()

    def _file(self, step: int, rank: int) -> Path:
        return self.directory / f"step{step:07d}.rank{rank}.npz"

    def write(self, state: DynamicsState) -> None:
        """Write ``state`` (collective); the previous checkpoint stays until this one is complete."""
        path = self._file(state.step, self.comm.rank)
        tmp = path.with_name(f".{path.name}.tmp")
        with open(tmp, "wb") as handle:
            np.savez(handle, u=state.u, v=state.v, a=state.a, coordinates=self.coordinates)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        self.comm.barrier()
        if self.comm.rank == 0:
            write_atomic(self.directory / LATEST, to_json({
                "step": state.step, "time": state.time, "time_step": state.time_step, "ranks": self.comm.size}))
            for old in self.directory.glob("step*.rank*.npz"):
                if not old.name.startswith(f"step{state.step:07d}."):
                    old.unlink()
        self.comm.barrier()

    def read(self) -> DynamicsState:
        """The newest checkpoint as this rank's state (collective), on any number of ranks and any partition.

        Every rank's file is read and this rank's dofs are matched to the saved ones by their coordinates.
        """
        meta = latest(self.directory.parent)
        paths = [self._file(meta["step"], rank) for rank in range(meta["ranks"])]
        missing = [str(path) for path in paths if not path.is_file()]
        if missing:
            raise CheckpointError(f"cannot resume from {self.directory}: {', '.join(missing)} missing")
        saved = [np.load(path) for path in paths]
        coordinates = np.concatenate([data["coordinates"] for data in saved])
        distance, index = cKDTree(coordinates).query(self.coordinates)
        scale = float(np.abs(coordinates).max())
        worst = self.comm.allreduce(float(distance.max(initial=0.0)), op=MPI.MAX)
        if worst > 1e-9 * scale:
            raise CheckpointError(f"cannot resume from {self.directory}: its mesh is not this run's (a dof is "
                                  f"{worst:.3g} from the nearest saved one); resume with the same scene")

        def values(name: str) -> np.ndarray:
            return np.concatenate([data[name].reshape(len(data["coordinates"]), -1) for data in saved])[index].ravel()

        return DynamicsState(step=meta["step"], time=meta["time"], time_step=meta["time_step"],
                             u=values("u"), v=values("v"), a=values("a"))


class Checkpointing:
    """Checkpoints of one dynamic run: every ``every`` steps, and on SIGTERM (then the run stops, resumable).

    Use as a context manager around the time loop (it installs the SIGTERM handler) and call
    ``after_step`` once a step is recorded. ``every = 0`` does nothing and leaves SIGTERM alone.
    """

    def __init__(self, out, V, every: int):
        self.out = out
        self.every = every
        self.enabled = every > 0
        self._stop = False
        self._previous_handler = None
        if self.enabled or out.resume:
            owned = V.dofmap.index_map.size_local
            self.files = Checkpoints(out.directory, out.comm, V.tabulate_dof_coordinates()[:owned])

    def initial_state(self, build: Callable[[], None], log) -> DynamicsState | None:
        """The checkpoint to continue from (a resumed run), or None once ``build()`` made the initial state."""
        if not self.out.resume:
            build()
            return None
        state = self.files.read()
        log(f"resuming from the checkpoint at step {state.step}, t = {state.time:.6g} (the history is cut there)")
        return state

    def open_outputs(self, state: DynamicsState | None, history, writer) -> list[str]:
        """Start the field files (``writer`` may be None), or cut the history and fields back to ``state`` and
        continue them; returns the field file names."""
        if state is None:
            return writer.start() if writer else []
        history.restore(state.step)
        return writer.resume(state.time, state.step) if writer else []

    def integrate(self, dynamics: Elastodynamics, on_step, hint: str, resume: DynamicsState | None, snapshots) -> int:
        """Run the time loop under these checkpoints; the field series (``snapshots``, a
        workbench.post.recorders.Snapshots) gets the last state and is closed however the loop ends. Returns the
        step count."""
        try:
            with self:
                steps = dynamics.run(on_step, hint, resume=resume, track=self.enabled)
        except BaseException:
            snapshots.close()
            raise
        snapshots.finish(steps)
        return steps

    def _request_stop(self, signum, frame) -> None:
        self._stop = True

    def __enter__(self) -> "Checkpointing":
        if self.enabled:
            self._previous_handler = signal.signal(signal.SIGTERM, self._request_stop)
        return self

    def __exit__(self, *exc) -> None:
        if self.enabled:
            signal.signal(signal.SIGTERM, self._previous_handler)

    def after_step(self, dynamics: Elastodynamics) -> None:
        """Write a checkpoint when one is due or SIGTERM arrived (on any rank); after SIGTERM, stop."""
        if not self.enabled:
            return
        stop = self.out.comm.allreduce(self._stop, op=MPI.LOR)
        state = dynamics.state()
        if stop or state.step % self.every == 0:
            self.out.flush_histories()  # a resumed run cuts the history on disk back to this step
            self.files.write(state)
        if stop:
            raise Interrupted(f"interrupted by SIGTERM at t = {state.time:.6g} (step {state.step}); a checkpoint of "
                              f"that step is in {self.files.directory}: continue with `workbench run SCENE --out "
                              f"{self.out.directory} --resume` (on any number of ranks)")
