"""Scaling benchmark: wall time and memory of the inflation study against DOFs, MUMPS against gmres-pmg.

Run from the repository root (at normal priority: it times things):

    .venv/bin/python benchmarks/scaling.py                      # the default series
    .venv/bin/python benchmarks/scaling.py --sizes 0.08,0.04 --memory-limit-gib 10
    .venv/bin/python benchmarks/scaling.py --assembly-size 0.028    # assembly alone, 1 vs 2 ranks

Every (solver, mesh size) runs the headline inflation scene (``runs/inflation.toml``,
R_O/R_I = 1.02, nu = 0.48, p/mu = 0.01, octant, P2 on order-2 tetrahedra) in one load
step, in a fresh subprocess of this script (``--one CONFIG_JSON``; under ``mpirun -n 2``
for the two-rank rows), so that its peak resident memory (ru_maxrss, monotone within a
process) is its own. The parent watches the resident memory of each run's process tree
and kills a run that exceeds ``--memory-limit-gib``; a solver that came within half the
limit at one size is not run at the next, larger one. The parent prints the table and
writes ``results/benchmarks/scaling.md`` and ``results/benchmarks/scaling.json``, with the
exponent of a least-squares fit of solve time per Newton iteration against DOFs.
``--assembly-size h`` instead times the residual and Jacobian assembly alone on one mesh,
in the order 1, 2, 1, 2 ranks, and writes ``scaling_assembly.md/.json`` with the
1-rank / 2-rank ratios of each pair. Every number is measured in the run that prints it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "runs" / "inflation.toml"
OUT_DIR = ROOT / "results" / "benchmarks"
RESULT_TAG = "SCALING_RESULT "
SOLVERS = ("mumps", "gmres-pmg")
#: In-plane mesh sizes, units of R_I: the automatic 0.08 (four thicknesses) down to the thickness, 0.02 (14x the DOFs).
DEFAULT_SIZES = (0.08, 0.04, 0.02)
#: A mesh whose whole inflation also runs with gmres-pmg on 2 ranks (0: none; --assembly-size times assembly alone).
DEFAULT_RANKS_SIZE = 0.0
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "OMPI_MCA_rmaps_base_oversubscribe": "1"}


# -------------------------------------------------------------- child: one run

def _setup(cfg: dict):
    """The inflation scene at ``cfg``'s mesh size and solver, in one load step: (scene, problem)."""
    from mpi4py import MPI

    from workbench.core.model import resolve
    from workbench.core.scene import load_scene
    from workbench.fem.problem import build

    scene = load_scene(SCENE, [f"geometry.mesh_size={cfg['mesh_size'] * 1e-6!r}", f"solver.linear_solver={cfg['solver']}",
                               "study.load_steps=1", "solver.refactor_every=1", "output.fields=false", "output.plots=false"])
    return scene, build(resolve(scene), MPI.COMM_WORLD, lambda line: None)


def run_assembly(cfg: dict) -> dict:
    """Residual and Jacobian assembly alone, ``ASSEMBLY_REPEATS`` times each at the full load and u = 0.

    Per-call times are the slowest rank's; the record keeps the median and the fastest call.
    """
    from mpi4py import MPI

    scene, problem = _setup(cfg)
    comm, solver = MPI.COMM_WORLD, problem.solver
    problem.pressure.value = scene.pressure_ratio
    x = solver._b.duplicate()
    problem.disc.u.vector.copy(x)
    times = {"residual": [], "jacobian": []}
    for _ in range(ASSEMBLY_REPEATS):
        for name, call in (("residual", lambda: solver._assemble_residual(None, x, solver._b)),
                           ("jacobian", lambda: solver._assemble_jacobian(None, x, solver._A, solver._A))):
            comm.barrier()
            start = time.perf_counter()
            call()
            times[name].append(comm.allreduce(time.perf_counter() - start, op=MPI.MAX))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {**cfg, "ranks": comm.size, "dofs": problem.disc.dofs, "mesh_s": comm.allreduce(problem.mesh_seconds, op=MPI.MAX),
            **{f"{name}_ms_median": 1e3 * float(np.median(t)) for name, t in times.items()},
            **{f"{name}_ms_min": 1e3 * min(t) for name, t in times.items()},
            "peak_rss_mib_all_ranks": comm.allreduce(rss, op=MPI.SUM), "status": "ok"}


ASSEMBLY_REPEATS = 7


