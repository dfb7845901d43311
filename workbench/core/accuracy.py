"""``workbench study accuracy``: what accuracy costs, measured on a ladder of resolutions.

A ladder (``Study.ladder``, ``workbench.core.ladder``) is a few families of resolution
choices (mesh size, element degree, geometric order, sector, time step,
rho_inf); each level of a family runs the scene through ``workbench run`` in
a fresh subprocess, so its peak resident memory (``os.wait4``'s ru_maxrss)
is its own. Each level records DOFs, the wall time split into meshing,
form compilation, assembly and solve, peak memory, the quantity of
interest, its error against the best reference (the study's exact or
independent 1D reference where the summary has one, otherwise Richardson
extrapolation from the three finest levels of the last, main family; the
output says which) and the observed convergence order within its family.

Writes ``accuracy.json`` (``levels``), ``accuracy.csv``, ``accuracy.md`` and
``accuracy.png`` (error against wall time, log-log, one curve per family,
the Pareto front marked).
"""

from __future__ import annotations

import csv
import ctypes
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from workbench.core.ladder import Family, Ladder, level_label
from workbench.core.outputs import to_json, write_atomic
from workbench.core.presets import choose_presets, effective_settings, measured_shell, resolution_overrides
from workbench.core.sweep import case_status

# Every level: no fields or plots (their cost is not the solver's), no preset (the level sets the resolution).
LEVEL_SETTINGS = ("output.fields=false", "output.plots=false", 'solver.accuracy=""')


def _die_with_parent() -> None:
    """In the child: Linux sends it SIGKILL when the ladder's process dies (prctl PR_SET_PDEATHSIG), so a ladder
    killed outright leaves no level running."""
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)


def run_level(scene_path: Path, overrides: list[str], directory: Path, ranks: int) -> dict:
    """Run one level in a fresh process; its exit code, process wall time (s) and peak resident memory (MiB)."""
    command = [sys.executable, "-m", "workbench", "run", str(scene_path), "--out", str(directory), "--quiet"]
    command += [part for text in overrides for part in ("--set", text)]
    if ranks > 1:
        command = ["mpirun", "-n", str(ranks), *command]
    directory.parent.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    start = time.perf_counter()
    with open(directory.parent / f"{directory.name}.stderr", "w") as stderr:
        # os.environ, not the inherited environment: this process's MPI (a singleton) has added PMIX_* and OMPI_*
        # variables to its C environment, with which a child mpirun exits 1 at once, silently (every --ranks N > 1
        # level failed); os.environ is the environment from before MPI started.
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr, preexec_fn=_die_with_parent,
                                   env=dict(os.environ))
        try:
            _, status, usage = os.wait4(process.pid, 0)
        except BaseException:  # interrupted or failing: the level must not run on without its ladder
            process.kill()
            process.wait()
            raise
    process.returncode = os.waitstatus_to_exitcode(status)
    return {"exit_code": process.returncode, "process_wall_time_s": time.perf_counter() - start,
            "cpu_time_s": usage.ru_utime + usage.ru_stime,  # the level's processes, mpirun's ranks included
            "peak_memory_mib": usage.ru_maxrss / 1024.0, "load_average": {"start": load, "end": os.getloadavg()}}


def measure_level(scene_path: Path, inner_radius: float, family: Family, settings: dict, directory: Path,
                  ladder_settings: tuple[str, ...], extra: list[str], ranks: int, say) -> dict:
    """One level's record (skipped, and read back, when it finished before with the same overrides)."""
    overrides = [*LEVEL_SETTINGS, *ladder_settings, *extra, *resolution_overrides(settings, inner_radius)]
    measured_file = directory.parent / f"{directory.name}.measured.json"
    summary = case_status(directory)
    measured = json.loads(measured_file.read_text()) if measured_file.is_file() else None
    if summary is None or measured is None or measured.get("overrides") != overrides:
        measured = {"overrides": overrides, **run_level(scene_path, overrides, directory, ranks)}
        write_atomic(measured_file, to_json(measured))
        summary = case_status(directory) or {"converged": False, "failure": f"exit {measured['exit_code']}, no summary"}
    timings = summary.get("timings_s", {})
    record = {"family": family.name, "label": level_label(settings), "settings": settings,
              "directory": directory.name, "converged": bool(summary.get("converged")),
              "failure": summary.get("failure", ""), "dofs": summary.get("dofs"),
              "elements_through_thickness": summary.get("mesh", {}).get("elements_through_thickness"),
              "mesh_size": summary.get("mesh", {}).get("mesh_size"),
              "time_step": summary.get("results", {}).get("time_step"),
              "mesh_s": timings.get("mesh"), "compile_s": timings.get("compile"),
              "assembly_s": (timings.get("assemble_residual", 0.0) + timings.get("assemble_jacobian", 0.0)) if timings else None,
              "solve_s": (timings.get("solve", 0.0) + timings.get("eigensolve", 0.0)) if timings else None,
              "wall_time_s": summary.get("wall_time_s"), "process_wall_time_s": measured["process_wall_time_s"],
              "cpu_time_s": measured.get("cpu_time_s"),
              "peak_memory_mib": measured["peak_memory_mib"], "load_average": measured.get("load_average"),
              "summary": summary}
    state = "ok" if record["converged"] else f"FAILED: {record['failure']}"
    say(f"  {family.name}: {record['label']}: {state}, {record['dofs']} dofs, {record['wall_time_s'] or 0:.1f} s")
    return record


