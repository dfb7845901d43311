"""Modal analysis (SLEPc): K phi = omega^2 M phi about the reference or an inflated state.

K is the tangent stiffness of the scene's declared terms at the equilibrium
of ``load.inner_pressure`` (zero: the stress-free reference; otherwise the
inflated state, geometric and load stiffness included); M is the mass form,
the linearisation of the inertia term. Modes are found around a target by
shift-invert, classified by shape (rigid, torsional, spheroidal; degree n;
radial participation), and the breathing mode (n = 0) is picked by its
shape, never by its index.

Octant scenes keep their symmetry planes: only modes symmetric about the
three planes exist there, which leaves the breathing mode and removes the
rigid modes by construction; the full shell is left free (its six rigid
modes sit at omega = 0, far from a positive shift).
"""


from __future__ import annotations

import math
import time

from workbench.core import checks
from workbench.core.ladder import P1_STRAIGHT, P2_CURVED, P2_STRAIGHT, Family, H, Ladder, vary
from workbench.core.model import Model, resolve
from workbench.core.outputs import RunOutput
from workbench.core.results import relative_error, relative_errors
from workbench.core.scene import Scene
from workbench.core.schema import field, ge, gt, le
from workbench.core.spherical import bubble_reference
from workbench.fem import compat, effects, liquid_shapes
from workbench.fem.coupling import GlobalCoupling
from workbench.fem.fields import ModeWriter
from workbench.fem.modal import modal_forms
from workbench.fem.problem import ShellProblem, build
from workbench.post import plots, renders
from workbench.post.modeshapes import ModeClassifier, group_modes
from workbench.references import breathing, sphere_modes
from workbench.references.bubble import breathing_frequency, thin_shell_frequency
from workbench.solvers import mixed
from workbench.solvers.eigen import EigenError, count_below, solve_eigenproblem
from workbench.studies.base import Study, study_summary

BREATHING_RADIAL_PARTICIPATION = 0.9


def validate(scene: Scene) -> None:
    """A prestressed state must exist (load below the limit pressure)."""
    checks.check_below_limit(scene)


def target_omega(model: Model) -> float:
    """The shift: study.target_frequency, or the thin-membrane breathing estimate (1/gamma); with effects and no
    target_frequency the run shifts to the linear bubble's breathing root instead."""
    if model.numerics.eigen.target is not None:
        return model.numerics.eigen.target
    return breathing.membrane_frequency(model.geometry.outer_ratio, model.material.poisson_ratio)


def effect_rank_one(model: Model, problem: ShellProblem, log) -> tuple[list, list]:
    """Rank-one parts of the modal stiffness (gas) and mass (the liquid's added mass: the breathing motion's
    Rayleigh-Plesset term and the shapes' potential flow, degrees 1..liquid_shapes.max_degree) at the current state."""
    stiffness = problem.coupling.rank_one() if problem.coupling else []
    mass = []
    if model.effects.liquid:
        at_rest = [compat.function(problem.disc.V, name) for name in ("velocity", "acceleration")]
        term = effects.liquid_term(model.effects, problem.disc, *at_rest)
        liquid = GlobalCoupling((term,), problem.disc)
        liquid.update()
        degree = liquid_shapes.max_degree(model)
        shapes = liquid_shapes.shape_added_mass(problem.disc, model.effects.liquid.density_ratio,
                                                term.radius(liquid.values), degree)
        mass = liquid.rank_one(stiffness=0.0, mass=1.0) + shapes
        log(f"liquid: added mass of the breathing motion and of the shapes of degree 1..{degree} on the outer face "
            f"({len(mass)} rank-one terms of the mass)")
    return stiffness, mass


def exact_frequency(kind: str, degree: int, omega: float, model: Model) -> float | None:
    """The exact hollow-sphere frequency of this family nearest omega (lower/upper spheroidal branch), with the
    liquid's loading when the scene has a liquid (the other effects are not in it)."""
    ratio, nu = model.geometry.outer_ratio, model.material.poisson_ratio
    liquid = model.effects.liquid.density_ratio if model.effects.liquid else 0.0
    if kind == "spheroidal":
        roots = sphere_modes.spheroidal_frequencies(degree, ratio, nu, count=2, liquid=liquid)
    elif kind == "torsional" and degree >= 2:
        roots = sphere_modes.torsional_frequencies(degree, ratio, nu, count=1)
    else:
        return None
    return min(roots, key=lambda root: abs(root - omega))


def _with_exact(group: dict, model: Model) -> dict:
    exact = exact_frequency(group["kind"], group["degree"], group["omega"], model)
    return {**group, "exact_omega": exact, "error": relative_error(group["omega"], exact) if exact else None}


def matrices(problem: ShellProblem, terms: tuple) -> tuple:
    """(K, M, constraints) of the modal problem about the current state; the octant keeps its planes."""
    disc = problem.disc
    if problem.pressure_field:
        bcs = disc.bcs if disc.shell.sector == "octant" else []
        K, M = mixed.modal_matrices(disc, problem.pressure_field, terms, problem.material, bcs)
        return K, M, bcs
    stiffness, mass, bcs = modal_forms(disc, terms)
    return compat.assemble_matrix(stiffness, bcs, diagonal=1.0), compat.assemble_matrix(mass, bcs, diagonal=0.0), bcs


