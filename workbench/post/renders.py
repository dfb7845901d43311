"""Pictures of the shell from ParaView: the run's XDMF drawn by workbench/paraview/show_shell.py under pvbatch
(collapse, modes and open-angle studies).

Rendering is an optional output (``output.renders``), queued by a study with ``RunOutput.defer`` after its
field files, so it runs on rank 0 once summary.json holds the answer, and a failed render costs no result. A
study with work left after its last field file starts the call then (``RunOutput.start_background``), and
pvbatch draws while the study finishes.
Where ParaView is not installed the run log says so in one note and nothing is rendered. pvbatch draws
through X: without a display it runs under xvfb-run, or, where that is missing too, with
``--force-offscreen-rendering`` (which works only in a ParaView built for EGL or OSMesa).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable
from xml.etree import ElementTree

from workbench.core.child_processes import every_core, outside_mpi_job

SCRIPTS = Path(__file__).resolve().parent.parent / "paraview"
SHOW_SHELL = SCRIPTS / "show_shell.py"
#: Seconds one pvbatch call may take (measured: 3.5 s for three pictures of a coarse octant, 2 s of it start-up).
TIMEOUT_S = 300.0
#: The lowest modes drawn (rigid modes left out).
MODES_DRAWN = 4
#: Seconds each snapshot is shown in an animation.
FRAME_SECONDS = 0.25
#: What a machine without ParaView needs, for the note.
INSTALL = "Debian: apt-get install paraview python3-paraview xvfb xauth"


@dataclass(frozen=True)
class Frame:
    """One picture: the state nearest ``time`` (nondimensional; a mode's index) saved as ``png``, titled ``title``."""

    time: float
    png: str
    title: str


def pvbatch_command() -> list[str] | None:
    """How to start pvbatch here: directly with a display, else under xvfb-run, else offscreen; None without it."""
    pvbatch = shutil.which("pvbatch")
    if pvbatch is None:
        return None
    if os.environ.get("DISPLAY"):
        return [pvbatch]
    xvfb_run = shutil.which("xvfb-run")
    return [xvfb_run, "-a", pvbatch] if xvfb_run else [pvbatch, "--force-offscreen-rendering"]


def render(directory: Path, xdmf: str, frames: list[Frame], log: Callable[[str], None], view: tuple[str, ...] = ()) -> list[str]:
    """Draw ``frames`` of ``directory/xdmf`` in one pvbatch call and wait for it (``view``: show_shell.py's view
    options, such as ``--meridian``); the PNG names written. See start_render for what can go wrong."""
    rendering = start_render(directory, xdmf, frames, log, view)
    return rendering.wait() if rendering is not None else []


def start_render(directory: Path, xdmf: str, frames: list[Frame], log: Callable[[str], None],
                 view: tuple[str, ...] = ()) -> Rendering | None:
    """Start drawing ``frames`` of ``directory/xdmf`` in one pvbatch call, in the background: the caller goes on
    with its own work and collects the pictures with ``Rendering.wait()``.

    ParaView absent: one note in the log and None. Raises RuntimeError if the XDMF file is missing; wait() raises
    it if pvbatch fails or takes longer than TIMEOUT_S (the deferred-output runner notes it as a warning); no
    half-written PNG is left."""
    command = pvbatch_command()
    if command is None:
        log(f"note: no pictures of the shell: ParaView's pvbatch is not installed ({INSTALL})")
        return None
    if not (directory / xdmf).is_file():
        raise RuntimeError(f"{xdmf} is not in the run directory (the fields went elsewhere): nothing to draw")
    argv = [*command, str(SHOW_SHELL), str(directory / xdmf), *view]
    for frame in frames:
        argv += ["--render", repr(frame.time), str(directory / frame.png), frame.title]
    return Rendering(argv, directory, frames, log)


#: Exit statuses of a pvbatch that aborted (SIGABRT, directly or reported by xvfb-run's shell): VTK aborts when
#: it cannot open its X display, as when two xvfb-run -a calls pick the same free display at once.
ABORTED = (-signal.SIGABRT, 128 + signal.SIGABRT)


class Rendering:
    """A pvbatch call under way (start_render); one that aborts is started once more."""

    def __init__(self, argv: list[str], directory: Path, frames: list[Frame], log: Callable[[str], None]):
        self.argv, self.directory, self.frames, self.log = argv, directory, frames, log
        self._start()
        self._retried = False

    def _start(self) -> None:
        self.process = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                        start_new_session=True, env=outside_mpi_job(os.environ), preexec_fn=every_core)
        self._started = time.monotonic()

    def wait(self) -> list[str]:
        """Wait for the pictures (TIMEOUT_S from the start at most); the PNG names written. Raises RuntimeError if
        pvbatch failed (an abort twice) or timed out."""
        remaining = max(TIMEOUT_S - (time.monotonic() - self._started), 0.0)
        try:
            _, stderr = self.process.communicate(timeout=remaining)
        except subprocess.TimeoutExpired:
            self.cancel()
            raise RuntimeError(f"pvbatch took longer than {TIMEOUT_S:.0f} s") from None
        if self.process.returncode in ABORTED and not self._retried:
            _remove_partial(self.directory, self.frames)
            self.log(f"note: pvbatch aborted (exit status {self.process.returncode}: "
                     f"{(stderr.strip().splitlines() or ['no message'])[-1]}); drawing again")
            self._retried = True
            self._start()
            return self.wait()
        if self.process.returncode != 0:
            _remove_partial(self.directory, self.frames)
            tail = (stderr.strip().splitlines() or ["no message"])[-1]
            if "No module named 'paraview'" in stderr:
                tail += f" (ParaView's Python modules are missing; {INSTALL})"
            raise RuntimeError(f"pvbatch failed (exit status {self.process.returncode}): {tail}")
        written = [frame.png for frame in self.frames if (self.directory / frame.png).is_file()]
        shown = [name for name in written if not name.startswith(".")]
        if shown:
            self.log(f"pictures of the shell (ParaView): {', '.join(shown)}")
        return written

    def cancel(self) -> None:
        """Stop the call (xvfb-run, its X server and pvbatch: the whole session) and remove what it left."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.communicate()
        _remove_partial(self.directory, self.frames)


def written_times(path: Path) -> list[float]:
    """The snapshot times of a DOLFINx XDMF time series (those of its first temporal collection)."""
    series = next(grid for grid in ElementTree.parse(path).iter("Grid") if grid.get("CollectionType") == "Temporal")
    return [float(grid.find("Time").get("Value")) for grid in series.findall("Grid")]


def animation_frames(directory: Path, xdmf: str, gif: str) -> list[Frame]:
    """One hidden frame for each written snapshot of ``directory/xdmf``, to be joined into ``gif``."""
    return [Frame(t, f".{gif}.frame{k:04d}.png", f"t = {t:.4g} gamma")
            for k, t in enumerate(written_times(directory / xdmf))]


def write_animation(directory: Path, gif: str, frames: list[Frame], log: Callable[[str], None]) -> list[str]:
    """Join the rendered ``frames`` into ``directory/gif`` (imageio, FRAME_SECONDS each, looping), written
    atomically; the caller removes the frame files (remove_frames). Without imageio: one note, and no animation."""
    imageio = _imageio()
    if imageio is None:
        log("note: no animation: imageio is not installed (Debian: apt-get install python3-imageio)")
        return []
    images = [imageio.imread(path) for path in (directory / frame.png for frame in frames) if path.is_file()]
    if not images:
        return []
    tmp = directory / f".{gif}.tmp{os.getpid()}.gif"
    imageio.mimsave(tmp, images, format="GIF", duration=FRAME_SECONDS, loop=0)
    tmp.replace(directory / gif)
    log(f"animation of the run (ParaView, {len(images)} frames): {gif}")
    return [gif]


def remove_frames(directory: Path, frames: list[Frame]) -> None:
    """Delete the files of ``frames`` (an animation's, once joined or after a failure)."""
    for frame in frames:
        (directory / frame.png).unlink(missing_ok=True)


def _imageio():
    """imageio's reading and writing functions, or None where it is not installed."""
    try:
        import imageio.v2 as imageio
    except ImportError:
        try:
            import imageio  # before 2.16 (Debian bookworm's 2.4) there is no v2 module
        except ImportError:
            return None
    return imageio


def _remove_partial(directory: Path, frames: list[Frame]) -> None:
    """Delete the temporary files a stopped pvbatch left (show_shell.py writes .<name>.tmp<pid>.png, then renames)."""
    for frame in frames:
        for leftover in directory.glob(f".{frame.png}.tmp*.png"):
            leftover.unlink(missing_ok=True)


def collapse_frames(compressed_time: float | None, growth: dict) -> list[Frame]:
    """The released shell (t = 0), its most compressed state and, where the non-spherical flag tripped, its state then."""
    frames = [Frame(0.0, "shell_release.png", "released")]
    if compressed_time is not None:
        frames.append(Frame(compressed_time, "shell_compressed.png", "most compressed"))
    if growth.get("flagged"):
        frames.append(Frame(growth["flag_time"], "shell_non_spherical.png", "non-spherical flag"))
    return frames


def meridian_frame() -> Frame:
    """The open shell's deformed meridian (its final state, the one written)."""
    return Frame(0.0, "shell_meridian.png", "open shell: the deformed meridian y = 0 at true scale, undeformed in grey")


def mode_frames(modes: list[dict], count: int = MODES_DRAWN) -> list[Frame]:
    """The ``count`` lowest elastic modes (summary.json's ``modes``, each drawn at 'time' = its index), labelled
    with their family and degree."""
    elastic = sorted((m for m in modes if m["kind"] != "rigid"), key=lambda m: m["omega"])[:count]
    return [Frame(float(m["index"]), f"mode_{m['index']}.png",
                  f"{m['kind']} n = {m['degree']}, omega gamma = {m['omega']:.5g} ({m['frequency_hz'] / 1e6:.4g} MHz)")
            for m in elastic]


#: The animation of a collapse run's snapshots (with ParaView and imageio).
ANIMATION = "collapse.gif"


class CollapsePictures:
    """The shell at release, most compressed and flagged, and with ``animation`` every snapshot joined into
    ANIMATION: drawn by ParaView in one background call, collected by ``wait()``."""

    def __init__(self, rendering: Rendering, directory: Path, movie: list[Frame], log):
        self.rendering, self.directory, self.movie, self.log = rendering, directory, movie, log

    @classmethod
    def start(cls, directory: Path, compressed_time: float | None, growth: dict, animation: bool,
              log) -> CollapsePictures | None:
        """Start the call; None where ParaView is not installed (the log says so)."""
        stills = collapse_frames(compressed_time, growth)
        movie = animation_frames(directory, "fields.xdmf", ANIMATION) if animation else []
        rendering = start_render(directory, "fields.xdmf", stills + movie, log)
        return cls(rendering, directory, movie, log) if rendering is not None else None

    def wait(self) -> list[str]:
        """The file names written."""
        try:
            written = self.rendering.wait()
            shown = [name for name in written if not name.startswith(".")]
            return shown + (write_animation(self.directory, ANIMATION, self.movie, self.log) if self.movie else [])
        finally:
            remove_frames(self.directory, self.movie)

    def cancel(self) -> None:
        self.rendering.cancel()
        remove_frames(self.directory, self.movie)
