"""Benchmark: the workbench against the DOLFINx 0.5 tutorial's way of solving the same inflation.

Run from the repository root:

    .venv/bin/python benchmarks/baseline.py                     # the mesh ladder
    .venv/bin/python benchmarks/baseline.py --mesh-sizes 0,5e-8

The baseline is the inflation of ``runs/inflation.toml`` written the way a
reader of the DOLFINx 0.5 tutorial's hyperelasticity chapter would write it:
``dolfinx.fem.petsc.NonlinearProblem`` and ``dolfinx.nls.petsc.NewtonSolver``
with the tutorial's settings (convergence criterion "incremental", atol =
rtol = 1e-8, and no KSP options: NewtonSolver's own preonly + LU, which
here is MUMPS with its default, automatic ordering; the table says what PETSc
reports it used), UFL's automatic quadrature degree, and the
machine's default BLAS: Debian's reference BLAS, which is what a fresh
machine without ``libopenblas0-pthread`` has (selected here for that process
alone through LD_LIBRARY_PATH; the BLAS column shows what it mapped). It
solves the same energy (forms.material.NeoHookean), the same follower
pressure (forms.loads.FollowerPressure), on the same mesh
(geometry.shell via workbench.fem.problem.mesh_shell) with the same
symmetry conditions and the same 10 equal load steps (the tutorial's loop:
no cutback, a failed step ends the run). The tutorial's own file sets
quadrature degree 4; the "tutorial-q4" row (first mesh of the ladder only,
to keep the run short) is that variant, which splits the gain into
quadrature and the rest.

The workbench rows are ``benchmarks/inflation.py``'s default configuration
(octant, P2, q4, MUMPS, OpenBLAS) on the same mesh, run by that script.
Every configuration runs in its own subprocess with a cold form cache; the
ladder goes to finer meshes until the baseline fails (time or memory limit,
or Newton), so the last baseline that finished is the largest mesh it can
solve. Accuracy: each solution's mean inner radial displacement against the
1D nonlinear solution (workbench.references.radial). The table is printed
and written to ``results/benchmarks/baseline.md`` and ``baseline.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import inflation as bench  # noqa: E402  (benchmarks/inflation.py: the workbench rows and the shared driver)

ROOT = bench.ROOT
OUT_DIR = bench.OUT_DIR
DEFAULT_MESH_SIZES = (0.0, 5e-8, 3.5e-8, 2.5e-8)  # m; 0: the scene's automatic size (0.08 R_I)
CPU_LIMIT_S = 600.0  # CPU s per configuration: "can solve" means within 10 CPU minutes (load-independent)
DEFAULT_TIMEOUT = 1500.0  # wall s per configuration, a backstop on a loaded machine
MEMORY_LIMIT_MIB = 4096.0  # per process, the machine's share for one engineer
TUTORIAL_SETTINGS = {"atol": 1e-8, "rtol": 1e-8, "convergence_criterion": "incremental"}


def _baseline_config(kind: str, mesh_size: float) -> dict:
    """A baseline configuration: "baseline" (automatic quadrature) or "tutorial-q4"; reference BLAS."""
    quadrature = "auto" if kind == "baseline" else 4
    return {**bench._config(f"{kind}-h{mesh_size:g}", quadrature=quadrature, mesh_size=mesh_size,
                            blas="reference"), "kind": kind, "linear_solver": "newtonsolver-lu"}


def _workbench_config(mesh_size: float) -> dict:
    return {**bench._config(f"workbench-h{mesh_size:g}", mesh_size=mesh_size), "kind": "workbench"}


# -------------------------------------------------------------- child: one run

class _Progress:
    """After every load step, how far the run got (read by the parent if it kills the run)."""

    def __init__(self, path: str | None, record: dict):
        self.path, self.record = path, record

    def write(self, steps: int, factor: float, iterations: int) -> None:
        if not self.path:
            return
        keep = {k: self.record[k] for k in bench._PROGRESS_KEYS if k in self.record}
        snapshot = {**keep, "load_steps": steps, "load_factor_reached": factor, "newton_iterations": iterations,
                    "ksp_iterations": iterations, "last_ksp_iterations": 1, "last_ksp_reason": "preonly LU",
                    "peak_rss_mib": bench._peak_rss_mib(), "cpu_s": bench._cpu_seconds()}
        with open(f"{self.path}.tmp", "w") as handle:
            json.dump(snapshot, handle, default=float)
        os.replace(f"{self.path}.tmp", self.path)


def run_baseline(cfg: dict) -> dict:
    """The tutorial-style solve of one configuration in this (fresh) process; the measured record."""
    wall_start = time.perf_counter()
    os.environ["XDG_CACHE_HOME"] = cfg["cache_dir"]
    import ufl
    from mpi4py import MPI
    from petsc4py import PETSc

    from forms import FormContext, residual
    from forms.loads import FollowerPressure
    from forms.material import NeoHookean
    from workbench.core.model import resolve
    from workbench.core.scene import load_scene
    from workbench.fem import compat
    from workbench.fem.discretisation import discretise
    from workbench.fem.measures import Measures
    from workbench.fem.problem import mesh_shell
    from workbench.references import radial

    record = {**cfg, "status": "ok", "reason": "", "ranks": MPI.COMM_WORLD.size,
              "import_s": time.perf_counter() - wall_start}
    PETSc.Log.begin()
    scene = load_scene(bench.SCENE, bench._scene_overrides({**cfg, "linear_solver": "mumps"}))
    reference = radial.nonlinear_inflation(scene.pressure_ratio, scene.outer_ratio, scene.material.poisson_ratio)
    record.update(reference_inner_displacement=reference.inner_displacement, pressure_ratio=scene.pressure_ratio,
                  load_steps_planned=scene.study.load_steps)
    progress = _Progress(cfg.get("progress_file"), record)

    start = time.perf_counter()
    shell = mesh_shell(resolve(scene).geometry, MPI.COMM_WORLD)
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
    progress.write(0, 0.0, 0)
    ramp_start = time.perf_counter()
    iterations = []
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
        progress.write(n, n / steps, sum(iterations))
    record["ramp_s"] = time.perf_counter() - ramp_start
    record["newton_iterations"] = sum(iterations)
    record["iterations_per_step"] = iterations
    record["lu_package"] = _linear_solver_description(solver.krylov_solver, cfg["cache_dir"])
    if iterations and solver.krylov_solver.getPC().getFactorSolverType() == "mumps":
        record["mumps"] = bench.mumps_statistics(solver.krylov_solver)
    if record["status"] == "ok":
        start = time.perf_counter()
        final = Measures(disc).evaluate()
        record["measures_s"] = time.perf_counter() - start
        record["inner_displacement"] = final.inner_radial_displacement
        record["relative_error"] = abs(final.inner_radial_displacement - reference.inner_displacement) / abs(
            reference.inner_displacement)
    record["petsc_events_s"] = {name: PETSc.Log.Event(name).getPerfInfo()["time"]
                                for name in ("KSPSolve", "PCSetUp", *bench.LU_EVENTS)}
    if cfg["quadrature"] == "auto":
        record["automatic_quadrature"] = bench._estimated_degrees(form, disc.u)
    record["peak_rss_mib"] = bench._peak_rss_mib()
    record["cpu_s"] = bench._cpu_seconds()
    record["loaded_blas"] = bench._loaded_blas()
    return record


def _linear_solver_description(ksp, scratch: str) -> str:
    """KSP and PC type, factor package and matrix ordering, as PETSc's own view of the KSP states them."""
    path = os.path.join(scratch, "ksp_view.txt")
    from petsc4py import PETSc

    viewer = PETSc.Viewer().createASCII(path)
    ksp.view(viewer)
    viewer.destroy()
    with open(path) as handle:
        view = handle.read()
    ordering = next((line.split(":", 1)[1].strip() for line in view.splitlines() if "matrix ordering" in line), "?")
    pc = ksp.getPC()
    package = pc.getFactorSolverType() if pc.getType() in ("lu", "cholesky") else "-"
    return f"{ksp.getType()} + {pc.getType()} ({package}, {ordering} ordering)"


