"""Non-spherical motion of a collapsing shell: degree amplitudes, their growth, and the modal stability check.

The radial displacement w = |x| - |X| (units of R_I) of the inner face is
fitted by least squares, at the inner-face nodes, with the real spherical
harmonics Y_nm up to degree ``MAX_DEGREE`` (an octant's field is first
mirrored to the whole sphere, as in workbench.post.modeshapes). The amplitude of
degree n is the RMS over the sphere of its part, A_n = sqrt(sum_m c_nm^2 / 4 pi)
(orthonormal Y_nm), so sum over n >= 1 of A_n^2 is the square of the inner
face's RMS spread (to the degrees beyond MAX_DEGREE). n = 1 is a translation
of the face; the deformation modes are n >= 2.

A breathing shell compressed past its buckling pressure lets these grow; the
run is then flagged when the non-spherical RMS exceeds ``FLAG_FRACTION`` of
the largest radial displacement of the run (the initial one for a released
shell, the driven amplitude for one driven from rest) and twice its own value
at t = 0 (a run seeded with shape noise starts above the first), and the
values read after that time are not reported as the spherical answer. The modal check takes the most compressed
state and counts the negative eigenvalues of K phi = omega^2 M phi, K the
tangent stiffness of the elastic energy there (workbench.solvers.eigen), with the
lowest modes classified by shape (rigid rotations of a stressed free shell
have a small negative curvature of their own and are left out: torsional n = 1).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import scipy.linalg
from petsc4py import PETSc

from workbench.fem import compat
from workbench.fem.discretisation import Discretisation
from workbench.fem.modal import modal_forms
from workbench.post.modeshapes import ModeClassifier, mirror_octant, real_harmonics
from workbench.post.timeseries import zero_crossings
from workbench.solvers.eigen import count_below, solve_eigenproblem

MAX_DEGREE = 16
#: Non-spherical RMS of the inner face, as a fraction of the largest inner radial displacement, that flags buckling.
FLAG_FRACTION = 0.01
#: ... and this times the spread at t = 0: a seeded shell is flagged once its shapes grow, not for the seed.
SEEDED_GROWTH = 2.0
#: Amplitudes (R_I) below this are round-off: the degree is absent (an octant's odd degrees).
ROUND_OFF = 1e-13
#: Eigenpairs computed near the shift in the modal check.
CHECK_MODES = 8
#: SLEPc's relative tolerance of the modal check's eigenpairs: the verdict needs the sign and the degree, the log
#: five digits of omega^2 (they agree with a 1e-10 solve to 1e-11 on the headline's state).
MODAL_CHECK_TOLERANCE = 1e-8
#: Halvings of the bracket of the lowest eigenvalue before the eigen-solve (one factorisation each).
BRACKET_HALVINGS = 3


def degree_columns(max_degree: int = MAX_DEGREE) -> list[str]:
    """History column names of the degree amplitudes n = 1..max_degree."""
    return [f"inner_degree_{n}" for n in range(1, max_degree + 1)]


class InnerFaceHarmonics:
    """Degree amplitudes A_n (n = 0..max_degree) of the inner face's radial displacement; one gather per call."""

    def __init__(self, disc: Discretisation, max_degree: int = MAX_DEGREE):
        self.comm = disc.comm
        self.u = disc.u
        self.max_degree = max_degree
        self.octant = disc.shell.sector == "octant"
        V = disc.V
        dofs = compat.locate_facet_dofs(V, disc.shell.facets("inner"))
        self._nodes = dofs[dofs < V.dofmap.index_map.size_local]
        points = self.comm.gather(V.tabulate_dof_coordinates()[self._nodes], root=0)
        self._points = self._solver = self._degrees = None
        if self.comm.rank == 0:
            self._points = np.concatenate(points)
            sphere = mirror_octant(self._points, self._points)[0] if self.octant else self._points
            harmonics, _ = real_harmonics(sphere, max_degree, with_gradients=False)
            # least squares by the normal equations: the harmonics are near-orthogonal on the face's nodes
            self._solver = scipy.linalg.cho_solve(scipy.linalg.cho_factor(harmonics.T @ harmonics), harmonics.T)
            self._degrees = np.repeat(np.arange(max_degree + 1), 2 * np.arange(max_degree + 1) + 1)

    def amplitudes(self) -> np.ndarray:
        """A_n, n = 0..max_degree (units of R_I), the same array on every rank."""
        local = self.u.x.array.reshape(-1, 3)[self._nodes]
        gathered = self.comm.gather(local, root=0)
        result = None
        if self.comm.rank == 0:
            u = np.concatenate(gathered)
            w = np.linalg.norm(self._points + u, axis=1) - np.linalg.norm(self._points, axis=1)
            if self.octant:
                w = np.tile(w, 8)  # a radial displacement is even under the mirrors
            c = self._solver @ w
            result = np.sqrt(np.bincount(self._degrees, weights=c ** 2) / (4 * math.pi))
        return self.comm.bcast(result, root=0)


