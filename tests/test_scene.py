"""Tests of the scene-file schema, loader and validator (workbench.core.scene, .schema, .scene_docs)."""

import copy
import pickle
from pathlib import Path

import pytest
import tomli_w

from workbench.core.scene import DERIVED, EFFECTS
from workbench.core.scene_docs import reference_markdown
from workbench.core.scene_format import load_scene, scene_from_dict, schema
from workbench.core.schema import Bound, SceneError

pytestmark = pytest.mark.fast  # the whole module is in the fast tier (make test)

REPO = Path(__file__).resolve().parents[1]

VALID = {
    "scene": {"description": "test case"},
    "geometry": {"inner_radius": 1e-6, "outer_radius": 1.02e-6},
    "material": {"shear_modulus": 20e6, "poisson_ratio": 0.48, "density": 1100.0},
    "load": {"inner_pressure": 2e5},
    "study": {"type": "inflation"},
}


def write(tmp_path: Path, raw: dict, name: str = "case.toml") -> Path:
    """Write raw as a TOML scene file in tmp_path."""
    path = tmp_path / name
    path.write_text(tomli_w.dumps(raw))
    return path


def with_value(key: str, value) -> dict:
    """VALID with key (dotted) set to value."""
    raw = copy.deepcopy(VALID)
    section, name = key.split(".")
    raw.setdefault(section, {})[name] = value
    return raw


def test_round_trip(tmp_path):
    """to_toml must write a file that loads back to the same scene (it is saved as resolved_scene.toml)."""
    scene = load_scene(write(tmp_path, VALID))
    resolved = tmp_path / "resolved_scene.toml"
    resolved.write_text(scene.to_toml())
    again = load_scene(resolved)
    assert again == scene
    assert again.to_dict() == scene.to_dict()


def test_defaults_filled(tmp_path):
    """Keys left out of the file take their documented defaults, and to_dict shows every key."""
    scene = load_scene(write(tmp_path, VALID, "my-case.toml"))
    assert scene.name == "my-case"
    assert scene.geometry.sector == "octant"
    assert scene.geometry.mesh_size == 0.0
    assert scene.geometry.geometric_order == 2
    assert scene.study.load_steps == 10 and scene.study.max_cutbacks == 6
    assert scene.solver.linear_solver == "mumps" and scene.solver.rtol == 1e-9
    assert scene.output.fields is True and scene.output_dir == Path("results/my-case")
    resolved = scene.to_dict()
    values = {f"{s}.{k}": v for s, table in resolved.items() for k, v in table.items()}  # what `when` conditions read
    expected = {f.key for f in schema().fields if f.section not in EFFECTS and f.applies(values)}
    assert expected == {f"{s}.{k}" for s, table in resolved.items() for k in table}


def test_derived_values(tmp_path):
    """The nondimensional groups are derived from SI inputs, not assumed."""
    scene = load_scene(write(tmp_path, VALID))
    assert scene.material.beta == pytest.approx(12.0)
    assert scene.pressure_ratio == pytest.approx(0.01)
    assert scene.outer_ratio == pytest.approx(1.02)
    assert scene.thickness == pytest.approx(2e-8)
    assert scene.time_scale == pytest.approx((1100 * 1e-12 / 20e6) ** 0.5)
    assert set(scene.derived()) == {key for key, _, _ in DERIVED}


def test_int_accepted_for_float(tmp_path):
    """An integer where a float is expected is fine in TOML and is stored as float."""
    scene = load_scene(write(tmp_path, with_value("material.density", 1100)))
    assert scene.material.density == 1100.0 and isinstance(scene.material.density, float)