def richardson(sizes: list[float], values: list[float]) -> tuple[float, float]:
    """(extrapolated value, observed order) from three levels q(s) = q* + C s^p (s decreasing)."""
    (s1, s2, s3), (q1, q2, q3) = sizes[-3:], values[-3:]
    ratio = (q1 - q2) / (q2 - q3)
    if not ratio > 0:
        raise ValueError("the three finest levels do not converge monotonically: no Richardson extrapolation")

    def mismatch(p: float) -> float:
        return (s1 ** p - s2 ** p) / (s2 ** p - s3 ** p) - ratio

    low, high = 0.05, 12.0
    if mismatch(low) * mismatch(high) > 0:
        raise ValueError("the observed order is outside 0.05-12: no Richardson extrapolation")
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if mismatch(low) * mismatch(mid) > 0 else (low, mid)
    p = 0.5 * (low + high)
    return q3 - (q2 - q3) * s3 ** p / (s2 ** p - s3 ** p), p


def _size(record: dict, size: str) -> float | None:
    return record["time_step"] if size == "dt" else record["mesh_size"]


def judge(ladder: Ladder, families: list[tuple[Family, list[dict]]]) -> dict:
    """Fill each record's value, error, observed order and Pareto flag; return the reference used."""
    records = [r for _, group in families for r in group]
    name, key = ladder.reference
    for r in records:
        r["value"] = r["summary"].get("results", {}).get(ladder.quantity) if r["converged"] else None
        r["reference_value"] = r["summary"].get("reference", {}).get(name, {}).get(key) if r["converged"] else None
    exact = [r["reference_value"] for r in records if r["reference_value"] is not None]
    if exact and len(exact) == sum(r["converged"] for r in records):
        reference = {"kind": "independent", "name": name, "text": ladder.reference_text, "value": exact[0]}
        for r in records:
            r["reference_value"] = r["reference_value"] if r["converged"] else None
    else:
        family, group = families[-1]
        done = [r for r in group if r["converged"]]
        try:  # failed levels are the ladder's result (exit 1, recorded), not a crash of the ladder
            if len(done) < 3:
                raise ValueError(f"{len(done)} of the {len(group)} levels of {family.name!r} converged, "
                                 f"Richardson extrapolation needs three")
            value, order = richardson([_size(r, family.size) for r in done], [r["value"] for r in done])
            reference = {"kind": "richardson", "name": "richardson",
                         "text": f"Richardson extrapolation of the three finest levels of {family.name!r} (order {order:.2f})",
                         "value": value}
        except ValueError as error:
            value, reference = None, {"kind": "none", "name": "no", "text": f"no reference ({error})", "value": None}
        for r in records:
            r["reference_value"] = value if r["converged"] else None
    for r in records:
        r["error"] = abs(r["value"] - r["reference_value"]) / abs(r["reference_value"]) \
            if r["converged"] and r["reference_value"] is not None else None
    for family, group in families:
        previous = None
        for r in group:
            r["order"] = None
            if r["converged"] and previous is not None and r["error"] and previous["error"]:
                s0, s1 = _size(previous, family.size), _size(r, family.size)
                if s0 and s1 and s0 != s1:
                    r["order"] = math.log(previous["error"] / r["error"]) / math.log(s0 / s1)
            previous = r if r["converged"] else previous
    done = [r for r in records if r["converged"] and r["error"] is not None]
    for r in records:
        r["pareto"] = r in done and not any(
            o["wall_time_s"] <= r["wall_time_s"] and o["error"] <= r["error"]
            and (o["wall_time_s"] < r["wall_time_s"] or o["error"] < r["error"]) for o in done)
    return reference