def run(scene: Scene, out: RunOutput) -> dict:
    """The modes study; returns its part of summary.json."""
    model = resolve(scene)
    log, loads, eigen, tau = out.log, model.loads, model.numerics.eigen, model.scales.time_s
    problem = build(model, out.comm, log)
    prestressed = bool(loads.inner_pressure or loads.outer_pressure or problem.effects)
    if prestressed:
        log(f"prestress: loading to inner p/mu = {loads.inner_pressure:.6g}, outer p/mu = {loads.outer_pressure:.6g}"
            + (f", with {', '.join(model.effects.active)}" if model.effects.active else ""))
        problem.ramp(log, hint=checks.limit_hint(scene))
    disc = problem.disc
    terms = problem.terms if prestressed else (problem.material,)
    K, M, bcs = matrices(problem, terms)
    # Each pressure dof adds one negative eigenvalue to K - sigma M (its block is negative definite, Haynsworth).
    pressure_negatives = problem.pressure_field.dofs if problem.pressure_field else 0
    low_rank_K, low_rank_M = effect_rank_one(model, problem, log)
    bubble = bubble_reference(scene) if model.effects.active else None
    omega_target = target_omega(model) if bubble is None or eigen.target else breathing_frequency(bubble).real * tau
    count = eigen.count
    log(f"modes: {count} eigenpairs nearest omega = {omega_target:.6g} "
        f"({omega_target / (2 * math.pi * tau) / 1e6:.4g} MHz)"
        + (f" and near {len(eigen.extra_targets)} more target(s)" if eigen.extra_targets else "")
        + ", shift-invert, "
        f"{'prestressed' if prestressed else 'reference'} state, {len(bcs)} constraint sets")
    start = time.perf_counter()
    pairs = []
    for omega in [omega_target, *eigen.extra_targets]:
        for pair in solve_eigenproblem(K, M, omega ** 2, count, symmetric=not prestressed,
                                       low_rank_K=low_rank_K, low_rank_M=low_rank_M):
            if all(abs(pair.omega_squared - p.omega_squared) > 1e-9 * max(abs(p.omega_squared), 1e-12) for p in pairs):
                pairs.append(pair)
    pairs.sort(key=lambda pair: pair.omega_squared)
    if problem.pressure_field:
        pairs = mixed.displacement_modes(pairs, disc)
    eigensolve_seconds = time.perf_counter() - start
    omega_exact = breathing.breathing_frequency(model.geometry.outer_ratio, model.material.poisson_ratio)
    classifier = ModeClassifier(disc, rigid_omega=1e-3 * omega_exact)
    classify_start = time.perf_counter()
    modes = []
    hz = 1.0 / (2 * math.pi * tau)
    for index, pair in enumerate(pairs):
        shape = classifier.classify(pair.vector, pair.omega)
        modes.append({
            "index": index, "omega": pair.omega, "frequency_hz": pair.omega * hz, "kind": shape.kind,
            "degree": shape.degree, "degree_share": shape.degree_share,
            "radial_participation": shape.radial_participation, "residual": pair.residual,
        })
        log(f"  mode {index:3d}: omega = {pair.omega:10.6g} ({pair.omega * hz / 1e6:8.4f} MHz) {shape.kind:10s} "
            f"n = {shape.degree} (share {shape.degree_share:.2f}), radial participation {shape.radial_participation:.3f}")
    classify_seconds = time.perf_counter() - classify_start
    breathing_modes = [m for m in modes if m["kind"] == "spheroidal" and m["degree"] == 0
                       and m["radial_participation"] > BREATHING_RADIAL_PARTICIPATION]
    if not breathing_modes and eigen.target is None:
        raise EigenError(f"no breathing mode (spheroidal, n = 0, radial participation > "
                         f"{BREATHING_RADIAL_PARTICIPATION}) among the {count} modes nearest omega = "
                         f"{omega_target:.6g}; raise study.modes or set study.target_frequency")
    found = min(breathing_modes, key=lambda m: abs(m["omega"] - omega_target)) if breathing_modes else None
    if found is None:
        log(f"note: the breathing mode is not among these {count} modes (target {omega_target:.6g}); "
            f"study.target_frequency = 0 looks for it")
    omega_b = found["omega"] if found else None
    results = {
        "breathing_frequency": omega_b,
        "breathing_frequency_hz": omega_b * hz if found else None,
        "breathing_collapse_time": math.pi / (2 * omega_b) if found else None,
        "breathing_collapse_time_s": math.pi / (2 * omega_b) * tau if found else None,
        "breathing_mode_index": found["index"] if found else None,
        "prestressed": prestressed,
        "target_omega": omega_target,
        "modes": modes,
        "mode_groups": [_with_exact(group, model) for group in group_modes(modes)],
    }
    if model.effects.liquid:
        results["liquid_max_degree"] = liquid_shapes.max_degree(model)
    if prestressed:
        unstable = count_below(K, M, -1e-6 * omega_exact ** 2, symmetrize=True, low_rank_K=low_rank_K) - pressure_negatives
        results["stable"] = unstable == 0
        results["unstable_modes"] = unstable
        log(f"stability of the loaded state: {'stable' if unstable == 0 else 'UNSTABLE'} "
            f"({unstable} negative eigenvalues of the tangent stiffness, by matrix inertia)")
    if not prestressed and found:
        sigma = omega_b ** 2 * (1 - 1e-6)  # the mass's rank-one parts enter K - sigma M as -sigma c b b^T
        below = count_below(K, M, sigma, low_rank_K=low_rank_K + [(-sigma * c, b) for c, b in low_rank_M])
        below -= pressure_negatives
        rigid = 6 if not bcs else 0
        results["modes_below_breathing"] = below - rigid
        log(f"matrix inertia: {below - rigid} elastic modes below the breathing mode"
            + (f" (and the {rigid} rigid modes)" if rigid else ""))
    reference = {"linear": {"breathing_frequency": omega_exact, "breathing_collapse_time": math.pi / (2 * omega_exact)}}
    if bubble is not None:
        omega_bubble = breathing_frequency(bubble).real * tau
        omega_thin = thin_shell_frequency(bubble).real * tau
        reference["bubble_linear"] = {"breathing_frequency": omega_bubble, "breathing_collapse_time": math.pi / (2 * omega_bubble)}
        reference["thin_shell"] = {"breathing_frequency": omega_thin, "breathing_collapse_time": math.pi / (2 * omega_thin)}
        error = {name: relative_errors(results, reference[name]) for name in ("bubble_linear", "thin_shell")}
        results["shift_from_vacuum"] = omega_b / omega_exact - 1 if found else None
        results["vacuum_breathing_collapse_time_s"] = math.pi / (2 * omega_exact) * tau
    elif prestressed:
        # det M is the stress-free shell's: about a loaded state the difference is physics, not error.
        error = {}
        results["shift_from_stress_free"] = omega_b / omega_exact - 1 if found else None
    else:
        error = {"linear": relative_errors(results, reference["linear"])}
    if found and bubble is not None:
        log(f"breathing mode with {', '.join(model.effects.active)}: omega = {omega_b:.8g} ({omega_b * hz / 1e6:.5g} MHz); "
            f"linear shell-gas-liquid reference {reference['bubble_linear']['breathing_frequency']:.8g} "
            f"(error {error['bubble_linear']['breathing_frequency']:.2e}), thin shell "
            f"{reference['thin_shell']['breathing_frequency']:.8g}; {results['shift_from_vacuum']:+.1%} from the vacuum shell")
    elif found and not prestressed:
        log(f"breathing mode: omega = {omega_b:.8g} ({omega_b * hz / 1e6:.5g} MHz), exact root of det M {omega_exact:.8g}, "
            f"error {error['linear']['breathing_frequency']:.2e}; pi/(2 omega) = {results['breathing_collapse_time']:.6g}")
    elif found:
        log(f"breathing mode about the loaded state: omega = {omega_b:.8g}, {results['shift_from_stress_free']:+.2%} "
            f"from the stress-free root of det M ({omega_exact:.8g})")
    if scene.output.fields:
        out.defer("mode shapes", lambda: ModeWriter(disc, out.directory).write(pairs, modes), collective=True)
        if scene.output.renders:
            out.defer("renders", lambda: renders.render(out.directory, "modes.xdmf", renders.mode_frames(modes), log))
    if scene.output.plots:
        out.defer("plots", lambda: plots.spectrum_plot(out.directory, model, modes, omega_exact, results["mode_groups"]))
    return study_summary(problem, results, reference, error, [], terms=terms, eigensolve=eigensolve_seconds,
                         classification=classify_seconds)


