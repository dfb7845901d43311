"""Scaling benchmark: wall time and memory of the inflation study against DOFs, MUMPS against gmres-pmg.

Run from the repository root (at normal priority: it times things):

    .venv/bin/python benchmarks/scaling.py                      # the default series
    .venv/bin/python benchmarks/scaling.py --sizes 0.08,0.04 --memory-limit-gib 10
    .venv/bin/python benchmarks/scaling.py --assembly-size 0.028    # assembly alone, 1 vs 2 ranks
    .venv/bin/python benchmarks/scaling.py --smoke [--assembly-size 0.25]   # does it still run?

Every (solver, mesh size) runs the headline inflation scene (runs/inflation.toml, R_O/R_I = 1.02,
nu = 0.48, p/mu = 0.01, octant, P2 on order-2 tetrahedra) in one load step, in a fresh subprocess
(``--one CONFIG_JSON``, under ``mpirun -n 2`` for the two-rank rows, warm form cache), so its peak
resident memory is its own. A run whose process tree exceeds ``--memory-limit-gib`` is killed; a
solver that came within half the limit at one size is not run at the next, larger one. The table and
the fitted exponent of solve time per Newton iteration against DOFs go to docs/benchmarks/scaling.md.
``--assembly-size h`` instead times the residual and Jacobian assembly alone on one mesh, in the order
1, 2, 1, 2 ranks, into scaling_assembly.md, with the 1-rank / 2-rank ratio of each pair.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import _harness as harness

SCENE = harness.ROOT / "runs" / "inflation.toml"
SOLVERS = ("mumps", "gmres-pmg")
#: In-plane mesh sizes, units of R_I: the automatic 0.08 (four thicknesses) down to the thickness, 0.02 (14x the DOFs).
DEFAULT_SIZES = (0.08, 0.04, 0.02)
SMOKE_SIZES = (0.3, 0.25)
ASSEMBLY_REPEATS = 7


# -------------------------------------------------------------- child: one run

def _setup(cfg: dict):
    """The inflation scene at ``cfg``'s mesh size and solver, in one load step: (prepared scene, problem)."""
    from mpi4py import MPI

    from workbench.core.prepare import prepare
    from workbench.fem.problem import build

    prepared = prepare(SCENE, [f"geometry.mesh_size={cfg['mesh_size'] * 1e-6!r}", f"solver.linear_solver={cfg['solver']}",
                               "study.load_steps=1", "solver.refactor_every=1", "output.fields=false",
                               "output.plots=false"])
    return prepared, build(prepared.model, MPI.COMM_WORLD, lambda line: None)


def run_assembly(cfg: dict) -> dict:
    """Residual and Jacobian assembly alone, ``cfg["repeats"]`` times each at the full load and u = 0.

    Per-call times are the slowest rank's; the record keeps the median and the fastest call."""
    from mpi4py import MPI

    prepared, problem = _setup(cfg)
    comm, solver = MPI.COMM_WORLD, problem.solver
    problem.pressure.value = prepared.scene.pressure_ratio
    x = solver._b.duplicate()
    problem.disc.u.vector.copy(x)
    times: dict[str, list[float]] = {"residual": [], "jacobian": []}
    for _ in range(cfg["repeats"]):
        for name, call in (("residual", lambda: solver._assemble_residual(None, x, solver._b)),
                           ("jacobian", lambda: solver._assemble_jacobian(None, x, solver._A, solver._A))):
            comm.barrier()
            start = time.perf_counter()
            call()
            times[name].append(comm.allreduce(time.perf_counter() - start, op=MPI.MAX))
    return {**cfg, "ranks": comm.size, "dofs": problem.disc.dofs,
            "mesh_s": comm.allreduce(problem.mesh_seconds, op=MPI.MAX),
            **{f"{name}_ms_median": 1e3 * float(np.median(t)) for name, t in times.items()},
            **{f"{name}_ms_min": 1e3 * min(t) for name, t in times.items()},
            "peak_rss_mib_all_ranks": comm.allreduce(harness.peak_rss_mib(), op=MPI.SUM), "status": "ok"}