BAD = [
    ("unknown key", with_value("geometry.colour", "red"), [], "geometry.colour: unknown key"),
    ("unknown section", with_value("effects.surface_tension", 0.07), [], "effects: unknown section"),
    ("misspelled key", with_value("material.poison_ratio", 0.4), [],
     "material.poison_ratio: unknown key (did you mean material.poisson_ratio?)"),
    ("wrong type", with_value("study.load_steps", 2.5), [], "study.load_steps: expected an integer"),
    ("string with unit", with_value("material.shear_modulus", "20 MPa"), [],
     "material.shear_modulus: expected a number in Pa, got string '20 MPa'; plain numbers are SI base units"),
    ("bool for number", with_value("material.density", True), [],
     "material.density: expected a number in kg/m^3, got boolean true"),
    ("nu = 0.5", with_value("material.poisson_ratio", 0.5), [], "material.poisson_ratio: must be less than 0.5"),
    ("nu = -1", with_value("material.poisson_ratio", -1), [], "material.poisson_ratio: must be greater than -1"),
    ("R_O < R_I", with_value("geometry.outer_radius", 9e-7), [],
     "geometry.outer_radius: must be greater than geometry.inner_radius (1e-06 m), got 9e-07"),
    ("R_O = R_I", with_value("geometry.outer_radius", 1e-6), [], "geometry.outer_radius: must be greater than"),
    ("negative density", with_value("material.density", -1100.0), [], "material.density: must be greater than 0"),
    ("NaN", with_value("load.inner_pressure", float("nan")), [], "load.inner_pressure: must be a finite number"),
    ("inf", with_value("material.shear_modulus", float("inf")), [], "material.shear_modulus: must be a finite"),
    ("bad choice", with_value("solver.linear_solver", "lu"), [], "solver.linear_solver: must be one of"),
    ("mesh too coarse", with_value("geometry.mesh_size", 1e-5), [], "geometry.mesh_size: must be less than"),
    ("not a table", {**VALID, "geometry": 3}, [], "geometry: expected a table [geometry]"),
    ("missing required key", {k: v for k, v in VALID.items() if k != "load"}, [],
     "load: missing required key load.inner_pressure"),
    ("bad override key", VALID, ["material.poison_ratio=0.45"],
     "material.poison_ratio (did you mean material.poisson_ratio?)"),
    ("bad override value", VALID, ["material.poisson_ratio=0.7"],
     "material.poisson_ratio: must be less than 0.5, got 0.7 (from override 'material.poisson_ratio=0.7')"),
    ("override without =", VALID, ["material.poisson_ratio"], "material.poisson_ratio"),
]


@pytest.mark.parametrize("raw, overrides, expected", [case[1:] for case in BAD], ids=[case[0] for case in BAD])
def test_bad_input_rejected(tmp_path, raw, overrides, expected):
    """Each kind of mistake gives one line naming the file and the dotted key."""
    path = write(tmp_path, raw)
    with pytest.raises(SceneError) as info:
        load_scene(path, overrides)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert expected in message


def test_broken_toml(tmp_path):
    """A TOML syntax error is one line naming the file, line and column."""
    path = tmp_path / "broken.toml"
    path.write_text("[geometry]\ninner_radius = \n")
    with pytest.raises(SceneError, match=r"broken\.toml: invalid TOML: .*line 2, column 16") as info:
        load_scene(path)
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path):
    """A missing scene file is reported by name, not as a traceback."""
    path = tmp_path / "nowhere.toml"
    with pytest.raises(SceneError, match="nowhere.toml: no such scene file"):
        load_scene(path)


def test_overrides_applied(tmp_path):
    """--set values are read as TOML, or as bare text when they are not TOML."""
    scene = load_scene(write(tmp_path, VALID),
                       ["material.poisson_ratio=0.45", "geometry.sector=full", 'study.type="inflation"',
                        "study.load_steps=20", "output.plots=false", "scene.name=2024"])
    assert scene.material.poisson_ratio == 0.45
    assert scene.geometry.sector == "full"
    assert scene.study.load_steps == 20
    assert scene.output.plots is False
    assert scene.name == "2024"


def test_override_adds_missing_required(tmp_path):
    """An override can supply a key the file leaves out, and is validated like the file."""
    raw = {k: v for k, v in VALID.items() if k != "load"}
    assert load_scene(write(tmp_path, raw), ["load.inner_pressure=-1e4"]).pressure_ratio == pytest.approx(-5e-4)
    with pytest.raises(SceneError, match="load.inner_pressure: expected a number in Pa"):
        load_scene(write(tmp_path, raw), ["load.inner_pressure=high"])


def test_scene_from_dict_leaves_input_alone():
    """Sweeps reuse one dict for many scenes, so validation and overrides must not mutate it."""
    raw = copy.deepcopy(VALID)
    scene = scene_from_dict(raw, "sweep.toml", ["geometry.outer_radius=1.1e-6"])
    assert scene.outer_ratio == pytest.approx(1.1)
    assert raw == VALID
    assert scene.name == "sweep"


