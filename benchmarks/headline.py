"""Benchmark: the headline collapse (`make run`) by an earlier commit and by this checkout, alternately.

Checks the earlier commit out into a temporary git worktree (beside this checkout's .venv) and runs
`python -m workbench run runs/collapse.toml` from each tree in turn, A B C A B C ..., each a fresh process
with the warm form cache, after one warm-up round: the earlier commit serially (its `make run`), this
checkout serially and as its `make run` does (mpirun, the machine's cores, --ranks). Wall and CPU seconds
(user + sys of the process and its children) are measured from outside the process, the load average
before and after each run; the ratios are taken round by round, so a drift of the machine's speed between
rounds cancels. Each run's collapse time is read from its summary.json: all must agree to 1e-5. The table
goes to docs/benchmarks/headline.md.

    .venv/bin/python benchmarks/headline.py --baseline 4e044a2 [--pairs 5] [--ranks 2]
    .venv/bin/python benchmarks/headline.py --smoke      # one round on a coarse mesh against HEAD
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _harness as harness

SCENE = "runs/collapse.toml"
COLUMNS = ["run", "wall s (median)", "wall min-max", "CPU s (median)", "load before/after", "collapse time",
           "Newton its/step", "timing (this run's own, s)"]


def run_once(tree: Path, out: Path, extra: list[str], ranks: int) -> dict:
    """One `workbench run` from ``tree`` on ``ranks`` ranks: wall and CPU seconds, the load before and after,
    and its summary."""
    load_before = harness.load_average()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    launcher = ["mpirun", "-n", str(ranks)] if ranks > 1 else []
    start = time.perf_counter()
    result = subprocess.run([*launcher, sys.executable, "-m", "workbench", "run", SCENE, "--out", str(out), "--quiet",
                             *extra], cwd=tree, capture_output=True, text=True, env={**os.environ, **harness.MPI_ENV})
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"{tree}: workbench run failed ({result.returncode}):\n{result.stderr[-2000:]}")
    summary = json.loads((out / "summary.json").read_text())
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "summary": summary, "load": (load_before, harness.load_average())}


def mean_newton_iterations(out: Path) -> float:
    with open(out / "history.csv") as handle:
        counts = [int(row["newton_iterations"]) for row in csv.DictReader(handle)][1:]
    return sum(counts) / len(counts)


def main() -> None:
    parser = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0]))
    parser.add_argument("--baseline", default="HEAD", help="the earlier commit (default HEAD: a smoke comparison)")
    parser.add_argument("--pairs", type=int, default=5, help="counted rounds after one warm-up round")
    parser.add_argument("--ranks", type=int, default=2, help="ranks of this checkout's make run (the machine's cores)")
    args = parser.parse_args()
    start_all = time.perf_counter()
    extra = ["--set", "geometry.mesh_size=2e-7", "--set", "study.end_periods=0.3"] if args.smoke else []
    rounds = 1 if args.smoke else args.pairs
    make_run = f"this checkout, {args.ranks} ranks (make run)"
    with tempfile.TemporaryDirectory(prefix="workbench-baseline-") as scratch:
        base = Path(scratch) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=harness.ROOT, check=True,
                       capture_output=True)
        try:
            configs = {"baseline, serial (its make run)": (base, 1), "this checkout, serial": (harness.ROOT, 1),
                       make_run: (harness.ROOT, args.ranks)}
            records: dict[str, list[dict]] = {name: [] for name in configs}
            for index in range(rounds + 1):  # the first round warms the caches and is not counted
                for k, (name, (tree, ranks)) in enumerate(configs.items()):
                    out = Path(scratch) / f"run_{k}_{index}"
                    record = run_once(tree, out, extra, ranks)
                    record["iterations"] = mean_newton_iterations(out)
                    if index:
                        records[name].append(record)
                    print(f"{'warm-up' if not index else f'round {index}'} {name}: {record['wall']:.1f} s wall, "
                          f"{record['cpu']:.1f} s CPU, load {record['load'][0]:.2f} -> {record['load'][1]:.2f}",
                          flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=harness.ROOT, capture_output=True)
    rows, times = [], {}
    for name, runs in records.items():
        walls = [r["wall"] for r in runs]
        summary = runs[-1]["summary"]
        times[name] = summary["results"]["collapse_time"]
        timing = summary.get("timing")
        parts = ", ".join(f"{k} {v['wall'] if isinstance(v, dict) else v:.1f}" for k, v in timing.items()) if timing \
            else "(not reported)"
        loads = [value for r in runs for value in r["load"]]
        rows.append([name, f"{statistics.median(walls):.1f}", f"{min(walls):.1f}-{max(walls):.1f}",
                     f"{statistics.median(r['cpu'] for r in runs):.1f}", f"{min(loads):.2f}-{max(loads):.2f}",
                     f"{times[name]:.9f}", f"{runs[-1]['iterations']:.2f}", parts])
    baseline = next(iter(records))
    notes = [f"{SCENE}{' (smoke: coarse mesh, 0.3 periods)' if args.smoke else ''}, {rounds} counted rounds after a "
             f"warm-up round, baseline {args.baseline}; load: the 1-minute load average before and after each run "
             f"(2 cores; a serial run keeps about one busy, {args.ranks} ranks {args.ranks})."]
    ratios = {}
    for name in list(records)[1:]:
        ratios[name] = [a["wall"] / b["wall"] for a, b in zip(records[baseline], records[name])]
        cpu_ratios = [a["cpu"] / b["cpu"] for a, b in zip(records[baseline], records[name])]
        notes.append(f"Wall-time ratio baseline / {name}, round by round: median {statistics.median(ratios[name]):.2f}x "
                     f"(min {min(ratios[name]):.2f}x, max {max(ratios[name]):.2f}x); CPU-time ratio median "
                     f"{statistics.median(cpu_ratios):.2f}x.")
    agreement = max(abs(value / times[baseline] - 1) for value in times.values())
    notes.append(f"Collapse times agree to {agreement:.1e} (relative).")
    print(harness.text_table(COLUMNS, rows) + "\n\n" + "\n".join(notes))
    if agreement > 1e-5:
        raise SystemExit(f"the collapse times differ by {agreement:.1e}, more than 1e-5")
    path = harness.write_tables(harness.out_dir(args), "headline", "Headline collapse: an earlier commit against this one",
                                [("", COLUMNS, rows)], {"Notes": notes},
                                {"columns": COLUMNS, "rows": rows, "ratios": ratios},
                                total_s=time.perf_counter() - start_all)
    print(f"\nwrote {path} and its .json")


if __name__ == "__main__":
    main()
