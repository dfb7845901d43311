"""The front picture of the docs: a collapse run's shell when first most compressed and at its end, beside its
collapse curve.

Left, the octant drawn by ParaView (workbench/paraview/show_shell.py) at the most compressed state of the first
period and at the run's last snapshot (where a buckling run shows its shape motion), coloured by the hoop Cauchy
stress on one colour range; right,
the inner face's mean radial displacement against time, with the independent 1D nonlinear radial dynamics of
the same shell and load. Made from the headline run by ``make pictures``::

    python -m workbench.post.front_picture results/collapse docs/images/headline.png
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from workbench.post import renders  # noqa: E402
from workbench.references import radial_dynamics  # noqa: E402
from workbench.references.breathing import breathing_frequency  # noqa: E402


def first_compression(t: np.ndarray, inner: np.ndarray, period: float) -> float:
    """The time of the smallest inner displacement in the first ``period``."""
    first = t <= period
    return float(t[first][np.argmin(inner[first])])


def front_picture(run: Path, png: Path) -> Path:
    """Draw ``png`` from the collapse run in directory ``run`` (its fields.xdmf, history.csv and summary.json)."""
    summary = json.loads((run / "summary.json").read_text())
    if summary.get("study") != "collapse" or not summary.get("converged"):
        raise ValueError(f"{run}: not a converged collapse run (summary.json)")
    with open(run / "history.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    t = np.array([float(row["time"]) for row in rows])
    inner = np.array([float(row["inner_radial_displacement"]) for row in rows])
    nondimensional = summary["nondimensional"]
    ratio, p_hat, beta = nondimensional["outer_ratio"], nondimensional["pressure_ratio"], nondimensional["beta"]
    nu = beta / (1 + 2 * beta)  # beta = nu / (1 - 2 nu)
    period = 2 * math.pi / breathing_frequency(ratio, nu)
    first, last = first_compression(t, inner, period), renders.written_times(run / "fields.xdmf")[-1]
    with tempfile.TemporaryDirectory() as scratch:
        paths = [Path(scratch) / "first.png", Path(scratch) / "last.png"]
        frames = [renders.Frame(first, str(paths[0]), " "), renders.Frame(last, str(paths[1]), " ")]
        renders.render(run, "fields.xdmf", frames, print, view=("--size", "600", "560"))
        if not all(path.is_file() for path in paths):
            raise RuntimeError("ParaView drew no pictures (is pvbatch installed? make setup-viz)")
        images = [plt.imread(path) for path in paths]
    motion = radial_dynamics.radial_collapse(p_hat, ratio, nu, end_time=float(t[-1]))
    fig = plt.figure(figsize=(15, 4.6))
    grid = fig.add_gridspec(1, 3, width_ratios=[1, 1, 1.5], wspace=0.05)
    titles = (f"most compressed, t = {first:.3g} gamma", f"t = {last:.3g} gamma, {last / period:.2g} periods on")
    for k, (image, title) in enumerate(zip(images, titles)):
        ax = fig.add_subplot(grid[0, k])
        ax.imshow(image)
        ax.set_axis_off()
        ax.set_title(f"{title}\n(hoop stress / mu)")
    ax = fig.add_subplot(grid[0, 2])
    ax.plot(t, inner, "-", color="tab:blue", lw=2, label="3D, this workbench")
    ax.plot(motion.t, motion.inner_displacement, "--", color="k", lw=1.2, label="1D nonlinear radial dynamics")
    for when in (first, last):
        ax.axvline(when, color="grey", lw=0.8, ls=":")
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_xlabel("t / gamma")
    ax.set_ylabel("inner face (r - R) / R_I")
    ax.yaxis.set_label_position("right")
    ax.yaxis.tick_right()
    ax.legend(fontsize=9, loc="upper right")
    ax.set_title(f"released from p/mu = {p_hat:.3g}: collapse time {summary['results']['collapse_time']:.4f} gamma")
    ax.grid(alpha=0.3)
    png.parent.mkdir(parents=True, exist_ok=True)
    tmp = png.with_name(f".{png.name}.tmp.png")
    fig.savefig(tmp, dpi=100, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(png)
    return png


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("run", type=Path, help="a collapse run's output directory (with fields.xdmf)")
    parser.add_argument("png", type=Path, help="the picture to write")
    args = parser.parse_args(argv)
    print(f"wrote {front_picture(args.run, args.png)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
