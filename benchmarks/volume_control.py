"""Benchmark: the cost of a volume-controlled Newton iteration against a pressure-controlled one.

Both solve the thesis's shell (runs/inflation.toml and runs/limit_point.toml:
the same mesh and solver) in one process, one after the other: pressure control ramps p/mu to 0.02 (83 %
of p_max) in 10 steps, volume control traces the inner stretch to 1.3 (the
same part of the curve) in 10 steps. Per Newton iteration: residual,
Jacobian (for volume control including the fill of the bordered matrix) and
linear solve (the factorisation; with the bordered matrix's dense pressure
row and column). Prints a table; not a test.

    .venv/bin/python benchmarks/volume_control.py
"""

from __future__ import annotations

import logging

from mpi4py import MPI

from workbench.outputs import Log
from workbench.scene import load_scene
from workbench.studies import inflation

SCENE = "runs/limit_point.toml"
ORDERINGS = ("amf", "qamd", "amd")  # qamd detects quasi-dense rows, such as the pressure's
PRESSURE_SCENE = "runs/inflation.toml"  # the same shell, mesh and solver under pressure control


def per_iteration(problem, iterations: int) -> tuple[float, float, float]:
    """(residual, Jacobian, solve) in ms per Newton iteration from the problem's accumulated timings."""
    t = problem.timings
    return (1e3 * t.assemble_residual / t.residual_evaluations, 1e3 * t.assemble_jacobian / t.jacobian_evaluations,
            1e3 * t.solve / iterations)


def main() -> None:
    logging.disable(logging.INFO)
    comm = MPI.COMM_WORLD
    quiet = Log(comm, quiet=True)
    rows = []
    pressure = load_scene(PRESSURE_SCENE, ["load.inner_pressure=4e5", "study.load_steps=10"])
    problem = inflation.setup(pressure, comm, quiet)
    steps = problem.ramp(quiet)
    rows.append(("pressure control, p/mu 0 -> 0.02", problem.disc.dofs, sum(s.report.iterations for s in steps),
                 per_iteration(problem, sum(s.report.iterations for s in steps))))
    for ordering in ORDERINGS:
        volume = load_scene(SCENE, ["study.target_stretch=1.3", "study.load_steps=10", f"solver.mumps_ordering={ordering}"])
        problem = inflation.setup(volume, comm, quiet)
        solver = problem.solver
        iterations = 0
        for k in range(1, 11):
            solver.target_volume = solver.reference_volume * (1.0 + 0.03 * k) ** 3
            report = solver.solve()
            if not report.converged:
                raise SystemExit(f"volume-controlled step {k} failed: {report.reason}")
            iterations += report.iterations
        rows.append((f"volume control, stretch 1 -> 1.3, MUMPS ordering {ordering}", problem.disc.dofs + 1, iterations,
                     per_iteration(problem, iterations)))
    if comm.rank == 0:
        print("| control | unknowns | Newton its | residual ms | Jacobian ms | solve ms |")
        print("|---|---|---|---|---|---|")
        for name, dofs, its, (res, jac, sol) in rows:
            print(f"| {name} | {dofs} | {its} | {res:.0f} | {jac:.0f} | {sol:.0f} |")


if __name__ == "__main__":
    main()
