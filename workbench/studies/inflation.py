"""Quasistatic inflation of a shell by a follower inner pressure (thesis 2.2-2.4, 2.6).

The pressure is ramped from zero to the scene's value by SNES Newton solves
with cutback. The converged state is compared with the linearised solution
(2.117)-(2.119) and the nonlinear spherically symmetric solution of
(2.98)-(2.100), both computed without DOLFINx.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

from forms import residual
from forms.gas import Gas
from forms.loads import FollowerPressure
from forms.material import NeoHookean
from geometry.imperfection import perturb_mesh
from geometry.layered_shell import LAYERED_MESH_SIZE, automatic_layers, build_layered_shell
from geometry.shell import build_shell
from workbench.fem import compat, effects
from workbench.solvers import mixed
from workbench.post import plots
from workbench.solvers.volume_control import VolumeControlSolver
from workbench.fem.coupling import GlobalCoupling
from workbench.solvers.continuation import Step, step_load
from workbench.fem.discretisation import Discretisation, discretise
from workbench.fem.fields import FieldWriter
from workbench.solvers.newton import LinearSolver, NewtonSettings, NewtonSolver, Timings
from workbench.core.outputs import Log, RunOutput
from workbench.fem.measures import Measures
from workbench.references import radial
from workbench.core.scene import Scene
from workbench.core import schema
from workbench.core.ladder import H, P1_STRAIGHT, P2_CURVED, P2_STRAIGHT, Family, Ladder, vary
from workbench.studies import pressure_volume
from workbench.studies.base import Study, study_summary

RESULT_KEYS = ("inner_radial_displacement", "outer_radial_displacement")


def newton_settings(scene: Scene) -> NewtonSettings:
    """The scene's [solver] section as Newton settings."""
    s = scene.solver
    return NewtonSettings(
        rtol=s.rtol,
        atol=s.atol,
        max_iterations=s.max_iterations,
        line_search=s.line_search,
        linear_solver=LinearSolver(s.linear_solver, ordering=s.mumps_ordering),
        refactor_every=s.refactor_every,
        quadrature_degree=s.quadrature_degree,
    )


def mesh_scene(scene: Scene, comm):
    """The scene's shell mesh, lengths in units of R_I."""
    g = scene.geometry
    mesh_size = g.mesh_size / g.inner_radius if g.mesh_size else None
    layers = g.thickness_layers or automatic_layers(scene.outer_ratio, mesh_size)
    if layers:
        shell = build_layered_shell(comm, scene.outer_ratio, sector=g.sector, layers=layers,
                                    mesh_size=mesh_size or LAYERED_MESH_SIZE, geometric_order=g.geometric_order)
    else:
        shell = build_shell(comm, scene.outer_ratio, sector=g.sector, mesh_size=mesh_size, geometric_order=g.geometric_order)
    if g.imperfection:
        perturb_mesh(shell.mesh, g.imperfection * (scene.outer_ratio - 1.0), g.imperfection_degree)
    return shell


@dataclass
class InflationProblem:
    """A discretised shell under a follower inner pressure, ready to ramp."""

    scene: Scene
    disc: Discretisation
    material: NeoHookean
    pressure: object  # dolfinx Constant: inner p/mu currently applied
    outer_pressure: object | None  # dolfinx Constant: outer p/mu, or None when the scene declares none
    solver: NewtonSolver
    timings: Timings
    mesh_seconds: float
    steps: list[Step] = field(default_factory=list)
    effects: tuple = ()  # the scene's static effect terms (workbench.fem.effects), built once
    coupling: GlobalCoupling | None = None  # the volume-coupled terms among them (gas)
    pressure_field: mixed.PressureField | None = None  # the pressure unknown of the mixed formulation, if chosen

    @property
    def formulation(self) -> str:
        """``mixed`` (displacement and pressure, workbench.solvers.mixed) or ``displacement``."""
        return "mixed" if self.pressure_field else "displacement"

    def ramp(self, log: Log, on_step: Callable[[Step], None] = lambda step: None) -> list[Step]:
        """Step the pressure to the scene's value (raises LoadSteppingError if it cannot)."""
        target = self.scene.pressure_ratio
        outer_target = self.scene.load.outer_pressure / self.scene.material.shear_modulus

        effect_targets = [(constant, float(constant.value)) for constant in effects.magnitudes(self.effects)]

        def set_load(factor: float) -> None:
            self.pressure.value = factor * target
            if self.outer_pressure is not None:
                self.outer_pressure.value = factor * outer_target
            for constant, full in effect_targets:
                constant.value = factor * full

        def report(step: Step) -> None:
            log_step(log, step)
            on_step(step)

        self.steps = step_load(
            self.solver,
            set_load,
            steps=self.scene.study.load_steps,
            max_cutbacks=self.scene.study.max_cutbacks,
            on_step=report,
            describe=lambda lam: f"load factor {lam:.6g} (inner p/mu = {lam * target:.6g}, outer {lam * outer_target:.6g})",
            hint=self.limit_hint(),
        )
        return self.steps

    def limit_hint(self) -> str:
        """What a failed ramp says about the limit point: how close the target is to the 1D limit pressure."""
        if self.scene.effects_active:
            return "near the limit pressure of the shell pressure control has no solution"
        p_max, stretch = radial.limit_pressure(self.scene.outer_ratio, self.scene.material.poisson_ratio)
        share = self.scene.pressure_ratio / p_max
        if share < 0.9:
            return f"the target p/mu is {share:.0%} of the limit pressure p_max/mu = {p_max:.4g}"
        return (f"the target p/mu = {self.scene.pressure_ratio:.4g} is {share:.1%} of the limit pressure p_max/mu = "
                f"{p_max:.6g} (1D, at inner stretch {stretch:.3f}): near the limit point pressure control loses its "
                f"solution (the tangent becomes singular), so the limit was probably reached; {past_the_limit(self.scene, stretch)}")

    @property
    def terms(self) -> tuple:
        """The declared terms of the static residual: energy, inner pressure, outer pressure if any, effects."""
        terms = (self.material, FollowerPressure("inner", self.pressure))
        terms += (FollowerPressure("outer", self.outer_pressure),) if self.outer_pressure is not None else ()
        return terms + self.effects


