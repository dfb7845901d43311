"""The shell problem every mesh study solves: mesh, space, declared terms, load Constants, measures, solver.

``build`` meshes the scene's shell (closed: octant or full, tetrahedra or
radially layered hexahedra, optionally perturbed; open: the quarter with
its rim, ``workbench.fem.open_shell``), makes the displacement space (and
the pressure of the mixed formulation when nu asks for it), the terms the
scene declares (energy, inner and outer follower pressure, the static
effects, the rim load), the load parameters as dolfinx Constants at zero,
and the Newton solver (pressure or volume control). ``ShellProblem.ramp``
steps every load from zero to the scene's value by ``set_load``. The
static, modal, dynamic and open-shell studies start from it.

Units: lengths over R_I, stresses over mu.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

from forms import residual
from forms.loads import FollowerPressure
from forms.material import NeoHookean
from geometry.imperfection import perturb_mesh
from geometry.layered_shell import LAYERED_MESH_SIZE, automatic_layers, build_layered_shell
from geometry.open_shell import build_open_shell
from geometry.shell import ShellMesh, build_shell
from workbench.core.model import Model, Numerics, ShellGeometry
from workbench.core.outputs import Log
from workbench.fem import compat, effects
from workbench.fem.coupling import GlobalCoupling
from workbench.fem.discretisation import Discretisation, discretise
from workbench.fem.measures import Measures
from workbench.fem.open_shell import OpenShellMeasures, Rim, build_rim
from workbench.solvers import mixed
from workbench.solvers.continuation import Step, step_load
from workbench.solvers.dynamics import DynamicsSettings
from workbench.solvers.newton import LinearSolver, NewtonSettings, NewtonSolver, Timings
from workbench.solvers.volume_control import VolumeControlSolver

#: What a failed ramp of an open shell suggests.
OPEN_SHELL_HINT = "a thin open shell under a large rim tension may fold near the rim; refine it there (geometry.rim_refinement)"


def newton_settings(numerics: Numerics) -> NewtonSettings:
    """The Newton solver settings of the model's numerics (static solves)."""
    return NewtonSettings(
        rtol=numerics.rtol,
        atol=numerics.atol,
        max_iterations=numerics.max_iterations,
        line_search=numerics.line_search,
        linear_solver=LinearSolver(numerics.linear_solver, ordering=numerics.mumps_ordering),
        refactor_every=numerics.refactor_every,
        quadrature_degree=numerics.quadrature_degree,
    )


def dynamics_settings(numerics: Numerics, dt: float, end: float) -> DynamicsSettings:
    """The time-integration settings (generalised-alpha, step control, Newton) for a step dt and end time."""
    time = numerics.time
    return DynamicsSettings(
        time_step=dt,
        end_time=end,
        rho_inf=time.rho_inf,
        adaptive=time.adaptive,
        tolerance=time.tolerance,
        refactor_every=time.refactor_every,
        step_tolerance=time.step_tolerance,
        newton=newton_settings(numerics),
    )


def mesh_shell(geometry: ShellGeometry, comm) -> ShellMesh:
    """The shell mesh (closed, or the open quarter), lengths in units of R_I."""
    g = geometry
    if g.sector == "open-quarter":
        return build_open_shell(comm, g.outer_ratio, g.rim_angle, support_angle=g.support_angle,
                                mesh_size=g.mesh_size, rim_refinement=g.rim_refinement, geometric_order=g.geometric_order)
    layers = g.thickness_layers or automatic_layers(g.outer_ratio, g.mesh_size)
    if layers:
        shell = build_layered_shell(comm, g.outer_ratio, sector=g.sector, layers=layers,
                                    mesh_size=g.mesh_size or LAYERED_MESH_SIZE, geometric_order=g.geometric_order)
    else:
        shell = build_shell(comm, g.outer_ratio, sector=g.sector, mesh_size=g.mesh_size, geometric_order=g.geometric_order)
    if g.imperfection:
        perturb_mesh(shell.mesh, g.imperfection * g.thickness, g.imperfection_degree)
    return shell


def log_mesh(log: Log, shell: ShellMesh, seconds: float) -> None:
    """One line describing a mesh: sector, cells, size, elements through the thickness, quality."""
    r = shell.report
    log(f"mesh: {r.sector}, {r.cells} cells of order {r.geometric_order}, h = {r.mesh_size:.3g} R_I, "
        f"{r.elements_through_thickness:.2f} elements through the thickness, "
        f"min quality {r.min_quality:.2f} ({seconds:.1f} s)")


def log_step(log: Log, step: Step) -> None:
    """One progress line for a converged load step."""
    rep = step.report
    log(f"  load factor {step.load_factor:.4g}: {rep.iterations} Newton iterations, "
        f"|R| = {rep.residual_norm:.2e}, min det F = {rep.min_det_F:.4f}, {rep.seconds:.2f} s")


