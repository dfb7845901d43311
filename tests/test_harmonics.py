"""The polynomial real spherical harmonics and the vector-harmonic fit of workbench.post.modeshapes against
independent ones: scipy's sph_harm (real_harmonic), finite differences and a dense least-squares fit on the whole
sphere."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.post.modeshapes import HarmonicBasis, _symmetric, mirror_octant, real_harmonic, real_harmonics

pytestmark = pytest.mark.fast

DEGREE = 16
POLES = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])


def sphere_points(count: int, seed: int) -> np.ndarray:
    """Random unit vectors and the two poles."""
    points = np.random.default_rng(seed).standard_normal((count, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    return np.vstack([points, POLES])


def dense_shares(points: np.ndarray, field: np.ndarray, max_degree: int) -> dict:
    """The whole fit's shares by a dense least-squares solve (numpy lstsq) with every vector harmonic column."""
    unit = points / np.linalg.norm(points, axis=1)[:, None]
    values, gradients = real_harmonics(unit, max_degree)
    gradients = np.moveaxis(gradients, 0, 1)  # N x 3 x K
    columns, labels = [], []
    for n in range(max_degree + 1):
        for m in range(-n, n + 1):
            j = n * n + n + m
            columns.append((values[:, j, None] * unit).ravel())
            labels.append(("spheroidal", n))
            if n:
                columns += [gradients[:, :, j].ravel(), np.cross(unit, gradients[:, :, j]).ravel()]
                labels += [("spheroidal", n), ("torsional", n)]
    basis = np.column_stack(columns)
    coefficients = np.linalg.lstsq(basis, field.ravel(), rcond=None)[0]
    total = float(np.sum(field * field))
    shares = {}
    for label in set(labels):
        idx = [i for i, lab in enumerate(labels) if lab == label]
        part = basis[:, idx] @ coefficients[idx]
        shares[label] = float(part @ part) / total
    return shares


def polynomial_harmonic(n: int, m: int, points: np.ndarray) -> np.ndarray:
    return real_harmonics(points, n)[0][:, n * n + n + m]


def test_harmonics_are_scipys():
    """Y_nm, n <= 16, equal scipy's (real_harmonic) to 1e-12 at random directions and the poles (any radius).

    Within ~1e-4 of a pole scipy's sin(polar), from cos(polar), loses digits (no point there is compared); at the
    poles it is exact."""
    points = 2.5 * sphere_points(400, 0)
    values, _ = real_harmonics(points, DEGREE)
    for n in range(DEGREE + 1):
        for m in range(-n, n + 1):
            assert np.abs(values[:, n * n + n + m] - real_harmonic(n, m, points)).max() < 1e-12, (n, m)


def central_difference(harmonic, n: int, m: int, points: np.ndarray, step: float = 3e-4) -> np.ndarray:
    """The fourth-order central difference (3 x N) of harmonic(n, m, x), a function of x/|x|: its tangential gradient."""
    difference = np.empty((3, len(points)))
    for axis in range(3):
        shift = np.zeros(3)
        shift[axis] = step
        y = {k: harmonic(n, m, points + k * shift) for k in (-2, -1, 1, 2)}
        difference[axis] = (y[-2] - 8 * y[-1] + 8 * y[1] - y[2]) / (12 * step)
    return difference


def test_surface_gradients_are_finite_differences():
    """grad_s Y_nm, n <= 16, equals the central difference of scipy's Y_nm(x/|x|) at random directions, and of the
    polynomial Y_nm (checked against scipy above; exact near the poles) at the poles, to 1e-10 of its largest
    component."""
    points = sphere_points(300, 1)[:-len(POLES)]
    _, gradients = real_harmonics(points, DEGREE)
    _, at_poles = real_harmonics(POLES, DEGREE)
    for n in range(DEGREE + 1):
        for m in range(-n, n + 1):
            j = n * n + n + m
            difference = central_difference(real_harmonic, n, m, points)
            scale = max(1.0, np.abs(difference).max())
            assert np.abs(gradients[:, :, j] - difference).max() < 1e-10 * scale, (n, m)
            difference = central_difference(polynomial_harmonic, n, m, POLES)
            assert np.abs(at_poles[:, :, j] - difference).max() < 1e-10 * scale, (n, m, "poles")


def test_symmetric_harmonics_are_the_mirror_symmetric_fields():
    """_symmetric keeps, for n <= 16, exactly the spheroidal and toroidal fields that mirror_octant reproduces."""
    octant = np.abs(sphere_points(60, 2))
    points = mirror_octant(octant, octant)[0]
    unit = points / np.linalg.norm(points, axis=1)[:, None]
    values, gradients = real_harmonics(points, DEGREE)
    gradients = np.moveaxis(gradients, 0, 1)
    for n in range(1, DEGREE + 1):
        for m in range(-n, n + 1):
            j = n * n + n + m
            spheroidal = values[:, j, None] * unit + gradients[:, :, j]
            toroidal = np.cross(unit, gradients[:, :, j])
            expected = _symmetric(n, m)
            for field, keep in zip((spheroidal, toroidal), expected):
                mirrored = mirror_octant(octant, field[:len(octant)])[1]
                assert np.allclose(mirrored, field, atol=1e-12) == keep, (n, m, expected)


def test_two_known_harmonics_give_their_exact_shares():
    """u = 0.3 Y_3^1 e_r + 1.7 grad_s Y_3^1 - 0.8 e_r x grad_s Y_5^-2 at random points: each part's share of |u|^2
    over the points, to 1e-12, and none elsewhere."""
    points = sphere_points(900, 3)
    basis = HarmonicBasis(points)
    values, gradients = real_harmonics(points, DEGREE)
    gradients = np.moveaxis(gradients, 0, 1)
    j, k = 3 * 3 + 3 + 1, 5 * 5 + 5 - 2
    spheroidal = 0.3 * values[:, j, None] * points + 1.7 * gradients[:, :, j]
    torsional = -0.8 * np.cross(points, gradients[:, :, k])
    field = spheroidal + torsional
    total = np.sum(field ** 2)
    shares = basis.shares(field)
    assert shares[("spheroidal", 3)] == pytest.approx(np.sum(spheroidal ** 2) / total, abs=1e-12)
    assert shares[("torsional", 5)] == pytest.approx(np.sum(torsional ** 2) / total, abs=1e-12)
    others = {label: share for label, share in shares.items() if label not in (("spheroidal", 3), ("torsional", 5))}
    assert max(others.values()) < 1e-12


@pytest.mark.parametrize("octant", [False, True])
def test_fit_is_the_dense_least_squares_on_the_whole_sphere(octant):
    """A field outside the span (random, mirror-symmetric) has the dense whole-sphere fit's shares to 1e-10: from
    the mirrored points, or (``octant``) from the octant's points and the symmetric harmonics alone."""
    rng = np.random.default_rng(4)
    points = np.abs(sphere_points(250, 5))
    field = rng.standard_normal(points.shape)
    sphere, sphere_field = mirror_octant(points, field)
    expected = dense_shares(sphere, sphere_field, 8)
    shares = (HarmonicBasis(points, 8, octant=True).shares(field) if octant
              else HarmonicBasis(sphere, 8).shares(sphere_field))
    assert set(shares) == set(expected)
    for label, share in expected.items():
        assert shares[label] == pytest.approx(share, abs=1e-10), label
