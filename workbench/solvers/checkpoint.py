"""Restart checkpoints of a dynamic run, in ``<out>/checkpoint/``.

A checkpoint is one ``step<N>.rank<r>.npz`` per rank (the rank's owned
values of u, u_t and u_tt, nondimensional, with the coordinates of its dofs
to recognise the same partition) and ``latest.json`` (step, time, time step,
ranks, and what the checkpoint belongs to: the sha256 of the resolved scene
and a fingerprint of the mesh), written by rank 0 only after every rank's
file is complete. Each file is written to a temporary name and renamed, and
the previous checkpoint's files are deleted only after ``latest.json`` names
the new one, so a kill at any moment leaves one complete checkpoint.

A resume is refused in one line, never with a traceback: before any work
(``check_resumable``) when the scene's hash is not the one in latest.json or
a file of the checkpoint is missing or damaged, and when the checkpoint is
read (``Checkpoints.read``) when the mesh's fingerprint differs or an array
is damaged. The decision never rests on ``resolved_scene.toml``, which a user
may edit or delete; that file only names the keys that differ.

A restart may use another number of ranks (or get another partition of the
same mesh, which DOLFINx does not guarantee to repeat): the mesh fingerprint
does not depend on the partition, and values are matched to the dofs by
their coordinates.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import signal
import tomllib
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from mpi4py import MPI
from scipy.spatial import cKDTree

from workbench.core.failures import SIGNAL_NAMES, Interrupted, StudyFailure
from workbench.core.outputs import to_json, write_atomic
from workbench.solvers.dynamics import DynamicsState, Elastodynamics

if TYPE_CHECKING:
    from workbench.core.scene import Scene

DIRECTORY = "checkpoint"
LATEST = "latest.json"
#: latest.json's keys and the JSON types of their values.
LATEST_KEYS = {"step": int, "time": (int, float), "time_step": (int, float), "ranks": int, "scene_sha256": str, "mesh": dict}
#: The arrays of a rank's file: displacement, velocity, acceleration (owned dofs) and the dofs' coordinates.
ARRAYS = ("u", "v", "a", "coordinates")
#: The signals that make a checkpointing time loop checkpoint its step and stop.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
#: Node coordinates are rounded to this fraction of the largest for the mesh fingerprint (exact in int64).
COORDINATE_QUANTUM = 2.0**-40


class CheckpointError(StudyFailure):
    """A checkpoint cannot be read back into this run (another mesh, a missing or damaged file)."""


def scene_sha256(scene_toml: str) -> str:
    """The identity of a resolved scene (the text of ``Scene.to_toml()``): sha256 of its values.

    The values, not the text, are hashed: the comment header names the scene file as it was given, and the
    same scene resumed from another working directory must match."""
    canonical = json.dumps(tomllib.loads(scene_toml), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()


def mesh_fingerprint(V) -> dict:
    """What identifies the mesh of space ``V`` on any partition and number of ranks (collective): the global
    counts of cells, geometry nodes and dofs, and the sha256 of integer moments of the node coordinates.

    The geometry nodes keep the mesh generator's coordinates, bit for bit, on whichever rank owns them, so
    each rounds to the same integer (in units of COORDINATE_QUANTUM times the largest coordinate); the
    moments (sums of the monomials of degree 1 to 3 in x, y, z, modulo 2^64) are sums of integers and do not
    depend on their order. (Dof coordinates are not used: a dof shared by cells gets them from one of its
    cells, which may differ in the last bit with the partition.)"""
    mesh = V.mesh
    comm = mesh.comm
    x = mesh.geometry.x[:mesh.geometry.index_map().size_local]
    scale = comm.allreduce(float(np.abs(x).max(initial=0.0)), op=MPI.MAX) or 1.0
    q = np.rint(x / (scale * COORDINATE_QUANTUM)).astype(np.int64).view(np.uint64)
    monomials = [combo for degree in (1, 2, 3) for combo in itertools.combinations_with_replacement(range(3), degree)]
    local = np.array([np.prod(q[:, list(combo)], axis=1, dtype=np.uint64).sum(dtype=np.uint64) for combo in monomials],
                     dtype=np.uint64)
    moments = np.sum(comm.allgather(local), axis=0, dtype=np.uint64)  # wraps modulo 2^64, on every rank alike
    return {"cells": mesh.topology.index_map(mesh.topology.dim).size_global,
            "nodes": mesh.geometry.index_map().size_global,
            "dofs": V.dofmap.index_map.size_global * V.dofmap.index_map_bs,
            "coordinates_sha256": hashlib.sha256(moments.astype("<u8").tobytes()).hexdigest()}


def _damaged(path: Path, problem: str) -> str:
    return f"{path}: --resume: {problem}; the checkpoint cannot be continued (run without --resume to start again)"


def latest(directory: Path) -> dict | None:
    """The description of the newest complete checkpoint under run directory ``directory``, or None if there
    is none; ValueError (one line naming the file and what is wrong) if latest.json is unreadable or incomplete."""
    path = Path(directory) / DIRECTORY / LATEST
    if not path.exists():
        return None
    try:
        meta = json.loads(path.read_text())
    except OSError as error:
        raise ValueError(_damaged(path, f"cannot be read ({error.strerror or error})")) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(_damaged(path, f"is not valid JSON ({error})")) from None
    if not isinstance(meta, dict):
        raise ValueError(_damaged(path, f"holds a JSON {type(meta).__name__}, not an object"))
    missing = [key for key in LATEST_KEYS if key not in meta]
    if missing:
        raise ValueError(_damaged(path, f"has no {', '.join(missing)} (written by an older workbench?)"))
    wrong = [key for key, kind in LATEST_KEYS.items() if isinstance(meta[key], bool) or not isinstance(meta[key], kind)]
    if wrong or meta["step"] < 0 or meta["ranks"] < 1:
        raise ValueError(_damaged(path, f"has invalid {', '.join(wrong or ['step', 'ranks'])}"))
    return meta


def rank_file(directory: Path, step: int, rank: int) -> Path:
    """Rank ``rank``'s file of the checkpoint of ``step`` under run directory ``directory``."""
    return Path(directory) / DIRECTORY / f"step{step:07d}.rank{rank}.npz"


