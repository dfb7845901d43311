"""The time-stepping rows of the scene that the dynamic studies (collapse, rupture) share.

Each lists ``TIME_STEPPING`` in its ``Study.fields``; the scene schema holds one copy and applies the rows
to the studies that list them. Not a study module: a study may import it.
"""

from __future__ import annotations

from workbench.core.schema import Field, field, ge, gt, le, lt

TIME_STEPPING: tuple[Field, ...] = (
    field("study.end_periods", float, "1", 1.5, gt(0), le(1000),
          doc="collapse, rupture: end time in periods 2π/ω₁ of the linear breathing mode (used when `study.end_time` is 0)"),
    field("study.end_time", float, "s", 0.0, ge(0), doc="collapse, rupture: end time in seconds; `0` means `study.end_periods`"),
    field("study.steps_per_period", int, "1", 100, ge(8), le(100000),
          doc="collapse, rupture: time step = linear breathing period / this (used when `study.time_step` is 0)"),
    field("study.time_step", float, "s", 0.0, ge(0),
          doc="collapse, rupture: fixed (or initial, if adaptive) time step in seconds; `0` means `study.steps_per_period`"),
    field("study.time_adapt", ("none", "basic"), "", "none",
          doc="collapse, rupture: `none` for a fixed step, `basic` for PETSc's error-based TSAdapt"),
    field("study.time_tolerance", float, "1", 1e-4, gt(0), lt(1),
          doc="collapse, rupture, adaptive only: local error tolerance of TSAdapt, relative to the initial displacement"),
    field("study.rho_inf", float, "1", 0.9, ge(0), le(1),
          doc="collapse, rupture: spectral radius of generalised-alpha at infinite frequency; 1 conserves energy, < 1 "
              "damps unresolved thickness modes"),
    field("study.newton_step_tolerance", float, "1", 1e-10, ge(0), lt(1),
          doc="collapse, rupture: a step's Newton iterations stop once the correction is below this fraction of "
              "the displacement (2-norm), far below the integrator's own error per step; `0` solves to "
              "`solver.rtol` / `solver.atol` alone"),
    field("study.refactor_every", int, "1", 30, ge(0), le(1000),
          doc="collapse, rupture: reuse one Jacobian and its LU factorisation for this many Newton iterations "
              "(modified Newton); 0 or 1: a new one every iteration"),
)
