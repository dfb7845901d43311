"""Accuracy ladders (`workbench study accuracy`), presets (`solver.accuracy`) and the per-run error estimate."""

from __future__ import annotations

import json
import math
import statistics
import tomllib
from pathlib import Path

import pytest

from conftest import REPO, command, run_in_process
from workbench.core import accuracy, presets
from workbench.core.ladder import Family, Ladder
from workbench.core.scene_format import load_scene, scene_from_dict
from workbench.core.schema import SceneError
from workbench.studies import registry

RUNS = REPO / "runs"
DOCS = REPO / "docs" / "accuracy"
#: The studies with a committed ladder (and so presets); those with a target error.
WITH_PRESETS = presets.with_presets()
WITH_TARGET = [s.name for s in registry.STUDIES if s.target_error is not None]


# ---------------------------------------------------------------- bad input

@pytest.mark.fast
def test_unknown_preset_is_refused_naming_the_key(tmp_path):
    """A misspelt preset is an exit-2 one-liner naming solver.accuracy, and nothing is written."""
    out = tmp_path / "out"
    result = command(["run", str(RUNS / "inflation.toml"), "--accuracy", "standrad", "--out", str(out)])
    assert result.returncode == 2
    assert "solver.accuracy" in result.stderr and "'standard'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def _raw(path: Path) -> dict:
    return tomllib.loads(path.read_text())


@pytest.mark.fast
def test_conflicting_keys_in_the_same_place_are_refused():
    """A preset and a resolution key that disagree, both in the file or both overrides, name both (SceneError)."""
    raw = _raw(RUNS / "inflation.toml")
    raw["solver"] = {"accuracy": "standard", "element_degree": 1}
    with pytest.raises(SceneError, match=r"solver\.element_degree.*conflicts with solver\.accuracy = 'standard'"):
        scene_from_dict(raw, "scene.toml")
    with pytest.raises(SceneError, match=r"geometry\.mesh_size.*override.*conflicts with solver\.accuracy"):
        load_scene(RUNS / "inflation.toml", ["solver.accuracy='fine'", "geometry.mesh_size=3.3e-7"])


@pytest.mark.fast
def test_an_override_wins_over_the_file():
    """--accuracy replaces the file's resolution keys (runs/collapse.toml writes steps_per_period = 100);
    a --set resolution key replaces the file's preset's; a preset equal to the file's keys is no conflict."""
    standard = presets.preset_settings("collapse", "standard")
    scene = load_scene(RUNS / "collapse.toml", ["solver.accuracy='standard'"])
    assert scene.study.steps_per_period == standard["study.steps_per_period"]
    assert math.isclose(scene.geometry.mesh_size, standard["geometry.mesh_size"] * 1e-6)
    raw = _raw(RUNS / "collapse.toml")
    raw["solver"] = {"accuracy": "standard"}
    raw["study"].pop("steps_per_period")
    raw["study"].pop("rho_inf")
    scene = scene_from_dict(raw, "scene.toml", ["study.steps_per_period=300"])
    assert scene.study.steps_per_period == 300
    resolved = load_scene(RUNS / "collapse.toml", ["solver.accuracy='standard'"])
    assert scene_from_dict(tomllib.loads(resolved.to_toml()), "resolved.toml") == resolved


@pytest.mark.fast
def test_a_study_without_presets_and_bad_ladders_are_refused(tmp_path):
    """A preset for a study with no measured ladder, and `study accuracy` on such a study or with an unknown
    family, exit 2 with one line before any mesh work."""
    result = command(["check", str(RUNS / "buckling.toml"), "--accuracy", "draft"])
    assert result.returncode == 2 and "solver.accuracy" in result.stderr and "no measured presets" in result.stderr
    out = tmp_path / "ladder"
    for args in (["study", "accuracy", str(RUNS / "buckling.toml"), "--out", str(out)],
                 ["study", "accuracy", str(RUNS / "inflation.toml"), "--family", "P3", "--out", str(out)],
                 ["study", "accuracy", str(RUNS / "inflation.toml"), "--set", "material.poisson_ratio=0.6",
                  "--out", str(out)]):
        result = command(args)
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert not out.exists()


# ---------------------------------------------------------------- extrapolation

@pytest.mark.fast
def test_richardson_recovers_a_known_limit_and_order():
    """q(h) = 1 + 0.3 h^2.5 - the extrapolation gives back 1 and 2.5 (unequal refinement ratios)."""
    sizes = [0.3, 0.17, 0.1]
    value, order = accuracy.richardson(sizes, [1 + 0.3 * h ** 2.5 for h in sizes])
    assert abs(value - 1) < 1e-10 and abs(order - 2.5) < 1e-8
    with pytest.raises(ValueError, match="monotonically"):
        accuracy.richardson(sizes, [1.0, 1.1, 1.05])


