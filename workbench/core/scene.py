"""Scene files: the TOML description of one run, its schema rows, domain rules and loader.

A scene file (``runs/*.toml``) has one table per section. ``SECTIONS`` names the sections and the
rows below hold one ``Field`` per key (dotted key, type, unit, default, checks, doc); the engine that
converts, checks and overrides them is ``workbench.core.schema``, the "Scene reference"
documentation is ``workbench.core.scene_docs``. Adding a key is adding one row, and adding a section
is one ``SECTIONS`` entry plus its rows. The ``study.*`` rows only one study reads are that study's
(``Study.fields``, ``workbench.studies``): ``workbench.core.scene_format`` adds them and loads files.

Plain numbers are SI base units. Nondimensional values (``material.beta``,
``outer_ratio``, ``pressure_ratio``) are derived from the inputs and reported,
never read from the file.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from workbench.core.schema import (
    FILE_STEM,
    REQUIRED,
    Field,
    Pattern,
    error,
    field,
    ge,
    gt,
    le,
    lt,
)

# ---------------------------------------------------------------- the rows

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
# implements in its Study.effects and refuses any other.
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
_OPEN = ("geometry.sector", ("open-quarter",))

_NAME = Pattern(r"[^/\\.][^/\\]*", "a plain name (not empty, no `/` or `\\`, not starting with `.`)")

# The rows of the sections before [study].
ROWS_BEFORE_STUDY: tuple[Field, ...] = (
    field("scene.name", str, "", FILE_STEM, _NAME, doc="name of the run; results go to `results/<scene.name>` by default"),
    field("scene.description", str, "", "", doc="free text: what the scene is for"),
    field("geometry.inner_radius", float, "m", REQUIRED, gt(0), doc="inner radius R_I of the undeformed shell"),
    field("geometry.outer_radius", float, "m", REQUIRED, gt("geometry.inner_radius"),
          doc="outer radius R_O of the undeformed shell"),
    field("geometry.sector", ("octant", "full", "open-quarter"), "", "octant",
          doc="mesh one octant (with symmetry conditions), the full sphere, or a quarter (x, y ≥ 0, two symmetry planes) of "
              "the open shell with its south cap removed (study `open-angle`)"),
    field("geometry.rim_angle", float, "rad", REQUIRED, gt(0), lt(math.pi),
          doc="reference polar angle Θ_op of the rim, from the north pole: the cap Θ > Θ_op around the south pole is removed "
              "(opening angle π − Θ_op)", when=_OPEN),
    field("geometry.support_angle", float, "rad", 0.1, gt(0), lt("geometry.rim_angle"),
          doc="half-angle of the polar patch of the inner face that `load.support = \"pole-patch\"` holds; the mesh is split "
              "there", when=_OPEN),
    field("geometry.rim_refinement", float, "1", 3.0, ge(1), le(4),
          doc="element size on the rim is the in-plane size over this, graded back to the in-plane size 0.3 R_I from the rim",
          when=_OPEN),
    field("geometry.mesh_size", float, "m", 0.0, ge(0), lt("geometry.outer_radius"),
          doc="target in-plane element size; `0` means automatic: min(4 (R_O − R_I), 0.15 R_I), one P2 element through a thin "
              "shell (0.15 R_I on the layered mesh of a shell thinner than 0.01 R_I, see `geometry.thickness_layers`)"),
    field("geometry.geometric_order", (1, 2), "1", 2, doc="polynomial order of the cell geometry (2: curved cells)"),
    field("geometry.cell", ("tetrahedron",), "", "tetrahedron", doc="cell type of the mesh"),
    field("geometry.thickness_layers", int, "1", 0, ge(0), le(8),
          doc="`0`: automatic, gmsh's unstructured tetrahedra, except for a shell thinner than 0.01 R_I with an automatic "
              "`geometry.mesh_size`, which gets one layer at 0.15 R_I; N ≥ 1: the inner face's triangles extruded radially "
              "through the thickness in N layers of prisms, three tetrahedra each (no sliver cells: for shells much thinner "
              "than `geometry.mesh_size`)",
          when=("geometry.sector", CLOSED_SECTORS)),
    field("geometry.imperfection", float, "1", 0.0, ge(0), le(0.5),
          doc="amplitude of a shape imperfection, relative to the thickness R_O − R_I: every mesh node is moved radially by "
              "this × (R_O − R_I) × P_n(cos Θ), n = `geometry.imperfection_degree` (`0`: the perfect sphere)",
          when=("geometry.sector", CLOSED_SECTORS)),
    field("geometry.imperfection_degree", int, "1", 2, ge(1), le(30),
          doc="degree n of the Legendre polynomial of the imperfection (axisymmetric about z); an octant admits only even n",
          when=("geometry.sector", CLOSED_SECTORS)),
    field("material.model", ("neo-hookean", "liquid-crystal"), "", "neo-hookean",
          doc="the shell's model: the compressible neo-Hookean solid of the 3D studies, or the thin liquid-crystal shell of "
              "the reduced Rayleigh-Plesset model (thesis ch. 4)"),
    field("material.shear_modulus", float, "Pa", REQUIRED, gt(0), doc="shear modulus μ", when=_NEO_HOOKEAN),
    field("material.poisson_ratio", float, "1", REQUIRED, gt(-1), lt(0.5), doc="Poisson's ratio ν", when=_NEO_HOOKEAN),
    field("material.density", float, "kg/m^3", REQUIRED, gt(0), doc="mass density ρ of the shell"),
    field("material.leslie_viscosity", float, "Pa s", REQUIRED, ge(0),
          doc="Leslie combination α = 4/3 (α_1 + α_5 + α_6) of the shell (thesis 4.43); MBBA: 0.035", when=_LIQUID_CRYSTAL),
    field("material.isotropic_viscosity", float, "Pa s", 0.0, ge(0),
          doc="isotropic Leslie viscosity α_4 (MBBA: 0.0826); only `study.equation = \"corrected\"` has its interface stress, "
              "the thesis's (4.43) drops it",
          when=_LIQUID_CRYSTAL),
    field("material.splay_constant", float, "N", REQUIRED, ge(0),
          doc="splay elastic constant K_1 of the liquid crystal (thesis 4.31)",
          when=_LIQUID_CRYSTAL),
    field("load.inner_pressure", float, "Pa", REQUIRED,
          doc="pressure p on the inner surface; positive inflates", when=_NEO_HOOKEAN),
    field("load.outer_pressure", float, "Pa", 0.0,
          doc="pressure on the outer surface, positive pushing inward; a follower load, only built when nonzero (buckling, "
              "modes)"),
    field("load.rim_mode", ("traction", "self-equilibrated", "displacement"), "", "traction",
          doc="open shell: `traction`, the Cauchy tension `load.rim_traction` on the deformed rim (3.70); "
              "`self-equilibrated`, the nominal traction the removed cap carried in the inflated full shell (from the 1D "
              "solution at `load.inner_pressure`); `displacement`, the rim turned by `load.rim_closing_angle`, the hoop "
              "stress reported as its reaction", when=_OPEN),
    field("load.rim_closing_angle", float, "rad", 0.0, gt(-0.5), lt(0.5),
          doc="open shell, `rim_mode = \"displacement\"`: every rim node is moved to polar angle Θ_op + this at its reference "
              "radius (positive closes the opening)", when=_OPEN),
    field("load.rim_traction", float, "Pa", 0.0,
          doc="open shell, `rim_mode = \"traction\"`: normal Cauchy traction τ_θθ = p̂ μ on the deformed rim, positive pulling "
              "the rim open (tension)", when=_OPEN),
    field("load.support", ("none", "pole-patch"), "", "none",
          doc="open shell: `pole-patch` holds u_z = 0 on the inner face within `geometry.support_angle` of the north pole; "
              "`none` refuses loads with a nonzero axial resultant (no static equilibrium)", when=_OPEN),
)

# The study.* rows every study reads; study.type, whose values the registry lists, comes first.
COMMON_STUDY_ROWS: tuple[Field, ...] = (
    field("study.load_steps", int, "1", 10, ge(1), doc="number of equal load increments"),
    field("study.max_cutbacks", int, "1", 6, ge(0), doc="times a failed load increment may be cut back before the study fails"),
    field("study.reference_tolerance", float, "1", 1e-3, gt(0),
          doc="largest relative error against the study's exact reference of the same model (1D inflation, breathing root, "
              "full-shell state of an open shell) before the summary's `reference_check` fails and run.log warns: a converged "
              "but unresolved discretisation"),
)

# The rows of the sections after [study].
ROWS_AFTER_STUDY: tuple[Field, ...] = (
    field("solver.element_degree", (1, 2), "1", 2, doc="polynomial degree of the displacement element"),
    field("solver.quadrature_degree", int, "1", 4, ge(1), le(8), doc="quadrature degree of the weak form"),
    field("solver.formulation", ("auto", "displacement", "mixed"), "", "auto",
          doc="`displacement`: u alone (locks as ν → 1/2); `mixed`: u with a P1 pressure (Taylor-Hood; free of locking and "
              "overflow near ν = 1/2; inflation and modes studies, P2 only); `auto`: mixed from ν = 0.495 up "
              "(`workbench.solvers.mixed`, README \"Near-incompressible shells\")", when=_NEO_HOOKEAN),
    field("solver.linear_solver", ("mumps", "superlu_dist", "gmres-gamg", "gmres-pmg"), "", "mumps",
          doc="linear solver of each Newton step: direct LU, GMRES with GAMG, or FGMRES with a P2 -> P1 multigrid "
              "whose P1 level MUMPS solves (gmres-pmg, for meshes too large for LU)"),
    field("solver.mumps_ordering", ("amd", "amf", "pord", "qamd", "auto"), "", "amf",
          doc="MUMPS fill-reducing ordering (ICNTL(7)); Debian's MUMPS has no METIS or SCOTCH; PORD needs 15 % fewer flops "
              "than AMF on the headline shell at h = 0.05 R_I but was not faster in two measured runs "
              "(benchmarks/inflation.py)"),
    field("solver.line_search", ("basic", "bt", "l2"), "", "basic",
          doc="PETSc SNES line search; basic = full Newton steps, with load cutback on failure (bt damps thin shells to ~25 "
              "iterations a step)"),
    field("solver.rtol", float, "1", 1e-9, gt(0), lt(1), doc="relative tolerance on the residual norm"),
    field("solver.atol", float, "1", 1e-11, gt(0), doc="absolute tolerance on the nondimensional residual norm"),
    field("solver.max_iterations", int, "1", 25, ge(1), doc="Newton iterations allowed per load step"),
    field("solver.accuracy", ("", "draft", "standard", "fine"), "", "",
          doc="accuracy preset (inflation, collapse, modes): sets the mesh size, element degree, geometric order (and for "
              "collapse steps per period, rho_inf) from measured ladders (`workbench.core.presets`, README \"What accuracy "
              "costs\"); a command-line override wins over the file (`--accuracy` over the file's resolution keys, `--set key` "
              "over the file's preset), and a resolution key that differs from the preset in the same place is an error; "
              "`\"\"`: none"),
    field("solver.refactor_every", int, "1", 1, ge(1), le(1000),
          doc="static solves: reuse one Jacobian and its LU factorisation for this many Newton iterations, across load steps "
              "(modified Newton, same tolerances); 1: a new one every iteration"),
    field("output.directory", str, "", "", doc="where results go; empty means `results/<scene.name>`"),
    field("output.fields", bool, "", True, doc="write the solution fields"),
    field("output.plots", bool, "", True, doc="write the plots"),
    field("output.renders", bool, "", True,
          doc="collapse, modes, open-angle: draw pictures of the shell with ParaView (pvbatch) from the fields file, where "
              "ParaView is installed (`shell_*.png`, `mode_*.png`); needs `output.fields`"),
    field("output.animation", bool, "", False,
          doc="collapse: also join every fields snapshot into `collapse.gif` (ParaView and imageio; about 0.3 s a "
              "snapshot, so off by default); needs `output.renders`"),
    field("output.snapshot_every", int, "1", 10, ge(0),
          doc="collapse, rupture: write the fields every this many steps (`0`: only the first and last)"),
    field("output.checkpoint_every", int, "1", 0, ge(0),
          doc="collapse, rupture: write a restart checkpoint every this many time steps (`0`: none); SIGTERM then checkpoints and "
              "stops, and `workbench run --resume` continues"),
    field("ambient.pressure", float, "Pa", REQUIRED, ge(0), doc="ambient pressure P_0"),
    field("gas.polytropic_index", float, "1", REQUIRED, gt(0),
          doc="polytropic exponent κ of the gas (1 isothermal, 1.4 adiabatic air)"),
    field("liquid.density", float, "kg/m^3", REQUIRED, gt(0), doc="density ρ_L of the liquid"),
    field("liquid.viscosity", float, "Pa s", 0.0, ge(0), doc="dynamic viscosity μ_L of the liquid"),
    field("liquid.max_degree", int, "1", 0, ge(0), le(64),
          doc="modes, collapse: the liquid's added mass of the shapes of degree 1..N on the outer face (linear "
              "potential flow, ρ_L R_O/(n + 1) per area, on top of the breathing motion's Rayleigh-Plesset pressure); "
              "`0`: automatic, every degree the mesh resolves, N = π R_O/h for element size h, lowered until the "
              "terms number at most 300 (N = 16 on a full shell)"),
    field("surface_tension.inner", float, "N/m", 0.0, ge(0), doc="surface tension γ_1 of the inner (gas-shell) interface"),
    field("surface_tension.outer", float, "N/m", 0.0, ge(0), doc="surface tension γ_2 of the outer (shell-liquid) interface"),
    field("ultrasound.amplitude", float, "Pa", REQUIRED, ge(0), doc="acoustic pressure amplitude P_A"),
    field("ultrasound.frequency", float, "Hz", REQUIRED, gt(0), doc="driving frequency f"),
    field("shell_viscosity.viscosity", float, "Pa s", REQUIRED, ge(0), doc="shear viscosity η_s of the shell"),
)

# Derived values: dotted attribute of Scene, unit, meaning. Reported, never inputs.
DERIVED: tuple[tuple[str, str, str], ...] = (
    ("material.beta", "1", "ν/(1−2ν) = λ/(2μ)"),
    ("outer_ratio", "1", "R_O/R_I"),
    ("pressure_ratio", "1", "p/μ"),
    ("time_scale", "s", "sqrt(ρ R_I²/μ), the inertial time scale"),
    ("thickness", "m", "R_O − R_I, the shell thickness"),
)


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
        out = {"scene": {f.name: getattr(self, f.name) for f in ROWS_BEFORE_STUDY if f.section == "scene"}}
        for section in (s for s in SECTIONS if s != "scene"):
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
    [(f.name, f.type) for f in ROWS_BEFORE_STUDY if f.section == "scene"]
    + [(section, section.title()) for section in SECTIONS if section != "scene"]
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


# ---------------------------------------------------------------- domain rules

#: Thinnest meshed shell, (R_O - R_I)/R_I, whose thickness double-precision coordinates in units of R_I still
#: resolve (their rounding, 2e-16, is then 2e-8 of the thickness); the reduced models have no mesh.
MIN_THICKNESS_RATIO = 1e-8


def check_scales(values: dict[str, Any], source: str) -> None:
    """The nondimensional numbers and SI scales a run is stated in must be finite, nonzero doubles."""
    inner, outer = values["geometry.inner_radius"], values["geometry.outer_radius"]
    keys = "geometry.inner_radius, geometry.outer_radius"
    with np.errstate(all="ignore"):
        ratio = np.float64(outer) / np.float64(inner)
        if not np.isfinite(ratio**3):
            raise error(source, "geometry.outer_radius", f"R_O/R_I = {ratio:.3g}: its cube (in the volumes and the "
                        "references) overflows double precision; this is no shell")
        if ratio - 1.0 < MIN_THICKNESS_RATIO and values["material.model"] == "neo-hookean":  # meshed in units of R_I
            raise error(source, "geometry.outer_radius", f"(R_O - R_I)/R_I = {ratio - 1.0:.3g} is below "
                        f"{MIN_THICKNESS_RATIO:g}: coordinates in units of R_I cannot resolve the thickness")
        mu = values.get("material.shear_modulus")
        if mu is None:
            return
        scales = {"energy scale mu R_I^3": mu * np.float64(inner) ** 3,
                  "time scale sqrt(rho R_I^2/mu)": np.sqrt(values["material.density"] * np.float64(inner) ** 2 / mu),
                  "pressure ratio p/mu": np.float64(values.get("load.inner_pressure") or 0.0) / mu}
    for name, value in scales.items():
        if not np.isfinite(value) or (value == 0 and "pressure" not in name):
            raise error(source, f"{keys}, material.shear_modulus, material.density, load.inner_pressure",
                        f"the {name} is {value:g} in double precision; use SI base units (m, Pa, kg/m^3)")


def check_rules(values: dict[str, Any], raw: dict[str, Any], source: str) -> None:
    """The rules between keys and sections that single rows cannot state."""
    check_scales(values, source)
    for effect, needs in EFFECT_NEEDS.items():
        missing = [need for need in needs if effect in raw and need not in raw]
        if missing:
            raise error(source, effect, f"needs the [{'], ['.join(missing)}] table too, "
                        "the medium this effect acts through")
    if "gas" in raw and values["geometry.sector"] not in CLOSED_SECTORS:
        raise error(source, "gas", f"needs a closed cavity, but geometry.sector = {values['geometry.sector']!r} "
                    f"is an open shell (its gas would escape); use {' or '.join(map(repr, CLOSED_SECTORS))}")
    if values["geometry.sector"] == "octant" and values["geometry.imperfection"] and values["geometry.imperfection_degree"] % 2:
        raise error(source, "geometry.imperfection_degree", f"an odd degree ({values['geometry.imperfection_degree']}) "
                    "is not symmetric about z = 0, which the octant's symmetry plane imposes; use an even degree or "
                    "geometry.sector = \"full\"")