def log_step(log: Log, step: Step) -> None:
    """One progress line for a converged load step."""
    rep = step.report
    log(f"  load factor {step.load_factor:.4g}: {rep.iterations} Newton iterations, "
        f"|R| = {rep.residual_norm:.2e}, min det F = {rep.min_det_F:.4f}, {rep.seconds:.2f} s")


def log_mesh(log: Log, shell, seconds: float) -> None:
    """One line describing a mesh: sector, cells, size, elements through the thickness, quality."""
    r = shell.report
    log(f"mesh: {r.sector}, {r.cells} cells of order {r.geometric_order}, h = {r.mesh_size:.3g} R_I, "
        f"{r.elements_through_thickness:.2f} elements through the thickness, "
        f"min quality {r.min_quality:.2f} ({seconds:.1f} s)")


def setup(scene: Scene, comm, log: Log) -> InflationProblem:
    """Mesh, discretise and compile the inflation problem of ``scene``."""
    start = time.perf_counter()
    shell = mesh_scene(scene, comm)
    mesh_seconds = time.perf_counter() - start
    log_mesh(log, shell, mesh_seconds)
    disc = discretise(shell, scene.solver.element_degree, scene.solver.quadrature_degree)
    pressure_field = mixed.pressure_field(shell.mesh) if mixed.formulation(scene) == "mixed" else None
    material = mixed.material(scene.material.beta, pressure_field) if pressure_field else NeoHookean(scene.material.beta)
    pressure = compat.constant(shell.mesh, 0.0)
    outer = compat.constant(shell.mesh, 0.0) if scene.load.outer_pressure else None
    timings = Timings()
    problem = InflationProblem(scene, disc, material, pressure, outer, None, timings, mesh_seconds,
                               effects=effects.static_terms(scene, disc), pressure_field=pressure_field)
    coupling = GlobalCoupling(problem.terms, disc)
    if pressure_field is not None:  # bare shell, pressure control (validate)
        problem.solver = mixed.MixedNewtonSolver(mixed.block_forms(problem.terms, disc.ctx, material), disc.u,
                                                 pressure_field, disc.bcs, newton_settings(scene), timings)
    elif scene.study.control == "volume":  # no effects (validate): the pressure is the extra unknown
        problem.solver = VolumeControlSolver(residual(problem.terms, disc.ctx), disc.u, pressure, disc,
                                             newton_settings(scene), timings)
    else:
        problem.solver = NewtonSolver(residual(problem.terms, disc.ctx), disc.u, disc.bcs, newton_settings(scene),
                                      timings, coupling=coupling or None)
    problem.coupling = coupling
    log(f"{problem.formulation} formulation" + (f" ({pressure_field.element} pressure, {pressure_field.dofs} dofs)" if pressure_field else "")
        + f": P{disc.degree}: {disc.dofs} dofs, quadrature degree {disc.quadrature_degree}, {comm.size} rank(s), "
        f"forms compiled in {timings.compile:.1f} s")
    return problem


def validate(scene: Scene) -> None:
    """Cheap physical checks before any output: inner pressure only, below the limit pressure (or volume control)."""
    require_inner_pressure_only(scene)
    if scene.study.control == "volume" and mixed.formulation(scene) == "mixed":
        raise ValueError(f"{scene.source}: solver.formulation: volume control has no mixed displacement-pressure form "
                         f"(resolved from material.poisson_ratio = {scene.material.poisson_ratio}); set "
                         f"solver.formulation = \"displacement\" or use pressure control")
    if scene.study.control == "volume":
        require_volume_control_scope(scene)
    else:
        check_below_limit(scene)


