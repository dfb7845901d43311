"""Benchmark: what the liquid's added mass of the shapes costs in a collapse, against the breathing motion's alone.

Run from the repository root, with nothing else running (it times things):

    .venv/bin/python benchmarks/liquid_shapes.py [--ranks 2]
    .venv/bin/python benchmarks/liquid_shapes.py --smoke      # a coarse mesh: does it still run?

Each row is `workbench run runs/collapse.toml` in water (``liquid.density = 1000``: the headline shell released
from p/mu = 0.01 on the octant, h = 0.08 R_I) to 0.3 of the liquid-loaded breathing period, past the first
return and before the first compression buckles the shell, in a fresh process tree (``--one CONFIG_JSON``,
warm form cache; renders and fields off). The rows differ only in ``liquid.max_degree``: 1 (an octant holds
no odd degree, so no shape terms: the breathing motion's Rayleigh-Plesset pressure alone), 16, and the
automatic degree (every degree the mesh resolves). Each term is one rank-one mass c b b^T; after every
factorisation the Woodbury identity needs one solve with a right-hand side per term. The table goes to
docs/benchmarks/liquid_shapes.md.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import _harness as harness

SCENE = harness.ROOT / "runs" / "collapse.toml"
COLUMNS = ["liquid.max_degree", "shape terms", "wall s", "steps s", "of it solve s", "Jacobians", "Newton its/step",
           "collapse time", "max spread R_I", "load before/after"]
TIMEOUT_S = 1200.0
#: (label, liquid.max_degree): 1 holds no shape on an octant, 0 is the automatic degree.
DEGREES = (("1 (none)", 1), ("16", 16), ("automatic", 0))


def run_one(cfg: dict) -> None:
    """Child: one run of the scene in water with ``cfg``'s max_degree; emits its summary's numbers."""
    from workbench.core import liquid_degrees
    from workbench.core.model import resolve
    from workbench.core.prepare import prepare
    from workbench.fem import liquid_shapes

    settings = ["liquid.density=1000", f"liquid.max_degree={cfg['max_degree']}", "study.end_periods=0.3",
                "output.renders=false", "output.fields=false", "output.plots=false", *cfg["extra"]]
    summary = harness.run_workbench(cfg, SCENE, settings, lambda out: json.loads((out / "summary.json").read_text()))
    if summary is None:
        return
    scene = prepare(SCENE, settings).scene
    degree = liquid_shapes.max_degree(resolve(scene))
    results, timing = summary["results"], summary["timing"]
    harness.emit({**cfg, "status": "ok", "degree": degree,
                  "terms": len(liquid_degrees.sector_harmonics(scene.geometry.sector, degree)),
                  "steps_s": timing["steps"]["wall"], "solve_s": timing["steps"]["solve"],
                  "jacobians": results["jacobians"], "newton_per_step": results["newton_iterations_per_step"],
                  "collapse_time": results["collapse_time"], "max_spread": results["max_inner_spread"]})


def main() -> None:
    args = harness.arguments_or_child(__doc__, run_one, 1, "MPI ranks of every row")
    if args is None:
        return
    start_all = time.perf_counter()
    extra = ["geometry.mesh_size=2e-7"] if args.smoke else []
    rows, records = [], []
    for label, degree in DEGREES:
        record = harness.run_child(Path(__file__), {"name": label, "max_degree": degree, "extra": extra}, TIMEOUT_S,
                                   ranks=args.ranks, cold_cache=False)
        records.append(record)
        load = record["load_average_1min"]
        if record.get("status") != "ok":
            rows.append([label, "—", f"{record['wall_s']:.0f}", "—", "—", "—", "—", record.get("reason", "failed"), "—",
                         f"{load[0]:.2f}/{load[1]:.2f}"])
        else:
            rows.append([label + (f" ({record['degree']})" if degree == 0 else ""), str(record["terms"]),
                         f"{record['wall_s']:.1f}", f"{record['steps_s']:.1f}", f"{record['solve_s']:.1f}",
                         str(record["jacobians"]), f"{record['newton_per_step']:.2f}",
                         f"{record['collapse_time']:.6f}", f"{record['max_spread']:.3e}", f"{load[0]:.2f}/{load[1]:.2f}"])
        print(" | ".join(rows[-1]), flush=True)
    notes = [f"{SCENE.relative_to(harness.ROOT)} in water to 0.3 periods{' (smoke: h = 0.2 R_I)' if args.smoke else ''}, "
             f"{args.ranks} rank(s), renders, fields and plots off; steps s and solve s from summary.json's timing.",
             "The collapse time is the breathing motion's, which the shapes' added mass does not change; the largest "
             "non-spherical RMS of the inner face is the release's (the shapes grow in the first compression, after "
             "this window). The Woodbury set-up is the difference of the solve times over the Jacobians."]
    harness.report(args, "liquid_shapes", "The liquid's shape added mass in a collapse: cost", COLUMNS, rows, notes, records, start_all)


if __name__ == "__main__":
    main()
