"""Benchmark: the workbench against the DOLFINx 0.5 tutorial's way of solving the same inflation.

Run from the repository root:

    .venv/bin/python benchmarks/baseline.py                     # the mesh ladder
    .venv/bin/python benchmarks/baseline.py --mesh-sizes 0,5e-8
    .venv/bin/python benchmarks/baseline.py --smoke             # one coarse mesh: does it still run?

The baseline is the inflation of ``runs/inflation.toml`` written the way a reader of the DOLFINx 0.5
tutorial's hyperelasticity chapter would write it: ``dolfinx.fem.petsc.NonlinearProblem`` and
``dolfinx.nls.petsc.NewtonSolver`` with the tutorial's settings (convergence criterion "incremental",
atol = rtol = 1e-8, and no KSP options: NewtonSolver's own preonly + LU, here MUMPS with its automatic
ordering; the table says what PETSc reports it used), UFL's automatic quadrature degree, and the
machine's default BLAS: Debian's reference BLAS, what a fresh machine without
``libopenblas0-pthread`` has (selected for that process alone through LD_LIBRARY_PATH). It solves the
same energy (forms.material.NeoHookean) and follower pressure (forms.loads.FollowerPressure) on the same
mesh (workbench.fem.problem.mesh_shell) with the same symmetry conditions and the same 10 equal load
steps (the tutorial's loop: no cutback, a failed step ends the run). The tutorial's own file sets
quadrature degree 4; the "tutorial-q4" row (first mesh only) is that variant, which splits the gain
into quadrature and the rest.

The workbench rows are benchmarks/inflation.py's default configuration (octant, P2, q4, MUMPS,
OpenBLAS) on the same mesh, run by that script. Every row is a subprocess with a cold form cache; the
ladder goes to finer meshes until the baseline fails (time, memory or Newton), so its last finished row
is the largest mesh it can solve. Accuracy: the mean inner radial displacement against the 1D nonlinear
solution. The table goes to docs/benchmarks/baseline.md (rewritten after every row), the records to
baseline.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import _harness as harness
import inflation

DEFAULT_MESH_SIZES = (0.0, 5e-8, 3.5e-8, 2.5e-8)  # m; 0: the scene's automatic size (0.08 R_I)
SMOKE_MESH_SIZES = (1.5e-7,)  # coarser meshes have curved cells whose high-degree quadrature points give NaN
CPU_LIMIT_S = 600.0  # CPU s per configuration: "can solve" means within 10 CPU minutes (load-independent)
DEFAULT_TIMEOUT = 1500.0  # wall s per configuration, a backstop on a loaded machine
MEMORY_LIMIT_MIB = 4096.0  # per process, the machine's share for one engineer
TUTORIAL_SETTINGS = {"atol": 1e-8, "rtol": 1e-8, "convergence_criterion": "incremental"}


def baseline_config(kind: str, mesh_size: float) -> dict:
    """A baseline configuration: "baseline" (automatic quadrature) or "tutorial-q4"; reference BLAS."""
    quadrature = "auto" if kind == "baseline" else 4
    return {**inflation.config(f"{kind}-h{mesh_size:g}", quadrature=quadrature, mesh_size=mesh_size, blas="reference"),
            "kind": kind, "linear_solver": "newtonsolver-lu"}


def workbench_config(mesh_size: float) -> dict:
    return {**inflation.config(f"workbench-h{mesh_size:g}", mesh_size=mesh_size), "kind": "workbench"}


# -------------------------------------------------------------- child: one run

def _progress(cfg: dict, record: dict, steps: int, factor: float, iterations: int) -> None:
    """After every load step, how far the run got (read by the parent if it kills the run)."""
    harness.write_progress(cfg.get("progress_file"), {
        **{k: record[k] for k in inflation.PROGRESS_KEYS if k in record}, "load_steps": steps,
        "load_factor_reached": factor, "newton_iterations": iterations, "ksp_iterations": iterations,
        "last_ksp_iterations": 1, "last_ksp_reason": "preonly LU", "peak_rss_mib": harness.peak_rss_mib(),
        "cpu_s": harness.cpu_seconds()})


def run_baseline(cfg: dict) -> dict:
    """The tutorial-style solve of one configuration in this (fresh) process; the measured record."""
    wall_start = time.perf_counter()
    import ufl
    from mpi4py import MPI
    from petsc4py import PETSc

    from forms import FormContext, residual
    from forms.loads import FollowerPressure
    from forms.material import NeoHookean
    from workbench.core.prepare import prepare
    from workbench.fem import compat
    from workbench.fem.discretisation import discretise
    from workbench.fem.measures import Measures
    from workbench.fem.problem import mesh_shell
    from workbench.references import radial

    harness.use_cache_dir(cfg)
    record = {**cfg, "status": "ok", "reason": "", "ranks": MPI.COMM_WORLD.size,
              "import_s": time.perf_counter() - wall_start}
    PETSc.Log.begin()
    prepared = prepare(inflation.SCENE, inflation.scene_overrides({**cfg, "linear_solver": "mumps"}))
    scene = prepared.scene
    reference = radial.nonlinear_inflation(scene.pressure_ratio, scene.outer_ratio, scene.material.poisson_ratio)
    record.update(reference_inner_displacement=reference.inner_displacement, pressure_ratio=scene.pressure_ratio,
                  load_steps_planned=scene.study.load_steps)

    start = time.perf_counter()
    shell = mesh_shell(prepared.model.geometry, MPI.COMM_WORLD)
    record["mesh_s"] = time.perf_counter() - start
    disc = discretise(shell, 2, scene.solver.quadrature_degree)  # the space, the symmetry bcs, q4 measures
    record.update(dofs=disc.dofs, cells=shell.report.cells, mesh_size_R_I=shell.report.mesh_size,
                  elements_through_thickness=shell.report.elements_through_thickness)
    metadata = {} if cfg["quadrature"] == "auto" else {"quadrature_degree": cfg["quadrature"]}
    ctx = FormContext(u=disc.u, v=disc.ctx.v, dx=ufl.Measure("dx", domain=shell.mesh, metadata=metadata),
                      ds=ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags, metadata=metadata),
                      groups=disc.ctx.groups)
    pressure = compat.constant(shell.mesh, 0.0)
    form = residual((NeoHookean(scene.material.beta), FollowerPressure("inner", pressure)), ctx)

    study_start = time.perf_counter()
    _, solver = compat.tutorial_newton(form, disc.u, disc.bcs)
    record["jit_s"] = time.perf_counter() - study_start
    for name, value in TUTORIAL_SETTINGS.items():
        setattr(solver, name, value)
    _progress(cfg, record, 0, 0.0, 0)
    ramp_start = time.perf_counter()
    iterations: list[int] = []
    steps = scene.study.load_steps
    for n in range(1, steps + 1):
        pressure.value = n / steps * scene.pressure_ratio
        try:
            its, converged = solver.solve(disc.u)
        except RuntimeError as error:  # NewtonSolver raises when it does not converge
            its, converged = solver.max_it, False
            record["reason"] = f"load step {n} of {steps} (p/mu = {float(pressure.value):.3g}): {error}"
        if not converged:
            record["status"] = "failed"
            record["reason"] = record["reason"] or f"load step {n}: NewtonSolver did not converge"
            break
        iterations.append(its)
        _progress(cfg, record, n, n / steps, sum(iterations))
    record.update(ramp_s=time.perf_counter() - ramp_start, newton_iterations=sum(iterations),
                  iterations_per_step=iterations, lu_package=_linear_solver_description(solver.krylov_solver))
    if iterations and solver.krylov_solver.getPC().getFactorSolverType() == "mumps":
        record["mumps"] = harness.mumps_statistics(solver.krylov_solver)
    if record["status"] == "ok":
        start = time.perf_counter()
        inner = Measures(disc).evaluate().inner_radial_displacement
        record.update(measures_s=time.perf_counter() - start, inner_displacement=inner,
                      relative_error=abs(inner - reference.inner_displacement) / abs(reference.inner_displacement))
    record["petsc_events_s"] = harness.petsc_event_seconds(("KSPSolve", "PCSetUp", *harness.LU_EVENTS))
    if cfg["quadrature"] == "auto":
        record["automatic_quadrature"] = harness.estimated_quadrature(form, disc.u)
    record.update(peak_rss_mib=harness.peak_rss_mib(), cpu_s=harness.cpu_seconds(), loaded_blas=harness.loaded_blas())
    return record


def _linear_solver_description(ksp) -> str:
    """KSP and PC type, factor package and matrix ordering, as PETSc's own view of the KSP states them."""
    from petsc4py import PETSc

    with tempfile.TemporaryDirectory() as scratch:
        path = os.path.join(scratch, "ksp_view.txt")
        viewer = PETSc.Viewer().createASCII(path)
        ksp.view(viewer)
        viewer.destroy()
        with open(path) as handle:
            view = handle.read()
    ordering = next((line.split(":", 1)[1].strip() for line in view.splitlines() if "matrix ordering" in line), "?")
    pc = ksp.getPC()
    package = pc.getFactorSolverType() if pc.getType() in ("lu", "cholesky") else "-"
    return f"{ksp.getType()} + {pc.getType()} ({package}, {ordering} ordering)"


