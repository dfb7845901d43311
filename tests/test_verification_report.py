"""The verification report (docs/verification.md) is the render of what the recording tests measured, and still true."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import _VERIFIED, REPO
from workbench.core import verification_report as report

REGENERATE = (f"regenerate with `{report.COMMAND}` (reruns the recording tests) or `{report.RENDER_COMMAND}` "
              "(renders the shipped docs/verification.json and docs/accuracy/*.json again)")


@pytest.fixture(scope="module")
def shipped() -> dict:
    return json.loads(report.REPORT_JSON.read_text())


@pytest.mark.fast
def test_shipped_page_is_the_render_of_the_shipped_json(shipped):
    """docs/verification.md must be exactly what the renderer makes of docs/verification.json and the committed
    accuracy ladders: a hand edit, a changed renderer or a new ladder without a new page is caught here."""
    expected = report.render(shipped, report.read_ladders())
    assert report.REPORT_MD.read_text() == expected, f"docs/verification.md is stale: {REGENERATE}"


@pytest.mark.fast
def test_every_entry_is_within_its_tolerance_and_its_error_is_its_own(shipped):
    """Every shipped entry's error is the one its computed and reference values give (the JSON was not edited by
    hand) and is within its tolerance; the report's groups and the listed tests are the ones it has."""
    assert len(shipped["entries"]) >= 15
    for entry in shipped["entries"]:
        error = report.entry_error(entry["computed"], entry["reference"], entry["error_kind"] == "relative")
        assert entry["error"] == error, entry
        assert entry["error"] <= entry["tolerance"], entry
        assert entry["study"] in report.GROUPS, entry
    assert shipped["tests"] == list(report.RECORDING_TESTS), f"RECORDING_TESTS changed since the report: {REGENERATE}"
    assert {e["test"] for e in shipped["entries"]} == set(report.RECORDING_TESTS), REGENERATE


@pytest.mark.fast
def test_every_recorded_test_still_exists():
    """Every node id the report cites is collected by pytest today (a renamed test or parameter fails here)."""
    result = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                             *report.RECORDING_TESTS], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"{result.stdout[-3000:]}{result.stderr[-2000:]}\n{REGENERATE}"
    collected = {line for line in result.stdout.splitlines() if "::" in line}
    assert set(report.RECORDING_TESTS) <= collected, set(report.RECORDING_TESTS) - collected


FIXTURE_USER = '''
def test_records(verified):
    assert verified("modes", "case A", "omega", 1.0001, 1.0, "exact root", 1e-3) == pytest.approx(1e-4)
    verified("parallel", "case B", "u", 2e-12, 0.0, "zero", 1e-11, relative=False)


def test_refuses(verified):
    verified("modes", "case C", "omega", 1.1, 1.0, "exact root", 1e-3)
'''


@pytest.mark.fast
def test_fixture_records_only_passing_entries_and_writes_them(tmp_path):
    """A session using ``verified`` with WORKBENCH_VERIFICATION_OUT set writes its entries, with their node ids and
    errors, to that file; an error above its tolerance fails the test and is not recorded."""
    (tmp_path / "test_user.py").write_text("import pytest\n" + FIXTURE_USER)
    out = tmp_path / "entries.json"
    env = {"PYTHONPATH": str(REPO / "tests"), report.OUT_VARIABLE: str(out), "PATH": "/usr/bin:/bin"}
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "conftest", "-p", "no:cacheprovider",
                             "test_user.py"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert "1 failed, 1 passed" in result.stdout, result.stdout + result.stderr
    assert "case C: omega 1.1 against 1.0 (exact root): relative error 1.000e-01 above 1.0e-03" in result.stdout
    entries = json.loads(out.read_text())["entries"]
    assert [(e["case"], e["test"]) for e in entries] == [("case A", "test_user.py::test_records"),
                                                         ("case B", "test_user.py::test_records")]
    assert entries[0]["error"] == pytest.approx(1e-4) and entries[0]["error_kind"] == "relative"
    assert entries[1]["error"] == 2e-12 and entries[1]["error_kind"] == "absolute"
    assert not list(tmp_path.glob(".entries.json.tmp*"))  # written through a temporary file, renamed


@pytest.mark.fast
def test_without_the_variable_nothing_is_recorded(verified, monkeypatch):
    """Without WORKBENCH_VERIFICATION_OUT the fixture only asserts: the session's record stays as it was."""
    monkeypatch.delenv(report.OUT_VARIABLE, raising=False)
    before = len(_VERIFIED)
    assert verified("modes", "case", "omega", 1.0, 1.0, "itself", 1e-12) == 0.0
    assert len(_VERIFIED) == before


@pytest.mark.fast
@pytest.mark.parametrize("change, field", [
    ({"study": "inflaton"}, "study"),
    ({"computed": float("nan")}, "computed"),
    ({"reference": "3.3"}, "reference"),
    ({"tolerance": 0.0}, "tolerance"),
    ({"reference": 0.0}, "reference"),  # relative against zero
    ({"case": " "}, "case"),
])
def test_bad_entries_are_refused_naming_the_field(change, field):
    """A misspelt group, a non-finite or non-numeric value, a zero tolerance, a relative error against zero or an
    empty title is refused with the field's name, not recorded as a row of the report."""
    arguments = {"study": "modes", "case": "c", "quantity": "q", "computed": 1.0, "reference": 1.0,
                 "reference_text": "r", "tolerance": 1e-3, **change}
    with pytest.raises(ValueError, match=f"^{field}: "):
        report.verification_entry(**arguments)


@pytest.mark.fast
def test_ladder_section_names_the_cheapest_level_within_the_target():
    """The cheapest level meeting the target is the fastest converged level whose error is at most the target, not the
    fastest level or the most accurate; none when no level meets it."""
    levels = [{"converged": True, "error": 2e-3, "wall_time_s": 1.0}, {"converged": True, "error": 5e-4, "wall_time_s": 3.0},
              {"converged": True, "error": 1e-5, "wall_time_s": 9.0}, {"converged": False, "error": None, "wall_time_s": 0.5}]
    assert report.cheapest_within({"levels": levels}, 1e-3) is levels[1]
    assert report.cheapest_within({"levels": levels}, 1e-6) is None
