"""Show a run's shell in ParaView: deformed by its displacement, coloured by a field, at one time.

Picture of a run directory (run by pvbatch, which needs an X display; on a machine without one, xvfb-run
gives it one)::

    xvfb-run -a pvbatch workbench/paraview/show_shell.py results/collapse --png shell.png

Interactive, in the ParaView window (the arguments come from the environment, since ``paraview --script``
passes none)::

    SHOW_SHELL_ARGS="results/collapse" paraview --script=workbench/paraview/show_shell.py

The run directory's ``fields.xdmf`` is read (``modes.xdmf`` where there is no fields file: the modes study's
shapes, one per 'time' = mode index), or the .xdmf file named instead of the directory. Defaults: the colour
is the hoop stress tau_thth/mu where the file has it, else the displacement's magnitude (``--field``); the
time is the most compressed state, the smallest inner radius in history.csv (``--time``; a series without one
shows its last state), drawn at the nearest written time; the shell is warped by its displacement at true
scale (``--scale``; a mode shape, normalised to a largest component of 1, by 0.1 R_I). ``--render TIME PNG TITLE``
(repeatable) saves several pictures of the same view in one call, with one colour range and one camera,
so they compare; ``--meridian`` draws the section y = 0 instead (an open quarter's meridian), over the
undeformed section in grey. Coordinates and displacements are in units of R_I, times in the time scale gamma of
summary.json (``nondimensional.time_scale_s``).

Only ParaView's own Python (and the standard library) is used: no workbench import.
"""

from __future__ import annotations

import argparse
import builtins
import csv
import json
import math
import os
import shlex
import sys

from paraview import simple

# ParaView's ProgrammableFilter runs its script in this module's namespace and leaves numpy versions of min,
# max and abs there (paraview.vtk.numpy_interface.algorithms): the builtins are named as such.

#: The reader that reads DOLFINx 0.5.2's XDMF (one grid collection per function, order-2 cells as VTK type 24).
READER = "Xdmf3ReaderS"
#: What a field's colour bar is titled.
TITLES = {
    "cauchy_hoop_over_mu": "hoop stress tau_thth / mu",
    "cauchy_radial_over_mu": "radial stress tau_rr / mu",
    "displacement_over_RI": "displacement magnitude / R_I",
    "mode_shape": "mode shape magnitude (largest component 1)",
    "J": "J = det F",
}
#: The colour field, first one the file has.
DEFAULT_FIELDS = ("cauchy_hoop_over_mu", "displacement_over_RI", "mode_shape")
#: Warp of a mode shape (normalised to a largest displacement component of 1): a tenth of R_I.
MODE_SCALE = 0.1
#: The direction the camera looks from (an octant's outer face, its three planes at the edges); z up.
VIEW_FROM = (1.0, 0.75, 0.55)
#: ``--meridian``: the section by the plane y = MERIDIAN_Y (R_I), just inside the symmetry plane y = 0, seen from -y;
#: the undeformed section, in grey, lies UNDEFORMED_Y behind it (an angle of 2e-3 rad: the same section, drawn apart).
MERIDIAN_Y, UNDEFORMED_Y = 1e-6, 2e-3

#: A ProgrammableFilter script: the point arrays of every block (one per function) on the first block's grid.
MERGE_BLOCKS = """
source = self.GetInputDataObject(0, 0)
grid = self.GetOutputDataObject(0)
if not source.IsA("vtkCompositeDataSet"):  # a file of one function
    grid.ShallowCopy(source)
blocks = source.NewIterator() if source.IsA("vtkCompositeDataSet") else None
if blocks is not None:
    blocks.InitTraversal()
while blocks is not None and not blocks.IsDoneWithTraversal():
    block = blocks.GetCurrentDataObject()
    if grid.GetNumberOfPoints() == 0:
        grid.ShallowCopy(block)
    elif (block.GetNumberOfPoints(), block.GetNumberOfCells()) == (grid.GetNumberOfPoints(), grid.GetNumberOfCells()):
        for i in range(block.GetPointData().GetNumberOfArrays()):
            grid.GetPointData().AddArray(block.GetPointData().GetArray(i))
    blocks.GoToNextItem()
"""


def open_series(path: str):
    """(reader, merged): ParaView's XDMF reader of ``path`` and one grid carrying every function's point array."""
    reader = getattr(simple, READER)(FileName=[path])
    reader.UpdatePipelineInformation()
    merged = simple.ProgrammableFilter(Input=reader, OutputDataSetType="vtkUnstructuredGrid", Script=MERGE_BLOCKS)
    return reader, merged


def written_times(reader) -> list[float]:
    """The times the reader found (a series of one state gives ParaView a number, not a list)."""
    values = reader.TimestepValues
    return [float(values)] if isinstance(values, (int, float)) else [float(t) for t in values]