def test_pickle():
    """Scenes cross process boundaries (MPI, sweeps), so the generated classes must pickle."""
    scene = scene_from_dict(VALID, "case.toml")
    assert pickle.loads(pickle.dumps(scene)) == scene


def test_headline_scene_file():
    """runs/inflation.toml is the thesis's headline case: R_O/R_I = 1.02, beta = 12, p/mu = 0.01."""
    scene = load_scene(REPO / "runs" / "inflation.toml")
    assert scene.name == "inflation" and scene.study.type == "inflation"
    assert scene.geometry.sector == "octant" and scene.geometry.mesh_size == 0.0
    assert scene.outer_ratio == pytest.approx(1.02)
    assert scene.material.beta == pytest.approx(12.0)
    assert scene.pressure_ratio == pytest.approx(0.01)


def test_schema_consistent():
    """Every row names a known section, and cross-field bounds refer to earlier rows (checked first)."""
    fields = schema().fields
    keys = [f.key for f in fields]
    assert len(keys) == len(set(keys))
    for i, field in enumerate(fields):
        assert field.section in schema().sections and field.name.isidentifier() and field.doc
        for check in field.checks:
            if isinstance(check, Bound) and isinstance(check.ref, str):
                assert check.ref in keys[:i]


def test_reference_covers_schema():
    """The generated reference documents every key and derived value, so docs/scene_reference.md cannot drift."""
    text = reference_markdown()
    assert text.startswith("# Scene reference")
    assert "SI base units" in text and "never assumed" in text
    for field in schema().fields:
        assert f"| `{field.key}` |" in text
    for key, _, _ in DERIVED:
        assert f"| `{key}` |" in text


def test_effects_absent_by_default():
    """A scene without effect tables declares none: each effect attribute is None, none is listed."""
    scene = scene_from_dict(VALID)
    assert scene.effects_active == ()
    assert all(getattr(scene, name) is None for name in EFFECTS)


def test_effect_table_declares_effect(tmp_path):
    """An effect table turns its effect on, fills its defaults, and survives the round trip."""
    raw = copy.deepcopy(VALID) | {"gas": {"polytropic_index": 1.095}, "ambient": {"pressure": 101325.0},
                                  "liquid": {"density": 1000.0}}
    scene = scene_from_dict(raw)
    assert scene.effects_active == ("ambient", "gas", "liquid")
    assert scene.liquid.viscosity == 0.0 and scene.gas.polytropic_index == 1.095
    resolved = tmp_path / "resolved_scene.toml"
    resolved.write_text(scene.to_toml())
    assert load_scene(resolved) == scene


def test_effect_needing_another_is_refused():
    """Ultrasound acts through the liquid; declaring it alone is an error naming both tables."""
    raw = copy.deepcopy(VALID) | {"ultrasound": {"amplitude": 1e5, "frequency": 5e6}}
    with pytest.raises(SceneError, match=r"ultrasound: needs the \[liquid\] table"):
        scene_from_dict(raw)


def test_effect_required_key_named():
    """A declared effect must give its required constants."""
    with pytest.raises(SceneError, match="missing required key gas.polytropic_index"):
        scene_from_dict(copy.deepcopy(VALID) | {"gas": {}})


def test_key_of_another_model_is_refused():
    """Keys of the neo-Hookean solid are errors for the liquid-crystal model, and are not required by it."""
    raw = copy.deepcopy(VALID)
    raw["material"]["model"] = "liquid-crystal"
    with pytest.raises(SceneError, match="material.shear_modulus: applies only when material.model is 'neo-hookean'"):
        scene_from_dict(raw)


def test_study_refuses_undeclared_scope():
    """A 3D study refuses an effect it does not simulate rather than ignore it."""
    from workbench.studies import registry

    scene = scene_from_dict(copy.deepcopy(VALID) | {"liquid": {"density": 1000.0}})
    with pytest.raises(ValueError, match=r"\[liquid\]: study 'inflation' does not simulate"):
        registry.check_scope(scene, registry.study("inflation"))


def test_gas_needs_a_closed_cavity():
    """An open shell has no cavity to hold a gas: refused with the reason, before any work."""
    raw = copy.deepcopy(VALID) | {"gas": {"polytropic_index": 1.4}}
    raw["geometry"] |= {"sector": "open-quarter", "rim_angle": 2.0}
    with pytest.raises(SceneError, match="gas: needs a closed cavity"):
        scene_from_dict(raw)
