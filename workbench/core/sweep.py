"""Parameter sweeps: one base scene (or several), lists or grids of dotted-key values, many runs.

A sweep file (TOML) says what to vary::

    [sweep]
    base = "modes.toml"                 # or a list; paths relative to the sweep file
    set = ["output.fields=false"]       # overrides for every case
    parallel = "split"                  # "split": cases spread over the ranks; "all": each case on all ranks
    ranks_per_case = 1                  # split only: the size of each case's communicator

    [grid]                              # every combination of these
    "material.poisson_ratio" = [0.3, 0.4]

    [zip]                               # these together, one value of each per case (equal lengths)
    "material.shear_modulus" = [10e6, 20e6]
    "load.inner_pressure" = [1e5, 2e5]

``[[sweep.bases]]`` tables (``scene``, ``set``) give each base scene its own
overrides, applied after the swept values. ``[plot]`` (optional) draws
result columns against a swept key (see ``sweep_plot``). The tables of keys
below (``SWEEP_FIELDS`` and the others) describe the format once, for this
loader and for docs/sweep.schema.json, the JSON Schema TOML editors check
sweep files with.

Every case is validated (scene, study scope, cheap physics) before any case
runs. Each case runs through ``runner.run_scene`` into its own directory; a
case whose summary.json exists (written atomically, last) is skipped on a
rerun, so a killed sweep resumes, and an unfinished case that left a
checkpoint (``output.checkpoint_every``) continues from it; a case that fails is recorded with its
reason and the others go on. Rank 0 gathers every case's summary into
``sweep.csv`` and ``sweep.json``.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import re
import time
import tomllib
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mpi4py import MPI

from workbench.core.failures import INTERRUPTED_STATUS, InputError
from workbench.core.outputs import claim_directory, on_rank_0, to_json, write_atomic
from workbench.core.scene import Scene
from workbench.core.schema import SceneError

if TYPE_CHECKING:
    from workbench.studies.base import Study


@dataclass(frozen=True)
class SweepKey:
    """A key of a sweep file's table: its JSON type (or types), what it holds (with its default), whether it must be
    given, its choices or least value, and for an array the JSON type of its items or the keys of its tables."""

    type: str | tuple[str, ...]
    doc: str
    required: bool = False
    choices: tuple[str, ...] = ()
    minimum: int | None = None
    items: str | dict[str, SweepKey] | None = None


#: The tables of a sweep file and what each holds. These tables of keys are the one description of the format:
#: load_sweep refuses any other key and a value of another type, and workbench.core.scene_json_schema turns them
#: into docs/sweep.schema.json for TOML editors.
SWEEP_TABLES = {
    "sweep": "What to run: the base scene file(s), the overrides of every case, how the cases share the MPI ranks.",
    "grid": "Every combination of these: dotted scene keys to non-empty lists of values.",
    "zip": "These together, one value of each per case: dotted scene keys to non-empty lists of equal lengths.",
    "plot": "Optional: result columns of sweep.csv against a swept key, one line per [[plot.series]], drawn after the sweep.",
}
BASE_FIELDS = {
    "scene": SweepKey("string", "The base scene file, relative to the sweep file.", required=True),
    "set": SweepKey("array", "Overrides of this base's cases (key=value), applied after the swept values.", items="string"),
}
SWEEP_FIELDS = {
    "base": SweepKey(("string", "array"), "The base scene file, or a list of them, relative to the sweep file; "
                     "or give [[sweep.bases]] instead.", items="string"),
    "bases": SweepKey("array", "Base scenes with their own overrides, instead of `base`.", items=BASE_FIELDS),
    "set": SweepKey("array", "Overrides of every case (key=value), applied before the swept values.", items="string"),
    "parallel": SweepKey("string", "\"split\": the cases spread over the ranks; \"all\": each case on all ranks. "
                         "Default: \"split\".", choices=("split", "all")),
    "ranks_per_case": SweepKey("integer", "Under \"split\", the size of each case's communicator. Default: 1.", minimum=1),
    "name": SweepKey("string", "The sweep's name in sweep.json. Default: the sweep file's name without `.toml`."),
}
SERIES_FIELDS = {
    "column": SweepKey("string", "The sweep.csv column drawn.", required=True),
    "label": SweepKey("string", "The legend entry. Default: the column."),
    "scale_by": SweepKey("string", "A column to multiply by first, e.g. `time_scale_s` for a nondimensional time."),
    "study": SweepKey("string", "Only the rows of this study."),
    "style": SweepKey("string", "A matplotlib format string. Default: \"o-\"."),
}
PLOT_FIELDS = {
    "x": SweepKey("string", "The swept key on the horizontal axis.", required=True),
    "x_scale": SweepKey("number", "A factor on x, e.g. 1e-6 for MPa from Pa. Default: 1."),
    "x_label": SweepKey("string", "The horizontal axis label. Default: `x`."),
    "y_label": SweepKey("string", "The vertical axis label. Default: none."),
    "y_scale": SweepKey("number", "A factor on every series, e.g. 1e9 for ns from s. Default: 1."),
    "log_x": SweepKey("boolean", "A logarithmic horizontal axis. Default: false."),
    "series": SweepKey("array", "The lines drawn, one [[plot.series]] table each; rows that did not converge are left out.",
                       required=True, items=SERIES_FIELDS),
    "file": SweepKey("string", "The image file, in the sweep's output directory. Default: \"sweep.png\"."),
    "title": SweepKey("string", "The plot's title. Default: none."),
}
SWEEP_KEYS, PLOT_KEYS, SERIES_KEYS = set(SWEEP_FIELDS), set(PLOT_FIELDS), set(SERIES_FIELDS)
_PYTHON_TYPES = {"string": str, "number": (int, float), "integer": int, "boolean": bool, "array": list}
_TYPE_NAMES = {"string": "a string", "number": "a number", "integer": "an integer", "boolean": "true or false", "array": "an array"}


class SweepError(ValueError):
    """An invalid sweep file; the message names the file and the key or the case."""


@dataclass(frozen=True)
class Case:
    """One run of a sweep: its index, base scene file, swept values and the validated scene."""

    index: int
    base: Path
    values: dict
    scene: Scene
    study: Study

    @property
    def directory_name(self) -> str:
        """A stable, readable directory name: index, base, then key=value of the swept keys."""
        parts = [f"{key.rsplit('.', 1)[-1]}={_text(value)}" for key, value in self.values.items()]
        return re.sub(r"[^A-Za-z0-9_.=+-]", "_", "_".join([f"{self.index:03d}", self.base.stem, *parts]))


@dataclass(frozen=True)
class Sweep:
    """A parsed and validated sweep: its cases, parallel mode, plot specification."""

    name: str
    source: Path
    keys: tuple[str, ...]
    cases: tuple[Case, ...]
    parallel: str
    ranks_per_case: int
    plot: dict | None


def _text(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _override(key: str, value) -> str:
    return f"{key}={json.dumps(value) if isinstance(value, str) else repr(value)}"


def _need(condition: bool, source: Path, where: str, reason: str) -> None:
    if not condition:
        raise SweepError(f"{source}: {where}: {reason}")


def _value_lists(table: dict, source: Path, section: str) -> dict[str, list]:
    _need(isinstance(table, dict), source, section, "must be a table of dotted keys to lists of values")
    for key, values in table.items():
        _need(isinstance(values, list) and len(values) > 0, source, f"{section}.{key!r}",
              "must be a non-empty list of values")
    return table


def _bases(spec: dict, source: Path) -> list[tuple[Path, list[str]]]:
    """(scene file, its own overrides) of every base scene."""
    if "bases" in spec:
        _need("base" not in spec, source, "sweep.bases", "give either sweep.base or [[sweep.bases]], not both")
        _need(isinstance(spec["bases"], list) and spec["bases"], source, "sweep.bases", "must be a non-empty array of tables")
        bases = []
        for i, table in enumerate(spec["bases"]):
            _need(isinstance(table, dict) and _required(BASE_FIELDS) <= set(table) <= set(BASE_FIELDS), source,
                  f"sweep.bases[{i}]", "must be a table with `scene` (a file) and optional `set` (a list of key=value)")
            bases.append((table["scene"], table.get("set", [])))
    else:
        _need("base" in spec, source, "sweep", "missing sweep.base (the base scene file, relative to the sweep file)")
        names = spec["base"] if isinstance(spec["base"], list) else [spec["base"]]
        bases = [(name, []) for name in names]
    checked = []
    for name, sets in bases:
        _need(isinstance(name, str), source, "sweep.base", f"must be a file name, got {name!r}")
        _need(isinstance(sets, list) and all(isinstance(s, str) for s in sets), source, f"sweep.bases {name!r}.set",
              "must be a list of key=value strings")
        path = (source.parent / name).resolve()
        _need(path.is_file(), source, "sweep.base", f"no scene file {path}")
        checked.append((path, sets))
    return checked


def _combinations(raw: dict, source: Path) -> list[dict]:
    """The swept values of every case: the grid's product times the zipped rows."""
    grid = _value_lists(raw.get("grid", {}), source, "grid")
    zipped = _value_lists(raw.get("zip", {}), source, "zip")
    _need(bool(grid or zipped), source, "grid", "nothing to sweep: give a [grid] or a [zip] table")
    lengths = {len(values) for values in zipped.values()}
    _need(len(lengths) <= 1, source, "zip", f"the lists must have equal lengths, got {sorted(lengths)}")
    overlap = set(grid) & set(zipped)
    _need(not overlap, source, "zip", f"{', '.join(sorted(overlap))} both in [grid] and [zip]")
    rows = [dict(zip(zipped, row)) for row in zip(*zipped.values())] or [{}]
    product = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())]
    return [{**g, **z} for g in product for z in rows]


