"""The command line rejects bad input quickly, with the field named, and writes nothing."""

from __future__ import annotations

import time

import pytest

from conftest import HEADLINE, REPO, command

GOOD = HEADLINE.read_text()


def _bad_scenes():
    yield "unknown key", GOOD.replace("density = 1100", "density = 1100\ncolour = 3"), "material.colour"
    yield "unit in a string", GOOD.replace("shear_modulus = 20e6", 'shear_modulus = "20 MPa"'), "material.shear_modulus"
    yield "nu out of range", GOOD.replace("poisson_ratio = 0.48", "poisson_ratio = 0.5"), "material.poisson_ratio"
    yield "R_O <= R_I", GOOD.replace("outer_radius = 1.02e-6", "outer_radius = 0.9e-6"), "geometry.outer_radius"
    yield "wrong type", GOOD.replace('sector = "octant"', "sector = 8"), "geometry.sector"
    yield "broken TOML", GOOD.replace("[load]", "[load"), "line"


@pytest.mark.fast
@pytest.mark.parametrize("subcommand", ["check", "run"])
@pytest.mark.parametrize("label, text, field", list(_bad_scenes()), ids=[case[0] for case in _bad_scenes()])
def test_bad_scene_is_rejected_with_the_field_named(tmp_path, subcommand, label, text, field):
    """Each kind of bad input gets a one-line error naming the field, exit 2, within seconds, no output."""
    scene = tmp_path / "bad.toml"
    scene.write_text(text)
    out = tmp_path / "out"
    extra = ["--out", str(out)] if subcommand == "run" else []
    start = time.perf_counter()
    result = command([subcommand, str(scene), *extra])
    assert time.perf_counter() - start < 20  # includes the interpreter and DOLFINx import
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()


@pytest.mark.fast
@pytest.mark.parametrize("args, field", [
    (["--set", "material.poison_ratio=0.4"], "material.poisson_ratio"),
    (["--set", "material.density=-1"], "material.density"),
])
def test_bad_override_is_rejected(args, field):
    """--set is validated like the file: a misspelt key gets a suggestion, a bad value its field."""
    result = command(["check", str(HEADLINE), *args])
    assert result.returncode == 2 and field in result.stderr


@pytest.mark.fast
def test_missing_scene_file():
    result = command(["check", str(REPO / "runs" / "no_such_scene.toml")])
    assert result.returncode == 2 and "no_such_scene.toml" in result.stderr


@pytest.mark.fast
def test_check_reports_derived_values():
    """check states the nondimensional numbers a run will be stated in."""
    result = command(["check", str(HEADLINE)])
    assert result.returncode == 0
    assert "pressure_ratio = 0.01" in result.stdout and "outer_ratio = 1.02" in result.stdout
    assert "effects: none" in result.stdout


def test_rerun_keeps_the_earlier_result_as_a_numbered_sibling(tmp_path):
    """A rerun never mixes or deletes files: each earlier result moves to the first free <dir>.N."""
    out = tmp_path / "out"
    args = ["run", str(HEADLINE), "--out", str(out), "--quiet", "--set", "geometry.mesh_size=1.2e-7",
            "--set", "study.load_steps=1", "--set", "load.inner_pressure=2e4"]
    assert command(args).returncode == 0
    (out / "stale.txt").write_text("from the first run")
    assert command(args).returncode == 0
    assert command(args).returncode == 0
    assert not (out / "stale.txt").exists()
    assert (tmp_path / "out.1" / "stale.txt").read_text() == "from the first run"
    assert (tmp_path / "out.2" / "summary.json").is_file() and not (tmp_path / "out.3").exists()
    assert "kept as" in (out / "run.log").read_text()
    expected = {"summary.json", "resolved_scene.toml", "provenance.json", "history.csv", "history.h5",
                "run.log", "fields.xdmf", "fields.h5", "inflation_profiles.png", "load_curve.png", ".workbench-result"}
    assert expected <= {p.name for p in out.iterdir()}


@pytest.mark.fast
def test_the_scene_reference_is_current():
    """docs/scene_reference.md is generated from the schema (`make docs`): a key added or changed without
    regenerating it fails here."""
    from workbench.core.scene_docs import reference_markdown

    assert (REPO / "docs" / "scene_reference.md").read_text() == reference_markdown()
