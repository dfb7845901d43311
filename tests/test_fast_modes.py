"""Fast tier: the modes study on a coarse mesh against the exact breathing root of det M (2.154)."""

from __future__ import annotations

import pytest

from conftest import REPO, run_in_process
from test_modes import exact_symmetric_modes_below_breathing

MODES = REPO / "runs" / "modes.toml"


@pytest.mark.fast
def test_coarse_breathing_frequency_is_the_exact_root(tmp_path, verified):
    """runs/modes.toml at h = 0.15 R_I, six eigenpairs around the breathing estimate.

    The breathing mode, found by its shape (n = 0, radial participation ~1) among bending modes, is
    within 4e-4 of the root of det M: measured 4.1e-5 at this mesh (1.9e-6 at 0.08 R_I). The modes counted below
    it by matrix inertia are at most the exact equations' 36 (the finite-element frequencies are upper bounds, so
    this mesh misses under-resolved high degrees: measured 25; the default mesh finds all 36, tests/test_modes.py),
    so a spurious mode or a miscounted inertia shows.
    """
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.modes=6"], MODES)
    results = summary["results"]
    assert summary["error"]["linear"]["breathing_frequency"] < 4e-4
    verified("modes", "stress-free thesis shell, h = 0.15 R_I", "breathing frequency omega gamma",
             results["breathing_frequency"], summary["reference"]["linear"]["breathing_frequency"],
             "exact root of det M (2.154)", 4e-4)
    breathing = results["modes"][results["breathing_mode_index"]]
    assert breathing["kind"] == "spheroidal" and breathing["degree"] == 0
    assert breathing["radial_participation"] > 0.99
    assert exact_symmetric_modes_below_breathing(1.02, 0.48) == 36  # the frequency equation's count
    assert results["modes_below_breathing"] == 25  # regression value of this mesh, which misses 11 high degrees
