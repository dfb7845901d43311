"""The one kind of error a study raises when its numerics fail (not a bug: a result it cannot defend)."""


class StudyFailure(RuntimeError):
    """A solve did not converge; the message says how far the study got, why it stopped and what to try."""


class Interrupted(StudyFailure):
    """The run was stopped on request (SIGTERM) after writing a checkpoint; the message says how to resume."""