def require_volume_control_scope(scene: Scene) -> None:
    """Volume control makes the inner pressure an unknown; it traces the bare shell (no effects)."""
    if scene.load.inner_pressure:
        raise ValueError("load.inner_pressure: under study.control = \"volume\" the inner pressure is solved for "
                         "(the cavity volume is prescribed by study.target_stretch); set it to 0")
    if scene.solver.linear_solver not in ("mumps", "superlu_dist"):
        raise ValueError(f"solver.linear_solver: volume control factorises the bordered (indefinite) matrix of the "
                         f"displacement and the pressure; use \"mumps\" or \"superlu_dist\", not {scene.solver.linear_solver!r}")
    if scene.effects_active:
        raise ValueError(f"{', '.join(f'[{n}]' for n in scene.effects_active)}: study.control = \"volume\" traces the "
                         f"bare shell's pressure-volume curve (its 1D reference has no effects); remove the table or "
                         f"use pressure control")


def require_inner_pressure_only(scene: Scene) -> None:
    """The inflation and collapse references (2.117, 2.98-2.100, det M) know an inner pressure only."""
    if scene.load.outer_pressure:
        raise ValueError(f"load.outer_pressure: the {scene.study.type} study compares with references for an inner "
                         f"pressure only; an outer pressure is for study.type = \"buckling\" or \"modes\"")


def check_below_limit(scene: Scene) -> tuple[float, float]:
    """(p_max/mu, inner stretch there) from 1D; refuse a pressure-controlled load above it."""
    p_max, stretch = radial.limit_pressure(scene.outer_ratio, scene.material.poisson_ratio)
    if scene.pressure_ratio >= p_max:
        raise ValueError(
            f"load.inner_pressure: p/mu = {scene.pressure_ratio:.4g} is at or above the limit pressure "
            f"p_max/mu = {p_max:.4g} of this shell (reached at inner stretch {stretch:.3f}); under pressure "
            f"control no equilibrium exists past it. Lower the pressure below {p_max * scene.material.shear_modulus:.4g} Pa, "
            f"or {past_the_limit(scene, stretch)}"
        )
    return p_max, stretch


def past_the_limit(scene: Scene, stretch: float) -> str:
    """How to follow the shell past its limit point: the inflation study under volume control."""
    how = (f"study.type = \"inflation\" with study.control = \"volume\", study.target_stretch > {stretch:.3f} (the inner "
           f"stretch to reach) and load.inner_pressure = 0, as in runs/limit_point.toml")
    if scene.study.type == "inflation":
        return f"to go past the limit point use volume control: {how}"
    return f"to trace the states past the limit point run {how} (the {scene.study.type} study starts from a pressure-controlled equilibrium)"


def references(scene: Scene) -> tuple[radial.RadialState | None, radial.RadialState]:
    """The linear (2.117-2.119) and nonlinear 1D (2.98-2.100) solutions of the scene's load.

    With effects the 1D solution carries them (gas, ambient pressure, Laplace
    pressures) and there is no linear one (None)."""
    args = (scene.pressure_ratio, scene.outer_ratio, scene.material.poisson_ratio)
    if not scene.effects_active:
        return radial.linear_inflation(*args), radial.nonlinear_inflation(*args)
    mu, R_I = scene.material.shear_modulus, scene.geometry.inner_radius
    tension = scene.surface_tension
    return None, radial.bubble_equilibrium(
        *args,
        gas_pressure=effects.gas_pressure(scene) / mu if scene.gas else 0.0,
        kappa=scene.gas.polytropic_index if scene.gas else 1.0,
        ambient=scene.ambient.pressure / mu if scene.ambient else 0.0,
        inner_tension=tension.inner / (mu * R_I) if tension else 0.0,
        outer_tension=tension.outer / (mu * R_I) if tension else 0.0,
    )


def effect_results(problem: InflationProblem, scene: Scene) -> dict:
    """The volume-coupled effects' state at the current solution: gas pressure and cavity volume, in SI."""
    values = problem.coupling.update()
    out = {}
    for term in problem.coupling.terms:
        if isinstance(term, Gas):
            out["gas_pressure_pa"] = term.pressure_at(values["cavity_volume"]) * scene.material.shear_modulus
            out["cavity_volume_m3"] = values["cavity_volume"] * scene.geometry.inner_radius ** 3
    return out


def _radial_results(state: radial.RadialState) -> dict:
    return {"inner_radial_displacement": state.inner_displacement, "outer_radial_displacement": state.outer_displacement}


