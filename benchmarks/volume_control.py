"""Benchmark: a volume-controlled Newton iteration against a pressure-controlled one on the same shell.

Both solve the thesis's shell (runs/inflation.toml and runs/limit_point.toml: the same mesh and solver)
in one process, one after the other: pressure control ramps p/mu to 0.02 (83 % of p_max) in 10 steps,
volume control traces the inner stretch to 1.3 (about the same part of the curve) in 10 steps.
Reported: Newton iterations, the Jacobian assembly per evaluation (for volume control including the
fill of the bordered matrix), and the LU factorisation of each solver's own matrix (K, or the bordered
matrix with its dense pressure row and column; mean of 3 KSP set-ups at the final state) for each MUMPS
ordering. The table goes to docs/benchmarks/volume_control.md.

    .venv/bin/python benchmarks/volume_control.py
    .venv/bin/python benchmarks/volume_control.py --smoke   # a coarse mesh, one ordering: does it still run?
"""

from __future__ import annotations

import argparse
import logging
import time
from functools import partial

from mpi4py import MPI

import _harness as harness
from workbench.core.outputs import Log
from workbench.core.prepare import prepare
from workbench.fem.problem import build

SCENE = harness.ROOT / "runs" / "limit_point.toml"
#: The same shell and mesh; full Newton (refactor_every 1) as in limit_point.
PRESSURE_SCENE = harness.ROOT / "runs" / "inflation.toml"
ORDERINGS = ("amf", "qamd", "amd")  # qamd detects quasi-dense rows, such as the pressure's
COLUMNS = ["control, MUMPS ordering", "unknowns", "Newton its (10 steps)", "Jacobian ms", "LU ms"]


def factorisation_ms(solver, matrix, assemble, repeats: int = 3) -> float:
    """Mean wall time (ms) of the LU factorisation (KSP set-up) of the solver's matrix, freshly assembled."""
    ksp = solver.snes.getKSP()
    total = 0.0
    for _ in range(repeats):
        assemble()
        ksp.setOperators(matrix)
        start = time.perf_counter()
        ksp.setUp()
        total += time.perf_counter() - start
    return 1e3 * total / repeats


def main() -> None:
    logging.disable(logging.INFO)
    args = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0])).parse_args()
    start = time.perf_counter()
    comm = MPI.COMM_WORLD
    quiet = Log(comm, quiet=True)
    coarse = ["geometry.mesh_size=2e-7"] if args.smoke else []
    rows = []
    for ordering in ORDERINGS[:1] if args.smoke else ORDERINGS:
        order = f"solver.mumps_ordering={ordering}"
        pressure = prepare(PRESSURE_SCENE, ["load.inner_pressure=4e5", "study.load_steps=10", "solver.refactor_every=1",
                                            order, *coarse])
        problem = build(pressure.model, comm, quiet)
        s = problem.solver
        iterations = sum(step.report.iterations for step in problem.ramp(quiet))
        jacobian = 1e3 * problem.timings.assemble_jacobian / problem.timings.jacobian_evaluations
        lu = factorisation_ms(s, s._A, partial(s._assemble_jacobian, None, s._x, s._A, s._A))
        rows.append([f"pressure control, p/mu 0 -> 0.02, {ordering}", str(problem.disc.dofs), str(iterations),
                     f"{jacobian:.0f}", f"{lu:.0f}"])

        problem = build(prepare(SCENE, ["study.target_stretch=1.3", order, *coarse]).model, comm, quiet)
        v = problem.solver
        iterations = 0
        for k in range(1, 11):
            v.target_volume = v.reference_volume * (1.0 + 0.03 * k) ** 3
            report = v.solve()
            if not report.converged:
                raise SystemExit(f"volume-controlled step {k} failed: {report.reason}")
            iterations += report.iterations
        jacobian = 1e3 * problem.timings.assemble_jacobian / problem.timings.jacobian_evaluations
        lu = factorisation_ms(v, v._M, partial(v._assemble_jacobian, None, v._X, None, None))
        rows.append([f"volume control, stretch 1 -> 1.3, {ordering}", str(problem.disc.dofs + 1), str(iterations),
                     f"{jacobian:.0f}", f"{lu:.0f}"])
    if comm.rank == 0:
        print(harness.text_table(COLUMNS, rows))
        path = harness.write_tables(harness.out_dir(args), "volume_control", "Volume control against pressure control",
                                    [("", COLUMNS, rows)], {}, {"columns": COLUMNS, "rows": rows},
                                    total_s=time.perf_counter() - start)
        print(f"\nwrote {path} and its .json")


if __name__ == "__main__":
    main()