@dataclass
class ShellProblem:
    """A discretised shell with its declared terms and load Constants (at zero), ready to ramp."""

    disc: Discretisation
    material: object  # forms.material.NeoHookean, or the mixed form's MixedNeoHookean
    pressure: object  # dolfinx Constant: inner p/mu currently applied
    outer_pressure: object | None  # dolfinx Constant: outer p/mu, or None when the scene declares none
    pressure_ratio: float  # inner p/mu at full load
    outer_pressure_ratio: float  # outer p/mu at full load
    load_steps: int
    max_cutbacks: int
    timings: Timings
    mesh_seconds: float
    effects: tuple = ()  # the static effect terms (workbench.fem.effects), built once
    pressure_field: mixed.PressureField | None = None  # the pressure unknown of the mixed formulation, if chosen
    rim: Rim | None = None  # an open shell's rim load and support
    solver: object = None  # NewtonSolver, MixedNewtonSolver or VolumeControlSolver
    coupling: GlobalCoupling | None = None  # the volume-coupled terms among the effects (gas)
    steps: list[Step] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._effect_targets = [(constant, float(constant.value)) for constant in effects.magnitudes(self.effects)]

    @property
    def formulation(self) -> str:
        """``mixed`` (displacement and pressure, workbench.solvers.mixed) or ``displacement``."""
        return "mixed" if self.pressure_field else "displacement"

    @property
    def terms(self) -> tuple:
        """The declared terms of the static residual: energy, inner pressure, outer pressure, effects, rim load."""
        terms = (self.material, FollowerPressure("inner", self.pressure))
        terms += (FollowerPressure("outer", self.outer_pressure),) if self.outer_pressure is not None else ()
        return terms + self.effects + (self.rim.terms if self.rim else ())

    @cached_property
    def measures(self) -> Measures | OpenShellMeasures:
        """The shell's measures (compiled on first use): a closed shell's, or the open shell's with its rim's."""
        if self.rim is None:
            return Measures(self.disc, self.material)
        return OpenShellMeasures(self.disc, self.material, residual(self.terms, self.disc.ctx), self.rim)

    def set_load(self, factor: float) -> None:
        """Every declared load at ``factor`` of its full value."""
        self.pressure.value = factor * self.pressure_ratio
        if self.outer_pressure is not None:
            self.outer_pressure.value = factor * self.outer_pressure_ratio
        for constant, full in self._effect_targets:
            constant.value = factor * full
        if self.rim is not None:
            self.rim.set_load(factor, factor * self.pressure_ratio)

    def describe(self, factor: float) -> str:
        """A load factor as a failure message states it."""
        if self.rim is not None:
            return f"load factor {factor:.6g}"
        return (f"load factor {factor:.6g} (inner p/mu = {factor * self.pressure_ratio:.6g}, outer "
                f"{factor * self.outer_pressure_ratio:.6g})")

    def ramp(self, log: Log, on_step: Callable[[Step], None] = lambda step: None, hint: str = "") -> list[Step]:
        """Step the loads to the scene's values (raises LoadSteppingError, with ``hint``, if it cannot)."""
        def report(step: Step) -> None:
            log_step(log, step)
            on_step(step)

        with self.timings.phase("load"):
            self.steps = step_load(self.solver, self.set_load, steps=self.load_steps, max_cutbacks=self.max_cutbacks,
                                   on_step=report, describe=self.describe,
                                   hint=hint or (OPEN_SHELL_HINT if self.rim is not None else ""))
        return self.steps


def build(model: Model, comm, log: Log) -> ShellProblem:
    """Mesh, discretise and compile the shell problem of ``model``.

    Under volume control (``model.loads.control``) the inner pressure is an unknown and the cavity volume
    is prescribed (workbench.solvers.volume_control; the bare closed shell)."""
    start = time.perf_counter()
    shell = mesh_shell(model.geometry, comm)
    mesh_seconds = time.perf_counter() - start
    log_mesh(log, shell, mesh_seconds)
    numerics, loads = model.numerics, model.loads
    disc = discretise(shell, numerics.element_degree, numerics.quadrature_degree)
    pressure_field = mixed.pressure_field(shell.mesh) if model.material.formulation == "mixed" else None
    beta = model.material.beta
    material = mixed.material(beta, pressure_field) if pressure_field else NeoHookean(beta)
    pressure = compat.constant(shell.mesh, 0.0)
    outer = compat.constant(shell.mesh, 0.0) if loads.outer_pressure else None
    rim = None
    if shell.sector == "open-quarter":
        rim = build_rim(disc, loads.rim_mode, support=loads.support, support_angle=model.geometry.support_angle,
                        tension_ratio=loads.rim_traction, closing_angle=loads.rim_closing_angle,
                        poisson_ratio=model.material.poisson_ratio)
    problem = ShellProblem(disc, material, pressure, outer, loads.inner_pressure, loads.outer_pressure,
                           numerics.load_steps, numerics.max_cutbacks, Timings(), mesh_seconds,
                           effects=effects.static_terms(model.effects, disc), pressure_field=pressure_field, rim=rim)
    problem.coupling = GlobalCoupling(problem.terms, disc)
    problem.solver = _solver(problem, newton_settings(numerics), loads.control == "volume")
    what = f", {rim.description}" if rim else ""
    pressure_space = f" ({pressure_field.element} pressure, {pressure_field.dofs} dofs)" if pressure_field else ""
    log(f"{problem.formulation} formulation{pressure_space}: P{disc.degree}: {disc.dofs} dofs, quadrature degree "
        f"{disc.quadrature_degree}{what}, {comm.size} rank(s), forms compiled in {problem.timings.compile:.1f} s")
    return problem


def _solver(problem: ShellProblem, settings: NewtonSettings, volume_control: bool):
    """The Newton solver of the problem's terms: mixed block, volume-controlled or plain (with the coupled terms)."""
    disc, timings = problem.disc, problem.timings
    if problem.pressure_field is not None:  # bare shell, pressure control (the studies' scope checks)
        return mixed.MixedNewtonSolver(mixed.block_forms(problem.terms, disc.ctx, problem.material), disc.u,
                                       problem.pressure_field, disc.bcs, settings, timings)
    if volume_control:  # no effects (the inflation study's checks): the pressure is the extra unknown
        return VolumeControlSolver(residual(problem.terms, disc.ctx), disc.u, problem.pressure, disc, settings, timings)
    return NewtonSolver(residual(problem.terms, disc.ctx), disc.u, disc.bcs, settings, timings,
                        coupling=problem.coupling or None)
