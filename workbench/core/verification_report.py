"""The verification report, ``docs/verification.md``: what the tests measure, rendered from what they recorded.

The key verification tests call the ``verified`` fixture (``tests/conftest.py``) next to their assertions with the
case, the quantity, the computed value, the independent reference, the tolerance and whether the error is
relative or absolute; the fixture asserts the error is within the tolerance and, when ``WORKBENCH_VERIFICATION_OUT``
names a file, the session writes every entry there (``write_entries``). ``--run`` runs exactly the tests of
``RECORDING_TESTS`` so, wraps their entries with when and where they were measured into ``docs/verification.json``
and renders ``docs/verification.md`` from it and from the committed accuracy ladders (``docs/accuracy/*.json``,
``workbench.core.accuracy``). The page depends on these files alone, so a test can check it is not stale.

    python -m workbench.core.verification_report --run   # run the recording tests, write the JSON, render
    python -m workbench.core.verification_report         # render docs/verification.md from the shipped JSON
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from workbench.core.outputs import to_json, write_atomic
from workbench.core.results import relative_error

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs"
REPORT_JSON = DOCS / "verification.json"
REPORT_MD = DOCS / "verification.md"
LADDERS = DOCS / "accuracy"
#: The environment variable that makes the ``verified`` fixture record: the file its entries are written to.
OUT_VARIABLE = "WORKBENCH_VERIFICATION_OUT"
COMMAND = "make verification"
RUN_COMMAND = "python -m workbench.core.verification_report --run"
RENDER_COMMAND = "python -m workbench.core.verification_report"

#: The report's groups: the ``study`` a test names when it records, and the heading of its table, in page order.
GROUPS = {
    "inflation": "Inflation: the 3D shell under inner pressure",
    "collapse": "Collapse: the released shell's radial dynamics",
    "modes": "Free vibration modes",
    "liquid-modes": "Modes and shape motion in a liquid",
    "buckling": "Buckling under outer pressure",
    "open-angle": "The open shell",
    "rupture": "Rupture",
    "lc-shell": "The liquid-crystal shell (Rayleigh-Plesset model)",
    "shape-stability": "Shape stability (Floquet)",
    "stability-map": "Stability map (Floquet under ultrasound)",
    "references": "The independent references themselves",
    "parallel": "Serial against 2 MPI ranks",
}

#: The tests that record, the fast-tier ones where a study has them; ``--run`` runs exactly these.
RECORDING_TESTS = (
    "tests/test_fast_inflation.py::test_coarse_inflation_matches_nonlinear_1d",
    "tests/test_fast_inflation.py::test_two_ranks_give_the_serial_coarse_inflation",
    "tests/test_fast_collapse.py::test_coarse_collapse_time_matches_nonlinear_1d",
    "tests/test_fast_collapse.py::test_a_small_collapse_has_generalised_alphas_own_frequency_and_decay",
    "tests/test_fast_modes.py::test_coarse_breathing_frequency_is_the_exact_root",
    "tests/test_liquid_modes.py::test_octant_shapes_in_water_are_the_exact_liquid_loaded_frequencies",
    "tests/test_liquid_shapes_dynamics.py::test_a_shape_in_water_oscillates_at_the_exact_liquid_loaded_frequency",
    "tests/test_liquid_modes_reference.py::test_breathing_in_a_liquid_is_the_radial_bubble_models_root[1.02-0.48-0.9090909090909091]",
    "tests/test_fast_buckling.py::test_coarse_buckling_pressure_is_above_zoelly",
    "tests/test_open_angle.py::test_closed_form_resultant_of_the_rim_tension",
    "tests/test_open_angle.py::test_self_equilibrated_open_shell_is_the_inflated_full_shell[2.0943951023931953]",
    "tests/test_fast_rupture.py::test_coarse_rupture_conserves_the_released_energy",
    "tests/test_lc_shell.py::test_fig42_study_free_decay_matches_linear_theory",
    "tests/test_shape_stability.py::test_stress_free_frequencies_are_the_exact_ones[2-1.02-0.48]",
    "tests/test_shape_stability.py::test_static_limit_is_zoellys_buckling_within_thin_shell_accuracy",
    "tests/test_shape_stability.py::test_floquet_multipliers_of_an_undisturbed_shell_are_its_linear_frequencies",
    "tests/test_stability_map.py::test_an_undriven_shell_has_the_exact_liquid_loaded_frequencies",
    "tests/test_stability_map.py::test_a_weak_drive_opens_the_principal_tongue_at_twice_the_shape_frequency",
    "tests/test_periodic_start.py::test_the_3d_shell_follows_the_periodic_motion_it_starts_on",
    "tests/test_floquet_seed.py::test_the_seeded_headline_grows_by_the_floquet_multiplier",
    "tests/test_floquet_seed.py::test_the_seeded_headline_in_water_grows_at_the_floquet_solutions_rate",
    "tests/test_sphere_modes.py::test_thesis_shell_values",
    "tests/test_radial_reference.py::test_bvp_and_shooting_agree[1.02-0.48]",
    "tests/test_bubble_reference.py::test_vacuum_limit_is_the_free_shell",
    "tests/test_bubble_reference.py::test_vanishing_shell_is_minnaert_with_surface_tension",
)


def entry_error(computed: float, reference: float, relative: bool) -> float:
    """|computed - reference| / |reference| (relative: ``relative_error``, so an entry's error is bit for bit the
    summary's error of the same values) or |computed - reference| (absolute, in the quantity's units)."""
    return relative_error(computed, reference) if relative else abs(computed - reference)


def verification_entry(study: str, case: str, quantity: str, computed: float, reference: float, reference_text: str,
                       tolerance: float, relative: bool = True) -> dict:
    """One entry of the report: the inputs and the error; a clear ValueError naming the field on bad input."""
    if study not in GROUPS:
        raise ValueError(f"study: {study!r} is not a group of the verification report (one of {', '.join(GROUPS)})")
    for name, value in (("computed", computed), ("reference", reference), ("tolerance", tolerance)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{name}: must be a finite number, not {value!r}")
    if not tolerance > 0:
        raise ValueError(f"tolerance: must be > 0, not {tolerance!r}")
    if relative and reference == 0:
        raise ValueError("reference: a relative error needs a nonzero reference (record it with relative=False)")
    for name, text in (("case", case), ("quantity", quantity), ("reference_text", reference_text)):
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"{name}: must be a non-empty text")
    computed, reference, tolerance = float(computed), float(reference), float(tolerance)
    return {"study": study, "case": case, "quantity": quantity, "computed": computed, "reference": reference,
            "reference_text": reference_text, "error": entry_error(computed, reference, relative),
            "error_kind": "relative" if relative else "absolute", "tolerance": tolerance}


def write_entries(path: Path, entries: list[dict]) -> None:
    """Write the recorded entries (each with its test's node id) to ``path`` as JSON, atomically."""
    write_atomic(Path(path), to_json({"entries": entries}))


def _git_commit() -> str | None:
    """The short commit of the checkout, or None outside a git checkout."""
    try:
        result = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True)
    except OSError:
        return None
    if result.returncode != 0:
        return None
    return result.stdout.strip() or None