def _rank_file_problem(path: Path) -> str | None:
    """What is wrong with one rank's file, from its zip directory alone (cheap: no array is read), or None."""
    if not path.is_file():
        return "is missing"
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (OSError, zipfile.BadZipFile) as error:
        return f"is not a valid npz file ({error})"
    absent = [name for name in ARRAYS if f"{name}.npy" not in names]
    return f"has no array {', '.join(absent)}" if absent else None


def check_resumable(directory: Path, scene_toml: str) -> dict:
    """Refuse (ValueError, one line) a --resume that cannot continue: no checkpoint, a damaged one, or one of
    another scene (by the hash in latest.json); the checkpoint's latest.json otherwise. Reads no array."""
    directory = Path(directory)
    meta = latest(directory)
    if meta is None:
        raise ValueError(f"{directory}: --resume: no checkpoint in {directory / DIRECTORY} (the run wrote none; "
                         f"checkpoints need output.checkpoint_every > 0)")
    if meta["scene_sha256"] != scene_sha256(scene_toml):
        raise ValueError(f"{directory}: --resume: the scene differs from the checkpointed run's{_changed(directory, meta, scene_toml)}; "
                         f"resume with the same scene and --set values")
    for rank in range(meta["ranks"]):
        path = rank_file(directory, meta["step"], rank)
        problem = _rank_file_problem(path)
        if problem is not None:
            raise ValueError(_damaged(path, problem))
    return meta


def _changed(directory: Path, meta: dict, scene_toml: str) -> str:
    """" in KEY, KEY" from resolved_scene.toml while it still holds the checkpointed scene, else why not."""
    saved = directory / "resolved_scene.toml"
    try:
        text = saved.read_text()
        if scene_sha256(text) != meta["scene_sha256"]:
            return f" (by its hash in {LATEST}; {saved.name} was changed since, so the keys are not known)"
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return f" (by its hash in {LATEST}; {saved.name} is missing or unreadable, so the keys are not known)"
    old, new = _dotted(tomllib.loads(text)), _dotted(tomllib.loads(scene_toml))
    return " in " + ", ".join(sorted(key for key in old.keys() | new.keys() if old.get(key) != new.get(key)))


