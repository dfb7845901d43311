"""Cost of the mixed displacement-pressure form against the displacement form near nu = 1/2, one table.

Runs the hard inflation scene (runs/hard/incompressible_inflation.toml, p = 0.01 mu, default mesh) with
each formulation at each nu, in this one process (forms warmed by a first untimed run), and prints dofs,
Newton iterations, the solve and total times and the error against the 1D solution. Ratios within one run
are the numbers to quote; the machine is shared.

    .venv/bin/python benchmarks/incompressible.py [nu ...]
"""

from __future__ import annotations

import json
import logging
import sys
import tempfile
from pathlib import Path

from mpi4py import MPI

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
SCENE = REPO / "runs" / "hard" / "incompressible_inflation.toml"


def run(nu: float, formulation: str, directory: Path) -> dict:
    """One inflation run; its summary."""
    from workbench.core.runner import run_scene
    from workbench.core.scene import load_scene
    from workbench.studies import registry

    scene = load_scene(SCENE, [f"material.poisson_ratio={nu}", f'solver.formulation="{formulation}"',
                               "output.fields=false", "output.plots=false"])
    study = registry.study(scene.study.type)
    study.validate(scene)
    run_scene(scene, study, directory, MPI.COMM_WORLD, quiet=True, argv=["benchmark"])
    return json.loads((directory / "summary.json").read_text())


def main(nus: list[float]) -> None:
    logging.disable(logging.INFO)
    with tempfile.TemporaryDirectory() as tmp:
        run(nus[0], "mixed", Path(tmp) / "warm")  # JIT of both formulations' forms out of the timings
        run(nus[0], "displacement", Path(tmp) / "warm_displacement")
        print("| nu | formulation | displacement dofs | Newton its | linear solve s | Jacobian s | total s | error vs 1D |")
        print("|---|---|---|---|---|---|---|---|")
        for nu in nus:
            for formulation in ("displacement", "mixed"):
                s = run(nu, formulation, Path(tmp) / f"{formulation}_{nu}")
                t = s["timings_s"]
                iterations = t["jacobian_evaluations"]  # one Jacobian per Newton iteration
                print(f"| {nu} | {s['formulation']} | {s['dofs']} | {iterations} | {t['solve']:.1f} | "
                      f"{t['assemble_jacobian']:.1f} | {s['wall_time_s']:.1f} | "
                      f"{s['error']['radial_1d']['inner_radial_displacement']:.1e} |", flush=True)


if __name__ == "__main__":
    main([float(arg) for arg in sys.argv[1:]] or [0.499, 0.4999])