def _dolfinx_version() -> str:
    import dolfinx

    return dolfinx.__version__


def run_recording_tests(out: Path) -> tuple[list[dict], float]:
    """Run RECORDING_TESTS (every tier) with OUT_VARIABLE set; their entries and the run's wall time (s).

    Refuses (RuntimeError) when a test fails or a listed test recorded nothing, so a partial report is never written."""
    command = [sys.executable, "-m", "pytest", "-q", "-m", "fast or not fast", "-p", "no:cacheprovider", *RECORDING_TESTS]
    start = time.perf_counter()
    result = subprocess.run(command, cwd=REPO, env=dict(os.environ, **{OUT_VARIABLE: str(out)}), capture_output=True,
                            text=True)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise RuntimeError(f"the recording tests failed (exit {result.returncode}); no report written:\n"
                           f"{result.stdout[-4000:]}{result.stderr[-2000:]}")
    entries = json.loads(out.read_text())["entries"] if out.is_file() else []  # no file: no test recorded
    silent = [test for test in RECORDING_TESTS if not any(e["test"] == test for e in entries)]
    if silent:
        raise RuntimeError(f"these listed tests recorded nothing (add a verified(...) call or drop them from "
                           f"RECORDING_TESTS): {', '.join(silent)}")
    return entries, wall


