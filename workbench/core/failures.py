"""The errors the workbench tells a user about in one line (not bugs, which get a traceback)."""

import signal

#: The exit status of a run stopped by each signal: 3 after SIGTERM (batch scripts and sweeps test for it), 130 after
#: SIGINT (Ctrl-C: 128 + 2, what a shell reports for a process it interrupted).
INTERRUPTED_STATUS = {signal.SIGTERM: 3, signal.SIGINT: 130}
#: How a message names each of those signals.
SIGNAL_NAMES = {signal.SIGTERM: "SIGTERM", signal.SIGINT: "SIGINT (Ctrl-C)"}


class InputError(ValueError):
    """Bad input (scene, key, value, path): one line naming the key or path and what to try; exit status 2."""


class StudyFailure(RuntimeError):
    """A solve did not converge; the message says how far the study got, why it stopped and what to try."""


class Interrupted(StudyFailure):
    """The run was stopped on request by signal ``signum`` (SIGTERM or SIGINT); the message says what was kept
    (a checkpoint or nothing) and how to go on."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.signum = signal.Signals(signum)

    @property
    def exit_status(self) -> int:
        """The run's exit status, INTERRUPTED_STATUS of the signal."""
        return INTERRUPTED_STATUS[self.signum]
