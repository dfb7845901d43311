"""Fast tier: the time steps' Newton tolerance, the residual without its vanishing lifting, and ``timing``.

Each step's Newton solve stops at an estimated error of study.newton_step_tolerance |u| (default 1e-10,
1e-8 in the headline scene) instead of at round-off; these tests hold the answer to the round-off solve's
and show the iterations it saves. The residual skips the Dirichlet lifting where the iterate already holds the prescribed
values (there it adds exactly zero), and must still apply it where it does not.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from conftest import REPO, run_in_process

COLLAPSE = REPO / "runs" / "collapse.toml"
COARSE = ["geometry.mesh_size=1.5e-7", "study.end_periods=0.3"]


def _newton_iterations(directory) -> list[int]:
    with open(directory / "out" / "history.csv") as handle:
        return [int(row["newton_iterations"]) for row in csv.DictReader(handle)][1:]


#: (study.newton_step_tolerance, bounds on the relative changes of collapse time, outer collapse time, most compressed
#: inner displacement and energy drift, the fraction of the round-off solve's Newton iterations allowed). Measured on
#: the coarse collapse: at 1e-10 (the schema's default) 4e-10, 4e-10, 3.2e-9, 1.1e-6 and 4.2 against 4.6 iterations a
#: step; at 1e-8 (the headline scene's) 6.6e-7, 6.6e-7, 5.6e-6, 1.2e-4 and 3.2 against 4.6. Bounds about ten times
#: those, all far below the time step's own error against the 1D reference (7e-4).
TOLERANCES = {1e-10: ((5e-9, 5e-9, 5e-8, 1.5e-5), 1.0), 1e-8: ((7e-6, 7e-6, 6e-5, 1.5e-3), 0.8)}


@pytest.mark.fast
@pytest.mark.parametrize("tolerance", sorted(TOLERANCES))
def test_step_tolerance_keeps_the_round_off_answer_in_fewer_iterations(tmp_path, tolerance):
    """The coarse collapse at a step tolerance against the same run solved to round-off (tolerance 0): the answer
    moves by far less than the integrator's error, and the tolerance saves Newton iterations (at 1e-8 more than a
    fifth of them)."""
    loose, exact = tmp_path / "loose", tmp_path / "exact"
    loose.mkdir(), exact.mkdir()
    default = run_in_process(loose, [*COARSE, f"study.newton_step_tolerance={tolerance}"], COLLAPSE)
    round_off = run_in_process(exact, [*COARSE, "study.newton_step_tolerance=0"], COLLAPSE)
    bounds, fraction = TOLERANCES[tolerance]
    for key, rel in zip(("collapse_time", "outer_collapse_time", "min_inner_displacement", "energy_drift"), bounds):
        assert default["results"][key] == pytest.approx(round_off["results"][key], rel=rel), key
    saved, full = _newton_iterations(loose), _newton_iterations(exact)
    assert len(saved) == len(full) == 30
    assert sum(saved) < fraction * sum(full), (np.mean(saved), np.mean(full))


@pytest.mark.fast
def test_timing_accounts_for_the_run(tmp_path):
    """summary.json's ``timing``: mesh, forms, the load ramp and the time steps split into assembly, solver and
    the rest, post-processing, outputs, and a total whose parts add up to it (they are timed separately; the
    runner's own bookkeeping between them is all that is left out: asserted within 2 % or 0.2 s)."""
    summary = run_in_process(tmp_path, COARSE, COLLAPSE)
    timing = summary["timing"]
    for phase in ("load", "steps"):
        part = timing[phase]
        assert set(part) == {"wall", "assembly", "solve", "other"}
        assert part["assembly"] > 0 and part["solve"] > 0 and part["other"] >= 0
        assert part["assembly"] + part["solve"] + part["other"] == pytest.approx(part["wall"], rel=1e-9)
    assert timing["mesh"] > 0 and timing["total"] > timing["steps"]["wall"] > 0
    parts = sum(part["wall"] if isinstance(part, dict) else part for name, part in timing.items() if name != "total")
    assert parts == pytest.approx(timing["total"], rel=0.02, abs=0.2)
    assert timing["total"] <= summary["wall_time_s"] + 1e-6


def _poisson_residual(value: float):
    """A vector Poisson residual on a unit cube with u_x = ``value`` on x = 0 (a Constant), from the workbench's
    compat layer: (compiled residual, compiled Jacobian, bcs, u)."""
    import dolfinx

    from workbench.fem import compat

    mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, 3, 3, 3)
    V = compat.vector_space(mesh, 2)
    u, v = compat.function(V, "u"), ufl.TestFunction(V)
    form = ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx + ufl.inner(u, u) * ufl.inner(u, v) * ufl.dx \
        - ufl.inner(ufl.as_vector((1.0, 2.0, 3.0)), v) * ufl.dx
    facets = dolfinx.mesh.locate_entities_boundary(mesh, 2, lambda x: np.isclose(x[0], 0.0))
    dofs = compat.locate_facet_dofs(V.sub(0), facets)
    constant = compat.constant(mesh, value)
    bc = compat.dirichlet_constant(V.sub(0), dofs, constant)
    residual = compat.compile_form(form)
    jacobian = compat.compile_form(ufl.derivative(form, u, ufl.TrialFunction(V)))
    return residual, jacobian, [bc], u, constant


def _with_lifting(residual, jacobian, bcs, x) -> PETSc.Vec:
    import dolfinx.fem.petsc

    b = dolfinx.fem.petsc.create_vector(residual)
    dolfinx.fem.petsc.assemble_vector(b, residual)
    dolfinx.fem.petsc.apply_lifting(b, [jacobian], bcs=[bcs], x0=[x], scale=-1.0)
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    dolfinx.fem.petsc.set_bc(b, bcs, x, -1.0)
    return b


@pytest.mark.fast
def test_residual_skips_only_a_lifting_that_vanishes():
    """compat.assemble_residual equals DOLFINx's residual with lifting (to 1e-14 of its norm) both when the
    iterate holds the prescribed value (the lifting is zero and skipped) and when the value changed since
    (the lifting is applied: the residual then differs from the plain assembly by more than 1e-3)."""
    from workbench.fem import compat

    residual, jacobian, bcs, u, constant = _poisson_residual(0.0)
    rng = np.random.default_rng(1)
    u.x.array[:] = rng.uniform(-0.1, 0.1, u.x.array.size)
    dofs = bcs[0].dof_indices()[0]
    u.x.array[dofs] = 0.0
    b = compat.create_vector(residual)
    for held in (True, False):
        if not held:
            constant.value = 0.05  # the iterate still holds 0: the lifting is needed
        compat.assemble_residual(b, residual, jacobian, bcs, u.vector)
        expected = _with_lifting(residual, jacobian, bcs, u.vector)
        difference = b.copy()
        difference.axpy(-1.0, expected)
        assert difference.norm() <= 1e-14 * expected.norm(), (held, difference.norm())
    plain = compat.create_vector(residual)
    import dolfinx.fem.petsc

    dolfinx.fem.petsc.assemble_vector(plain, residual)
    plain.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    dolfinx.fem.petsc.set_bc(plain, bcs, u.vector, -1.0)
    plain.axpy(-1.0, b)
    assert plain.norm() > 1e-3 * b.norm()
