"""Work handed to a child process (workbench/core/child_processes.py): the 1D reference beside the 3D run, and
the environment every child gets (pvbatch too) when it is started from a rank of an mpirun job."""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

from workbench.core.child_processes import Call, outside_mpi_job
from workbench.references import radial_dynamics

pytestmark = pytest.mark.fast


def test_a_call_in_a_child_gives_what_the_call_here_gives():
    """The 1D reference computed in a child is the one computed here, to the bit: the collapse run may take either."""
    arguments = (0.01, 1.1, 0.45)
    here = radial_dynamics.radial_collapse(*arguments, end_time=1.0)
    there = Call(radial_dynamics.radial_collapse, *arguments, end_time=1.0).result()
    assert math.isfinite(here.collapse_time) and there.collapse_time == here.collapse_time and there.steps == here.steps
    assert np.array_equal(there.inner_displacement, here.inner_displacement)


def test_a_call_that_raises_in_its_child_raises_here_with_its_message():
    with pytest.raises(RuntimeError, match="math.sqrt failed in its child process .*math domain error"):
        Call(math.sqrt, -1.0).result()


def test_a_cancelled_call_is_stopped_at_once():
    call = Call(time.sleep, 60.0)
    start = time.perf_counter()
    call.cancel()
    assert call._process.returncode is not None and time.perf_counter() - start < 5


def test_a_child_does_not_see_the_mpi_job(monkeypatch):
    """A child of a rank gets none of the launcher's variables (an MPI program started with them aborts in
    MPI_Init), and may run on every core (mpirun binds the rank to one)."""
    monkeypatch.setenv("OMPI_COMM_WORLD_RANK", "0")
    monkeypatch.setenv("PMIX_RANK", "0")
    assert Call(os.getenv, "OMPI_COMM_WORLD_RANK").result() is None
    assert Call(os.getenv, "PMIX_RANK").result() is None
    bound = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(bound)})  # as mpirun binds a rank
        assert Call(os.sched_getaffinity, 0).result() >= bound  # every core this process may use, not one
    finally:
        os.sched_setaffinity(0, bound)


def test_the_mpi_job_variables_are_left_out_of_a_childs_environment():
    """The variables a launcher gives a rank go; the rest, and Open MPI's permission to run as root, stay."""
    kept = outside_mpi_job({"OMPI_COMM_WORLD_RANK": "0", "PMIX_RANK": "0", "OMPI_MCA_ess_base_jobid": "1",
                            "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
                            "DISPLAY": ":99", "PATH": "/usr/bin"})
    assert kept == {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "DISPLAY": ":99",
                    "PATH": "/usr/bin"}
