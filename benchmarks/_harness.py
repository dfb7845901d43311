"""What the benchmark scripts share: child processes, process and BLAS/PETSc probes, tables, output files.

A benchmark that compares configurations runs each one as ``script --one CONFIG_JSON`` in a fresh
process (``run_child``), so that its peak resident memory (ru_maxrss, monotone within a process) and
its JIT time are its own; the child prints one ``RESULT_TAG`` line (``emit``). Every benchmark writes
its tables as Markdown, and its raw records as JSON, to ``docs/benchmarks/<name>.md`` / ``.json``
(``write_tables``, atomically); the README's prose is written by people from those tables.
``--smoke`` runs a benchmark at a tiny size with the warm form cache, so that the tests can check it
still runs; its files go to ``results/benchmarks/smoke/`` unless ``--out`` says otherwise.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import platform
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "benchmarks"
SMOKE = ROOT / "results" / "benchmarks" / "smoke"
RESULT_TAG = "BENCHMARK_RESULT "
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "OMPI_MCA_rmaps_base_oversubscribe": "1"}
#: LD_LIBRARY_PATH that makes the dynamic loader pick Debian's reference BLAS/LAPACK for one process,
#: whatever the alternatives system points libblas.so.3 at (checked in /proc/self/maps: column "BLAS").
REFERENCE_BLAS_PATH = "/usr/lib/x86_64-linux-gnu/blas:/usr/lib/x86_64-linux-gnu/lapack"
#: PETSc's leaf events of a direct solve: symbolic and numeric factorisation, triangular solves.
LU_EVENTS = ("MatLUFactorSym", "MatLUFactorNum", "MatSolve")
MUMPS_ORDERING_NAMES = {0: "amd", 1: "user", 2: "amf", 3: "scotch", 4: "pord", 5: "metis", 6: "qamd"}


# ------------------------------------------------------------------ command line

def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options every benchmark has: ``--smoke`` (tiny size, warm cache) and ``--out`` (where the tables go)."""
    parser.add_argument("--smoke", action="store_true", help="a tiny run that only checks the benchmark works")
    parser.add_argument("--out", type=Path, help=f"directory of the tables (default {DOCS.relative_to(ROOT)}, "
                                                 f"or {SMOKE.relative_to(ROOT)} with --smoke)")
    return parser


def arguments_or_child(doc: str, run_one, ranks: int, ranks_help: str) -> argparse.Namespace | None:
    """The parsed options of a benchmark with a ``--ranks`` option, or None after running ``run_one(cfg)`` when the
    process is one of its children (``--one CONFIG_JSON``)."""
    parser = add_arguments(argparse.ArgumentParser(description=doc.splitlines()[0]))
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--ranks", type=int, default=ranks, help=ranks_help)
    args = parser.parse_args()
    if args.one:
        run_one(json.loads(args.one))
        return None
    return args


def run_workbench(cfg: dict, scene: Path, settings: list[str], read):
    """Child, on every rank: ``workbench run scene --set ...`` (quiet) into a scratch directory all ranks share,
    removed after. On rank 0 the value of ``read(out)`` read from that directory; None on the other ranks, and on
    rank 0 after emitting the failure of a run that did not exit 0."""
    from mpi4py import MPI

    from workbench.core.cli import main

    comm = MPI.COMM_WORLD
    scratch = Path(comm.bcast(tempfile.mkdtemp(prefix=f"{Path(sys.argv[0]).stem}-") if comm.rank == 0 else None, root=0))
    try:
        out = scratch / "out"
        status = main(["run", str(scene), "--out", str(out), "--quiet", *[a for s in settings for a in ("--set", s)]])
        if comm.rank != 0:
            return None
        if status != 0:
            emit({**cfg, "status": "failed", "reason": f"workbench run exited with {status}"})
            return None
        return read(out)
    finally:
        comm.barrier()
        if comm.rank == 0:
            shutil.rmtree(scratch, ignore_errors=True)


