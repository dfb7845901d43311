"""Field output for ParaView: displacement, J and Cauchy stresses, at second order.

XDMF stores a function only at the mesh's geometry nodes, so every field is
interpolated into the Lagrange space of the geometry degree (order-2 cells
are written as 10-node tetrahedra, which ParaView draws curved). When the
displacement degree exceeds the geometry degree (P2 on straight cells),
XDMF would drop the mid-edge values, so the fields also go to a VTK file,
which keeps true P2 cells. DOLFINx's XDMF writer cannot store fields on
strongly curved coarse cells (see ``compat.xdmf_stores_fields``); there every
field goes to the VTK file instead, with a warning.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from functools import cached_property
from pathlib import Path
from typing import Callable

import h5py
import numpy as np
import ufl
from mpi4py import MPI

from forms.material import NeoHookean
from workbench.fem import compat
from workbench.fem.discretisation import Discretisation


class FieldWriter:
    """Interpolates the output fields and writes them (collectively, all ranks)."""

    def __init__(self, disc: Discretisation, material: NeoHookean, directory: Path, name: str = "fields",
                 warn: Callable[[str], None] | None = None):
        mesh = disc.shell.mesh
        self.disc = disc
        self.directory = directory
        self.name = name
        degree = compat.mesh_geometry_degree(mesh)
        self.xdmf = compat.xdmf_stores_fields(disc.u)
        self.vtk_too = disc.degree > degree or not self.xdmf
        self._vtk = None
        if not self.xdmf and warn is not None:
            warn(f"{name}: DOLFINx's XDMF writer cannot evaluate fields on this mesh's strongly curved coarse cells; "
                 f"the fields are in {name}.pvd (VTK) instead; refine geometry.mesh_size for XDMF")
        F = disc.ctx.F
        X = ufl.SpatialCoordinate(mesh)
        x = X + disc.u
        e_r = x / ufl.sqrt(ufl.dot(x, x))
        tau = material.cauchy(F)
        tau_rr = ufl.dot(e_r, tau * e_r)
        scalar = compat.scalar_space(mesh, "Lagrange", degree)
        vector = compat.vector_space(mesh, degree)
        self._targets = [
            (compat.function(vector, "displacement_over_RI"), compat.interpolation_expression(disc.u, vector)),
            (compat.function(scalar, "J"), compat.interpolation_expression(ufl.det(F), scalar)),
            (compat.function(scalar, "cauchy_radial_over_mu"), compat.interpolation_expression(tau_rr, scalar)),
            (
                compat.function(scalar, "cauchy_hoop_over_mu"),
                compat.interpolation_expression((ufl.tr(tau) - tau_rr) / 2, scalar),
            ),
        ]

    def functions(self) -> list:
        """Interpolate and return the output functions."""
        for target, expression in self._targets:
            target.interpolate(expression)
        return [target for target, _ in self._targets]

    def start(self) -> list[str]:
        """Write the mesh and facet groups; returns the file names."""
        comm = self.disc.comm
        names = []
        if self.xdmf:
            with compat.xdmf_file(comm, str(self.directory / f"{self.name}.xdmf"), "w") as xdmf:
                xdmf.write_mesh(self.disc.shell.mesh)
                xdmf.write_meshtags(self.disc.shell.facet_tags)
            names = [f"{self.name}.xdmf", f"{self.name}.h5"]
        if self.vtk_too:
            self._vtk = compat.vtk_file(comm, str(self.directory / f"{self.name}.pvd"))
            names.append(f"{self.name}.pvd")
        return names

    def resume(self, after: float, step: int) -> list[str]:
        """Continue the series of a resumed run: drop the snapshots later than time ``after`` (written after the
        checkpoint) from ``<name>.xdmf`` and their data from ``<name>.h5``, and write the rest of the series to
        ``<name>.from_step<N>.xdmf`` with its own mesh (a restart may partition the mesh differently, and an
        XDMF series shares one node ordering). ParaView opens both; no time is in both. Returns the file names.
        """
        comm = self.disc.comm
        path = self.directory / f"{self.name}.xdmf"
        if not self.xdmf:  # a VTK series: the resumed part is a series of its own
            self.name = f"{self.name}.from_step{step}"
            return self.start()
        if comm.rank == 0:
            ElementTree.register_namespace("xi", "http://www.w3.org/2001/XInclude")
            tree = ElementTree.parse(path)
            dropped = []
            for series in tree.getroot().iter("Grid"):
                if series.get("CollectionType") != "Temporal":
                    continue
                for grid in list(series):
                    if float(grid.find("Time").get("Value")) > after * (1 + 1e-12):
                        series.remove(grid)
                        dropped += [item.text.split(":", 1)[1] for item in grid.iter("DataItem")]
            tmp = path.with_name(f".{path.name}.tmp")
            tree.write(tmp, xml_declaration=True, encoding="utf-8")
            with h5py.File(self.directory / f"{self.name}.h5", "a") as h5:
                for dataset in dropped:
                    if dataset in h5:
                        del h5[dataset]
            tmp.replace(path)
        comm.barrier()
        earlier = [f"{self.name}.xdmf", f"{self.name}.h5"]
        self.name = f"{self.name}.from_step{step}"
        return earlier + self.start()

    def append(self, time: float, functions: list | None = None) -> None:
        """Add one snapshot at ``time`` (of ``functions`` if already interpolated); the file is closed again,
        so a killed run leaves it readable."""
        functions = functions or self.functions()
        if self.xdmf:
            with compat.xdmf_file(self.disc.comm, str(self.directory / f"{self.name}.xdmf"), "a") as xdmf:
                for function in functions:
                    xdmf.write_function(function, time)
            if self.vtk_too:
                self._vtk.write_function([self.disc.u], time)
        else:
            self._vtk.write_function(functions, time)

    def close(self) -> None:
        if self._vtk is not None:
            self._vtk.close()
            self._vtk = None

    def write(self, time: float = 0.0, functions: list | None = None) -> list[str]:
        """A single snapshot: mesh and fields."""
        names = self.start()
        self.append(time, functions)
        self.close()
        return names


class ModeWriter:
    """Mode shapes as one XDMF series (one mode per 'time' = its index) for ParaView to step through."""

    def __init__(self, disc: Discretisation, directory: Path, name: str = "modes"):
        self.disc = disc
        self.path = directory / f"{name}.xdmf"
        self.names = [f"{name}.xdmf", f"{name}.h5"]
        self._mode = compat.function(disc.V, "mode")
        space = compat.vector_space(disc.shell.mesh, compat.mesh_geometry_degree(disc.shell.mesh))
        self._out = compat.function(space, "mode_shape")
        self._expression = compat.interpolation_expression(self._mode, space)

    def write(self, pairs, modes: list[dict]) -> list[str]:
        """Each mode normalised to a unit maximum displacement, at 'time' = its index."""
        comm = self.disc.comm
        if not compat.xdmf_stores_fields(self._out):
            raise RuntimeError("DOLFINx's XDMF writer cannot evaluate fields on this mesh's strongly curved coarse "
                               "cells; refine geometry.mesh_size for the mode shapes")
        with compat.xdmf_file(comm, str(self.path), "w") as xdmf:
            xdmf.write_mesh(self.disc.shell.mesh)
            for pair, mode in zip(pairs, modes):
                pair.vector.copy(self._mode.vector)
                compat.scatter_forward(self._mode)
                self._out.interpolate(self._expression)
                peak = comm.allreduce(float(np.abs(self._out.x.array).max(initial=0.0)), op=MPI.MAX)
                if peak > 0:
                    self._out.x.array[:] /= peak
                xdmf.write_function(self._out, float(mode["index"]))
        return self.names


class FieldSnapshot:
    """The output fields of one state for the writers that share them (fields file, profile plots, tables):
    the writer is made and the fields interpolated once, on first use (collective)."""

    def __init__(self, make_writer: Callable[[], FieldWriter]):
        self._make_writer = make_writer

    @cached_property
    def writer(self) -> FieldWriter:
        return self._make_writer()

    @cached_property
    def functions(self) -> list:
        return self.writer.functions()

    def write(self) -> list[str]:
        """The mesh and this state's fields at 'time' 0; the file names."""
        return self.writer.write(0.0, self.functions)
