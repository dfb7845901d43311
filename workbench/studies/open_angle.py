"""The open-angle problem (thesis chapter 3): a shell with its south cap removed, loaded at the rim.

The reference shell is 1 <= R <= Y_O, Theta <= Theta_op (``geometry.rim_angle``);
a quarter is meshed (``geometry/open_shell.py``). Two rim loads:

- ``traction``: the thesis's condition (3.70), a normal Cauchy tension
  tau_thth = p_hat mu on the deformed rim, faces radially traction free (3.71)
  (plus ``load.inner_pressure`` if declared). Its axial resultant is not zero,
  so a support must be declared (``load.support``); without one the study
  refuses before any meshing, since no static equilibrium exists.
- ``displacement``: rim displacement control; every rim node is turned in its
  meridian plane to Theta_op + ``load.rim_closing_angle`` at its reference
  radius (the thesis's theta = theta(Theta) imposed at the rim), faces
  traction free; the reaction's meridional force over the deformed rim area
  is the hoop stress that holds the rim there. The rim holds the shell, so
  no support is needed; the work of the reaction must equal the strain energy.
- ``self-equilibrated``: the inner pressure plus the nominal traction P N the
  removed cap carried in the inflated full shell, from the 1D nonlinear
  solution (2.98)-(2.100) at every load step. The open shell must then
  reproduce the full-shell inflation (``error.full_shell``); only the axial
  translation is left, a gauge: the north pole's u_z is held at its full-shell
  value (so the centre stays at the origin and theta(Theta) is meaningful),
  and its reaction is reported (~0).

Loads are ramped by SNES Newton solves with cutback (``workbench/solvers/continuation.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import ufl
from mpi4py import MPI

from forms import residual
from forms.loads import FollowerPressure
from forms.material import NeoHookean
from forms.rim import RimNominalTraction, RimTension
from geometry.open_shell import build_open_shell
from workbench.fem import compat
from workbench.post import plots
from workbench.solvers.continuation import Step, step_load
from workbench.fem.discretisation import Discretisation, axial_support, discretise
from workbench.fem.open_shell_fields import COLUMNS, OpenShellFields, polar_angle
from workbench.solvers.newton import NewtonSolver, Timings
from workbench.core.outputs import Log, RunOutput, write_atomic
from workbench.references import open_linear, radial
from workbench.core.scene import Scene
from workbench.studies import inflation
from workbench.studies.base import Study, study_summary

#: Relative size below which the declared loads' axial resultant counts as zero.
ZERO_RESULTANT = 1e-9


def rim_tension_ratio(scene: Scene) -> float:
    """p_hat of (3.70): the rim's Cauchy tension over mu."""
    return scene.load.rim_traction / scene.material.shear_modulus


def axial_resultant(scene: Scene) -> dict:
    """Axial force of the declared loads on the whole shell, units of mu R_I^2, closed form.

    Rim tension t on the reference rim (area pi (Y_O^2 - 1) sin Theta_op),
    along e_Theta whose z part is -sin Theta_op: -pi t (Y_O^2 - 1) sin^2.
    Inner pressure p on the open inner face: +pi p sin^2 (reference area; the
    current area for the self-equilibrated state, y(1)^2 times it). The
    self-equilibrated rim carries -2 pi sin^2 int_1^Y_O R P_t dR, which the
    1D equilibrium d(R^2 P_r)/dR = 2 R P_t makes exactly minus the pressure's.
    """
    sin2 = math.sin(scene.geometry.rim_angle) ** 2
    p_hat = scene.pressure_ratio
    if scene.load.rim_mode == "displacement":  # the held rim reacts to whatever else is applied
        return {"rim": 0.0, "inner_pressure": math.pi * p_hat * sin2, "total": 0.0}
    if scene.load.rim_mode == "traction":
        rim = -math.pi * rim_tension_ratio(scene) * (scene.outer_ratio ** 2 - 1.0) * sin2
        pressure = math.pi * p_hat * sin2
    else:
        state = radial.nonlinear_inflation(p_hat, scene.outer_ratio, scene.material.poisson_ratio, n=2001)
        rim = -2.0 * math.pi * sin2 * float(np.trapz(state.Y * state.nominal_hoop, state.Y))
        pressure = math.pi * p_hat * state.y[0] ** 2 * sin2
    return {"rim": rim, "inner_pressure": pressure, "total": rim + pressure}