def series_file(run: str) -> str:
    """The .xdmf to show: ``run`` itself, or the run directory's fields.xdmf, else its modes.xdmf."""
    if run.endswith(".xdmf"):
        if not os.path.isfile(run):
            raise SystemExit(f"show_shell: {run}: no such file")
        return run
    for name in ("fields.xdmf", "modes.xdmf"):
        if os.path.isfile(os.path.join(run, name)):
            return os.path.join(run, name)
    raise SystemExit(f"show_shell: {run}: neither fields.xdmf nor modes.xdmf is there (was output.fields off?)")


def most_compressed_time(directory: str) -> float | None:
    """The time of the smallest inner radius in ``directory``'s history.csv (None: no time series there)."""
    path = os.path.join(directory, "history.csv")
    if not os.path.isfile(path):
        return None
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows or not {"time", "inner_radial_displacement"} <= set(rows[0]):
        return None
    return float(builtins.min(rows, key=lambda row: float(row["inner_radial_displacement"]))["time"])


def time_scale_s(directory: str) -> float | None:
    """summary.json's time scale gamma in seconds (None where there is no summary)."""
    path = os.path.join(directory, "summary.json")
    if not os.path.isfile(path):
        return None
    with open(path) as handle:
        return json.load(handle).get("nondimensional", {}).get("time_scale_s")


def nearest(times: list[float], wanted: float) -> float:
    """The written time nearest ``wanted``."""
    return builtins.min(times, key=lambda t: builtins.abs(t - wanted)) if times else 0.0


def time_label(time: float, wanted: float, scale_s: float | None, modes: bool) -> str:
    """'t = ... gamma (... ns)', and the time asked for where the nearest written one differs; for modes, the index."""
    if modes:
        return f"mode {int(round(time))}"
    label = f"t = {time:.4g} gamma" + (f" ({time * scale_s * 1e9:.4g} ns)" if scale_s else "")
    if not math.isclose(time, wanted, rel_tol=1e-6, abs_tol=1e-12):
        label += f", the written state nearest t = {wanted:.4g}"
    return label


def point_arrays(source) -> dict[str, int]:
    """{name: components} of ``source``'s point arrays."""
    return {name: source.PointData[name].GetNumberOfComponents() for name in source.PointData.keys()}


def section(source, y: float):
    """The section of ``source`` by the plane at ``y`` (R_I) normal to the y axis."""
    cut = simple.Slice(Input=source)
    cut.SliceType = "Plane"
    cut.SliceType.Origin = [0.0, y, 0.0]
    cut.SliceType.Normal = [0.0, 1.0, 0.0]
    return cut


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="show_shell.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("run", nargs="?", default=".", help="a run's output directory, or an .xdmf file (default: .)")
    parser.add_argument("--field", help="point array to colour by (default: hoop stress, else |displacement|)")
    parser.add_argument("--time", type=float, help="time to show, nondimensional (default: the most compressed state)")
    parser.add_argument("--scale", type=float, help="warp factor of the displacement (default 1; mode shapes 0.1)")
    parser.add_argument("--png", help="save the picture here and exit (default: set up the view)")
    parser.add_argument("--render", nargs=3, action="append", default=[], metavar=("TIME", "PNG", "TITLE"),
                        help="save the state nearest TIME to PNG, titled TITLE (repeatable; one colour range for all)")
    parser.add_argument("--meridian", action="store_true",
                        help="the section y = 0 (the meridian of a quarter), deformed and coloured over the undeformed in grey")
    parser.add_argument("--size", nargs=2, type=int, default=(1000, 800), metavar=("WIDTH", "HEIGHT"), help="pixels")
    return parser.parse_args(argv)


