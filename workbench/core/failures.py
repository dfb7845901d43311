"""The errors the workbench tells a user about in one line (not bugs, which get a traceback)."""


class InputError(ValueError):
    """Bad input (scene, key, value, path): one line naming the key or path and what to try; exit status 2."""


class StudyFailure(RuntimeError):
    """A solve did not converge; the message says how far the study got, why it stopped and what to try."""


class Interrupted(StudyFailure):
    """The run was stopped on request (SIGTERM) after writing a checkpoint; the message says how to resume."""
