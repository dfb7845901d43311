"""Fast tier: the buckling study on a coarse mesh against Zoelly's thin-shell buckling pressure."""

from __future__ import annotations

import pytest

from conftest import REPO, run_in_process

BUCKLING = REPO / "runs" / "buckling.toml"


@pytest.mark.fast
def test_coarse_buckling_pressure_is_above_zoelly(tmp_path, verified):
    """runs/buckling.toml at h = 0.1 R_I in five load steps to 1.31 p_Zoelly.

    Zoelly's p_cr = 2E(H/R)^2/sqrt(3(1-nu^2)) is a thin-shell value: the converged 3D shell buckles
    about 3 % above it (1.035 at 0.035 R_I, tests/test_modes.py), and a coarse displacement mesh is
    stiffer still. Measured here 1.223 (the interpolation between 0.0018 and 0.00195 mu, degree 12), so
    1.0 < ratio < 1.3 is asserted; a buckling degree outside 9-15 means the wrong mode family.
    (Coarser meshes or fewer steps reach the bifurcation without crossing it, and the load stepping
    does not end there: keep these settings.)
    """
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1e-7", "study.load_steps=5"], BUCKLING)
    assert summary["converged"] is True
    results = summary["results"]
    ratio = results["buckling_pressure_ratio"] / summary["reference"]["zoelly"]["buckling_pressure_ratio"]
    assert 1.0 < ratio < 1.3
    verified("buckling", "thesis shell, h = 0.1 R_I, five load steps", "buckling pressure p_cr/mu",
             results["buckling_pressure_ratio"], summary["reference"]["zoelly"]["buckling_pressure_ratio"],
             "Zoelly's thin-shell p_cr (asserted above it, thin-shell theory's O(H/R))", 0.3)
    assert 9 <= results["buckling_mode_degree"] <= 15