# ------------------------------------------------------------ parent: the table

def run(cfg: dict, timeout: float, cpu_limit: float, smoke: bool) -> dict:
    script = Path(inflation.__file__ if cfg["kind"] == "workbench" else __file__).resolve()
    record = harness.run_child(script, cfg, timeout, cold_cache=not smoke, reference_blas=cfg["blas"] == "reference",
                               memory_limit_mib=MEMORY_LIMIT_MIB, cpu_limit_s=cpu_limit)
    inflation.describe_partial(record)
    return record


def _ramp_s(r: dict) -> float | None:
    """The load stepping alone (solver set-up and JIT excluded)."""
    if "ramp_s" in r:
        return r["ramp_s"]
    t = r.get("timings")
    return None if not t or r.get("study_s") is None else r["study_s"] - t["compile"] - r.get("measures_compile_s", 0.0)


def _lu_s(r: dict) -> float | None:
    """Factorisations and triangular solves over the run (PETSc's leaf events, the same for SNES and NewtonSolver)."""
    events = r.get("petsc_events_s") or {}
    return sum(events[name] for name in harness.LU_EVENTS) if all(name in events for name in harness.LU_EVENTS) else None


def _solver_label(r: dict) -> str:
    if not r.get("lu_package"):
        return inflation.linear_solver_label(r)
    used = (r.get("mumps") or {}).get("ordering_used")
    return r["lu_package"] + (f", MUMPS used {used}" if used else "")