COLUMNS = ("family", "label", "dofs", "elements_through_thickness", "mesh_size", "time_step", "mesh_s", "compile_s",
           "assembly_s", "solve_s", "wall_time_s", "process_wall_time_s", "cpu_time_s", "peak_memory_mib", "value", "error",
           "order", "pareto", "converged", "failure")


def csv_text(levels: list[dict]) -> str:
    """The levels' COLUMNS as CSV (floats to 12 digits, missing values empty)."""
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(COLUMNS)
    for r in levels:
        values = [r.get(k) for k in COLUMNS]  # a ladder measured before a column existed lacks it
        writer.writerow(["" if v is None else f"{v:.12g}" if isinstance(v, float) else v for v in values])
    return text.getvalue()


def _cell(value, spec: str) -> str:
    return "—" if value is None else format(value, spec)


def markdown_table(study: dict) -> str:
    """The levels as a Markdown table, Pareto levels in bold, presets named."""
    named: dict[str, str] = {}
    for name, p in study["presets"].items():
        named[p["label"]] = f"{named[p['label']]}, {name}" if p["label"] in named else name
    lines = ["| family | level | DOFs | elements through thickness | mesh s | compile s | assembly s | solve s "
             "| wall s | CPU s | peak MiB | " + study["quantity"] + " | error | order | preset |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in study["levels"]:
        label = f"**{r['label']}**" if r["pareto"] else r["label"]
        if not r["converged"]:
            lines.append(f"| {r['family']} | {label} | failed: {r['failure']} |" + " |" * 12)
            continue
        lines.append(" | ".join([
            f"| {r['family']}", label, str(r["dofs"]), _cell(r["elements_through_thickness"], ".2f"),
            _cell(r["mesh_s"], ".2f"), _cell(r["compile_s"], ".2f"), _cell(r["assembly_s"], ".2f"),
            _cell(r["solve_s"], ".2f"), _cell(r["wall_time_s"], ".1f"), _cell(r.get("cpu_time_s"), ".1f"),
            _cell(r["peak_memory_mib"], ".0f"),
            _cell(r["value"], ".7g"), _cell(r["error"], ".2e"), _cell(r["order"], ".2f"),
            named.get(r["label"], "") + " |"]))
    return "\n".join(lines) + "\n"


def accuracy_plot(study: dict, path: Path) -> None:
    """Error against cost, log-log, one curve per family, the Pareto front (in wall time) as a dashed line:
    the cost as the run's wall seconds (left) and as the CPU seconds of its processes (right), which a loaded
    machine inflates less."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.4), sharey=True)
    done = [r for r in study["levels"] if r["converged"] and r["error"]]
    names: dict[str, list[str]] = {}
    for name, preset in study["presets"].items():
        names.setdefault(preset["label"], []).append(name)
    for ax, key, label in ((axes[0], "wall_time_s", "wall time (s)"), (axes[1], "cpu_time_s", "CPU time of the processes (s)")):
        timed = [r for r in done if r.get(key)]
        for family in dict.fromkeys(r["family"] for r in timed):
            group = [r for r in timed if r["family"] == family]
            ax.loglog([r[key] for r in group], [r["error"] for r in group], "o-", label=family, ms=4)
        front = sorted((r for r in timed if r["pareto"]), key=lambda r: r[key])
        ax.loglog([r[key] for r in front], [r["error"] for r in front], "s--", color="black", mfc="none",
                  ms=9, lw=0.8, label="Pareto front (wall time)")
        by_label = {r["label"]: r for r in timed}
        for together in names.values():
            level = by_label.get(study["presets"][together[0]]["label"])
            if level:
                ax.annotate(", ".join(together), (level[key], level["error"]), textcoords="offset points",
                            xytext=(6, 6), fontsize=8)
        ax.set_xlabel(label)
        ax.grid(True, which="both", lw=0.3)
    ax = axes[0]
    ax.set_ylabel(f"relative error of the {study['quantity']}")
    ax.set_title(f"{study['scene']}: error against {study['reference']['name']} reference", fontsize=10)
    ax.legend(fontsize=7)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=90, bbox_inches="tight")
    plt.close(fig)
    write_atomic(path, tmp.read_bytes())
    tmp.unlink()


def load_range(levels: list[dict], earlier: dict | None) -> dict | None:
    """The 1-minute load average over the levels' runs: {"low", "high"} (levels measured before this field
    existed keep the range of the accuracy.json they came with, ``earlier``)."""
    loads = [value[0] for r in levels if r["load_average"] for value in r["load_average"].values()]
    if not loads:
        return earlier and {"low": min(earlier["start"][0], earlier["end"][0]) if "start" in earlier else earlier["low"],
                            "high": max(earlier["start"][0], earlier["end"][0]) if "start" in earlier else earlier["high"]}
    return {"low": min(loads), "high": max(loads)}


def study_accuracy(scene_path: Path, scene, out: Path, extra: list[str], families: list[str], ranks: int,
                   say=print) -> dict:
    """Run the ladder of ``scene``'s study into ``out`` and write accuracy.json, .csv, .md and .png."""
    from workbench.studies.registry import study as find_study

    study_of_scene = find_study(scene.study.type)
    ladder = study_of_scene.ladder
    chosen = [f for f in ladder.families if not families or f.name in families]
    out.mkdir(parents=True, exist_ok=True)
    previous = out / "accuracy.json"
    previous = json.loads(previous.read_text()) if previous.is_file() else {}
    measured = []
    for i, family in enumerate(chosen):
        group = [measure_level(scene_path, scene.geometry.inner_radius, family, settings,
                               out / "levels" / f"{i}{j:02d}", ladder.settings, extra, ranks, say)
                 for j, settings in enumerate(family.levels)]
        measured.append((family, group))
    reference = judge(ladder, measured)
    levels = [{k: v for k, v in r.items() if k != "summary"} for _, group in measured for r in group]
    study = {"scene": scene.name, "source": str(scene_path), "study": scene.study.type,
             "shell": measured_shell(scene), "quantity": ladder.quantity,
             "quantity_label": ladder.label, "reference": reference, "settings": [*ladder.settings, *extra],
             "settings_text": ladder.settings_text, "ranks": ranks,
             "families": [{"name": f.name, "size": f.size} for f in chosen], "levels": levels,
             "load_average": load_range(levels, previous.get("load_average")), "cpus": os.cpu_count(),
             "wall_time_s": sum(r["process_wall_time_s"] for r in levels)}
    study["presets"] = choose_presets(levels, study_of_scene.target_error, effective_settings(scene), chosen[-1].name)
    write_atomic(out / "accuracy.json", to_json(study))
    write_atomic(out / "accuracy.csv", csv_text(levels))
    write_atomic(out / "accuracy.md", markdown_table(study))
    accuracy_plot(study, out / "accuracy.png")
    return study