def load_sweep(path: str | Path, allow_large: bool = False) -> Sweep:
    """Parse the sweep file and validate every case (scene, study scope, cheap physics, the cost estimate unless
    ``allow_large``) before anything runs."""
    from workbench.core.prepare import prepare

    source = Path(path)
    try:
        raw = tomllib.loads(source.read_text())
    except FileNotFoundError:
        raise SweepError(f"{source}: no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise SweepError(f"{source}: not valid TOML: {error}") from None
    unknown = set(raw) - set(SWEEP_TABLES)
    _need(not unknown, source, ", ".join(sorted(unknown)), f"unknown table (allowed: {', '.join(f'[{t}]' for t in SWEEP_TABLES)})")
    spec = raw.get("sweep", {})
    _need(not (set(spec) - SWEEP_KEYS), source, "sweep", f"unknown key(s) {sorted(set(spec) - SWEEP_KEYS)}")
    shared = spec.get("set", [])
    _need(isinstance(shared, list) and all(isinstance(s, str) for s in shared), source, "sweep.set",
          "must be a list of key=value strings")
    parallel, modes = spec.get("parallel", "split"), SWEEP_FIELDS["parallel"].choices
    _need(parallel in modes, source, "sweep.parallel", f"must be {' or '.join(map(json.dumps, modes))}, got {parallel!r}")
    ranks_per_case, least = spec.get("ranks_per_case", 1), SWEEP_FIELDS["ranks_per_case"].minimum
    _need(isinstance(ranks_per_case, int) and ranks_per_case >= least, source, "sweep.ranks_per_case",
          f"must be an integer >= {least}, got {ranks_per_case!r}")
    plot = raw.get("plot")
    if plot is not None:
        _check_plot(plot, source)
    combos = _combinations(raw, source)
    bases = _bases(spec, source)
    _check_types(spec, SWEEP_FIELDS, source, "sweep")
    cases = []
    for base, own in bases:
        for values in combos:
            overrides = [*shared, *(_override(k, v) for k, v in values.items()), *own]
            index = len(cases)
            try:
                prepared = prepare(base, overrides, allow_large=allow_large)
            except (SceneError, ValueError) as error:
                raise SweepError(f"{source}: case {index} ({base.name}, "
                                 f"{', '.join(f'{k} = {_text(v)}' for k, v in values.items())}): {error}") from None
            cases.append(Case(index, base, values, prepared.scene, prepared.study))
    keys = tuple(dict.fromkeys(key for values in combos for key in values))
    return Sweep(spec.get("name", source.stem), source, keys, tuple(cases), parallel, ranks_per_case, plot)


def _required(keys: dict[str, SweepKey]) -> set[str]:
    return {name for name, key in keys.items() if key.required}


def _check_types(table: dict, keys: dict[str, SweepKey], source: Path, where: str) -> None:
    """Refuse a value whose JSON type is not its key's (nor an array item's, where the items have a type), naming the key.

    The tables of an array (``items`` keys) are checked by the caller, one by one. A boolean is no number here, as
    in JSON Schema; an integer is a number.
    """
    def of_type(value, json_type: str) -> bool:
        return isinstance(value, _PYTHON_TYPES[json_type]) and (json_type == "boolean" or not isinstance(value, bool))

    for name, value in table.items():
        key = keys[name]
        types = (key.type,) if isinstance(key.type, str) else key.type
        _need(any(of_type(value, t) for t in types), source, f"{where}.{name}",
              f"must be {' or '.join(_TYPE_NAMES[t] for t in types)}, got {value!r}")
        if isinstance(value, list) and isinstance(key.items, str):
            for i, item in enumerate(value):
                _need(of_type(item, key.items), source, f"{where}.{name}[{i}]", f"must be {_TYPE_NAMES[key.items]}, got {item!r}")


def _check_plot(plot: dict, source: Path) -> None:
    """The [plot] table's keys and types, checked before any case runs (the plot is drawn after the last)."""
    _need(isinstance(plot, dict) and _required(PLOT_FIELDS) <= set(plot), source, "plot",
          "needs `x` (a swept key) and [[plot.series]] tables")
    _need(not (set(plot) - PLOT_KEYS), source, "plot", f"unknown key(s) {sorted(set(plot) - PLOT_KEYS)}")
    _check_types(plot, PLOT_FIELDS, source, "plot")
    for i, series in enumerate(plot["series"]):
        _need(isinstance(series, dict) and _required(SERIES_FIELDS) <= set(series) and not (set(series) - SERIES_KEYS), source,
              f"plot.series[{i}]", f"needs `column`; allowed keys {sorted(SERIES_KEYS)}")
        _check_types(series, SERIES_FIELDS, source, f"plot.series[{i}]")


def case_status(directory: Path) -> dict | None:
    """The finished case's summary.json, or None if it has not finished (or was interrupted)."""
    path = directory / "summary.json"
    if not path.is_file():
        return None
    summary = json.loads(path.read_text())
    return None if summary.get("interrupted") else summary


def _resumable(case: Case, directory: Path) -> bool:
    """Whether an unfinished case left a checkpoint of the same scene to continue from (killed or SIGTERM)."""
    if not case.study.checkpoints:
        return False
    from workbench.solvers.checkpoint import check_resumable

    try:
        check_resumable(directory, case.scene.to_toml())
    except ValueError:
        return False
    return True


def _assignment(sweep: Sweep, comm: MPI.Comm) -> tuple[MPI.Comm, list[Case]]:
    """This rank's case communicator and its cases (round robin over the groups)."""
    if sweep.parallel == "all" or comm.size == 1:
        return comm, list(sweep.cases)
    size = min(sweep.ranks_per_case, comm.size)
    groups = comm.size // size
    color = min(comm.rank // size, groups - 1)
    sub = comm.Split(color, comm.rank)
    return sub, [case for case in sweep.cases if case.index % groups == color]


def run_sweep(sweep: Sweep, out: Path, comm: MPI.Comm, say=print) -> int:
    """Run the missing cases into ``out/<case>/``, then write sweep.csv, sweep.json and the plot (rank 0).

    Returns 0 when every case converged, 1 otherwise (the failures are in sweep.csv with their reasons), or,
    when a signal stopped a case, run_scene's status for it (3 after SIGTERM, 130 after Ctrl-C): that case's
    group runs no further case, and a rerun continues. ``say`` prints (called on rank 0 only).
    """
    from workbench.core.runner import run_scene

    start = time.perf_counter()
    out = Path(out)
    on_rank_0(comm, lambda: claim_directory(out, keep=True))  # a rerun continues the sweep's own directory
    sub, mine = _assignment(sweep, comm)
    ran = skipped = stopped = 0
    for case in mine:
        directory = out / case.directory_name
        if case_status(directory) is not None:
            skipped += 1
            continue
        case_start = time.perf_counter()
        try:
            ended = run_scene(case.scene, case.study, directory, sub, quiet=True, resume=_resumable(case, directory),
                              argv=["workbench", "sweep", str(sweep.source)])
            if ended in INTERRUPTED_STATUS.values():
                stopped = ended  # the case checkpointed (or ended interrupted); a rerun of the sweep continues it
                break
        except InputError as error:  # the case's directory is not the workbench's: leave it untouched
            if sub.rank == 0:
                say(f"  case {case.index} {case.directory_name}: refused: {error}")
            ran += 1
            continue
        except Exception as error:  # noqa: BLE001 - one broken case must not stop the others
            reason = f"{type(error).__name__}: {error}".splitlines()[0]
            if sub.rank == 0:
                write_atomic(directory / "summary.json", to_json({
                    "study": case.scene.study.type, "converged": False, "failure": reason,
                    "traceback": traceback.format_exc()}))
        ran += 1
        if comm.rank == 0:  # progress of rank 0's own cases; the failed ones are listed again at the end
            summary = case_status(directory) or {}
            state = "ok" if summary.get("converged") else f"FAILED: {summary.get('failure', 'no summary')}"
            say(f"  case {case.index} {case.directory_name}: {state} ({time.perf_counter() - case_start:.1f} s)")
    leader = sub.rank == 0  # counted once per case communicator
    if sub is not comm:
        sub.Free()
    ran, skipped = comm.allreduce(ran if leader else 0), comm.allreduce(skipped if leader else 0)
    stopped = comm.allreduce(stopped, op=MPI.MAX)
    wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    status = 0
    if comm.rank == 0:
        rows = [case_row(case, case_status(out / case.directory_name)) for case in sweep.cases]
        status = stopped or (0 if all(row["converged"] for row in rows) else 1)
        write_atomic(out / "sweep.csv", rows_to_csv(rows, sweep.keys))
        files = []
        if sweep.plot is not None:
            from workbench.post.sweep_plot import sweep_plot

            files.append(sweep_plot(out, sweep.plot, rows))
        write_atomic(out / "sweep.json", to_json({
            "sweep": sweep.name, "source": str(sweep.source), "ranks": comm.size, "parallel": sweep.parallel,
            "ranks_per_case": sweep.ranks_per_case if sweep.parallel == "split" else comm.size,
            "cases": len(sweep.cases), "ran": ran, "skipped": skipped,
            "failed": [row["case"] for row in rows if not row["converged"]],
            "wall_time_s": wall, "files": ["sweep.csv", *files]}))
        for row in rows:
            if not row["converged"]:
                say(f"  case {row['case']} {row['directory']} FAILED: {row['failure']}")
        say(f"sweep {sweep.name}: {len(sweep.cases)} cases ({ran} run, {skipped} already done), "
            f"{sum(not row['converged'] for row in rows)} failed, {wall:.1f} s on {comm.size} rank(s); "
            f"{out / 'sweep.csv'}")
    return comm.bcast(status, root=0)


def case_row(case: Case, summary: dict | None) -> dict:
    """One sweep.csv row: case, base, swept values, status, then the summary's scalar results and references."""
    summary = summary or {"converged": False, "failure": "not run (killed before it finished?)"}
    row = {"case": case.index, "directory": case.directory_name, "base": case.base.name,
           "study": case.scene.study.type, **case.values, "converged": bool(summary.get("converged")),
           "failure": summary.get("failure", ""),
           "time_scale_s": case.scene.time_scale, "wall_time_s": summary.get("wall_time_s")}
    for key, value in summary.get("results", {}).items():
        if isinstance(value, (int, float, bool)) or value is None:
            row[key] = value
    for group in ("reference", "error"):
        for source, table in summary.get(group, {}).items():
            for key, value in table.items():
                if isinstance(value, (int, float)) or value is None:
                    row[f"{group}.{source}.{key}"] = value
    return row


def rows_to_csv(rows: list[dict], keys: tuple[str, ...]) -> str:
    """CSV text: the fixed columns and swept keys first, then every result column any row has."""
    first = ["case", "directory", "base", "study", *keys, "converged", "failure", "time_scale_s", "wall_time_s"]
    columns = first + sorted({key for row in rows for key in row} - set(first),
                             key=lambda k: (k.startswith(("reference.", "error.")), k))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, restval="")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else f"{v:.12g}" if isinstance(v, float) else v) for k, v in row.items()})
    return text.getvalue()


def read_csv(path: Path) -> list[dict]:
    """sweep.csv back as rows of numbers (empty cells None, text kept)."""
    def number(text: str):
        if text == "":
            return None
        if text in ("True", "False"):
            return text == "True"
        try:
            return float(text)
        except ValueError:
            return text

    with open(path, newline="") as handle:
        return [{k: number(v) for k, v in row.items()} for row in csv.DictReader(handle)]