def needs_support(resultant: dict) -> bool:
    """Whether the resultant is nonzero relative to the loads that make it."""
    return abs(resultant["total"]) > ZERO_RESULTANT * (abs(resultant["rim"]) + abs(resultant["inner_pressure"]))


def validate(scene: Scene) -> None:
    """Refuse what has no static solution (a net axial force without support) before any meshing."""
    load = scene.load
    if load.outer_pressure:
        raise ValueError("load.outer_pressure: the open-angle study loads the rim and the inner face only; remove it")
    if load.rim_mode != "displacement" and load.rim_closing_angle:
        raise ValueError("load.rim_closing_angle: applies to rim_mode = \"displacement\" only; remove it")
    if load.rim_mode == "displacement":
        for key in ("inner_pressure", "rim_traction"):
            if getattr(load, key):
                raise ValueError(f"load.{key}: rim displacement control is for traction-free faces (its reaction's "
                                 f"work is checked against the strain energy); set it to 0")
        if load.support != "none":
            raise ValueError("load.support: under rim displacement control the rim holds the shell; set it to \"none\"")
        return
    if load.rim_mode == "self-equilibrated":
        if load.rim_traction:
            raise ValueError("load.rim_traction: the self-equilibrated rim carries the removed cap's traction from the "
                             "1D full-shell solution at load.inner_pressure; remove load.rim_traction or use rim_mode = \"traction\"")
        if load.support != "none":
            raise ValueError("load.support: a self-equilibrated open shell needs no support (its axial translation is "
                             "fixed at the north pole without load); a support patch would carry load; set it to \"none\"")
        inflation.check_below_limit(scene)
        return
    resultant = axial_resultant(scene)
    if load.support == "none" and needs_support(resultant):
        F = resultant["total"]
        newtons = F * scene.material.shear_modulus * scene.geometry.inner_radius ** 2
        raise ValueError(
            f"load.support: no static equilibrium exists: the declared loads have a net axial force "
            f"F_z = {F:.4g} mu R_I^2 ({newtons:.3g} N) on the shell (rim tension {resultant['rim']:.4g}, inner "
            f"pressure {resultant['inner_pressure']:.4g}), and an unsupported body under a net force accelerates "
            f"instead of coming to rest. Remedies: declare a support (load.support = \"pole-patch\"), load the "
            f"rim with the traction the removed cap carried (load.rim_mode = \"self-equilibrated\"), or prescribe "
            f"the rim's closing angle and read the hoop stress as its reaction (load.rim_mode = \"displacement\")")


def mesh_scene(scene: Scene, comm):
    """The scene's quarter open shell, lengths in units of R_I."""
    g = scene.geometry
    return build_open_shell(comm, scene.outer_ratio, g.rim_angle, support_angle=g.support_angle,
                            mesh_size=g.mesh_size / g.inner_radius if g.mesh_size else None,
                            rim_refinement=g.rim_refinement, geometric_order=g.geometric_order)


