"""Does the fast tier catch a broken program? Break it on purpose, one mutation at a time, and see.

Each mutation replaces one expression of the physics with a wrong one (the volumetric energy 1 % off, the
follower pressure without its cofactor, generalised-alpha's spectral radius 10 % off, the gas's Jacobian term
30 % off, the liquid-crystal shell's viscous damping 10 % off), runs the fast tier until its first failure,
and restores the file, whatever happens. It works on a copy of the tracked files (imported first through
PYTHONPATH), so the checkout itself is never mutated. It prints a table of which test caught each mutation
and exits 1 if one went uncaught.

    .venv/bin/python tests/mutation_check.py [--only NAME] [--pytest-args "..."]

It runs the fast tier once unmutated (it must pass) and once per mutation, each to its first failure (a few
minutes each at most): run it alone on the machine.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # relative to the repository
    old: str  # exactly once in the file
    new: str


MUTATIONS = (
    Mutation("volumetric energy x 1.01", "forms/material.py",
             "volumetric = (J ** (-2 * self.beta) - 1) / (2 * self.beta)",
             "volumetric = 1.01 * (J ** (-2 * self.beta) - 1) / (2 * self.beta)"),
    Mutation("follower pressure without its cofactor", "forms/volume.py",
             "return ufl.det(F) * ufl.inv(F).T * ctx.N", "return ctx.N"),
    Mutation("generalised-alpha spectral radius x 0.9", "workbench/solvers/dynamics.py",
             'options.setValue(f"{prefix}ts_alpha_radius", s.rho_inf)',
             'options.setValue(f"{prefix}ts_alpha_radius", 0.9 * s.rho_inf)'),
    Mutation("gas Jacobian term x 1.3", "forms/gas.py",
             "return [(self.kappa * self.pressure_at(volume) * self.copies / volume, self.group)]",
             "return [(1.3 * self.kappa * self.pressure_at(volume) * self.copies / volume, self.group)]"),
    Mutation("liquid-crystal shell damping x 1.1", "workbench/reduced/lc_shell.py",
             "stress = (pressure - p.shell_viscosity * (v1 / r1 - v2 / r2)",
             "stress = (pressure - 1.1 * p.shell_viscosity * (v1 / r1 - v2 / r2)"),
)


def first_failure(output: str) -> str | None:
    """The first test pytest reports as failed (or erroring), from its -rfE summary."""
    match = re.search(r"^(?:FAILED|ERROR) (\S+)", output, re.MULTILINE)
    return match.group(1) if match else None


def copy_of_checkout(target: Path) -> Path:
    """A clone of the checkout in ``target`` (the tests read its git commit) with the tracked files as they are
    now, uncommitted edits included."""
    subprocess.run(["git", "clone", "-q", "--shared", str(REPO), str(target)], check=True)
    names = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split("\0")
    for name in filter(None, names):
        source = REPO / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)
    if (REPO / ".venv").is_dir():  # the tests that run .venv/bin/workbench (which imports the copy: PYTHONPATH)
        (target / ".venv").symlink_to(REPO / ".venv")
    return target


def fast_tier(root: Path, pytest_args: list[str]) -> str | None:
    """Run the fast tier of the copy in ``root`` to its first failure; the failing test, or None."""
    result = subprocess.run([sys.executable, "-m", "pytest", "-m", "fast", "-x", "-q", "-rfE", "-p", "no:cacheprovider",
                             *pytest_args], cwd=root, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(root)})
    return first_failure(result.stdout)


def check(root: Path, mutation: Mutation, pytest_args: list[str]) -> tuple[str | None, float]:
    """Apply ``mutation`` in ``root``, run its fast tier to the first failure, restore the file; (the catching test,
    seconds)."""
    path = root / mutation.path
    original = path.read_text()
    if original.count(mutation.old) != 1:
        raise SystemExit(f"{mutation.path}: the text to mutate is not there exactly once: {mutation.old!r}")
    start = time.perf_counter()
    try:
        path.write_text(original.replace(mutation.old, mutation.new))
        caught = fast_tier(root, pytest_args)
    finally:
        path.write_text(original)
    return caught, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], metavar="NAME", help="run only mutations whose name contains NAME")
    parser.add_argument("--pytest-args", default="", help="extra pytest arguments, e.g. a test file to run first")
    parser.add_argument("--no-control", action="store_true",
                        help="skip the first run of the unmutated fast tier (which must pass, or every mutation looks caught)")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTATIONS if not args.only or any(part in m.name for part in args.only)]
    print("| mutation | caught by | seconds |\n|---|---|---|", flush=True)
    missed = 0
    with tempfile.TemporaryDirectory(prefix="mutation-check-") as tmp:
        root = copy_of_checkout(Path(tmp) / "checkout")
        if not args.no_control:
            failing = fast_tier(root, args.pytest_args.split())
            if failing:  # a failure without a mutation would be reported as a catch
                print(f"the unmutated fast tier fails ({failing}): fix it first", file=sys.stderr)
                return 2
        for mutation in chosen:
            caught, seconds = check(root, mutation, args.pytest_args.split())
            missed += caught is None
            print(f"| {mutation.name} | {caught or 'NOT CAUGHT'} | {seconds:.0f} |", flush=True)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
