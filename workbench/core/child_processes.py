"""Work a run hands to a child process, to use a core no rank uses: pictures (pvbatch) and the 1D reference.

A child started from a rank of an ``mpirun`` job must not look like a rank: an MPI program (pvbatch, or a
Python that imports mpi4py) started with the job's variables aborts in MPI_Init, so they are left out of its
environment (``outside_mpi_job``); and mpirun binds a rank, and so its children, to one core, so a child is
let run on all of them (``every_core``).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from mpi4py import MPI

#: Prefixes of the environment variables an MPI launcher gives its ranks (left out of a child's environment).
MPI_JOB_PREFIXES = ("OMPI_", "PMIX_", "OPAL_", "PRTE_", "ORTE_", "PMI_")
#: The directory holding the workbench package (on the child's path, installed or not).
SOURCE_ROOT = Path(__file__).resolve().parent.parent.parent
_CALL = "import pickle, sys; f, a, k = pickle.load(sys.stdin.buffer); pickle.dump(f(*a, **k), sys.stdout.buffer)"


def outside_mpi_job(environment: Mapping[str, str]) -> dict[str, str]:
    """``environment`` without the variables by which an MPI launcher (Open MPI, PMIx) tells its ranks which job
    they belong to. Open MPI's permission to run as root is kept."""
    return {name: value for name, value in environment.items()
            if not name.startswith(MPI_JOB_PREFIXES) or name.startswith("OMPI_ALLOW_RUN_AS_ROOT")}


def every_core() -> None:
    """In a child, before its program starts: let it run on every core (where a cpuset does not hold them all, it
    keeps the affinity it inherited: a failure here would stop the child from starting)."""
    try:
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    except OSError:
        pass


def spare_core(comm: MPI.Comm) -> bool:
    """Whether the machine has a core that no rank of ``comm`` uses."""
    return (os.cpu_count() or 1) > comm.size


class Call:
    """``function(*args, **kwargs)`` computed in a fresh Python process (a module-level function of modules that
    do not start MPI; arguments and result pickled); ``result()`` waits for it."""

    def __init__(self, function: Callable[..., Any], *args: Any, **kwargs: Any):
        self.name = f"{function.__module__}.{function.__qualname__}"
        environment = outside_mpi_job(os.environ)
        environment["PYTHONPATH"] = os.pathsep.join(filter(None, [str(SOURCE_ROOT), environment.get("PYTHONPATH")]))
        with tempfile.TemporaryFile() as request:
            pickle.dump((function, args, kwargs), request)
            request.seek(0)
            self._process = subprocess.Popen([sys.executable, "-c", _CALL], stdin=request, stdout=subprocess.PIPE,
                                             stderr=subprocess.PIPE, env=environment, preexec_fn=every_core)

    def result(self) -> Any:
        """The function's value; RuntimeError with the child's last line if it raised or died."""
        stdout, stderr = self._process.communicate()
        if self._process.returncode != 0:
            tail = (stderr.decode(errors="replace").strip().splitlines() or ["no message"])[-1]
            raise RuntimeError(f"{self.name} failed in its child process (exit status {self._process.returncode}): {tail}")
        return pickle.loads(stdout)

    def cancel(self) -> None:
        """Stop the child if it still runs (nothing will collect it: the run failed)."""
        if self._process.poll() is None:
            self._process.kill()
        self._process.communicate()
