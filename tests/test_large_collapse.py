"""Large-amplitude collapse: released from 95 % of the limit pressure.

The reference is the 1D nonlinear radial elastodynamics of the same energy
(references/radial_dynamics.py: its own finite elements in R, velocity Verlet,
no DOLFINx), recomputed here from the scene's numbers.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from conftest import REPO, assert_finite_outputs, command
from workbench.core.scene_format import load_scene
from workbench.references import breathing, radial, radial_dynamics

SCENE = REPO / "runs" / "hard" / "large_collapse.toml"


@pytest.mark.hard
def test_collapse_from_near_the_limit_point_matches_nonlinear_1d(tmp_path):
    """runs/hard/large_collapse.toml as shipped: inflated to 0.95 p_max (inner stretch 1.26), released.

    The collapse time is 23 % longer than the linear pi/(2 omega_1) here, so
    only a right nonlinear answer passes. Measured (h = 0.12 R_I, T/100): 7.05e-4
    from the 1D value; the automatic mesh h = 0.08 R_I gives 6.85e-4, and with
    T/200 3.8e-4. Asserted: 1e-2 as the hard case requires, and 2e-3 to catch a
    regression of the step's accuracy. Energy (rho_inf = 0.9): max |E - E0| / E0
    measured 2.3e-4 (generalised-alpha's O(dt^2) error on the nonlinear shell;
    3.8e-5 at T/200), asserted bounded by 1e-3. The inflated state is the 1D
    one (measured 8.8e-5 at this mesh, asserted 3e-4). No NaN/Inf is written.
    """
    out = tmp_path / "out"
    result = command(["run", str(SCENE), "--out", str(out), "--quiet", "--set", "output.plots=false"])
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] is True

    scene = load_scene(SCENE)
    ratio, nu, p_hat = scene.outer_ratio, scene.material.poisson_ratio, scene.pressure_ratio
    p_max, _ = radial.limit_pressure(ratio, nu)
    assert 0.94 < p_hat / p_max < 0.96
    period = 2 * math.pi / breathing.breathing_frequency(ratio, nu)
    motion = radial_dynamics.radial_collapse(p_hat, ratio, nu, end_time=scene.study.end_periods * period)

    collapse = summary["results"]["collapse_time"]
    error = abs(collapse - motion.collapse_time) / motion.collapse_time
    assert error < 2e-3
    assert collapse / (period / 4) > 1.15  # far from the linear answer: the amplitude is large

    rows = list(csv.DictReader((out / "history.csv").read_text().splitlines()))
    energy = np.array([float(row["total_energy"]) for row in rows])
    inner = np.array([float(row["inner_radial_displacement"]) for row in rows])
    assert inner[0] == pytest.approx(motion.initial_inner_displacement, rel=3e-4)  # the same inflated state
    assert inner.min() < 0  # the run went past the collapse
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-3
    assert summary["results"]["max_inner_spread"] < 1e-3 * abs(inner[0])  # still spherical at the collapse
    assert assert_finite_outputs(out) >= 3
