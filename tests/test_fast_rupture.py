"""Fast tier: the rupture study on a coarse mesh: the released strain energy is conserved."""

from __future__ import annotations

import math

import pytest

from conftest import REPO, run_in_process

RUPTURE = REPO / "runs" / "rupture.toml"


@pytest.mark.fast
def test_coarse_rupture_conserves_the_released_energy(tmp_path, verified):
    """runs/rupture.toml at h = 0.15 R_I, four load steps, one breathing period (20 steps), rho_inf = 1.

    With no load left after the release, K + W stays at the released strain energy: measured drift
    9.7e-6 at this mesh (9.3e-6 at 0.1 R_I), so 1e-4 is asserted; a load left applied, a wrong kinetic
    energy or a damping integrator breaks it. The rim starts opened by the tension and moves back.
    """
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.load_steps=4", "study.end_periods=1"],
                             RUPTURE)
    assert summary["converged"] is True
    results = summary["results"]
    assert results["energy_drift"] < 1e-4
    verified("rupture", "release of the opened shell, h = 0.15 R_I, one breathing period",
             "drift of K + W relative to the released strain energy", results["energy_drift"], 0.0,
             "energy conservation (no load after the release)", 1e-4, relative=False)
    assert results["initial_strain_energy"] > 0
    assert results["initial_rim_polar_angle"] > 2 * math.pi / 3 + 0.03
    assert results["final_rim_polar_angle"] < results["initial_rim_polar_angle"]
    assert results["steps"] == 20
