"""The nondimensional model of a scene, resolved once at the top and handed down instead of the Scene.

Lengths are in units of R_I, stresses of μ, time of γ = sqrt(ρ R_I²/μ) (thesis 2.93-2.96, 2.127);
``Scales`` turns them back into SI. ``resolve(scene)`` does every such division in one place, in the
same arithmetic as the call sites it replaces, so the numbers are unchanged to the last bit.

A scene without a shear modulus (the liquid-crystal model) has no stress or time scale: its model holds
only the values that exist (geometry, density, which effects are declared); its studies read the Scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.core.scene import Scene
from workbench.solvers.mixed import MIXED_FROM_POISSON


@dataclass(frozen=True)
class Scales:
    """The SI units of the nondimensional values: multiply by these to get SI."""

    length_m: float  # R_I
    stress_pa: float | None  # μ (None without a shear modulus)
    time_s: float | None  # γ = sqrt(ρ R_I²/μ)
    energy_j: float | None  # μ R_I³
    force_n: float | None  # μ R_I²
    mass_kg: float  # ρ R_I³


@dataclass(frozen=True)
class ShellGeometry:
    """The undeformed shell 1 ≤ |X| ≤ outer_ratio, in units of R_I."""

    outer_ratio: float  # R_O/R_I
    sector: str  # "octant", "full" or "open-quarter"
    mesh_size: float | None  # in-plane element size / R_I; None: automatic
    geometric_order: int
    thickness_layers: int | None  # 0: automatic; None for the open shell
    imperfection: float | None  # amplitude in units of the thickness R_O − R_I (0: perfect); None for the open shell
    imperfection_degree: int | None  # Legendre degree of the imperfection
    rim_angle: float | None  # Θ_op in rad (open shell only)
    support_angle: float | None  # half-angle of the held polar patch in rad (open shell only)
    rim_refinement: float | None  # in-plane size over rim size (open shell only)

    @property
    def thickness(self) -> float:
        """(R_O − R_I)/R_I."""
        return self.outer_ratio - 1.0


@dataclass(frozen=True)
class ShellMaterial:
    """The compressible neo-Hookean shell; beta and poisson_ratio are None for the liquid-crystal model."""

    beta: float | None  # ν/(1−2ν)
    poisson_ratio: float | None
    density: float  # ρ in kg/m^3 (the density scale: nondimensional density is 1)
    formulation: str  # "displacement" or "mixed": solver.formulation with "auto" resolved by ν


@dataclass(frozen=True)
class Loads:
    """The loads on the shell, as fractions of μ; open-shell entries are None for a closed shell."""

    inner_pressure: float | None  # p/μ on the inner face, positive inflates
    outer_pressure: float | None  # p_out/μ on the outer face, positive pushes inward
    control: str | None  # inflation: "pressure" or "volume"
    target_stretch: float | None  # volume control: the inner stretch (V/V_0)^(1/3) to reach
    rim_mode: str | None  # "traction", "self-equilibrated" or "displacement"
    rim_traction: float | None  # τ_θθ/μ on the deformed rim
    rim_closing_angle: float | None  # rad
    support: str | None  # "none" or "pole-patch"


@dataclass(frozen=True)
class Gas:
    """A polytropic gas in the cavity."""

    polytropic_index: float  # κ
    pressure: float  # P_g0/μ = (P_0 + 2 γ_1/R_I + 2 γ_2/R_O)/μ, at the undeformed cavity


@dataclass(frozen=True)
class Liquid:
    """An incompressible Newtonian liquid outside the shell."""

    density_ratio: float  # ρ_L/ρ
    viscosity: float  # μ_L/(μ γ)
    max_degree: int  # the highest shape degree given an added mass (modes study); 0: from the mesh


@dataclass(frozen=True)
class SurfaceTension:
    """Surface tensions of the two faces, γ/(μ R_I)."""

    inner: float
    outer: float


@dataclass(frozen=True)
class Ultrasound:
    """The driving pressure P_A sin(ω t) of the far-field liquid."""

    amplitude: float  # P_A/μ
    angular_frequency: float  # 2π f γ


@dataclass(frozen=True)
class Effects:
    """The declared optional effects, each None when absent (or when the scene has no shear modulus)."""

    active: tuple[str, ...]  # the declared effect tables, in schema order
    ambient: float | None  # P_0/μ
    gas: Gas | None
    liquid: Liquid | None
    surface_tension: SurfaceTension | None
    ultrasound: Ultrasound | None
    shell_viscosity: float | None  # η_s/(μ γ)

    def far_field(self, t: float) -> float:
        """P_∞(t)/μ of the liquid at nondimensional time t: ambient plus ultrasound."""
        ambient = self.ambient if self.ambient is not None else 0.0
        if self.ultrasound is None:
            return ambient
        return ambient + self.ultrasound.amplitude * math.sin(self.ultrasound.angular_frequency * t)


@dataclass(frozen=True)
class TimeStepping:
    """Elastodynamics settings (collapse, rupture); times in units of γ."""

    end_time: float | None  # None: end_periods linear breathing periods
    end_periods: float
    time_step: float | None  # None: the period over steps_per_period
    steps_per_period: int
    adaptive: bool  # PETSc TSAdapt "basic"
    tolerance: float | None  # local error tolerance of TSAdapt (collapse only)
    rho_inf: float  # generalised-alpha spectral radius at infinite frequency
    refactor_every: int  # Newton iterations per Jacobian (modified Newton)
    step_tolerance: float  # Newton stops at a correction below this fraction of the displacement (0: off)


@dataclass(frozen=True)
class Eigen:
    """Shift-invert settings of the modes study; angular frequencies in units of 1/γ."""

    count: int  # eigenpairs near each target
    target: float | None  # None: around the breathing mode
    extra_targets: tuple[float, ...]


@dataclass(frozen=True)
class Numerics:
    """Discretisation, the Newton solver, load stepping and (when the study has them) time stepping and eigen settings."""

    element_degree: int
    quadrature_degree: int
    linear_solver: str
    mumps_ordering: str
    line_search: str
    rtol: float
    atol: float
    max_iterations: int
    refactor_every: int  # static solves: Newton iterations per Jacobian
    load_steps: int
    max_cutbacks: int
    time: TimeStepping | None
    eigen: Eigen | None


@dataclass(frozen=True)
class Model:
    """A scene as the layers below the studies see it: nondimensional, typed, with its SI scales."""

    geometry: ShellGeometry
    material: ShellMaterial
    loads: Loads
    effects: Effects
    numerics: Numerics
    scales: Scales


def _per_mu(value: float | None, mu: float | None) -> float | None:
    return None if value is None or mu is None else value / mu


def _scales(scene: Scene) -> Scales:
    g, m = scene.geometry, scene.material
    mu = m.shear_modulus
    return Scales(length_m=g.inner_radius, stress_pa=mu, time_s=scene.time_scale,
                  energy_j=None if mu is None else mu * g.inner_radius ** 3,
                  force_n=None if mu is None else mu * g.inner_radius ** 2,
                  mass_kg=m.density * g.inner_radius ** 3)


def _geometry(scene: Scene) -> ShellGeometry:
    g = scene.geometry
    return ShellGeometry(outer_ratio=scene.outer_ratio, sector=g.sector,
                         mesh_size=g.mesh_size / g.inner_radius if g.mesh_size else None,
                         geometric_order=g.geometric_order, thickness_layers=g.thickness_layers,
                         imperfection=g.imperfection, imperfection_degree=g.imperfection_degree,
                         rim_angle=g.rim_angle, support_angle=g.support_angle, rim_refinement=g.rim_refinement)


def _loads(scene: Scene) -> Loads:
    load, mu = scene.load, scene.material.shear_modulus
    return Loads(inner_pressure=scene.pressure_ratio, outer_pressure=_per_mu(load.outer_pressure, mu),
                 control=scene.study.control, target_stretch=scene.study.target_stretch, rim_mode=load.rim_mode,
                 rim_traction=_per_mu(load.rim_traction, mu), rim_closing_angle=load.rim_closing_angle,
                 support=load.support)


def gas_pressure(scene: Scene) -> float:
    """Equilibrium gas pressure P_g0 = P_0 + 2 γ_1/R_I + 2 γ_2/R_O in Pa (at the undeformed cavity)."""
    ambient = scene.ambient.pressure if scene.ambient else 0.0
    tension = scene.surface_tension
    if tension is None:
        return ambient
    return ambient + 2 * tension.inner / scene.geometry.inner_radius + 2 * tension.outer / scene.geometry.outer_radius


def _effects(scene: Scene) -> Effects:
    mu, tau, R_I = scene.material.shear_modulus, scene.time_scale, scene.geometry.inner_radius
    if mu is None:
        return Effects(scene.effects_active, None, None, None, None, None, None)
    tension, sound, liquid = scene.surface_tension, scene.ultrasound, scene.liquid
    return Effects(
        active=scene.effects_active,
        ambient=scene.ambient.pressure / mu if scene.ambient else None,
        gas=Gas(scene.gas.polytropic_index, gas_pressure(scene) / mu) if scene.gas else None,
        liquid=Liquid(liquid.density / scene.material.density, liquid.viscosity / (mu * tau),
                      liquid.max_degree) if liquid else None,
        surface_tension=SurfaceTension(tension.inner / (mu * R_I), tension.outer / (mu * R_I)) if tension else None,
        ultrasound=Ultrasound(sound.amplitude / mu, 2 * math.pi * sound.frequency * tau) if sound else None,
        shell_viscosity=scene.shell_viscosity.viscosity / (mu * tau) if scene.shell_viscosity else None,
    )


def _time_stepping(scene: Scene) -> TimeStepping | None:
    st, tau = scene.study, scene.time_scale
    if st.rho_inf is None or tau is None:
        return None
    return TimeStepping(end_time=st.end_time / tau if st.end_time else None, end_periods=st.end_periods,
                        time_step=st.time_step / tau if st.time_step else None, steps_per_period=st.steps_per_period,
                        adaptive=st.time_adapt == "basic", tolerance=st.time_tolerance, rho_inf=st.rho_inf,
                        refactor_every=st.refactor_every, step_tolerance=st.newton_step_tolerance)


def _eigen(scene: Scene) -> Eigen | None:
    st, tau = scene.study, scene.time_scale
    if st.modes is None or tau is None:
        return None
    return Eigen(count=st.modes,
                 target=2 * math.pi * st.target_frequency * tau if st.target_frequency else None,
                 extra_targets=tuple(2 * math.pi * f * tau for f in st.extra_targets))


def _numerics(scene: Scene) -> Numerics:
    s = scene.solver
    return Numerics(element_degree=s.element_degree, quadrature_degree=s.quadrature_degree,
                    linear_solver=s.linear_solver, mumps_ordering=s.mumps_ordering, line_search=s.line_search,
                    rtol=s.rtol, atol=s.atol, max_iterations=s.max_iterations, refactor_every=s.refactor_every,
                    load_steps=scene.study.load_steps, max_cutbacks=scene.study.max_cutbacks,
                    time=_time_stepping(scene), eigen=_eigen(scene))


def formulation(scene: Scene) -> str:
    """``displacement`` or ``mixed``: the scene's solver.formulation with ``auto`` resolved by ν."""
    nu = scene.material.poisson_ratio
    if nu is None:  # no neo-Hookean solid (the liquid-crystal model)
        return "displacement"
    if scene.solver.formulation != "auto":
        return scene.solver.formulation
    return "mixed" if nu >= MIXED_FROM_POISSON else "displacement"


def resolve(scene: Scene) -> Model:
    """The nondimensional model of a validated scene."""
    m = scene.material
    material = ShellMaterial(beta=m.beta, poisson_ratio=m.poisson_ratio, density=m.density,
                             formulation=formulation(scene))
    return Model(geometry=_geometry(scene), material=material, loads=_loads(scene), effects=_effects(scene),
                 numerics=_numerics(scene), scales=_scales(scene))
