"""The one kind of error a study raises when its numerics fail (not a bug: a result it cannot defend)."""


class StudyFailure(RuntimeError):
    """A solve did not converge; the message says how far the study got, why it stopped and what to try."""
