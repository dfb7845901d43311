"""Benchmark: time per collapse step with and without reuse of the Jacobian's LU factorisation.

Inflates the headline scene (runs/collapse.toml) once, then integrates the
same first 0.3 breathing periods (past the collapse time) once per
``refactor_every`` value, from the same inflated state, in one process and
one run, so the ratios are comparable. Prints a table; not a test.

    .venv/bin/python benchmarks/collapse.py [--steps-per-period N]
"""

from __future__ import annotations

import argparse
import logging
import math
import time

import numpy as np
from mpi4py import MPI

from workbench.core.model import resolve
from workbench.core.outputs import Log
from workbench.core.scene import load_scene
from workbench.fem.measures import Measures
from workbench.fem.problem import build, newton_settings
from workbench.post.timeseries import oscillation_metrics
from workbench.references import breathing
from workbench.solvers.dynamics import DynamicsSettings, Elastodynamics
from workbench.solvers.newton import Timings

REFACTOR_EVERY = (1, 5, 10, 20)


def main() -> None:
    logging.disable(logging.INFO)
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps-per-period", type=int, default=100)
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    scene = load_scene("runs/collapse.toml", [f"study.steps_per_period={args.steps_per_period}"])
    quiet = Log(comm, quiet=True)
    model = resolve(scene)
    problem = build(model, comm, quiet)
    problem.ramp(quiet)
    inflated = problem.disc.u.vector.copy()
    omega = breathing.breathing_frequency(scene.outer_ratio, scene.material.poisson_ratio)
    period = 2 * math.pi / omega
    measures = Measures(problem.disc)
    rows = []
    for every in REFACTOR_EVERY:
        inflated.copy(problem.disc.u.vector)
        problem.disc.u.x.scatter_forward()
        timings = Timings()
        settings = DynamicsSettings(time_step=period / args.steps_per_period, end_time=0.3 * period,
                                    rho_inf=scene.study.rho_inf, refactor_every=every,
                                    newton=newton_settings(model.numerics))
        dynamics = Elastodynamics(problem.disc, (problem.material,), settings, timings)
        t, inner, iterations = [0.0], [measures.evaluate().inner_radial_displacement], []

        def on_step(state) -> None:
            t.append(state.time)
            inner.append(measures.evaluate().inner_radial_displacement)
            iterations.append(state.newton_iterations)

        start = time.perf_counter()
        steps = dynamics.run(on_step)
        seconds = time.perf_counter() - start
        collapse = oscillation_metrics(np.array(t), np.array(inner), np.array(inner))["collapse_time"]
        rows.append((every, steps, seconds / steps, np.mean(iterations), timings.jacobian_evaluations / steps,
                     1e3 * timings.assemble_jacobian / steps, 1e3 * (timings.solve) / steps, collapse))
    if comm.rank != 0:
        return
    base = rows[0][2]
    print(f"collapse benchmark: {scene.source}, {problem.disc.dofs} dofs, {comm.size} rank(s), "
          f"dt = T/{args.steps_per_period}, {rows[0][1]} steps (0.3 periods)")
    print("| refactor_every | s/step | speed-up | Newton its/step | Jacobians/step | J asm ms/step | solve ms/step | collapse time |")
    print("|---|---|---|---|---|---|---|---|")
    for every, steps, per_step, its, jacs, jasm, solve, collapse in rows:
        print(f"| {every} | {per_step:.3f} | {base / per_step:.2f}x | {its:.1f} | {jacs:.2f} | {jasm:.0f} | {solve:.0f} | {collapse:.9f} |")
    spread = max(r[-1] for r in rows) - min(r[-1] for r in rows)
    print(f"\nThe collapse time differs by {spread:.1e} between the settings: reuse changes the cost, not the answer "
          f"(Newton converges to the same tolerance with an old Jacobian, in more iterations).")


if __name__ == "__main__":
    main()