@dataclass
class OpenShellProblem:
    """A discretised open shell with its rim load and axial support, ready to ramp."""

    scene: Scene
    disc: Discretisation
    material: NeoHookean
    pressure: object  # dolfinx Constant: inner p/mu currently applied
    tension: object | None  # dolfinx Constant: rim tension / mu (traction mode)
    hoop: object | None  # dolfinx Function: nominal hoop stress of the 1D state on the rim (self-equilibrated)
    support_dofs: np.ndarray
    support_bc: object | None  # the axial support or gauge condition (in disc.bcs), None under rim displacement control
    pole_displacement: object  # dolfinx Constant: the gauge value of u_z at the north pole
    rim_motion: object | None  # dolfinx Function: the prescribed rim displacement (displacement mode)
    solver: NewtonSolver | None
    timings: Timings
    mesh_seconds: float
    steps: list[Step] = field(default_factory=list)

    @property
    def terms(self) -> tuple:
        """The declared terms: energy, inner pressure, and the rim load of the scene's rim_mode."""
        terms = (self.material, FollowerPressure("inner", self.pressure))
        if self.tension is not None:
            return terms + (RimTension(self.tension),)
        return terms + ((RimNominalTraction(self.hoop),) if self.hoop is not None else ())

    def set_load(self, factor: float) -> None:
        """Apply ``factor`` times the scene's loads (self-equilibrated: the 1D cut traction at that pressure)."""
        p_hat = factor * self.scene.pressure_ratio
        self.pressure.value = p_hat
        if self.tension is not None:
            self.tension.value = factor * rim_tension_ratio(self.scene)
            return
        if self.rim_motion is not None:
            self.rim_motion.interpolate(lambda x: turned(x, factor * self.scene.load.rim_closing_angle) - x)
            return
        state = radial.nonlinear_inflation(p_hat, self.scene.outer_ratio, self.scene.material.poisson_ratio, n=2001)
        self.hoop.interpolate(lambda x: np.interp(np.linalg.norm(x, axis=0), state.Y, state.nominal_hoop))
        self.pole_displacement.value = state.inner_displacement

    def ramp(self, log: Log, on_step) -> list[Step]:
        """Step the loads to the scene's values (raises LoadSteppingError if it cannot)."""
        def report(step: Step) -> None:
            inflation.log_step(log, step)
            on_step(step)

        self.steps = step_load(self.solver, self.set_load, steps=self.scene.study.load_steps,
                               max_cutbacks=self.scene.study.max_cutbacks, on_step=report,
                               hint="a thin open shell under a large rim tension may fold near the rim; refine it there (geometry.rim_refinement)")
        return self.steps


def turned(x: np.ndarray, angle: float) -> np.ndarray:
    """Points x (3, n) turned by ``angle`` (rad) in their meridian planes, toward the south pole, at the same radius."""
    radius = np.linalg.norm(x, axis=0)
    rho = np.hypot(x[0], x[1])
    theta = np.arctan2(rho, x[2]) + angle
    phi = np.arctan2(x[1], x[0])
    return radius * np.vstack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


def setup(scene: Scene, comm, log: Log) -> OpenShellProblem:
    """Mesh, discretise and compile the open-angle problem of ``scene``."""
    start = time.perf_counter()
    shell = mesh_scene(scene, comm)
    mesh_seconds = time.perf_counter() - start
    inflation.log_mesh(log, shell, mesh_seconds)
    disc = discretise(shell, scene.solver.element_degree, scene.solver.quadrature_degree)
    mode = scene.load.rim_mode
    supported = scene.load.support == "pole-patch"
    pole = compat.constant(shell.mesh, 0.0)
    rim_motion = None
    if mode == "displacement":
        rim_motion = compat.function(disc.V, "rim_displacement")
        disc.bcs.append(compat.dirichlet_function(rim_motion, compat.locate_facet_dofs(disc.V, shell.facets("rim"))))
        support_dofs, bc = np.empty(0, dtype=np.int32), None
    else:
        bc, support_dofs = axial_support(disc, scene.geometry.support_angle if supported else 0.0, pole)
        disc.bcs.append(bc)
    tension = compat.constant(shell.mesh, 0.0) if mode == "traction" else None
    hoop = compat.function(compat.scalar_space(shell.mesh, "Lagrange", disc.degree), "rim_nominal_hoop") \
        if mode == "self-equilibrated" else None
    timings = Timings()
    problem = OpenShellProblem(scene, disc, NeoHookean(scene.material.beta), compat.constant(shell.mesh, 0.0),
                               tension, hoop, support_dofs, bc, pole, rim_motion, None, timings, mesh_seconds)
    problem.solver = NewtonSolver(residual(problem.terms, disc.ctx), disc.u, disc.bcs,
                                  inflation.newton_settings(scene), timings)
    what = f"u_z = 0 on the support patch Theta <= {scene.geometry.support_angle:.3g}" if supported else (
        "u_z of the north pole held at " + ("0" if mode == "traction" else "its full-shell value") + " (gauge)")
    if mode == "displacement":
        what = f"rim turned to Theta_op + {scene.load.rim_closing_angle:.4g} rad"
    log(f"P{disc.degree}: {disc.dofs} dofs, {what}, {comm.size} rank(s), "
        f"forms compiled in {timings.compile:.1f} s")
    return problem


