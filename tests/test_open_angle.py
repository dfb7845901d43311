"""The open-angle study (thesis ch. 3): refusal without support, self-equilibrated rim, support reaction, MPI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import REPO, command, run_in_process, summaries_serial_and_two_ranks
from workbench.core import checks
from workbench.core.scene_format import load_scene
from workbench.references import radial

TRACTION = REPO / "runs" / "open_angle.toml"
EQUILIBRATED = REPO / "runs" / "open_angle_equilibrated.toml"
COARSE = ["geometry.mesh_size=1e-7", "study.load_steps=3"]


@pytest.mark.fast
def test_rim_traction_without_support_is_refused(tmp_path):
    """A rim tension alone pulls the shell along -z: with load.support = none no static solution exists.

    The run must stop with exit 2 and the explanation naming the key and the
    remedies, before any output directory is made (no traceback, no result).
    """
    out = tmp_path / "out"
    result = command(["run", str(TRACTION), "--out", str(out), "--set", "load.support=none"])
    assert result.returncode == 2
    assert "load.support: no static equilibrium exists" in result.stderr
    assert "pole-patch" in result.stderr and "self-equilibrated" in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()


@pytest.mark.fast
def test_closed_form_resultant_of_the_rim_tension(verified):
    """F_z = -pi t (Y_O^2 - 1) sin^2 Theta_op for the rim tension; the self-equilibrated rim balances the pressure.

    The self-equilibrated value comes from integrating the 1D nominal hoop
    stress over the cut, so a wrong P_t (e.g. the Cauchy stress instead of the
    nominal one) leaves a resultant of order p y(1)^2 - p, here 12 % of the load.
    """
    scene = load_scene(TRACTION)
    resultant = checks.axial_resultant(scene)
    assert resultant["rim"] == pytest.approx(-math.pi * 0.01 * (1.02 ** 2 - 1) * 0.75, rel=1e-12)
    verified("open-angle", "rim tension 0.01 mu at Theta_op = 2 pi/3", "axial resultant F_z of the rim tension",
             resultant["rim"], -math.pi * 0.01 * (1.02 ** 2 - 1) * 0.75, "closed form -pi t (Y_O^2 - 1) sin^2 Theta_op",
             1e-12)
    assert checks.needs_support(resultant)
    equilibrated = checks.axial_resultant(load_scene(EQUILIBRATED))
    assert abs(equilibrated["total"]) < 1e-6 * equilibrated["inner_pressure"]
    assert not checks.needs_support(equilibrated)


@pytest.mark.parametrize("rim_angle", [pytest.param(2 * math.pi / 3, marks=pytest.mark.fast), math.pi / 3])
def test_self_equilibrated_open_shell_is_the_inflated_full_shell(tmp_path, rim_angle, verified):
    """Acceptance: the open shell with the removed cap's traction reproduces the full-shell inflation (< 0.5 %).

    The reference is the nonlinear spherically symmetric full-shell solution
    (2.98)-(2.100) at p/mu = 0.01 (which the 3D octant matches to 7e-6).
    Measured at this coarse mesh: 6.4e-4 (2 pi/3) and 7.1e-4 (pi/3). The gauge
    at the north pole must carry no load, and the rim must stay at Theta_op.
    """
    summary = run_in_process(tmp_path, COARSE + [f"geometry.rim_angle={rim_angle!r}"], EQUILIBRATED)
    assert summary["converged"] is True
    assert summary["error"]["full_shell"]["max_radial_displacement"] < 2e-3
    results = summary["results"]
    load = summary["reference"]["axial_resultant"]["inner_pressure"]
    # measured at 2 pi/3 and pi/3: support 5.6e-6 and 5.7e-6 of the load, axial translation 6.4e-4 and 7.1e-4 of the
    # inner displacement (the mesh's error, as the displacement's), rim angle change 3.0e-5 and 3.2e-5, inner
    # displacement 1.8e-4 and 5.5e-4 from the full shell's
    assert abs(results["support_reaction"]) < 1e-4 * load
    assert abs(results["axial_translation"]) < 1e-3 * results["inner_radial_displacement"]
    assert abs(results["rim_angle_change"]) < 1e-4
    full_shell = summary["reference"]["full_shell"]
    assert results["inner_radial_displacement"] == pytest.approx(full_shell["inner_radial_displacement"], rel=1e-3)
    verified("open-angle", f"self-equilibrated rim at Theta_op = {rim_angle:.4f}, p/mu = 0.01, h = 0.1 R_I",
             "inner radial displacement", results["inner_radial_displacement"], full_shell["inner_radial_displacement"],
             "the full shell's 1D nonlinear inflation (2.98)-(2.100)", 1e-3)


def test_meridian_in_thesis_variables(tmp_path):
    """meridian.csv of the self-equilibrated shell: theta = Theta, tau_rth = 0, tau_thth = tau_phph = the 1D hoop stress.

    This checks the spherical basis and the stress components written for the
    thesis's variables (a swapped e_theta / e_phi or a reference instead of
    current basis would break the equalities at p/mu = 0.01, a 6 % strain).
    """
    run_in_process(tmp_path, COARSE + ["output.fields=true", "output.plots=true"], EQUILIBRATED)
    out = tmp_path / "out"
    table = np.genfromtxt(out / "meridian.csv", delimiter=",", names=True)
    assert (out / "fields.xdmf").exists() and (out / "open_angle_meridian.png").exists()
    assert table.size > 50 and table["Theta"].max() == pytest.approx(2 * math.pi / 3, abs=1e-9)
    scene = load_scene(EQUILIBRATED)
    state = radial.nonlinear_inflation(scene.pressure_ratio, scene.outer_ratio, scene.material.poisson_ratio)
    hoop = np.interp(table["R"], state.Y, state.tau_tt)
    # measured: theta 3.8e-5 and r 5.9e-5 from the 1D state, tau_rth 0.55 % and the hoop stresses 1.3 % (median) of
    # the hoop stress, the mesh's error in a stress; a swapped basis gives errors of order 100 %
    assert np.max(np.abs(table["theta"] - table["Theta"])) < 2e-4
    assert np.max(np.abs(table["r"] - np.interp(table["R"], state.Y, state.y))) < 1e-4
    assert np.max(np.abs(table["tau_rth"])) < 0.05 * hoop.max()
    assert np.median(np.abs(table["tau_thth"] - hoop)) < 0.02 * hoop.max()
    assert np.median(np.abs(table["tau_phph"] - hoop)) < 0.02 * hoop.max()


def test_support_reaction_balances_the_rim_tension(tmp_path):
    """The support patch's reaction equals minus the rim tension's resultant; at a small load the closed form holds.

    At tau_thth = 1e-4 mu the deformed rim differs from the reference one by
    O(1e-4), so the reaction must match -pi t (Y_O^2 - 1) sin^2 Theta_op to O(1e-4): measured 5.2e-5,
    asserted 5e-4.
    """
    summary = run_in_process(tmp_path, COARSE + ["load.rim_traction=2000.0"], TRACTION)
    assert summary["converged"] is True
    assert summary["error"]["support_reaction"] < 5e-4, summary["error"]
    assert summary["results"]["support_reaction"] > 0  # the support pushes the shell up against the rim's pull
    assert summary["results"]["rim_angle_change"] > 0  # the pulled rim opens toward the south pole



def test_linearised_equations_on_the_small_load_solution(tmp_path):
    """At tau_thth = 1e-4 mu the 3D solution satisfies linear elasticity's equilibrium, not the thesis's constrained (3.89).

    f and g sampled from the 3D field: the equations with the g_Y terms
    (linear elasticity, validated on exact solutions in test_open_linear.py)
    hold to about 1 % of their terms, so the sampling is sound; (3.89), which
    assumes theta = theta(Theta), misses the g_Y terms of weight (2 beta + 1) Y^2
    and is off by most of its scale (measured 0.86 at h = 0.08 R_I). Measured here: 4.6e-3 (radial) and
    6.4e-4 (angular), asserted 2 % and 5e-3; (3.105) 9.5e-3, asserted 5 %.
    """
    summary = run_in_process(tmp_path, COARSE + ["load.rim_traction=2000.0"], TRACTION)
    check = summary["results"]["linearised"]
    assert check["radial_equation_unconstrained"] < 0.02
    assert check["angular_equation_unconstrained"] < 5e-3, check
    assert check["radial_equation_3_89"] > 0.3
    assert check["angular_equation_3_105"] < 0.05
    # Regression value, measured on this mesh (h = 0.1 R_I, 3 steps): g varies through the thickness, which (3.89)
    # drops; the independent check is that the unconstrained equations hold and (3.89) does not (above).
    assert check["g_through_thickness"] == pytest.approx(0.0625, rel=2e-2)


@pytest.mark.mpi
@pytest.mark.parametrize("scene_file", [EQUILIBRATED, TRACTION, REPO / "runs" / "open_angle_displacement.toml"])
def test_open_angle_same_summary_under_mpi(tmp_path, scene_file):
    """Serial and mpirun -n 2 give the same answer in every rim mode (allreduced measures, reactions and point samples).

    Results to 1e-6. The linearised-equation diagnostics are medians of second
    differences of sampled fields, which amplify the solver's round-off (seen: 0.5 %
    between runs), so they are compared to 2 %: enough to catch a point sampled on
    the wrong rank or summed twice.
    """
    sets = ["geometry.mesh_size=1e-7", "study.load_steps=2", "output.fields=false"]
    summaries = summaries_serial_and_two_ranks(tmp_path, scene_file, sets)
    serial, parallel = summaries[1]["results"], summaries[2]["results"]
    for key, value in serial.items():
        if isinstance(value, float):
            assert parallel[key] == pytest.approx(value, rel=1e-6, abs=1e-12), key
    for key, value in serial.get("linearised", {}).items():
        assert parallel["linearised"][key] == pytest.approx(value, rel=2e-2), key
    for key, value in summaries[1]["error"].items():
        expected = value if isinstance(value, dict) else {key: value}
        got = summaries[2]["error"][key] if isinstance(value, dict) else {key: summaries[2]["error"][key]}
        assert got == pytest.approx(expected, rel=1e-4, abs=1e-12), key
    assert summaries[2]["ranks"] == 2
    assert json.dumps(summaries[1]["mesh"]) == json.dumps(summaries[2]["mesh"])


def test_rim_displacement_control_reaction_does_the_strain_work(tmp_path):
    """Turning the rim by 0.05 rad: the reaction hoop stress is tensile and its work equals the strain energy.

    With traction-free faces the only work done on the shell is the held rim's
    reaction, sum over rim nodes of r_i . dx_i/d(angle), integrated along the
    load path (trapezoid over 8 steps, error O(1/steps^2)): a wrong sign or
    component of the reaction, or a rim moved by a different angle than
    reported, breaks the balance. Measured 9.4e-4 (3.8e-3 with 4 steps): the trapezoid's O(1/steps^2), so
    2e-3 is asserted, below the 4-step value.
    """
    displacement = REPO / "runs" / "open_angle_displacement.toml"
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1e-7", "study.load_steps=8"], displacement)
    assert summary["converged"] is True
    results = summary["results"]
    assert results["rim_angle_change"] == pytest.approx(0.05, rel=1e-6)
    assert results["rim_hoop_reaction"] > 0  # tension holds the closed rim
    # Regression value, measured on this mesh (h = 0.1 R_I, 8 steps); the independent check is the energy balance.
    assert results["rim_hoop_reaction"] == pytest.approx(0.006348, rel=1e-3)
    assert summary["error"]["energy_balance"] < 2e-3
