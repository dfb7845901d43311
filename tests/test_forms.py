"""The UFL energy (2.54) and its stresses, evaluated pointwise at constant F."""

import dolfinx.fem
import dolfinx.mesh
import numpy as np
import pytest
from mpi4py import MPI

from forms.material import NeoHookean
from forms.parameters import beta_from_poisson

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)


def evaluate(expr) -> np.ndarray:
    """Value of a constant UFL expression (evaluated at one point of a one-cell mesh)."""
    compiled = dolfinx.fem.Expression(expr, np.array([[0.25, 0.25, 0.25]]))
    return compiled.eval(np.array([0], dtype=np.int32)).reshape(expr.ufl_shape)


def constant_tensor(values: np.ndarray):
    mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_SELF, 1, 1, 1)
    return dolfinx.fem.Constant(mesh, np.asarray(values, dtype=float))


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.48, 0.499])
def test_stress_free_reference(nu):
    """At F = I the energy and every stress vanish: the reference state is stress free."""
    material = NeoHookean(beta_from_poisson(nu))
    F = constant_tensor(np.eye(3))
    assert abs(float(evaluate(material.strain_energy(F)))) < 1e-14
    assert np.abs(evaluate(material.first_piola(F))).max() < 1e-13
    assert np.abs(evaluate(material.cauchy(F))).max() < 1e-13


@pytest.mark.parametrize("nu", [0.25, 0.48])
def test_small_strain_limit_is_linear_elasticity(nu):
    """P(I + eps H) = eps (mu (H + H^T) + lambda tr(H) I) + O(eps^2) with lambda = 2 beta mu.

    Catches a wrong volumetric term or a wrong beta(nu): the thesis's small-load
    analysis (2.117) rests on this limit.
    """
    beta = beta_from_poisson(nu)
    material = NeoHookean(beta)
    rng = np.random.default_rng(7)
    H = rng.standard_normal((3, 3))
    linear = (H + H.T) + 2 * beta * np.trace(H) * np.eye(3)
    errors = []
    for eps in (1e-3, 5e-4):
        P = evaluate(material.first_piola(constant_tensor(np.eye(3) + eps * H)))
        errors.append(np.abs(P / eps - linear).max())
    assert errors[0] < 1e-3 * beta * 50  # O(eps) remainder, scale set by lambda
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.05)  # the remainder is first order in eps


def test_cauchy_is_symmetric_and_matches_principal_form():
    """tau = J^-1 P F^T for a diagonal stretch equals the principal formula used by the 1D reference."""
    beta = 12.0
    material = NeoHookean(beta)
    stretches = np.array([0.92, 1.05, 1.05])
    J = stretches.prod()
    tau = evaluate(material.cauchy(constant_tensor(np.diag(stretches))))
    expected = (stretches ** 2 - J ** (-2 * beta)) / J
    assert np.allclose(np.diag(tau), expected, rtol=1e-12, atol=1e-14)
    assert np.abs(tau - tau.T).max() < 1e-14


def test_beta_rejects_incompressible_limit():
    """nu = 0.5 has no finite beta: the error must say so rather than divide by zero."""
    with pytest.raises(ValueError, match="Poisson"):
        beta_from_poisson(0.5)
