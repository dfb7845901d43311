"""The plot of a sweep: result columns of sweep.csv against one swept key, one line per series.

The ``[plot]`` table of a sweep file: ``x`` (a swept key), ``x_scale`` and
``y_scale`` (factors, e.g. 1e-6 for MPa, 1e9 for ns), ``x_label``,
``y_label``, ``title``, ``log_x``, ``file`` (default ``sweep.png``) and
``[[plot.series]]`` tables with ``column`` (a sweep.csv column), ``label``,
``study`` (only the rows of that study), ``scale_by`` (a column to multiply
by first, e.g. ``time_scale_s`` for a nondimensional time) and ``style``
(a matplotlib format string). Rows that did not converge are left out.
"""

from __future__ import annotations

from pathlib import Path

from workbench.post.plots import _save, plt


def sweep_plot(directory: Path, spec: dict, rows: list[dict]) -> str:
    """Draw the series of ``spec`` from ``rows``; returns the file name."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x_key = spec["x"]
    for series in spec["series"]:
        points = sorted(
            (row[x_key] * spec.get("x_scale", 1.0),
             row[series["column"]] * (row[series["scale_by"]] if "scale_by" in series else 1.0) * spec.get("y_scale", 1.0))
            for row in rows
            if row["converged"] and row.get(series["column"]) is not None
            and series.get("study", row["study"]) == row["study"])
        if points:
            xs, ys = zip(*points)
            ax.plot(xs, ys, series.get("style", "o-"), label=series.get("label", series["column"]))
    if spec.get("log_x"):
        ax.set_xscale("log")
    ax.set_xlabel(spec.get("x_label", x_key))
    ax.set_ylabel(spec.get("y_label", ""))
    if "title" in spec:
        ax.set_title(spec["title"], fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, directory / spec.get("file", "sweep.png"))
