"""Benchmark of the inflation study: sector, element, linear solver, quadrature.

Run from the repository root:

    .venv/bin/python benchmarks/inflation.py            # all configurations
    .venv/bin/python benchmarks/inflation.py --only p2-q4-mumps,p1-q4-mumps

Every configuration runs in a fresh subprocess of this script
(``--one CONFIG_JSON``) so that its peak resident memory (ru_maxrss, monotone
within a process) and its JIT time are its own: each subprocess gets a fresh,
empty FFCx/DOLFINx cache directory, so the JIT time is a cold compile. The
parent collects one JSON line per configuration and prints the table, writing
it to ``results/benchmarks/inflation.md`` and ``results/benchmarks/inflation.json``.

This is a benchmark, not a test: a configuration that fails (e.g. GMRES+GAMG
not converging) is recorded with its reason instead of stopping the run.
Every number printed is measured in this run.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "runs" / "inflation.toml"
OUT_DIR = ROOT / "results" / "benchmarks"
RESULT_TAG = "BENCHMARK_RESULT "
DEFAULT_TIMEOUT = 240.0  # s per configuration


# ------------------------------------------------------------ configurations

#: LD_LIBRARY_PATH that makes the dynamic loader pick Debian's reference BLAS/LAPACK for one process,
#: whatever the alternatives system points libblas.so.3 at (checked in /proc/self/maps: column "BLAS").
REFERENCE_BLAS_PATH = "/usr/lib/x86_64-linux-gnu/blas:/usr/lib/x86_64-linux-gnu/lapack"


#: The MUMPS orderings compared (on the octant at h = 0.05 R_I, where the factorisation dominates a Newton iteration).
ORDERINGS_MEASURED = ("amf", "amd", "qamd", "pord", "auto")


def _config(name, *, sector="octant", degree=2, solver="mumps", quadrature=4, mesh_size=0.0, timeout=None,
            ordering=None, blas="default", refactor_every=None):
    """One configuration; quadrature is an int or "auto" (UFL's estimated degree); blas "default" or "reference";
    ordering (solver.mumps_ordering) and refactor_every None keep the scene's."""
    return {
        "name": name,
        "sector": sector,
        "element_degree": degree,
        "geometric_order": degree,  # P1 on order-1 geometry, P2 on order-2 geometry
        "linear_solver": solver,
        "quadrature": quadrature,
        "mesh_size_m": mesh_size,  # 0: the scene's automatic size
        "timeout_s": timeout,
        "mumps_ordering": ordering,
        "blas": blas,
        "refactor_every": refactor_every,
    }


CONFIGS = [
    _config("p2-q4-mumps"),
    _config("p2-q4-superlu_dist", solver="superlu_dist"),
    _config("p2-q4-gmres-gamg", solver="gmres-gamg", timeout=180.0),
    _config("p1-q4-mumps", degree=1),
    _config("p2-qauto-mumps", quadrature="auto"),
    _config("p2-q4-mumps-h1e-7", mesh_size=1e-7),
    _config("full-p2-q4-mumps-h1e-7", sector="full", mesh_size=1e-7),
    _config("p2-q3-mumps", quadrature=3),
    _config("p2-q2-mumps", quadrature=2),
    _config("p2-q4-mumps-refactor1", refactor_every=1),
    _config("p2-q4-mumps-h5e-8", mesh_size=5e-8),
    _config("p2-q4-mumps-refblas", blas="reference", refactor_every=1),
    *[_config(f"p2-q4-mumps-h5e-8-{o}", mesh_size=5e-8, ordering=o, refactor_every=1) for o in ORDERINGS_MEASURED],
    _config("p2-q4-mumps-h5e-8-amf-refblas", mesh_size=5e-8, ordering="amf", blas="reference", refactor_every=1),
]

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


# -------------------------------------------------------------- child: one run

def _scene_overrides(cfg: dict) -> list[str]:
    overrides = [
        f"geometry.sector={cfg['sector']}",
        f"geometry.geometric_order={cfg['geometric_order']}",
        f"solver.element_degree={cfg['element_degree']}",
        f"solver.linear_solver={cfg['linear_solver']}",
        f"geometry.mesh_size={cfg['mesh_size_m']!r}",
        "output.fields=false",
        "output.plots=false",
    ]
    for key in ("mumps_ordering", "refactor_every"):
        if cfg.get(key) is not None:
            overrides.append(f"solver.{key}={cfg[key]}")
    if cfg["quadrature"] != "auto":
        overrides.append(f"solver.quadrature_degree={cfg['quadrature']}")
    return overrides


def _setup_automatic_quadrature(scene, comm, log):
    """As workbench.fem.problem.build, but the Newton residual has no quadrature metadata.

    The displacement space, constraints, measures (workbench.fem.measures) and the
    det F > 0 check keep the scene's quadrature degree; only the residual (and
    so its Jacobian) is integrated with UFL/FFCx's estimated degree.
    """
    import ufl

    from forms import FormContext, residual
    from forms.loads import FollowerPressure
    from forms.material import NeoHookean
    from workbench.core.model import resolve
    from workbench.fem import compat
    from workbench.fem.discretisation import discretise
    from workbench.fem.problem import ShellProblem, mesh_shell, newton_settings
    from workbench.solvers.newton import NewtonSolver, Timings

    model = resolve(scene)
    start = time.perf_counter()
    shell = mesh_shell(model.geometry, comm)
    mesh_seconds = time.perf_counter() - start
    disc = discretise(shell, scene.solver.element_degree, scene.solver.quadrature_degree)
    dx = ufl.Measure("dx", domain=shell.mesh)
    ds = ufl.Measure("ds", domain=shell.mesh, subdomain_data=shell.facet_tags)
    ctx = FormContext(u=disc.u, v=disc.ctx.v, dx=dx, ds=ds, groups=disc.ctx.groups)
    material = NeoHookean(scene.material.beta)
    pressure = compat.constant(shell.mesh, 0.0)
    timings = Timings()
    form = residual((material, FollowerPressure("inner", pressure)), ctx)
    solver = NewtonSolver(form, disc.u, disc.bcs, newton_settings(model.numerics), timings)
    problem = ShellProblem(disc, material, pressure, None, model.loads.inner_pressure, 0.0, model.numerics.load_steps,
                           model.numerics.max_cutbacks, timings, mesh_seconds, solver=solver)
    return problem, form


def _estimated_degrees(form, u) -> dict:
    """The quadrature degrees FFCx picks without metadata (its own analysis), and the point counts."""
    import basix
    import ufl

    def degrees(f):
        data = ufl.algorithms.compute_form_data(
            f, do_apply_function_pullbacks=True, do_apply_integral_scaling=True,
            do_apply_geometry_lowering=True, preserve_geometry_types=(ufl.classes.Jacobian,),
            do_apply_restrictions=True, do_append_everywhere_integrals=False, complex_mode=False)
        out = {}
        for idata in data.integral_data:
            deg = max(int(max(_as_list(i.metadata()["estimated_polynomial_degree"]))) for i in idata.integrals)
            out[idata.integral_type] = max(deg, out.get(idata.integral_type, 0))
        return out

    cells = {"cell": basix.CellType.tetrahedron, "exterior_facet": basix.CellType.triangle}
    result = {}
    jacobian = ufl.derivative(form, u, ufl.TrialFunction(u.function_space))
    for name, f in (("residual", form), ("jacobian", jacobian)):
        result[name] = {
            kind: {"degree": deg, "points": int(basix.make_quadrature(cells[kind], deg)[0].shape[0])}
            for kind, deg in degrees(f).items()
        }
    result["q4_points"] = {kind: int(basix.make_quadrature(cell, 4)[0].shape[0]) for kind, cell in cells.items()}
    return result


def _as_list(value):
    return list(value) if isinstance(value, (list, tuple)) else [value]


def _loaded_blas() -> list[str]:
    """BLAS/LAPACK shared objects mapped into this process (resolved paths)."""
    found = set()
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                path = line.split()[-1] if len(line.split()) >= 6 else ""
                name = os.path.basename(path)
                if re.search(r"blas|lapack|mkl|blis", name) and ".cpython-" not in name:
                    found.add(os.path.realpath(path))
    except OSError:
        pass
    return sorted(found)


#: PETSc's leaf events of a direct solve: symbolic and numeric factorisation, triangular solves.
LU_EVENTS = ("MatLUFactorSym", "MatLUFactorNum", "MatSolve")
MUMPS_ORDERING_NAMES = {0: "amd", 1: "user", 2: "amf", 3: "scotch", 4: "pord", 5: "metis", 6: "qamd"}


def mumps_statistics(ksp) -> dict:
    """The last MUMPS factorisation: ordering actually used (INFOG(7)), factor entries (INFOG(29)), flops (RINFOG(3))."""
    factor = ksp.getPC().getFactorMatrix()
    entries = factor.getMumpsInfog(29)  # negative: in millions
    return {"ordering_used": MUMPS_ORDERING_NAMES.get(factor.getMumpsInfog(7), str(factor.getMumpsInfog(7))),
            "factor_entries": float(entries if entries >= 0 else -entries * 1e6),
            "elimination_flops": float(factor.getMumpsRinfog(3))}


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


class _IterationMonitor:
    """SNES monitor: per Newton iteration, the linear-solve time and KSP iterations.

    The time between two consecutive monitor calls of one SNES solve is one
    Newton iteration: Jacobian assembly, the linear solve (factorisation or
    preconditioner setup, and the KSP), and residual evaluation(s). The
    assembly part is known from the solver's Timings, so the rest is the
    linear solve plus SNES's own vector work. After every iteration a snapshot
    goes to ``progress_file`` so a run killed by the timeout still reports
    how far it got.
    """

    def __init__(self, problem, record: dict, progress_file: str | None, study_start: float):
        self.problem = problem
        self.record = record
        self.progress_file = progress_file
        self.study_start = study_start
        self.linear_solve_s = 0.0
        self.newton_iterations = 0
        self.ksp_iterations = 0
        self.last_ksp_iterations = 0
        self.last_ksp_reason = ""
        self.steps_converged = 0
        self.load_reached = 0.0
        self._last = None
        problem.solver.snes.setMonitor(self)

    def _assembly(self) -> float:
        t = self.problem.timings
        return t.assemble_residual + t.assemble_jacobian

    def __call__(self, snes, iteration: int, norm: float) -> None:
        from workbench.solvers.newton import KSP_REASONS

        now, assembly = time.perf_counter(), self._assembly()
        if iteration > 0 and self._last is not None:
            ksp = snes.getKSP()
            self.linear_solve_s += (now - self._last[0]) - (assembly - self._last[1])
            self.newton_iterations += 1
            self.last_ksp_iterations = ksp.getIterationNumber()
            self.ksp_iterations += self.last_ksp_iterations
            reason = ksp.getConvergedReason()
            self.last_ksp_reason = KSP_REASONS.get(reason, str(reason))
            self._write()
        self._last = (now, assembly)

    def on_step(self, step) -> None:
        self.steps_converged += 1
        self.load_reached = step.load_factor
        self._last = None
        self._write()

    def snapshot(self) -> dict:
        return {
            "timings": self.problem.timings.as_dict(),
            "linear_solve_s": self.linear_solve_s,
            "newton_iterations": self.newton_iterations,
            "ksp_iterations": self.ksp_iterations,
            "last_ksp_iterations": self.last_ksp_iterations,
            "last_ksp_reason": self.last_ksp_reason,
            "load_steps": self.steps_converged,
            "load_factor_reached": self.load_reached,
            "trial_pressure_ratio": float(self.problem.pressure.value),
            "study_s": time.perf_counter() - self.study_start,
            "peak_rss_mib": _peak_rss_mib(),
            "cpu_s": _cpu_seconds(),
        }

    def _write(self) -> None:
        if self.progress_file:
            tmp = f"{self.progress_file}.tmp"
            with open(tmp, "w") as handle:
                json.dump({**{k: v for k, v in self.record.items() if k in _PROGRESS_KEYS}, **self.snapshot()},
                          handle, default=float)
            os.replace(tmp, self.progress_file)


_PROGRESS_KEYS = ("dofs", "cells", "mesh_size_R_I", "elements_through_thickness", "mesh_s", "measures_compile_s",
                  "reference_inner_displacement", "ranks", "pressure_ratio", "load_steps_planned")


def run_one(cfg: dict) -> dict:
    """Run one configuration in this (fresh) process; return the measured record."""
    wall_start = time.perf_counter()
    cache_root = Path(cfg["cache_dir"])
    os.environ["XDG_CACHE_HOME"] = str(cache_root)  # before dolfinx is imported: its default cache_dir

    from mpi4py import MPI
    from petsc4py import PETSc

    from workbench.core.model import resolve
    from workbench.core.outputs import Log
    from workbench.core.scene import load_scene
    from workbench.fem import compat
    from workbench.fem.measures import Measures
    from workbench.fem.problem import build
    from workbench.references import radial

    # Cold JIT: every form compiled through compat.compile_form goes to the fresh directory.
    compat.JIT_OPTIONS = {**compat.JIT_OPTIONS, "cache_dir": str(cache_root / "fenics")}
    import_seconds = time.perf_counter() - wall_start

    comm = MPI.COMM_WORLD
    log = Log(comm, quiet=True)
    record = dict(cfg)
    record.update(status="ok", reason="", ranks=comm.size)
    PETSc.Log.begin()

    scene = load_scene(SCENE, _scene_overrides(cfg))
    reference = radial.nonlinear_inflation(scene.pressure_ratio, scene.outer_ratio, scene.material.poisson_ratio)
    record["reference_inner_displacement"] = reference.inner_displacement
    record["pressure_ratio"] = scene.pressure_ratio
    record["load_steps_planned"] = scene.study.load_steps
    study_start = time.perf_counter()
    problem = None
    monitor = None
    try:
        if cfg["quadrature"] == "auto":
            problem, form = _setup_automatic_quadrature(scene, comm, log)
        else:
            problem = build(resolve(scene), comm, log)
        record["dofs"] = problem.disc.dofs
        record["cells"] = problem.disc.shell.report.cells
        record["mesh_size_R_I"] = problem.disc.shell.report.mesh_size
        record["elements_through_thickness"] = problem.disc.shell.report.elements_through_thickness
        record["mesh_s"] = problem.mesh_seconds
        start = time.perf_counter()
        measures = Measures(problem.disc)
        record["measures_compile_s"] = time.perf_counter() - start
        monitor = _IterationMonitor(problem, record, cfg.get("progress_file"), study_start)
        try:
            problem.ramp(log, monitor.on_step)
        except Exception as error:  # LoadSteppingError, PETSc errors: recorded, not raised
            record.update(status="failed", reason=f"{type(error).__name__}: {error}")
        if record["status"] == "ok":
            if cfg["linear_solver"] == "mumps":
                record["mumps"] = mumps_statistics(problem.solver.snes.getKSP())
            final = measures.evaluate()
            record["inner_displacement"] = final.inner_radial_displacement
            record["relative_error"] = abs(final.inner_radial_displacement - reference.inner_displacement) / abs(
                reference.inner_displacement)
    except Exception as error:
        record.update(status="failed", reason=f"{type(error).__name__}: {error}")
    record["study_s"] = time.perf_counter() - study_start
    if monitor is not None:
        record.update(monitor.snapshot())
        record["newton_iterations_converged_steps"] = sum(s.report.iterations for s in problem.steps)
        record["linear_iterations_converged_steps"] = sum(s.report.linear_iterations for s in problem.steps)
        record["cutbacks"] = sum(s.cutbacks for s in problem.steps)
    # Cross-check of the linear-solve time from PETSc's own events (complete SNES solves only).
    events = {name: PETSc.Log.Event(name).getPerfInfo()["time"]
              for name in ("SNESSolve", "SNESFunctionEval", "SNESJacobianEval", "PCSetUp", "KSPSolve", *LU_EVENTS)}
    record["petsc_events_s"] = events
    record["snes_solve_minus_evaluations_s"] = events["SNESSolve"] - events["SNESFunctionEval"] - events["SNESJacobianEval"]
    if cfg["quadrature"] == "auto" and problem is not None:
        record["automatic_quadrature"] = _estimated_degrees(form, problem.disc.u)
    record["import_s"] = import_seconds
    record["peak_rss_mib"] = _peak_rss_mib()
    record["cpu_s"] = _cpu_seconds()
    record["loaded_blas"] = _loaded_blas()
    return record


# ------------------------------------------------------------ parent: driver

def _rss_mib(pid: int) -> float:
    """Resident memory of a running process (VmRSS), 0 if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            return next(float(line.split()[1]) / 1024.0 for line in status if line.startswith("VmRSS:"))
    except (OSError, StopIteration):
        return 0.0


def _cpu_seconds_of(pid: int) -> float:
    """User + system CPU time of a running process (all its threads), 0 if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def run_config(cfg: dict, default_timeout: float, script: Path = Path(__file__).resolve(),
               memory_limit_mib: float | None = None, cpu_limit_s: float | None = None) -> dict:
    """Run ``script --one CFG`` in a fresh process (its own cold FFCx cache, cfg["blas"] selecting the BLAS).

    The child is killed past the timeout or, if given, past ``memory_limit_mib``
    of resident memory or ``cpu_limit_s`` of CPU time; the record then says
    which, with the progress the child wrote so far.
    """
    cache_dir = tempfile.mkdtemp(prefix=f"ffcx-cold-{cfg['name']}-")
    progress_file = os.path.join(cache_dir, "progress.json")
    cfg = {**cfg, "cache_dir": cache_dir, "progress_file": progress_file}
    timeout = min(cfg["timeout_s"] or default_timeout, default_timeout)
    load_before = os.getloadavg()[0]
    env = {**os.environ, "XDG_CACHE_HOME": cache_dir}
    if cfg.get("blas") == "reference":
        env["LD_LIBRARY_PATH"] = REFERENCE_BLAS_PATH
    killed = None
    start = time.perf_counter()
    with open(os.path.join(cache_dir, "stdout"), "w+") as out, open(os.path.join(cache_dir, "stderr"), "w+") as err:
        proc = subprocess.Popen([sys.executable, str(script), "--one", json.dumps(cfg)], cwd=ROOT, env=env,
                                stdout=out, stderr=err, text=True)
        while proc.poll() is None:
            time.sleep(0.25)
            if time.perf_counter() - start > timeout:
                killed = f"timed out after {timeout:.0f} s (killed)"
            elif memory_limit_mib and _rss_mib(proc.pid) > memory_limit_mib:
                killed = f"resident memory above {memory_limit_mib:.0f} MiB (killed)"
            elif cpu_limit_s and _cpu_seconds_of(proc.pid) > cpu_limit_s:
                killed = f"CPU time above {cpu_limit_s:.0f} s (killed)"
            if killed:
                proc.kill()
                proc.wait()
        wall = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    lines = [line for line in stdout.splitlines() if line.startswith(RESULT_TAG)]
    if killed:
        record = {**cfg, "status": "failed", "reason": killed}
        try:
            with open(progress_file) as handle:
                progress = json.load(handle)
        except (OSError, ValueError):
            progress = None
        if progress:
            record.update(progress, partial=True)
            record["reason"] += (
                f"; by then {progress['load_steps']} of {progress['load_steps_planned']} load steps converged (p/mu = "
                f"{progress['load_factor_reached'] * progress['pressure_ratio']:.3g}), {progress['newton_iterations']} Newton iterations, "
                f"{progress['ksp_iterations']} KSP iterations (last: {progress['last_ksp_iterations']}, "
                f"{progress['last_ksp_reason']}); columns show this partial run")
    elif lines:
        record = json.loads(lines[-1][len(RESULT_TAG):])
    else:
        tail = [line for line in stderr.strip().splitlines() if not line.startswith("INFO:")][-3:]
        record = {**cfg, "status": "failed",
                  "reason": f"subprocess exited with code {proc.returncode}: {' | '.join(tail) or 'no output'}"}
    shutil.rmtree(cache_dir, ignore_errors=True)
    record["wall_s"] = wall
    record["load_average_1min"] = [load_before, os.getloadavg()[0]]
    record.pop("cache_dir", None)
    record.pop("progress_file", None)
    return record


def blas_note(loaded_in_child: list[str]) -> list[str]:
    lines = []
    for name in ("libblas.so.3-x86_64-linux-gnu", "liblapack.so.3-x86_64-linux-gnu"):
        try:
            out = subprocess.run(["update-alternatives", "--query", name], capture_output=True, text=True).stdout
            value = next((l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Value:")), "not found")
        except OSError as error:
            value = f"update-alternatives unavailable ({error})"
        lines.append(f"update-alternatives {name}: Value: {value}")
    import numpy
    importlib.import_module("petsc4py.PETSc")  # loads libpetsc and its BLAS/LAPACK

    lines.append(f"numpy {numpy.__version__} from {Path(numpy.__file__).parent}")
    for lib in ("numpy", "petsc"):
        needed = _needed_blas(lib)
        if needed:
            lines.append(f"{lib} links: {', '.join(needed)}")
    lines.append("BLAS/LAPACK objects mapped after importing numpy + petsc4py: " + (", ".join(_loaded_blas()) or "none found"))
    if loaded_in_child:
        lines.append("BLAS/LAPACK objects mapped in a benchmark subprocess (dolfinx loaded): " + ", ".join(loaded_in_child))
    threads = {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS") if k in os.environ}
    lines.append(f"thread variables: {threads or 'OPENBLAS_NUM_THREADS / OMP_NUM_THREADS unset'}")
    return lines


def _needed_blas(which: str) -> list[str]:
    """ldd lines naming BLAS/LAPACK for numpy's core extension or the mapped libpetsc."""
    target = None
    if which == "numpy":
        import numpy.core._multiarray_umath as core
        target = core.__file__
    else:
        with open("/proc/self/maps") as maps:
            target = next((l.split()[-1] for l in maps if "libpetsc" in l.split()[-1]), None)
    if not target or not shutil.which("ldd"):
        return []
    out = subprocess.run(["ldd", target], capture_output=True, text=True).stdout
    found = []
    for line in out.splitlines():
        parts = line.split("=>")
        if len(parts) == 2 and re.search(r"blas|lapack", parts[0]):
            path = parts[1].split("(")[0].strip()
            found.append(f"{parts[0].strip()} -> {os.path.realpath(path)}")
    return found


def _fmt(value, spec, missing="—"):
    return missing if value is None else format(value, spec)


def _per_iteration(rec: dict, seconds: float | None) -> float | None:
    """ms per Newton iteration (Jacobian evaluations, failed attempts included)."""
    t = rec.get("timings")
    if not t or not t.get("jacobian_evaluations") or seconds is None:
        return None
    return 1e3 * seconds / t["jacobian_evaluations"]


def _solve_per_iteration(rec: dict) -> float | None:
    """ms of linear solve per monitored Newton iteration."""
    if not rec.get("newton_iterations") or rec.get("linear_solve_s") is None:
        return None
    return 1e3 * rec["linear_solve_s"] / rec["newton_iterations"]


COLUMNS = ["configuration", "sector", "element", "linear solver", "BLAS", "quad", "h/R_I", "DOFs", "mesh s", "JIT s",
           "R asm ms/it", "J asm ms/it", "solve ms/it", "LU entries M", "Newton its", "lin its", "peak MiB", "rel. error", "wall s",
           "cpu s", "load", "status"]


def blas_label(loaded: list[str] | None) -> str:
    """Which BLAS a child process had mapped: OpenBLAS, reference (Debian's libblas3) or unknown."""
    names = " ".join(loaded or [])
    if "openblas" in names:
        return "OpenBLAS"
    return "reference" if "/blas/libblas" in names else "unknown"


def linear_solver_label(r: dict) -> str:
    """The linear solver, with the MUMPS ordering MUMPS reports it used (or the one asked for)."""
    if r["linear_solver"] != "mumps":
        return r["linear_solver"]
    return f"mumps/{(r.get('mumps') or {}).get('ordering_used', r.get('mumps_ordering', 'amf'))}"


def table_rows(records: list[dict]) -> list[list[str]]:
    rows = []
    for r in records:
        t = r.get("timings") or {}
        quad = "auto" if r["quadrature"] == "auto" else f"q{r['quadrature']}"
        if r["quadrature"] == "auto" and r.get("automatic_quadrature"):
            a = r["automatic_quadrature"]["jacobian"]
            quad = f"auto (J: {a['cell']['degree']}/{a.get('exterior_facet', {}).get('degree', '-')})"
        its = t.get("jacobian_evaluations")
        its_text = "—" if its is None else str(its)
        conv = r.get("newton_iterations_converged_steps")
        if its is not None and conv is not None and conv != its:
            its_text += f" ({its - conv} in failed)"
        status = "ok" if r["status"] == "ok" else "FAILED: " + r["reason"]
        rows.append([
            r["name"], r["sector"], f"P{r['element_degree']} / order-{r['geometric_order']}", linear_solver_label(r),
            blas_label(r.get("loaded_blas")), quad,
            _fmt(r.get("mesh_size_R_I"), ".3g"), _fmt(r.get("dofs"), "d"), _fmt(r.get("mesh_s"), ".2f"),
            _fmt(t.get("compile"), ".2f"),
            _fmt(_per_iteration(r, t.get("assemble_residual")), ".1f"),
            _fmt(_per_iteration(r, t.get("assemble_jacobian")), ".1f"),
            _fmt(_solve_per_iteration(r), ".1f"),
            _fmt((r.get("mumps") or {}).get("factor_entries", None) and r["mumps"]["factor_entries"] / 1e6, ".2f"),
            its_text, _fmt(r.get("ksp_iterations"), "d"),
            _fmt(r.get("peak_rss_mib"), ".0f"), _fmt(r.get("relative_error"), ".2e"), _fmt(r.get("wall_s"), ".1f"),
            _fmt(r.get("cpu_s"), ".1f"), "{:.1f}-{:.1f}".format(*r["load_average_1min"]), status,
        ])
    return rows


def text_table(rows: list[list[str]], columns: list[str] = COLUMNS) -> str:
    widths = [max(len(columns[i]), *(len(row[i]) for row in rows)) for i in range(len(columns) - 1)]
    def line(cells):
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths)) + "  " + cells[-1]
    return "\n".join([line(columns), line(["-" * w for w in widths] + ["------"]), *map(line, rows)])


def markdown_table(rows: list[list[str]], columns: list[str] = COLUMNS) -> str:
    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    out += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(out)


NOTES = [
    "Each configuration runs in its own subprocess with an empty FFCx cache (cold JIT); wall s is that "
    "subprocess's wall time as seen by the parent (Python and DOLFINx imports, mesh, JIT, 10 load steps, measures).",
    "JIT s: Timings.compile, the Newton forms (residual, Jacobian, det F check), cold. mesh s: gmsh + distribution.",
    "R asm / J asm ms/it: Timings.assemble_residual / assemble_jacobian divided by the number of Newton "
    "iterations (Jacobian evaluations, failed attempts included); SNES evaluates the residual more than once "
    "per iteration (initial residual of each step, line search).",
    "solve ms/it: linear solve per Newton iteration, timed by a SNES monitor in the benchmark: the time between "
    "consecutive Newton iterates minus the assembly in it, i.e. the LU factorisation + triangular solves (direct) "
    "or the GAMG setup + GMRES iterations, plus SNES vector work (the JSON also has PETSc's SNESSolve minus "
    "function/Jacobian evaluation events as a cross-check).",
    "Newton its: all Newton iterations of the run (10 load steps; failed attempts included and counted in "
    "parentheses); lin its: KSP iterations summed over those Newton iterations (1 each for a direct solver).",
    "cpu s: user + system CPU time of the subprocess (ru_utime + ru_stime; OpenBLAS/MUMPS threads can make it "
    "exceed wall s). load: 1-minute load average of the machine before-after the configuration; above the "
    "core count, other processes shared the CPU and wall-clock columns are inflated.",
    "peak MiB: ru_maxrss of the subprocess (includes the ~interpreter + DOLFINx baseline).",
    "rel. error: |u_r - u_r,1D| / |u_r,1D| of the mean inner radial displacement against "
    "workbench.references.radial.nonlinear_inflation (the 1D nonlinear solution).",
    "BLAS: the BLAS the child process had mapped (/proc/self/maps); reference = Debian's libblas3/liblapack3, "
    f"selected for that process alone by LD_LIBRARY_PATH={REFERENCE_BLAS_PATH}, the system's alternatives unchanged. "
    "linear solver mumps/X: X is the ordering MUMPS reports it used (INFOG(7)). LU entries M: entries in the MUMPS "
    "factors of the last factorisation (INFOG(29)), millions.",
    "quad auto (J: c/f): UFL's estimated degree for the Jacobian's cell / facet integrals (FFCx's own analysis); "
    "the measures and det F check stay at q4.",
]


def _get(records, name):
    return next((r for r in records if r["name"] == name), None)


def _ok(r):
    return r is not None and r["status"] == "ok"


def _failure_summary(r: dict) -> str:
    text = f"{r['linear_solver']} failed ({r['reason'].split('; columns')[0]})"
    if r.get("newton_iterations") and r.get("linear_solve_s") is not None:
        text += (f", averaging {r['ksp_iterations'] / r['newton_iterations']:.0f} KSP iterations and "
                 f"{r['linear_solve_s'] / r['newton_iterations']:.1f} s of linear solve per Newton iteration")
    return text


def defaults_paragraph(records: list[dict]) -> str:
    """The defaults and why, from the measured records only."""
    parts = []
    base = _get(records, "p2-q4-mumps")
    solvers = [_get(records, n) for n in ("p2-q4-mumps", "p2-q4-superlu_dist", "p2-q4-gmres-gamg")]
    ran = [r for r in solvers if _ok(r)]
    if ran:
        fastest = min(ran, key=_solve_per_iteration)
        text = [f"{r['linear_solver']} {_solve_per_iteration(r):.0f} ms (whole run {r['wall_s']:.1f} s, "
                f"{r['peak_rss_mib']:.0f} MiB)" for r in ran]
        s = f"Linear solver: per Newton iteration the linear solve took {', '.join(text)}"
        failed = [r for r in solvers if r is not None and not _ok(r)]
        if failed:
            s += "; " + "; ".join(_failure_summary(r) for r in failed)
        s += f". The fastest measured was {fastest['linear_solver']}"
        if fastest["linear_solver"] == "mumps":
            s += ", which supports keeping MUMPS as the default."
        else:
            s += ", so this run does not support MUMPS as the default on speed alone (MUMPS is the default in the scene)."
        errs = [r["relative_error"] for r in ran]
        s += f" All converged solvers give the same answer to {max(errs) - min(errs):.1e} in relative error."
        parts.append(s)
    auto = _get(records, "p2-qauto-mumps")
    if _ok(base) and _ok(auto):
        ratio_j = (auto["timings"]["assemble_jacobian"] / auto["timings"]["jacobian_evaluations"]) / (
            base["timings"]["assemble_jacobian"] / base["timings"]["jacobian_evaluations"])
        ratio_r = _per_iteration(auto, auto["timings"]["assemble_residual"]) / _per_iteration(base, base["timings"]["assemble_residual"])
        ratio_jit = auto["timings"]["compile"] / base["timings"]["compile"]
        deg = auto.get("automatic_quadrature", {}).get("jacobian", {}).get("cell", {}).get("degree", "?")
        parts.append(
            f"Quadrature: UFL's automatic degree ({deg} for the Jacobian's cells) made Jacobian assembly "
            f"{ratio_j:.1f}x and residual assembly {ratio_r:.1f}x slower than q4, JIT {ratio_jit:.1f}x and the whole "
            f"run {auto['wall_s'] / base['wall_s']:.1f}x slower, for a relative error of {auto['relative_error']:.2e} "
            f"against q4's {base['relative_error']:.2e}; "
            + ("q4 is kept as the default." if base["wall_s"] <= auto["wall_s"] else "automatic was not slower here.")
        )
    elif auto is not None and not _ok(auto):
        parts.append(f"Quadrature: the automatic-degree run failed ({auto['reason'][:160]}).")
    p1 = _get(records, "p1-q4-mumps")
    if _ok(base) and _ok(p1):
        parts.append(
            f"Element: P1 on order-1 geometry at the same mesh size has {p1['dofs']} DOFs and a relative error of "
            f"{p1['relative_error']:.2e}, against P2 on order-2 geometry with {base['dofs']} DOFs and "
            f"{base['relative_error']:.2e} ({p1['relative_error'] / base['relative_error']:.0f}x larger error for P1); "
            + ("P2 stays the default." if base["relative_error"] < p1["relative_error"] else "P1 was not worse here.")
        )
    octant, full = _get(records, "p2-q4-mumps-h1e-7"), _get(records, "full-p2-q4-mumps-h1e-7")
    if _ok(octant) and _ok(full):
        parts.append(
            f"Sector: at h = 1e-7 m the full shell has {full['dofs'] / octant['dofs']:.1f}x the DOFs of the octant, "
            f"took {full['wall_s'] / octant['wall_s']:.1f}x the wall time and {full['peak_rss_mib'] / octant['peak_rss_mib']:.1f}x "
            f"the peak memory, and its inner displacement differs from the octant's by "
            f"{abs(full['inner_displacement'] - octant['inner_displacement']) / abs(octant['inner_displacement']):.1e} "
            f"(relative); the octant stays the default for symmetric loads."
        )
    elif full is not None and not _ok(full):
        parts.append(f"Sector: the full-shell run failed ({full['reason'][:160]}).")
    if _ok(base) and _ok(octant):
        parts.append(
            f"Mesh size: the automatic h = {base['mesh_size_R_I']:.3g} R_I gave {base['relative_error']:.2e} with "
            f"{base['dofs']} DOFs, h = {octant['mesh_size_R_I']:.3g} R_I gave {octant['relative_error']:.2e} with "
            f"{octant['dofs']} DOFs."
        )
    parts += knob_sentences(records)
    return " ".join(parts) if parts else ("The configurations needed for a comparison did not all run and converge, "
                                          "so no default is justified from this run.")


def _factorisation_s(r: dict) -> float:
    """Wall seconds of one numeric LU factorisation (PETSc's MatLUFactorNum over the Jacobian count)."""
    return r["petsc_events_s"]["MatLUFactorNum"] / r["timings"]["jacobian_evaluations"]


def knob_sentences(records: list[dict]) -> list[str]:
    """Before/after of the BLAS, the MUMPS ordering and the quadrature degree, from the measured records only."""
    parts = []
    for before, after in (("p2-q4-mumps-refactor1", "p2-q4-mumps"), ("p2-q4-mumps-h5e-8-pord", "p2-q4-mumps-h5e-8")):
        old, new = _get(records, before), _get(records, after)
        if _ok(old) and _ok(new):
            parts.append(
                f"Factorisation reuse ({new['dofs']} DOFs, solver.refactor_every = {old['refactor_every']} -> the scene's "
                f"{new.get('refactor_every') or 'value'}): {old['timings']['jacobian_evaluations']} -> "
                f"{new['timings']['jacobian_evaluations']} Jacobians and LU factorisations, "
                f"{old['newton_iterations']} -> {new['newton_iterations']} Newton iterations, the whole run "
                f"{old['wall_s']:.1f} -> {new['wall_s']:.1f} s ({old['wall_s'] / new['wall_s']:.2f}x), CPU "
                f"{old['cpu_s']:.1f} -> {new['cpu_s']:.1f} s ({old['cpu_s'] / new['cpu_s']:.2f}x), error "
                f"{old['relative_error']:.3e} -> {new['relative_error']:.3e}.")
    for before, after in (("p2-q4-mumps-refblas", "p2-q4-mumps-refactor1"),
                          ("p2-q4-mumps-h5e-8-amf-refblas", "p2-q4-mumps-h5e-8-amf")):
        ref, opt = _get(records, before), _get(records, after)
        if _ok(ref) and _ok(opt):
            parts.append(
                f"BLAS ({opt['dofs']} DOFs, same matrix and ordering): the linear solve per Newton iteration took "
                f"{_solve_per_iteration(ref):.0f} ms with {blas_label(ref.get('loaded_blas'))} BLAS and "
                f"{_solve_per_iteration(opt):.0f} ms with {blas_label(opt.get('loaded_blas'))} "
                f"({_solve_per_iteration(ref) / _solve_per_iteration(opt):.2f}x), the whole run {ref['wall_s']:.1f} s "
                f"against {opt['wall_s']:.1f} s ({ref['wall_s'] / opt['wall_s']:.2f}x); one numeric factorisation "
                f"{_factorisation_s(ref):.2f} s against {_factorisation_s(opt):.2f} s "
                f"({_factorisation_s(ref) / _factorisation_s(opt):.2f}x); CPU {ref['cpu_s']:.1f} s against {opt['cpu_s']:.1f} s.")
    orderings = [r for r in (_get(records, f"p2-q4-mumps-h5e-8-{o}") for o in ORDERINGS_MEASURED) if _ok(r) and r.get("mumps")]
    if len(orderings) > 1:
        amf = next((r for r in orderings if r["mumps_ordering"] == "amf"), None)
        best = min(orderings, key=_solve_per_iteration)
        text = ", ".join(f"{r['mumps_ordering']} (used: {r['mumps']['ordering_used']}) {_solve_per_iteration(r):.0f} ms, "
                         f"{r['mumps']['factor_entries'] / 1e6:.1f} M LU entries, {r['mumps']['elimination_flops'] / 1e9:.2f} GFlop"
                         for r in orderings)
        s = f"MUMPS ordering (octant, h = 0.05 R_I, {orderings[0]['dofs']} DOFs), linear solve per Newton iteration: {text}."
        if amf is not None:
            gain = _solve_per_iteration(amf) / _solve_per_iteration(best)
            fewest = min(orderings, key=lambda r: r["mumps"]["elimination_flops"])
            s += ((" amf was the fastest measured" if best is amf else
                   f" The fastest measured, {best['mumps_ordering']}, is {gain:.2f}x faster than amf") + "; the fewest flops "
                  f"(MUMPS's own count, independent of the machine's load): {fewest['mumps_ordering']}, "
                  f"{amf['mumps']['elimination_flops'] / fewest['mumps']['elimination_flops']:.2f}x fewer than amf.")
        parts.append(s)
    quads = [r for r in (_get(records, n) for n in ("p2-q2-mumps", "p2-q3-mumps", "p2-q4-mumps", "p2-qauto-mumps")) if _ok(r)]
    if len(quads) > 1:
        text = ", ".join(f"{'auto' if r['quadrature'] == 'auto' else 'q' + str(r['quadrature'])}: Jacobian "
                         f"{_per_iteration(r, r['timings']['assemble_jacobian']):.0f} ms/it, error {r['relative_error']:.2e}, "
                         f"run {r['wall_s']:.1f} s" for r in quads)
        parts.append(f"Quadrature degree (octant, default mesh): {text}.")
    return parts


def main_parent(args) -> int:
    start = time.perf_counter()
    configs = CONFIGS
    if args.only:
        names = set(args.only.split(","))
        unknown = names - {c["name"] for c in CONFIGS}
        if unknown:
            print(f"unknown configuration(s): {', '.join(sorted(unknown))}; known: {', '.join(c['name'] for c in CONFIGS)}")
            return 2
        configs = [c for c in CONFIGS if c["name"] in names]
    print(f"Inflation benchmark: scene {SCENE.relative_to(ROOT)}, {len(configs)} configuration(s), one subprocess each, "
          f"serial, {os.cpu_count()} cores, {platform.node()}", flush=True)
    print(f"  1-minute load average at start: {os.getloadavg()[0]:.2f} (on {os.cpu_count()} cores)", flush=True)
    records = []
    for cfg in configs:
        print(f"  running {cfg['name']} ...", end=" ", flush=True)
        rec = run_config(cfg, args.timeout)
        records.append(rec)
        print(f"{rec['status']} in {rec['wall_s']:.1f} s" + ("" if rec["status"] == "ok" else f": {rec['reason'][:200]}"),
              flush=True)
    total = time.perf_counter() - start
    rows = table_rows(records)
    loaded = next((r.get("loaded_blas") for r in records if r.get("loaded_blas")), [])
    blas = blas_note(loaded)
    defaults = defaults_paragraph(records)
    peak_load = max(max(r["load_average_1min"]) for r in records)
    if peak_load > (os.cpu_count() or 1):
        defaults += (f" Caveat: the 1-minute load average reached {peak_load:.1f} on {os.cpu_count()} cores during "
                     f"this run, so other processes shared the CPU; ratios between configurations are more "
                     f"trustworthy than absolute times.")
    auto = _get(records, "p2-qauto-mumps")
    auto_note = None
    if auto is not None and auto.get("automatic_quadrature"):
        a = auto["automatic_quadrature"]
        auto_note = ("Automatic quadrature (measured): residual " + ", ".join(
            f"{k} degree {v['degree']} ({v['points']} points)" for k, v in a["residual"].items()) + "; Jacobian " + ", ".join(
            f"{k} degree {v['degree']} ({v['points']} points)" for k, v in a["jacobian"].items()) + "; q4 uses "
            + ", ".join(f"{v} points per {k}" for k, v in a["q4_points"].items()) + ".")
    import dolfinx
    from petsc4py import PETSc
    versions = (f"DOLFINx {dolfinx.__version__}, PETSc {'.'.join(map(str, PETSc.Sys.getVersion()))}, "
                f"Python {platform.python_version()}")

    print()
    print(text_table(rows))
    print()
    print("Notes:")
    for note in NOTES + ([auto_note] if auto_note else []):
        print(f"  - {note}")
    print("Not run:")
    for item in NOT_RUN:
        print(f"  - {item}")
    print("BLAS:")
    for line in blas:
        print(f"  - {line}")
    print(f"Versions: {versions}")
    print(f"Total benchmark wall time: {total:.1f} s")
    print()
    print("Defaults chosen and why (from the numbers above):")
    print(defaults)

    OUT_DIR.mkdir(parents=True, exist_ok=True)
    md = ["# Inflation benchmark", "",
          f"Scene `{SCENE.relative_to(ROOT)}`; {versions}; {os.cpu_count()} cores; serial; "
          f"total benchmark wall time {total:.1f} s; generated by `benchmarks/inflation.py` on "
          f"{time.strftime('%Y-%m-%d %H:%M:%S')}.", "", markdown_table(rows), "", "## Notes", ""]
    md += [f"- {n}" for n in NOTES + ([auto_note] if auto_note else [])]
    md += ["", "## Not run", ""] + [f"- {n}" for n in NOT_RUN]
    md += ["", "## BLAS", ""] + [f"- {line}" for line in blas]
    md += ["", "## Defaults chosen and why", "", defaults, ""]
    from workbench.core.outputs import to_json, write_atomic
    write_atomic(OUT_DIR / "inflation.md", "\n".join(md))
    write_atomic(OUT_DIR / "inflation.json", to_json({
        "scene": str(SCENE.relative_to(ROOT)), "versions": versions, "cores": os.cpu_count(),
        "total_wall_s": total, "blas": blas, "not_run": NOT_RUN, "notes": NOTES,
        "defaults": defaults, "configurations": records,
    }))
    print(f"\nwrote {(OUT_DIR / 'inflation.md').relative_to(ROOT)} and {(OUT_DIR / 'inflation.json').relative_to(ROOT)}")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", metavar="CONFIG_JSON", help="run one configuration (internal: used by the parent)")
    parser.add_argument("--only", metavar="NAMES", help="comma-separated configuration names to run")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="seconds allowed per configuration")
    args = parser.parse_args()
    if args.one:
        record = run_one(json.loads(args.one))
        from mpi4py import MPI
        if MPI.COMM_WORLD.rank == 0:
            print(RESULT_TAG + json.dumps(record, default=float), flush=True)
        return 0
    return main_parent(args)


if __name__ == "__main__":
    sys.exit(main())
