"""Every benchmark script still runs: each at its --smoke size (coarse mesh, warm form cache), about 90 s in all.

A smoke run checks that the script runs, writes its table (Markdown, with a header row) and its records
(JSON), and that what it solved is the problem it names; the numbers it times are not checked.
"""

from __future__ import annotations

import json
import sys

import pytest

from conftest import REPO, run_process

pytestmark = pytest.mark.full

CASES = [  # script, extra arguments, the tables it writes
    pytest.param("inflation", [], ["inflation"], id="inflation"),
    pytest.param("baseline", [], ["baseline"], id="baseline"),
    pytest.param("collapse", [], ["collapse"], id="collapse"),
    pytest.param("headline", [], ["headline"], id="headline"),
    pytest.param("volume_control", [], ["volume_control"], id="volume_control"),
    pytest.param("incompressible", [], ["incompressible"], id="incompressible"),
    pytest.param("liquid_shapes", [], ["liquid_shapes"], id="liquid_shapes"),
    pytest.param("scaling", [], ["scaling"], marks=pytest.mark.mpi, id="scaling"),
    pytest.param("scaling", ["--assembly-size", "0.25"], ["scaling_assembly"], marks=pytest.mark.mpi,
                 id="scaling-assembly"),
]


@pytest.mark.parametrize("script, extra, tables", CASES)
def test_benchmark_runs_at_its_smoke_size(tmp_path, script, extra, tables):
    result = run_process([sys.executable, str(REPO / "benchmarks" / f"{script}.py"), "--smoke", "--out", str(tmp_path),
                          *extra], timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    for name in tables:
        markdown = (tmp_path / f"{name}.md").read_text()
        assert markdown.startswith("# ") and "\n|---|" in markdown
        data = json.loads((tmp_path / f"{name}.json").read_text())
        assert data["complete"] is True
        for record in data.get("configurations", data.get("runs", [])):
            assert record["status"] == "ok", record.get("reason")
            if "relative_error" in record or "relative_error_1d" in record:  # the inflation at p/mu = 0.01, h >= 0.15 R_I
                assert record.get("relative_error", record.get("relative_error_1d")) < 1e-3
