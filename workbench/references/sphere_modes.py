"""Exact linear free vibration of a hollow isotropic elastic sphere, traction-free on both faces.

Classical problem (Lamb 1882; Sato & Usami 1962; Eringen & Suhubi,
Elastodynamics vol. 2, section 8.13; Achenbach, Wave propagation in elastic
solids).  Conventions as in breathing.py: lengths by the inner radius R_I (the
shell is 1 <= r <= Y_O = outer_ratio), stresses by the shear modulus mu, time
by gamma = sqrt(rho R_I^2 / mu).  So c_T = 1, c_L = sqrt(2 beta + 2) with
beta = nu/(1 - 2 nu) (Lame lambda = 2 beta mu), and omega is the
nondimensional angular frequency.

Radial functions (derived here, Y = Y_n^m any surface harmonic of degree n,
L = n(n + 1), grad_1 Y = e_theta dY/dtheta + e_phi dY/(sin theta dphi)):

* Spheroidal: u = U(r) Y e_r + V(r) grad_1 Y, built from
  - the P potential grad(z_n(h r) Y), h = omega/c_L:
        U = (n z - x z1)/r,  V = z/r                         (x = h r)
  - the poloidal S potential curl curl(r z_n(k r) Y), k = omega/c_T:
        U = L z/r,  V = ((n + 1) z - x z1)/r                  (x = k r)
  where z = z_n(x), z1 = z_{n+1}(x), z_n = j_n or y_n.  With div u =
  U' + 2U/r - L V/r, the tractions on r = const are sigma_rr = S Y and
  (sigma_r_theta, sigma_r_phi) = T grad_1 Y with S = lambda div u + 2 U',
  T = V' - V/r + U/r (units of mu):
  - P:  r^2 S = [2n(n - 1) - (k r)^2] z + 4 x z1,   r^2 T = 2[(n - 1) z - x z1]
  - S:  r^2 S = 2L[(n - 1) z - x z1],               r^2 T = [2(n^2 - 1) - x^2] z + 2 x z1
  (the classical Eringen & Suhubi / Sato & Usami entries, times 2).
  For n = 0 the S potential and T vanish identically: only (U, S) from the
  P potential remain, the radial (breathing) problem of breathing.py.
* Torsional (toroidal): u = curl(r z_n(k r) Y) = W(r) grad_1 Y x e_r with
  W = z_n(k r); the only traction is mu (W' - W/r) = mu r (W/r)', so the
  faces are free iff r d/dr(W/r) = 0, i.e. (n - 1) z - x z1 = 0, x = k r.

Frequency function.  Instead of the classical determinant of the traction
rows at r = 1 and r = Y_O (4x4, or 2x2), which for a thin shell is a
difference of nearly equal rows, this module uses the transfer matrix
P(omega) = M(Y_O) M(1)^-1 of the state vector s = (U, V, S, T) (or (W, T)):
M(r) has the basis solutions as columns (each scaled by its largest entry
at r = 1, to which P is invariant).  A mode starts traction-free at r = 1,
s(1) = (U0, V0, 0, 0), and must be traction-free at Y_O, so the frequencies
are the zeros of D(omega) = det P[traction rows, displacement columns].
P is the propagator of a linear ODE with coefficients analytic in omega^2:
it has no poles, does not depend on the Bessel basis (no spurious roots of
the basis at k = 0, no 1/k growth), and is O(Y_O - 1) close to the identity
for a thin shell, so D is computed with relative error ~ eps/(Y_O - 1)^2
at worst (1e-12 at Y_O = 1.01).  ``classical_spheroidal_determinant`` is the
textbook 4x4 determinant, kept for cross-checking the roots.

Roots: a uniform scan of D with step min(thin-shell estimate of the first
root, pi c_T/(Y_O - 1))/64 up to the membrane roots (two for n >= 2, one
for spheroidal n = 0, 1 and torsional n >= 2), then pi c_T/(Y_O - 1)/64,
starting at half a step (D vanishes at
omega = 0 for the rigid modes, torsional n = 1 and spheroidal n = 1, and
the Bessel basis is ill-conditioned as omega -> 0), sign changes refined by
brentq.  Two roots closer than one scan step would be missed (an avoided
crossing of two thickness modes, say); the membrane roots are far apart.

Branches (thin shell, degree n >= 2): the lowest two spheroidal roots are
the membrane/bending pair of thin-shell theory (thin_shell_spheroidal):
the lower branch, mostly transverse (radial) for large n, with Omega^2 ->
(1 - nu^2) + bending as n grows; the upper branch, mostly tangential
(extensional) for large n, which is the continuation of the breathing
mode (n = 0) and of the n = 1 "breathing-like" mode.  For n = 1 the lower
branch is the rigid translation (excluded), so the first returned root is
the upper branch.  Above them come the thickness (standing shear and
compressional wave) modes, omega ~ m pi c/(Y_O - 1).  All returned lists
are ascending.  Measured by the mid-surface amplitude ratio
|U|/(sqrt(L) |V|) (radial over rms tangential) for the thesis shell
(nu = 0.48, Y_O = 1.02): lower branch 1.41, 2.13, 4.25 for n = 2, 3, 6
(U and V in phase), upper branch 0.71, 0.47, 0.23 (in antiphase).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.special import spherical_jn, spherical_yn

from forms.parameters import beta_from_poisson

_SCAN_PER_SPACING = 64
_CHUNK = 2048


def _check(n: int, outer_ratio: float, nu: float, n_min: int) -> float:
    if int(n) != n or n < n_min:
        raise ValueError(f"degree n must be an integer >= {n_min}, got {n}")
    if not outer_ratio > 1.0:
        raise ValueError(f"outer_ratio Y_O = R_O/R_I must exceed 1, got {outer_ratio}")
    return beta_from_poisson(nu)


def _mid_and_thickness(outer_ratio: float) -> tuple[float, float]:
    return 0.5 * (1.0 + outer_ratio), outer_ratio - 1.0


def _z(n: int, x):
    """(j_n, y_n, j_{n+1}, y_{n+1}) at x."""
    return spherical_jn(n, x), spherical_yn(n, x), spherical_jn(n + 1, x), spherical_yn(n + 1, x)


# ---------------------------------------------------------------- state matrices


def _spheroidal_state(n: int, omega, r, beta: float) -> np.ndarray:
    """State matrix M(r), shape (..., 4, 4) (n >= 1) or (..., 2, 2) (n = 0).

    Rows (U, V, S, T) (n = 0: (U, S)); columns P-j, P-y, S-j, S-y (n = 0: P-j, P-y).
    omega may be an array (leading axis); r a scalar.
    """
    omega = np.asarray(omega)
    c_l = math.sqrt(2.0 * beta + 2.0)
    h, k = omega / c_l, omega  # c_T = 1
    L = n * (n + 1)
    xh, xk = h * r, k * r
    jh, yh, jh1, yh1 = _z(n, xh)
    rows_p = []
    for z, z1 in ((jh, jh1), (yh, yh1)):
        U = (n * z - xh * z1) / r
        V = z / r
        S = ((2.0 * n * (n - 1) - xk**2) * z + 4.0 * xh * z1) / r**2
        T = 2.0 * ((n - 1) * z - xh * z1) / r**2
        rows_p.append((U, V, S, T))
    if n == 0:
        cols = [(c[0], c[2]) for c in rows_p]
    else:
        jk, yk, jk1, yk1 = _z(n, xk)
        cols = list(rows_p)
        for z, z1 in ((jk, jk1), (yk, yk1)):
            U = L * z / r
            V = ((n + 1) * z - xk * z1) / r
            S = 2.0 * L * ((n - 1) * z - xk * z1) / r**2
            T = ((2.0 * (n * n - 1) - xk**2) * z + 2.0 * xk * z1) / r**2
            cols.append((U, V, S, T))
    # cols[c][row] -> M[..., row, c]
    return np.stack([np.stack(c, axis=-1) for c in cols], axis=-1)


def _torsional_state(n: int, omega, r) -> np.ndarray:
    """State matrix M(r), shape (..., 2, 2): rows (W, T = W' - W/r), columns j, y."""
    x = np.asarray(omega) * r
    j, y, j1, y1 = _z(n, x)
    cols = [(z, ((n - 1) * z - x * z1) / r) for z, z1 in ((j, j1), (y, y1))]
    return np.stack([np.stack(c, axis=-1) for c in cols], axis=-1)


def _propagator(M1: np.ndarray, MO: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P = MO M1^-1 with columns equilibrated by M1's largest entries; also the scale vector."""
    s = 1.0 / np.max(np.abs(M1), axis=-2)  # (..., ncol)
    M1s, MOs = M1 * s[..., None, :], MO * s[..., None, :]
    P = np.swapaxes(np.linalg.solve(np.swapaxes(M1s, -1, -2), np.swapaxes(MOs, -1, -2)), -1, -2)
    return P, s


def _as_output(d):
    return float(d) if np.ndim(d) == 0 else d


def liquid_added_stiffness(omega, n: int, outer_ratio: float, liquid: float):
    """q(omega) = liquid Y_O omega^2/(n + 1): the outer face's radial traction per unit radial displacement U(Y_O)
    of an incompressible, inviscid liquid outside (potential flow, linear, no far field), liquid = rho_L/rho_s.

    A degree-n displacement a(t) Y of the face r = R_O drives the potential phi = -R_O^(n+2) a' Y/((n + 1) r^(n+1)),
    whose pressure at the face is p = rho_L R_O a''/(n + 1) Y (the Rayleigh-Plesset term rho_L R R'' at n = 0);
    the traction -p e_r at frequency omega is rho_L R_O omega^2 a/(n + 1), in units of mu with lengths by R_I
    and time by gamma: q U. It loads the normal displacement only, so torsional modes do not feel it.
    """
    return liquid * outer_ratio * np.asarray(omega) ** 2 / (n + 1.0)


def spheroidal_determinant(omega, n: int, outer_ratio: float, nu: float, liquid: float = 0.0):
    """D(omega) = det of the traction-from-displacement block of the propagator, divided by (Y_O - 1)^2.

    n = 0: the single entry P[S, U] / (Y_O - 1).  Entire in omega (no poles);
    zero at omega = 0 for n = 1 (rigid translation).  With a liquid outside (liquid = rho_L/rho_s > 0) the
    outer condition is S = q U, T = 0 (liquid_added_stiffness) instead of S = T = 0.
    """
    beta = _check(n, outer_ratio, nu, 0)
    H = outer_ratio - 1.0
    P, _ = _propagator(_spheroidal_state(n, omega, 1.0, beta), _spheroidal_state(n, omega, outer_ratio, beta))
    q = liquid_added_stiffness(omega, n, outer_ratio, liquid)
    if n == 0:
        return _as_output((P[..., 1, 0] - q * P[..., 0, 0]) / H)
    d = (P[..., 2, 0] - q * P[..., 0, 0]) * P[..., 3, 1] - (P[..., 2, 1] - q * P[..., 0, 1]) * P[..., 3, 0]
    return _as_output(d / H**2)


def torsional_determinant(omega, n: int, outer_ratio: float, nu: float = 0.3):
    """D(omega) = P[T, W] / (Y_O - 1): the outer traction of a mode free at r = 1 (nu is irrelevant)."""
    _check(n, outer_ratio, nu, 1)
    H = outer_ratio - 1.0
    P, _ = _propagator(_torsional_state(n, omega, 1.0), _torsional_state(n, omega, outer_ratio))
    return _as_output(P[..., 1, 0] / H)


def classical_spheroidal_determinant(omega, n: int, outer_ratio: float, nu: float):
    """The textbook determinant of the traction rows (S, T) at r = 1 and r = Y_O, unscaled j/y columns (n >= 1).

    Same roots as spheroidal_determinant; poorly scaled (magnitude varies
    like y_n^2/j_n^2-type products), kept only as an independent check.
    """
    beta = _check(n, outer_ratio, nu, 1)
    M1 = _spheroidal_state(n, omega, 1.0, beta)
    MO = _spheroidal_state(n, omega, outer_ratio, beta)
    A = np.concatenate([M1[..., 2:4, :], MO[..., 2:4, :]], axis=-2)
    return _as_output(np.linalg.det(A))


# ---------------------------------------------------------------- thin-shell formulas


def thin_shell_spheroidal(n: int, outer_ratio: float, nu: float, bending: bool = True) -> tuple[float, float]:
    """Thin-shell (lower, upper) spheroidal frequencies of degree n (nondimensional omega).

    With a = (1 + Y_O)/2 the mid-surface radius, H = Y_O - 1, L = n(n + 1),
    Omega^2 = omega^2 a^2 rho (1 - nu^2)/E (so omega^2 = 2 Omega^2/((1 - nu) a^2)
    in these units, E = 2 mu (1 + nu)) and d = H^2/(12 a^2):

        Omega^4 - Omega^2 [1 + 3 nu - d (1 - nu) + L (1 + d nu + d L)]
                + d L (L^2 - 4 L + 5 - nu^2) + (1 - nu^2)(L - 2 (1 + d)) = 0,

    Hayek's bending-corrected form of Wilkinson's thin-shell equation
    (S. Hayek, J. Acoust. Soc. Am. 40 (1966) 342-348; quoted in the
    Code_Aster validation manual V2.03.007, SDLS07).  With d = 0
    (bending=False) it is the membrane equation of Lamb (1882) / Baker
    (1961) / Kraus (1967, section 8), Omega^4 - (1 + 3 nu + L) Omega^2 +
    (L - 2)(1 - nu^2) = 0.  Checks built into it: n = 0 gives the membrane
    breathing frequency Omega^2 = 2(1 + nu) (omega^2 = 4(1 + nu)/((1 - nu) a^2),
    breathing.membrane_frequency) plus a negative root; n = 1 gives
    Omega = 0 (rigid translation) for any d.

    Returns (lower, upper); lower is nan for n = 0 (no second branch) and
    0.0 for n = 1.  Thin-shell theory is in error by O(H/a)^2 relatively for
    fixed n (and by O(n H/a)^2 as n grows).
    """
    _check(n, outer_ratio, nu, 0)
    a, H = _mid_and_thickness(outer_ratio)
    d = H**2 / (12.0 * a**2) if bending else 0.0
    L = n * (n + 1.0)
    b = 1.0 + 3.0 * nu - d * (1.0 - nu) + L * (1.0 + d * nu + d * L)
    c = d * L * (L * L - 4.0 * L + 5.0 - nu**2) + (1.0 - nu**2) * (L - 2.0 * (1.0 + d))
    disc = math.sqrt(b * b - 4.0 * c)
    big = 0.5 * (b + disc)
    small = c / big  # product of roots / big root: no cancellation
    scale = 2.0 / ((1.0 - nu) * a * a)
    upper = math.sqrt(big * scale)
    if n == 0:
        return math.nan, upper
    if n == 1:
        return 0.0, upper
    return math.sqrt(small * scale), upper


def thin_shell_spheroidal_in_liquid(n: int, outer_ratio: float, nu: float, liquid: float) -> tuple[float, float]:
    """Membrane (lower, upper) spheroidal frequencies of degree n of a thin shell in an incompressible liquid.

    The membrane equations behind thin_shell_spheroidal (bending=False), tangential and radial,
    (Omega^2 - (L - 1 + nu)) V + (1 + nu) W = 0 and L (1 + nu) V + (Omega^2 (1 + m) - 2 (1 + nu)) W = 0,
    with the liquid's added mass m = liquid Y_O/((n + 1) H) (liquid = rho_L/rho_s, H = Y_O - 1) on the radial
    one (Junger & Feit, Sound, Structures and Their Interaction, ch. 7, in the incompressible limit):

        (1 + m) Omega^4 - [2 (1 + nu) + (1 + m)(L - 1 + nu)] Omega^2 + (1 - nu^2)(L - 2) = 0.

    m = 0 is Lamb's membrane equation; n = 0 gives omega^2 (1 + m) = the membrane breathing omega^2. An
    independent check of the exact frequency equation in its thin limit (error O(H/a)); lower is nan for n = 0.
    """
    _check(n, outer_ratio, nu, 0)
    a, H = _mid_and_thickness(outer_ratio)
    m = liquid * outer_ratio / ((n + 1.0) * H)
    L = n * (n + 1.0)
    A, B, C = 1.0 + m, 2.0 * (1.0 + nu) + (1.0 + m) * (L - 1.0 + nu), (1.0 - nu**2) * (L - 2.0)
    big = (B + math.sqrt(B * B - 4.0 * A * C)) / (2.0 * A)
    scale = 2.0 / ((1.0 - nu) * a * a)
    upper = math.sqrt(big * scale)
    if n == 0:
        return math.nan, upper
    return math.sqrt(max(C / (A * big), 0.0) * scale), upper


def thin_shell_torsional(n: int, outer_ratio: float) -> float:
    """Membrane torsion of a spherical shell (Lamb 1882): omega^2 = (n - 1)(n + 2) c_T^2/a^2, a = (1 + Y_O)/2.

    Exact for the thin-shell limit; the leading correction is O(H/a)^2.
    """
    _check(n, outer_ratio, 0.3, 1)
    a, _ = _mid_and_thickness(outer_ratio)
    return math.sqrt((n - 1.0) * (n + 2.0)) / a


def zoelly_buckling_pressure(outer_ratio: float, nu: float) -> float:
    """Classical (Zoelly 1915) buckling pressure of a thin sphere, in units of mu.

    p_cr = 2 E (H/R)^2 / sqrt(3 (1 - nu^2)) with E = 2 mu (1 + nu),
    H = Y_O - 1 and R = (1 + Y_O)/2 the mid-surface radius: the formula comes
    from thin-shell theory, where the membrane compression N = p R/2 and the
    bending stiffness live on the mid-surface (critical N = E H^2/(R sqrt(3(1 - nu^2))),
    p = 2 N/R).  Using R_I or R_O instead changes p_cr by O(H/R), beyond the
    accuracy of the thin-shell theory anyway.
    """
    _check(0, outer_ratio, nu, 0)
    R, H = _mid_and_thickness(outer_ratio)
    E = 2.0 * (1.0 + nu)
    return 2.0 * E * (H / R) ** 2 / math.sqrt(3.0 * (1.0 - nu**2))


# ---------------------------------------------------------------- root finding


def _scan(func, step: float, count: int, fine: int = 0, coarse_step: float | None = None) -> list[float]:
    """Lowest `count` sign changes of func on (step/2, inf), refined by brentq.

    Grid spacing `step` until `fine` roots are found, then
    max(step, coarse_step) (the thickness modes are spaced by at least about
    pi/(2 (Y_O - 1)), a Weyl count of shear plus compressional standing waves).
    """
    roots: list[float] = []
    w_prev = 0.5 * step
    f_prev = func(np.array([w_prev]))[0]
    while len(roots) < count:
        h = step if len(roots) < fine or coarse_step is None else max(step, coarse_step)
        grid = w_prev + h * np.arange(1, _CHUNK + 1)
        vals = func(grid)
        for w, f in zip(grid, vals):
            if f == 0.0:
                roots.append(float(w))
            elif f_prev != 0.0 and np.sign(f) != np.sign(f_prev):
                roots.append(brentq(lambda s: float(func(np.array([s]))[0]), w_prev, w,
                                    xtol=1e-15 * w, rtol=4.0 * np.finfo(float).eps))
            w_prev, f_prev = w, f
            if len(roots) >= count or (len(roots) == fine and h == step and coarse_step is not None
                                       and coarse_step > step):
                break
    return roots[:count]


def _count(count: int) -> int:
    if int(count) != count or count < 1:
        raise ValueError(f"count must be a positive integer, got {count}")
    return int(count)


def spheroidal_frequencies(n: int, outer_ratio: float, nu: float, count: int = 1, liquid: float = 0.0) -> list[float]:
    """The lowest `count` nonzero spheroidal frequencies of degree n >= 0, ascending.

    n = 0: the radial modes (breathing, then thickness modes), equal to
    breathing.breathing_frequency / thickness_mode_frequencies.  n = 1: the
    rigid translation omega = 0 is excluded; the first root is the upper
    ("breathing-like") thin-shell branch.  n >= 2: for a thin shell the
    first two roots are the lower (bending/membrane) and upper
    (breathing-like/extensional) branches of thin_shell_spheroidal, then
    the thickness modes.  liquid = rho_L/rho_s > 0: the same modes loaded by
    an incompressible liquid outside (spheroidal_determinant); the scan's
    step shrinks by the thin shell's added-mass factor, so the lowered
    first roots are not stepped over.
    """
    _check(n, outer_ratio, nu, 0)
    if not liquid >= 0.0:
        raise ValueError(f"liquid = rho_L/rho_s must be >= 0, got {liquid}")
    count = _count(count)
    lower, upper = thin_shell_spheroidal(n, outer_ratio, nu)
    _, H = _mid_and_thickness(outer_ratio)
    est = (upper if n <= 1 else lower) / math.sqrt(1.0 + liquid * outer_ratio / ((n + 1.0) * H))
    step = min(est, math.pi / H) / _SCAN_PER_SPACING
    return _scan(lambda w: spheroidal_determinant(w, n, outer_ratio, nu, liquid), step, count,
                 fine=1 if n <= 1 else 2, coarse_step=math.pi / H / _SCAN_PER_SPACING)


def torsional_frequencies(n: int, outer_ratio: float, nu: float, count: int = 1) -> list[float]:
    """The lowest `count` nonzero torsional (toroidal) frequencies of degree n >= 1, ascending.

    Independent of nu (pure shear waves; nu is accepted for a uniform API).
    n = 1: the rigid rotation omega = 0 is excluded, so the roots are the
    thickness-shear (counter-rotation) modes, ~ m pi/(Y_O - 1).  n >= 2: the
    first root is the membrane torsion mode (thin_shell_torsional), then
    the thickness-shear modes.
    """
    _check(n, outer_ratio, nu, 1)
    count = _count(count)
    _, H = _mid_and_thickness(outer_ratio)
    est = thin_shell_torsional(n, outer_ratio) if n >= 2 else math.pi / H
    step = min(est, math.pi / H) / _SCAN_PER_SPACING
    return _scan(lambda w: torsional_determinant(w, n, outer_ratio, nu), step, count,
                 fine=1 if n >= 2 else 0, coarse_step=math.pi / H / _SCAN_PER_SPACING)


# ---------------------------------------------------------------- mode shapes


def spheroidal_mode(n: int, omega: float, outer_ratio: float, nu: float) -> np.ndarray:
    """Coefficients (A_Pj, A_Py, A_Sj, A_Sy) (n = 0: (A_Pj, A_Py)) of the mode free at r = 1, at frequency omega.

    The inner displacement (U0, V0) is the null vector of the propagator's
    traction block (smallest singular vector); the coefficients multiply the
    unscaled Bessel basis of spheroidal_radial_functions.  Normalised so that
    max(|U|, |V|) at r = 1 is 1.  At a root the outer face is free too.
    """
    beta = _check(n, outer_ratio, nu, 0)
    M1 = _spheroidal_state(n, omega, 1.0, beta)
    MO = _spheroidal_state(n, omega, outer_ratio, beta)
    P, s = _propagator(M1, MO)
    m = M1.shape[-1] // 2
    if n == 0:
        d0 = np.array([1.0])
    else:
        _, _, vt = np.linalg.svd(P[m:, :m])
        d0 = vt[-1]
    s0 = np.concatenate([d0, np.zeros(m)])
    c = np.linalg.solve(M1 * s[None, :], s0) * s
    return c / np.max(np.abs(d0))


def spheroidal_radial_functions(n: int, omega: float, coeffs: np.ndarray, r, nu: float) -> tuple:
    """(U, V) at a scalar radius r for the given coefficients (n = 0: V = 0; U, V in units of R_I)."""
    beta = beta_from_poisson(nu)
    M = _spheroidal_state(n, omega, r, beta)
    if n == 0:
        return M[0] @ coeffs, 0.0 * r
    return M[0] @ coeffs, M[1] @ coeffs


def torsional_mode(n: int, omega: float, outer_ratio: float) -> np.ndarray:
    """Coefficients (A_j, A_y) of W = A_j j_n(k r) + A_y y_n(k r), free at r = 1, W(1) = 1."""
    _check(n, outer_ratio, 0.3, 1)
    M1 = _torsional_state(n, omega, 1.0)
    return np.linalg.solve(M1, np.array([1.0, 0.0]))


def torsional_radial_function(n: int, omega: float, coeffs: np.ndarray, r):
    """W(r) at a scalar radius r for the given coefficients."""
    return _torsional_state(n, omega, r)[0] @ coeffs
