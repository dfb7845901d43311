"""The modes study in a liquid: the added mass of every shape (workbench.fem.liquid_shapes) against the exact
frequency equation of the hollow sphere loaded by the liquid (workbench.references.sphere_modes, liquid=...)."""

from __future__ import annotations

import pytest

from conftest import REPO, run_in_process, summaries_serial_and_two_ranks
from workbench.core import liquid_degrees
from workbench.references import sphere_modes

MODES = REPO / "runs" / "modes.toml"
MODES_FULL = REPO / "runs" / "modes_full.toml"
#: Water around the thesis's shell; no gas, no ambient pressure: the liquid's inertia alone.
WATER = ["liquid.density=1000", "output.fields=false", "output.plots=false"]
RATIO, NU, LIQUID = 1.02, 0.48, 1000.0 / 1100.0


def _lowest_spheroidal(summary: dict) -> dict[int, tuple[float, float]]:
    """(omega, liquid-loaded exact root) of the lowest spheroidal group of each degree."""
    found = {}
    for group in summary["results"]["mode_groups"]:
        if group["kind"] == "spheroidal" and group["degree"] not in found:
            found[group["degree"]] = group["omega"], sphere_modes.spheroidal_frequencies(group["degree"], RATIO, NU,
                                                                                           liquid=LIQUID)[0]
    return found


def _spheroidal_errors(summary: dict) -> dict[int, float]:
    """Relative error of the lowest spheroidal group of each degree against the liquid-loaded exact root."""
    return {degree: abs(omega / exact - 1.0) for degree, (omega, exact) in _lowest_spheroidal(summary).items()}


@pytest.mark.fast
def test_octant_shapes_in_water_are_the_exact_liquid_loaded_frequencies(tmp_path, verified):
    """The octant holds the even degrees: n = 0, 2, 4, 6 in water within the acceptance's 0.2 % of the exact
    liquid-loaded roots at h = 0.06 R_I (measured 7.8e-7, 3.4e-6, 7.7e-5 and 5.8e-4; each asserted at about ten
    times, n = 6 at the 0.2 %). The liquid lowers them 2.6-6.8 times, so a missing or misweighted added mass
    (a wrong 1/(n + 1), the octant's copies) is far outside these bounds. The automatic degree (47, the most
    whose terms number at most 300) is stated, and the inertia count below the breathing mode includes the added mass: the two n = 2 modes."""
    summary = run_in_process(tmp_path, [*WATER, "geometry.mesh_size=6e-8", "study.modes=20"], MODES)
    errors, lowest = _spheroidal_errors(summary), _lowest_spheroidal(summary)
    for degree, bound in ((0, 1e-5), (2, 4e-5), (4, 8e-4), (6, 2e-3)):
        assert errors[degree] < bound, (degree, errors)
        omega, exact = lowest[degree]
        verified("liquid-modes", "thesis shell in water (octant), h = 0.06 R_I", f"lowest n = {degree} omega gamma",
                 omega, exact, "exact liquid-loaded frequency equation", bound)
    results = summary["results"]
    assert results["liquid_max_degree"] == liquid_degrees.automatic_max_degree(RATIO, 0.06, "octant")
    assert results["modes_below_breathing"] == 2
    assert summary["error"]["bubble_linear"]["breathing_frequency"] < 1e-5


def test_the_shapes_converge_to_the_exact_roots_with_the_mesh(tmp_path):
    """The 3D error against the exact liquid-loaded root falls with h as the vacuum shell's does: from h = 0.1 to
    0.06 R_I, n = 4 and 6 by 8.1 and 8.4 times (measured; about h^4), asserted at least 4 times, so the shapes'
    added mass is the exact one and not a near miss that a finer mesh would expose."""
    coarse, fine = (_spheroidal_errors(run_in_process(tmp_path / name, [*WATER, f"geometry.mesh_size={h}",
                                                                        "study.modes=20"], MODES))
                    for name, h in (("coarse", "1e-7"), ("fine", "6e-8")))
    for degree in (4, 6):
        assert coarse[degree] / fine[degree] > 4.0, (degree, coarse, fine)


def test_full_shell_odd_shapes_in_water_and_torsion_untouched(tmp_path):
    """The full shell holds every degree: n = 2, 3 and 4 in water within 0.2 % of the exact liquid-loaded roots
    at h = 0.1 R_I (runs/modes_full.toml's mesh; measured 1.6e-4 for n = 3 and 6.4e-4 for n = 4), and the
    torsional n = 2 family, which moves no liquid, keeps its vacuum frequency: the exact torsional root (measured
    1.5e-6, as without the liquid). The added mass stops at degree 6 (liquid.max_degree), which the modes near
    the target need: 48 rank-one terms instead of the automatic 16's 288."""
    target_hz = 9e6  # omega = 0.42: the 22 modes nearest are n = 2 (5), 3 (7), 0 (1) and 4 (9) in water
    summary = run_in_process(tmp_path, [*WATER, "liquid.max_degree=6", "study.modes=22",
                                        f"study.target_frequency={target_hz}"], MODES_FULL)
    errors = _spheroidal_errors(summary)
    for degree in (2, 3, 4):
        assert errors[degree] < 2e-3, (degree, errors)
    torsional = [g for g in summary["results"]["mode_groups"] if g["kind"] == "torsional" and g["degree"] == 2]
    assert torsional and abs(torsional[0]["omega"] / sphere_modes.torsional_frequencies(2, RATIO, NU)[0] - 1) < 2e-5


@pytest.mark.mpi
def test_two_ranks_give_the_serial_liquid_loaded_modes(tmp_path):
    """The shapes' added mass is a sum over the ranks' parts of each harmonic's load vector and of the Woodbury
    products: mpirun -n 2 gives the serial frequencies of every mode to round-off (measured 1.5e-12, asserted 1e-10;
    the acceptance asks 1e-6)."""
    summaries = summaries_serial_and_two_ranks(tmp_path, MODES, [*WATER, "study.modes=12"])
    serial, parallel = ([mode["omega"] for mode in summaries[n]["results"]["modes"]] for n in (1, 2))
    assert parallel == pytest.approx(serial, rel=1e-10)
