"""Near-incompressible shells (nu -> 1/2): the references' limit, the formulation choice, and the hard cases.

The hard cases run the headline inflation (p = 0.01 mu) and the breathing
mode at nu = 0.49, 0.499, 0.4999 (beta up to 2500) changing only nu, at the
default resolution, and compare with the 1D radial solution, the exact root
of det M and the incompressible closed forms.
"""

from __future__ import annotations

import json

import pytest

from conftest import REPO, assert_finite_outputs, command, summaries_serial_and_two_ranks
from test_modes import exact_symmetric_modes_below_breathing
from workbench.references import breathing, incompressible, radial

HARD = REPO / "runs" / "hard"
RATIO = 1.02  # R_O/R_I of the hard scenes
NUS = (0.49, 0.499, 0.4999)


def _beta(nu: float) -> float:
    return nu / (1 - 2 * nu)


@pytest.mark.fast
def test_references_approach_the_incompressible_closed_forms_as_one_over_beta():
    """The 1D radial solution and the root of det M stay valid at beta ~ 2500 and beyond: their distance to the
    incompressible closed forms (derived independently) falls exactly as 1/beta, so beta x distance is the same
    number from beta = 250 to 25000 (a reference that overflowed or lost digits at large beta would break it)."""
    inner, outer = incompressible.inflation(0.01, RATIO)
    omega = incompressible.breathing_frequency(RATIO)
    scaled = {"inner": [], "outer": [], "omega": []}
    for nu in (0.499, 0.4999, 0.49999):
        state = radial.nonlinear_inflation(0.01, RATIO, nu)
        scaled["inner"].append(_beta(nu) * (state.inner_displacement / inner - 1))
        scaled["outer"].append(_beta(nu) * (state.outer_displacement / outer - 1))
        scaled["omega"].append(_beta(nu) * (breathing.breathing_frequency(RATIO, nu) / omega - 1))
    for key, values in scaled.items():
        assert values[0] == pytest.approx(values[-1], rel=0.01), (key, values)
        assert abs(values[0]) > 0.01, (key, values)  # a real 1/beta term, not a zero difference


@pytest.mark.fast
def test_shooting_reference_survives_beta_2500():
    """The thesis-ODE shooting (an independent route to the 1D solution) used to overflow at nu = 0.4999 in its
    inner-slope bracket (a float power of -5000); it now agrees with the solve_bvp route there."""
    shooting = radial.nonlinear_inflation(0.01, RATIO, 0.4999, method="shooting")
    bvp = radial.nonlinear_inflation(0.01, RATIO, 0.4999)
    assert shooting.inner_displacement == pytest.approx(bvp.inner_displacement, rel=1e-8)
    assert shooting.outer_displacement == pytest.approx(bvp.outer_displacement, rel=1e-8)


@pytest.mark.fast
def test_incompressible_inflation_closed_form_is_its_own_equilibrium():
    """The closed-form pressure is the integral of the radial equilibrium: check it against a quadrature of
    2 (lam^2 - lam^-4)/r dr over the deformed shell at one stretch (a sign or power slip would show)."""
    from scipy.integrate import quad

    stretch = 1.05
    r_out = incompressible.outer_radius(stretch, RATIO)

    def integrand(r: float) -> float:
        lam = r / (r ** 3 - stretch ** 3 + 1) ** (1 / 3)
        return 2 * (lam ** 2 - lam ** -4) / r

    integral = quad(integrand, stretch, r_out, epsabs=0, epsrel=1e-13)[0]
    assert incompressible.inflation_pressure(stretch, RATIO) == pytest.approx(integral, rel=1e-10)
    inner, _ = incompressible.inflation(incompressible.inflation_pressure(stretch, RATIO), RATIO)
    assert inner == pytest.approx(stretch - 1, rel=1e-10)


@pytest.mark.fast
@pytest.mark.parametrize("nu, expected", [(0.48, "displacement"), (0.49, "displacement"), (0.495, "mixed"), (0.4999, "mixed")])
def test_auto_formulation_follows_nu(nu, expected):
    """solver.formulation = "auto" keeps the displacement form for the headline nu = 0.48 (its numbers must not
    change) and switches to the mixed form from nu = 0.495 up; an explicit choice wins."""
    from workbench.core.model import formulation
    from workbench.core.scene_format import load_scene

    scene = load_scene(HARD / "incompressible_inflation.toml", [f"material.poisson_ratio={nu}"])
    assert formulation(scene) == expected
    forced = load_scene(HARD / "incompressible_inflation.toml",
                        [f"material.poisson_ratio={nu}", 'solver.formulation="displacement"'])
    assert formulation(forced) == "displacement"


@pytest.mark.fast
def test_studies_without_the_mixed_form_refuse_it_before_meshing():
    """A collapse at nu = 0.4999 would resolve to the mixed form, which the collapse study does not have: a
    one-line error naming solver.formulation and the Poisson ratio, exit 2 (no mesh, no output)."""
    result = command(["check", str(REPO / "runs" / "collapse.toml"), "--set", "material.poisson_ratio=0.4999"])
    assert result.returncode == 2
    message = result.stderr.strip()
    assert len(message.splitlines()) == 1
    assert "solver.formulation" in message and "material.poisson_ratio = 0.4999" in message
    forced = command(["check", str(REPO / "runs" / "collapse.toml"), "--set", "material.poisson_ratio=0.4999",
                      "--set", 'solver.formulation="displacement"'])
    assert forced.returncode == 0, forced.stderr


