"""Scene files: the TOML description of one run, its schema, loader and validator.

A scene file (``runs/*.toml``) has one table per section. The schema below is
data: ``SECTIONS`` names the sections and ``FIELDS`` holds one row per key
(dotted key, type, unit, default, checks, doc). The section dataclasses, the
validator and the "Scene reference" documentation are all generated from those
rows, so adding a key is adding one row, and adding a section is one
``SECTIONS`` entry plus its rows.

Plain numbers are SI base units. Nondimensional values (``material.beta``,
``outer_ratio``, ``pressure_ratio``) are derived from the inputs and reported,
never read from the file.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import operator
import re
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import tomli_w

from forms.parameters import beta_from_poisson


class SceneError(ValueError):
    """An invalid scene file or override; ``str(err)`` is one line naming the file and the key."""


def _error(source: str, where: str, reason: str) -> SceneError:
    return SceneError(f"{source}: {where}: {reason}")


class _Reject(Exception):
    """A value failed its field's type or checks; the message is the reason."""


class _Sentinel:
    """A default that is not a value; its text is what the reference shows."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return self.text


REQUIRED = _Sentinel("required")
FILE_STEM = _Sentinel("file stem")


def _with_unit(value: Any, unit: str) -> str:
    return f"{value!r}" if unit in ("", "1") else f"{value!r} {unit}"


_OPS: dict[str, tuple[Callable[[Any, Any], bool], str]] = {
    ">": (operator.gt, "greater than"),
    ">=": (operator.ge, "at least"),
    "<": (operator.lt, "less than"),
    "<=": (operator.le, "at most"),
}


@dataclasses.dataclass(frozen=True)
class Bound:
    """``value <op> ref``: ref is a number, or the dotted key of an earlier field."""

    op: str
    ref: float | str

    def describe(self) -> str:
        """The bound as the reference shows it, e.g. ``> 0``."""
        ref = f"`{self.ref}`" if isinstance(self.ref, str) else repr(self.ref)
        return f"{self.op} {ref}"

    def violation(self, value: Any, values: dict[str, Any], unit: str) -> str | None:
        """Why value breaks the bound, or None; values holds the fields checked so far."""
        test, words = _OPS[self.op]
        if isinstance(self.ref, str):
            limit = values[self.ref]
            target = f"{self.ref} ({_with_unit(limit, unit)})"
        else:
            limit = self.ref
            target = repr(limit)
        return None if test(value, limit) else f"must be {words} {target}, got {value!r}"


@dataclasses.dataclass(frozen=True)
class Pattern:
    """A text value must match regex in full; text says so in words."""

    regex: str
    text: str

    def describe(self) -> str:
        """The rule as the reference shows it."""
        return self.text

    def violation(self, value: str, values: dict[str, Any], unit: str) -> str | None:
        """Why value does not match, or None."""
        return None if re.fullmatch(self.regex, value) else f"must be {self.text}, got {value!r}"


def gt(ref: float | str) -> Bound:
    """value > ref."""
    return Bound(">", ref)


def ge(ref: float | str) -> Bound:
    """value >= ref."""
    return Bound(">=", ref)


def lt(ref: float | str) -> Bound:
    """value < ref."""
    return Bound("<", ref)


def le(ref: float | str) -> Bound:
    """value <= ref."""
    return Bound("<=", ref)


@dataclasses.dataclass(frozen=True)
class Field:
    """One key of the schema. kind is float, int, bool, str, list (of numbers), or a tuple of allowed values."""

    key: str
    kind: type | tuple[Any, ...]
    unit: str
    default: Any
    checks: tuple[Bound | Pattern, ...]
    doc: str
    when: tuple[str, tuple[Any, ...]] | None = None

    def applies(self, values: dict[str, Any]) -> bool:
        """Whether the key belongs in a scene whose earlier fields are ``values``."""
        return self.when is None or values.get(self.when[0]) in self.when[1]

    @property
    def section(self) -> str:
        """The table the key lives in."""
        return self.key.partition(".")[0]

    @property
    def name(self) -> str:
        """The key inside its table; also the dataclass attribute name."""
        return self.key.partition(".")[2]

    @property
    def type(self) -> type:
        """The Python type of the value."""
        return type(self.kind[0]) if isinstance(self.kind, tuple) else self.kind


def _field(key: str, kind: type | tuple[Any, ...], unit: str, default: Any,
           *checks: Bound | Pattern, doc: str, when: tuple[str, tuple[Any, ...]] | None = None) -> Field:
    """One schema row; ``when=(key, values)`` makes it apply only when that earlier key is one of values."""
    return Field(key, kind, unit, default, checks, doc, when)


# ---------------------------------------------------------------- the schema

STUDY_TYPES: tuple[str, ...] = ("inflation", "collapse", "modes", "buckling", "open-angle", "rupture", "rayleigh-plesset", "lc-trends")

SECTIONS: dict[str, str] = {
    "scene": "What the run is called and what it is for.",
    "geometry": "The undeformed shell: the region between two concentric spheres, and its mesh.",
    "material": "The shell's constitutive model and constants.",
    "load": "What is applied to the shell.",
    "study": "Which study runs, and how the load is stepped.",
    "solver": "Discretisation and the Newton solver.",
    "output": "What the run writes, and where.",
}

# Optional sections: each is one physical effect, simulated only when its table is
# present (the scene attribute is None otherwise). A study lists the effects it
# implements in its module's EFFECTS and refuses any other.
EFFECTS: dict[str, str] = {
    "ambient": "Ambient pressure P_0 on the outer surface.",
    "gas": "A polytropic gas filling the cavity; its equilibrium pressure balances the ambient and Laplace pressures.",
    "liquid": "An incompressible Newtonian liquid outside the shell.",
    "surface_tension": "Surface tensions of the inner (gas-shell) and outer (shell-liquid) interfaces.",
    "ultrasound": "A driving pressure P_A sin(2π f t) added to the far-field liquid pressure.",
    "shell_viscosity": "Kelvin-Voigt viscosity of the shell material.",
}
SECTIONS.update(EFFECTS)

# Effects that make no sense without others: effect -> the effects it needs.
EFFECT_NEEDS: dict[str, tuple[str, ...]] = {"ultrasound": ("liquid",)}
# The gas fills a cavity: only the closed shells have one.
CLOSED_SECTORS: tuple[str, ...] = ("octant", "full")

_NEO_HOOKEAN = ("material.model", ("neo-hookean",))
_LIQUID_CRYSTAL = ("material.model", ("liquid-crystal",))
_RAYLEIGH_PLESSET = ("study.type", ("rayleigh-plesset",))
_LC_TRENDS = ("study.type", ("lc-trends",))
_OPEN = ("geometry.sector", ("open-quarter",))

_NAME = Pattern(r"[^/\\.][^/\\]*", "a plain name (not empty, no `/` or `\\`, not starting with `.`)")

FIELDS: tuple[Field, ...] = (
    _field("scene.name", str, "", FILE_STEM, _NAME, doc="name of the run; results go to `results/<scene.name>` by default"),
    _field("scene.description", str, "", "", doc="free text: what the scene is for"),
    _field("geometry.inner_radius", float, "m", REQUIRED, gt(0), doc="inner radius R_I of the undeformed shell"),
    _field("geometry.outer_radius", float, "m", REQUIRED, gt("geometry.inner_radius"), doc="outer radius R_O of the undeformed shell"),
    _field("geometry.sector", ("octant", "full", "open-quarter"), "", "octant",
           doc="mesh one octant (with symmetry conditions), the full sphere, or a quarter (x, y ≥ 0, two symmetry planes) of the open shell with its south cap removed (study `open-angle`)"),
    _field("geometry.rim_angle", float, "rad", REQUIRED, gt(0), lt(math.pi),
           doc="reference polar angle Θ_op of the rim, from the north pole: the cap Θ > Θ_op around the south pole is removed (opening angle π − Θ_op)", when=_OPEN),
    _field("geometry.support_angle", float, "rad", 0.1, gt(0), lt("geometry.rim_angle"),
           doc="half-angle of the polar patch of the inner face that `load.support = \"pole-patch\"` holds; the mesh is split there", when=_OPEN),
    _field("geometry.rim_refinement", float, "1", 3.0, ge(1), le(4),
           doc="element size on the rim is the in-plane size over this, graded back to the in-plane size 0.3 R_I from the rim", when=_OPEN),
    _field("geometry.mesh_size", float, "m", 0.0, ge(0), lt("geometry.outer_radius"), doc="target in-plane element size; `0` means automatic: min(4 (R_O − R_I), 0.15 R_I), one P2 element through a thin shell (0.15 R_I on the layered mesh of a shell thinner than 0.01 R_I, see `geometry.thickness_layers`)"),
    _field("geometry.geometric_order", (1, 2), "1", 2, doc="polynomial order of the cell geometry (2: curved cells)"),
    _field("geometry.cell", ("tetrahedron",), "", "tetrahedron", doc="cell type of the mesh"),
    _field("geometry.thickness_layers", int, "1", 0, ge(0), le(8),
           doc="`0`: automatic, gmsh's unstructured tetrahedra, except for a shell thinner than 0.01 R_I with an automatic `geometry.mesh_size`, which gets one layer at 0.15 R_I; N ≥ 1: the inner face's triangles extruded radially through the thickness in N layers of prisms, three tetrahedra each (no sliver cells: for shells much thinner than `geometry.mesh_size`)",
           when=("geometry.sector", CLOSED_SECTORS)),
    _field("geometry.imperfection", float, "1", 0.0, ge(0), le(0.5),
           doc="amplitude of a shape imperfection, relative to the thickness R_O − R_I: every mesh node is moved radially by this × (R_O − R_I) × P_n(cos Θ), n = `geometry.imperfection_degree` (`0`: the perfect sphere)",
           when=("geometry.sector", CLOSED_SECTORS)),
    _field("geometry.imperfection_degree", int, "1", 2, ge(1), le(30),
           doc="degree n of the Legendre polynomial of the imperfection (axisymmetric about z); an octant admits only even n",
           when=("geometry.sector", CLOSED_SECTORS)),
    _field("material.model", ("neo-hookean", "liquid-crystal"), "", "neo-hookean",
           doc="the shell's model: the compressible neo-Hookean solid of the 3D studies, or the thin liquid-crystal shell of the reduced Rayleigh-Plesset model (thesis ch. 4)"),
    _field("material.shear_modulus", float, "Pa", REQUIRED, gt(0), doc="shear modulus μ", when=_NEO_HOOKEAN),
    _field("material.poisson_ratio", float, "1", REQUIRED, gt(-1), lt(0.5), doc="Poisson's ratio ν", when=_NEO_HOOKEAN),
    _field("material.density", float, "kg/m^3", REQUIRED, gt(0), doc="mass density ρ of the shell"),
    _field("material.leslie_viscosity", float, "Pa s", REQUIRED, ge(0),
           doc="Leslie combination α = 4/3 (α_1 + α_5 + α_6) of the shell (thesis 4.43); MBBA: 0.035", when=_LIQUID_CRYSTAL),
    _field("material.isotropic_viscosity", float, "Pa s", 0.0, ge(0),
           doc="isotropic Leslie viscosity α_4 (MBBA: 0.0826); only `study.equation = \"corrected\"` has its interface stress, the thesis's (4.43) drops it",
           when=_LIQUID_CRYSTAL),
    _field("material.splay_constant", float, "N", REQUIRED, ge(0), doc="splay elastic constant K_1 of the liquid crystal (thesis 4.31)",
           when=_LIQUID_CRYSTAL),
    _field("load.inner_pressure", float, "Pa", REQUIRED, doc="pressure p on the inner surface; positive inflates", when=_NEO_HOOKEAN),
    _field("load.outer_pressure", float, "Pa", 0.0,
           doc="pressure on the outer surface, positive pushing inward; a follower load, only built when nonzero (buckling, modes)"),
    _field("load.rim_mode", ("traction", "self-equilibrated", "displacement"), "", "traction",
           doc="open shell: `traction`, the Cauchy tension `load.rim_traction` on the deformed rim (3.70); `self-equilibrated`, the nominal traction the removed cap carried in the inflated full shell (from the 1D solution at `load.inner_pressure`); `displacement`, the rim turned by `load.rim_closing_angle`, the hoop stress reported as its reaction", when=_OPEN),
    _field("load.rim_closing_angle", float, "rad", 0.0, gt(-0.5), lt(0.5),
           doc="open shell, `rim_mode = \"displacement\"`: every rim node is moved to polar angle Θ_op + this at its reference radius (positive closes the opening)", when=_OPEN),
    _field("load.rim_traction", float, "Pa", 0.0,
           doc="open shell, `rim_mode = \"traction\"`: normal Cauchy traction τ_θθ = p̂ μ on the deformed rim, positive pulling the rim open (tension)", when=_OPEN),
    _field("load.support", ("none", "pole-patch"), "", "none",
           doc="open shell: `pole-patch` holds u_z = 0 on the inner face within `geometry.support_angle` of the north pole; `none` refuses loads with a nonzero axial resultant (no static equilibrium)", when=_OPEN),
    _field("study.type", STUDY_TYPES, "", REQUIRED, doc="which study to run"),
    _field("study.load_steps", int, "1", 10, ge(1), doc="number of equal load increments"),
    _field("study.max_cutbacks", int, "1", 6, ge(0), doc="times a failed load increment may be cut back before the study fails"),
    _field("study.reference_tolerance", float, "1", 1e-3, gt(0),
           doc="largest relative error against the study's exact reference of the same model (1D inflation, breathing root, full-shell state of an open shell) before the summary's `reference_check` fails and run.log warns: a converged but unresolved discretisation"),
    _field("study.control", ("pressure", "volume"), "", "pressure",
           doc="inflation: `pressure` ramps `load.inner_pressure` (no equilibrium past the limit pressure); `volume` prescribes the cavity volume, the pressure an unknown, and traces the pressure-volume curve through the limit point",
           when=("study.type", ("inflation",))),
    _field("study.target_stretch", float, "1", REQUIRED, gt(1), le(10),
           doc="volume control: the inner stretch (V/V_0)^(1/3) of the cavity to reach, in `study.load_steps` equal stretch steps; the limit point is then refined",
           when=("study.control", ("volume",))),
    _field("study.release_pressure", bool, "", True,
           doc="rupture: remove the inner pressure at t = 0 with the rim load (`false` keeps it; its work is counted in the energy)",
           when=("study.type", ("rupture",))),
    _field("study.end_periods", float, "1", 1.5, gt(0), le(1000),
           doc="collapse, rupture: end time in periods 2π/ω₁ of the linear breathing mode (used when `study.end_time` is 0)"),
    _field("study.end_time", float, "s", 0.0, ge(0), doc="collapse, rupture: end time in seconds; `0` means `study.end_periods`"),
    _field("study.steps_per_period", int, "1", 100, ge(8), le(100000),
           doc="collapse, rupture: time step = linear breathing period / this (used when `study.time_step` is 0)"),
    _field("study.time_step", float, "s", 0.0, ge(0), doc="collapse, rupture: fixed (or initial, if adaptive) time step in seconds; `0` means `study.steps_per_period`"),
    _field("study.time_adapt", ("none", "basic"), "", "none", doc="collapse, rupture: `none` for a fixed step, `basic` for PETSc's error-based TSAdapt"),
    _field("study.time_tolerance", float, "1", 1e-4, gt(0), lt(1),
           doc="collapse, adaptive only: local error tolerance of TSAdapt, relative to the initial displacement"),
    _field("study.rho_inf", float, "1", 0.9, ge(0), le(1),
           doc="collapse, rupture: spectral radius of generalised-alpha at infinite frequency; 1 conserves energy, < 1 damps unresolved thickness modes"),
    _field("study.refactor_every", int, "1", 10, ge(0), le(1000),
           doc="collapse, rupture: reuse one Jacobian and its LU factorisation for this many Newton iterations (modified Newton); 0 or 1: a new one every iteration"),
    _field("study.stability_check", bool, "", False,
           doc="collapse: compute the lowest eigenvalues of the tangent stiffness at the most compressed state even when no non-spherical growth was flagged (a flagged run always gets this check)"),
    _field("study.modes", int, "1", 12, ge(1), le(500), doc="modes: number of eigenpairs nearest the target"),
    _field("study.target_frequency", float, "Hz", 0.0, ge(0),
           doc="modes: shift-invert target; `0` means around the breathing mode (thin-membrane estimate)"),
    _field("study.extra_targets", list, "Hz", (), gt(0),
           doc="modes: further shift-invert targets, `study.modes` eigenpairs near each; e.g. a torsional family far above the lowest modes"),
    _field("study.equation", ("thesis", "corrected"), "", "thesis",
           doc="rayleigh-plesset: (4.44) as printed, or corrected (α_4 interface stress kept, splay force with the sign of 4.35); see the README",
           when=_RAYLEIGH_PLESSET),
    _field("study.forcing_periods", float, "1", 15.0, gt(0), le(10000),
           doc="rayleigh-plesset: length of the forced run in periods 1/f of the ultrasound", when=_RAYLEIGH_PLESSET),
    _field("study.decay_displacement", float, "1", 1e-3, gt(0), le(0.5),
           doc="rayleigh-plesset: initial R_1/R_o1 − 1 of the unforced free-decay run", when=_RAYLEIGH_PLESSET),
    _field("study.decay_periods", float, "1", 10.0, ge(2), le(10000),
           doc="rayleigh-plesset: length of the free-decay run in linear natural periods 1/f_0", when=_RAYLEIGH_PLESSET),
    _field("study.ode_tolerance", float, "1", 1e-9, gt(0), le(1e-3),
           doc="rayleigh-plesset: local error tolerance of the adaptive PETSc TS, relative to R_o1 and R_o1 ω_0", when=_RAYLEIGH_PLESSET),
    _field("study.min_radius_ratio", float, "1", 0.05, gt(0), lt(1),
           doc="rayleigh-plesset: the run fails if R_1 falls below this fraction of R_o1 (the forcing collapses the bubble)",
           when=_RAYLEIGH_PLESSET),
    _field("study.trend_points", int, "1", 41, ge(3), le(10000), doc="lc-trends: points along each parameter range", when=_LC_TRENDS),
    _field("study.viscosity_range", list, "Pa s", (0.0, 0.2), ge(0),
           doc="lc-trends: [first, last] Leslie combination α of Fig 4.3", when=_LC_TRENDS),
    _field("study.density_range", list, "kg/m^3", (900.0, 1300.0), gt(0),
           doc="lc-trends: [first, last] shell density ρ_S of Figs 4.4 and 4.7", when=_LC_TRENDS),
    _field("study.thickness_range", list, "m", (1e-9, 50e-9), gt(0),
           doc="lc-trends: [first, last] shell thickness R_o2 − R_o1 of Fig 4.5 (R_o2 fixed)", when=_LC_TRENDS),
    _field("study.tension_range", list, "N/m", (0.0, 0.1), ge(0),
           doc="lc-trends: [first, last] surface tension γ = γ_1 = γ_2 of Fig 4.6", when=_LC_TRENDS),
    _field("solver.element_degree", (1, 2), "1", 2, doc="polynomial degree of the displacement element"),
    _field("solver.quadrature_degree", int, "1", 4, ge(1), le(8), doc="quadrature degree of the weak form"),
    _field("solver.formulation", ("auto", "displacement", "mixed"), "", "auto",
           doc="`displacement`: u alone (locks as ν → 1/2); `mixed`: u with a P1 pressure (Taylor-Hood; free of locking and overflow near ν = 1/2; inflation and modes studies, P2 only); `auto`: mixed from ν = 0.495 up (`workbench.solvers.mixed`, README \"Near-incompressible shells\")", when=_NEO_HOOKEAN),
    _field("solver.linear_solver", ("mumps", "superlu_dist", "gmres-gamg", "gmres-pmg"), "", "mumps",
           doc="linear solver of each Newton step: direct LU, GMRES with GAMG, or FGMRES with a P2 -> P1 multigrid "
               "whose P1 level MUMPS solves (gmres-pmg, for meshes too large for LU)"),
    _field("solver.mumps_ordering", ("amd", "amf", "pord", "qamd", "auto"), "", "amf",
           doc="MUMPS fill-reducing ordering (ICNTL(7)); Debian's MUMPS has no METIS or SCOTCH; PORD needs 15 % fewer flops than AMF on the headline shell at h = 0.05 R_I but was not faster in two measured runs (benchmarks/inflation.py)"),
    _field("solver.line_search", ("basic", "bt", "l2"), "", "basic",
           doc="PETSc SNES line search; basic = full Newton steps, with load cutback on failure (bt damps thin shells to ~25 iterations a step)"),
    _field("solver.rtol", float, "1", 1e-9, gt(0), lt(1), doc="relative tolerance on the residual norm"),
    _field("solver.atol", float, "1", 1e-11, gt(0), doc="absolute tolerance on the nondimensional residual norm"),
    _field("solver.max_iterations", int, "1", 25, ge(1), doc="Newton iterations allowed per load step"),
    _field("solver.accuracy", ("", "draft", "standard", "fine"), "", "",
           doc="accuracy preset (inflation, collapse, modes): sets the mesh size, element degree, geometric order (and for collapse steps per period, rho_inf) from measured ladders (`workbench.core.presets`, README \"What accuracy costs\"); a command-line override wins over the file (`--accuracy` over the file's resolution keys, `--set key` over the file's preset), and a resolution key that differs from the preset in the same place is an error; `\"\"`: none"),
    _field("solver.refactor_every", int, "1", 1, ge(1), le(1000),
           doc="static solves: reuse one Jacobian and its LU factorisation for this many Newton iterations, across load steps (modified Newton, same tolerances); 1: a new one every iteration"),
    _field("output.directory", str, "", "", doc="where results go; empty means `results/<scene.name>`"),
    _field("output.fields", bool, "", True, doc="write the solution fields"),
    _field("output.plots", bool, "", True, doc="write the plots"),
    _field("output.snapshot_every", int, "1", 10, ge(0), doc="collapse, rupture: write the fields every this many steps (`0`: only the first and last)"),
    _field("output.checkpoint_every", int, "1", 0, ge(0),
           doc="collapse: write a restart checkpoint every this many time steps (`0`: none); SIGTERM then checkpoints and stops, and `workbench run --resume` continues"),
    _field("ambient.pressure", float, "Pa", REQUIRED, ge(0), doc="ambient pressure P_0"),
    _field("gas.polytropic_index", float, "1", REQUIRED, gt(0), doc="polytropic exponent κ of the gas (1 isothermal, 1.4 adiabatic air)"),
    _field("liquid.density", float, "kg/m^3", REQUIRED, gt(0), doc="density ρ_L of the liquid"),
    _field("liquid.viscosity", float, "Pa s", 0.0, ge(0), doc="dynamic viscosity μ_L of the liquid"),
    _field("surface_tension.inner", float, "N/m", 0.0, ge(0), doc="surface tension γ_1 of the inner (gas-shell) interface"),
    _field("surface_tension.outer", float, "N/m", 0.0, ge(0), doc="surface tension γ_2 of the outer (shell-liquid) interface"),
    _field("ultrasound.amplitude", float, "Pa", REQUIRED, ge(0), doc="acoustic pressure amplitude P_A"),
    _field("ultrasound.frequency", float, "Hz", REQUIRED, gt(0), doc="driving frequency f"),
    _field("shell_viscosity.viscosity", float, "Pa s", REQUIRED, ge(0), doc="shear viscosity η_s of the shell"),
)

_BY_KEY: dict[str, Field] = {f.key: f for f in FIELDS}

# Derived values: dotted attribute of Scene, unit, meaning. Reported, never inputs.
DERIVED: tuple[tuple[str, str, str], ...] = (
    ("material.beta", "1", "ν/(1−2ν) = λ/(2μ)"),
    ("outer_ratio", "1", "R_O/R_I"),
    ("pressure_ratio", "1", "p/μ"),
    ("time_scale", "s", "sqrt(ρ R_I²/μ), the inertial time scale"),
    ("thickness", "m", "R_O − R_I, the shell thickness"),
)


# ------------------------------------------------------- generated dataclasses

def _section_class(section: str, **namespace: Any) -> type:
    rows = [(f.name, f.type) for f in FIELDS if f.section == section]
    cls = dataclasses.make_dataclass(section.title(), rows, frozen=True, namespace=namespace)
    cls.__module__ = __name__
    cls.__doc__ = SECTIONS[section]
    return cls


def _beta(material: Any) -> float | None:
    """ν/(1−2ν) = λ/(2μ), dimensionless; None for a model without ν."""
    return None if material.poisson_ratio is None else beta_from_poisson(material.poisson_ratio)


_CLASSES: dict[str, type] = {
    section: _section_class(section, **({"beta": property(_beta)} if section == "material" else {}))
    for section in SECTIONS
    if section != "scene"
}
Geometry = _CLASSES["geometry"]
Material = _CLASSES["material"]
Load = _CLASSES["load"]
Study = _CLASSES["study"]
Solver = _CLASSES["solver"]
Output = _CLASSES["output"]


class _SceneMethods:
    """Derived values and serialisation of a Scene."""

    @property
    def outer_ratio(self) -> float:
        """R_O/R_I, dimensionless."""
        return self.geometry.outer_radius / self.geometry.inner_radius

    @property
    def pressure_ratio(self) -> float | None:
        """p/μ, dimensionless; None without a shear modulus."""
        if self.material.shear_modulus is None:
            return None
        return self.load.inner_pressure / self.material.shear_modulus

    @property
    def time_scale(self) -> float | None:
        """sqrt(ρ R_I²/μ) in s; None without a shear modulus."""
        if self.material.shear_modulus is None:
            return None
        return math.sqrt(self.material.density * self.geometry.inner_radius**2 / self.material.shear_modulus)

    @property
    def effects_active(self) -> tuple[str, ...]:
        """The optional effects this scene declares, in schema order."""
        return tuple(name for name in EFFECTS if getattr(self, name) is not None)

    @property
    def thickness(self) -> float:
        """R_O − R_I in m."""
        return self.geometry.outer_radius - self.geometry.inner_radius

    @property
    def output_dir(self) -> Path:
        """output.directory, or results/<name> when it is empty (relative to the working directory)."""
        return Path(self.output.directory) if self.output.directory else Path("results") / self.name

    def derived(self) -> dict[str, float]:
        """The DERIVED values that apply to this scene's model, by dotted name, for reporting."""
        values = {key: operator.attrgetter(key)(self) for key, _, _ in DERIVED}
        return {key: value for key, value in values.items() if value is not None}

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The fully resolved scene, every default filled, in the file's nested layout.

        Keys that do not apply (another model's constants) and absent effects are left out,
        so the result loads back as the same scene."""
        out = {"scene": {f.name: getattr(self, f.name) for f in FIELDS if f.section == "scene"}}
        for section in _CLASSES:
            if (table := getattr(self, section)) is not None:
                out[section] = {k: v for k, v in dataclasses.asdict(table).items() if v is not None}
        return out

    def to_toml(self) -> str:
        """to_dict() as TOML, headed by comments giving the source and the derived values."""
        header = [f"# Resolved scene from {self.source}: every default filled in.",
                  "# Derived values (reported, not inputs):"]
        derived = self.derived()
        header += [f"#   {key} = {derived[key]:.6g}{'' if unit == '1' else ' ' + unit}  ({meaning})"
                   for key, unit, meaning in DERIVED if key in derived]
        return "\n".join(header) + "\n\n" + tomli_w.dumps(self.to_dict())


Scene = dataclasses.make_dataclass(
    "Scene",
    [(f.name, f.type) for f in FIELDS if f.section == "scene"]
    + [(section, cls) for section, cls in _CLASSES.items()]
    + [("source", Path, dataclasses.field(compare=False))],
    bases=(_SceneMethods,),
    frozen=True,
)
Scene.__module__ = __name__
Scene.__doc__ = (
    "A validated scene: the [scene] keys as attributes (name, description), one frozen "
    "dataclass per other section (geometry, material, ...), and source, the file it came "
    "from (ignored by ==)."
)


# ------------------------------------------------------------------ messages

def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, int):
        return f"integer {value}"
    if isinstance(value, float):
        return f"float {value!r}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return f"{type(value).__name__} {value}"


def _did_you_mean(matches: Sequence[str]) -> str:
    return f" (did you mean {matches[0]}?)" if matches else ""


def _suggest_key(key: str) -> str:
    section, _, name = key.rpartition(".")
    same_name = [f.key for f in FIELDS if f.name == name]
    in_section = difflib.get_close_matches(name, [f.name for f in FIELDS if f.section == section], n=1)
    anywhere = difflib.get_close_matches(key, list(_BY_KEY), n=1)
    return _did_you_mean(same_name or [f"{section}.{m}" for m in in_section] or anywhere)


def _suggest_section(section: str) -> str:
    same_name = [f.key for f in FIELDS if f.name == section]
    return _did_you_mean(same_name or difflib.get_close_matches(section, list(SECTIONS), n=1))


_NUMBER_WITH_UNIT = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*")
_PREFIXES = {"": 1.0, "G": 1e9, "M": 1e6, "k": 1e3, "c": 1e-2, "m": 1e-3,
             "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "n": 1e-9}


def _unit_hint(value: Any, unit: str) -> str:
    """A hint for a number written as text, e.g. '20 MPa' where Pa is expected."""
    match = isinstance(value, str) and _NUMBER_WITH_UNIT.fullmatch(value)
    if not match:
        return ""
    number, written = float(match[1]), match[2]
    if not written:
        return "; write the number without quotes"
    units = "dimensionless" if unit == "1" else unit
    prefix = written.removesuffix(unit) if unit != "1" and written.endswith(unit) else None
    if prefix in _PREFIXES:
        return f"; plain numbers are SI base units ({units}), so write {number * _PREFIXES[prefix]:.12g}"
    return f"; plain numbers are SI base units ({units}), so convert and drop the unit"


def _not_a_table(source: str, section: str, value: Any) -> SceneError:
    return _error(source, section, f"expected a table [{section}], got {_describe(value)}")


# ---------------------------------------------------------------- validation

def _convert(field: Field, value: Any) -> Any:
    """value as the field's Python type, or raise _Reject."""
    expected = field.type
    if expected is list:
        if not isinstance(value, list):
            raise _Reject(f"expected a list of numbers in {field.unit}, got {_describe(value)}")
        return tuple(_convert(dataclasses.replace(field, kind=float), item) for item in value)
    if expected is float:
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            what = "a number" if field.unit == "1" else f"a number in {field.unit}"
            raise _Reject(f"expected {what}, got {_describe(value)}{_unit_hint(value, field.unit)}")
        if not math.isfinite(value):
            raise _Reject(f"must be a finite number, got {value!r}")
        value = float(value)
    elif expected is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise _Reject(f"expected an integer, got {_describe(value)}{_unit_hint(value, field.unit)}")
        value = int(value)
    elif not isinstance(value, expected):
        noun = {bool: "true or false", str: "a string"}[expected]
        raise _Reject(f"expected {noun}, got {_describe(value)}")
    if isinstance(field.kind, tuple) and value not in field.kind:
        close = difflib.get_close_matches(value, field.kind, n=1) if isinstance(value, str) else []
        allowed = ", ".join(map(repr, field.kind))
        raise _Reject(f"must be one of {allowed}, got {value!r}{_did_you_mean([repr(c) for c in close])}")
    return value


def _check_structure(raw: dict[str, Any], source: str) -> None:
    for section, table in raw.items():
        if section not in SECTIONS:
            raise _error(source, section, f"unknown section{_suggest_section(section)}")
        if not isinstance(table, dict):
            raise _not_a_table(source, section, table)
        for name in table:
            key = f"{section}.{name}"
            if key not in _BY_KEY:
                raise _error(source, key, f"unknown key{_suggest_key(key)}")


def _resolve(raw: dict[str, Any], source: str, origins: dict[str, str]) -> dict[str, Any]:
    """Every field's value by dotted key: given values converted, defaults filled, all checked."""
    values: dict[str, Any] = {}
    for field in FIELDS:
        if field.section in EFFECTS and field.section not in raw:
            continue
        table = raw.get(field.section, {})
        try:
            if not field.applies(values):
                if field.name in table:
                    key, allowed = field.when
                    raise _Reject(f"applies only when {key} is {' or '.join(map(repr, allowed))}, "
                                  f"not {values[key]!r}; remove it")
                value = None
            elif field.name in table:
                value = _convert(field, table[field.name])
            elif field.default is REQUIRED:
                raise _error(source, field.section, f"missing required key {field.key}")
            elif field.default is FILE_STEM:
                value = Path(source).stem
            else:
                value = field.default
            for check in field.checks if value is not None else ():
                for item in (value if isinstance(value, tuple) and field.type is list else (value,)):
                    if reason := check.violation(item, values, field.unit):
                        raise _Reject(reason)
        except _Reject as reject:
            origin = f" (from override {origins[field.key]!r})" if field.key in origins else ""
            raise _error(source, field.key, f"{reject}{origin}") from None
        values[field.key] = value
    for effect, needs in EFFECT_NEEDS.items():
        missing = [need for need in needs if effect in raw and need not in raw]
        if missing:
            raise _error(source, effect, f"needs the [{'], ['.join(missing)}] table too, "
                         "the medium this effect acts through")
    if "gas" in raw and values["geometry.sector"] not in CLOSED_SECTORS:
        raise _error(source, "gas", f"needs a closed cavity, but geometry.sector = {values['geometry.sector']!r} "
                     f"is an open shell (its gas would escape); use {' or '.join(map(repr, CLOSED_SECTORS))}")
    if values["geometry.sector"] == "octant" and values["geometry.imperfection"] and values["geometry.imperfection_degree"] % 2:
        raise _error(source, "geometry.imperfection_degree", f"an odd degree ({values['geometry.imperfection_degree']}) "
                     "is not symmetric about z = 0, which the octant's symmetry plane imposes; use an even degree or "
                     "geometry.sector = \"full\"")
    return values


def _apply_preset(raw: dict[str, Any], source: str, origins: dict[str, str]) -> dict[str, Any]:
    """raw with the resolution keys of its ``solver.accuracy`` preset filled in.

    An override (``--set``, ``--accuracy``) wins over the file: a preset given on the command line replaces the
    file's resolution keys, a key given on the command line replaces the file's preset's. A key that differs
    from the preset in the same place (both in the file, or both overrides) is an error naming both."""
    name = raw.get("solver", {}).get("accuracy", "")
    if not name or not isinstance(name, str) or name not in _BY_KEY["solver.accuracy"].kind:
        return raw  # none, or invalid: _resolve names the field
    from workbench.core.presets import preset_settings

    study = raw.get("study", {}).get("type")
    origin = f" (from override {origins['solver.accuracy']!r})" if "solver.accuracy" in origins else ""
    try:
        settings = preset_settings(study, name)
    except ValueError as error:
        raise _error(source, "solver.accuracy", f"{error}{origin}") from None
    radius = raw.get("geometry", {}).get("inner_radius")
    raw = {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}
    for key, value in settings.items():
        if key == "geometry.mesh_size":
            if not isinstance(radius, (int, float)):
                continue  # _resolve reports the missing or bad radius
            value = value * radius
        field = _BY_KEY[key]
        table = raw.setdefault(field.section, {})
        if field.name in table and (key in origins) == bool(origin):
            given = table[field.name]
            same = isinstance(given, (int, float)) and isinstance(value, (int, float)) and math.isclose(given, value, rel_tol=1e-9)
            if not (same or given == value):
                given_origin = f" (from override {origins[key]!r})" if key in origins else ""
                raise _error(source, key, f"{given!r}{given_origin} conflicts with solver.accuracy = {name!r}{origin}, "
                             f"which sets {key} = {value!r}; remove one of the two")
        if field.name not in table or key not in origins:
            table[field.name] = value
    return raw


def _override_value(text: str, field: Field) -> Any:
    """The value of a key=value override: TOML if it parses, else the bare text."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text.strip()
    if set(parsed) != {"v"} or (field.type is str and not isinstance(parsed["v"], str)):
        return text.strip()
    return parsed["v"]


def _apply_overrides(raw: dict[str, Any], overrides: Sequence[str],
                     source: str) -> tuple[dict[str, Any], dict[str, str]]:
    """A copy of raw with the overrides set, and the override text by dotted key."""
    raw = {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}
    origins: dict[str, str] = {}
    for text in overrides:
        key, sep, value = text.partition("=")
        key = key.strip()
        if not sep:
            raise _error(source, f"override {text!r}", "expected key=value")
        field = _BY_KEY.get(key)
        if field is None:
            raise _error(source, f"override {text!r}", f"unknown key {key}{_suggest_key(key)}")
        table = raw.setdefault(field.section, {})
        if not isinstance(table, dict):
            raise _not_a_table(source, field.section, table)
        table[field.name] = _override_value(value, field)
        origins[key] = text
    return raw, origins


# ---------------------------------------------------------------- public API

def scene_from_dict(raw: dict[str, Any], source: str = "<dict>",
                    overrides: Sequence[str] = ()) -> Scene:
    """Validate a parsed scene (nested tables, as from tomllib) after applying key=value overrides."""
    if not isinstance(raw, dict):
        raise SceneError(f"{source}: expected a table of sections, got {_describe(raw)}")
    raw, origins = _apply_overrides(raw, overrides, source)
    _check_structure(raw, source)
    raw = _apply_preset(raw, source, origins)
    values = _resolve(raw, source, origins)
    sections = {
        section: cls(**{f.name: values[f.key] for f in FIELDS if f.section == section})
        if section not in EFFECTS or section in raw else None
        for section, cls in _CLASSES.items()
    }
    top = {f.name: values[f.key] for f in FIELDS if f.section == "scene"}
    return Scene(**top, **sections, source=Path(source))


def load_scene(path: str | Path, overrides: Sequence[str] = ()) -> Scene:
    """Read, override and validate a scene file; raise SceneError with a one-line message."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{source}: no such scene file") from None
    except UnicodeDecodeError:
        raise SceneError(f"{source}: not UTF-8 text") from None
    except OSError as exc:
        raise SceneError(f"{source}: cannot read: {exc.strerror}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: invalid TOML: {' '.join(str(exc).split())}") from None
    return scene_from_dict(raw, source, overrides)


