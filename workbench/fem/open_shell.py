"""The open shell's rim (thesis chapter 3): its load, its axial support or gauge, and its measures.

The quarter open shell (``geometry/open_shell.py``) is held in the planes
x = 0 and y = 0; what else holds it and what loads its rim depends on the
rim mode:

- ``traction``: a normal Cauchy tension on the deformed rim (3.70), the
  axial translation removed by a support patch around the north pole, or by
  the pole point alone as a gauge;
- ``displacement``: every rim node turned in its meridian plane by the
  closing angle at its reference radius; the rim holds the shell;
- ``self-equilibrated``: the nominal traction the removed cap carried in the
  inflated full shell, from the 1D solution (2.98)-(2.100) at each load
  factor, with the north pole's u_z held at its full-shell value (a gauge).

Units: stresses over mu, lengths over R_I, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ufl

from forms.rim import RimNominalTraction, RimTension
from workbench.fem import compat
from workbench.fem.discretisation import Discretisation, axial_support
from workbench.fem.measures import Measures
from workbench.fem.open_shell_fields import polar_angle
from workbench.references import radial


@dataclass
class Rim:
    """The rim load and support of an open shell, ready to be stepped with the load factor."""

    mode: str  # "traction", "displacement" or "self-equilibrated"
    tension_ratio: float  # the rim's Cauchy tension / mu at full load (traction mode)
    closing_angle: float  # the rim's prescribed turn at full load (displacement mode)
    outer_ratio: float  # R_O / R_I, for the 1D full-shell state (self-equilibrated)
    poisson_ratio: float
    tension: object | None  # dolfinx Constant: rim tension / mu currently applied
    hoop: object | None  # dolfinx Function: nominal hoop stress of the 1D state on the rim
    rim_motion: object | None  # dolfinx Function: the prescribed rim displacement
    pole_displacement: object  # dolfinx Constant: the gauge value of u_z at the north pole
    support_bc: object | None  # the axial support or gauge condition (in disc.bcs), None when the rim is held
    support_dofs: np.ndarray
    description: str  # what holds the shell, for the log

    @property
    def terms(self) -> tuple:
        """The rim's load term, if its mode has one."""
        if self.tension is not None:
            return (RimTension(self.tension),)
        return (RimNominalTraction(self.hoop),) if self.hoop is not None else ()

    def set_load(self, factor: float, pressure_ratio: float) -> None:
        """The rim at ``factor`` of its full load; ``pressure_ratio`` is the inner p/mu then applied."""
        if self.tension is not None:
            self.tension.value = factor * self.tension_ratio
            return
        if self.rim_motion is not None:
            self.rim_motion.interpolate(lambda x: turned(x, factor * self.closing_angle) - x)
            return
        state = radial.nonlinear_inflation(pressure_ratio, self.outer_ratio, self.poisson_ratio, n=2001)
        self.hoop.interpolate(lambda x: np.interp(np.linalg.norm(x, axis=0), state.Y, state.nominal_hoop))
        self.pole_displacement.value = state.inner_displacement


def turned(x: np.ndarray, angle: float) -> np.ndarray:
    """Points x (3, n) turned by ``angle`` (rad) in their meridian planes, toward the south pole, at the same radius."""
    radius = np.linalg.norm(x, axis=0)
    rho = np.hypot(x[0], x[1])
    theta = np.arctan2(rho, x[2]) + angle
    phi = np.arctan2(x[1], x[0])
    return radius * np.vstack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


def build_rim(disc: Discretisation, mode: str, *, support: str, support_angle: float, tension_ratio: float,
              closing_angle: float, poisson_ratio: float) -> Rim:
    """The rim of ``mode`` on ``disc``; its support or gauge condition is appended to ``disc.bcs``.

    ``support`` is ``pole-patch`` (u_z = 0 within ``support_angle`` of the north pole) or ``none``."""
    mesh = disc.shell.mesh
    supported = support == "pole-patch"
    pole = compat.constant(mesh, 0.0)
    rim_motion = None
    if mode == "displacement":
        rim_motion = compat.function(disc.V, "rim_displacement")
        disc.bcs.append(compat.dirichlet_function(rim_motion, compat.locate_facet_dofs(disc.V, disc.shell.facets("rim"))))
        support_dofs, bc = np.empty(0, dtype=np.int32), None
    else:
        bc, support_dofs = axial_support(disc, support_angle if supported else 0.0, pole)
        disc.bcs.append(bc)
    tension = compat.constant(mesh, 0.0) if mode == "traction" else None
    hoop = compat.function(compat.scalar_space(mesh, "Lagrange", disc.degree), "rim_nominal_hoop") \
        if mode == "self-equilibrated" else None
    what = f"u_z = 0 on the support patch Theta <= {support_angle:.3g}" if supported else (
        "u_z of the north pole held at " + ("0" if mode == "traction" else "its full-shell value") + " (gauge)")
    if mode == "displacement":
        what = f"rim turned to Theta_op + {closing_angle:.4g} rad"
    return Rim(mode, tension_ratio, closing_angle, disc.shell.outer_ratio, poisson_ratio, tension, hoop, rim_motion,
               pole, bc, support_dofs, what)


class OpenShellMeasures:
    """The shell's radial means and strain energy, the mean rim polar angle, and the reactions of support and rim."""

    def __init__(self, disc: Discretisation, material, residual_form: ufl.Form, rim: Rim):
        self._disc = disc
        self.shell = Measures(disc, material)
        ctx = disc.ctx
        x = ufl.SpatialCoordinate(disc.shell.mesh) + ctx.u
        one = compat.constant(disc.shell.mesh, 1.0)
        self._rim_angle = compat.compile_form(polar_angle(x) * ctx.ds_group("rim"))
        self._rim_length = self._scalar(compat.compile_form(one * ctx.ds_group("rim")))
        self._residual = compat.compile_form(residual_form)
        self._support_dofs = rim.support_dofs
        current_normal = ufl.det(ctx.F) * ufl.inv(ctx.F).T * ctx.N
        self._rim_area = compat.compile_form(ufl.sqrt(ufl.dot(current_normal, current_normal)) * ctx.ds_group("rim"))
        self._rim_nodes = compat.locate_facet_dofs(disc.V, disc.shell.facets("rim"))

    def _scalar(self, form) -> float:
        return compat.assemble_scalar(form, self._disc.comm)

    def evaluate(self) -> dict:
        """Surface means of the radial displacement (units of R_I) and the rim's polar angle (rad)."""
        return {**self.shell.radial_means(), "rim_polar_angle": self._scalar(self._rim_angle) / self._rim_length}

    def strain_energy(self) -> float:
        """Strain energy of the whole shell, units of mu R_I^3."""
        return self.shell.strain_energy()

    def support_reaction(self) -> float:
        """Axial reaction of the support (or gauge) on the whole shell in equilibrium, units of mu R_I^2."""
        b = compat.assemble_vector(self._residual)
        owned = self._support_dofs[self._support_dofs < b.getLocalSize()]
        with b.localForm() as local:
            reaction = float(np.sum(local.array[owned]))
        return self._disc.sector_copies * self._disc.comm.allreduce(reaction)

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
