"""What a run of a scene costs, estimated from the scene alone: cells, DOFs, peak memory and time steps.

``estimate`` builds no mesh and imports neither gmsh nor DOLFINx (about a millisecond; a collapse with effects whose
end and step are not both in seconds takes its period from workbench.core.spherical, which does import them), so
``prepare`` can refuse, before anything is meshed, a run this machine cannot finish (``refuse_large``: more memory
than is available, more than MAX_STEPS time steps, more cells or DOFs than 32-bit indices count); ``--allow-large``
skips the refusal. ``workbench check`` prints the estimate; ``workbench run`` logs it and writes it to summary.json.

Cells (lengths in units of R_I, h the in-plane element size): gmsh meshes a shell one element thick (t below about
1.5 h) with CELLS_PER_TRIANGLE tetrahedra per triangle of its mid surface, and a thicker one like a solid, one cell
per BULK_CELL_VOLUME h^3; the estimate is the larger. A surface of area A bounded by curves of length L gets
A / (TRIANGLE_AREA h^2) + EDGE_TRIANGLES L / h triangles; the open shell's size is graded toward its rim as
geometry/open_shell.py grades it; a layered mesh has 3 tetrahedra per inner-face triangle and layer. Vertices come
from the cells and the boundary vertices, edges from Euler's relation, DOFs from the element degree (3 per vector
node, and a P1 pressure per vertex in the mixed form). Against 33 gmsh 4.8 meshes of the shipped scenes
(h = 0.01-0.5 R_I, R_O/R_I = 1.002-3, every sector) the estimate is 0.89-1.17x the cells, 0.89-1.15x the P2 and
0.87-1.26x the P1 DOFs, for example:

    | mesh (scene)                            | h / R_I | cells  | estimate | P2 dofs | estimate |
    |-----------------------------------------|---------|--------|----------|---------|----------|
    | octant, R_O/R_I = 1.02 (inflation)      | 0.08    | 1 965  | 1 994    | 12 330  | 13 025   |
    | octant, R_O/R_I = 1.02                  | 0.014   | 60 969 | 63 132   | 365 292 | 396 643  |
    | octant, R_O/R_I = 3                     | 0.12    | 38 778 | 42 585   | 172 191 | 187 512  |
    | full (modes_full)                       | 0.1     | 10 297 | 10 394   | 61 527  | 68 409   |
    | open quarter, Θ_op = 2π/3 (open_angle)  | 0.08    | 3 828  | 4 034    | 23 895  | 26 183   |
    | layered, 8 layers (hard/excessive_step) | 0.3     | 1 440  | 1 295    | 7 089   | 6 306    |

Memory is the peak resident set of a serial run: BASE_MEMORY plus the larger of meshing and solving, times
MEMORY_MARGIN. A MUMPS solve (superlu_dist is taken to cost the same; not measured) needs
LU_BYTES_PER_DOF (N / 1e5)^LU_DOF_EXPONENT k^LU_LAYER_EXPONENT bytes per DOF, N the DOFs and k the elements
through the thickness, fitted to within 0.84-1.16x on nine inflations (one load step, P2, AMF ordering) of
1.2e4-3.7e5 DOFs, k = 1-11; the mixed form, time stepping and the iterative solvers scale it, and the mode
classifier's dense harmonic basis (modes, buckling, a collapse's modal check) and a collapse's inner-face degree
fit add a fixed amount per sampled face point. Measured with /usr/bin/time -v (24 runs, all below the estimate,
which is 1.04-1.71x the peak):

    | run                                      | dofs    | peak    | estimate |
    |------------------------------------------|---------|---------|----------|
    | inflation, R_O/R_I = 1.02, h = 0.08      | 12 330  | 0.30 GB | 0.32 GB  |
    | inflation, R_O/R_I = 1.02, h = 0.014     | 365 292 | 3.84 GB | 5.43 GB  |
    | inflation, R_O/R_I = 1.1, h = 0.03       | 167 934 | 2.97 GB | 3.30 GB  |
    | inflation, R_O/R_I = 3, h = 0.2          | 40 788  | 0.88 GB | 1.30 GB  |
    | inflation, R_O/R_I = 3, h = 0.12         | 172 191 | 5.89 GB | 7.35 GB  |
    | inflation, h = 0.025, gmres-gamg / -pmg  | 114 963 | 0.84 / 0.55 GB | 1.04 / 0.65 GB |
    | mixed (hard/incompressible), h = 0.025   | 114 963 | 1.60 GB | 2.39 GB  |
    | P1 (hard/p1_one_element), h = 0.01       | 151 728 | 1.56 GB | 2.48 GB  |
    | modes, h = 0.04                          | 46 677  | 5.60 GB | 7.17 GB  |
    | collapse, h = 0.04                       | 46 677  | 1.07 GB | 1.39 GB  |
    | rupture, h = 0.04                        | 90 702  | 1.65 GB | 2.31 GB  |

Along one thick shell the measured growth (peak ~ N^1.48) is steeper than the fit's, so far beyond 1.7e5 DOFs of a
thick shell only the margin is left. Runs on several ranks are not modelled (each rank adds BASE_MEMORY).

Time steps (collapse, rupture): the end time over the step, from ``study.end_time`` or ``study.end_periods`` and
``study.time_step`` or ``study.steps_per_period``, the period being the linear breathing period the study uses (with
effects, the thin-shell period of shell, gas and liquid); an adaptive step counts its initial step. The
liquid-crystal studies and the shape-stability study have no mesh and choose their own steps: only the base memory
is estimated.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import asdict, dataclass

import numpy as np

from workbench.core import liquid_degrees
from workbench.core.scene import Scene
from workbench.core.schema import error
from workbench.references import breathing

#: Triangles of gmsh's surface mesh: one per TRIANGLE_AREA h^2 of area, plus EDGE_TRIANGLES per length h of the
#: patch's boundary curves (fitted on the octant's inner face at h = 0.03-0.3, 60-4 300 triangles, within 4 %).
TRIANGLE_AREA = 0.42
EDGE_TRIANGLES = 0.79
#: Tetrahedra per mid-surface triangle of a shell gmsh meshes one element thick (3.06-3.19 measured, t/h = 0.13-1.4).
CELLS_PER_TRIANGLE = 3.1
#: Volume of one of gmsh's tetrahedra of a solid, in h^3 (0.16-0.20 measured, t/h = 2-17).
BULK_CELL_VOLUME = 0.185
#: Vertices of an unstructured tetrahedral mesh: per cell and per boundary vertex (fitted, within 10 %).
VERTICES_PER_CELL = 0.148
VERTICES_PER_BOUNDARY_VERTEX = 0.72

#: These repeat rules of modules that import gmsh or DOLFINx (tests/test_cost.py keeps them equal): the automatic
#: mesh size min(4 t, 0.15) (geometry.shell.default_mesh_size), the layered mesh below that thickness
#: (geometry.layered_shell), the open shell's rim grading distance, the mixed form's ν (workbench.solvers.mixed).
AUTOMATIC_SIZE_THICKNESSES, AUTOMATIC_SIZE_CAP = 4.0, 0.15
LAYERED_BELOW_THICKNESS, LAYERED_MESH_SIZE = 0.01, 0.15
GRADING_DISTANCE = 0.3
MIXED_FROM_POISSON = 0.495

#: Resident memory of a run before its mesh (interpreter, DOLFINx, PETSc, compiled forms): 0.19 GB measured.
BASE_MEMORY = 0.2e9
#: gmsh and the distributed mesh, per cell (1.1-1.3 kB measured at 8.6e3-1.9e5 cells).
MESH_BYTES_PER_CELL = 1.5e3
#: MUMPS LU and the Newton solver: bytes per DOF at 1e5 DOFs and its growth with DOFs and elements through the thickness.
LU_BYTES_PER_DOF, LU_DOF_EXPONENT, LU_LAYER_EXPONENT = 8.9e3, 0.113, 0.46
#: Bytes per DOF of the iterative solvers (GMRES-GAMG 5.4 kB, FGMRES-PMG with its P1 level's LU 2.9 kB measured).
ITERATIVE_BYTES_PER_DOF = {"gmres-gamg": 5.4e3, "gmres-pmg": 2.9e3}
#: The mixed form's saddle-point LU (1.35-1.44x measured) and time stepping (a second matrix and the integrator's
#: vectors; 1.7-1.9x), against the static displacement solve.
MIXED_FACTOR = 1.45
TIME_STEPPING_FACTOR = 1.9
#: Per outer-face point on the whole sphere: the mode classifier's basis (866 columns, about 6 dense copies at
#: its QR; 116-124 kB measured); per inner-face point: the collapse's degree fit (289 columns; 3.8-4 kB).
MODE_BASIS_BYTES_PER_POINT = 125e3
DEGREE_FIT_BYTES_PER_POINT = 4.5e3
#: Per DOF and rank-one term of the liquid's shape added mass (workbench.fem.liquid_shapes), by study: in the modes
#: study the harmonics' load vectors, their solves kept for the Woodbury identity, and the modal inertia count's
#: solves; in a collapse the load vectors, the residual's dense copy of them, the Woodbury identity's B and Z, and
#: the two dense matrices of its multi-right-hand-side solve (six copies of 8 bytes; 56 bytes measured: the peak of
#: the headline's octant in water with 230 terms against none).
LIQUID_SHAPE_BYTES_PER_DOF_TERM = {"modes": 24.0, "collapse": 56.0}


def liquid_shape_terms(scene: Scene) -> int:
    """The rank-one terms of the liquid's shape added mass (workbench.core.liquid_degrees' rules)."""
    g = scene.geometry
    ratio = scene.outer_ratio
    degree = scene.liquid.max_degree
    if not degree:
        h = g.mesh_size / g.inner_radius if g.mesh_size else min(AUTOMATIC_SIZE_THICKNESSES * (ratio - 1.0),
                                                                   AUTOMATIC_SIZE_CAP)
        degree = liquid_degrees.automatic_max_degree(ratio, h, g.sector)
    return len(liquid_degrees.sector_harmonics(g.sector, degree))


#: The estimate over the fit, so that every measured run is below it.
MEMORY_MARGIN = 1.25

#: Refused without --allow-large: more time steps than this, or more cells or DOFs than 32-bit indices count
#: (PETSc here has 32-bit PetscInt; DOLFINx numbers a rank's entities in int32).
MAX_STEPS = 10**6
MAX_INDEX = 2**31 - 1


@dataclass(frozen=True)
class Cost:
    """The estimate of one serial run: cells and DOFs of its mesh (None: no mesh), peak memory, time steps (None: no
    fixed time stepping)."""

    cells: int | None
    dofs: int | None
    memory_bytes: int
    steps: int | None

    def describe(self) -> str:
        """One compact line, e.g. ``1 994 cells, 13 025 dofs, 0.478 GB, 150 steps``."""
        parts = [] if self.cells is None else [f"{_count(self.cells)} cells", f"{_count(self.dofs)} dofs"]
        parts.append(f"{self.memory_bytes / 1e9:.3g} GB")
        if self.steps is not None:
            parts.append(f"{_count(self.steps)} steps")
        return ", ".join(parts)

    def as_dict(self) -> dict:
        return asdict(self)


def _count(n: int) -> str:
    """``12 330``, or ``7.2e+09`` from 10^7 up."""
    return f"{n:,}".replace(",", " ") if n < 10**7 else f"{n:.2g}"


@dataclass(frozen=True)
class _Mesh:
    """Counts of a mesh of the scene's sector: cells, vertices, edges, the outer and inner face's nodes of the
    displacement (whole sphere, as the harmonic fits sample them), elements through the thickness."""

    cells: float
    vertices: float
    edges: float
    outer_points: float
    inner_points: float
    layers: float


def estimate(scene: Scene, meshed: bool = True) -> Cost:
    """The scene's cells, DOFs, peak memory (bytes) and time steps, from its keys alone (module docstring).

    ``meshed`` False: the study builds no mesh (``Study.meshed``), only the base memory is estimated. In float64
    without floating-point errors: a count that overflows becomes OVERFLOW, which refuse_large refuses."""
    if not meshed or scene.material.model == "liquid-crystal":
        return Cost(None, None, int(BASE_MEMORY), None)
    with np.errstate(all="ignore"):
        degree = scene.solver.element_degree
        mesh = _mesh(scene, degree)
        mixed = _mixed(scene)
        dofs = 3 * (mesh.vertices + (mesh.edges if degree == 2 else 0.0)) + (mesh.vertices if mixed else 0.0)
        solver = scene.solver.linear_solver
        if solver in ITERATIVE_BYTES_PER_DOF:
            solve = ITERATIVE_BYTES_PER_DOF[solver] * dofs
        else:
            solve = LU_BYTES_PER_DOF * dofs * (dofs / 1e5) ** LU_DOF_EXPONENT * mesh.layers ** LU_LAYER_EXPONENT
        steps = _steps(scene)
        solve *= (MIXED_FACTOR if mixed else 1.0) * (TIME_STEPPING_FACTOR if steps is not None else 1.0)
        kind = scene.study.type
        # a collapse classifies modes in its modal check: when asked for, or when non-spherical growth is flagged,
        # which a seeded imperfection is there to provoke
        if kind in ("modes", "buckling") or (kind == "collapse" and (scene.study.stability_check or scene.geometry.imperfection)):
            solve += MODE_BASIS_BYTES_PER_POINT * mesh.outer_points
        if kind == "collapse":
            solve += DEGREE_FIT_BYTES_PER_POINT * mesh.inner_points
        if kind in LIQUID_SHAPE_BYTES_PER_DOF_TERM and scene.liquid is not None:
            solve += LIQUID_SHAPE_BYTES_PER_DOF_TERM[kind] * dofs * liquid_shape_terms(scene)
        memory = BASE_MEMORY + MEMORY_MARGIN * max(MESH_BYTES_PER_CELL * mesh.cells, solve)
        return Cost(_whole(mesh.cells), _whole(dofs), _whole(memory), steps)


#: What a count that is not a finite number below it becomes.
OVERFLOW = 10**30


def _whole(x: float, up: bool = False) -> int:
    """``x`` rounded (``up``: to the next integer), or OVERFLOW."""
    if not x < OVERFLOW:  # also NaN
        return OVERFLOW
    return math.ceil(x * (1 - 1e-12)) if up else round(x)


def available_memory() -> int:
    """Bytes of memory a new process can use: MemAvailable of /proc/meminfo, else the physical memory; under MPI
    the smallest over the ranks, so that every rank refuses alike (each prepares the scene, and one that went on
    alone would wait in a collective for ever)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            available = next(int(line.split()[1]) * 1024 for line in meminfo if line.startswith("MemAvailable:"))
    except (OSError, StopIteration):
        available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    mpi = sys.modules.get("mpi4py.MPI")  # only when the process uses MPI already: importing it would start MPI
    if mpi is None or not mpi.Is_initialized() or mpi.Is_finalized() or mpi.COMM_WORLD.size == 1:
        return available
    return mpi.COMM_WORLD.allreduce(available, op=mpi.MIN)


