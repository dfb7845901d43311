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

import numpy as np
from mpi4py import MPI

from workbench.core import checks
from workbench.core.model import Model, resolve
from workbench.core.outputs import RunOutput, write_atomic
from workbench.core.results import relative_error
from workbench.core.scene import Scene
from workbench.fem import compat
from workbench.fem.fields import FieldSnapshot
from workbench.fem.open_shell_fields import COLUMNS, OpenShellFields
from workbench.fem.problem import ShellProblem, build
from workbench.post import plots, renders
from workbench.post.recorders import StepRecorder
from workbench.references import open_linear, radial
from workbench.solvers.continuation import Step
from workbench.studies.base import Study, study_summary


def validate(scene: Scene) -> None:
    """Refuse what has no static solution (a net axial force without support) before any meshing."""
    checks.check_open_shell_loads(scene)


def full_shell_difference(problem: ShellProblem, state: radial.RadialState) -> dict:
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


def linearised_check(problem: ShellProblem, model: Model, rows: int = 7, spacing: float = 0.02) -> dict:
    """How far the 3D solution satisfies the thesis's linearised equations (3.89), (3.105), (3.109), (3.110).

    f = (r - R)/p_hat and g = (theta - Theta)/p_hat, p_hat the rim tension over mu,
    are sampled on the meridian phi = 1e-4 rad (just inside the symmetry plane y = 0, where
    the search for the cell of a point can miss a curved boundary face) on ``rows`` radii (inset by 5 % of the
    thickness from the faces) x polar angles from 0.15 rad past the support patch to
    the rim, ``spacing`` apart; derivatives by differences. Equation residuals are
    medians of |residual| / scale over the interior of the grid; the face and rim
    stresses are in units of p_hat (3.109 wants 0, 3.110 wants 1).
    """
    g = model.geometry
    p_hat, beta = model.loads.rim_traction, model.material.beta
    inset = 0.05 * (g.outer_ratio - 1.0)
    Y = np.linspace(1.0 + inset, g.outer_ratio - inset, rows)
    start = g.support_angle + 0.15
    T = np.linspace(start, g.rim_angle, int(round((g.rim_angle - start) / spacing)) + 1)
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
    model = resolve(scene)
    log, loads = out.log, model.loads
    resultant = checks.axial_resultant(scene)
    mode = loads.rim_mode
    equilibrated, held = mode == "self-equilibrated", mode == "displacement"
    log(f"axial resultant of the declared loads (closed form, whole shell): {resultant['total']:.4g} mu R_I^2 "
        f"(rim {resultant['rim']:.4g}, inner pressure {resultant['inner_pressure']:.4g})")
    problem = build(model, out.comm, log)
    measures = problem.measures

    def columns(step: Step) -> dict:
        factor = step.load_factor
        row = {"load_factor": factor, "pressure_ratio": factor * loads.inner_pressure,
               "rim_tension_ratio": factor * loads.rim_traction if mode == "traction" else 0.0,
               **measures.evaluate(), "strain_energy": measures.strain_energy()}
        if held:
            row["rim_closing_angle"] = factor * loads.rim_closing_angle
            row["rim_moment"], row["rim_hoop_reaction"] = measures.rim_reaction()
        else:
            row["support_reaction"] = measures.support_reaction()
        return row

    recorder = StepRecorder(out.history(), columns)
    history = recorder.history
    problem.ramp(log, recorder.record)
    final = history.rows[-1]
    theta_op = model.geometry.rim_angle
    results = {
        "rim_angle": theta_op,
        "opening_angle": math.pi - theta_op,
        "pressure_ratio": loads.inner_pressure,
        "rim_tension_ratio": loads.rim_traction if mode == "traction" else None,
        "inner_radial_displacement": final["inner_radial_displacement"],
        "outer_radial_displacement": final["outer_radial_displacement"],
        "rim_polar_angle": final["rim_polar_angle"],
        "rim_angle_change": final["rim_polar_angle"] - theta_op,
        "strain_energy": final["strain_energy"],
    }
    reference = {"axial_resultant": resultant}
    error = {}
    mu, length = model.scales.stress_pa, model.scales.length_m
    if held:
        # the reaction's work along the load path, from the rest state (trapezoid over the converged steps)
        angle = np.concatenate([[0.0], history.column("rim_closing_angle")])
        moment = np.concatenate([[0.0], history.column("rim_moment")])
        work = float(np.sum(0.5 * (moment[1:] + moment[:-1]) * np.diff(angle)))
        results.update({"rim_hoop_reaction": final["rim_hoop_reaction"],
                        "rim_hoop_reaction_pa": final["rim_hoop_reaction"] * mu,
                        "rim_moment": final["rim_moment"]})
        reference["reaction_work"] = work
        error["energy_balance"] = relative_error(work, results["strain_energy"])
        log(f"rim turned by {loads.rim_closing_angle:+.4g} rad (mean rim angle change {results['rim_angle_change']:+.4g}): "
            f"reaction hoop stress tau_thth = {results['rim_hoop_reaction']:.5g} mu ({results['rim_hoop_reaction_pa']:.4g} Pa); "
            f"strain energy {results['strain_energy']:.5g} against the reaction's work {work:.5g} mu R_I^3 "
            f"(difference {error['energy_balance']:.2e})")
    else:
        if mode == "traction" and not loads.inner_pressure:
            results["linearised"] = linearised_check(problem, model)
            log("thesis's linearised equations on the 3D solution (median |residual|/scale; stresses per p_hat): " +
                ", ".join(f"{key} {value:.3g}" for key, value in results["linearised"].items()))
        results["support_reaction"] = final["support_reaction"]
        results["support_reaction_n"] = final["support_reaction"] * mu * length ** 2
        # the reaction must cancel the loads' resultant: its miss relative to the larger load
        error["support_reaction"] = abs(results["support_reaction"] + resultant["total"]) / max(
            abs(resultant["rim"]), abs(resultant["inner_pressure"]))
        log(f"rim polar angle {results['rim_polar_angle']:.6g} (reference {theta_op:.6g}, change {results['rim_angle_change']:+.4g} rad); "
            f"support reaction {results['support_reaction']:.4g} mu R_I^2 against minus the closed-form resultant "
            f"{-resultant['total']:.4g} (difference {error['support_reaction']:.2e} of the loads)")
    state = None
    if equilibrated:
        state = radial.nonlinear_inflation(loads.inner_pressure, model.geometry.outer_ratio,
                                           model.material.poisson_ratio, n=2001)
        reference["full_shell"] = {"inner_radial_displacement": state.inner_displacement,
                                   "outer_radial_displacement": state.outer_displacement}
        difference = full_shell_difference(problem, state)
        results["axial_translation"] = difference.pop("axial_translation")
        error["full_shell"] = difference
        log(f"full-shell inflation (1D, {state.inner_displacement:.6g} inner): max relative difference of the radial "
            f"displacement {difference['max_radial_displacement']:.2e} (axial translation {results['axial_translation']:.3g} removed)")
    defer_outputs(scene, model, out, problem, state)
    return study_summary(problem, results, reference, error, [])