def _dotted(tables: dict) -> dict:
    return {f"{section}.{key}": value for section, table in tables.items() for key, value in table.items()}


class Checkpoints:
    """Writes and reads the checkpoints of one run of the scene of hash ``scene_hash`` on space ``V`` (collective)."""

    def __init__(self, run_directory: Path, comm: MPI.Comm, V, scene_hash: str):
        self.run_directory = Path(run_directory)
        self.directory = self.run_directory / DIRECTORY
        self.comm = comm
        self.coordinates = V.tabulate_dof_coordinates()[:V.dofmap.index_map.size_local]  # this rank's owned dofs'
        self.block_size = V.dofmap.index_map_bs
        self.identity = {"scene_sha256": scene_hash, "mesh": mesh_fingerprint(V)}
        if comm.rank == 0:
            self.directory.mkdir(exist_ok=True)
        comm.barrier()

    def write(self, state: DynamicsState) -> None:
        """Write ``state`` (collective); the previous checkpoint stays until this one is complete."""
        path = rank_file(self.run_directory, state.step, self.comm.rank)
        tmp = path.with_name(f".{path.name}.tmp")
        with open(tmp, "wb") as handle:
            np.savez(handle, u=state.u, v=state.v, a=state.a, coordinates=self.coordinates)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        self.comm.barrier()
        if self.comm.rank == 0:
            write_atomic(self.directory / LATEST, to_json({
                "step": state.step, "time": state.time, "time_step": state.time_step, "ranks": self.comm.size,
                **self.identity}))
            for old in self.directory.glob("step*.rank*.npz"):
                if not old.name.startswith(f"step{state.step:07d}."):
                    old.unlink()
        self.comm.barrier()

    def read(self) -> DynamicsState:
        """The newest checkpoint as this rank's state (collective), on any number of ranks and any partition.

        Refused (CheckpointError, one line) for another scene or mesh, or a missing or damaged file. Every
        rank's file is read and this rank's dofs are matched to the saved ones by their coordinates.
        """
        try:
            meta = latest(self.run_directory)
        except ValueError as error:
            raise CheckpointError(str(error)) from None
        if meta is None:
            raise CheckpointError(f"{self.directory}: --resume: no checkpoint ({LATEST} is missing)")
        if meta["scene_sha256"] != self.identity["scene_sha256"]:
            raise CheckpointError(f"{self.directory}: --resume: the scene differs from the checkpointed run's (by its hash in "
                                  f"{LATEST}); resume with the same scene and --set values")
        mesh, saved_mesh = self.identity["mesh"], meta["mesh"]
        if saved_mesh != mesh:
            differs = [f"{key} {saved_mesh.get(key)} in the checkpoint, {value} here" for key, value in mesh.items()
                       if key != "coordinates_sha256" and saved_mesh.get(key) != value] or ["the node coordinates differ"]
            raise CheckpointError(f"{self.directory}: --resume: the same scene gave another mesh than the checkpointed run's "
                                  f"({'; '.join(differs)}: another Gmsh or DOLFINx?); the checkpoint cannot be continued on it")
        saved = [self._load(rank_file(self.run_directory, meta["step"], rank)) for rank in range(meta["ranks"])]
        coordinates = np.concatenate([data["coordinates"] for data in saved])
        distance, index = cKDTree(coordinates).query(self.coordinates)
        scale = float(np.abs(coordinates).max())
        worst = self.comm.allreduce(float(distance.max(initial=0.0)), op=MPI.MAX)
        if worst > 1e-9 * scale:
            raise CheckpointError(f"{self.directory}: --resume: its mesh is not this run's (a dof is "
                                  f"{worst:.3g} from the nearest saved one); resume with the same scene")

        def values(name: str) -> np.ndarray:
            return np.concatenate([data[name].reshape(len(data["coordinates"]), -1) for data in saved])[index].ravel()

        return DynamicsState(step=meta["step"], time=meta["time"], time_step=meta["time_step"],
                             u=values("u"), v=values("v"), a=values("a"))

    def _load(self, path: Path) -> dict[str, np.ndarray]:
        """One rank's file of the checkpoint: its arrays, or CheckpointError naming the file and what is wrong."""
        problem = _rank_file_problem(path)
        if problem is None:
            try:
                with np.load(path) as data:
                    arrays = {name: data[name] for name in ARRAYS}
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
                problem = f"is not a valid npz file ({error})"
        if problem is None:
            rows = arrays["coordinates"].shape[0] if arrays["coordinates"].ndim == 2 else -1
            if rows < 0 or arrays["coordinates"].shape[1] != self.coordinates.shape[1]:
                problem = f"has coordinates of shape {arrays['coordinates'].shape}, not (dofs, {self.coordinates.shape[1]})"
            else:
                wrong = [f"{name} {arrays[name].shape}" for name in ARRAYS[:3] if arrays[name].shape != (rows * self.block_size,)]
                if wrong:
                    problem = f"has arrays of the wrong shape ({', '.join(wrong)}; {rows} dofs of {self.block_size} values each)"
        if problem is not None:
            raise CheckpointError(_damaged(path, problem))
        return arrays


