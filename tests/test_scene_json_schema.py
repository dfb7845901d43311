"""The JSON Schema of scene files (docs/scene.schema.json, workbench.core.scene_json_schema) that TOML editors check scenes with."""

import copy
import json
import tomllib
from pathlib import Path

import pytest
from jsonschema import Draft7Validator, Draft202012Validator

from test_scene import VALID
from workbench.core.scene_format import load_scene, scene_from_dict
from workbench.core.scene_json_schema import scene_json_schema, scene_json_schema_text
from workbench.studies import registry

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "docs" / "scene.schema.json"


@pytest.fixture(scope="module")
def shipped() -> dict:
    return json.loads(SHIPPED.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def validators(shipped) -> tuple:
    """The 2020-12 validator the schema declares, and the draft-7 one taplo reads every schema with."""
    return Draft202012Validator(shipped), Draft7Validator(shipped)


def schema_errors(validators: tuple, raw: dict) -> list[str]:
    """Each error of each validator as one line: where in the file, then the message; both validators must agree."""
    found = [sorted(f"{'.'.join(map(str, e.absolute_path))}: {e.message}" for e in v.iter_errors(raw)) for v in validators]
    assert found[0] == found[1], "draft 2020-12 and draft 7 read the schema differently"
    return found[0]


def workbench_error(raw: dict) -> str | None:
    """The loader's error, or the study scope's (workbench check), or None when the workbench accepts the scene."""
    try:
        scene = scene_from_dict(copy.deepcopy(raw), "case.toml")
        registry.check_scope(scene, registry.study(scene.study.type))
    except ValueError as error:  # SceneError is a ValueError
        return str(error)
    return None


def scene_files_by_rule() -> set[Path]:
    """The files .taplo.toml gives the scene schema: its rule's includes less its excludes."""
    (rule,) = tomllib.loads((REPO / ".taplo.toml").read_text())["rule"]
    assert rule["schema"]["path"] == "docs/scene.schema.json"
    matched = {p for pattern in rule["include"] for p in REPO.glob(pattern)}
    return matched - {p for pattern in rule.get("exclude", ()) for p in REPO.glob(pattern)}


@pytest.mark.fast
def test_every_scene_under_runs_validates(shipped, validators):
    """The shipped schema is valid JSON Schema, and every scene file under runs/ passes it (an editor must not flag a scene
    the workbench runs); .taplo.toml gives it to exactly the scene files, not the sweep files, another format."""
    Draft202012Validator.check_schema(shipped)
    Draft7Validator.check_schema(shipped)
    runs = sorted((REPO / "runs").rglob("*.toml"))
    scenes = [p for p in runs if "sweep" not in tomllib.loads(p.read_text())]
    assert len(scenes) >= 25 and len(runs) - len(scenes) >= 4
    assert scene_files_by_rule() == set(scenes)
    for path in scenes:
        assert schema_errors(validators, tomllib.loads(path.read_text())) == [], path


@pytest.mark.fast
def test_the_shipped_schema_is_current():
    """docs/scene.schema.json is generated from the scene schema: a key added or changed without regenerating it fails here."""
    assert SHIPPED.read_text(encoding="utf-8") == scene_json_schema_text(), "docs/scene.schema.json is stale: run `make docs`"


def changed(*changes: tuple[str, object], drop: str | None = None) -> dict:
    """VALID with each (dotted key or table, value) set and the dotted key ``drop`` removed."""
    raw = copy.deepcopy(VALID)
    for key, value in changes:
        section, _, name = key.partition(".")
        if name:
            raw.setdefault(section, {})[name] = value
        else:
            raw[section] = value
    if drop:
        section, _, name = drop.partition(".")
        del raw[section][name]
    return raw


OPEN = (("study.type", "open-angle"), ("geometry.sector", "open-quarter"), ("geometry.rim_angle", 2.0))

# (what is wrong, the scene, a word both the schema's and the workbench's message must contain)
REFUSED = [
    ("a misspelt key", changed(("geometry.inner_radus", 1e-6)), "inner_radus"),
    ("an unknown table", changed(("solvr", {"rtol": 1e-9})), "solvr"),
    ("a number written as text", changed(("material.density", "1100 kg/m^3")), "1100 kg/m^3"),
    ("a boolean for an integer", changed(("solver.max_iterations", True)), "max_iterations"),
    ("a strict bound met", changed(("material.poisson_ratio", 0.5)), "poisson_ratio"),
    ("an inclusive bound passed", changed(("solver.quadrature_degree", 9)), "quadrature_degree"),
    ("a list item out of range", changed(("study.type", "modes"), ("study.extra_targets", [1.0, -2.0])), "extra_targets"),
    ("a bad choice", changed(("geometry.sector", "octan")), "octan"),
    ("a bad integer choice", changed(("solver.element_degree", 3)), "element_degree"),
    ("a bad name", changed(("scene.name", "a/b")), "a/b"),
    ("a missing required key", changed(drop="load.inner_pressure"), "inner_pressure"),
    ("a key its condition requires, missing", changed(*OPEN[:2]), "rim_angle"),
    ("a key outside its condition", changed(("geometry.rim_angle", 2.0)), "rim_angle"),
    ("another study's key", changed(("study.end_periods", 1.0)), "end_periods"),
    ("another model's key", changed(("material.splay_constant", 1e-11)), "splay_constant"),
    ("an effect without its medium", changed(("study.type", "collapse"), ("ultrasound", {"amplitude": 1e5, "frequency": 1e6})),
     "liquid"),
    ("gas in an open shell", changed(*OPEN, ("gas", {"polytropic_index": 1.4})), "sector"),
    ("an odd imperfection on the octant", changed(("geometry.imperfection", 0.1), ("geometry.imperfection_degree", 3)),
     "imperfection_degree"),
    ("a preset the study has not measured", changed(("study.type", "buckling"), ("solver.accuracy", "draft")), "buckling"),
    ("an effect the study does not simulate", changed(("liquid", {"density": 1000.0})), "liquid"),
    ("a model the study does not solve", changed(("study.type", "lc-trends")), "model"),
    ("a sector the study does not mesh", changed(("study.type", "open-angle")), "sector"),
]

ACCEPTED = [
    ("the base scene", VALID),
    ("an inclusive bound met", changed(("output.snapshot_every", 0), ("solver.quadrature_degree", 8))),
    ("a strict bound nearly met", changed(("material.poisson_ratio", 0.4999))),
    ("a study's own key", changed(("study.type", "collapse"), ("study.end_periods", 1.0))),
    ("an even imperfection on the octant", changed(("geometry.imperfection", 0.1), ("geometry.imperfection_degree", 4))),
    ("an odd imperfection on the full shell", changed(("geometry.sector", "full"), ("geometry.imperfection", 0.1),
                                                     ("geometry.imperfection_degree", 3))),
    ("an effect with its medium", changed(("study.type", "collapse"), ("liquid", {"density": 1000.0}),
                                          ("ultrasound", {"amplitude": 1e5, "frequency": 1e6}))),
    ("a measured preset", changed(("solver.accuracy", "draft"))),
]


@pytest.mark.fast
@pytest.mark.parametrize(("what", "raw", "word"), REFUSED, ids=[case[0] for case in REFUSED])
def test_schema_and_workbench_refuse_alike(validators, what, raw, word):
    """Each kind of error the workbench refuses, the schema refuses too, both naming the key, table or value at fault
    (an editor that let these through, or flagged them elsewhere, would mislead)."""
    refused = workbench_error(raw)
    assert refused is not None and word in refused, refused
    errors = schema_errors(validators, raw)
    assert errors and any(word in line for line in errors), errors


@pytest.mark.fast
@pytest.mark.parametrize(("what", "raw"), ACCEPTED, ids=[case[0] for case in ACCEPTED])
def test_schema_and_workbench_accept_alike(validators, what, raw):
    """Values at the edge of a rule are accepted by both (an exclusive bound written as inclusive, or a rule applied
    beyond its condition, would flag a good scene)."""
    assert workbench_error(raw) is None
    assert schema_errors(validators, raw) == []


@pytest.mark.fast
def test_defaults_are_the_workbench_defaults():
    """Every key a scene under runs/ leaves out resolves to the default the schema shows (an editor completes that value)."""
    tables = scene_json_schema()["allOf"][0]["properties"]
    compared = 0
    for path in sorted((REPO / "runs").rglob("*.toml")):
        raw = tomllib.loads(path.read_text())
        if "sweep" in raw or "accuracy" in raw.get("solver", {}):  # a preset fills keys with its own values
            continue
        for section, table in load_scene(path).to_dict().items():
            for name, value in table.items():
                if name not in raw.get(section, {}) and (section, name) != ("scene", "name"):  # its default is the file name
                    assert tables[section]["properties"][name]["default"] == (list(value) if isinstance(value, tuple) else value), \
                        (path, section, name)
                    compared += 1
    assert compared > 500
