"""The tutorials in tutorials/ run as scripts from the venv and print the right physics.

Each is run as a user would run it (its own process, another working directory, the output directory from
WORKBENCH_TUTORIAL_OUT), and the key numbers it writes to key_results.json are checked against references
computed here, independently of the run's summary.
"""

from __future__ import annotations

import cmath
import json
import math
import os
import sys
from pathlib import Path

import pytest

from conftest import REPO, assert_png, run_process


def run_tutorial(tmp_path: Path, name: str, png: str) -> dict:
    """Run tutorials/<name>.py with the venv's python from tmp_path; check its plot is a real PNG; its key results."""
    out = tmp_path / "out"
    result = run_process([sys.executable, str(REPO / "tutorials" / f"{name}.py")], cwd=tmp_path,
                         env=dict(os.environ, WORKBENCH_TUTORIAL_OUT=str(out)))
    assert result.returncode == 0, result.stderr[-3000:]
    assert_png(out / png)
    return json.loads((out / "key_results.json").read_text())


@pytest.mark.fast
def test_inflation_and_collapse_tutorial(tmp_path):
    """The inflation and collapse tutorial (coarse mesh, 0.6 periods) reports the thesis shell's answers.

    The closed form it evaluates must be the thesis's (2.117) as the reference module computes it (to round-off);
    the 3D inflation the 1D nonlinear solution (measured 1.1e-4 at this mesh, asserted 1e-3), 26 % above the closed
    form; the collapse time the 1D nonlinear dynamics' (0.495671; measured 7.6e-4, asserted 5e-3: the linear 0.470 is
    5 % off) and its linear time pi/(2 omega_1) the root of (2.154).
    """
    from workbench.references import breathing, radial, radial_dynamics

    key = run_tutorial(tmp_path, "inflation_and_collapse", "collapse_curve.png")
    assert key["closed_form_2_117"] == pytest.approx(radial.linear_inflation(0.01, 1.02, 0.48).y[0] - 1, rel=1e-12)
    nonlinear = radial.nonlinear_inflation(0.01, 1.02, 0.48).y[0] - 1
    assert key["inner_displacement"] == pytest.approx(nonlinear, rel=1e-3)
    assert key["inner_displacement"] / key["closed_form_2_117"] - 1 == pytest.approx(0.260, abs=5e-3)
    reference = radial_dynamics.radial_collapse(0.01, 1.02, 0.48, end_time=0.6 * 2 * math.pi / breathing.breathing_frequency(1.02, 0.48))
    assert key["collapse_time"] == pytest.approx(reference.collapse_time, rel=5e-3)
    assert key["collapse_time_linear"] == pytest.approx(breathing.collapse_time_linear(1.02, 0.48), rel=1e-9)
    gamma_ns = math.sqrt(1100 * 1e-12 / 20e6) * 1e9
    assert key["collapse_time_ns"] == pytest.approx(key["collapse_time"] * gamma_ns, rel=1e-12)


@pytest.mark.fast
def test_bubble_in_water_ultrasound_tutorial(tmp_path):
    """The ultrasound tutorial (coated bubble in viscous water, 1 kPa at 10.9 MHz, 3 periods) reports the forced motion.

    Its resonance is the shell-gas-liquid root of the same scene; the 3D forced amplitude is the exact linear
    steady response (3.86 nm; measured 1.1e-3, asserted 1e-2: 10 % off resonance it is a quarter of that) with its
    phase against the drive (near +pi/2 at resonance; measured 0.005 rad from the linear phase, asserted 0.05;
    10 % off resonance it moves by 1.3 rad).
    """
    from workbench.core.scene_format import load_scene
    from workbench.core.spherical import bubble_reference
    from workbench.references.bubble import breathing_frequency, forced_response

    key = run_tutorial(tmp_path, "bubble_in_water_ultrasound", "radius_and_drive.png")
    assert key["effects_active"] == ["ambient", "gas", "liquid", "ultrasound"]
    scene = load_scene(REPO / "runs" / "bubble_in_liquid.toml", ["liquid.viscosity=1e-3"])
    bubble = bubble_reference(scene)
    assert key["resonance_hz"] == pytest.approx(breathing_frequency(bubble).real / (2 * math.pi), rel=1e-9)
    response = forced_response(bubble, 2 * math.pi * 10.9e6, 1e3)[0]
    assert key["forced_amplitude_m"] == pytest.approx(abs(response), rel=1e-2)
    assert key["forced_phase"] == pytest.approx(cmath.phase(response), abs=0.05)


@pytest.mark.fast
def test_parameter_sweep_tutorial(tmp_path):
    """The sweep tutorial (modes study over nu = 0.3..0.49, coarse mesh) gives each case's breathing frequency.

    Every case's 3D omega_1 must be the root of det M (2.154) for its nu, computed here (measured 1.0e-5 at
    nu = 0.3 to 6.5e-5 at 0.49, asserted 1.5e-4; a step of 0.01 in nu moves omega by 1.3 %), and the reference
    it plots that root to round-off.
    """
    from workbench.references.breathing import breathing_frequency

    key = run_tutorial(tmp_path, "parameter_sweep", "breathing_frequency.png")
    assert key["poisson_ratio"] == [0.3, 0.4, 0.45, 0.48, 0.49]
    for nu, omega, reference in zip(key["poisson_ratio"], key["breathing_frequency"], key["breathing_frequency_reference"]):
        exact = breathing_frequency(1.02, nu)
        assert reference == pytest.approx(exact, rel=1e-9), nu
        assert omega == pytest.approx(exact, rel=1.5e-4), nu
