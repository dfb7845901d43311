"""Scalar measures of a deformed shell, compiled once and allreduced on every call.

Lengths are in units of R_I, energies in mu R_I^3. A sector's integrals are
scaled to the whole shell where the quantity is extensive (volumes,
energies); means need no scaling. The spreads and volumes are those of a
closed shell; an open shell (geometry/open_shell.py) has the radial means
and the strain energy, and ``workbench.fem.open_shell`` adds its rim's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ufl

from geometry.shell import SECTORS as CLOSED_SECTORS
from workbench.fem import compat
from workbench.fem.discretisation import Discretisation


@dataclass(frozen=True)
class ShellMeasures:
    """One evaluation of the measures, nondimensional (lengths / R_I)."""

    inner_radial_displacement: float  # surface mean of (|x| - |X|) / R_I on the inner face
    outer_radial_displacement: float
    inner_spread: float  # RMS deviation of (|x| - |X|) / R_I about its mean, inner face
    outer_spread: float
    cavity_volume_ratio: float  # V / V_0 of the cavity
    shell_volume_ratio: float  # current shell volume / reference, from int J dV
    shell_volume_ratio_boundary: float  # the same from the deformed faces (divergence theorem)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class Measures:
    """Compiled functionals for the radial displacement, spread, volumes and strain energy.

    ``material`` (a forms term with ``strain_energy``) is needed for ``strain_energy`` only."""

    def __init__(self, disc: Discretisation, material=None):
        self._comm = disc.comm
        self._copies = disc.sector_copies
        self._ctx = ctx = disc.ctx
        X = ufl.SpatialCoordinate(disc.shell.mesh)
        x = X + ctx.u
        F = ctx.F
        self._radial = ufl.sqrt(ufl.dot(x, x)) - ufl.sqrt(ufl.dot(X, X))
        one = compat.constant(disc.shell.mesh, 1.0)
        compile_ = compat.compile_form
        faces = ("inner", "outer")
        self._area = {face: self._sum(compile_(one * ctx.ds_group(face))) for face in faces}
        self._radial_integral = {face: compile_(self._radial * ctx.ds_group(face)) for face in faces}
        self._material = material
        self._strain = None  # compiled on the first strain_energy()
        self.closed = disc.shell.sector in CLOSED_SECTORS
        if not self.closed:
            return
        self._mean = {face: compat.constant(disc.shell.mesh, 0.0) for face in faces}
        self._deviation = {
            face: compile_((self._radial - self._mean[face]) ** 2 * ctx.ds_group(face)) for face in faces
        }
        # x . cof(F) N integrated over a face is 3 x the volume it bounds (symmetry planes add nothing).
        flux = ufl.dot(x, ufl.det(F) * ufl.inv(F).T * ctx.N)
        flux_reference = ufl.dot(X, ctx.N)
        self._cavity = compile_(-flux / 3 * ctx.ds_group("inner"))
        self._cavity_reference = self._sum(compile_(-flux_reference / 3 * ctx.ds_group("inner")))
        self._enclosed = compile_(flux / 3 * (ctx.ds_group("inner") + ctx.ds_group("outer")))
        self._shell_reference = self._sum(compile_(one * ctx.dx))
        self._shell_current = compile_(ufl.det(F) * ctx.dx)

    def _sum(self, form) -> float:
        return compat.assemble_scalar(form, self._comm)

    def radial_means(self) -> dict[str, float]:
        """Surface means of (|x| - |X|) / R_I on the inner and outer faces."""
        return {f"{face}_radial_displacement": self._sum(self._radial_integral[face]) / self._area[face]
                for face in ("inner", "outer")}

    def radial_profile(self) -> dict[str, float]:
        """The radial means and their RMS spreads on both faces of a closed shell (four of the measures, the
        ones a time step records)."""
        profile = self.radial_means()
        for face in ("inner", "outer"):
            self._mean[face].value = profile[f"{face}_radial_displacement"]
            profile[f"{face}_spread"] = float(np.sqrt(max(self._sum(self._deviation[face]), 0.0) / self._area[face]))
        return profile

    def evaluate(self) -> ShellMeasures:
        """The measures of a closed shell at the current displacement."""
        return ShellMeasures(
            **self.radial_profile(),
            cavity_volume_ratio=self._sum(self._cavity) / self._cavity_reference,
            shell_volume_ratio=self._sum(self._shell_current) / self._shell_reference,
            shell_volume_ratio_boundary=self._sum(self._enclosed) / self._shell_reference,
        )

    def strain_energy(self) -> float:
        """Strain energy of the whole shell, units of mu R_I^3."""
        if self._strain is None:
            self._strain = compat.compile_form(self._material.strain_energy(self._ctx.F) * self._ctx.dx)
        return self._copies * self._sum(self._strain)

    @property
    def reference_shell_volume(self) -> float:
        """Volume of the meshed sector in units of R_I^3 (discrete geometry)."""
        return self._shell_reference