def report_document(entries: list[dict], wall_time_s: float) -> dict:
    """docs/verification.json: the entries (in RECORDING_TESTS order) and how, when and where they were measured."""
    order = {test: i for i, test in enumerate(RECORDING_TESTS)}
    return {"command": COMMAND, "run_command": RUN_COMMAND,
            "generated": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "commit": _git_commit(), "dolfinx": _dolfinx_version(), "tests": list(RECORDING_TESTS),
            "wall_time_s": round(wall_time_s, 1),
            "entries": sorted(entries, key=lambda e: order.get(e["test"], len(order)))}  # stable: call order kept


def read_ladders(directory: Path = LADDERS) -> list[dict]:
    """The committed accuracy ladders (``accuracy.json`` of ``workbench study accuracy``), by file name."""
    return [json.loads(path.read_text()) for path in sorted(Path(directory).glob("*.json"))]


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def _test_cell(node_id: str) -> str:
    return f"`{node_id.removeprefix('tests/')}`"


def entries_section(entries: list[dict]) -> list[str]:
    """A table per group of GROUPS (groups without entries left out), rows in the entries' order."""
    lines = []
    for study, heading in GROUPS.items():
        rows = [e for e in entries if e["study"] == study]
        if not rows:
            continue
        lines += [f"## {heading}", "",
                  "| case | quantity | computed | reference | against | error | tolerance | test |",
                  "|---|---|---|---|---|---|---|---|"]
        for e in rows:
            lines.append(f"| {_cell(e['case'])} | {_cell(e['quantity'])} | {e['computed']:.10g} | {e['reference']:.10g} "
                         f"| {_cell(e['reference_text'])} | {e['error']:.2e} ({e['error_kind']}) | {e['tolerance']:.1e} "
                         f"| {_test_cell(e['test'])} |")
        lines.append("")
    return lines


def cheapest_within(ladder: dict, target: float) -> dict | None:
    """The converged level of ``ladder`` with the least wall time whose error is at most ``target``; None if none."""
    within = [r for r in ladder["levels"] if r["converged"] and r["error"] is not None and r["error"] <= target]
    return min(within, key=lambda r: r["wall_time_s"]) if within else None


