"""The 3D inflation study against the thesis's closed form and the independent 1D solution."""

from __future__ import annotations

import numpy as np
import pytest
import ufl
from mpi4py import MPI

from conftest import HEADLINE, command, run_in_process, summaries_serial_and_two_ranks
from workbench.core.model import resolve
from workbench.core.outputs import Log
from workbench.core.scene_format import load_scene
from workbench.fem import compat
from workbench.fem.problem import build
from workbench.references import radial


def test_headline_case_matches_nonlinear_1d(tmp_path):
    """p/mu = 0.01, nu = 0.48, R_O/R_I = 1.02 at the default resolution: the 3D answer is the 1D one.

    The acceptance bound is 0.5 %; the measured error is 7e-6, so 1e-4 is
    asserted to catch a regression long before it matters. The linear theory
    is 26 % off at this load, which the test also pins: p/mu = 0.01 is not small. That 26 % must be the 1D
    nonlinear solution's own distance from (2.117), to within the 3D-1D error (measured 8.4e-6, asserted 1e-4).
    """
    summary = run_in_process(tmp_path, [])
    assert summary["converged"] is True
    reference = summary["reference"]
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        assert summary["error"]["radial_1d"][key] < 1e-4
        nonlinear_excess = abs(reference["radial_1d"][key] / reference["linear"][key] - 1)
        assert nonlinear_excess > 0.2  # the load is not small
        assert summary["error"]["linear"][key] == pytest.approx(nonlinear_excess, abs=1e-4), key
    assert summary["results"]["inner_spread"] < 1e-4 * summary["results"]["inner_radial_displacement"]


def test_small_load_matches_linear_theory(tmp_path):
    """At p = 1e-4 mu the 3D result is within 0.5 % of (2.117) (measured 1.9e-3: the linear theory's own error) and
    within 6e-5 of the 1D nonlinear solution (measured 5.7e-6 and 5.8e-6)."""
    summary = run_in_process(tmp_path, ["load.inner_pressure=2000.0"])
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        assert summary["error"]["linear"][key] < 5e-3
        assert summary["error"]["radial_1d"][key] < 6e-5


def test_shell_mass_is_conserved(tmp_path):
    """The current shell volume from int J dV equals the volume between the deformed faces.

    So the mass (mean current density x current volume) stays rho_0 V_0 at every
    load step; a wrong cofactor in the pressure or volume forms breaks this.
    """
    run_in_process(tmp_path, [])
    rows = (tmp_path / "out" / "history.csv").read_text().splitlines()
    header = rows[0].split(",")
    values = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    column = {name: values[:, i] for i, name in enumerate(header)}
    scene = load_scene(HEADLINE)
    exact_mass = scene.material.density * 4 / 3 * np.pi * (scene.geometry.outer_radius ** 3 - scene.geometry.inner_radius ** 3)
    assert np.allclose(column["shell_volume_ratio_boundary"], column["shell_volume_ratio"], rtol=1e-9, atol=0)
    assert np.allclose(column["shell_mass_kg"], exact_mass, rtol=1e-5)  # discrete (curved) geometry vs exact sphere
    assert column["shell_volume_ratio"][-1] > 1.007  # the shell does change volume (J ~ 1.008)


def test_full_shell_gives_the_octant_answer(tmp_path):
    """The 3-2-1 point support of the full shell removes rigid motion without loading it.

    If the support carried load, or fixed a wrong component, the full shell's
    mean displacement and its spread would differ from the octant's.
    """
    coarse = ["geometry.mesh_size=1e-7", "load.inner_pressure=1e5", "study.load_steps=2"]
    octant = run_in_process(tmp_path / "octant", coarse)
    full = run_in_process(tmp_path / "full", coarse + ["geometry.sector=full"])
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        assert full["results"][key] == pytest.approx(octant["results"][key], rel=2e-6)  # measured 6e-7
        assert full["error"]["radial_1d"][key] < 1e-4
    assert full["results"]["inner_spread"] < 1e-4 * full["results"]["inner_radial_displacement"]


def _lame_l2_error(outer_ratio: float, degree: int, mesh_size: float, p_hat: float = 1e-6) -> float:
    """Relative L2 error of the 3D displacement against Lame's exact field (2.117) at tiny load."""
    scene = load_scene(HEADLINE, [
        f"geometry.outer_radius={outer_ratio * 1e-6}",
        f"geometry.mesh_size={mesh_size * 1e-6}",
        f"geometry.geometric_order={degree}",
        f"solver.element_degree={degree}",
        f"load.inner_pressure={p_hat * 20e6}",
        "material.poisson_ratio=0.3",
        "study.load_steps=1",
    ])
    problem = build(resolve(scene), MPI.COMM_WORLD, Log(MPI.COMM_WORLD, quiet=True))
    problem.ramp(Log(MPI.COMM_WORLD, quiet=True))
    beta = scene.material.beta
    Y_O3 = outer_ratio ** 3
    A = Y_O3 / (4 * Y_O3 - 4)
    B = 1 / ((6 * beta + 2) * Y_O3 - (6 * beta + 2))
    X = ufl.SpatialCoordinate(problem.disc.shell.mesh)
    R = ufl.sqrt(ufl.dot(X, X))
    exact = p_hat * (A / R ** 2 + B * R) * X / R
    dx = ufl.Measure("dx", metadata={"quadrature_degree": 8})
    difference = problem.disc.u - exact
    error = compat.assemble_scalar(compat.compile_form(ufl.dot(difference, difference) * dx), MPI.COMM_WORLD)
    norm = compat.assemble_scalar(compat.compile_form(ufl.dot(exact, exact) * dx), MPI.COMM_WORLD)
    return float(np.sqrt(error / norm))