def out_dir(args: argparse.Namespace) -> Path:
    return args.out or (SMOKE if args.smoke else DOCS)


def load_average() -> float:
    """The machine's 1-minute load average (above the core count, other processes shared the CPU)."""
    return os.getloadavg()[0]


# ------------------------------------------------------------------ this process

def cpu_seconds() -> float:
    """User + system CPU seconds of this process (all its threads)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def peak_rss_mib() -> float:
    """Peak resident memory of this process, MiB (Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def emit(record: dict) -> None:
    """The child's answer to its parent: one tagged JSON line, from rank 0."""
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        print(RESULT_TAG + json.dumps(record, default=float), flush=True)


def write_progress(path: str | None, snapshot: dict) -> None:
    """How far a child got, for its parent to report if it must kill it (atomic: a kill never leaves half)."""
    if path:
        with open(f"{path}.tmp", "w") as handle:
            json.dump(snapshot, handle, default=float)
        os.replace(f"{path}.tmp", path)


# ------------------------------------------------------------------ child processes

def _process_tree(pid: int) -> list[tuple[int, int, float]]:
    """(pid, resident bytes, CPU seconds) of ``pid`` and all its descendants, from /proc."""
    children: dict[int, list[int]] = {}
    stats: dict[int, tuple[int, float]] = {}
    tick, page = os.sysconf("SC_CLK_TCK"), os.sysconf("SC_PAGE_SIZE")
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as handle:
                fields = handle.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
        stats[int(entry)] = (int(fields[21]) * page, (int(fields[11]) + int(fields[12])) / tick)
    tree, stack = [], [pid]
    while stack:
        p = stack.pop()
        if p in stats:
            tree.append((p, *stats[p]))
        stack += children.get(p, [])
    return tree


def run_child(script: Path, cfg: dict, timeout: float, *, ranks: int = 1, cold_cache: bool = True,
              reference_blas: bool = False, memory_limit_mib: float | None = None,
              cpu_limit_s: float | None = None) -> dict:
    """Run ``script --one CFG`` (under ``mpirun -n ranks`` if ranks > 1) and return its record.

    ``cold_cache`` gives the child an empty FFCx/DOLFINx cache (``cfg["cache_dir"]``, the JIT time is a
    cold compile); ``reference_blas`` makes it load Debian's reference BLAS. The whole process tree is
    killed past ``timeout`` wall seconds, ``memory_limit_mib`` of resident memory or ``cpu_limit_s`` of
    CPU time; the record then says which, with the child's last progress snapshot (``partial``).
    Always in the record: ``wall_s``, ``load_average_1min`` (before, after), ``peak_tree_mib_polled``.
    """
    scratch = tempfile.mkdtemp(prefix=f"benchmark-{cfg.get('name', 'run')}-")
    progress_file = os.path.join(scratch, "progress.json")
    cfg = {**cfg, "progress_file": progress_file, "cache_dir": scratch if cold_cache else None}
    env = {**os.environ, **MPI_ENV}
    if cold_cache:
        env["XDG_CACHE_HOME"] = scratch
    if reference_blas:
        env["LD_LIBRARY_PATH"] = REFERENCE_BLAS_PATH
    command = [sys.executable, str(script), "--one", json.dumps(cfg)]
    if ranks > 1:
        command = ["mpirun", "-n", str(ranks), *command]
    load_before, killed, peak = load_average(), None, 0
    start = time.perf_counter()
    with open(os.path.join(scratch, "stdout"), "w+") as out, open(os.path.join(scratch, "stderr"), "w+") as err:
        proc = subprocess.Popen(command, cwd=ROOT, env=env, stdout=out, stderr=err, text=True, start_new_session=True)
        while proc.poll() is None:
            tree = _process_tree(proc.pid)
            rss, cpu = sum(t[1] for t in tree), sum(t[2] for t in tree)
            peak = max(peak, rss)
            if time.perf_counter() - start > timeout:
                killed = f"timed out after {timeout:.0f} s (killed)"
            elif memory_limit_mib and rss > memory_limit_mib * 2**20:
                killed = f"resident memory above {memory_limit_mib:.0f} MiB (killed)"
            elif cpu_limit_s and cpu > cpu_limit_s:
                killed = f"CPU time above {cpu_limit_s:.0f} s (killed)"
            if killed:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                break
            time.sleep(0.25)
        wall = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    lines = [line for line in stdout.splitlines() if line.startswith(RESULT_TAG)]
    if killed:
        record = {**cfg, "status": "failed", "reason": killed}
        try:
            with open(progress_file) as handle:
                record.update(json.load(handle), partial=True)
        except (OSError, ValueError):
            pass
    elif lines:
        record = json.loads(lines[-1][len(RESULT_TAG):])
    else:
        tail = [line for line in stderr.strip().splitlines() if not line.startswith("INFO:")][-3:]
        record = {**cfg, "status": "failed",
                  "reason": f"subprocess exited with code {proc.returncode}: {' | '.join(tail) or 'no output'}"}
    shutil.rmtree(scratch, ignore_errors=True)
    record.pop("cache_dir", None)
    record.pop("progress_file", None)
    record.update(wall_s=wall, load_average_1min=[load_before, load_average()], peak_tree_mib_polled=peak / 2**20)
    return record


def use_cache_dir(cfg: dict) -> None:
    """In a child, before DOLFINx compiles anything: send the JIT to ``cfg["cache_dir"]`` (None: the usual cache)."""
    if cfg.get("cache_dir"):
        from workbench.fem import compat

        compat.JIT_OPTIONS = {**compat.JIT_OPTIONS, "cache_dir": os.path.join(cfg["cache_dir"], "fenics")}


# ------------------------------------------------------------------ BLAS, PETSc and quadrature probes

def loaded_blas() -> list[str]:
    """BLAS/LAPACK shared objects mapped into this process (resolved paths)."""
    found = set()
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                path = line.split()[-1] if len(line.split()) >= 6 else ""
                if re.search(r"blas|lapack|mkl|blis", os.path.basename(path)) and ".cpython-" not in path:
                    found.add(os.path.realpath(path))
    except OSError:
        pass
    return sorted(found)


def blas_label(loaded: list[str] | None) -> str:
    """Which BLAS a process had mapped: OpenBLAS, reference (Debian's libblas3) or unknown."""
    names = " ".join(loaded or [])
    if "openblas" in names:
        return "OpenBLAS"
    return "reference" if "/blas/libblas" in names else "unknown"


def blas_note(loaded_in_child: list[str]) -> list[str]:
    """What the alternatives system selects, what numpy and PETSc link, and what a child had mapped."""
    lines = []
    for name in ("libblas.so.3-x86_64-linux-gnu", "liblapack.so.3-x86_64-linux-gnu"):
        try:
            query = subprocess.run(["update-alternatives", "--query", name], capture_output=True, text=True).stdout
            value = next((q.split(":", 1)[1].strip() for q in query.splitlines() if q.startswith("Value:")), "not found")
        except OSError as error:
            value = f"update-alternatives unavailable ({error})"
        lines.append(f"update-alternatives {name}: Value: {value}")
    import numpy
    import numpy.core._multiarray_umath as numpy_core
    from petsc4py import PETSc  # noqa: F401  (maps libpetsc and its BLAS/LAPACK into this process)

    lines.append(f"numpy {numpy.__version__} from {Path(numpy.__file__).parent}")
    with open("/proc/self/maps") as maps:
        petsc = next((m.split()[-1] for m in maps if "libpetsc" in m.split()[-1]), None)
    for label, target in (("numpy", numpy_core.__file__), ("petsc", petsc)):
        needed = _needed_blas(target)
        if needed:
            lines.append(f"{label} links: {', '.join(needed)}")
    lines.append("BLAS/LAPACK objects mapped after importing numpy + petsc4py: " + (", ".join(loaded_blas()) or "none found"))
    if loaded_in_child:
        lines.append("BLAS/LAPACK objects mapped in a benchmark subprocess (dolfinx loaded): " + ", ".join(loaded_in_child))
    threads = {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS") if k in os.environ}
    lines.append(f"thread variables: {threads or 'OPENBLAS_NUM_THREADS / OMP_NUM_THREADS unset'}")
    return lines


def _needed_blas(target: str | None) -> list[str]:
    """The ldd lines of ``target`` that name BLAS/LAPACK, with their resolved paths."""
    if not target or not shutil.which("ldd"):
        return []
    found = []
    for line in subprocess.run(["ldd", target], capture_output=True, text=True).stdout.splitlines():
        parts = line.split("=>")
        if len(parts) == 2 and re.search(r"blas|lapack", parts[0]):
            found.append(f"{parts[0].strip()} -> {os.path.realpath(parts[1].split('(')[0].strip())}")
    return found


def petsc_event_seconds(names) -> dict[str, float]:
    """Wall seconds PETSc's log spent in each named event (PETSc.Log.begin() must have been called)."""
    from petsc4py import PETSc

    return {name: PETSc.Log.Event(name).getPerfInfo()["time"] for name in names}


def mumps_statistics(ksp) -> dict:
    """The last MUMPS factorisation: ordering actually used (INFOG(7)), factor entries (INFOG(29)), flops (RINFOG(3))."""
    factor = ksp.getPC().getFactorMatrix()
    entries = factor.getMumpsInfog(29)  # negative: in millions
    used = factor.getMumpsInfog(7)
    return {"ordering_used": MUMPS_ORDERING_NAMES.get(used, str(used)),
            "factor_entries": float(entries if entries >= 0 else -entries * 1e6),
            "elimination_flops": float(factor.getMumpsRinfog(3))}


def estimated_quadrature(form, u) -> dict:
    """The quadrature degrees FFCx picks for ``form`` and its Jacobian without metadata, and their point counts."""
    import basix
    import ufl

    def degrees(f) -> dict[str, int]:
        data = ufl.algorithms.compute_form_data(
            f, do_apply_function_pullbacks=True, do_apply_integral_scaling=True,
            do_apply_geometry_lowering=True, preserve_geometry_types=(ufl.classes.Jacobian,),
            do_apply_restrictions=True, do_append_everywhere_integrals=False, complex_mode=False)
        out: dict[str, int] = {}
        for idata in data.integral_data:
            for integral in idata.integrals:
                estimated = integral.metadata()["estimated_polynomial_degree"]
                degree = int(max(estimated if isinstance(estimated, (list, tuple)) else [estimated]))
                out[idata.integral_type] = max(degree, out.get(idata.integral_type, 0))
        return out

    cells = {"cell": basix.CellType.tetrahedron, "exterior_facet": basix.CellType.triangle}
    jacobian = ufl.derivative(form, u, ufl.TrialFunction(u.function_space))
    result = {name: {kind: {"degree": deg, "points": int(basix.make_quadrature(cells[kind], deg)[0].shape[0])}
                     for kind, deg in degrees(f).items()}
              for name, f in (("residual", form), ("jacobian", jacobian))}
    result["q4_points"] = {kind: int(basix.make_quadrature(cell, 4)[0].shape[0]) for kind, cell in cells.items()}
    return result


# ------------------------------------------------------------------ tables and files

def fmt(value, spec: str, missing: str = "—") -> str:
    return missing if value is None else format(value, spec)


def markdown_table(columns: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows])


def text_table(columns: list[str], rows: list[list[str]]) -> str:
    """Columns padded to their widest cell; the last column (often a long status) is not padded."""
    widths = [max(len(columns[i]), *(len(row[i]) for row in rows)) for i in range(len(columns) - 1)]

    def line(cells: list[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths)) + "  " + cells[-1]

    return "\n".join([line(columns), line(["-" * w for w in widths] + ["-" * 6]), *map(line, rows)])


def versions() -> str:
    import dolfinx
    from petsc4py import PETSc

    return (f"DOLFINx {dolfinx.__version__}, PETSc {'.'.join(map(str, PETSc.Sys.getVersion()))}, "
            f"Python {platform.python_version()}")


def write_tables(directory: Path, name: str, title: str, tables: list[tuple[str, list[str], list[list[str]]]],
                 notes: dict[str, list[str]], data: dict, *, total_s: float, complete: bool = True) -> Path:
    """Write ``directory/name.md`` (the tables, then one bulleted section per ``notes`` entry) and ``name.json``
    (``data``), each atomically; an incomplete run (``complete`` False) says so in its first line. Returns the .md."""
    from workbench.core.outputs import to_json, write_atomic

    directory.mkdir(parents=True, exist_ok=True)
    command = " ".join(["benchmarks/" + Path(sys.argv[0]).name, *sys.argv[1:]])
    generated = time.strftime("%Y-%m-%d %H:%M")
    md = [f"# {title}", "",
          f"Generated by `{command}` on {generated}; {versions()}; {os.cpu_count()} cores "
          f"({platform.node()}); {'total' if complete else 'INCOMPLETE, so far'} {total_s:.0f} s; 1-minute load "
          f"average {load_average():.1f} at the end.", ""]
    for heading, columns, rows in tables:
        md += ([f"## {heading}", ""] if heading else []) + [markdown_table(columns, rows), ""]
    for heading, items in notes.items():
        md += [f"## {heading}", ""] + [f"- {item}" for item in items] + [""]
    write_atomic(directory / f"{name}.md", "\n".join(md))
    write_atomic(directory / f"{name}.json", to_json({"title": title, "command": command, "generated": generated, "complete": complete,
                                                      "total_wall_s": total_s, "cores": os.cpu_count(), **data}))
    write_atomic(directory / "README.md", index_markdown(directory))
    return directory / f"{name}.md"


def report(args, name: str, title: str, columns: list[str], rows: list[list[str]], notes: list[str], records: list,
           start_s: float) -> None:
    """Print one table and its notes, and write them with the records (write_tables, section "Notes")."""
    print(text_table(columns, rows) + "\n\n" + "\n".join(notes))
    path = write_tables(out_dir(args), name, title, [("", columns, rows)], {"Notes": notes},
                        {"columns": columns, "rows": rows, "records": records}, total_s=time.perf_counter() - start_s)
    print(f"\nwrote {path} and its .json")


def index_markdown(directory: Path) -> str:
    """The benchmarks page: one line per table in ``directory`` (its title, the command that wrote it, when)."""
    lines = ["# Benchmarks", "",
             "Each page here is written by its script in `benchmarks/` (this index too, by every one of them). Ratios",
             "measured within one run are the numbers to quote: the machines are shared.", "",
             "| page | written by | on |", "|---|---|---|"]
    scripts = {path.name: path for path in Path(__file__).parent.glob("[!_]*.py")}
    for path in sorted(directory.glob("*.json")):
        record = json.loads(path.read_text())
        lines.append(f"| [{record['title']}]({path.stem}.md) | `{record['command']}` | {record['generated']} |")
        scripts.pop(record["command"].split()[0].removeprefix("benchmarks/"), None)
    if scripts:
        lines += ["", "Scripts without a page here yet (run one to write it):", "",
                  *(f"- `benchmarks/{name}`: {_summary_line(path)}" for name, path in sorted(scripts.items()))]
    return "\n".join(lines) + "\n"


def _summary_line(script: Path) -> str:
    """The first line of a script's module docstring: what it measures."""
    return (ast.get_docstring(ast.parse(script.read_text())) or "").split("\n", 1)[0]