class OpenShellMeasures:
    """Surface means of the radial displacement, the mean rim polar angle, and the support's reaction."""

    def __init__(self, problem: OpenShellProblem):
        disc = problem.disc
        self._disc = disc
        ctx = disc.ctx
        X = ufl.SpatialCoordinate(disc.shell.mesh)
        x = X + ctx.u
        radial_u = ufl.sqrt(ufl.dot(x, x)) - ufl.sqrt(ufl.dot(X, X))
        one = compat.constant(disc.shell.mesh, 1.0)
        self._forms = {}
        for face in ("inner", "outer"):
            self._forms[f"{face}_radial_displacement"] = (radial_u * ctx.ds_group(face), one * ctx.ds_group(face))
        self._forms["rim_polar_angle"] = (polar_angle(x) * ctx.ds_group("rim"), one * ctx.ds_group("rim"))
        self._compiled = {key: (compat.compile_form(a), self._scalar(compat.compile_form(b))) for key, (a, b) in self._forms.items()}
        self._residual = compat.compile_form(residual(problem.terms, ctx))
        self._support_dofs = problem.support_dofs
        self._strain = compat.compile_form(problem.material.strain_energy(ctx.F) * ctx.dx)
        current_normal = ufl.det(ctx.F) * ufl.inv(ctx.F).T * ctx.N
        self._rim_area = compat.compile_form(ufl.sqrt(ufl.dot(current_normal, current_normal)) * ctx.ds_group("rim"))
        self._rim_nodes = compat.locate_facet_dofs(disc.V, disc.shell.facets("rim"))

    def _scalar(self, form) -> float:
        return compat.assemble_scalar(form, self._disc.comm)

    def evaluate(self) -> dict:
        """Surface means of the radial displacement (units of R_I) and the rim's polar angle (rad)."""
        return {key: self._scalar(form) / area for key, (form, area) in self._compiled.items()}

    def support_reaction(self) -> float:
        """Axial reaction of the support (or gauge) on the whole shell in equilibrium, units of mu R_I^2."""
        b = compat.assemble_vector(self._residual)
        owned = self._support_dofs[self._support_dofs < b.getLocalSize()]
        with b.localForm() as local:
            reaction = float(np.sum(local.array[owned]))
        return self._disc.sector_copies * self._disc.comm.allreduce(reaction)

    def strain_energy(self) -> float:
        """Strain energy of the whole shell, units of mu R_I^3."""
        return self._disc.sector_copies * self._scalar(self._strain)

    def rim_reaction(self) -> tuple[float, float]:
        """The held rim's reaction: (its generalised force conjugate to the closing angle, whole shell, mu R_I^3;
        its meridional force over the deformed rim area, the hoop stress tau_thth / mu that holds the rim)."""
        disc = self._disc
        b = compat.assemble_vector(self._residual)
        owned = disc.V.dofmap.index_map.size_local
        nodes = self._rim_nodes[self._rim_nodes < owned]
        X = disc.V.tabulate_dof_coordinates()[nodes]
        x = X + disc.u.x.array.reshape(-1, 3)[nodes]
        with b.localForm() as local:
            reaction = local.array.reshape(-1, 3)[nodes]
        theta, phi = np.arctan2(np.hypot(x[:, 0], x[:, 1]), x[:, 2]), np.arctan2(x[:, 1], x[:, 0])
        e_theta = np.column_stack([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), -np.sin(theta)])
        along = np.einsum("ij,ij->i", reaction, e_theta)
        moment = disc.comm.allreduce(float(np.sum(along * np.linalg.norm(X, axis=1))))
        force = disc.comm.allreduce(float(np.sum(along)))
        return disc.sector_copies * moment, force / self._scalar(self._rim_area)


