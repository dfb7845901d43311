"""The run pipeline: summary.json holds the answer before any optional output is tried; a failing writer costs
a warning, never the converged answer; the shared recorders and the relative-error helper."""

from __future__ import annotations

import json

import pytest
from mpi4py import MPI

from conftest import HEADLINE
from workbench.core.outputs import RunOutput
from workbench.core.results import relative_error, relative_errors

pytestmark = pytest.mark.fast

def test_relative_errors_skip_what_was_not_measured():
    assert relative_error(1.1, -1.0) == pytest.approx(2.1)
    assert relative_error(None, 1.0) is None and relative_error(1.0, None) is None
    assert relative_errors({"a": 2.0, "b": None}, {"a": 4.0, "b": 1.0}) == {"a": 0.5, "b": None}
    assert relative_errors({"a": 2.0, "b": 3.0}, {"a": 4.0, "b": 1.0}, ("b",)) == {"b": 2.0}
    assert relative_errors({"a": 1e-3}, {"a": 0.0}) == {"a_absolute": 1e-3}  # no relative error against zero


def test_a_failing_deferred_output_is_a_warning(tmp_path):
    """Each deferred writer runs once, in order; one that raises is skipped with a warning, the next still runs."""
    out = RunOutput(tmp_path / "out", MPI.COMM_WORLD, quiet=True)
    calls = []

    def broken() -> list[str]:
        calls.append("broken")
        raise RuntimeError("no display")

    out.defer("plots", broken)
    out.defer("table", lambda: calls.append("table") or ["table.csv"], collective=True)
    files, warnings = out.write_deferred()
    assert calls == ["broken", "table"]
    assert files == ["table.csv"]
    assert len(warnings) == 1 and "plots not written" in warnings[0] and "no display" in warnings[0]
    assert out.write_deferred() == ([], warnings) and calls == ["broken", "table"]  # written once; the warning stays
    out.log.close()
    assert "warning: plots not written" in (tmp_path / "out" / "run.log").read_text()


class FakeBackground:
    """A background output that records what was asked of it."""

    def __init__(self, calls: list[str]):
        self.calls = calls
        calls.append("start")

    def wait(self) -> list[str]:
        self.calls.append("wait")
        return ["picture.png"]

    def cancel(self) -> None:
        self.calls.append("cancel")


def test_a_background_output_starts_at_once_and_is_collected_last(tmp_path):
    """A background output (the renders) starts at once, beside the rest of the study, and is collected after
    the deferred outputs, once."""
    out = RunOutput(tmp_path / "out", MPI.COMM_WORLD, quiet=True)
    calls = []
    out.start_background("renders", lambda: FakeBackground(calls))
    assert calls == ["start"]
    out.defer("plots", lambda: calls.append("plots") or ["plot.png"])
    files, warnings = out.write_deferred()
    assert calls == ["start", "plots", "wait"]
    assert files == ["plot.png", "picture.png"] and warnings == []
    assert out.write_deferred() == ([], []) and calls.count("wait") == 1
    out.log.close()


def test_a_background_output_is_stopped_when_the_run_fails_and_a_failed_start_is_a_warning(tmp_path):
    """A run that fails after its renders or its reference's child started stops them (nothing would collect
    them); a start that raises (the field file is missing) is a warning, as a failed deferred output is."""
    out = RunOutput(tmp_path / "out", MPI.COMM_WORLD, quiet=True)
    calls = []
    out.start_background("renders", lambda: FakeBackground(calls))
    out.track_child(FakeBackground(calls))  # the 1D reference, which the study collects itself
    out.cancel_background()
    assert calls == ["start", "start", "cancel", "cancel"]
    assert out.write_deferred() == ([], []) and calls.count("cancel") == 2

    def missing():
        raise RuntimeError("fields.xdmf is not in the run directory")

    out.start_background("renders", missing)
    files, warnings = out.write_deferred()
    assert files == [] and len(warnings) == 1 and "renders not written" in warnings[0] and "fields.xdmf" in warnings[0]
    out.log.close()


def test_a_failing_plot_keeps_the_converged_answer(tmp_path, monkeypatch):
    """A coarse headline inflation whose plotting raises: the run succeeds, summary.json has the results, the
    fields written before the plots, and the plot failure under ``warnings``."""
    from workbench.core.prepare import prepare
    from workbench.core.runner import run_scene
    from workbench.post import plots

    def broken(*args, **kwargs):
        raise RuntimeError("the plotting backend is gone")

    monkeypatch.setattr(plots, "inflation_plots", broken)
    prepared = prepare(HEADLINE, ["geometry.mesh_size=1.5e-7", "study.load_steps=2", "output.plots=true",
                                  "output.fields=true"])
    out = tmp_path / "out"
    status = run_scene(prepared.scene, prepared.study, out, MPI.COMM_WORLD, quiet=True, argv=["pytest"])
    summary = json.loads((out / "summary.json").read_text())
    assert status == 0 and summary["converged"] is True
    assert summary["results"]["inner_radial_displacement"] > 0
    assert summary["error"]["radial_1d"]["inner_radial_displacement"] < 1e-3
    assert "fields.xdmf" in summary["files"] and not any(name.endswith(".png") for name in summary["files"])
    assert len(summary["warnings"]) == 1 and "the plotting backend is gone" in summary["warnings"][0]
    assert "warning: plots not written" in (out / "run.log").read_text()
