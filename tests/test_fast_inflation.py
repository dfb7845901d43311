"""Fast tier: the inflation study on a coarse mesh against the independent 1D solution, serial and on 2 ranks."""

from __future__ import annotations

import json

import pytest

from conftest import HEADLINE, command

#: In-plane 0.15 R_I: 3813 DOFs, against 12330 at the headline's automatic 0.08 R_I.
COARSE = ["geometry.mesh_size=1.5e-7", "output.plots=false", "output.fields=false"]


def _run(out, ranks: int) -> dict:
    args = ["run", str(HEADLINE), "--out", str(out), "--quiet"]
    for item in COARSE:
        args += ["--set", item]
    result = command(args, ranks=ranks)
    assert result.returncode == 0, result.stderr
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> dict:
    return _run(tmp_path_factory.mktemp("inflation") / "n1", ranks=1)


@pytest.mark.fast
def test_coarse_inflation_matches_nonlinear_1d(serial, verified):
    """p/mu = 0.01 on the thesis shell: the 3D displacements are the 1D nonlinear solution's (2.98)-(2.100).

    Measured at h = 0.15 R_I: 1.06e-4 on both faces (6.6e-6 at the headline's 0.08 R_I), so 1e-3 is
    asserted. The linear theory (2.117) is 26 % off at this load (the load is not small): the 1D nonlinear
    solution's own distance from it, to within the 3D-1D error (measured 1.3e-4, asserted 1.5e-3).
    """
    assert serial["converged"] is True
    reference = serial["reference"]
    for key in ("inner_radial_displacement", "outer_radial_displacement"):
        face = key.split("_")[0]
        assert serial["error"]["radial_1d"][key] < 1e-3
        verified("inflation", "p/mu = 0.01, h = 0.15 R_I", f"{face} radial displacement", serial["results"][key],
                 reference["radial_1d"][key], "1D nonlinear solution (2.98)-(2.100)", 1e-3)
        nonlinear_excess = abs(reference["radial_1d"][key] / reference["linear"][key] - 1)
        assert nonlinear_excess > 0.2
        assert serial["error"]["linear"][key] == pytest.approx(nonlinear_excess, abs=1.5e-3), key
        verified("inflation", "p/mu = 0.01, h = 0.15 R_I", f"{face} displacement's distance from the linear (2.117)",
                 serial["error"]["linear"][key], nonlinear_excess, "the 1D nonlinear solution's distance from (2.117)",
                 1.5e-3, relative=False)


@pytest.mark.fast
@pytest.mark.mpi
def test_two_ranks_give_the_serial_coarse_inflation(tmp_path, serial, verified):
    """mpirun -n 2 gives every serial result to 1e-9 (measured: 1e-13 at most, on the spread), on the same DOFs."""
    parallel = _run(tmp_path / "n2", ranks=2)
    assert parallel["ranks"] == 2 and parallel["dofs"] == serial["dofs"]
    for key, value in serial["results"].items():
        assert parallel["results"][key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
    verified("parallel", "inflation, h = 0.15 R_I", "inner radial displacement on 2 ranks",
             parallel["results"]["inner_radial_displacement"], serial["results"]["inner_radial_displacement"],
             "the serial run", 1e-9)