def growth_report(t: np.ndarray, spread: np.ndarray, degrees: dict[int, np.ndarray], displacement: np.ndarray) -> dict:
    """The non-spherical growth of a run: flag time, growth factors and mean e-folding rates (per gamma).

    ``spread`` is the inner face's RMS spread, ``degrees`` the amplitude histories by degree (n >= 1),
    ``displacement`` the inner face's mean radial displacement from rest (all R_I).
    Growth of a degree: from its smallest amplitude before its largest to that largest (an imperfect
    shell's own degree is partly rounded out by the inflation and passes through a minimum in the
    compression before it grows); rate: the logarithm of the factor over the time between the two.
    The flag fires at the first time the spread exceeds FLAG_FRACTION max |displacement| and SEEDED_GROWTH times
    the spread at t = 0."""
    threshold = max(FLAG_FRACTION * float(np.max(np.abs(displacement))), SEEDED_GROWTH * float(spread[0]))
    above = np.nonzero(spread > threshold)[0] if threshold > 0 else np.array([], dtype=int)
    per_degree = {}
    for n, a in degrees.items():
        peak = int(np.argmax(a))
        trough = int(np.argmin(a[:peak + 1]))
        present = a[trough] > ROUND_OFF  # else absent (an octant's odd degrees): no factor
        factor = float(a[peak] / a[trough]) if present else None
        per_degree[n] = {"initial": float(a[0]), "min": float(a[trough]), "time_of_min": float(t[trough]),
                         "max": float(a[peak]), "time_of_max": float(t[peak]), "growth_factor": factor,
                         "mean_rate": float(math.log(factor) / (t[peak] - t[trough])) if present and peak > trough
                         else None}
    deforming = {n: v for n, v in per_degree.items() if n >= 2}
    dominant = max(deforming, key=lambda n: deforming[n]["max"]) if deforming else None
    return {
        "flagged": bool(above.size),
        "flag_time": float(t[above[0]]) if above.size else None,
        "flag_threshold": threshold,
        "initial_spread": float(spread[0]),
        "max_spread": float(spread.max()),
        "dominant_degree": dominant,
        "degrees": {str(n): v for n, v in per_degree.items()},
    }


def non_spherical_past(metrics: dict, growth: dict, t: np.ndarray, inner: np.ndarray) -> tuple[dict, list[str]]:
    """The metrics with every value read after the non-spherical flag set to None (not a spherical answer),
    and the names of those values."""
    flag = growth["flag_time"]
    crossings = zero_crossings(t, inner)
    read_at = {"collapse_time": metrics["collapse_time"], "outer_collapse_time": metrics["outer_collapse_time"],
               "period": crossings[2] if metrics["period"] is not None else None}
    dropped = [key for key, when in read_at.items() if when is not None and when > flag]
    kept = {**metrics, **{key: None for key in dropped}}
    kept["min_inner_displacement"] = float(np.min(inner[t <= flag]))
    return kept, dropped


def flag_note(growth: dict, dropped: list[str]) -> str:
    """The log line of a flagged run: what grew, when it was flagged, what the modal check says, what is not reported."""
    degree = growth["seeded_degree"] or growth["dominant_degree"]
    unstable = growth["modal_check"]["unstable"]
    return (f"note: non-spherical motion grew from {growth['initial_spread']:.2g} to {growth['max_spread']:.2g} R_I (RMS "
            f"over the inner face; {'the seeded ' if growth['seeded_degree'] else ''}degree {degree} by a factor "
            f"{growth['degrees'][str(degree)]['growth_factor']:.3g}, the largest now degree {growth['dominant_degree']}), "
            f"flagged at t = {growth['flag_time']:.4g} (RMS above {FLAG_FRACTION:.0%} of the largest "
            f"displacement); "
            + ("the most compressed state is unstable (dynamic buckling)" if unstable else
               "the most compressed state is stable: not buckling, a parametric or mesh-coupled transfer into those modes")
            + "; " + (f"{', '.join(dropped)} read after the flag {'is' if len(dropped) == 1 else 'are'} not reported (null)"
                      if dropped else "every reported time was read before the flag")
            + "; the degree amplitudes are in history.csv")


def buckling_context(history) -> str:
    """A sentence for a failed step when the non-spherical part of the motion had grown: the shell buckled."""
    spread = history.column("inner_spread")
    amplitude = abs(history.rows[0]["inner_radial_displacement"])
    if not amplitude or spread.max() < 0.01 * amplitude:
        return ""
    return (f". Before the failure the non-spherical motion had grown from {spread[0]:.2g} to {spread[-1]:.2g} R_I "
            f"(RMS over the inner face, {spread[-1] / amplitude:.1%} of the initial displacement): the compressed shell "
            f"was buckling, so a spherical answer does not exist past this point (history.csv, inner_spread)")