def refuse_large(scene: Scene, cost: Cost) -> None:
    """A one-line SceneError naming the key to change when the run could not finish here; ``--allow-large`` skips this."""
    source, estimated, anyway = scene.source, f"estimated {cost.describe()}", "or pass --allow-large to run it anyway"
    if cost.steps is not None and cost.steps > MAX_STEPS:
        st = scene.study
        end = "study.end_time" if st.end_time else "study.end_periods"
        step = "raise study.time_step" if st.time_step else "lower study.steps_per_period"
        raise error(source, end, f"{estimated}: more than 10^6 time steps; shorten {end} or {step}, {anyway}")
    if cost.cells is None:
        return
    g = scene.geometry
    size = f"geometry.mesh_size (now {g.mesh_size:.3g} m)" if g.mesh_size else "geometry.mesh_size (now automatic)"
    if g.thickness_layers:
        size += " or lower geometry.thickness_layers"
    if max(cost.cells, cost.dofs) > MAX_INDEX:
        raise error(source, "geometry.mesh_size", f"{estimated}: more cells or DOFs than 32-bit indices count "
                    f"({MAX_INDEX:.2g}: PETSc's PetscInt here, DOLFINx's numbering on a rank); raise {size}, {anyway}")
    available = available_memory()
    if cost.memory_bytes > available:
        raise error(source, "geometry.mesh_size", f"{estimated}: more memory than the {available / 1e9:.3g} GB "
                    f"available; raise {size}, {anyway}")