# ------------------------------------------------------------ parent: driver

def run(cfg: dict, timeout: float, cpu_limit: float) -> dict:
    script = Path(__file__).resolve() if cfg["kind"] != "workbench" else Path(bench.__file__).resolve()
    return bench.run_config(cfg, timeout, script=script, memory_limit_mib=MEMORY_LIMIT_MIB, cpu_limit_s=cpu_limit)


def _ramp_s(r: dict) -> float | None:
    """The load stepping alone (solver set-up and JIT excluded)."""
    if "ramp_s" in r:
        return r["ramp_s"]
    t = r.get("timings")
    return None if not t or r.get("study_s") is None else r["study_s"] - t["compile"] - r.get("measures_compile_s", 0.0)


def _lu_s(r: dict) -> float | None:
    """Factorisations and triangular solves over the run (PETSc's leaf events, so the same count for SNES and NewtonSolver)."""
    events = r.get("petsc_events_s") or {}
    return sum(events[name] for name in bench.LU_EVENTS) if all(name in events for name in bench.LU_EVENTS) else None


def _jit_s(r: dict) -> float | None:
    return r.get("jit_s", (r.get("timings") or {}).get("compile"))


def _solver_label(r: dict) -> str:
    if not r.get("lu_package"):
        return bench.linear_solver_label(r)
    used = (r.get("mumps") or {}).get("ordering_used")
    return r["lu_package"] + (f", MUMPS used {used}" if used else "")