class Checkpointing:
    """Checkpoints of one dynamic run of ``scene`` on space ``V``: every ``output.checkpoint_every`` steps, and on
    SIGTERM or SIGINT (Ctrl-C), after which the run stops, resumable.

    Use as a context manager around the time loop (it installs the handler of both signals) and call
    ``after_step`` once a step is recorded. ``checkpoint_every = 0`` does nothing and leaves the signals alone.
    """

    def __init__(self, out, V, scene: Scene):
        self.out = out
        self.every = scene.output.checkpoint_every
        self.enabled = self.every > 0
        self._stop = 0  # the number of the signal that asked to stop, 0 if none
        self._previous_handlers: dict[signal.Signals, object] = {}
        if self.enabled or out.resume:
            self.files = Checkpoints(out.directory, out.comm, V, scene_sha256(scene.to_toml()))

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

    def integrate(self, dynamics: Elastodynamics, on_step, hint: str, resume: DynamicsState | None, snapshots,
                  velocity: np.ndarray | None = None) -> int:
        """Run the time loop under these checkpoints, from ``resume`` or from dynamics.u at the owned ``velocity``
        values (default at rest); the field series (``snapshots``, a workbench.post.recorders.Snapshots) gets the
        last state and is closed however the loop ends. Returns the step count. Its time is the phase "steps" of
        the run's timings."""
        try:
            with self, dynamics.timings.phase("steps"):
                steps = dynamics.run(on_step, hint, resume=resume, track=self.enabled, velocity=velocity)
        except BaseException:
            snapshots.close()
            raise
        snapshots.finish(steps)
        return steps

    def _request_stop(self, signum, frame) -> None:
        self._stop = signum

    def __enter__(self) -> "Checkpointing":
        if self.enabled:
            self._previous_handlers = {signum: signal.signal(signum, self._request_stop) for signum in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous_handlers.items():
            signal.signal(signum, handler)
        self._previous_handlers = {}

    def after_step(self, dynamics: Elastodynamics) -> None:
        """Write a checkpoint when one is due or a stop signal arrived (on any rank); after the signal, stop."""
        if not self.enabled:
            return
        signum = self.out.comm.allreduce(self._stop, op=MPI.MAX)  # SIGTERM wins over SIGINT if both came
        state = dynamics.state()
        if signum or state.step % self.every == 0:
            self.out.flush_histories()  # a resumed run cuts the history on disk back to this step
            self.files.write(state)
        if signum:
            raise Interrupted(f"interrupted by {SIGNAL_NAMES[signum]} at t = {state.time:.6g} (step {state.step}); a "
                              f"checkpoint of that step is in {self.files.directory}: continue with `workbench run SCENE "
                              f"--out {self.out.directory} --resume` (on any number of ranks)", signum)