def _mixed(scene: Scene) -> bool:
    """Whether the scene solves the mixed displacement-pressure form (workbench.core.model.formulation)."""
    choice = scene.solver.formulation
    return choice == "mixed" or (choice == "auto" and scene.material.poisson_ratio >= MIXED_FROM_POISSON)


def _mesh(scene: Scene, degree: int) -> _Mesh:
    """The mesh counts of the scene's sector (geometry/ builders; the full shell is eight octants)."""
    g = scene.geometry
    ratio = np.float64(scene.outer_ratio)
    h = np.float64(g.mesh_size) / g.inner_radius
    copies = 8 if g.sector == "full" else 1
    sphere = 8 if g.sector in ("octant", "full") else 0  # face points on the whole sphere per meshed one (open: unused)
    layers = 0 if g.sector == "open-quarter" else g.thickness_layers or int(not h and ratio - 1.0 < LAYERED_BELOW_THICKNESS)
    if layers:
        surface = _Surface(g, h or LAYERED_MESH_SIZE, ratio)
        triangles, segments = surface.triangles(1.0)
        vertices = (layers + 1) * (triangles + segments) / 2
        cells = 3 * layers * triangles
        boundary_faces = 2 * triangles + 2 * layers * segments
        edges = vertices + cells + boundary_faces / 2
        face = 2 * triangles + segments if degree == 2 else (triangles + segments) / 2
        return _Mesh(copies * cells, copies * vertices, copies * edges, sphere * face, sphere * face, layers)
    h = h or min(AUTOMATIC_SIZE_THICKNESSES * (ratio - 1.0), AUTOMATIC_SIZE_CAP)
    surface = _Surface(g, h, ratio)
    thin = CELLS_PER_TRIANGLE * surface.triangles(surface.mid)[0]
    cells = max(thin, surface.bulk_cells())
    faces = [surface.triangles(radius) for radius in (1.0, ratio)]
    boundary = sum((triangles + segments) / 2 for triangles, segments in faces) + surface.flat_vertices()
    vertices = VERTICES_PER_CELL * cells + VERTICES_PER_BOUNDARY_VERTEX * boundary
    edges = vertices + cells + boundary
    inner, outer = ((2 * t + s) if degree == 2 else (t + s) / 2 for t, s in faces)
    return _Mesh(copies * cells, copies * vertices, copies * edges, sphere * outer, sphere * inner, cells / thin)


