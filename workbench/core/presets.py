"""Accuracy presets (``solver.accuracy`` = draft, standard, fine): resolutions picked from measured ladders.

A study's presets are the ``presets`` of its committed ladder,
``docs/accuracy/<study>.json``, which ``workbench study accuracy --readme``
wrote (a study has presets exactly when that file exists): per preset, the
resolution settings and what that level measured on the study's headline
scene (``source``, the shell it describes under ``shell``): the relative
error of the quantity of interest against the study's reference, the wall
time and the DOFs. They were chosen there by ``choose_presets`` among the
levels of the ladder's main family whose mesh can write its fields
(``WRITABLE_MESH_SIZE``):

* ``standard``: the cheapest level whose error is at most half the study's
  target (``Study.target_error``);
* ``draft``: the cheapest level within ten times the target;
* ``fine``: the most accurate level measured.

Every run's summary carries ``accuracy``: its preset, an error estimate
(the preset's, or the matching measured level's, error times
``ESTIMATE_FACTOR``) and what the run cost. The estimate is measured on the
headline shells and given only for shells like them (``unlike_measured_shell``:
no thinner shell, no larger load, no effects); the tests check that it
bounds the true error there and on a thicker, more compressible shell and a
smaller load, within the band stated in ``tests/test_accuracy.py``.

No DOLFINx here: the scene loader (``workbench.core.scene_format``) calls ``apply_preset`` while it
reads a file.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any

from workbench.core.schema import copy_tables, error, from_override
from workbench.studies import registry

ESTIMATE_FACTOR = 2.0
# The coarsest mesh (units of R_I) a preset may use: on h = 0.3 the solve converges (the ladders run without
# fields), but writing the fields fails (DOLFINx's XDMF pull-back: "Newton method failed to converge for
# non-affine geometry" on the distorted curved cells; measured for inflation and modes); h = 0.15 writes them.
WRITABLE_MESH_SIZE = 0.15
#: The committed ladders, one ``<study.type>.json`` each.
LADDERS = Path(__file__).resolve().parents[2] / "docs" / "accuracy"


def measured_ladder(study) -> dict | None:
    """The committed ladder (accuracy.json) of the study named ``study``; None if it has none (read once)."""
    return _read_ladder(study) if isinstance(study, str) else None


@functools.cache
def _read_ladder(study: str) -> dict | None:

    path = LADDERS / f"{study}.json"
    return json.loads(path.read_text()) if study in {s.name for s in registry.STUDIES} and path.is_file() else None


def with_presets() -> tuple[str, ...]:
    """The studies that have measured presets, in registry order."""

    return tuple(s.name for s in registry.STUDIES if measured_ladder(s.name) is not None)


def measured_shell(scene) -> dict:
    """The numbers ``unlike_measured_shell`` compares: R_O/R_I - 1 and p/mu of ``scene`` (a ladder's ``shell``)."""
    return {"thickness_ratio": scene.outer_ratio - 1.0, "pressure_ratio": scene.pressure_ratio}


def resolution_overrides(settings: dict, inner_radius: float) -> list[str]:
    """``key=value`` overrides of resolution ``settings`` (the mesh size from units of R_I to m)."""
    def text(key: str, value) -> str:
        if key == "geometry.mesh_size":
            value = value * inner_radius
        return f'{key}="{value}"' if isinstance(value, str) else f"{key}={value!r}"

    return [text(key, value) for key, value in settings.items()]


def preset_settings(study: str, name: str) -> dict:
    """The resolution settings of preset ``name`` for ``study``; ValueError saying why if there is none."""
    ladder = measured_ladder(study)
    if ladder is None:
        raise ValueError(f"no measured presets for study {study!r} (only {', '.join(map(repr, with_presets()))})")
    return dict(ladder["presets"][name]["settings"])


def effective_settings(scene) -> dict:
    """The scene's mesh size (units of R_I, the automatic one resolved), degree, order, sector, and the study.* keys
    its study's ladder varies (collapse: steps per period, rho_inf)."""
    from geometry.shell import default_mesh_size

    g, s = scene.geometry, scene.solver
    values = {"geometry.mesh_size": g.mesh_size / g.inner_radius if g.mesh_size else default_mesh_size(scene.outer_ratio),
              "solver.element_degree": s.element_degree, "geometry.geometric_order": g.geometric_order,
              "geometry.sector": g.sector}
    ladder = registry.study(scene.study.type).ladder
    varied = {key for family in ladder.families for level in family.levels for key in level} if ladder else set()
    values.update({key: getattr(scene.study, key.partition(".")[2]) for key in sorted(varied) if key.startswith("study.")})
    return values


def same_resolution(settings: dict, effective: dict) -> bool:
    """Whether a level's settings (unset: octant, P2, order 2) are a scene's effective resolution."""
    full = {"geometry.sector": "octant", "solver.element_degree": 2, "geometry.geometric_order": 2, **settings}
    return set(full) == set(effective) and all(
        math.isclose(value, effective[key], rel_tol=1e-9) if isinstance(value, float) else value == effective[key]
        for key, value in full.items())


def choose_presets(levels: list[dict], target: float, effective_default: dict, main_family: str) -> dict:
    """draft, standard, fine from the levels of the ladder's main family (whose error falls at a steady observed
    order, so no preset rests on a lucky cancellation of errors) for the study's ``target`` relative error;
    ``default``, the level of any family at the scene's own resolution."""
    measured = [r for r in levels if r["converged"] and r["error"] is not None]
    done = [r for r in measured if r["family"] == main_family
            and r["settings"].get("geometry.mesh_size", 0.0) <= WRITABLE_MESH_SIZE]

    def entry(r: dict) -> dict:
        return {"label": r["label"], "family": r["family"], "settings": r["settings"], "error": r["error"],
                "wall_time_s": r["wall_time_s"], "dofs": r["dofs"], "peak_memory_mib": r["peak_memory_mib"]}

    def cheapest(limit: float) -> dict | None:
        fitting = [r for r in done if r["error"] <= limit]
        return entry(min(fitting, key=lambda r: r["wall_time_s"])) if fitting else None

    chosen = {"draft": cheapest(10 * target), "standard": cheapest(0.5 * target),
              "fine": entry(min(done, key=lambda r: r["error"])) if done else None}
    default = [r for r in measured if same_resolution(r["settings"], effective_default)]
    if default:
        chosen["default"] = entry(default[0])
    return {name: value for name, value in chosen.items() if value is not None}


def unlike_measured_shell(scene, measured: dict) -> str | None:
    """Why the errors measured on the ``measured`` shell (a ladder's ``shell``) do not carry over to ``scene``
    (None if they do).

    They are measured on the headline shells (R_O/R_I = 1.02, p/mu = 0.01, or 0 for modes) without effects.
    A thinner shell is refused: the same mesh can be far worse there (measured: R_O/R_I = 1.01 at p/mu = 0.005,
    h = 0.3 R_I: 42 % error; h = 0.15 R_I: 4.3 %). So is a larger load, or any effect."""
    if scene.effects_active:
        return f"the errors were measured without effects, this scene has {', '.join(scene.effects_active)}"
    if scene.outer_ratio - 1.0 < measured["thickness_ratio"] * (1 - 1e-9):
        return (f"the shell is thinner (R_O/R_I - 1 = {scene.outer_ratio - 1.0:.4g}) than the measured one "
                f"({measured['thickness_ratio']:g}), where a coarse mesh can be far worse")
    if abs(scene.pressure_ratio) > measured["pressure_ratio"] * (1 + 1e-9):
        return f"the load p/mu = {scene.pressure_ratio:.4g} is above the measured {measured['pressure_ratio']:g}"
    return None


def run_accuracy(scene, summary: dict) -> dict:
    """The summary's ``accuracy``: preset, error estimate (and where it comes from), what the run cost."""
    study = scene.study.type
    ladder = measured_ladder(study)
    table = ladder["presets"] if ladder else {}
    name = scene.solver.accuracy
    effective = effective_settings(scene)
    entry = table.get(name) if name else next(
        (e for e in table.values() if same_resolution(e["settings"], effective)), None)
    out = {"preset": name or None, "error_estimate": None, "estimate_source": None, "measured_on": None,
           "wall_time_s": summary.get("wall_time_s"), "dofs": summary.get("dofs")}
    unlike = unlike_measured_shell(scene, ladder["shell"]) if entry is not None else None
    if unlike:
        out["estimate_source"] = f"none: {unlike}; run `workbench study accuracy` on this scene"
    elif entry is not None:
        out.update({"error_estimate": ESTIMATE_FACTOR * entry["error"], "measured_on": ladder["source"],
                    "estimate_source": f"{ESTIMATE_FACTOR:g} x the error measured at {entry['label']} "
                                       f"on {ladder['source']} (workbench.core.presets)"})
    else:
        out["estimate_source"] = ("no measured level at this resolution; run `workbench study accuracy` on the scene"
                                  if ladder else f"no accuracy ladder for study {study!r}")
    return out


def apply_preset(raw: dict[str, Any], source: str, origins: dict[str, str], by_key: dict) -> dict[str, Any]:
    """raw with the resolution keys of its ``solver.accuracy`` preset filled in.

    An override (``--set``, ``--accuracy``) wins over the file: a preset given on the command line replaces the
    file's resolution keys, a key given on the command line replaces the file's preset's. A key that differs
    from the preset in the same place (both in the file, or both overrides) is an error naming both."""
    name = raw.get("solver", {}).get("accuracy", "")
    if not name or not isinstance(name, str) or name not in by_key["solver.accuracy"].kind:
        return raw  # none, or invalid: Schema.values names the field
    study = raw.get("study", {}).get("type")
    origin = from_override("solver.accuracy", origins)
    try:
        settings = preset_settings(study, name)
    except ValueError as exc:
        raise error(source, "solver.accuracy", f"{exc}{origin}") from None
    radius = raw.get("geometry", {}).get("inner_radius")
    raw = copy_tables(raw)
    for key, value in settings.items():
        if key == "geometry.mesh_size":
            if not isinstance(radius, (int, float)):
                continue  # Schema.values reports the missing or bad radius
            value = value * radius
        row = by_key[key]
        table = raw.setdefault(row.section, {})
        if row.name in table and (key in origins) == bool(origin):
            given = table[row.name]
            numbers = isinstance(given, (int, float)) and isinstance(value, (int, float))
            same = numbers and math.isclose(given, value, rel_tol=1e-9)
            if not (same or given == value):
                raise error(source, key, f"{given!r}{from_override(key, origins)} conflicts with solver.accuracy = "
                            f"{name!r}{origin}, which sets {key} = {value!r}; remove one of the two")
        if row.name not in table or key not in origins:
            table[row.name] = value
    return raw