def _quad_label(r: dict) -> str:
    if r["quadrature"] != "auto":
        return f"q{r['quadrature']}"
    a = (r.get("automatic_quadrature") or {}).get("jacobian")
    return f"auto (J: {a['cell']['degree']}/{a.get('exterior_facet', {}).get('degree', '-')})" if a else "auto"


COLUMNS = ["configuration", "h/R_I", "DOFs", "linear solver", "BLAS", "quad", "Newton its", "JIT s", "LU s",
           "load steps s", "wall s", "cpu s", "peak MiB", "rel. error", "baseline/this", "load", "status"]


def table_rows(records: list[dict]) -> list[list[str]]:
    rows = []
    for r in records:
        base = next((b for b in records if b["kind"] == "baseline" and b["mesh_size_m"] == r["mesh_size_m"]), None)
        ratio = base["wall_s"] / r["wall_s"] if base is not None and bench._ok(base) and bench._ok(r) else None
        its = r.get("newton_iterations_converged_steps", r.get("newton_iterations"))
        rows.append([
            r["name"], bench._fmt(r.get("mesh_size_R_I"), ".3g"), bench._fmt(r.get("dofs"), "d"), _solver_label(r),
            bench.blas_label(r.get("loaded_blas")), _quad_label(r), bench._fmt(its, "d"),
            bench._fmt(_jit_s(r), ".1f"), bench._fmt(_lu_s(r), ".1f"),
            bench._fmt(_ramp_s(r), ".1f"), bench._fmt(r.get("wall_s"), ".1f"), bench._fmt(r.get("cpu_s"), ".1f"),
            bench._fmt(r.get("peak_rss_mib"), ".0f"),
            bench._fmt(r.get("relative_error"), ".2e"), bench._fmt(ratio, ".1f"),
            "{:.1f}-{:.1f}".format(*r["load_average_1min"]),
            "ok" if r["status"] == "ok" else "FAILED: " + r["reason"],
        ])
    return rows