class _Surface:
    """The meshed sector of the sphere at any radius with its in-plane element size, by quadrature over the polar
    angle θ: an octant (θ ≤ π/2, a quarter turn), or the open quarter (θ ≤ Θ_op) graded toward its rim."""

    def __init__(self, geometry, h: float, ratio: float):
        self.ratio, self.mid, self.h = ratio, (1.0 + ratio) / 2, h
        self.open = geometry.sector == "open-quarter"
        self.top = geometry.rim_angle if self.open else math.pi / 2
        self.theta = np.linspace(0.0, self.top, 721)
        self.size = self._size(self.theta, geometry.rim_refinement) if self.open else np.full_like(self.theta, h)
        self.support = geometry.support_angle if self.open else None
        self.rim_size = self.size[-1]

    def _size(self, theta: np.ndarray, refinement: float) -> np.ndarray:
        """geometry/open_shell.py's size: h / refinement on the rim, growing linearly to h at GRADING_DISTANCE."""
        rim = self.h / refinement
        distance = self.mid * np.sin(np.clip(self.top - theta, 0.0, math.pi / 2))
        return np.minimum(self.h, rim + (self.h - rim) * distance / GRADING_DISTANCE)

    def _area_integral(self, power: int) -> float:
        """∫ dΩ / size^power over the sector of the unit sphere (a quarter turn in azimuth)."""
        return math.pi / 2 * float(np.trapz(np.sin(self.theta) / self.size ** power, self.theta))

    def triangles(self, radius: float) -> tuple[float, float]:
        """(triangles, boundary segments) of the sector's surface at ``radius``."""
        if self.open:
            segments = 2 * float(np.trapz(1.0 / self.size, self.theta)) + math.pi / 2 * (
                math.sin(self.top) / self.rim_size + math.sin(self.support) / np.interp(self.support, self.theta, self.size))
        else:
            segments = 3 * (math.pi / 2) / self.h
        segments *= radius
        return radius ** 2 * self._area_integral(2) / TRIANGLE_AREA + EDGE_TRIANGLES * segments, segments

    def bulk_cells(self) -> float:
        """Cells of the sector's volume meshed as a solid."""
        return (self.ratio * self.ratio * self.ratio - 1.0) / 3 * self._area_integral(3) / BULK_CELL_VOLUME

    def flat_vertices(self) -> float:
        """Vertices on the sector's flat faces (symmetry planes; the open shell's rim and its band interface)."""
        annulus = (self.ratio * self.ratio - 1.0) / 2
        if self.open:
            area = 2 * self.top * annulus + math.pi / 2 * (math.sin(self.top) + math.sin(self.support)) * annulus
        else:
            area = 3 * (math.pi / 2) * annulus
        return area / (2 * TRIANGLE_AREA * self.h ** 2)


def _steps(scene: Scene) -> int | None:
    """Time steps of a collapse or rupture (None for other studies): end time over step, as checks.time_settings."""
    st = scene.study
    if st.end_periods is None or scene.time_scale is None:
        return None
    period = 2 * np.pi / np.float64(_breathing_frequency(scene)) if not (st.end_time and st.time_step) else None
    end = st.end_time or st.end_periods * period
    step = st.time_step or period / st.steps_per_period
    return _whole(end / np.float64(step), up=True)


def _breathing_frequency(scene: Scene) -> float:
    """ω₁ in rad/s of the linear breathing mode the study steps by: the shell's, or with effects (collapse) the
    thin-shell root of the shell, gas and liquid (within 0.5 % of the exact root, which takes 0.25 s)."""
    if scene.effects_active:
        from workbench.core.spherical import bubble_reference  # the scene's reference; only with effects
        from workbench.references.bubble import thin_shell_frequency

        return abs(thin_shell_frequency(bubble_reference(scene).inviscid()))
    return breathing.breathing_frequency(scene.outer_ratio, scene.material.poisson_ratio) / scene.time_scale
