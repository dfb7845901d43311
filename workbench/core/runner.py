"""Run one validated scene: output directory, study, summary, provenance."""

from __future__ import annotations

import signal
import time
import traceback
from pathlib import Path

from mpi4py import MPI

from workbench.core.cost import estimate as estimate_cost
from workbench.core.failures import INTERRUPTED_STATUS, SIGNAL_NAMES, Interrupted, StudyFailure
from workbench.core.outputs import SOURCE_ROOT, RunOutput, provenance
from workbench.core.presets import run_accuracy
from workbench.core.reference_check import reference_check, warning
from workbench.core.scene import Scene
from workbench.core.timing import complete, describe, largest_over_ranks
from workbench.studies.base import Study

#: The workbench's checkout: a Ctrl-C is located in its own code, not in a library's.
PROJECT = SOURCE_ROOT.parent


def scene_numbers(scene: Scene) -> dict:
    """The derived nondimensional values a run is stated in, with their SI scales (those the model has)."""
    numbers = {
        "outer_ratio": scene.outer_ratio,
        "thickness_ratio": scene.outer_ratio - 1.0,
        "pressure_ratio": scene.pressure_ratio,
        "beta": scene.material.beta,
        "length_scale_m": scene.geometry.inner_radius,
        "stress_scale_pa": scene.material.shear_modulus,
        "time_scale_s": scene.time_scale,
    }
    return {key: value for key, value in numbers.items() if value is not None}


def run_scene(scene: Scene, study: Study, directory: Path, comm, quiet: bool = False, argv=None,
              resume: bool = False) -> int:
    """Run ``scene`` into ``directory`` (``resume``: continue it from its checkpoint); 0 on success, 1 if the
    study failed, INTERRUPTED_STATUS of the signal if it was stopped (3 after SIGTERM, 130 after SIGINT); the
    summary says why.

    summary.json is written as soon as the study returns its answer; the optional outputs it deferred
    (fields, plots) follow, and summary.json is rewritten with their files and, for a writer that failed,
    a line under ``warnings`` (the run still succeeds).

    Ctrl-C (or SIGTERM) ends the run in one line whatever it is doing: a checkpointing time loop checkpoints its
    step first (workbench.solvers.checkpoint); anywhere else (meshing, a load ramp, a study without checkpoints)
    the KeyboardInterrupt is caught here and the run ends with its histories on disk and an interrupted
    summary. That path makes no collective call, since the other ranks may not have been interrupted."""
    # Importing gmsh sets SIGINT to kill the process outright (until its first finalize): undo that for the run.
    # SIGTERM (a batch system's stop, or Ctrl-C to mpirun, which forwards it) ends the run the same way.
    previous = {signum: signal.signal(signum, _stop) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _run(scene, study, directory, comm, quiet, argv, resume)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)