def run_one(cfg: dict) -> dict:
    """The inflation scene at ``cfg``'s mesh size and solver, in one load step; the measured record."""
    from mpi4py import MPI

    from workbench.core.spherical import radial_references
    from workbench.fem.measures import Measures

    comm = MPI.COMM_WORLD
    prepared, problem = _setup(cfg)
    start = time.perf_counter()
    steps = problem.ramp(lambda line: None)
    ramp_s = time.perf_counter() - start
    inner = Measures(problem.disc).evaluate().inner_radial_displacement
    reference = radial_references(prepared.model)[1].inner_displacement
    t = problem.timings
    newton = sum(step.report.iterations for step in steps)

    def slowest(value: float) -> float:
        return comm.allreduce(value, op=MPI.MAX)

    report = problem.disc.shell.report
    return {**cfg, "ranks": comm.size, "dofs": problem.disc.dofs, "cells": report.cells,
            "elements_through_thickness": report.elements_through_thickness, "mesh_s": slowest(problem.mesh_seconds),
            "compile_s": slowest(t.compile), "residual_ms": 1e3 * slowest(t.assemble_residual) / t.residual_evaluations,
            "jacobian_ms": 1e3 * slowest(t.assemble_jacobian) / t.jacobian_evaluations,
            "solve_s_per_newton": slowest(t.solve) / newton, "ramp_s": slowest(ramp_s), "newton_iterations": newton,
            "jacobian_evaluations": t.jacobian_evaluations,
            "ksp_per_newton": sum(step.report.linear_iterations for step in steps) / newton,
            "cutbacks": sum(step.cutbacks for step in steps),
            "peak_rss_mib_max_rank": comm.allreduce(harness.peak_rss_mib(), op=MPI.MAX),
            "peak_rss_mib_all_ranks": comm.allreduce(harness.peak_rss_mib(), op=MPI.SUM),
            "inner_displacement": inner, "relative_error_1d": abs(inner - reference) / abs(reference), "status": "ok"}


# ----------------------------------------------------------- parent: the series

def run_config(cfg: dict, timeout: float, memory_limit_gib: float) -> dict:
    return harness.run_child(Path(__file__).resolve(), cfg, timeout, ranks=cfg["ranks"], cold_cache=False,
                             memory_limit_mib=memory_limit_gib * 1024)


def fitted_exponent(records: list[dict], key: str) -> float | None:
    """Least-squares slope of log(key) against log(DOFs) over the converged records (None below 2 points)."""
    ok = [r for r in records if r["status"] == "ok"]
    if len(ok) < 2:
        return None
    return float(np.polyfit(np.log([r["dofs"] for r in ok]), np.log([r[key] for r in ok]), 1)[0])


COLUMNS = ["solver", "ranks", "h/R_I", "DOFs", "mesh s", "JIT s", "R asm ms", "J asm ms", "solve s/Newton",
           "KSP its/Newton", "Newton its", "peak MiB", "rel. error vs 1D", "wall s", "load", "status"]


def table_rows(records: list[dict]) -> list[list[str]]:
    fmt = harness.fmt
    return [[r["solver"], str(r["ranks"]), f"{r['mesh_size']:.3g}", fmt(r.get("dofs"), "d"), fmt(r.get("mesh_s"), ".1f"),
             fmt(r.get("compile_s"), ".1f"), fmt(r.get("residual_ms"), ".0f"), fmt(r.get("jacobian_ms"), ".0f"),
             fmt(r.get("solve_s_per_newton"), ".2f"), fmt(r.get("ksp_per_newton"), ".1f"),
             fmt(r.get("newton_iterations"), "d"),
             fmt(r.get("peak_rss_mib_all_ranks"), ".0f") if r["status"] == "ok" else f"≥{r['peak_tree_mib_polled']:.0f} (polled)",
             fmt(r.get("relative_error_1d"), ".1e"), f"{r['wall_s']:.0f}", "{:.1f}-{:.1f}".format(*r["load_average_1min"]),
             "ok" if r["status"] == "ok" else "FAILED: " + r["reason"]] for r in records]


FIT_COLUMNS = ["solver", "DOFs from", "DOFs to", "solve s/Newton ~ N^", "peak MiB ~ N^", "KSP its/Newton"]


def fit_rows(records: list[dict]) -> list[list[str]]:
    """Per solver, the exponents of solve time and peak memory against DOFs over its converged 1-rank rows."""
    rows = []
    for solver in SOLVERS:
        series = [r for r in records if r["solver"] == solver and r["ranks"] == 1]
        ok = [r for r in series if r["status"] == "ok"]
        exponent = fitted_exponent(series, "solve_s_per_newton")
        if exponent is not None:
            rows.append([solver, str(ok[0]["dofs"]), str(ok[-1]["dofs"]), f"{exponent:.2f}",
                         f"{fitted_exponent(series, 'peak_rss_mib_all_ranks'):.2f}",
                         ", ".join(f"{r['ksp_per_newton']:.0f}" for r in ok)])
    return rows