def run_one(cfg: dict) -> dict:
    """The inflation scene at ``cfg``'s mesh size and solver, in one load step; the measured record."""
    from mpi4py import MPI

    from workbench.core.model import resolve
    from workbench.core.spherical import radial_references
    from workbench.fem.measures import Measures

    comm = MPI.COMM_WORLD
    scene, problem = _setup(cfg)
    start = time.perf_counter()
    steps = problem.ramp(lambda line: None)
    ramp_s = time.perf_counter() - start
    inner = Measures(problem.disc).evaluate().inner_radial_displacement
    reference = radial_references(resolve(scene))[1].inner_displacement
    t = problem.timings
    newton = sum(step.report.iterations for step in steps)

    def slowest(value: float) -> float:
        return comm.allreduce(value, op=MPI.MAX)

    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB
    return {
        **cfg,
        "ranks": comm.size,
        "dofs": problem.disc.dofs,
        "cells": problem.disc.shell.report.cells,
        "elements_through_thickness": problem.disc.shell.report.elements_through_thickness,
        "mesh_s": slowest(problem.mesh_seconds),
        "compile_s": slowest(t.compile),
        "residual_ms": 1e3 * slowest(t.assemble_residual) / t.residual_evaluations,
        "jacobian_ms": 1e3 * slowest(t.assemble_jacobian) / t.jacobian_evaluations,
        "solve_s_per_newton": slowest(t.solve) / newton,
        "ramp_s": slowest(ramp_s),
        "newton_iterations": newton,
        "jacobian_evaluations": t.jacobian_evaluations,
        "ksp_per_newton": sum(step.report.linear_iterations for step in steps) / newton,
        "cutbacks": sum(step.cutbacks for step in steps),
        "peak_rss_mib_max_rank": comm.allreduce(rss, op=MPI.MAX),
        "peak_rss_mib_all_ranks": comm.allreduce(rss, op=MPI.SUM),
        "inner_displacement": inner,
        "relative_error_1d": abs(inner - reference) / abs(reference),
        "status": "ok",
    }


# ----------------------------------------------------------- parent: the series