class ShellView:
    """The warped, coloured shell in a render view, with its title and colour bar."""

    def __init__(self, path: str, field: str | None, scale: float | None, size: tuple[int, int] | None,
                 meridian: bool = False):
        self.reader, self.merged = open_series(path)
        self.times = written_times(self.reader) or [0.0]
        self.merged.UpdatePipeline(self.times[0])
        arrays = point_arrays(self.merged)
        vectors = [name for name, components in arrays.items() if components == 3]
        if not vectors:
            raise SystemExit(f"show_shell: {path}: no displacement (3-component point array) among {sorted(arrays)}")
        self.vector = "mode_shape" if "mode_shape" in vectors else vectors[0]
        self.modes = self.vector == "mode_shape"
        self.field = field or next(name for name in (*DEFAULT_FIELDS, self.vector) if name in arrays)
        if self.field not in arrays:
            raise SystemExit(f"show_shell: --field {self.field}: not in {path}; it has {', '.join(sorted(arrays))}")
        self.components = arrays[self.field]
        factor = scale if scale is not None else (MODE_SCALE if self.modes else 1.0)
        self.warp = simple.WarpByVector(Input=self.merged, Vectors=["POINTS", self.vector], ScaleFactor=factor)
        self.view = simple.GetActiveViewOrCreate("RenderView")
        if size is not None:  # pictures; in the ParaView window the view keeps the window's size
            self.view.ViewSize = list(size)
        self.view.OrientationAxesVisibility = 1
        self.meridian = meridian
        self.shown = section(self.warp, MERIDIAN_Y) if meridian else self.warp
        if meridian:
            undeformed = simple.Show(section(self.merged, UNDEFORMED_Y), self.view)
            undeformed.ColorArrayName = ["POINTS", ""]
            undeformed.AmbientColor = undeformed.DiffuseColor = [0.75, 0.75, 0.75]
        self.display = simple.Show(self.shown, self.view)
        simple.ColorBy(self.display, ("POINTS", self.field, "Magnitude") if self.components > 1 else ("POINTS", self.field))
        self.lut = simple.GetColorTransferFunction(self.field)
        self.lut.AutomaticRescaleRangeMode = "Never"
        bar = simple.GetScalarBar(self.lut, self.view)
        bar.Title = TITLES.get(self.field, self.field)
        bar.ComponentTitle = ""
        self.display.SetScalarBarVisibility(self.view, True)
        self.title = simple.Text(Text="")
        title = simple.Show(self.title, self.view)
        title.WindowLocation = "Upper Left Corner"
        title.FontSize = 14

    def fit(self, times: list[float]) -> None:
        """One colour range and one camera for the states at ``times``: the range and bounds over them all."""
        low, high, bounds = math.inf, -math.inf, [math.inf, -math.inf] * 3
        for time in times:
            self.shown.UpdatePipeline(time)
            info = self.shown.GetDataInformation()
            box = info.GetBounds()
            bounds = [builtins.min(bounds[i], box[i]) if i % 2 == 0 else builtins.max(bounds[i], box[i]) for i in range(6)]
            a, b = self.shown.PointData[self.field].GetRange(-1 if self.components > 1 else 0)
            low, high = builtins.min(low, a), builtins.max(high, b)
        if high <= low:
            high = low + builtins.max(builtins.abs(low), 1.0) * 1e-6
        self.lut.RescaleTransferFunction(low, high)
        simple.GetOpacityTransferFunction(self.field).RescaleTransferFunction(low, high)
        centre = [(bounds[2 * i] + bounds[2 * i + 1]) / 2 for i in range(3)]
        self.view.CameraFocalPoint = centre
        self.view.CameraPosition = [c + d for c, d in zip(centre, (0.0, -1.0, 0.0) if self.meridian else VIEW_FROM)]
        self.view.CameraParallelProjection = int(self.meridian)
        self.view.CameraViewUp = [0.0, 0.0, 1.0]
        self.view.ResetCamera(bounds)

    def show(self, time: float, title: str) -> None:
        """Draw the state at ``time`` (a written time) under ``title``."""
        self.view.ViewTime = time
        self.title.Text = title
        simple.Render(self.view)

    def save(self, png: str) -> None:
        """Save the view to ``png``, through a temporary name and a rename."""
        tmp = os.path.join(os.path.dirname(png) or ".", f".{os.path.basename(png)}.tmp{os.getpid()}.png")
        simple.SaveScreenshot(tmp, self.view, ImageResolution=list(self.view.ViewSize))
        os.replace(tmp, png)


def main(argv: list[str]) -> None:
    options = parse(argv)
    path = series_file(options.run)
    directory = os.path.dirname(path)
    pictures = bool(options.render or options.png)
    shell = ShellView(path, options.field, options.scale, tuple(options.size) if pictures else None, options.meridian)
    scale_s = time_scale_s(directory)
    if options.render:
        frames = [(float(time), png, title) for time, png, title in options.render]
    else:
        default = options.time if options.time is not None else most_compressed_time(directory)
        wanted = default if default is not None else shell.times[-1]
        name = "most compressed state" if options.time is None and default is not None else os.path.basename(path)
        frames = [(wanted, options.png, name)]
    drawn = [(nearest(shell.times, wanted), wanted, png, title) for wanted, png, title in frames]
    shell.fit([time for time, *_ in drawn])
    for time, wanted, png, title in drawn:
        label = time_label(time, wanted, scale_s, shell.modes) if len(shell.times) > 1 else ""  # a static state: no time
        shell.show(time, f"{label}: {title}" if shell.modes else f"{title}: {label}" if label else title)
        if png:
            shell.save(png)
            print(f"{png}: {title} at t = {time:.6g}, coloured by {shell.field}")
    if not pictures:  # the ParaView window, at this time: set by the time keeper, since setting the animation
        simple.GetTimeKeeper().Time = drawn[0][0]  # scene's time from a --script start-up hangs ParaView 5.11


def arguments() -> list[str]:
    """The command line, or SHOW_SHELL_ARGS in the ParaView window (whose --script passes no arguments)."""
    if sys.argv[1:] or (sys.argv and sys.argv[0]):
        return sys.argv[1:]
    return shlex.split(os.environ.get("SHOW_SHELL_ARGS", ""))


if __name__ == "__main__":
    main(arguments())