def modal_check(disc: Discretisation, material, state, omega_reference: float, log) -> dict:
    """Stability of the state whose displacement is ``state`` (a PETSc Vec): the lowest eigenvalues of the elastic tangent.

    K phi = omega^2 M phi with K the tangent stiffness of the elastic energy at that state (the shell is free:
    released, no load). An octant keeps its symmetry planes (only its symmetric modes are seen); the full
    shell is free, its translations at omega^2 = 0 and its rotations near it (spheroidal and torsional
    n = 1, left out of the verdict). The matrix inertia counts the eigenvalues below -1e-6 omega_reference^2;
    the CHECK_MODES lowest are computed by shift-invert on K + s M, s from the inertia so that it is positive
    definite, and classified by shape. Unstable: a deforming mode (n != 1) with omega^2 < 0."""
    check_start = time.perf_counter()
    saved = disc.u.vector.copy()
    state.copy(disc.u.vector)
    compat.scatter_forward(disc.u)
    stiffness, mass, bcs = modal_forms(disc, (material,))
    K = compat.assemble_matrix(stiffness, bcs, diagonal=1.0)
    M = compat.assemble_matrix(mass, bcs, diagonal=0.0)
    scale = omega_reference ** 2
    negative = count_below(K, M, -1e-6 * scale, symmetrize=True)
    lowest_bound = lowest_eigenvalue_bound(K, M, scale, negative)
    shift = -lowest_bound + scale  # K + shift M is positive definite
    K.axpy(shift, M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
    solve_start = time.perf_counter()
    pairs = solve_eigenproblem(K, M, shift + lowest_bound, CHECK_MODES, symmetric=False, tol=MODAL_CHECK_TOLERANCE)
    start = time.perf_counter()
    solve_seconds = start - solve_start
    classifier = ModeClassifier(disc, rigid_omega=0.0)
    modes = []
    for pair in pairs:
        shape = classifier.classify(pair.vector, 1.0)
        modes.append({"omega_squared": pair.omega_squared - shift, "kind": shape.kind, "degree": shape.degree,
                      "radial_participation": shape.radial_participation})
    classify_seconds = time.perf_counter() - start
    saved.copy(disc.u.vector)
    compat.scatter_forward(disc.u)
    deforming = [m for m in modes if m["degree"] != 1]
    lowest = min(deforming or modes, key=lambda m: m["omega_squared"])
    unstable = lowest["degree"] != 1 and lowest["omega_squared"] < 0
    log(f"modal check at the most compressed state: {negative} eigenvalue(s) of the elastic tangent below zero "
        f"(inertia); lowest deforming mode omega^2 = {lowest['omega_squared']:.5g} ({lowest['kind']} n = "
        f"{lowest['degree']}): {'UNSTABLE' if unstable else 'stable'}; {time.perf_counter() - check_start:.2g} s (one "
        f"eigen-solve {solve_seconds:.2g} s, {len(modes)} modes classified in {classify_seconds:.2g} s)")
    return {"negative_eigenvalues": negative, "unstable": unstable, "lowest_omega_squared": lowest["omega_squared"],
            "lowest_kind": lowest["kind"], "lowest_degree": lowest["degree"], "modes": modes}


def lowest_eigenvalue_bound(K: PETSc.Mat, M: PETSc.Mat, scale: float, negative: int) -> float:
    """A lower bound of the lowest omega^2 of K phi = omega^2 M phi, close below it, from matrix inertias
    (``negative``: the count below -1e-6 ``scale``, already known).

    A stable state's bound is 0 (its lowest modes are near 0: rigid or soft). Otherwise the bracket -8 scale,
    -32 scale, ... is widened until nothing lies below it (one factorisation for the states measured: the
    lowest omega^2 -76 at 5 % hoop strain), then halved BRACKET_HALVINGS times: shift-invert at a target
    just below the cluster of negative eigenvalues converges in a fraction of the restarts a far target needs."""
    if not negative:
        return 0.0
    lower, upper = -8.0 * scale, -1e-6 * scale
    while count_below(K, M, lower, symmetrize=True):
        lower, upper = 4.0 * lower, lower
    for _ in range(BRACKET_HALVINGS):
        middle = 0.5 * (lower + upper)
        if count_below(K, M, middle, symmetrize=True):
            upper = middle
        else:
            lower = middle
    return lower


def amplitude_plot(directory: Path, t: np.ndarray, degrees: dict[int, np.ndarray], spread: np.ndarray,
                   report: dict) -> list[str]:
    """nonspherical.png: the degree amplitudes and the RMS spread of the inner face against time (log scale)."""
    from workbench.post.plots import _save, plt

    fig, ax = plt.subplots(figsize=(9, 5))
    ax.semilogy(t, spread, color="k", lw=2, label="RMS spread (all degrees)")
    for n, a in degrees.items():
        if a.max() > ROUND_OFF:
            seeded = n == report.get("seeded_degree")
            ax.semilogy(t, a, lw=2.5 if seeded else 1, color=plt.cm.viridis(n / len(degrees)),
                        label=f"n = {n}" + (" (seeded)" if seeded else ""))
    if report["flag_time"] is not None:
        ax.axvline(report["flag_time"], color="tab:red", ls="--", lw=1, label="buckling flagged")
    ax.axhline(report["flag_threshold"], color="tab:red", ls=":", lw=0.8)
    ax.set_xlabel("t / gamma")
    ax.set_ylabel("degree amplitude of (r - R) / R_I, inner face")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    return [_save(fig, directory / "nonspherical.png")]