COLUMNS = ["configuration", "h/R_I", "DOFs", "linear solver", "BLAS", "quad", "Newton its", "JIT s", "LU s",
           "load steps s", "wall s", "cpu s", "peak MiB", "rel. error", "baseline/this wall", "baseline/this cpu",
           "load", "status"]


def table_rows(records: list[dict]) -> list[list[str]]:
    fmt, rows = harness.fmt, []
    for r in records:
        base = next((b for b in records if b["kind"] == "baseline" and b["mesh_size_m"] == r["mesh_size_m"]), None)
        both = base is not None and base["status"] == r["status"] == "ok"
        rows.append([
            r["name"], fmt(r.get("mesh_size_R_I"), ".3g"), fmt(r.get("dofs"), "d"), _solver_label(r),
            harness.blas_label(r.get("loaded_blas")), inflation.quadrature_label(r),
            fmt(r.get("newton_iterations_converged_steps", r.get("newton_iterations")), "d"),
            fmt(r.get("jit_s", (r.get("timings") or {}).get("compile")), ".1f"), fmt(_lu_s(r), ".1f"),
            fmt(_ramp_s(r), ".1f"), fmt(r.get("wall_s"), ".1f"), fmt(r.get("cpu_s"), ".1f"),
            fmt(r.get("peak_rss_mib"), ".0f"), fmt(r.get("relative_error"), ".2e"),
            fmt(base["wall_s"] / r["wall_s"] if both else None, ".1f"),
            fmt(base["cpu_s"] / r["cpu_s"] if both else None, ".1f"),
            "{:.1f}-{:.1f}".format(*r["load_average_1min"]), "ok" if r["status"] == "ok" else "FAILED: " + r["reason"]])
    return rows


