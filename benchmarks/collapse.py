"""Benchmark: time per collapse step against the reuse of the LU factorisation and the Newton tolerance.

Inflates the headline scene (runs/collapse.toml) once, then integrates the same first 0.3 breathing
periods (past the collapse time) once per (``refactor_every``, ``newton_step_tolerance``) pair, from the
same inflated state, in one process and one run, so the ratios are comparable. The collapse time and
the energy drift of every row are set beside those of the row solved to round-off (tolerance 0: the
residual's rtol and atol alone): the study that sets the default tolerance. The table goes to
docs/benchmarks/collapse.md.

    .venv/bin/python benchmarks/collapse.py [--steps-per-period N]
    .venv/bin/python benchmarks/collapse.py --smoke      # a coarse mesh, two values: does it still run?
"""

from __future__ import annotations

import argparse
import logging
import math
import time

import numpy as np
from mpi4py import MPI

import _harness as harness
from workbench.core.outputs import Log
from workbench.core.prepare import prepare
from workbench.fem import compat
from workbench.fem.problem import build, newton_settings
from workbench.post.timeseries import oscillation_metrics
from workbench.references import breathing
from workbench.solvers.dynamics import DynamicsSettings, Elastodynamics
from workbench.solvers.newton import Timings

SCENE = harness.ROOT / "runs" / "collapse.toml"
#: (refactor_every, newton_step_tolerance) rows; the first is the reference, solved to round-off.
CONFIGURATIONS = ((10, 0.0), (1, 0.0), (5, 0.0), (20, 0.0), (30, 0.0), (30, 1e-11), (30, 1e-10), (30, 1e-9),
                  (30, 1e-8), (10, 1e-10), (100, 1e-10))
COLUMNS = ["refactor_every", "step tolerance", "s/step", "speed-up", "Newton its/step", "Jacobians/step",
           "J asm ms/step", "solve ms/step", "collapse time", "its change", "energy drift"]


def integrate(dynamics, measures) -> tuple[int, float, float, float, float]:
    """Run the dynamics: (steps, wall s per step, mean Newton iterations per step, collapse time, energy drift)."""
    disc = dynamics.disc

    def energy() -> float:
        return measures.strain_energy() + disc.sector_copies * compat.assemble_scalar(dynamics.kinetic, disc.comm)

    t, inner, iterations, energies = [0.0], [measures.evaluate().inner_radial_displacement], [], [energy()]

    def on_step(state) -> None:
        t.append(state.time)
        inner.append(measures.evaluate().inner_radial_displacement)
        iterations.append(state.newton_iterations)
        energies.append(energy())

    start = time.perf_counter()
    steps = dynamics.run(on_step)
    per_step = (time.perf_counter() - start) / steps
    collapse = oscillation_metrics(np.array(t), np.array(inner), np.array(inner))["collapse_time"]
    drift = float(np.max(np.abs(np.array(energies) - energies[0])) / energies[0])
    return steps, per_step, float(np.mean(iterations)), collapse, drift


def main() -> None:
    logging.disable(logging.INFO)
    parser = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0]))
    parser.add_argument("--steps-per-period", type=int, default=100)
    args = parser.parse_args()
    start_all = time.perf_counter()
    comm = MPI.COMM_WORLD
    overrides = [f"study.steps_per_period={args.steps_per_period}"] + (["geometry.mesh_size=2e-7"] if args.smoke else [])
    prepared = prepare(SCENE, overrides)
    scene, model = prepared.scene, prepared.model
    quiet = Log(comm, quiet=True)
    problem = build(model, comm, quiet)
    problem.ramp(quiet)
    inflated = problem.disc.u.vector.copy()
    period = 2 * math.pi / breathing.breathing_frequency(scene.outer_ratio, scene.material.poisson_ratio)
    measures = problem.measures
    rows, collapse_times = [], []
    for every, tolerance in CONFIGURATIONS[:1] + CONFIGURATIONS[6:7] if args.smoke else CONFIGURATIONS:
        inflated.copy(problem.disc.u.vector)
        problem.disc.u.x.scatter_forward()
        timings = Timings()
        settings = DynamicsSettings(time_step=period / args.steps_per_period, end_time=0.3 * period,
                                    rho_inf=scene.study.rho_inf, refactor_every=every, step_tolerance=tolerance,
                                    newton=newton_settings(model.numerics))
        steps, per_step, iterations, collapse, drift = integrate(
            Elastodynamics(problem.disc, (problem.material,), settings, timings), measures)
        collapse_times.append(collapse)
        rows.append([str(every), f"{tolerance:g}", f"{per_step:.3f}", per_step, f"{iterations:.1f}",
                     f"{timings.jacobian_evaluations / steps:.2f}", f"{1e3 * timings.assemble_jacobian / steps:.0f}",
                     f"{1e3 * timings.solve / steps:.0f}", f"{collapse:.9f}", f"{collapse / collapse_times[0] - 1:+.1e}",
                     f"{drift:.3e}"])
    if comm.rank != 0:
        return
    base = rows[0][3]
    for row in rows:
        row[3] = f"{base / row[3]:.2f}x"
    notes = [f"{SCENE.relative_to(harness.ROOT)}, {problem.disc.dofs} DOFs, {comm.size} rank(s), dt = T/{args.steps_per_period}, "
             f"{steps} steps (0.3 breathing periods) from the same inflated state for every row, in one process.",
             "\"its change\": the collapse time's relative change from the first row's, solved to round-off; the "
             "integrator's own error at this step, against the 1D reference, is about 7e-4.",
             f"Load average {harness.load_average():.2f} at the end (2 cores)."]
    print(harness.text_table(COLUMNS, rows) + "\n\n" + "\n".join(notes))
    path = harness.write_tables(harness.out_dir(args), "collapse", "Collapse benchmark: factorisation reuse",
                                [("", COLUMNS, rows)], {"Notes": notes}, {"columns": COLUMNS, "rows": rows},
                                total_s=time.perf_counter() - start_all)
    print(f"\nwrote {path} and its .json")


if __name__ == "__main__":
    main()
