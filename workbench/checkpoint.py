"""Restart checkpoints of a dynamic run, in ``<out>/checkpoint/``.

A checkpoint is one ``step<N>.rank<r>.npz`` per rank (the rank's owned
values of u, u_t and u_tt, nondimensional, with the coordinates of its dofs
to recognise the same partition) and ``latest.json`` (step, time, time step,
ranks), written by rank 0 only after every rank's file is complete. Each file
is written to a temporary name and renamed, and the previous checkpoint's
files are deleted only after ``latest.json`` names the new one, so a kill at
any moment leaves one complete checkpoint.

A restart needs the same number of ranks (the same partition of the same
mesh): anything else is refused with the rank count to use.
"""

from __future__ import annotations

import json
import os
import signal
import tomllib
from pathlib import Path

import numpy as np
from mpi4py import MPI

from workbench.dynamics import DynamicsState, Elastodynamics
from workbench.failures import Interrupted, StudyFailure
from workbench.outputs import to_json, write_atomic

DIRECTORY = "checkpoint"
LATEST = "latest.json"


class CheckpointError(StudyFailure):
    """A checkpoint cannot be read back into this run (other partition, missing file)."""


def latest(directory: Path) -> dict | None:
    """The description of the newest complete checkpoint under run directory ``directory``, or None."""
    path = Path(directory) / DIRECTORY / LATEST
    return json.loads(path.read_text()) if path.is_file() else None


def check_resumable(directory: Path, scene_toml: str, ranks: int) -> dict:
    """Refuse (ValueError, one line) a --resume that cannot continue: no checkpoint, other scene, other rank count."""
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
    if meta["ranks"] != ranks:
        raise ValueError(f"{directory}: --resume: the checkpoint was written by {meta['ranks']} rank(s); resume it "
                         f"with mpirun -n {meta['ranks']} (another rank count partitions the mesh differently)")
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
        """The newest checkpoint as this rank's state (collective); refuses another partition."""
        meta = latest(self.directory.parent)
        path = self._file(meta["step"], self.comm.rank)
        problem = "" if path.is_file() else f"{path} is missing"
        if not problem:
            data = np.load(path)
            if data["coordinates"].shape != self.coordinates.shape or not np.allclose(data["coordinates"], self.coordinates):
                problem = "the mesh partition differs from the checkpoint's (same scene, same rank count needed)"
        problems = self.comm.allgather(problem)
        if any(problems):
            raise CheckpointError(f"cannot resume from {self.directory}: {next(p for p in problems if p)}")
        return DynamicsState(step=meta["step"], time=meta["time"], time_step=meta["time_step"],
                             u=data["u"].copy(), v=data["v"].copy(), a=data["a"].copy())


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

    def read(self) -> DynamicsState:
        return self.files.read()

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
            self.files.write(state)
        if stop:
            raise Interrupted(f"interrupted by SIGTERM at t = {state.time:.6g} (step {state.step}); a checkpoint of "
                              f"that step is in {self.files.directory}: continue with `workbench run SCENE --out "
                              f"{self.out.directory} --resume` on {self.out.comm.size} rank(s)")
