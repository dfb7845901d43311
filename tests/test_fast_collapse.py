"""Fast tier: the collapse study on a coarse mesh against the independent 1D nonlinear radial dynamics."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from conftest import REPO, run_in_process
from workbench.post.timeseries import damped_oscillation_fit
from workbench.references.generalised_alpha import discrete_mode

COLLAPSE = REPO / "runs" / "collapse.toml"


@pytest.mark.fast
def test_coarse_collapse_time_matches_nonlinear_1d(tmp_path, verified):
    """runs/collapse.toml at h = 0.15 R_I for 0.3 breathing periods (30 steps, past the first return).

    The collapse time against the 1D nonlinear dynamics (Verlet on 1D elements, same energy): measured
    7.6e-4 at this mesh (7.2e-4 at the headline's 0.08 R_I: the time step's error), so 5e-3 is asserted,
    the acceptance bound. The linear theory pi/(2 omega_1) is 5.35 % short at p/mu = 0.01: the 1D nonlinear
    model's own excess over it (5.43 %) to within the 3D-1D difference (measured 8.0e-4, asserted 1.5e-3, the
    time step's error that the 1D check above bounds).
    """
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.end_periods=0.3"], COLLAPSE)
    assert summary["converged"] is True
    error = summary["error"]
    assert error["radial_1d"]["collapse_time"] < 5e-3
    assert error["radial_1d"]["outer_collapse_time"] < 5e-3
    reference = summary["reference"]
    verified("collapse", "release from p/mu = 0.01, h = 0.15 R_I", "collapse time t*/gamma",
             summary["results"]["collapse_time"], reference["radial_1d"]["collapse_time"],
             "1D nonlinear radial dynamics (Verlet)", 5e-3)
    nonlinear_excess = reference["radial_1d"]["collapse_time"] / reference["linear"]["collapse_time"] - 1
    assert nonlinear_excess > 0.04  # the load is not small
    assert error["linear"]["collapse_time"] == pytest.approx(nonlinear_excess, abs=1.5e-3)
    verified("collapse", "release from p/mu = 0.01, h = 0.15 R_I", "collapse time's excess over pi/(2 omega_1)",
             error["linear"]["collapse_time"], nonlinear_excess, "the 1D dynamics' excess over pi/(2 omega_1)", 1.5e-3,
             relative=False)
    assert summary["results"]["steps"] == 30


@pytest.mark.fast
def test_a_small_collapse_has_generalised_alphas_own_frequency_and_decay(tmp_path, verified):
    """The time integrator itself: a linear-amplitude release (p/mu = 1e-4) at rho_inf = 0.6 and 12 steps a
    period (omega h = 0.52), where generalised-alpha's numerical dispersion and damping are large, must follow
    the scheme's exact amplification matrix for the breathing mode (references/generalised_alpha.py, numpy,
    independent of PETSc). Fitted after TS's start-up transient (0.75 period): measured 4e-5 from its discrete
    frequency and 0.2 % from its decay rate, asserted 5e-4 and 3 %. The wrong spectral radius (0.54) moves
    the frequency by 2.3e-3 and the decay by 30 %."""
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "load.inner_pressure=2e3", "study.rho_inf=0.6",
                                        "study.steps_per_period=12", "study.end_periods=4"], COLLAPSE)
    assert summary["converged"] is True
    rows = list(csv.DictReader((tmp_path / "out" / "history.csv").read_text().splitlines()))
    t = np.array([float(row["time"]) for row in rows])
    x = np.array([float(row["inner_radial_displacement"]) for row in rows])
    omega = summary["reference"]["linear"]["breathing_frequency"]
    frequency, decay = discrete_mode(0.6, omega, summary["results"]["time_step"])
    late = t > 0.75 * 2 * math.pi / omega
    fit = damped_oscillation_fit(t[late], x[late])
    assert fit["angular_frequency"] == pytest.approx(frequency, rel=5e-4)
    assert fit["decay_rate"] == pytest.approx(decay, rel=3e-2)
    case = "p/mu = 1e-4, rho_inf = 0.6, 12 steps a period"
    scheme = "generalised-alpha's exact amplification matrix"
    verified("collapse", case, "discrete breathing frequency", fit["angular_frequency"], frequency, scheme, 5e-4)
    verified("collapse", case, "numerical decay rate", fit["decay_rate"], decay, scheme, 3e-2)