@pytest.mark.fast
def test_judge_without_a_reference_extrapolates_and_says_so():
    """With no reference in the summaries the errors are against Richardson of the main (last) family, and
    the observed orders and the Pareto front follow from them."""
    family = Family("synthetic", "h", ({}, {}, {}))
    records = [{"converged": True, "mesh_size": h, "time_step": None, "wall_time_s": 1 / h ** 2,
                "summary": {"results": {"q": 2 + h ** 2}, "reference": {}}} for h in (0.4, 0.2, 0.1)]
    ladder = Ladder("q", "q", ("exact", "q"), "none", (family,))
    reference = accuracy.judge(ladder, [(family, records)])
    assert reference["kind"] == "richardson" and abs(reference["value"] - 2) < 1e-12
    assert [round(r["order"], 9) if r["order"] else None for r in records] == [None, 2.0, 2.0]
    assert all(r["pareto"] for r in records)
    assert math.isclose(records[0]["error"], 0.16 / 2)


@pytest.mark.fast
def test_judge_without_three_converged_levels_records_no_reference():
    """A ladder whose levels failed (or converge non-monotonically) has no Richardson reference: the judge must
    say so and leave the errors empty (the command then exits 1 with the failures recorded), not raise, which
    the command line reported as a bug in the workbench; the README text still renders."""
    family = Family("synthetic", "h", ({}, {}, {}))
    ladder = Ladder("q", "q", ("exact", "q"), "none", (family,))

    def level(h, converged, q=None):
        return {"converged": converged, "mesh_size": h, "time_step": None, "wall_time_s": 1.0, "family": family.name,
                "label": f"h={h}", "failure": "" if converged else "DIVERGED", "summary": {"results": {"q": q}, "reference": {}}}

    for records, why in (([level(0.4, False), level(0.2, False), level(0.1, False)], "0 of the 3 levels"),
                         ([level(0.4, True, 2.5), level(0.2, False), level(0.1, True, 2.1)], "2 of the 3 levels"),
                         ([level(0.4, True, 1.0), level(0.2, True, 1.1), level(0.1, True, 1.05)], "monotonically")):
        reference = accuracy.judge(ladder, [(family, records)])
        assert reference["kind"] == "none" and reference["value"] is None and why in reference["text"]
        assert all(r["error"] is None and r["order"] is None and not r["pareto"] for r in records)
    study = {"study": "inflation", "quantity": "q", "quantity_label": "q", "source": "scene.toml", "reference": reference,
             "levels": records, "wall_time_s": 3.0, "cpus": 2, "load_average": {"low": 1.0, "high": 2.0}, "settings_text": "",
             "presets": {}}
    for r in records:
        r.update(dofs=10, elements_through_thickness=1.0, mesh_s=0.1, compile_s=0.1, assembly_s=0.1, solve_s=0.1,
                 peak_memory_mib=100.0)
    assert "(none, —)" in accuracy.readme_region([study], {"inflation": "inflation.png"})


# ---------------------------------------------------------------- the presets' table

@pytest.mark.fast
def test_presets_are_those_of_the_committed_ladders():
    """A study has presets exactly when docs/accuracy/<study>.json exists: the three with a ladder and a target."""
    assert WITH_PRESETS == ("inflation", "collapse", "modes")
    assert {s.name for s in registry.STUDIES if s.ladder is not None} == set(WITH_PRESETS) == set(WITH_TARGET)
    assert {path.stem for path in DOCS.glob("*.json")} == set(WITH_PRESETS)
    with pytest.raises(ValueError, match=r"no measured presets for study 'buckling' \(only 'inflation', 'collapse', 'modes'\)"):
        presets.preset_settings("buckling", "draft")


@pytest.mark.fast
@pytest.mark.parametrize("study", WITH_PRESETS)
def test_presets_are_read_from_the_measured_ladder(study):
    """Each preset's settings are those docs/accuracy/<study>.json (written by the ladder) chose among its
    levels; its shell is the headline scene's; the standard preset's error is inside half the target, so the
    acceptance holds; a run at the scene's own resolution gets 2x the error of that measured level."""
    measured = json.loads((DOCS / f"{study}.json").read_text())
    levels = {level["label"]: level for level in measured["levels"]}
    for name, entry in measured["presets"].items():
        assert presets.preset_settings(study, name) == entry["settings"], name
        level = levels[entry["label"]]
        assert (level["settings"], level["error"], level["dofs"]) == (entry["settings"], entry["error"], entry["dofs"])
    assert measured["presets"]["standard"]["error"] <= 0.5 * registry.study(study).target_error
    assert len(measured["levels"]) >= 4
    scene = load_scene(REPO / measured["source"], list(accuracy.LEVEL_SETTINGS))
    assert measured["study"] == scene.study.type == study
    assert measured["shell"] == presets.measured_shell(scene)
    block = presets.run_accuracy(scene, {"wall_time_s": 1.0, "dofs": 10})
    default = measured["presets"].get("default")
    if default is None:
        assert block["error_estimate"] is None and "no measured level" in block["estimate_source"]
    else:
        assert block["error_estimate"] == presets.ESTIMATE_FACTOR * default["error"]
        assert block["measured_on"] == measured["source"] and default["label"] in block["estimate_source"]