def defer_outputs(scene: Scene, model: Model, out: RunOutput, problem: ShellProblem, state) -> None:
    """The optional outputs: the meridian table (with fields or plots), the fields, the meridian plots."""
    snapshot = FieldSnapshot(lambda: OpenShellFields(problem.disc, problem.material, out.directory))
    table = {}  # the meridian table, on rank 0, once its writer ran

    def meridian() -> list[str]:
        table["rows"] = snapshot.writer.meridian(snapshot.functions)
        return [write_meridian(out, table["rows"])] if out.comm.rank == 0 else []

    if scene.output.fields or scene.output.plots:
        out.defer("meridian table", meridian, collective=True)
    if scene.output.fields:
        out.defer("fields", snapshot.write, collective=True)
        if scene.output.renders:
            out.defer("renders", lambda: renders.render(out.directory, "fields.xdmf", [renders.meridian_frame()], out.log,
                                                        ("--meridian",)) if snapshot.writer.xdmf else [])
    if scene.output.plots:
        out.defer("plots", lambda: plots.open_angle_plots(out.directory, model, table["rows"], state))


STUDY = Study(name="open-angle", models=("neo-hookean",), effects=(), sectors=("open-quarter",),
              exact_reference="full_shell", validate=validate, run=run, plots=plots.open_angle_plots)