BEGIN, END = "<!-- accuracy:begin -->", "<!-- accuracy:end -->"


def readme_region(studies: list[dict], images: dict[str, str]) -> str:
    """The generated "What accuracy costs" text: per study its reference, table, plot; then the presets."""
    lines = ["", "Generated by `make accuracy-docs` (`workbench study accuracy runs/inflation.toml runs/collapse.toml "
             "runs/modes.toml --readme docs/accuracy/README.md`); do not edit by hand. Each level ran in its own process (peak MiB "
             "is its ru_maxrss); wall s is the run's own time (references, mesh, JIT, assembly, solve, outputs), "
             "compile s the JIT's (near zero once the form is in the cache); order is the observed order in the "
             "family's h or time step; bold levels are on the Pareto front (no level is both faster and more "
             "accurate). Timings are on a machine shared with other work: compare rows of one table.", ""]
    for study in studies:
        load = study["load_average"]
        lines += [f"### {study['study']}: {study['quantity_label']} (`{study['source']}`)", "",
                  f"Error against {study['reference']['text']} ({study['reference']['kind']}, "
                  f"{_cell(study['reference']['value'], '.8g')}). Measured {len(study['levels'])} levels in "
                  f"{study['wall_time_s']:.0f} s of processes on {study['cpus']} cores shared with other work "
                  f"(1-minute load average {load['low']:.1f}-{load['high']:.1f})"
                  + (f"; {study['settings_text']}" if study["settings_text"] else "") + ".", "",
                  markdown_table(study), f"![{study['study']}: error against wall time]({images[study['study']]})", ""]
    lines += ["### Presets", "",
              "`workbench run SCENE --accuracy draft|standard|fine` (scene key `solver.accuracy`). Chosen from the "
              "main (last) family of each ladder above (`workbench.core.presets`): standard is its cheapest level with at "
              "most half the target error (inflation 0.1 %, collapse 0.5 %, modes 0.1 %), draft the cheapest within "
              "ten times the target, fine its most accurate level, none coarser than h = 0.15 R_I (on h = 0.3 the "
              "solve converges but writing the fields fails: DOLFINx's XDMF pull-back does not converge on those "
              "distorted curved cells; the ladders run without fields); default is the scenes' own resolution where a "
              "ladder measured it. The wall times are the ladders' (the collapse's for 0.4 periods). Every run's summary.json has `accuracy`: the preset, "
              "`error_estimate` (2 x the measured error of its level on the headline scene, null at a resolution "
              "not measured) and the run's wall time and DOFs.", "",
              "| study | preset | resolution | DOFs | error (measured) | wall s | peak MiB |", "|---|---|---|---|---|---|---|"]
    for study in studies:
        for name, p in study["presets"].items():
            lines.append(f"| {study['study']} | {name} | {p['label']} | {p['dofs']} | {p['error']:.2e} | "
                         f"{p['wall_time_s']:.1f} | {p['peak_memory_mib']:.0f} |")
    return "\n".join(lines) + "\n"