@pytest.mark.fast
def test_summary_states_preset_estimate_and_cost(tmp_path):
    """A draft inflation run's summary says its preset, an error estimate that bounds its true error against
    the 1D solution (the estimate is 2x the error measured on this very scene, so the ratio is 2), and its cost."""
    summary = run_in_process(tmp_path, ["solver.accuracy='draft'"])
    block = summary["accuracy"]
    assert block["preset"] == "draft"
    true = summary["error"]["radial_1d"]["inner_radial_displacement"]
    # the run repeats the ladder's level, so the ratio is ESTIMATE_FACTOR to round-off (measured 2.0 exactly)
    assert block["error_estimate"] / true == pytest.approx(presets.ESTIMATE_FACTOR, rel=1e-6)
    assert block["wall_time_s"] > 0 and block["dofs"] == summary["dofs"]


# ---------------------------------------------------------------- --ranks and --readme

README_BEFORE = "# Accuracy\n\nText a person wrote, kept as it is.\n\n"
README_AFTER = "\n\n## After the tables\n\nMore text, also kept.\n"


@pytest.mark.mpi
def test_study_accuracy_on_two_ranks_rewrites_only_the_readme_region(tmp_path):
    """`make accuracy-docs` relies on --readme, and --ranks had never run (each level's mpirun failed at once
    inside the ladder's MPI process). A three-level ladder (P2 on straight cells, one load step to p/mu = 0.001)
    on 2 ranks a level: every level ran on 2 ranks (its provenance) and converged, each error is recomputed from
    its summary against the 1D solution, and the README between the markers is exactly the region made from
    accuracy.json, the text around it byte for byte what it was, the plot and ladder copied beside it."""
    docs = tmp_path / "docs"
    docs.mkdir()
    readme = docs / "README.md"
    readme.write_text(README_BEFORE + accuracy.BEGIN + "\nan old table\n" + accuracy.END + README_AFTER)
    out = tmp_path / "ladder"
    result = command(["study", "accuracy", str(RUNS / "inflation.toml"), "--family", "P2, straight cells", "--ranks", "2",
                      "--set", "study.load_steps=1", "--set", "load.inner_pressure=2e4", "--out", str(out),
                      "--readme", str(readme)], timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    study = json.loads((out / "accuracy.json").read_text())
    assert study["ranks"] == 2 and study["reference"]["kind"] == "independent"
    assert [level["label"] for level in study["levels"]] == ["P2 order=1 h=0.3", "P2 order=1 h=0.15", "P2 order=1 h=0.1"]
    for level in study["levels"]:
        directory = out / "levels" / level["directory"]
        assert level["converged"] and json.loads((directory / "provenance.json").read_text())["ranks"] == 2
        summary = json.loads((directory / "summary.json").read_text())
        value = summary["results"]["inner_radial_displacement"]
        exact = summary["reference"]["radial_1d"]["inner_radial_displacement"]
        assert level["value"] == value and level["error"] == pytest.approx(abs(value - exact) / exact, rel=1e-12)
    region = accuracy.readme_region([study], {"inflation": "inflation.png"})
    assert "| P2, straight cells |" in region and "an old table" not in region
    assert readme.read_text() == README_BEFORE + accuracy.BEGIN + "\n" + region + accuracy.END + README_AFTER
    assert (docs / "inflation.png").read_bytes() == (out / "accuracy.png").read_bytes()
    assert json.loads((docs / "inflation.json").read_text()) == study


# ---------------------------------------------------------------- acceptance ladders (make test-hard)

LADDER_CASES = {
    # scene, the family run (the main one of each ladder), the observed order its levels must show (between)
    # measured medians (docs/accuracy/*.json): inflation 4.4 (levels 1.1, 4.5, 4.3, 4.7, the coarsest one element
    # through the shell), collapse 2.2, modes 4.1; a P2 mesh converging at first order would fall below 3
    "inflation": ("inflation.toml", "P2, curved cells", (3.0, 6.0)),
    "collapse": ("collapse.toml", "time step, rho_inf 1.0, h 0.15", (1.7, 2.3)),
    "modes": ("modes.toml", "P2, curved cells", (3.0, 6.0)),
}


@pytest.mark.ladder
@pytest.mark.parametrize("study", sorted(LADDER_CASES))
def test_study_accuracy_ladder(tmp_path, study):
    """Acceptance: `workbench study accuracy` on the headline scene (its main family) gives at least four levels
    whose error against the independent reference falls at least tenfold, with accuracy.json (levels with error and
    wall_time_s), .csv, .md and .png; the median observed order is the method's (generalised-alpha at rho_inf = 1
    is second order in the time step; at the finest step the mesh's error takes over)."""
    scene, family, (low, high) = LADDER_CASES[study]
    out = tmp_path / study
    result = command(["study", "accuracy", str(RUNS / scene), "--family", family, "--out", str(out)], timeout=900)
    assert result.returncode == 0, result.stderr
    for name in ("accuracy.json", "accuracy.csv", "accuracy.md", "accuracy.png"):
        assert (out / name).stat().st_size > 0, name
    data = json.loads((out / "accuracy.json").read_text())
    levels = data["levels"]
    assert data["reference"]["kind"] == "independent"
    assert len(levels) >= 4 and all(level["converged"] for level in levels)
    assert all(level["wall_time_s"] > 0 and level["peak_memory_mib"] > 50 for level in levels)
    assert levels[0]["error"] / levels[-1]["error"] >= 10
    orders = [level["order"] for level in levels if level["order"] is not None]
    assert low < statistics.median(orders) < high, orders  # median: the finest level may meet another error
    assert len((out / "accuracy.csv").read_text().splitlines()) == len(levels) + 1


@pytest.mark.ladder
@pytest.mark.parametrize("study", sorted(WITH_TARGET))
def test_standard_preset_meets_its_target_and_its_estimate_brackets_the_error(tmp_path, study):
    """Acceptance: the headline scene at the standard preset is within its target (inflation and breathing
    frequency 0.1 %, collapse time 0.5 %) against the independent reference, and the summary's error estimate
    is 2x its true error: the ladder measured this very run. Measured ratios: 2.0 (inflation, modes) and 2.0004
    (collapse, whose time steps now stop at the Newton step tolerance rather than round-off); bound 5e-3."""
    scene = RUNS / f"{study}.toml"
    summary = run_in_process(tmp_path, ["solver.accuracy='standard'"], scene)
    name, key = registry.study(study).ladder.reference
    true = summary["error"][name][key]
    assert true < registry.study(study).target_error
    block = summary["accuracy"]
    assert block["preset"] == "standard"
    assert block["error_estimate"] / true == pytest.approx(presets.ESTIMATE_FACTOR, rel=5e-3)


OTHER_SHELLS = [  # (study, overrides): a thicker, more compressible shell; a smaller load
    ("inflation", ["material.poisson_ratio=0.45", "geometry.outer_radius=1.05e-6"]),
    ("inflation", ["load.inner_pressure=1e5"]),
    ("modes", ["material.poisson_ratio=0.45", "geometry.outer_radius=1.05e-6"]),
    ("collapse", ["load.inner_pressure=1e5", "study.end_periods=0.4"]),
]


@pytest.mark.ladder
@pytest.mark.parametrize("study, sets", OTHER_SHELLS)
def test_standard_estimate_brackets_the_error_on_other_shells(tmp_path, study, sets):
    """The estimate, measured on the headline shell, still bounds the true error on shells it is offered for
    (not thinner, no larger load), within 1 <= estimate / true <= 20; a thinner shell gets no estimate."""
    scene = RUNS / f"{study}.toml"
    summary = run_in_process(tmp_path, ["solver.accuracy='standard'", *sets], scene)
    name, key = registry.study(study).ladder.reference
    true = summary["error"][name][key]
    assert 1.0 <= summary["accuracy"]["error_estimate"] / true <= 20.0, (true, summary["accuracy"])


@pytest.mark.fast
def test_no_estimate_for_a_thinner_shell():
    """A shell thinner than the measured one gets no estimate, with the reason (a coarse mesh can be far worse)."""
    scene = load_scene(RUNS / "inflation.toml", ["solver.accuracy='standard'", "geometry.outer_radius=1.01e-6",
                                                 "load.inner_pressure=1e5"])
    block = presets.run_accuracy(scene, {"wall_time_s": 1.0, "dofs": 10})
    assert block["error_estimate"] is None and "thinner" in block["estimate_source"]