NOTES = [
    "Scene runs/inflation.toml in one load step (study.load_steps = 1) at geometry.mesh_size = h R_I; octant; a new "
    "Jacobian every Newton iteration (solver.refactor_every = 1: the scene's own lagged Jacobian would mix one "
    "factorisation or multigrid set-up with several cheaper solves); one subprocess per row (wall s includes Python "
    "and DOLFINx imports, gmsh, JIT with the warm form cache).",
    "R asm / J asm ms: residual / Jacobian assembly per call (slowest rank). solve s/Newton: Timings.solve (SNES minus "
    "assembly: factorisation or multigrid set-up, the Krylov iterations, SNES vector work; slowest rank) per Newton "
    "iteration. KSP its/Newton: linear iterations per Newton iteration (1 for MUMPS).",
    "peak MiB: ru_maxrss of each rank, summed over ranks. A killed run shows the largest resident memory of its "
    "process tree polled by the parent every 0.25 s.",
    "rel. error vs 1D: mean inner radial displacement against the 1D nonlinear solution "
    "(workbench.references.radial.nonlinear_inflation); it checks that each row solved the problem.",
    "load: 1-minute load average of the machine before-after the row. A solver is skipped at the sizes after one "
    "where it failed or used over half the memory limit.",
]


def main_series(args) -> int:
    sizes = [float(s) for s in args.sizes.split(",")] if args.sizes else list(SMOKE_SIZES if args.smoke else DEFAULT_SIZES)
    configs = [{"name": f"{solver}-h{h:g}", "solver": solver, "mesh_size": h, "ranks": 1}
               for h in sizes for solver in args.solvers.split(",")]
    if args.ranks_size:
        configs += [{"name": f"gmres-pmg-h{args.ranks_size:g}-n{n}", "solver": "gmres-pmg", "mesh_size": args.ranks_size,
                     "ranks": n} for n in ((1, 2) if args.ranks_size not in sizes else (2,))]
    print(f"Scaling benchmark: {SCENE.relative_to(harness.ROOT)}, {len(configs)} runs, memory limit "
          f"{args.memory_limit_gib} GiB, load average {harness.load_average():.1f}", flush=True)
    start = time.perf_counter()
    records, skip = [], set()
    for cfg in configs:
        if cfg["solver"] in skip and cfg["ranks"] == 1:
            records.append({**cfg, "status": "skipped", "wall_s": 0.0, "peak_tree_mib_polled": 0.0,
                            "reason": "at a smaller size this solver failed or used over half the memory limit",
                            "load_average_1min": [harness.load_average()] * 2})
            continue
        print(f"  {cfg['solver']} h = {cfg['mesh_size']} on {cfg['ranks']} rank(s) ...", end=" ", flush=True)
        rec = run_config(cfg, args.timeout, args.memory_limit_gib)
        records.append(rec)
        print(f"{rec['status']} in {rec['wall_s']:.0f} s" + (f", {rec['dofs']} DOFs" if rec["status"] == "ok"
                                                              else f": {rec['reason']}"), flush=True)
        if rec["status"] != "ok" or rec["peak_tree_mib_polled"] > args.memory_limit_gib * 1024 / 2:
            skip.add(cfg["solver"])
        complete = cfg is configs[-1]
        path = harness.write_tables(harness.out_dir(args), "scaling", "Scaling benchmark",
                                    [("", COLUMNS, table_rows(records)),
                                     ("Fitted against DOFs", FIT_COLUMNS, fit_rows(records))],
                                    {"Notes": NOTES}, {"runs": records}, total_s=time.perf_counter() - start,
                                    complete=complete)
    print("\n" + harness.text_table(COLUMNS, table_rows(records)) + f"\n\nwrote {path} and its .json")
    return 1 if args.smoke and any(r["status"] != "ok" for r in records) else 0


ASSEMBLY_COLUMNS = ["ranks", "h/R_I", "DOFs", "R asm ms (median)", "R asm ms (fastest)", "J asm ms (median)",
                    "J asm ms (fastest)", "peak MiB", "wall s", "load", "status"]