class _Stopped(KeyboardInterrupt):
    """SIGINT or SIGTERM outside a checkpointing time loop (which handles both itself)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signal.Signals(signum)


def _stop(signum, frame) -> None:
    raise _Stopped(signum)


def _run(scene: Scene, study: Study, directory: Path, comm, quiet: bool, argv, resume: bool) -> int:
    start = time.perf_counter()
    out = RunOutput(directory, comm, quiet=quiet, resume=resume)
    out.write_text("resolved_scene.toml", scene.to_toml())
    out.write_json("provenance.json", provenance(comm, argv))
    out.log(f"{scene.name}: study {scene.study.type} -> {out.directory}")
    cost = estimate_cost(scene, meshed=study.meshed)
    out.log(f"cost estimate: {cost.describe()}")
    summary = {"study": scene.study.type, "scene": scene.name, "ranks": comm.size,
               "effects_active": list(scene.effects_active), "nondimensional": scene_numbers(scene),
               "cost_estimate": cost.as_dict()}
    collective = True  # False once a Ctrl-C came outside a checkpointing loop
    try:
        study_start = time.perf_counter()
        summary.update(study.run(scene, out))
        summary["timing"] = complete(summary.get("timing", {}), time.perf_counter() - study_start)
        status = 0
        check = reference_check(scene, summary.get("error"))
        if check is not None:
            summary["reference_check"] = check
            if not check["passed"]:
                out.log(warning(check))
    except (StudyFailure, KeyboardInterrupt) as caught:
        out.cancel_background()
        error = caught if isinstance(caught, StudyFailure) else _ctrl_c(caught, study, out.directory)
        collective = isinstance(caught, StudyFailure)
        summary.update({"converged": False, "failure": str(error)})
        if isinstance(error, Interrupted):
            summary["interrupted"] = True
        out.log(f"error: {error}")
        status = error.exit_status if isinstance(error, Interrupted) else 1
    except BaseException:
        out.cancel_background()
        raise
    out.flush_histories()
    summary["wall_time_s"] = _wall_time(start, comm, collective)
    if status == 0:
        summary["accuracy"] = run_accuracy(scene, summary)
        accuracy = summary["accuracy"]
        estimate = "no error estimate" if accuracy["error_estimate"] is None else \
            f"error estimate {accuracy['error_estimate']:.1e}"
        out.log(f"accuracy: preset {accuracy['preset'] or 'none'}, {estimate} ({accuracy['estimate_source']}); "
                f"cost {accuracy['wall_time_s']:.1f} s, {accuracy['dofs']} dofs")
    out.write_json("summary.json", summary)  # the answer is on disk before any optional output is attempted
    if status == 0:
        outputs_start = time.perf_counter()
        try:
            files, warnings = out.write_deferred()
        except KeyboardInterrupt as stop:
            out.cancel_background()
            signum = stop.signum if isinstance(stop, _Stopped) else signal.SIGINT
            out.warn(f"the optional outputs (fields, plots) were not all written: interrupted by {SIGNAL_NAMES[signum]}; "
                     f"the results in summary.json stand")
            files, warnings = [], list(out.warnings)
            status, collective = INTERRUPTED_STATUS[signum], False
        summary["files"] = summary.get("files", []) + files
        summary["warnings"] = warnings
        summary["timing"]["outputs"] = time.perf_counter() - outputs_start
        summary["timing"]["total"] = time.perf_counter() - start
        if collective:
            summary["timing"] = largest_over_ranks(summary["timing"], comm)
        out.log(describe(summary["timing"]))
        summary["wall_time_s"] = _wall_time(start, comm, collective)
        out.write_json("summary.json", summary)
    out.log(f"done in {summary['wall_time_s']:.1f} s; summary in {out.path('summary.json')}")
    out.log.close()
    return status


def _wall_time(start: float, comm, collective: bool) -> float:
    """Seconds since ``start``: the longest over the ranks, or this rank's when a collective call may hang."""
    elapsed = time.perf_counter() - start
    return comm.allreduce(elapsed, op=MPI.MAX) if collective else elapsed


def _ctrl_c(error: KeyboardInterrupt, study: Study, directory: Path) -> Interrupted:
    """The Interrupted of a Ctrl-C outside a checkpointing time loop: where it came, and whether a checkpoint
    (of an earlier step of a resumed run, or of a loop that had ended) is there to continue from."""
    where = ""
    for frame in reversed(traceback.extract_tb(error.__traceback__)):
        path = Path(frame.filename)
        if path.is_relative_to(PROJECT) and "site-packages" not in path.parts:
            where = f" during {frame.name} ({path.relative_to(PROJECT)}:{frame.lineno})"
            break
    kept = "no checkpoint"
    if study.checkpoints:
        from workbench.solvers.checkpoint import latest

        try:
            meta = latest(directory)
        except ValueError:
            meta = None
        if meta is not None:
            kept = (f"the checkpoint of step {meta['step']} stays: continue with `workbench run SCENE --out {directory} "
                    f"--resume`")
    signum = error.signum if isinstance(error, _Stopped) else signal.SIGINT
    return Interrupted(f"interrupted by {SIGNAL_NAMES[signum]}{where}; {kept}", signum)
