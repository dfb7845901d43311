"""The buckling study gives the serial answer under mpirun -n 2 (the other studies have their own MPI tests)."""

from __future__ import annotations

import pytest

from conftest import REPO, summaries_serial_and_two_ranks


@pytest.mark.mpi
def test_two_ranks_give_the_serial_buckling_pressure(tmp_path):
    """mpirun -n 2 gives the serial critical pressure to round-off (measured 2.4e-12, asserted 1e-10), and the same
    buckling degree.

    A coarse mesh (h = 0.1 R_I, five load steps, about 20 s serially): the
    critical pressure is interpolated between the last stable and the first
    unstable step, so a lowest eigenvalue that depended on the partition
    would show here; accuracy against Zoelly is tested in test_modes.py.
    """
    summaries = summaries_serial_and_two_ranks(tmp_path, REPO / "runs" / "buckling.toml", [
        "output.fields=false", "geometry.mesh_size=1e-7", "study.load_steps=5"])
    serial, parallel = summaries[1]["results"], summaries[2]["results"]
    assert summaries[2]["ranks"] == 2
    assert parallel["buckling_pressure_ratio"] == pytest.approx(serial["buckling_pressure_ratio"], rel=1e-10)
    assert parallel["buckling_mode_degree"] == serial["buckling_mode_degree"]