RATIO_COLUMNS = ["pair", "DOFs", "residual 1/2 ranks (median)", "residual (fastest)", "Jacobian 1/2 ranks (median)",
                 "Jacobian (fastest)"]


def main_assembly(args) -> int:
    """The 1-rank vs 2-rank assembly comparison at one mesh: runs 1, 2, 1, 2 ranks (--smoke: 1, 2 once)."""
    order = (1, 2) if args.smoke else (1, 2, 1, 2)
    repeats = 1 if args.smoke else ASSEMBLY_REPEATS
    print(f"Assembly on 1 and 2 ranks, h = {args.assembly_size} R_I, load average {harness.load_average():.1f}", flush=True)
    start, records = time.perf_counter(), []
    for n in order:
        cfg = {"name": f"assembly-n{n}", "mode": "assembly", "solver": "mumps", "mesh_size": args.assembly_size,
               "ranks": n, "repeats": repeats}
        records.append(run_config(cfg, args.timeout, args.memory_limit_gib))
        print(f"  {n} rank(s): {records[-1]['status']} in {records[-1]['wall_s']:.0f} s", flush=True)
    fmt = harness.fmt
    rows = [[str(r["ranks"]), f"{r['mesh_size']:.3g}", fmt(r.get("dofs"), "d"), fmt(r.get("residual_ms_median"), ".0f"),
             fmt(r.get("residual_ms_min"), ".0f"), fmt(r.get("jacobian_ms_median"), ".0f"),
             fmt(r.get("jacobian_ms_min"), ".0f"), fmt(r.get("peak_rss_mib_all_ranks"), ".0f"), f"{r['wall_s']:.0f}",
             "{:.1f}-{:.1f}".format(*r["load_average_1min"]), "ok" if r["status"] == "ok" else "FAILED: " + r["reason"]]
            for r in records]
    ratios = [[f"runs {2 * k + 1}-{2 * k + 2}", str(one["dofs"])] +
              [f"{one[f'{name}_ms_{stat}'] / two[f'{name}_ms_{stat}']:.2f}" for name in ("residual", "jacobian")
               for stat in ("median", "min")]
              for k, (one, two) in enumerate(zip(records[::2], records[1::2])) if one["status"] == two["status"] == "ok"]
    note = (f"Residual and Jacobian assembly of the inflation scene at h = {args.assembly_size} R_I, u = 0, full load, "
            f"{repeats} call(s) each per run (slowest rank, barrier before each call); runs in the order "
            f"{', '.join(map(str, order))} ranks, each a fresh subprocess (mpirun -n 2 for 2 ranks).")
    path = harness.write_tables(harness.out_dir(args), "scaling_assembly", "Assembly on 1 and 2 ranks",
                                [("", ASSEMBLY_COLUMNS, rows), ("1-rank / 2-rank time, per pair of runs", RATIO_COLUMNS, ratios)],
                                {"Notes": [note]}, {"runs": records}, total_s=time.perf_counter() - start)
    print("\n" + harness.text_table(ASSEMBLY_COLUMNS, rows) + f"\n\nwrote {path} and its .json")
    return 1 if args.smoke and any(r["status"] != "ok" for r in records) else 0


def main() -> int:
    parser = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0]))
    parser.add_argument("--one", metavar="CONFIG_JSON", help="run one configuration (internal: used by the parent)")
    parser.add_argument("--sizes", help="mesh sizes, units of R_I (default " + ",".join(map(str, DEFAULT_SIZES)) + ")")
    parser.add_argument("--solvers", default=",".join(SOLVERS), help="solver.linear_solver values, comma-separated")
    parser.add_argument("--ranks-size", type=float, default=0.0,
                        help="mesh size (R_I) of an extra 2-rank gmres-pmg inflation (and its 1-rank twin); 0 skips it")
    parser.add_argument("--assembly-size", type=float, default=0.0,
                        help="instead of the series: time assembly alone on 1 and 2 ranks at this mesh size (R_I)")
    parser.add_argument("--memory-limit-gib", type=float, default=10.0, help="kill a run whose process tree exceeds this")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds allowed per run")
    args = parser.parse_args()
    if args.one:
        cfg = json.loads(args.one)
        harness.emit(run_assembly(cfg) if cfg.get("mode") == "assembly" else run_one(cfg))
        return 0
    return main_assembly(args) if args.assembly_size else main_series(args)


if __name__ == "__main__":
    sys.exit(main())