NOTES = [
    "Each row is one subprocess with a cold form cache; wall s is its whole life as the parent saw it (imports, "
    "mesh, JIT, 10 load steps, measures); load steps s is the load stepping alone; JIT s the Newton forms' "
    "compilation; LU s: PETSc's MatLUFactorSym + MatLUFactorNum + MatSolve events over the run (the "
    "factorisations and triangular solves, the same leaf events for both solvers).",
    "baseline/this: the baseline's wall s on the same mesh divided by this row's, both measured in this run. "
    "cpu s: user + system CPU time of the process (OpenBLAS's threads can make it exceed wall s); on a shared "
    "machine it is the steadier measure, as wall s includes the time other processes held the cores.",
    "Newton its: Newton iterations over the 10 load steps. baseline: dolfinx.nls.petsc.NewtonSolver with the "
    "tutorial's atol = rtol = 1e-8 on the increment ('incremental'); workbench: SNES with rtol 1e-9, atol 1e-11 on "
    "the residual.",
    "rel. error: |u_r - u_r,1D| / |u_r,1D| of the mean inner radial displacement (measured at q4 on every row) "
    "against workbench.references.radial.nonlinear_inflation.",
    f"Limits per process: {CPU_LIMIT_S:.0f} CPU s, {MEMORY_LIMIT_MIB:.0f} MiB resident and a {DEFAULT_TIMEOUT:.0f} s "
    "wall backstop (killed past any); the ladder stops after the first mesh the baseline fails on.",
]


def summary(records: list[dict]) -> list[str]:
    """The ratios at each mesh, and at the largest mesh the baseline solved, from the records only."""
    lines = []
    sizes = sorted({r["mesh_size_m"] for r in records}, key=lambda h: h or 1.0, reverse=True)
    largest = None
    for h in sizes:
        rows = {r["kind"]: r for r in records if r["mesh_size_m"] == h}
        base, wb, q4 = rows.get("baseline"), rows.get("workbench"), rows.get("tutorial-q4")
        if bench._ok(base) and bench._ok(wb):
            largest = (base, wb, q4)
            text = (f"{wb['dofs']} DOFs: baseline {base['wall_s']:.1f} s (error {base['relative_error']:.2e}), "
                    f"workbench {wb['wall_s']:.1f} s (error {wb['relative_error']:.2e}): {base['wall_s'] / wb['wall_s']:.1f}x "
                    f"faster whole run, {_ramp_s(base) / _ramp_s(wb):.1f}x on the load steps alone, "
                    f"{base['cpu_s'] / wb['cpu_s']:.1f}x in CPU time")
            if bench._ok(q4):
                text += (f"; the tutorial's own q4 with its LU takes {q4['wall_s']:.1f} s "
                         f"({q4['wall_s'] / wb['wall_s']:.1f}x the workbench)")
            lines.append(text + ".")
        elif base is not None and not bench._ok(base):
            lines.append(f"h = {h:g} m ({base.get('dofs', '?')} DOFs): the baseline failed: {base['reason']}.")
    if largest:
        base, wb, _ = largest
        worse = max(base["relative_error"], wb["relative_error"])
        lines.append(
            f"At the largest mesh the baseline solved ({wb['dofs']} DOFs) the workbench is "
            f"{base['wall_s'] / wb['wall_s']:.1f}x faster in wall time ({base['cpu_s'] / wb['cpu_s']:.1f}x in CPU time) "
            f"at equal accuracy (both errors at most {worse:.2e}; "
            f"they differ by {abs(base['relative_error'] - wb['relative_error']):.1e}).")
    return lines