def write_readme(readme: Path, region: str) -> None:
    """Replace only the text between the accuracy markers of ``readme`` (read just before, written atomically)."""
    text = readme.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ValueError(f"{readme}: needs one {BEGIN} followed by one {END}")
    head, rest = text.split(BEGIN)
    write_atomic(readme, head + BEGIN + "\n" + region + rest[rest.index(END):])


def study_accuracy_command(args, comm, say) -> int:
    """``workbench study accuracy``: validate every level of every scene (exit 2), then run the ladders."""
    from workbench.core.prepare import prepare
    from workbench.core.scene_format import load_scene
    from workbench.core.schema import SceneError
    from workbench.studies import registry

    if comm.size > 1:
        say("error: study accuracy: run it serially; each level runs on --ranks N ranks of its own", sys.stderr)
        return 2
    plans = []
    try:
        if args.ranks < 1:
            raise ValueError(f"--ranks: must be at least 1, got {args.ranks}")
        if args.out and len(args.scenes) > 1:
            raise ValueError("--out: give one scene with --out (several scenes go to results/accuracy/<name>)")
        for path in args.scenes:
            scene = load_scene(path, [*args.overrides, *LEVEL_SETTINGS])
            ladder = registry.study(scene.study.type).ladder
            if ladder is None:
                laddered = [s.name for s in registry.STUDIES if s.ladder is not None]
                raise ValueError(f"{path}: study.type: no accuracy ladder for {scene.study.type!r} "
                                 f"(only {', '.join(map(repr, laddered))})")
            unknown = set(args.families) - {f.name for f in ladder.families}
            if unknown:
                raise ValueError(f"--family: {', '.join(map(repr, sorted(unknown)))} not in the {scene.study.type} "
                                 f"ladder ({', '.join(repr(f.name) for f in ladder.families)})")
            for family in ladder.families:
                for settings in family.levels:
                    prepare(path, [*args.overrides, *LEVEL_SETTINGS, *ladder.settings,
                                   *resolution_overrides(settings, scene.geometry.inner_radius)])
            plans.append((path, scene))
    except (SceneError, ValueError) as error:
        say(f"error: {error}", sys.stderr)
        return 2
    if args.readme is not None and not args.readme.is_file():
        say(f"error: --readme: no such file {args.readme}", sys.stderr)
        return 2
    studies = []
    for path, scene in plans:
        out = args.out or Path("results") / "accuracy" / scene.name
        say(f"accuracy ladder of {path} ({scene.study.type}) -> {out}")
        study = study_accuracy(path, scene, out, args.overrides, args.families, args.ranks, say)
        say(f"{scene.name}: {len(study['levels'])} levels, error {_cell(study['levels'][0]['error'], '.2e')} -> "
            f"{_cell(study['levels'][-1]['error'], '.2e')} against the {study['reference']['name']} reference; "
            f"{out / 'accuracy.json'}")
        studies.append((out, study))
    if args.readme is not None:
        docs = args.readme.parent
        images = {}
        for out, study in studies:
            write_atomic(docs / f"{study['study']}.png", (out / "accuracy.png").read_bytes())
            write_atomic(docs / f"{study['study']}.json", (out / "accuracy.json").read_text())
            images[study["study"]] = f"{study['study']}.png"
        write_readme(args.readme, readme_region([s for _, s in studies], images))
        say(f"rewrote the accuracy section of {args.readme}; plots and ladders beside it")
    failed = [r for _, s in studies for r in s["levels"] if not r["converged"]]
    return 1 if failed else 0