def full_shell_difference(problem: OpenShellProblem, state: radial.RadialState) -> dict:
    """Max relative difference of the radial displacement from the full-shell (1D) inflation, over all nodes.

    The open shell's answer is defined up to the axial translation (fixed by the
    gauge); it is removed first as its least-squares value over the volume,
    c = int (u - u_1D) . e_z dV / V, and reported.
    """
    disc = problem.disc
    comm = disc.comm
    reference = compat.function(disc.V, "full_shell_displacement")

    def radial_field(x: np.ndarray) -> np.ndarray:
        R = np.linalg.norm(x, axis=0)
        return x * (np.interp(R, state.Y, state.y) / R - 1.0)

    reference.interpolate(radial_field)
    volume = compat.assemble_scalar(compat.compile_form(compat.constant(disc.shell.mesh, 1.0) * disc.ctx.dx), comm)
    c = compat.assemble_scalar(compat.compile_form((disc.u[2] - reference[2]) * disc.ctx.dx), comm) / volume
    owned = disc.V.dofmap.index_map.size_local
    X = disc.V.tabulate_dof_coordinates()[:owned]
    u = disc.u.x.array.reshape(-1, 3)[:owned] - np.array([0.0, 0.0, c])
    R = np.linalg.norm(X, axis=1)
    u_r = np.linalg.norm(X + u, axis=1) - R
    u_r_1d = np.interp(R, state.Y, state.y) - R
    worst = comm.allreduce(float(np.max(np.abs(u_r - u_r_1d) / np.abs(u_r_1d), initial=0.0)), op=MPI.MAX)
    return {"max_radial_displacement": worst, "axial_translation": c}