def ladder_section(ladders: list[dict]) -> list[str]:
    """Per committed ladder: its study's target error and the cheapest measured level that meets it, with its cost."""
    from workbench.studies import registry

    lines = ["## What the target accuracy costs (the accuracy ladders)", "",
             "From the committed ladders, `docs/accuracy/<study>.json` (`make accuracy-docs`; the levels, plots and "
             "presets are in [docs/accuracy/README.md](accuracy/README.md)): per study, the target relative error of "
             "its quantity (`Study.target_error`) and the cheapest level of any family that meets it, by the "
             "wall time of its run on a shared 2-core machine. The presets chosen there also need a mesh that can "
             "write its fields and half the target, so the standard preset may be finer than this level.", "",
             "| study | quantity | reference | target error | cheapest level within it | its error | wall s | CPU s "
             "| DOFs | peak MiB | levels measured |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    notes = []
    targets = {ladder["study"]: registry.study(ladder["study"]).target_error for ladder in ladders}  # names checked
    order = [s.name for s in registry.STUDIES]
    for ladder in sorted(ladders, key=lambda ladder: order.index(ladder["study"])):
        target = targets[ladder["study"]]
        level = cheapest_within(ladder, target) if target is not None else None
        head = (f"| {ladder['study']} | {_cell(ladder['quantity_label'])} | {_cell(ladder['reference']['text'])} "
                f"| {'—' if target is None else f'{target:.1e}'} |")
        if level is None:
            lines.append(f"{head} none | — | — | — | — | — | {len(ladder['levels'])} |")
        else:
            cpu = level.get("cpu_time_s")
            lines.append(f"{head} {_cell(level['family'])}: {_cell(level['label'])} | {level['error']:.2e} "
                         f"| {level['wall_time_s']:.1f} | {'—' if cpu is None else f'{cpu:.1f}'} | {level['dofs']} "
                         f"| {level['peak_memory_mib']:.0f} | {len(ladder['levels'])} |")
        if ladder.get("settings_text"):
            notes.append(f"{ladder['study']}: {ladder['settings_text']}.")
    return lines + ([""] + notes if notes else []) + [""]


def render(document: dict, ladders: list[dict]) -> str:
    """docs/verification.md from docs/verification.json's ``document`` and the accuracy ladders (no clock read)."""
    commit = f"commit {document['commit']}" if document["commit"] else "a tree outside git"
    passed = sum(e["error"] <= e["tolerance"] for e in document["entries"])
    lines = ["# Verification and validation", "",
             f"Generated by `{document['command']}` (`{document['run_command']}`) on {document['generated']} at "
             f"{commit} with DOLFINx {document['dolfinx']}: it ran the {len(document['tests'])} recording tests "
             f"(`RECORDING_TESTS` in `workbench/core/verification_report.py`) in {document['wall_time_s']:.0f} s and "
             f"rendered this page from [verification.json](verification.json). Do not edit it by hand: "
             f"`{RENDER_COMMAND}` renders it again from the JSON and the accuracy ladders without running the tests, "
             "and `tests/test_verification_report.py` fails when it is stale.", "",
             "Each row is one assertion of the test suite, recorded by the test as it asserts it: the computed value, "
             "the independent reference it is held to (a closed form, an exact frequency equation, an independent "
             "1D or ODE solution, or the serial run), the error (relative: |computed - reference| / |reference|; "
             "absolute: |computed - reference|, in the quantity's units) and the tolerance the test holds it to. "
             "Quantities are nondimensional as in the studies (lengths by R_I, stresses by mu, time by "
             "gamma = sqrt(rho R_I^2 / mu)) unless a unit is given. The tests' docstrings say why each tolerance is "
             f"what it is. {passed} of {len(document['entries'])} entries are within their tolerance.", ""]
    return "\n".join(lines + entries_section(document["entries"]) + ladder_section(ladders)).rstrip("\n") + "\n"


def write_report(document_path: Path = REPORT_JSON, page: Path = REPORT_MD, ladders: Path = LADDERS) -> None:
    """Render ``page`` from ``document_path`` and the ladders under ``ladders``, atomically."""
    write_atomic(page, render(json.loads(Path(document_path).read_text()), read_ladders(ladders)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m workbench.core.verification_report", description=__doc__.split("\n")[0])
    parser.add_argument("--run", action="store_true", help="run the recording tests and rewrite docs/verification.json first")
    args = parser.parse_args(argv)
    if args.run:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                entries, wall = run_recording_tests(Path(tmp) / "entries.json")
            except RuntimeError as error:
                print(error, file=sys.stderr)
                return 1
        write_atomic(REPORT_JSON, to_json(report_document(entries, wall)))
        print(f"{REPORT_JSON.relative_to(REPO)}: {len(entries)} entries from {len(RECORDING_TESTS)} tests in {wall:.0f} s")
    write_report()
    print(f"{REPORT_MD.relative_to(REPO)} rendered")
    return 0


if __name__ == "__main__":
    sys.exit(main())