def _run(tmp_path, scene: str, nu: float, *sets: str) -> tuple[dict, object]:
    out = tmp_path / "out"
    args = ["run", str(HARD / scene), "--out", str(out), "--quiet", "--set", f"material.poisson_ratio={nu}"]
    for item in sets:
        args += ["--set", item]
    result = command(args)
    assert result.returncode == 0, result.stderr
    return json.loads((out / "summary.json").read_text()), out


@pytest.mark.hard
@pytest.mark.parametrize("nu", NUS)
def test_incompressible_inflation(tmp_path, nu):
    """Inflation to p = 0.01 mu changing only nu: the 1D radial solution to 1e-4 (1 % is the hard case's requirement;
    measured 1.0e-5 at nu = 0.49, 3.0e-6 at 0.499 and 0.4999) and, from nu = 0.499, the incompressible closed form to
    1/beta (the compressible answer's own distance from it, measured 0.69/beta inner and 0.72/beta outer); finite
    outputs, fields included."""
    summary, out = _run(tmp_path, "incompressible_inflation.toml", nu, "output.plots=false")
    assert summary["converged"]
    assert summary["formulation"] == ("mixed" if nu >= 0.495 else "displacement")
    results = summary["results"]
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        assert summary["error"]["radial_1d"][key] < 1e-4, (key, summary["error"])
    if nu >= 0.499:  # the compressible answer is about 0.7/beta above the incompressible one
        inner, outer = incompressible.inflation(0.01, RATIO)
        assert results["inner_radial_displacement"] == pytest.approx(inner, rel=1 / _beta(nu))
        assert results["outer_radial_displacement"] == pytest.approx(outer, rel=1 / _beta(nu))
    assert assert_finite_outputs(out) >= 3


@pytest.mark.hard
@pytest.mark.parametrize("nu", NUS)
def test_incompressible_breathing_mode(tmp_path, nu):
    """The breathing mode changing only nu, identified by its shape: the exact root of det M to 4e-5 (the hard case
    asks 1 %; measured 3.5e-6 at nu = 0.49, 3.2e-7 at 0.499 and 0.4999) and, from nu = 0.499, the incompressible
    closed form to 0.5/beta (the compressible root's own distance from it, measured 0.33/beta); finite outputs, mode
    shapes included."""
    summary, out = _run(tmp_path, "incompressible_modes.toml", nu, "output.plots=false")
    assert summary["converged"]
    assert summary["formulation"] == ("mixed" if nu >= 0.495 else "displacement")
    assert summary["error"]["linear"]["breathing_frequency"] < 4e-5, summary["error"]
    if nu >= 0.499:  # the compressible root is 0.33/beta below the incompressible one (measured 1.33e-3 at 0.499)
        expected = incompressible.breathing_frequency(RATIO)
        assert summary["results"]["breathing_frequency"] == pytest.approx(expected, rel=0.5 / _beta(nu))
    assert 0 < summary["results"]["modes_below_breathing"] <= exact_symmetric_modes_below_breathing(RATIO, nu)
    assert assert_finite_outputs(out) >= 3


@pytest.mark.hard
@pytest.mark.mpi
def test_mixed_inflation_serial_and_two_ranks_agree(tmp_path):
    """The mixed block solve partitions u and the P1 pressure over two ranks: the same inflation to 1e-9
    (coarse in-plane mesh, four load steps, to keep it short)."""
    sets = ["output.fields=false", "geometry.mesh_size=1.5e-7", "study.load_steps=4"]
    summaries = summaries_serial_and_two_ranks(tmp_path, HARD / "incompressible_inflation.toml", sets)
    for ranks, summary in summaries.items():
        assert summary["converged"] and summary["formulation"] == "mixed", ranks
    one, two = (summaries[n]["results"]["inner_radial_displacement"] for n in (1, 2))
    assert two == pytest.approx(one, rel=1e-9)


@pytest.mark.hard
def test_mixed_inertia_count_is_the_eigenvalue_count():
    """The modes study counts the elastic modes below the breathing mode by the inertia of K - sigma M less the
    pressure dofs (each adds a negative eigenvalue: the pressure block is negative definite). Check that number
    against SLEPc's own eigenvalues below sigma on a coarse mesh at nu = 0.4999 (all of them found: the
    eigenpairs nearest sigma/2 reach past sigma)."""
    from mpi4py import MPI

    from workbench.core.model import resolve
    from workbench.core.scene_format import load_scene
    from workbench.fem.problem import build
    from workbench.solvers import mixed
    from workbench.solvers.eigen import count_below, solve_eigenproblem

    scene = load_scene(HARD / "incompressible_modes.toml", ["geometry.mesh_size=2.5e-7"])
    problem = build(resolve(scene), MPI.COMM_WORLD, lambda message: None)
    K, M = mixed.modal_matrices(problem.disc, problem.pressure_field, (problem.material,), problem.material,
                                problem.disc.bcs)
    sigma = breathing.breathing_frequency(RATIO, scene.material.poisson_ratio) ** 2
    below = count_below(K, M, sigma) - problem.pressure_field.dofs
    pairs = solve_eigenproblem(K, M, sigma / 2, below + 6, symmetric=True)
    assert max(pair.omega_squared for pair in pairs) > sigma
    assert below == sum(1 for pair in pairs if pair.omega_squared < sigma) > 0