def write_results(records: list[dict], total: float, complete: bool) -> tuple[list[list[str]], list[str], list[str]]:
    """The table, ratios and BLAS note, written to results/benchmarks/ (after every configuration, so a run cut
    short keeps what it measured; ``complete`` says whether the ladder finished)."""
    import dolfinx

    from workbench.core.outputs import to_json, write_atomic

    rows, lines = table_rows(records), summary(records)
    blas = bench.blas_note(next((r.get("loaded_blas") for r in records if r.get("loaded_blas")), []))
    md = ["# Baseline benchmark", "",
          f"Scene `{bench.SCENE.relative_to(ROOT)}`; DOLFINx {dolfinx.__version__}, Python {platform.python_version()}; "
          f"{os.cpu_count()} cores; serial; {'total' if complete else 'INCOMPLETE run, so far'} {total:.1f} s; "
          f"generated by `benchmarks/baseline.py` on {time.strftime('%Y-%m-%d %H:%M:%S')}.", "",
          bench.markdown_table(rows, COLUMNS), "", "## Notes", ""]
    md += [f"- {n}" for n in NOTES] + ["", "## BLAS", ""] + [f"- {line}" for line in blas]
    md += ["", "## Ratios", ""] + [f"- {line}" for line in lines] + [""]
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    write_atomic(OUT_DIR / "baseline.md", "\n".join(md))
    write_atomic(OUT_DIR / "baseline.json", to_json({"total_wall_s": total, "complete": complete, "notes": NOTES,
                                                     "ratios": lines, "blas": blas, "configurations": records}))
    return rows, lines, blas


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", metavar="CONFIG_JSON", help="run one baseline configuration (internal)")
    parser.add_argument("--mesh-sizes", default=",".join(f"{h:g}" for h in DEFAULT_MESH_SIZES),
                        help="comma-separated geometry.mesh_size values in m, coarse to fine (0: automatic)")
    parser.add_argument("--no-q4", action="store_true", help="leave out the tutorial-q4 row")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="wall seconds allowed per configuration")
    parser.add_argument("--cpu-limit", type=float, default=CPU_LIMIT_S, help="CPU seconds allowed per configuration")
    args = parser.parse_args()
    if args.one:
        record = run_baseline(json.loads(args.one))
        print(bench.RESULT_TAG + json.dumps(record, default=float), flush=True)
        return 0
    try:
        sizes = [float(h) for h in args.mesh_sizes.split(",")]
    except ValueError:
        print(f"--mesh-sizes: not a comma-separated list of numbers: {args.mesh_sizes!r}")
        return 2
    start = time.perf_counter()
    print(f"Baseline benchmark: {bench.SCENE.relative_to(ROOT)}, mesh sizes {sizes} m, serial, {os.cpu_count()} cores, "
          f"1-minute load average at start {os.getloadavg()[0]:.2f}", flush=True)
    records = []
    for h in sizes:
        configs = [_workbench_config(h), _baseline_config("baseline", h)]
        configs += [] if args.no_q4 or h != sizes[0] else [_baseline_config("tutorial-q4", h)]
        for cfg in configs:
            print(f"  running {cfg['name']} ...", end=" ", flush=True)
            rec = run(cfg, args.timeout, args.cpu_limit)
            records.append(rec)
            print(f"{rec['status']} in {rec['wall_s']:.1f} s" + ("" if rec["status"] == "ok" else f": {rec['reason'][:200]}"),
                  flush=True)
            write_results(records, time.perf_counter() - start, complete=False)
        if not bench._ok(next(r for r in reversed(records) if r["kind"] == "baseline")):
            break
    total = time.perf_counter() - start
    rows, lines, blas = write_results(records, total, complete=True)
    print()
    print(bench.text_table(rows, COLUMNS))
    print("\nNotes:")
    for note in NOTES:
        print(f"  - {note}")
    print("BLAS (this parent process):")
    for line in blas:
        print(f"  - {line}")
    print(f"Total benchmark wall time: {total:.1f} s")
    print("\nRatios (from the numbers above):")
    for line in lines:
        print(f"  {line}")
    print(f"\nwrote {(OUT_DIR / 'baseline.md').relative_to(ROOT)} and {(OUT_DIR / 'baseline.json').relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
