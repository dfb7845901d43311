"""What a study keeps of each converged step: history rows and field snapshots, as small objects.

Each ``record`` call costs the same however long the run has been (it
evaluates the study's columns for one state and appends one row; the
history file is rewritten on its own schedule, ``workbench.core.outputs.History``).
"""

from __future__ import annotations

from typing import Callable

from workbench.fem.fields import FieldWriter
from workbench.solvers.continuation import Step


class StepRecorder:
    """One history row per converged load step: its number, the study's ``columns(step, ...)``, the Newton counts.

    ``cutbacks``: add the failed attempts before the step (a study whose history has no such column passes False)."""

    def __init__(self, history, columns: Callable[..., dict], cutbacks: bool = True):
        self.history = history
        self._columns = columns
        self._cutbacks = cutbacks

    def record(self, step: Step, *args) -> dict:
        """Append the row of ``step`` (``args`` go to the columns) and return it."""
        row = {"step": len(self.history.rows) + 1, **self._columns(step, *args),
               "newton_iterations": step.report.iterations}
        if self._cutbacks:
            row["cutbacks"] = step.cutbacks
        self.history.append(row)
        return row


class Snapshots:
    """Field snapshots of a time series: at step 0, every ``every`` steps (0: step 0 only) and at the last step.

    ``writer`` None writes nothing (output.fields off)."""

    def __init__(self, writer: FieldWriter | None, every: int):
        self.writer = writer
        self.every = every
        self._time = 0.0  # of the last recorded step

    def record(self, step: int, time: float) -> None:
        """Called at every recorded step; writes the snapshots that are due."""
        self._time = time
        if self.writer and (step == 0 or (self.every and step % self.every == 0)):
            self.writer.append(time)

    def finish(self, step: int) -> None:
        """The last recorded state's snapshot (``step``) when the interval did not land on it; the series is closed."""
        if self.writer and self.every and step % self.every:
            self.writer.append(self._time)
        self.close()

    def close(self) -> None:
        if self.writer:
            self.writer.close()