NOTES = [
    "Each row is one subprocess with a cold form cache (--smoke: the warm cache); wall s is its whole life as the "
    "parent saw it (imports, mesh, JIT, 10 load steps, measures); load steps s is the load stepping alone; JIT s "
    "the Newton forms' compilation; LU s: PETSc's MatLUFactorSym + MatLUFactorNum + MatSolve events over the run.",
    "baseline/this: the baseline's wall (CPU) seconds on the same mesh over this row's, both measured in this run. "
    "cpu s: user + system CPU time of the process (OpenBLAS's threads can make it exceed wall s); on a shared "
    "machine it is the steadier measure.",
    "Newton its: Newton iterations over the 10 load steps. baseline: dolfinx.nls.petsc.NewtonSolver with the "
    "tutorial's atol = rtol = 1e-8 on the increment ('incremental'); workbench: SNES with rtol 1e-9, atol 1e-11 on "
    "the residual.",
    "rel. error: |u_r - u_r,1D| / |u_r,1D| of the mean inner radial displacement (measured at q4 on every row) "
    "against workbench.references.radial.nonlinear_inflation.",
    f"Limits per process: {CPU_LIMIT_S:.0f} CPU s, {MEMORY_LIMIT_MIB:.0f} MiB resident and a {DEFAULT_TIMEOUT:.0f} s "
    "wall backstop (killed past any); the ladder stops after the first mesh the baseline fails on.",
]


def write_results(args, records: list[dict], total: float, complete: bool) -> Path:
    """The table, notes and BLAS note (rewritten after every row, so a run cut short keeps what it measured)."""
    blas = harness.blas_note(next((r["loaded_blas"] for r in records if r.get("loaded_blas")), []))
    return harness.write_tables(harness.out_dir(args), "baseline", "Baseline benchmark: the DOLFINx tutorial's way",
                                [("", COLUMNS, table_rows(records))], {"Notes": NOTES, "BLAS": blas},
                                {"scene": str(inflation.SCENE.relative_to(harness.ROOT)), "blas": blas,
                                 "configurations": records}, total_s=total, complete=complete)


def main() -> int:
    parser = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0]))
    parser.add_argument("--one", metavar="CONFIG_JSON", help="run one baseline configuration (internal)")
    parser.add_argument("--mesh-sizes", help="comma-separated geometry.mesh_size values in m, coarse to fine "
                                             f"(0: automatic; default {','.join(f'{h:g}' for h in DEFAULT_MESH_SIZES)})")
    parser.add_argument("--no-q4", action="store_true", help="leave out the tutorial-q4 row")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="wall seconds allowed per configuration")
    parser.add_argument("--cpu-limit", type=float, default=CPU_LIMIT_S, help="CPU seconds allowed per configuration")
    args = parser.parse_args()
    if args.one:
        import json

        harness.emit(run_baseline(json.loads(args.one)))
        return 0
    try:
        sizes = [float(h) for h in args.mesh_sizes.split(",")] if args.mesh_sizes else \
            list(SMOKE_MESH_SIZES if args.smoke else DEFAULT_MESH_SIZES)
    except ValueError:
        print(f"--mesh-sizes: not a comma-separated list of numbers: {args.mesh_sizes!r}")
        return 2
    start = time.perf_counter()
    print(f"Baseline benchmark: {inflation.SCENE.relative_to(harness.ROOT)}, mesh sizes {sizes} m, serial, "
          f"{os.cpu_count()} cores, 1-minute load average {harness.load_average():.2f}", flush=True)
    records: list[dict] = []
    for h in sizes:
        configs = [workbench_config(h), baseline_config("baseline", h)]
        configs += [] if args.no_q4 or args.smoke or h != sizes[0] else [baseline_config("tutorial-q4", h)]
        for cfg in configs:
            print(f"  running {cfg['name']} ...", end=" ", flush=True)
            records.append(run(cfg, args.timeout, args.cpu_limit, args.smoke))
            rec = records[-1]
            print(f"{rec['status']} in {rec['wall_s']:.1f} s" + ("" if rec["status"] == "ok" else f": {rec['reason'][:200]}"),
                  flush=True)
            write_results(args, records, time.perf_counter() - start, complete=False)
        if next(r for r in reversed(records) if r["kind"] == "baseline")["status"] != "ok":
            break
    path = write_results(args, records, time.perf_counter() - start, complete=True)
    print("\n" + harness.text_table(COLUMNS, table_rows(records)) + f"\n\nwrote {path} and its .json")
    return 1 if args.smoke and any(r["status"] != "ok" for r in records) else 0


if __name__ == "__main__":
    sys.exit(main())