def linearised_check(problem: OpenShellProblem, rows: int = 7, spacing: float = 0.02) -> dict:
    """How far the 3D solution satisfies the thesis's linearised equations (3.89), (3.105), (3.109), (3.110).

    f = (r - R)/p_hat and g = (theta - Theta)/p_hat, p_hat the rim tension over mu,
    are sampled on the meridian phi = 1e-4 rad (just inside the symmetry plane y = 0, where
    the search for the cell of a point can miss a curved boundary face) on ``rows`` radii (inset by 5 % of the
    thickness from the faces) x polar angles from 0.15 rad past the support patch to
    the rim, ``spacing`` apart; derivatives by differences. Equation residuals are
    medians of |residual| / scale over the interior of the grid; the face and rim
    stresses are in units of p_hat (3.109 wants 0, 3.110 wants 1).
    """
    scene = problem.scene
    p_hat, beta = rim_tension_ratio(scene), scene.material.beta
    inset = 0.05 * (scene.outer_ratio - 1.0)
    Y = np.linspace(1.0 + inset, scene.outer_ratio - inset, rows)
    start = scene.geometry.support_angle + 0.15
    T = np.linspace(start, scene.geometry.rim_angle, int(round((scene.geometry.rim_angle - start) / spacing)) + 1)
    YY, TT = np.meshgrid(Y, T, indexing="ij")
    phi = 1e-4
    X = np.column_stack([(YY * np.sin(TT)).ravel() * np.cos(phi), (YY * np.sin(TT)).ravel() * np.sin(phi),
                         (YY * np.cos(TT)).ravel()])
    x = X + compat.evaluate_at_points(problem.disc.u, X)
    f = ((np.linalg.norm(x, axis=1) - YY.ravel()) / p_hat).reshape(YY.shape)
    g = ((np.arctan2(np.hypot(x[:, 0], x[:, 1]), x[:, 2]) - TT.ravel()) / p_hat).reshape(YY.shape)
    d = open_linear.grid_derivatives(Y, T, f, g)
    interior = (slice(1, -1), slice(2, -2))

    def median(pair) -> float:
        residual, scale = pair
        return float(np.median(np.abs(residual[interior]) / scale[interior]))

    radial_stress = open_linear.radial_stress(YY, TT, d, beta)
    rim_hoop = open_linear.hoop_stress(YY, TT, d, beta)[:, -1]
    return {
        "radial_equation_3_89": median(open_linear.radial_equation(YY, TT, d, beta)),
        "angular_equation_3_105": median(open_linear.angular_equation(YY, TT, d, beta)),
        "angular_equation_corrected": median(open_linear.angular_equation(YY, TT, d, beta, corrected=True)),
        "radial_equation_unconstrained": median(open_linear.radial_equation(YY, TT, d, beta, unconstrained=True)),
        "angular_equation_unconstrained": median(open_linear.angular_equation(YY, TT, d, beta, corrected=True, unconstrained=True)),
        "face_radial_stress_3_109": float(np.max(np.abs(radial_stress[[0, -1]][:, 2:-2]))),
        "face_shear_stress": float(np.max(np.abs((d["f_T"] / YY + YY * d["g_Y"])[[0, -1]][:, 2:-2]))),
        "rim_hoop_stress_3_110": float(np.mean(rim_hoop)),
        "rim_hoop_stress_spread": float(np.max(rim_hoop) - np.min(rim_hoop)),
        "g_through_thickness": float(np.max(np.abs(g[-1] - g[0])) / np.max(np.abs(g))),
    }


def write_meridian(out: RunOutput, table: np.ndarray) -> str:
    """The meridian table as CSV (rank 0), atomically."""
    lines = [",".join(COLUMNS)] + [",".join(f"{v:.10g}" for v in row) for row in table]
    write_atomic(out.path("meridian.csv"), "\n".join(lines) + "\n")
    return "meridian.csv"


