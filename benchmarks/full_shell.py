"""Benchmark: the headline collapse on the full shell (about 100k DOFs) against the octant, time and memory.

Run from the repository root, with nothing else running (it times things):

    .venv/bin/python benchmarks/full_shell.py [--ranks 2]
    .venv/bin/python benchmarks/full_shell.py --smoke      # a coarse mesh, 0.3 periods: does it still run?

Each row is `workbench run runs/collapse.toml` (R_O/R_I = 1.02, nu = 0.48, released from p/mu = 0.01,
h = 0.08 R_I, 150 steps of generalised-alpha) in a fresh process tree (``--one CONFIG_JSON``, under
``mpirun`` for the rows with ranks, warm form cache), the full shell (``geometry.sector = "full"``: eight
octants' worth of cells, no symmetry planes) beside the octant. Renders are off (the pictures are not the
question); fields are written as a user's run writes them. Peak memory is that of the whole process tree,
polled every 0.25 s. The table goes to docs/benchmarks/full_shell.md.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import _harness as harness

SCENE = harness.ROOT / "runs" / "collapse.toml"
COLUMNS = ["sector", "ranks", "DOFs", "wall s", "CPU s", "peak memory GiB", "steps s", "s/step", "Newton its/step",
           "Jacobians", "collapse time", "error vs 1D", "load before/after"]
TIMEOUT_S = 3600.0
MEMORY_LIMIT_MIB = 20000.0


def run_one(cfg: dict) -> None:
    """Child: one run of the scene with ``cfg``'s sector; emits its summary's numbers."""

    def read(out: Path) -> tuple[dict, list[int]]:
        with open(out / "history.csv", newline="") as handle:
            its = [int(row["newton_iterations"]) for row in csv.DictReader(handle)][1:]
        return json.loads((out / "summary.json").read_text()), its

    settings = [f"geometry.sector={cfg['sector']}", "output.renders=false", *cfg["extra"]]
    found = harness.run_workbench(cfg, SCENE, settings, read)
    if found is None:
        return
    summary, its = found
    timing = summary["timing"]
    harness.emit({**cfg, "status": "ok", "dofs": summary["dofs"], "steps": summary["results"]["steps"],
                  "steps_s": timing["steps"]["wall"], "newton_per_step": sum(its) / len(its),
                  "jacobians": summary["timings_s"].get("jacobian_evaluations"),
                  "collapse_time": summary["results"]["collapse_time"],
                  "error_1d": summary["error"]["radial_1d"]["collapse_time"], "cpu_s": harness.cpu_seconds()})


def main() -> None:
    args = harness.arguments_or_child(__doc__, run_one, 2, "ranks of the parallel rows (the machine's cores)")
    if args is None:
        return
    start_all = time.perf_counter()
    extra = ["geometry.mesh_size=2e-7", "study.end_periods=0.3"] if args.smoke else []
    configs = [("octant", 1), ("octant", args.ranks), ("full", args.ranks)]
    rows, records = [], []
    for sector, ranks in configs:
        record = harness.run_child(Path(__file__), {"name": f"{sector}-{ranks}", "sector": sector, "extra": extra},
                                   TIMEOUT_S, ranks=ranks, cold_cache=False, memory_limit_mib=MEMORY_LIMIT_MIB)
        record["ranks"] = ranks
        records.append(record)
        load = record["load_average_1min"]
        if record.get("status") != "ok":
            rows.append([sector, str(ranks), "—", f"{record['wall_s']:.0f}", "—", f"{record['peak_tree_mib_polled'] / 1024:.2f}",
                         "—", "—", "—", "—", record.get("reason", "failed"), "—", f"{load[0]:.2f}/{load[1]:.2f}"])
        else:
            rows.append([sector, str(ranks), str(record["dofs"]), f"{record['wall_s']:.1f}", f"{record['cpu_s']:.0f}",
                         f"{record['peak_tree_mib_polled'] / 1024:.2f}", f"{record['steps_s']:.1f}",
                         f"{record['steps_s'] / record['steps']:.3f}", f"{record['newton_per_step']:.2f}",
                         str(record["jacobians"]), f"{record['collapse_time']:.7f}", f"{record['error_1d']:.2e}",
                         f"{load[0]:.2f}/{load[1]:.2f}"])
        print(" | ".join(rows[-1]), flush=True)
    notes = [f"{SCENE.relative_to(harness.ROOT)}{' (smoke: coarse mesh, 0.3 periods)' if args.smoke else ''}, "
             "renders off, fields on; CPU s: rank 0's; peak memory: the process tree's (all ranks and mpirun).",
             "The full shell has no symmetry planes, so the mesh's own asymmetry seeds every degree and its "
             "non-spherical motion is not the octant's; the collapse time (read before the flag) is spherical."]
    harness.report(args, "full_shell", 'Full shell against octant: the headline collapse', COLUMNS, rows, notes, records, start_all)


if __name__ == "__main__":
    main()
