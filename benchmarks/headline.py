"""Benchmark: the headline collapse (`make run`) by an earlier commit and by this checkout, alternately.

Checks the earlier commit out into a temporary git worktree (beside this checkout's .venv) and runs
`python -m workbench run runs/collapse.toml` from each tree in turn, A B A B ..., each a fresh process
with the warm form cache, after one warm-up run of each. Wall and CPU seconds (user + sys of the process
and its children) are measured from outside the process; the ratio is taken pair by pair, so a drift of
the machine's speed between pairs cancels. Each run's collapse time is read from its summary.json: the
two must agree to 1e-5. The table goes to docs/benchmarks/headline.md.

    .venv/bin/python benchmarks/headline.py --baseline 4e044a2 [--pairs 5]
    .venv/bin/python benchmarks/headline.py --smoke      # one pair on a coarse mesh against HEAD
"""

from __future__ import annotations

import argparse
import csv
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _harness as harness

SCENE = "runs/collapse.toml"
COLUMNS = ["tree", "wall s (median)", "wall min-max", "CPU s (median)", "collapse time", "Newton its/step", "timing"]


def run_once(tree: Path, out: Path, extra: list[str]) -> dict:
    """One `workbench run` from ``tree``: wall and CPU seconds, and its summary."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "workbench", "run", SCENE, "--out", str(out), "--quiet", *extra],
                            cwd=tree, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"{tree}: workbench run failed ({result.returncode}):\n{result.stderr[-2000:]}")
    summary = json.loads((out / "summary.json").read_text())
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "summary": summary, "load": harness.load_average()}


def mean_newton_iterations(out: Path) -> float:
    with open(out / "history.csv") as handle:
        counts = [int(row["newton_iterations"]) for row in csv.DictReader(handle)][1:]
    return sum(counts) / len(counts)


def main() -> None:
    parser = harness.add_arguments(argparse.ArgumentParser(description=__doc__.splitlines()[0]))
    parser.add_argument("--baseline", default="HEAD", help="the earlier commit (default HEAD: a smoke comparison)")
    parser.add_argument("--pairs", type=int, default=5, help="counted A B pairs after one warm-up pair")
    args = parser.parse_args()
    start_all = time.perf_counter()
    extra = ["--set", "geometry.mesh_size=2e-7", "--set", "study.end_periods=0.3"] if args.smoke else []
    pairs = 1 if args.smoke else args.pairs
    with tempfile.TemporaryDirectory(prefix="workbench-baseline-") as scratch:
        base = Path(scratch) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=harness.ROOT, check=True,
                       capture_output=True)
        try:
            trees = {"baseline": base, "this checkout": harness.ROOT}
            records: dict[str, list[dict]] = {name: [] for name in trees}
            for index in range(pairs + 1):  # the first pair warms the caches and is not counted
                for name, tree in trees.items():
                    out = Path(scratch) / f"{name.replace(' ', '_')}_{index}"
                    record = run_once(tree, out, extra)
                    record["iterations"] = mean_newton_iterations(out)
                    if index:
                        records[name].append(record)
                    print(f"{'warm-up' if not index else f'pair {index}'} {name}: {record['wall']:.1f} s wall, "
                          f"{record['cpu']:.1f} s CPU, load {record['load']:.2f}", flush=True)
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
        rows.append([name, f"{statistics.median(walls):.1f}", f"{min(walls):.1f}-{max(walls):.1f}",
                     f"{statistics.median(r['cpu'] for r in runs):.1f}", f"{times[name]:.9f}",
                     f"{runs[-1]['iterations']:.2f}", parts])
    ratios = [a["wall"] / b["wall"] for a, b in zip(records["baseline"], records["this checkout"])]
    cpu_ratios = [a["cpu"] / b["cpu"] for a, b in zip(records["baseline"], records["this checkout"])]
    agreement = abs(times["this checkout"] / times["baseline"] - 1)
    loads = [r["load"] for runs in records.values() for r in runs]
    busy = [r["cpu"] / r["wall"] for runs in records.values() for r in runs]
    notes = [f"{SCENE}{' (smoke: coarse mesh, 0.3 periods)' if args.smoke else ''}, serial, {pairs} counted pairs "
             f"after a warm-up pair, baseline {args.baseline}.",
             f"Wall-time ratio baseline / this checkout, pair by pair: median {statistics.median(ratios):.2f}x "
             f"(min {min(ratios):.2f}x, max {max(ratios):.2f}x); CPU-time ratio median "
             f"{statistics.median(cpu_ratios):.2f}x.",
             f"Collapse times agree to {agreement:.1e} (relative).",
             f"1-minute load average after each run: {min(loads):.2f}-{max(loads):.2f} on 2 cores; a run keeps "
             f"{min(busy):.2f}-{max(busy):.2f} of them busy itself (CPU s / wall s: its BLAS threads), so a load up "
             "to that is the run's own."]
    print(harness.text_table(COLUMNS, rows) + "\n\n" + "\n".join(notes))
    if agreement > 1e-5:
        raise SystemExit(f"the two trees' collapse times differ by {agreement:.1e}, more than 1e-5")
    path = harness.write_tables(harness.out_dir(args), "headline", "Headline collapse: an earlier commit against this one",
                                [("", COLUMNS, rows)], {"Notes": notes},
                                {"columns": COLUMNS, "rows": rows, "ratios": ratios, "cpu_ratios": cpu_ratios},
                                total_s=time.perf_counter() - start_all)
    print(f"\nwrote {path} and its .json")


if __name__ == "__main__":
    main()
