"""Benchmark of the inflation study: sector, element, linear solver, quadrature, BLAS, MUMPS ordering.

Run from the repository root:

    .venv/bin/python benchmarks/inflation.py            # all configurations
    .venv/bin/python benchmarks/inflation.py --only p2-q4-mumps,p1-q4-mumps
    .venv/bin/python benchmarks/inflation.py --smoke    # one tiny configuration: does it still run?

Every configuration runs runs/inflation.toml in a fresh subprocess of this script
(``--one CONFIG_JSON``, benchmarks/_harness.py) with an empty FFCx/DOLFINx cache, so its peak
memory and JIT time (a cold compile) are its own. The table goes to docs/benchmarks/inflation.md,
the records to inflation.json. A configuration that fails (e.g. GMRES+GAMG not converging) is
recorded with its reason instead of stopping the run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import _harness as harness

SCENE = harness.ROOT / "runs" / "inflation.toml"
DEFAULT_TIMEOUT = 240.0  # s per configuration
#: The MUMPS orderings compared (on the octant at h = 0.05 R_I, where the factorisation dominates a Newton iteration).
ORDERINGS_MEASURED = ("amf", "amd", "qamd", "pord", "auto")
#: What a child writes to its progress file, besides the monitor's snapshot (run_child reports it if killed).
PROGRESS_KEYS = ("dofs", "cells", "mesh_size_R_I", "elements_through_thickness", "mesh_s", "measures_compile_s",
                 "reference_inner_displacement", "ranks", "pressure_ratio", "load_steps_planned")


def config(name: str, *, sector: str = "octant", degree: int = 2, solver: str = "mumps", quadrature: int | str = 4,
           mesh_size: float = 0.0, timeout: float | None = None, ordering: str | None = None, blas: str = "default",
           refactor_every: int | None = None) -> dict:
    """One configuration: quadrature an int or "auto" (UFL's estimated degree); blas "default" or "reference";
    mesh_size in m (0: the scene's automatic size); ordering and refactor_every None keep the scene's."""
    return {"name": name, "sector": sector, "element_degree": degree,
            "geometric_order": degree,  # P1 on order-1 geometry, P2 on order-2 geometry
            "linear_solver": solver, "quadrature": quadrature, "mesh_size_m": mesh_size, "timeout_s": timeout,
            "mumps_ordering": ordering, "blas": blas, "refactor_every": refactor_every}


CONFIGS = [
    config("p2-q4-mumps"),
    config("p2-q4-superlu_dist", solver="superlu_dist"),
    config("p2-q4-gmres-gamg", solver="gmres-gamg", timeout=180.0),
    config("p1-q4-mumps", degree=1),
    config("p2-qauto-mumps", quadrature="auto"),
    config("p2-q4-mumps-h1e-7", mesh_size=1e-7),
    config("full-p2-q4-mumps-h1e-7", sector="full", mesh_size=1e-7),
    config("p2-q3-mumps", quadrature=3),
    config("p2-q2-mumps", quadrature=2),
    config("p2-q4-mumps-refactor1", refactor_every=1),
    config("p2-q4-mumps-h5e-8", mesh_size=5e-8),
    config("p2-q4-mumps-refblas", blas="reference", refactor_every=1),
    *[config(f"p2-q4-mumps-h5e-8-{o}", mesh_size=5e-8, ordering=o, refactor_every=1) for o in ORDERINGS_MEASURED],
    config("p2-q4-mumps-h5e-8-amf-refblas", mesh_size=5e-8, ordering="amf", blas="reference", refactor_every=1),
]
#: --smoke: on a 0.2 R_I mesh with the warm cache, the default, the reference BLAS and the automatic quadrature.
SMOKE_CONFIGS = [config("smoke-p2-q4-mumps", mesh_size=2e-7, timeout=120.0),
                 config("smoke-p2-q4-mumps-refblas", mesh_size=2e-7, blas="reference", timeout=120.0),
                 config("smoke-p2-qauto-mumps", mesh_size=1.5e-7, quadrature="auto", timeout=600.0)]

NOT_RUN = [
    "full sector at the automatic mesh size (0.08 R_I), and full sector with superlu_dist, gmres-gamg, P1 "
    "or automatic quadrature: not run, to keep the whole benchmark within ~15 minutes on 2 cores; the full "
    "sector (P2, q4, MUMPS, h = 1e-7 m) is measured against the octant at the same h; the MUMPS orderings and "
    "the BLAS are compared on the octant at h = 5e-8 m (0.05 R_I), where the factorisation dominates",
    "MUMPS orderings SCOTCH (ICNTL(7) = 3) and METIS (5): not run; Debian's MUMPS is built without them "
    "(libdmumps links neither), so the scene offers amd, amf, pord, qamd and auto",
    "P1 with superlu_dist / gmres-gamg / automatic quadrature: not run; P1's error (locking at nu = 0.48) "
    "does not depend on the linear solver",
    "automatic quadrature with superlu_dist / gmres-gamg: not run; quadrature changes assembly, not the solve",
]


def scene_overrides(cfg: dict) -> list[str]:
    """The ``--set`` values of one configuration on runs/inflation.toml (no fields, no plots)."""
    overrides = [f"geometry.sector={cfg['sector']}", f"geometry.geometric_order={cfg['geometric_order']}",
                 f"solver.element_degree={cfg['element_degree']}", f"solver.linear_solver={cfg['linear_solver']}",
                 f"geometry.mesh_size={cfg['mesh_size_m']!r}", "output.fields=false", "output.plots=false"]
    overrides += [f"solver.{key}={cfg[key]}" for key in ("mumps_ordering", "refactor_every") if cfg.get(key) is not None]
    if cfg["quadrature"] != "auto":
        overrides.append(f"solver.quadrature_degree={cfg['quadrature']}")
    return overrides


def describe_partial(record: dict) -> None:
    """Add to a killed run's reason how far it got (its last progress snapshot), in place."""
    if record.get("partial") and "load_steps" in record:
        record["reason"] += (
            f"; by then {record['load_steps']} of {record['load_steps_planned']} load steps converged (p/mu = "
            f"{record['load_factor_reached'] * record['pressure_ratio']:.3g}), {record['newton_iterations']} Newton "
            f"iterations, {record['ksp_iterations']} KSP iterations (last: {record['last_ksp_iterations']}, "
            f"{record['last_ksp_reason']}); columns show this partial run")


# -------------------------------------------------------------- child: one run

def _automatic_quadrature_problem(prepared, comm):
    """As workbench.fem.problem.build, but the Newton residual has no quadrature metadata.

    The space, constraints, measures and the det F > 0 check keep the scene's quadrature degree; only the
    residual (and so its Jacobian) is integrated with UFL/FFCx's estimated degree. Returns (problem, form)."""
    import ufl

    from forms import FormContext, residual
    from forms.loads import FollowerPressure
    from forms.material import NeoHookean
    from workbench.fem import compat
    from workbench.fem.discretisation import discretise
    from workbench.fem.problem import ShellProblem, mesh_shell, newton_settings
    from workbench.solvers.newton import NewtonSolver, Timings

    model = prepared.model
    start = time.perf_counter()
    shell = mesh_shell(model.geometry, comm)
    mesh_seconds = time.perf_counter() - start
    disc = discretise(shell, model.numerics.element_degree, model.numerics.quadrature_degree)
    ctx = FormContext(u=disc.u, v=disc.ctx.v, dx=ufl.Measure("dx", domain=shell.mesh),
                      ds=ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags), groups=disc.ctx.groups)
    material = NeoHookean(model.material.beta)
    pressure = compat.constant(shell.mesh, 0.0)
    timings = Timings()
    form = residual((material, FollowerPressure("inner", pressure)), ctx)
    solver = NewtonSolver(form, disc.u, disc.bcs, newton_settings(model.numerics), timings)
    problem = ShellProblem(disc, material, pressure, None, model.loads.inner_pressure, 0.0, model.numerics.load_steps,
                           model.numerics.max_cutbacks, timings, mesh_seconds, solver=solver)
    return problem, form


class IterationMonitor:
    """SNES monitor: per Newton iteration, the linear-solve time and KSP iterations.

    The time between two consecutive monitor calls of one SNES solve is one Newton iteration: Jacobian
    assembly, the linear solve (factorisation or preconditioner set-up, and the KSP) and residual
    evaluation(s); the assembly part is known from the solver's Timings, so the rest is the linear solve
    plus SNES's vector work. Each iteration and step writes a progress snapshot (for a killed run).
    """

    def __init__(self, problem, record: dict, progress_file: str | None, study_start: float):
        self.problem, self.record, self.progress_file, self.study_start = problem, record, progress_file, study_start
        self.linear_solve_s = 0.0
        self.newton_iterations = self.ksp_iterations = self.last_ksp_iterations = self.steps_converged = 0
        self.last_ksp_reason = ""
        self.load_reached = 0.0
        self._last = None
        problem.solver.snes.setMonitor(self)

    def _assembly(self) -> float:
        return self.problem.timings.assemble_residual + self.problem.timings.assemble_jacobian

    def __call__(self, snes, iteration: int, norm: float) -> None:
        from workbench.solvers.newton import KSP_REASONS

        now, assembly = time.perf_counter(), self._assembly()
        if iteration > 0 and self._last is not None:
            ksp = snes.getKSP()
            self.linear_solve_s += (now - self._last[0]) - (assembly - self._last[1])
            self.newton_iterations += 1
            self.last_ksp_iterations = ksp.getIterationNumber()
            self.ksp_iterations += self.last_ksp_iterations
            self.last_ksp_reason = KSP_REASONS.get(ksp.getConvergedReason(), str(ksp.getConvergedReason()))
            self._write()
        self._last = (now, assembly)

    def on_step(self, step) -> None:
        self.steps_converged += 1
        self.load_reached = step.load_factor
        self._last = None
        self._write()

    def snapshot(self) -> dict:
        return {"timings": self.problem.timings.as_dict(), "linear_solve_s": self.linear_solve_s,
                "newton_iterations": self.newton_iterations, "ksp_iterations": self.ksp_iterations,
                "last_ksp_iterations": self.last_ksp_iterations, "last_ksp_reason": self.last_ksp_reason,
                "load_steps": self.steps_converged, "load_factor_reached": self.load_reached,
                "trial_pressure_ratio": float(self.problem.pressure.value),
                "study_s": time.perf_counter() - self.study_start, "peak_rss_mib": harness.peak_rss_mib(),
                "cpu_s": harness.cpu_seconds()}

    def _write(self) -> None:
        harness.write_progress(self.progress_file, {**{k: v for k, v in self.record.items() if k in PROGRESS_KEYS},
                                                    **self.snapshot()})


def run_one(cfg: dict) -> dict:
    """Run one configuration in this (fresh) process; return the measured record."""
    wall_start = time.perf_counter()
    from mpi4py import MPI
    from petsc4py import PETSc

    from workbench.core.outputs import Log
    from workbench.core.prepare import prepare
    from workbench.fem.measures import Measures
    from workbench.fem.problem import build
    from workbench.references import radial

    harness.use_cache_dir(cfg)  # the cold JIT: every form compiled goes to the fresh directory
    record = {**cfg, "status": "ok", "reason": "", "ranks": MPI.COMM_WORLD.size,
              "import_s": time.perf_counter() - wall_start}
    log = Log(MPI.COMM_WORLD, quiet=True)
    PETSc.Log.begin()
    prepared = prepare(SCENE, scene_overrides(cfg))
    scene = prepared.scene
    reference = radial.nonlinear_inflation(scene.pressure_ratio, scene.outer_ratio, scene.material.poisson_ratio)
    record.update(reference_inner_displacement=reference.inner_displacement, pressure_ratio=scene.pressure_ratio,
                  load_steps_planned=scene.study.load_steps)
    study_start = time.perf_counter()
    problem = monitor = form = None
    try:
        if cfg["quadrature"] == "auto":
            problem, form = _automatic_quadrature_problem(prepared, MPI.COMM_WORLD)
        else:
            problem = build(prepared.model, MPI.COMM_WORLD, log)
        report = problem.disc.shell.report
        record.update(dofs=problem.disc.dofs, cells=report.cells, mesh_size_R_I=report.mesh_size,
                      elements_through_thickness=report.elements_through_thickness, mesh_s=problem.mesh_seconds)
        start = time.perf_counter()
        measures = Measures(problem.disc)
        record["measures_compile_s"] = time.perf_counter() - start
        monitor = IterationMonitor(problem, record, cfg.get("progress_file"), study_start)
        try:
            problem.ramp(log, monitor.on_step)
        except Exception as error:  # LoadSteppingError, PETSc errors: recorded, not raised
            record.update(status="failed", reason=f"{type(error).__name__}: {error}")
        if record["status"] == "ok":
            if cfg["linear_solver"] == "mumps":
                record["mumps"] = harness.mumps_statistics(problem.solver.snes.getKSP())
            inner = measures.evaluate().inner_radial_displacement
            record.update(inner_displacement=inner, relative_error=abs(inner - reference.inner_displacement)
                          / abs(reference.inner_displacement))
    except Exception as error:
        record.update(status="failed", reason=f"{type(error).__name__}: {error}")
    record["study_s"] = time.perf_counter() - study_start
    if monitor is not None:
        record.update(monitor.snapshot())
        record["newton_iterations_converged_steps"] = sum(s.report.iterations for s in problem.steps)
        record["linear_iterations_converged_steps"] = sum(s.report.linear_iterations for s in problem.steps)
        record["cutbacks"] = sum(s.cutbacks for s in problem.steps)
    # A cross-check of the monitor's linear-solve time from PETSc's own events (complete SNES solves only).
    events = harness.petsc_event_seconds(("SNESSolve", "SNESFunctionEval", "SNESJacobianEval", "PCSetUp", "KSPSolve",
                                          *harness.LU_EVENTS))
    record["petsc_events_s"] = events
    record["snes_solve_minus_evaluations_s"] = events["SNESSolve"] - events["SNESFunctionEval"] - events["SNESJacobianEval"]
    if form is not None:
        record["automatic_quadrature"] = harness.estimated_quadrature(form, problem.disc.u)
    record.update(peak_rss_mib=harness.peak_rss_mib(), cpu_s=harness.cpu_seconds(), loaded_blas=harness.loaded_blas())
    return record


# ------------------------------------------------------------ parent: the table

def per_call_ms(seconds: float | None, calls: int | None) -> float | None:
    """ms per call (per Newton iteration, per Jacobian evaluation), None if either is unknown."""
    return None if seconds is None or not calls else 1e3 * seconds / calls


def solve_ms_per_iteration(rec: dict) -> float | None:
    """ms of linear solve per monitored Newton iteration."""
    if not rec.get("newton_iterations") or rec.get("linear_solve_s") is None:
        return None
    return 1e3 * rec["linear_solve_s"] / rec["newton_iterations"]


def linear_solver_label(r: dict) -> str:
    """The linear solver, with the MUMPS ordering MUMPS reports it used (or the one asked for)."""
    if r["linear_solver"] != "mumps":
        return r["linear_solver"]
    return f"mumps/{(r.get('mumps') or {}).get('ordering_used', r.get('mumps_ordering') or 'amf')}"


def quadrature_label(r: dict) -> str:
    if r["quadrature"] != "auto":
        return f"q{r['quadrature']}"
    a = (r.get("automatic_quadrature") or {}).get("jacobian")
    return f"auto (J: {a['cell']['degree']}/{a.get('exterior_facet', {}).get('degree', '-')})" if a else "auto"


COLUMNS = ["configuration", "sector", "element", "linear solver", "BLAS", "quad", "h/R_I", "DOFs", "mesh s", "JIT s",
           "R asm ms/it", "J asm ms/J", "solve ms/it", "LU entries M", "Newton its", "Jacobians", "lin its", "peak MiB",
           "rel. error", "wall s", "cpu s", "load", "status"]


def table_rows(records: list[dict]) -> list[list[str]]:
    fmt, rows = harness.fmt, []
    for r in records:
        t = r.get("timings") or {}
        its, converged = r.get("newton_iterations"), r.get("newton_iterations_converged_steps")
        its_text = fmt(its, "d")
        if its is not None and converged is not None and converged != its:
            its_text += f" ({its - converged} in failed)"
        entries = (r.get("mumps") or {}).get("factor_entries")
        rows.append([
            r["name"], r["sector"], f"P{r['element_degree']} / order-{r['geometric_order']}", linear_solver_label(r),
            harness.blas_label(r.get("loaded_blas")), quadrature_label(r), fmt(r.get("mesh_size_R_I"), ".3g"),
            fmt(r.get("dofs"), "d"), fmt(r.get("mesh_s"), ".2f"), fmt(t.get("compile"), ".2f"),
            fmt(per_call_ms(t.get("assemble_residual"), its), ".1f"),
            fmt(per_call_ms(t.get("assemble_jacobian"), t.get("jacobian_evaluations")), ".1f"),
            fmt(solve_ms_per_iteration(r), ".1f"), fmt(entries and entries / 1e6, ".2f"), its_text,
            fmt(t.get("jacobian_evaluations"), "d"), fmt(r.get("ksp_iterations"), "d"),
            fmt(r.get("peak_rss_mib"), ".0f"), fmt(r.get("relative_error"), ".2e"), fmt(r.get("wall_s"), ".1f"),
            fmt(r.get("cpu_s"), ".1f"), "{:.1f}-{:.1f}".format(*r["load_average_1min"]),
            "ok" if r["status"] == "ok" else "FAILED: " + r["reason"]])
    return rows


QUADRATURE_COLUMNS = ["configuration", "form", "integral", "estimated degree", "points", "q4 points"]


def quadrature_rows(records: list[dict]) -> list[list[str]]:
    """The degrees UFL estimated in the automatic-quadrature runs, against degree 4's point counts."""
    rows = []
    for r in records:
        a = r.get("automatic_quadrature")
        for form in ("residual", "jacobian") if a else ():
            rows += [[r["name"], form, kind, str(v["degree"]), str(v["points"]), str(a["q4_points"][kind])]
                     for kind, v in a[form].items()]
    return rows


NOTES = [
    "Each configuration runs in its own subprocess with an empty FFCx cache (cold JIT; --smoke: the warm "
    "cache); wall s is that subprocess's wall time as seen by the parent (Python and DOLFINx imports, mesh, "
    "JIT, 10 load steps, measures).",
    "JIT s: Timings.compile, the Newton forms (residual, Jacobian, det F check), cold. mesh s: gmsh + distribution.",
    "R asm ms/it: Timings.assemble_residual per Newton iteration (failed attempts included; SNES evaluates the "
    "residual more than once per iteration: initial residual of each step, line search). J asm ms/J: "
    "Timings.assemble_jacobian per Jacobian evaluation (solver.refactor_every > 1 reuses a Jacobian and its "
    "factorisation over several iterations; Jacobians counts the evaluations).",
    "solve ms/it: linear solve per Newton iteration, timed by a SNES monitor: the time between consecutive Newton "
    "iterates minus the assembly in it, i.e. the LU factorisation + triangular solves (direct) or the GAMG set-up + "
    "GMRES iterations, plus SNES vector work (the JSON has PETSc's SNESSolve minus function/Jacobian evaluation "
    "events as a cross-check).",
    "Newton its: all Newton iterations of the run (those of failed attempts counted in parentheses); lin its: "
    "KSP iterations summed over those Newton iterations (1 each for a direct solver).",
    "cpu s: user + system CPU time of the subprocess (OpenBLAS/MUMPS threads can make it exceed wall s). load: "
    "1-minute load average before-after the configuration; above the core count, other processes shared the CPU "
    "and the wall-clock columns are inflated. peak MiB: ru_maxrss of the subprocess.",
    "rel. error: |u_r - u_r,1D| / |u_r,1D| of the mean inner radial displacement against "
    "workbench.references.radial.nonlinear_inflation (the 1D nonlinear solution).",
    "BLAS: the BLAS the child process had mapped (/proc/self/maps); reference = Debian's libblas3/liblapack3, "
    f"selected for that process alone by LD_LIBRARY_PATH={harness.REFERENCE_BLAS_PATH}. linear solver mumps/X: X is "
    "the ordering MUMPS reports it used (INFOG(7)). LU entries M: entries in the MUMPS factors of the last "
    "factorisation (INFOG(29)), millions.",
    "quad auto (J: c/f): UFL's estimated degree for the Jacobian's cell / facet integrals (FFCx's own analysis); the "
    "measures and det F check stay at q4.",
]


def run_config(cfg: dict, timeout: float, smoke: bool) -> dict:
    """One configuration in a fresh child process (cold cache unless ``smoke``); its record."""
    record = harness.run_child(Path(__file__).resolve(), cfg, min(cfg["timeout_s"] or timeout, timeout),
                               cold_cache=not smoke, reference_blas=cfg["blas"] == "reference")
    describe_partial(record)
    return record


def main_parent(args) -> int:
    start = time.perf_counter()
    configs = SMOKE_CONFIGS if args.smoke else CONFIGS
    if args.only:
        names = set(args.only.split(","))
        unknown = names - {c["name"] for c in CONFIGS}
        if unknown:
            print(f"unknown configuration(s): {', '.join(sorted(unknown))}; known: {', '.join(c['name'] for c in CONFIGS)}")
            return 2
        configs = [c for c in CONFIGS if c["name"] in names]
    print(f"Inflation benchmark: {SCENE.relative_to(harness.ROOT)}, {len(configs)} configuration(s), one subprocess "
          f"each, serial, {os.cpu_count()} cores, 1-minute load average {harness.load_average():.2f}", flush=True)
    records = []
    for cfg in configs:
        print(f"  running {cfg['name']} ...", end=" ", flush=True)
        records.append(run_config(cfg, args.timeout, args.smoke))
        rec = records[-1]
        print(f"{rec['status']} in {rec['wall_s']:.1f} s" + ("" if rec["status"] == "ok" else f": {rec['reason'][:200]}"),
              flush=True)
    rows, quadrature = table_rows(records), quadrature_rows(records)
    blas = harness.blas_note(next((r["loaded_blas"] for r in records if r.get("loaded_blas")), []))
    print("\n" + harness.text_table(COLUMNS, rows))
    tables = [("", COLUMNS, rows)] + ([("Automatic quadrature", QUADRATURE_COLUMNS, quadrature)] if quadrature else [])
    path = harness.write_tables(harness.out_dir(args), "inflation", "Inflation benchmark", tables,
                                {"Notes": NOTES, "Not run": NOT_RUN, "BLAS": blas},
                                {"scene": str(SCENE.relative_to(harness.ROOT)), "blas": blas, "configurations": records},
                                total_s=time.perf_counter() - start)
    print(f"\nwrote {path} and its .json")
    return 0 if all(r["status"] == "ok" for r in records) or not args.smoke else 1


def main() -> int:
    parser = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0]))
    parser.add_argument("--one", metavar="CONFIG_JSON", help="run one configuration (internal: used by the parent)")
    parser.add_argument("--only", metavar="NAMES", help="comma-separated configuration names to run")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="seconds allowed per configuration")
    args = parser.parse_args()
    if args.one:
        harness.emit(run_one(json.loads(args.one)))
        return 0
    return main_parent(args)


if __name__ == "__main__":
    sys.exit(main())