def run(scene: Scene, out: RunOutput) -> dict:
    """The open-angle study; returns its part of summary.json."""
    comm, log = out.comm, out.log
    resultant = axial_resultant(scene)
    mode = scene.load.rim_mode
    equilibrated, held = mode == "self-equilibrated", mode == "displacement"
    log(f"axial resultant of the declared loads (closed form, whole shell): {resultant['total']:.4g} mu R_I^2 "
        f"(rim {resultant['rim']:.4g}, inner pressure {resultant['inner_pressure']:.4g})")
    problem = setup(scene, comm, log)
    measures = OpenShellMeasures(problem)
    history = out.history()

    def record(step: Step) -> None:
        row = {"step": len(history.rows) + 1, "load_factor": step.load_factor,
               "pressure_ratio": step.load_factor * scene.pressure_ratio,
               "rim_tension_ratio": step.load_factor * rim_tension_ratio(scene) if mode == "traction" else 0.0,
               **measures.evaluate(), "strain_energy": measures.strain_energy()}
        if held:
            row["rim_closing_angle"] = step.load_factor * scene.load.rim_closing_angle
            row["rim_moment"], row["rim_hoop_reaction"] = measures.rim_reaction()
        else:
            row["support_reaction"] = measures.support_reaction()
        history.append({**row, "newton_iterations": step.report.iterations, "cutbacks": step.cutbacks})

    problem.ramp(log, record)
    final = history.rows[-1]
    theta_op = scene.geometry.rim_angle
    results = {
        "rim_angle": theta_op,
        "opening_angle": math.pi - theta_op,
        "pressure_ratio": scene.pressure_ratio,
        "rim_tension_ratio": rim_tension_ratio(scene) if mode == "traction" else None,
        "inner_radial_displacement": final["inner_radial_displacement"],
        "outer_radial_displacement": final["outer_radial_displacement"],
        "rim_polar_angle": final["rim_polar_angle"],
        "rim_angle_change": final["rim_polar_angle"] - theta_op,
        "strain_energy": final["strain_energy"],
    }
    reference = {"axial_resultant": resultant}
    error = {}
    if held:
        # the reaction's work along the load path, from the rest state (trapezoid over the converged steps)
        angle = np.concatenate([[0.0], history.column("rim_closing_angle")])
        moment = np.concatenate([[0.0], history.column("rim_moment")])
        work = float(np.sum(0.5 * (moment[1:] + moment[:-1]) * np.diff(angle)))
        results.update({"rim_hoop_reaction": final["rim_hoop_reaction"],
                        "rim_hoop_reaction_pa": final["rim_hoop_reaction"] * scene.material.shear_modulus,
                        "rim_moment": final["rim_moment"]})
        reference["reaction_work"] = work
        error["energy_balance"] = abs(work - results["strain_energy"]) / results["strain_energy"]
        log(f"rim turned by {scene.load.rim_closing_angle:+.4g} rad (mean rim angle change {results['rim_angle_change']:+.4g}): "
            f"reaction hoop stress tau_thth = {results['rim_hoop_reaction']:.5g} mu ({results['rim_hoop_reaction_pa']:.4g} Pa); "
            f"strain energy {results['strain_energy']:.5g} against the reaction's work {work:.5g} mu R_I^3 "
            f"(difference {error['energy_balance']:.2e})")
    else:
        if mode == "traction" and not scene.pressure_ratio:
            results["linearised"] = linearised_check(problem)
            log("thesis's linearised equations on the 3D solution (median |residual|/scale; stresses per p_hat): " +
                ", ".join(f"{key} {value:.3g}" for key, value in results["linearised"].items()))
        results["support_reaction"] = final["support_reaction"]
        results["support_reaction_n"] = final["support_reaction"] * scene.material.shear_modulus * scene.geometry.inner_radius ** 2
        error["support_reaction"] = abs(results["support_reaction"] + resultant["total"]) / max(
            abs(resultant["rim"]), abs(resultant["inner_pressure"]))
        log(f"rim polar angle {results['rim_polar_angle']:.6g} (reference {theta_op:.6g}, change {results['rim_angle_change']:+.4g} rad); "
            f"support reaction {results['support_reaction']:.4g} mu R_I^2 against minus the closed-form resultant "
            f"{-resultant['total']:.4g} (difference {error['support_reaction']:.2e} of the loads)")
    state = None
    if equilibrated:
        state = radial.nonlinear_inflation(scene.pressure_ratio, scene.outer_ratio, scene.material.poisson_ratio, n=2001)
        reference["full_shell"] = {"inner_radial_displacement": state.inner_displacement,
                                   "outer_radial_displacement": state.outer_displacement}
        difference = full_shell_difference(problem, state)
        results["axial_translation"] = difference.pop("axial_translation")
        error["full_shell"] = difference
        log(f"full-shell inflation (1D, {state.inner_displacement:.6g} inner): max relative difference of the radial "
            f"displacement {difference['max_radial_displacement']:.2e} (axial translation {results['axial_translation']:.3g} removed)")
    files = []
    if scene.output.fields or scene.output.plots:
        writer = OpenShellFields(problem.disc, problem.material, out.directory)
        functions = writer.functions()
        table = writer.meridian(functions)
        if comm.rank == 0:
            files.append(write_meridian(out, table))
    if scene.output.fields:
        files += writer.write(0.0, functions)
    if scene.output.plots and comm.rank == 0:
        files += plots.open_angle_plots(out.directory, scene, table, state)
    return study_summary(problem, results, reference, error, files)


STUDY = Study(name="open-angle", models=("neo-hookean",), effects=(), sectors=("open-quarter",),
              exact_reference="full_shell", validate=validate, run=run, plots=plots.open_angle_plots)
