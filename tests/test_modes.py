"""The modes study (SLEPc) against the exact frequency equations of a hollow elastic sphere."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import REPO, run_in_process, summaries_serial_and_two_ranks
from workbench.post.modeshapes import HarmonicBasis, mirror_octant, real_harmonic

MODES = REPO / "runs" / "modes.toml"


def exact_symmetric_modes_below_breathing(outer_ratio: float, nu: float) -> int:
    """The modes of the hollow sphere below its breathing root that the octant holds (symmetric about x, y, z = 0).

    Roots of the exact frequency equations (references/sphere_modes.py), each counted with the number of real
    harmonics of its degree n the three mirror planes keep: spheroidal u = U Y e_r + V grad Y needs Y even in x,
    y and z (n even, cos(m phi) with m even: n/2 + 1 of them); torsional u = W grad Y x e_r, a pseudo-vector,
    needs Y odd in each (n odd, sin(m phi) with m even, 2 <= m < n: (n - 1)/2). Rigid modes are odd: none."""
    from workbench.references.sphere_modes import spheroidal_frequencies, torsional_frequencies

    breathing = spheroidal_frequencies(0, outer_ratio, nu)[0]
    count, n = 0, 2
    while True:  # the lower spheroidal branch rises with n (bending) past the breathing root, and so does torsion
        spheroidal = sum(w < breathing for w in spheroidal_frequencies(n, outer_ratio, nu, 2))
        torsional = sum(w < breathing for w in torsional_frequencies(n + 1, outer_ratio, nu, 1))
        if not spheroidal and not torsional and n > 4:
            return count
        count += spheroidal * (n // 2 + 1) + torsional * (n // 2)
        n += 2


@pytest.mark.parametrize("nu, outer_ratio, bound", [(0.48, 1.02, 2e-5), (0.3, 1.02, 4e-6), (0.45, 1.1, 2e-4)])
def test_breathing_frequency_is_the_exact_root(tmp_path, nu, outer_ratio, bound):
    """The breathing mode of the octant is the root of det M: measured 1.9e-6, 3.7e-7 and 1.75e-5 (the thick shell),
    each asserted at about ten times that (the acceptance is 0.1 %).

    It is found by its shape (n = 0, radial participation ~1), not its index:
    for the thin shells dozens of bending modes lie below it, as many as the
    exact frequency equations put there (36, 35 and 10 in the octant's subspace).
    """
    summary = run_in_process(tmp_path, [f"material.poisson_ratio={nu}", f"geometry.outer_radius={outer_ratio * 1e-6}"], MODES)
    results = summary["results"]
    assert summary["error"]["linear"]["breathing_frequency"] < bound, summary["error"]
    breathing = results["modes"][results["breathing_mode_index"]]
    assert breathing["kind"] == "spheroidal" and breathing["degree"] == 0
    assert breathing["radial_participation"] > 0.99
    assert results["modes_below_breathing"] == exact_symmetric_modes_below_breathing(outer_ratio, nu)


def test_thesis_shell_has_many_modes_below_breathing(tmp_path):
    """For R_O/R_I = 1.02 the breathing mode is not the lowest: matrix inertia counts the symmetric modes below it,
    as many as the exact frequency equations give in the octant's symmetric subspace (36: n = 2 to 14 spheroidal,
    n = 3 torsional)."""
    summary = run_in_process(tmp_path, [], MODES)
    results = summary["results"]
    assert results["breathing_mode_index"] > 0
    assert results["modes_below_breathing"] == exact_symmetric_modes_below_breathing(1.02, 0.48)


@pytest.mark.fast
def test_harmonic_fit_recognises_degree_and_family():
    """A pure radial Y_3^1 field and a pure toroidal n = 2 field are classified as such."""
    rng = np.random.default_rng(3)
    points = rng.standard_normal((600, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    basis = HarmonicBasis(points, max_degree=6)
    radial = real_harmonic(3, 1, points)[:, None] * points
    shares = basis.shares(radial)
    assert shares[("spheroidal", 3)] > 0.999
    rotation_like = np.cross(points, np.array([0.0, 0.0, 1.0])) * points[:, 2:3]  # e_r x grad(z^2): toroidal n = 2
    assert basis.shares(rotation_like)[("torsional", 2)] > 0.999


@pytest.mark.fast
def test_mirroring_keeps_symmetric_fields_symmetric():
    """The octant's mirror images of a symmetric field are the field itself on the other octants."""
    points = np.abs(np.random.default_rng(1).standard_normal((50, 3)))
    field = points * np.array([2.0, 3.0, 5.0])  # u_i proportional to x_i: odd in x_i, symmetric about every plane
    all_points, all_values = mirror_octant(points, field)
    assert np.allclose(all_values, all_points * np.array([2.0, 3.0, 5.0]))


@pytest.mark.mpi
def test_two_ranks_give_the_serial_breathing_frequency(tmp_path):
    """mpirun -n 2 finds the same breathing frequency as serial: round-off (measured 8e-15), asserted 1e-11."""
    summaries = summaries_serial_and_two_ranks(tmp_path, MODES, ["output.fields=false"])
    frequency = {ranks: summary["results"]["breathing_frequency"] for ranks, summary in summaries.items()}
    assert frequency[2] == pytest.approx(frequency[1], rel=1e-11)


