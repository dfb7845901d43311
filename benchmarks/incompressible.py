"""Cost of the mixed displacement-pressure form against the displacement form near nu = 1/2, one table.

Runs the hard inflation scene (runs/hard/incompressible_inflation.toml, p = 0.01 mu, default mesh) with
each formulation at each nu, in this one process (forms warmed by a first untimed run), and tabulates
DOFs, Newton iterations, the solve and total times and the error against the 1D solution in
docs/benchmarks/incompressible.md. Ratios within one run are the numbers to quote; the machine is shared.

    .venv/bin/python benchmarks/incompressible.py [nu ...]
    .venv/bin/python benchmarks/incompressible.py --smoke     # a coarse mesh, nu = 0.499: does it still run?
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
import time
from pathlib import Path

from mpi4py import MPI

import _harness as harness

SCENE = harness.ROOT / "runs" / "hard" / "incompressible_inflation.toml"
COLUMNS = ["nu", "formulation", "displacement DOFs", "Newton its", "linear solve s", "Jacobian s", "total s",
           "error vs 1D"]


def run(nu: float, formulation: str, directory: Path, extra: list[str]) -> dict:
    """One inflation run through the command line's path; its summary."""
    from workbench.core.prepare import prepare
    from workbench.core.runner import run_scene

    prepared = prepare(SCENE, [f"material.poisson_ratio={nu}", f'solver.formulation="{formulation}"',
                               "output.fields=false", "output.plots=false", *extra])
    run_scene(prepared.scene, prepared.study, directory, MPI.COMM_WORLD, quiet=True, argv=["benchmark"])
    return json.loads((directory / "summary.json").read_text())


def main() -> None:
    logging.disable(logging.INFO)
    parser = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0]))
    parser.add_argument("nus", nargs="*", type=float, help="Poisson ratios (default 0.499 0.4999)")
    args = parser.parse_args()
    nus = args.nus or ([0.499] if args.smoke else [0.499, 0.4999])
    extra = ["geometry.mesh_size=2e-7", "study.load_steps=2"] if args.smoke else []
    start, rows = time.perf_counter(), []
    with tempfile.TemporaryDirectory() as tmp:
        for formulation in ("mixed", "displacement"):  # the JIT of both formulations' forms, out of the timings
            run(nus[0], formulation, Path(tmp) / f"warm_{formulation}", extra)
        for nu in nus:
            for formulation in ("displacement", "mixed"):
                s = run(nu, formulation, Path(tmp) / f"{formulation}_{nu}", extra)
                t = s["timings_s"]
                rows.append([str(nu), s["formulation"], str(s["dofs"]), str(t["jacobian_evaluations"]),  # one per iteration
                             f"{t['solve']:.1f}", f"{t['assemble_jacobian']:.1f}", f"{s['wall_time_s']:.1f}",
                             f"{s['error']['radial_1d']['inner_radial_displacement']:.1e}"])
                print(" | ".join(rows[-1]), flush=True)
    if MPI.COMM_WORLD.rank == 0:
        path = harness.write_tables(harness.out_dir(args), "incompressible", "The mixed form near nu = 1/2",
                                    [("", COLUMNS, rows)], {}, {"columns": COLUMNS, "rows": rows},
                                    total_s=time.perf_counter() - start)
        print(f"\nwrote {path} and its .json")


if __name__ == "__main__":
    main()