def _tree_rss_bytes(pid: int) -> int:
    """Resident memory of ``pid`` and all its descendants, from /proc."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
        rss[int(entry)] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE")
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        total += rss.get(p, 0)
        stack += children.get(p, [])
    return total


def run_config(cfg: dict, timeout: float, memory_limit: float) -> dict:
    """One configuration in a fresh (MPI) subprocess, killed past ``timeout`` s or ``memory_limit`` bytes."""
    command = [sys.executable, str(Path(__file__).resolve()), "--one", json.dumps(cfg)]
    if cfg["ranks"] > 1:
        command = ["mpirun", "-n", str(cfg["ranks"])] + command
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(command, cwd=ROOT, env={**os.environ, **MPI_ENV}, stdout=out, stderr=err, text=True)
        peak_tree, killed = 0, None
        while proc.poll() is None:
            peak_tree = max(peak_tree, _tree_rss_bytes(proc.pid))
            if peak_tree > memory_limit:
                killed = f"killed at {peak_tree / 2**30:.1f} GiB resident (limit {memory_limit / 2**30:.1f} GiB)"
            elif time.perf_counter() - start > timeout:
                killed = f"timed out after {timeout:.0f} s (killed)"
            if killed:
                proc.kill()
                proc.wait()
                break
            time.sleep(0.5)
        wall = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        lines = [line for line in out.read().splitlines() if line.startswith(RESULT_TAG)]
        if lines and not killed:
            record = json.loads(lines[-1][len(RESULT_TAG):])
        else:
            tail = [line for line in err.read().strip().splitlines() if not line.startswith("INFO:")][-3:]
            record = {**cfg, "status": "failed",
                      "reason": killed or f"exited with code {proc.returncode}: {' | '.join(tail) or 'no output'}"}
    record.update(wall_s=wall, peak_tree_mib_polled=peak_tree / 2**20, load_average_1min=[load_before, os.getloadavg()[0]])
    return record


def fitted_exponent(records: list[dict], key: str) -> float | None:
    """Least-squares slope of log(key) against log(DOFs) over the converged records (None below 2 points)."""
    ok = [r for r in records if r["status"] == "ok"]
    if len(ok) < 2:
        return None
    return float(np.polyfit(np.log([r["dofs"] for r in ok]), np.log([r[key] for r in ok]), 1)[0])


def _fmt(value, spec: str) -> str:
    return "—" if value is None else format(value, spec)


COLUMNS = ["solver", "ranks", "h/R_I", "DOFs", "mesh s", "JIT s", "R asm ms", "J asm ms", "solve s/Newton",
           "KSP its/Newton", "Newton its", "peak MiB", "rel. error vs 1D", "wall s", "load", "status"]


def table_rows(records: list[dict]) -> list[list[str]]:
    rows = []
    for r in records:
        rows.append([
            r["solver"], str(r["ranks"]), f"{r['mesh_size']:.3g}", _fmt(r.get("dofs"), "d"), _fmt(r.get("mesh_s"), ".1f"),
            _fmt(r.get("compile_s"), ".1f"), _fmt(r.get("residual_ms"), ".0f"), _fmt(r.get("jacobian_ms"), ".0f"),
            _fmt(r.get("solve_s_per_newton"), ".2f"), _fmt(r.get("ksp_per_newton"), ".1f"),
            _fmt(r.get("newton_iterations"), "d"),
            _fmt(r.get("peak_rss_mib_all_ranks"), ".0f") if r["status"] == "ok" else f"≥{r['peak_tree_mib_polled']:.0f} (polled)",
            _fmt(r.get("relative_error_1d"), ".1e"), f"{r['wall_s']:.0f}",
            "{:.1f}-{:.1f}".format(*r["load_average_1min"]), "ok" if r["status"] == "ok" else "FAILED: " + r["reason"],
        ])
    return rows


def markdown_table(rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    return "\n".join(out + ["| " + " | ".join(row) + " |" for row in rows])


def text_table(rows: list[list[str]]) -> str:
    widths = [max(len(c), *(len(row[i]) for row in rows)) for i, c in enumerate(COLUMNS)]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(line, widths)) for line in [COLUMNS, *rows])


NOTES = [
    "Scene runs/inflation.toml in one load step (study.load_steps = 1) at geometry.mesh_size = h R_I; octant; a new "
    "Jacobian every Newton iteration (solver.refactor_every = 1: the scene's own lagged Jacobian would mix one "
    "factorisation or multigrid setup with several cheaper solves); "
    "one subprocess per row (wall s includes Python and DOLFINx imports, gmsh, JIT with the warm form cache).",
    "R asm / J asm ms: residual / Jacobian assembly per call (slowest rank). solve s/Newton: Timings.solve (SNES "
    "minus assembly: factorisation or multigrid setup, the Krylov iterations, SNES vector work; slowest rank) per "
    "Newton iteration. KSP its/Newton: linear iterations per Newton iteration (1 for MUMPS).",
    "peak MiB: ru_maxrss of each rank, summed over ranks. A killed run shows the largest resident memory of its "
    "process tree polled by the parent every 0.5 s.",
    "rel. error vs 1D: mean inner radial displacement against the 1D nonlinear solution "
    "(workbench.references.radial.nonlinear_inflation); it checks that each row solved the problem.",
    "load: 1-minute load average of the machine before-after the row, on a shared 2-core machine.",
]


def summary_lines(records: list[dict], ranks_size: float) -> list[str]:
    """The fitted exponents and the rank ratios, from the measured records only."""
    lines = []
    for solver in SOLVERS:
        series = [r for r in records if r["solver"] == solver and r["ranks"] == 1]
        ok = [r for r in series if r["status"] == "ok"]
        exponent = fitted_exponent(series, "solve_s_per_newton")
        if exponent is not None:
            lines.append(f"{solver}: solve time per Newton iteration grows as N^{exponent:.2f} over "
                         f"{ok[0]['dofs']}-{ok[-1]['dofs']} DOFs ({ok[-1]['dofs'] / ok[0]['dofs']:.1f}x); peak memory as "
                         f"N^{fitted_exponent(series, 'peak_rss_mib_all_ranks'):.2f}; KSP its/Newton "
                         + ", ".join(f"{r['ksp_per_newton']:.0f}" for r in ok) + ".")
        failed = [r for r in series if r["status"] != "ok"]
        if failed:
            lines.append(f"{solver}: failed at " + ", ".join(f"h = {r['mesh_size']} ({r['reason']})" for r in failed) + ".")
    pair = [next((r for r in records if r["solver"] == "gmres-pmg" and r["ranks"] == n and r["mesh_size"] == ranks_size
                  and r["status"] == "ok"), None) for n in (1, 2)]
    if all(pair):
        one, two = pair
        lines.append(
            f"Assembly on 1 vs 2 ranks, h = {ranks_size} R_I ({one['dofs']} DOFs): residual {one['residual_ms']:.0f} vs "
            f"{two['residual_ms']:.0f} ms ({one['residual_ms'] / two['residual_ms']:.2f}x), Jacobian "
            f"{one['jacobian_ms']:.0f} vs {two['jacobian_ms']:.0f} ms ({one['jacobian_ms'] / two['jacobian_ms']:.2f}x); "
            f"linear solve per Newton iteration {one['solve_s_per_newton']:.2f} vs {two['solve_s_per_newton']:.2f} s "
            f"({one['solve_s_per_newton'] / two['solve_s_per_newton']:.2f}x).")
    return lines


ASSEMBLY_COLUMNS = ["ranks", "h/R_I", "DOFs", "R asm ms (median)", "R asm ms (fastest)", "J asm ms (median)",
                    "J asm ms (fastest)", "peak MiB", "wall s", "load", "status"]


def assembly_rows(records: list[dict]) -> list[list[str]]:
    return [[str(r["ranks"]), f"{r['mesh_size']:.3g}", _fmt(r.get("dofs"), "d"), _fmt(r.get("residual_ms_median"), ".0f"),
             _fmt(r.get("residual_ms_min"), ".0f"), _fmt(r.get("jacobian_ms_median"), ".0f"),
             _fmt(r.get("jacobian_ms_min"), ".0f"), _fmt(r.get("peak_rss_mib_all_ranks"), ".0f"), f"{r['wall_s']:.0f}",
             "{:.1f}-{:.1f}".format(*r["load_average_1min"]), "ok" if r["status"] == "ok" else "FAILED: " + r["reason"]]
            for r in records]


def assembly_summary(records: list[dict]) -> list[str]:
    """1-rank / 2-rank ratios of the assembly times, each pair of consecutive runs on its own."""
    lines = []
    for one, two in zip(records[::2], records[1::2]):
        if one["status"] == two["status"] == "ok":
            lines.append(", ".join(
                f"{name} {one[f'{name}_ms_{stat}'] / two[f'{name}_ms_{stat}']:.2f}x ({stat})"
                for name in ("residual", "jacobian") for stat in ("median", "min")) + f", {one['dofs']} DOFs")
    return ["1-rank / 2-rank assembly time, per pair of runs: " + "; ".join(lines)] if lines else []


def main_assembly(args) -> int:
    """The 1-rank vs 2-rank assembly comparison at one mesh: runs 1, 2, 1, 2 ranks; writes ``scaling_assembly``."""
    configs = [{"mode": "assembly", "solver": "mumps", "mesh_size": args.assembly_size, "ranks": n} for n in (1, 2, 1, 2)]
    print(f"Assembly on 1 and 2 ranks, h = {args.assembly_size} R_I, load average {os.getloadavg()[0]:.1f}", flush=True)
    records = []
    for cfg in configs:
        rec = run_config(cfg, args.timeout, args.memory_limit_gib * 2**30)
        records.append(rec)
        print(f"  {cfg['ranks']} rank(s): {rec['status']} in {rec['wall_s']:.0f} s", flush=True)
    rows, summary = assembly_rows(records), assembly_summary(records)
    print("\n" + "\n".join("  ".join(row) for row in [ASSEMBLY_COLUMNS, *rows]) + "\n\n" + "\n".join(summary))
    note = (f"Residual and Jacobian assembly of the inflation scene at h = {args.assembly_size} R_I, u = 0, full load, "
            f"{ASSEMBLY_REPEATS} calls each per run (slowest rank, barrier before each call); runs in the order 1, 2, 1, "
            f"2 ranks, each a fresh subprocess (mpirun -n 2 for 2 ranks).")
    from workbench.core.outputs import to_json, write_atomic
    md = ["# Assembly on 1 and 2 ranks", "", f"Generated by `benchmarks/scaling.py --assembly-size {args.assembly_size}` on "
          f"{time.strftime('%Y-%m-%d %H:%M:%S')}; {os.cpu_count()} cores.", "",
          "\n".join(["| " + " | ".join(ASSEMBLY_COLUMNS) + " |", "|" + "---|" * len(ASSEMBLY_COLUMNS)]
                    + ["| " + " | ".join(row) + " |" for row in rows]), ""] + [f"- {line}" for line in summary + [note]]
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    write_atomic(OUT_DIR / "scaling_assembly.md", "\n".join(md) + "\n")
    write_atomic(OUT_DIR / "scaling_assembly.json", to_json({"summary": summary, "note": note, "runs": records}))
    return 0


def main_parent(args) -> int:
    sizes = [float(s) for s in args.sizes.split(",")]
    memory_limit = args.memory_limit_gib * 2**30
    configs = [{"solver": solver, "mesh_size": h, "ranks": 1} for h in sizes for solver in args.solvers.split(",")]
    if args.ranks_size and args.ranks_size not in sizes:
        configs.append({"solver": "gmres-pmg", "mesh_size": args.ranks_size, "ranks": 1})
    if args.ranks_size:
        configs.append({"solver": "gmres-pmg", "mesh_size": args.ranks_size, "ranks": 2})
    print(f"Scaling benchmark: {SCENE.relative_to(ROOT)}, {len(configs)} runs, {os.cpu_count()} cores, "
          f"memory limit {args.memory_limit_gib} GiB, load average {os.getloadavg()[0]:.1f}", flush=True)
    start = time.perf_counter()
    records, skip = [], set()
    for cfg in configs:
        if cfg["solver"] in skip and cfg["ranks"] == 1:
            records.append({**cfg, "status": "skipped", "reason": "at a smaller size this solver failed or used over half the memory limit",
                            "wall_s": 0.0, "peak_tree_mib_polled": 0.0, "load_average_1min": [os.getloadavg()[0]] * 2})
            continue
        print(f"  {cfg['solver']} h = {cfg['mesh_size']} on {cfg['ranks']} rank(s) ...", end=" ", flush=True)
        rec = run_config(cfg, args.timeout, memory_limit)
        records.append(rec)
        print(f"{rec['status']} in {rec['wall_s']:.0f} s" + (f", {rec['dofs']} DOFs, {rec['solve_s_per_newton']:.2f} s/Newton, "
              f"{rec['peak_rss_mib_all_ranks']:.0f} MiB" if rec["status"] == "ok" else f": {rec['reason']}"), flush=True)
        if rec["status"] != "ok" or rec["peak_tree_mib_polled"] * 2**20 > memory_limit / 2:
            skip.add(cfg["solver"])
        write_results(records, args, time.perf_counter() - start, final=False)
    write_results(records, args, time.perf_counter() - start, final=True)
    return 0


def write_results(records: list[dict], args, total: float, final: bool) -> None:
    """The table and summary (printed when ``final``) into scaling.md/.json; rewritten after every run."""
    rows = table_rows(records)
    summary = summary_lines(records, args.ranks_size)
    import dolfinx
    from petsc4py import PETSc
    versions = f"DOLFINx {dolfinx.__version__}, PETSc {'.'.join(map(str, PETSc.Sys.getVersion()))}"
    if final:
        print("\n" + text_table(rows) + "\n")
        for line in summary + ["Notes:"] + [f"  - {n}" for n in NOTES]:
            print(line)
        print(f"Total benchmark wall time: {total:.0f} s")
    from workbench.core.outputs import to_json, write_atomic
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    md = ["# Scaling benchmark", "", f"{versions}; {os.cpu_count()} cores ({platform.node()}); total wall time "
          f"{total:.0f} s{'' if final else ' so far (incomplete: the run was still going)'}; generated by `benchmarks/scaling.py` on {time.strftime('%Y-%m-%d %H:%M:%S')}.", "",
          markdown_table(rows), ""] + [f"- {line}" for line in summary] + ["", "## Notes", ""] + [f"- {n}" for n in NOTES]
    write_atomic(OUT_DIR / "scaling.md", "\n".join(md) + "\n")
    write_atomic(OUT_DIR / "scaling.json", to_json({"versions": versions, "cores": os.cpu_count(), "total_wall_s": total,
                                                    "summary": summary, "notes": NOTES, "runs": records}))
    if final:
        print(f"wrote {(OUT_DIR / 'scaling.md').relative_to(ROOT)} and {(OUT_DIR / 'scaling.json').relative_to(ROOT)}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", metavar="CONFIG_JSON", help="run one configuration (internal: used by the parent)")
    parser.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)), help="mesh sizes, units of R_I")
    parser.add_argument("--solvers", default=",".join(SOLVERS), help="solver.linear_solver values, comma-separated")
    parser.add_argument("--ranks-size", type=float, default=DEFAULT_RANKS_SIZE,
                        help="mesh size (R_I) of an extra 2-rank gmres-pmg inflation (and its 1-rank twin); 0 skips it")
    parser.add_argument("--assembly-size", type=float, default=0.0,
                        help="instead of the series: time assembly alone on 1 and 2 ranks at this mesh size (R_I)")
    parser.add_argument("--memory-limit-gib", type=float, default=10.0, help="kill a run whose process tree exceeds this")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds allowed per run")
    args = parser.parse_args()
    if args.one:
        cfg = json.loads(args.one)
        record = run_assembly(cfg) if cfg.get("mode") == "assembly" else run_one(cfg)
        from mpi4py import MPI
        if MPI.COMM_WORLD.rank == 0:
            print(RESULT_TAG + json.dumps(record, default=float), flush=True)
        return 0
    return main_assembly(args) if args.assembly_size else main_parent(args)


if __name__ == "__main__":
    sys.exit(main())