STUDY = Study(
    name="modes", models=("neo-hookean",), effects=("ambient", "gas", "surface_tension", "liquid"), mixed=True,
    exact_reference="linear", target_error=1e-3, validate=validate, run=run, plots=plots.spectrum_plot,
    fields=(
        field("study.modes", int, "1", 12, ge(1), le(500), doc="modes: number of eigenpairs nearest the target"),
        field("study.target_frequency", float, "Hz", 0.0, ge(0),
              doc="modes: shift-invert target; `0` means around the breathing mode (thin-membrane estimate)"),
        field("study.extra_targets", list, "Hz", (), gt(0),
              doc="modes: further shift-invert targets, `study.modes` eigenpairs near each; e.g. a torsional family "
                  "far above the lowest modes"),
    ),
    ladder=Ladder(
        "breathing_frequency", "breathing frequency omega gamma", ("linear", "breathing_frequency"),
        "the exact root of det M (2.154) for the stress-free shell",
        (Family("P1, straight cells", "h", vary(H, (0.15, 0.1, 0.07), **P1_STRAIGHT)),
         Family("P2, straight cells", "h", vary(H, (0.3, 0.15, 0.1), **P2_STRAIGHT)),
         Family("P2, curved cells", "h", vary(H, (0.3, 0.15, 0.1, 0.08), **P2_CURVED)))))
