"""The liquid's added mass of the shapes in the time integration (Elastodynamics with ``added_mass``): a
small degree-2 mode of the thesis's shell in water oscillates at the exact liquid-loaded frequency.

The reference is the frequency equation of the hollow sphere with the liquid's potential-flow pressure on the
outer face (workbench.references.sphere_modes, liquid=...). The shape is the 3D lower n = 2 eigenvector with
that added mass; its free motion is integrated by TSALPHA2, the residual carrying sum c (b . u_tt) b and the
Jacobian its Woodbury inverse, and the period is read from the zero crossings of the mode's coordinate.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess

import numpy as np
import pytest
from mpi4py import MPI

from conftest import REPO, WORKBENCH, command, summaries_serial_and_two_ranks, wait_for_checkpoint
from forms.material import NeoHookean
from geometry.shell import build_shell
from workbench.core import liquid_degrees
from workbench.fem import compat, liquid_shapes
from workbench.fem.discretisation import discretise
from workbench.fem.modal import modal_forms
from workbench.post.timeseries import zero_crossings
from workbench.references import sphere_modes
from workbench.solvers.dynamics import DynamicsSettings, Elastodynamics
from workbench.solvers.eigen import solve_eigenproblem
from workbench.solvers.newton import Timings

RATIO, NU, WATER = 1.02, 0.48, 1000.0 / 1100.0
STEPS_PER_PERIOD = 60


def _period_in_water(added_mass: bool) -> tuple[float, float]:
    """(3D period of the n = 2 mode from its free motion, exact liquid-loaded period)."""
    shell = build_shell(MPI.COMM_WORLD, RATIO, mesh_size=0.1)
    disc = discretise(shell, 2, 4)
    material = NeoHookean(NU / (1 - 2 * NU))
    loading = liquid_shapes.shape_loading(disc, WATER, RATIO, 16)  # without a liquid term: the reference mass
    pairs = loading.pairs
    exact = sphere_modes.spheroidal_frequencies(2, RATIO, NU, liquid=WATER)[0]
    stiffness, mass, bcs = modal_forms(disc, (material,))
    K = compat.assemble_matrix(stiffness, bcs, diagonal=1.0)
    M = compat.assemble_matrix(mass, bcs, diagonal=0.0)
    mode = solve_eigenproblem(K, M, exact**2, 1, symmetric=True, low_rank_M=pairs)[0]
    shape = mode.vector
    shape.scale(1e-5 / shape.norm(norm_type=3))  # a linear amplitude: 1e-5 R_I at most
    shape.copy(disc.u.vector)
    compat.scatter_forward(disc.u)
    period = 2 * math.pi / exact
    settings = DynamicsSettings(time_step=period / STEPS_PER_PERIOD, end_time=1.6 * period, rho_inf=1.0)
    dynamics = Elastodynamics(disc, (material,), settings, Timings(), added_mass=loading if added_mass else None)
    times, coordinate = [0.0], [1.0]
    norm = shape.dot(shape)

    def on_step(state) -> None:
        times.append(state.time)
        coordinate.append(disc.u.vector.dot(shape) / norm)

    dynamics.run(on_step)
    crossings = zero_crossings(np.array(times), np.array(coordinate))
    return 2 * (crossings[1] - crossings[0]), period


def test_a_shape_in_water_oscillates_at_the_exact_liquid_loaded_frequency(verified):
    """The 3D period within 0.3 % of the exact one (measured 8.8e-4 at h = 0.1 R_I; the time step's own error,
    (omega dt)^2/24 at 60 steps a period, is 5e-4). Without the added mass the same shape oscillates 3.4 times
    faster (the liquid's mass is 15 times the shell's for n = 2), so a missing or misweighted term fails by far."""
    measured, exact = _period_in_water(added_mass=True)
    verified("liquid-modes", "thesis shell in water (octant), h = 0.1 R_I, free motion by TSALPHA2",
             "period of the lowest n = 2 mode", measured, exact, "exact liquid-loaded frequency equation", 3e-3)


def test_without_the_added_mass_the_shape_is_far_faster():
    """The control of the test above: the vacuum shell's period with the water's mode shape is under half the
    liquid-loaded one, so that test's agreement is the added mass's doing."""
    measured, exact = _period_in_water(added_mass=False)
    assert measured < 0.5 * exact, (measured, exact)


@pytest.mark.mpi
def test_a_collapse_in_water_is_the_same_on_two_ranks(tmp_path):
    """The released headline shell in water, past its collapse (0.35 of its breathing period) on a coarse octant: the shapes'
    added mass is a sum over the ranks' parts of each load vector and of the Woodbury products, so mpirun -n 2
    gives the serial motion, the breathing displacement and the non-spherical spread (the part the added mass
    acts on), to 1e-6 (the acceptance's bound; measured 2.7e-13 for the spread, 0 for the displacement). The summary
    states the degrees loaded."""
    sets = ["liquid.density=1000", "geometry.mesh_size=1.5e-7", "study.end_periods=0.35",
            "study.steps_per_period=40", "output.fields=false"]
    summaries = summaries_serial_and_two_ranks(tmp_path, REPO / "runs" / "collapse.toml", sets)
    serial, parallel = (summaries[n]["results"] for n in (1, 2))
    for key in ("min_inner_displacement", "max_inner_spread"):
        assert parallel[key] == pytest.approx(serial[key], rel=1e-6), key
    assert serial["liquid_max_degree"] == liquid_degrees.automatic_max_degree(RATIO, 0.15, "octant")


@pytest.mark.mpi
def test_a_full_shell_collapse_in_water_is_the_same_on_two_ranks(tmp_path):
    """The full shell (every degree and order, 288 added-mass terms at N = 16, h = 0.2 R_I) released in water past
    its first return: serial and mpirun -n 2 give the same collapse time, compression and non-spherical spread to
    1e-6 (the acceptance's bound), so the 3-2-1 support, the harmonics of all orders and the Woodbury solve are
    partitioned correctly (measured: 3e-13 for the spread, 3e-15 for the rest)."""
    sets = ["geometry.sector='full'", "geometry.mesh_size=2e-7", "liquid.density=1000", "study.end_periods=0.35",
            "study.steps_per_period=40", "output.fields=false"]
    summaries = summaries_serial_and_two_ranks(tmp_path, REPO / "runs" / "collapse.toml", sets)
    serial, parallel = (summaries[n]["results"] for n in (1, 2))
    for key in ("collapse_time", "min_inner_displacement", "max_inner_spread"):
        assert parallel[key] == pytest.approx(serial[key], rel=1e-6), key
    assert serial["liquid_max_degree"] == liquid_degrees.automatic_max_degree(RATIO, 0.2, "full")


def test_a_killed_collapse_in_water_resumes_to_the_uninterrupted_one(tmp_path, spawn):
    """SIGKILL after a checkpoint, then --resume: the same collapse time and non-spherical spread as the run that
    was not interrupted, to 1e-9. Full Newton to round-off (as tests/test_restart.py; the liquid's Jacobian leaves its
    small convective parts to Newton, which then contracts linearly, so the tolerances are tightened: at the
    default 1e-9 the two runs differ by 1.2e-9), so the restart's start-up
    (the sparse part alone, then the step's Jacobian with the liquid's rank-one terms and the shapes' added mass
    in the Woodbury solve) must give back the saved acceleration exactly."""
    sets = ["liquid.density=1000", "geometry.mesh_size=1.5e-7", "study.end_periods=0.35", "output.fields=false",
            "output.plots=false", "output.checkpoint_every=5", "study.newton_step_tolerance=0", "study.refactor_every=1",
            "solver.rtol=1e-12", "solver.atol=1e-14"]
    args = [a for s in sets for a in ("--set", s)]
    scene = str(REPO / "runs" / "collapse.toml")
    whole = tmp_path / "whole"
    assert command(["run", scene, "--out", str(whole), "--quiet", *args]).returncode == 0
    killed = tmp_path / "killed"
    process = spawn(WORKBENCH + ["run", scene, "--out", str(killed), "--quiet", *args], stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL)
    wait_for_checkpoint(killed, 10, process)
    process.send_signal(signal.SIGKILL)
    process.wait()
    result = command(["run", scene, "--out", str(killed), "--quiet", "--resume", *args])
    assert result.returncode == 0, result.stderr
    expected, resumed = (json.loads((out / "summary.json").read_text())["results"] for out in (whole, killed))
    for key in ("collapse_time", "min_inner_displacement", "max_inner_spread"):
        assert resumed[key] == pytest.approx(expected[key], rel=1e-9), key