def relative_errors(results: dict, reference: dict) -> dict:
    return {key: abs(results[key] - reference[key]) / abs(reference[key]) for key in RESULT_KEYS}


def run(scene: Scene, out: RunOutput) -> dict:
    """The inflation study; returns the study's part of summary.json."""
    comm, log = out.comm, out.log
    if scene.study.control == "volume":
        return pressure_volume.run(scene, out, setup(scene, comm, log))
    p_max, limit_stretch = check_below_limit(scene)
    linear_state, nonlinear_state = references(scene)
    refs = {"radial_1d": _radial_results(nonlinear_state)}
    if linear_state is not None:
        refs["linear"] = _radial_results(linear_state)
    problem = setup(scene, comm, log)
    measures = Measures(problem.disc)
    history = out.history()
    mass_kg = scene.material.density * scene.geometry.inner_radius ** 3 * measures.reference_shell_volume * problem.disc.sector_copies

    def record(step: Step) -> None:
        m = measures.evaluate()
        history.append({
            "step": len(history.rows) + 1,
            "pressure_ratio": step.load_factor * scene.pressure_ratio,
            "pressure_pa": step.load_factor * scene.load.inner_pressure,
            **m.as_dict(),
            # mass = mean current density (rho_0 V_0 / int J dV) x current volume bounded by the deformed faces
            "shell_mass_kg": mass_kg * m.shell_volume_ratio_boundary / m.shell_volume_ratio,
            "newton_iterations": step.report.iterations,
            "cutbacks": step.cutbacks,
        })

    problem.ramp(log, record)
    final = measures.evaluate()
    results = {
        "pressure_ratio": scene.pressure_ratio,
        **{key: getattr(final, key) for key in RESULT_KEYS},
        "inner_spread": final.inner_spread,
        "outer_spread": final.outer_spread,
        "cavity_volume_ratio": final.cavity_volume_ratio,
        "inner_radial_displacement_m": final.inner_radial_displacement * scene.geometry.inner_radius,
        "outer_radial_displacement_m": final.outer_radial_displacement * scene.geometry.inner_radius,
        "shell_mass_kg": history.rows[-1]["shell_mass_kg"],
        "limit_pressure_ratio_1d": p_max,
        "limit_inner_stretch_1d": limit_stretch,
    }
    if problem.coupling:
        results.update(effect_results(problem, scene))
    errors = {name: relative_errors(results, ref) for name, ref in refs.items()}
    log(f"inner displacement (r - R)/R_I = {results['inner_radial_displacement']:.6g}: " + ", ".join(
        f"{name} {refs[name]['inner_radial_displacement']:.6g} (error {errors[name]['inner_radial_displacement']:.2e})" for name in refs))
    files = []
    if scene.output.fields or scene.output.plots:
        writer = FieldWriter(problem.disc, problem.material, out.directory)
        functions = writer.functions()
    if scene.output.fields:
        files += writer.write(0.0, functions)
    if scene.output.plots:
        profile = plots.gather_profile(functions, comm)
        if comm.rank == 0:
            files += plots.inflation_plots(out.directory, scene, history, profile, linear_state, nonlinear_state)
    return study_summary(problem, results, refs, errors, files, terms=problem.terms)


STUDY = Study(
    name="inflation", models=("neo-hookean",), effects=("ambient", "gas", "surface_tension"), mixed=True,
    exact_reference="radial_1d", target_error=1e-3, validate=validate, run=run, plots=plots.inflation_plots,
    fields=(
        schema.field("study.control", ("pressure", "volume"), "", "pressure",
                     doc="inflation: `pressure` ramps `load.inner_pressure` (no equilibrium past the limit pressure); "
                         "`volume` prescribes the cavity volume, the pressure an unknown, and traces the "
                         "pressure-volume curve through the limit point"),
        schema.field("study.target_stretch", float, "1", schema.REQUIRED, schema.gt(1), schema.le(10),
                     doc="volume control: the inner stretch (V/V_0)^(1/3) of the cavity to reach, in "
                         "`study.load_steps` equal stretch steps; the limit point is then refined",
                     when=("study.control", ("volume",))),
    ),
    ladder=Ladder(
        "inner_radial_displacement", "inner displacement (r - R)/R_I", ("radial_1d", "inner_radial_displacement"),
        "the independent 1D nonlinear radial solution (scipy, 2.98-2.100)",
        (Family("P1, straight cells", "h", vary(H, (0.15, 0.1, 0.07), **P1_STRAIGHT)),
         Family("P2, straight cells", "h", vary(H, (0.3, 0.15, 0.1), **P2_STRAIGHT)),
         Family("P2, curved, full shell", "h", vary(H, (0.3, 0.15), **P2_CURVED, **{"geometry.sector": "full"})),
         Family("P2, curved cells", "h", vary(H, (0.3, 0.15, 0.1, 0.08, 0.06), **P2_CURVED)))))