def _toml_value(value: Any) -> str:
    if isinstance(value, (list, tuple)):  # on one line, for a table cell
        return "[" + ", ".join(map(_toml_value, value)) + "]"
    return tomli_w.dumps({"v": value}).partition("=")[2].strip()


def _allowed(field: Field) -> str:
    if isinstance(field.kind, tuple):
        return ", ".join(f"`{_toml_value(v)}`" for v in field.kind)
    if field.type is bool:
        return "`true`, `false`"
    rules = " and ".join(check.describe() for check in field.checks)
    if field.type is list:
        return f"a list of numbers, each {rules}" if rules else "a list of numbers"
    return rules or {float: "any finite number", int: "any integer", str: "any text"}[field.type]


def _condition(field: Field) -> str:
    if field.when is None:
        return ""
    key, allowed = field.when
    return f" (only when `{key}` is {' or '.join(f'`{_toml_value(v)}`' for v in allowed)})"


def _default(field: Field) -> str:
    return repr(field.default) if isinstance(field.default, _Sentinel) else f"`{_toml_value(field.default)}`"


_PREAMBLE = """\
Scene files (`runs/*.toml`) are TOML with the tables below; any other table or key is an error.
Plain numbers are SI base units (m, Pa, kg/m^3, s; unit `1` means dimensionless), so write
`20e6`, not `"20 MPa"`. Nondimensional values are derived from these inputs and reported,
never assumed. Any key can be overridden with `--set section.key=value`; the value is read as
TOML, or as bare text if it is not valid TOML, and is validated like the file."""


def reference_markdown() -> str:
    """The "Scene reference" documentation, generated from the schema."""
    lines = ["## Scene reference", "", _PREAMBLE, ""]
    for section, doc in SECTIONS.items():
        if section in EFFECTS:
            doc += " Optional: the effect is simulated only when this table is present."
            doc += "".join(f" Needs [{need}]." for need in EFFECT_NEEDS.get(section, ()))
            doc += " Needs a closed shell (`geometry.sector` octant or full)." if section == "gas" else ""
        lines += [f"### [{section}]", "", doc, "",
                  "| Key | Unit | Default | Allowed | Meaning |", "|---|---|---|---|---|"]
        lines += [f"| `{f.key}` | {f.unit or '—'} | {_default(f)} | {_allowed(f)} | {f.doc}{_condition(f)} |"
                  for f in FIELDS if f.section == section]
        lines.append("")
    lines += ["### Derived values", "",
              "Computed from the inputs and reported by every run (attributes of the loaded scene).", "",
              "| Name | Unit | Meaning |", "|---|---|---|"]
    lines += [f"| `{key}` | {unit} | {meaning} |" for key, unit, meaning in DERIVED]
    return "\n".join(lines) + "\n"