@pytest.mark.slow
def test_full_shell_n2_families_match_the_exact_frequencies(tmp_path):
    """The free full shell: six rigid modes labelled rigid; n = 2 spheroidal and torsional families, five-fold.

    Both n = 2 frequencies are the exact hollow-sphere roots (Lamb's problem,
    workbench.references.sphere_modes): measured 2.2e-5 (spheroidal) and 1.6e-6
    (torsional), asserted 2.5e-4 and 2e-5 (the acceptance is 0.5 %). The rigid
    modes' |omega| is round-off: measured 9.4e-7 at most, asserted 1e-5.
    """
    summary = run_in_process(tmp_path, [], REPO / "runs" / "modes_full.toml")
    groups = summary["results"]["mode_groups"]
    rigid = [g for g in groups if g["kind"] == "rigid"]
    assert len(rigid) == 1 and rigid[0]["multiplicity"] == 6
    assert all(abs(m["omega"]) < 1e-5 for m in summary["results"]["modes"] if m["kind"] == "rigid")
    for kind, bound in (("spheroidal", 2.5e-4), ("torsional", 2e-5)):
        (group,) = [g for g in groups if g["kind"] == kind and g["degree"] == 2]
        assert group["multiplicity"] == 5
        assert group["error"] < bound, (kind, group["error"])
    assert summary["results"]["breathing_frequency"] is None  # not among the lowest modes, and not invented


@pytest.mark.slow
def test_buckling_pressure_is_zoellys_within_thin_shell_accuracy(tmp_path):
    """Under external pressure the lowest eigenvalue crosses zero near Zoelly's p_cr = 2E(H/R)^2/sqrt(3(1-nu^2)).

    Measured on this shell (H/R = 0.02): 1.126, 1.041 and 1.035 times Zoelly at
    h = 0.08, 0.05 and 0.035 R_I, extrapolated 1.031: thin-shell theory
    neglects O(H/R) effects (through-thickness strain, prebuckling rotation),
    so a few percent above it is right and 10 % means an under-resolved mode.

    The shape-stability model (exact in angle, converged in the radius; workbench/reduced/shape_stability.py)
    gives 1.0271 times Zoelly at n = 12: 1.35 % below the 3D study at this mesh size, 0.4 % below the 3D
    Richardson limit; asserted within 1.5 % of the 3D result and at the same degree.
    """
    from workbench.reduced import shape_stability

    summary = run_in_process(tmp_path, [], REPO / "runs" / "buckling.toml")
    zoelly = summary["reference"]["zoelly"]["buckling_pressure_ratio"]
    ratio = summary["results"]["buckling_pressure_ratio"] / zoelly
    assert 1.0 < ratio < 1.06
    assert 9 <= summary["results"]["buckling_mode_degree"] <= 15  # thin-shell theory: n ~ 12.4 for H/R = 0.02
    shapes, degree = shape_stability.buckling_pressure(1.02, 0.48, range(2, 20), 1.5 * zoelly)
    assert shapes == pytest.approx(summary["results"]["buckling_pressure_ratio"], rel=0.015)
    assert degree == summary["results"]["buckling_mode_degree"]


def quasi_static_breathing_shift(pressure_ratio: float, outer_ratio: float, nu: float) -> float:
    """omega(p)/omega(0) - 1 of a one-degree-of-freedom breathing model from the 1D nonlinear inflation curve.

    With the follower pressure acting on the inner face of area ~ y(1)^2, the tangent stiffness of the radial
    mode is y(1)^2 dp/dy(1) along the equilibrium path, and the (Lagrangian) mass does not change: so
    omega^2(p)/omega^2(0) = y(1)^2 (dp/dy(1))(p) / (dp/dy(1))(0), by central differences of the 1D reference.
    It neglects the change of the mode's shape with the prestress."""
    from workbench.references.radial import nonlinear_inflation

    def inner(p):
        return nonlinear_inflation(p, outer_ratio, nu).y[0]

    h = 1e-5
    slope = 2 * h / (inner(pressure_ratio + h) - inner(pressure_ratio - h))
    slope0 = 2 * h / (inner(h) - inner(-h))
    return float(np.sqrt(inner(pressure_ratio) ** 2 * slope / slope0) - 1)


def test_loaded_states_are_labelled_stable_or_unstable(tmp_path):
    """Inflated: stable; externally pressed past the buckling load: unstable (negative eigenvalues by inertia).

    The inflated shell's breathing mode softens toward the limit point by the one-degree-of-freedom estimate
    from the 1D inflation curve: measured -17.13 % against the estimate's -16.91 % (a difference of 2.2e-3,
    the mode's change of shape the estimate neglects), asserted 5e-3."""
    inflated = run_in_process(tmp_path / "in", ["load.inner_pressure=2e5"], MODES)["results"]
    assert inflated["stable"] is True
    estimate = quasi_static_breathing_shift(0.01, 1.02, 0.48)
    assert inflated["shift_from_stress_free"] == pytest.approx(estimate, abs=5e-3), estimate
    pressed = run_in_process(tmp_path / "out", ["load.outer_pressure=4e4", "study.target_frequency=1e6"], MODES)["results"]
    assert pressed["stable"] is False and pressed["unstable_modes"] > 0