@pytest.mark.parametrize("degree, expected_rate", [(1, 2.0), (2, 3.0)])
def test_convergence_rate_against_lame(degree, expected_rate):
    """P1 on straight cells converges at rate 2 in L2, P2 on curved cells at rate 3.

    A thick shell (R_O/R_I = 1.5) so refinement resolves the thickness; at
    p = 1e-6 mu the nonlinear terms are far below the discretisation error;
    nu = 0.3 because P1 tetrahedra lock as nu -> 0.5 (23 % error at nu = 0.48).
    The rate is the least-squares slope over three unstructured meshes
    (measured: 2.00 for P1, 2.8 for P2, whose meshes are still pre-asymptotic);
    a slope short of 85 % of the optimal one means a wrong form, a wrong
    geometry order or a quadrature too low for the element.
    """
    sizes = (0.2, 0.1, 0.05) if degree == 1 else (0.15, 0.1, 0.075)
    errors = [_lame_l2_error(1.5, degree, h) for h in sizes]
    rate = np.polyfit(np.log(sizes), np.log(errors), 1)[0]
    print(f"P{degree}: errors {errors}, fitted rate {rate:.3f}")
    assert rate > 0.85 * expected_rate
    assert errors[-1] < (5e-3 if degree == 1 else 1e-4)


@pytest.mark.fast
def test_failed_solve_is_reported_not_written(tmp_path):
    """A Newton solve that cannot converge stops the run with a reason; no results are written."""
    summary = run_in_process(tmp_path, ["solver.max_iterations=1", "study.max_cutbacks=1", "study.load_steps=1"])
    assert summary["converged"] is False
    assert "results" not in summary
    assert "p/mu = 0" in summary["failure"] and "DIVERGED_MAX_IT" in summary["failure"]
    assert "study.load_steps" in summary["failure"]


@pytest.mark.fast
def test_above_limit_pressure_is_refused_before_meshing():
    """Pressure control past the limit pressure has no solution; check says so with the limit's value."""
    p_max, _ = radial.limit_pressure(1.02, 0.48)
    result = command(["check", str(HEADLINE), "--set", f"load.inner_pressure={1.1 * p_max * 20e6}"])
    assert result.returncode == 2
    assert "load.inner_pressure" in result.stderr and f"{p_max:.4g}" in result.stderr


@pytest.mark.mpi
def test_two_ranks_give_the_serial_answer(tmp_path):
    """mpirun -n 2 gives the serial summary values to round-off (measured at most 1.9e-12, on the spreads, small
    differences of radii), asserted 1e-10, and only rank 0 prints progress."""
    summaries = summaries_serial_and_two_ranks(tmp_path, HEADLINE, [])
    assert summaries[2]["ranks"] == 2
    assert summaries[2]["dofs"] == summaries[1]["dofs"]
    for key, value in summaries[1]["results"].items():
        assert summaries[2]["results"][key] == pytest.approx(value, rel=1e-10, abs=1e-14), key


def test_full_shell_at_a_coarse_mesh_gives_the_octant_answer(tmp_path):
    """The full shell at h = 0.15 R_I, whose mesh once did not close (inner normals integrating to 0.013), now
    gives the octant's inflation at the same mesh size.

    An unclosed face under the follower pressure pushed the shell sideways by 5.5e-3 R_I: the spread of the
    inner radius (measured 1.7e-5 now, the octant's 1.6e-5) is asserted below 1e-4. The inner displacement
    equals the octant's to 1.7e-5 relative (asserted 2e-4) and the 1D solution's to 1.2e-4 (asserted 1e-3).
    The mesh itself is tested in tests/test_full_shell_mesh.py."""
    full, octant = tmp_path / "full", tmp_path / "octant"
    full.mkdir(), octant.mkdir()
    summary = run_in_process(full, ["geometry.sector=full", "geometry.mesh_size=1.5e-7"])
    same_mesh = run_in_process(octant, ["geometry.mesh_size=1.5e-7"])
    assert summary["converged"] is True
    results = summary["results"]
    assert results["inner_spread"] < 1e-4
    assert results["inner_radial_displacement"] == pytest.approx(same_mesh["results"]["inner_radial_displacement"],
                                                                 rel=2e-4)
    assert summary["error"]["radial_1d"]["inner_radial_displacement"] < 1e-3
