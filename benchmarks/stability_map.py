"""Benchmark: what the stability map costs, serially and on two ranks, and how its answer moves with the steps.

Run from the repository root, with nothing else running (it times things):

    .venv/bin/python benchmarks/stability_map.py
    .venv/bin/python benchmarks/stability_map.py --smoke      # a 4 x 3 map of two degrees: does it still run?

Each row is `workbench run runs/stability_map.toml` (the thesis's shell in water, 20 x 20 points, degrees 2-16)
in a fresh process tree (``--one CONFIG_JSON``; plots off), on one or two MPI ranks and at 128, 256 (the
default) and 512 steps a cycle: the wall time, the base motion's share of it, and the answer (the periodic
points, the unstable points of every degree summed, and of degree 2). The table goes to
docs/benchmarks/stability_map.md.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import _harness as harness

SCENE = harness.ROOT / "runs" / "stability_map.toml"
COLUMNS = ["ranks", "steps a cycle", "wall s", "base motion s", "map s", "periodic points", "unstable (all degrees)",
           "unstable n = 2", "load before/after"]
TIMEOUT_S = 900.0
#: (ranks, steps a cycle) of each row.
ROWS = ((1, 256), (2, 256), (2, 128), (2, 512))


def run_one(cfg: dict) -> None:
    """Child: one map with ``cfg``'s steps; emits its summary's numbers."""
    settings = ["output.plots=false", f"study.steps_per_cycle={cfg['steps']}", *cfg["extra"]]
    summary = harness.run_workbench(cfg, SCENE, settings, lambda out: json.loads((out / "summary.json").read_text()))
    if summary is None:
        return
    results, timings = summary["results"], summary["timings_s"]
    degrees = results["degrees"]
    harness.emit({**cfg, "status": "ok", "base_s": timings["base"], "map_s": timings["map"],
                  "periodic": results["periodic_points"],
                  "unstable": sum(degree["unstable_points"] for degree in degrees.values()),
                  "unstable_2": degrees["2"]["unstable_points"]})


def main() -> None:
    args = harness.arguments_or_child(__doc__, run_one, 2, "unused: the rows set their own ranks")
    if args is None:
        return
    start_all = time.perf_counter()
    extra = ["study.points=[4, 3]", "study.degrees=[2, 3]"] if args.smoke else []
    rows, records = [], []
    for ranks, steps in ROWS:
        record = harness.run_child(Path(__file__), {"name": f"{ranks}x{steps}", "steps": steps, "extra": extra},
                                   TIMEOUT_S, ranks=ranks, cold_cache=False)
        records.append(record)
        load = record["load_average_1min"]
        if record.get("status") != "ok":
            rows.append([str(ranks), str(steps), f"{record['wall_s']:.0f}", "—", "—", record.get("reason", "failed"),
                         "—", "—", f"{load[0]:.2f}/{load[1]:.2f}"])
        else:
            rows.append([str(ranks), str(steps), f"{record['wall_s']:.1f}", f"{record['base_s']:.1f}",
                         f"{record['map_s']:.1f}", str(record["periodic"]), str(record["unstable"]),
                         str(record["unstable_2"]), f"{load[0]:.2f}/{load[1]:.2f}"])
        print(" | ".join(rows[-1]), flush=True)
    notes = [f"{SCENE.relative_to(harness.ROOT)}{' (smoke: 4 x 3 points, degrees 2-3)' if args.smoke else ''}, plots "
             "off; wall s is the whole process tree (Python start and imports included), base motion s and map s "
             "from summary.json (map s includes the base motion).",
             "One run a row, on a shared machine: compare rows of one table, not across tables. The unstable counts "
             "say how far the map's answer moves with the steps."]
    harness.report(args, "stability_map", "The stability map: cost and steps", COLUMNS, rows, notes, records, start_all)


if __name__ == "__main__":
    main()
