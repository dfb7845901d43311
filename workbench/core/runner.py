"""Run one validated scene: output directory, study, summary, provenance."""

from __future__ import annotations

import time
from pathlib import Path

from mpi4py import MPI

from workbench.core.failures import Interrupted, StudyFailure
from workbench.core.outputs import RunOutput, provenance
from workbench.core.presets import run_accuracy
from workbench.core.reference_check import reference_check, warning
from workbench.core.scene import Scene
from workbench.studies.base import Study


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
    study failed, 3 if it was interrupted by SIGTERM after a checkpoint (the summary says why).

    summary.json is written as soon as the study returns its answer; the optional outputs it deferred
    (fields, plots) follow, and summary.json is rewritten with their files and, for a writer that failed,
    a line under ``warnings`` (the run still succeeds)."""
    start = time.perf_counter()
    out = RunOutput(directory, comm, quiet=quiet, resume=resume)
    out.write_text("resolved_scene.toml", scene.to_toml())
    out.write_json("provenance.json", provenance(comm, argv))
    out.log(f"{scene.name}: study {scene.study.type} -> {out.directory}")
    summary = {"study": scene.study.type, "scene": scene.name, "ranks": comm.size,
               "effects_active": list(scene.effects_active), "nondimensional": scene_numbers(scene)}
    try:
        summary.update(study.run(scene, out))
        status = 0
        check = reference_check(scene, summary.get("error"))
        if check is not None:
            summary["reference_check"] = check
            if not check["passed"]:
                out.log(warning(check))
    except StudyFailure as error:
        summary.update({"converged": False, "failure": str(error)})
        if isinstance(error, Interrupted):
            summary["interrupted"] = True
        out.log(f"error: {error}")
        status = 3 if isinstance(error, Interrupted) else 1
    out.flush_histories()
    summary["wall_time_s"] = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    if status == 0:
        summary["accuracy"] = run_accuracy(scene, summary)
        accuracy = summary["accuracy"]
        estimate = "no error estimate" if accuracy["error_estimate"] is None else \
            f"error estimate {accuracy['error_estimate']:.1e}"
        out.log(f"accuracy: preset {accuracy['preset'] or 'none'}, {estimate} ({accuracy['estimate_source']}); "
                f"cost {accuracy['wall_time_s']:.1f} s, {accuracy['dofs']} dofs")
    out.write_json("summary.json", summary)  # the answer is on disk before any optional output is attempted
    if status == 0:
        files, warnings = out.write_deferred()
        summary["files"] = summary.get("files", []) + files
        summary["warnings"] = warnings
        summary["wall_time_s"] = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
        out.write_json("summary.json", summary)
    out.log(f"done in {summary['wall_time_s']:.1f} s; summary in {out.path('summary.json')}")
    out.log.close()
    return status
