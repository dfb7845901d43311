"""Fast tier: the collapse study on a coarse mesh against the independent 1D nonlinear radial dynamics."""

from __future__ import annotations

import pytest

from conftest import REPO, run_in_process

COLLAPSE = REPO / "runs" / "collapse.toml"


@pytest.mark.fast
def test_coarse_collapse_time_matches_nonlinear_1d(tmp_path):
    """runs/collapse.toml at h = 0.15 R_I for 0.3 breathing periods (30 steps, past the first return).

    The collapse time against the 1D nonlinear dynamics (Verlet on 1D elements, same energy): measured
    7.6e-4 at this mesh (7.2e-4 at the headline's 0.08 R_I: the time step's error), so 5e-3 is asserted,
    the acceptance bound. The linear theory pi/(2 omega_1) is 5.35 % short at p/mu = 0.01; the band pins it.
    """
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.end_periods=0.3"], COLLAPSE)
    assert summary["converged"] is True
    error = summary["error"]
    assert error["radial_1d"]["collapse_time"] < 5e-3
    assert error["radial_1d"]["outer_collapse_time"] < 5e-3
    assert 0.045 < error["linear"]["collapse_time"] < 0.065
    assert summary["results"]["steps"] == 30
