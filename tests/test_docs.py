"""The documentation a user reads first stays true: the README's shape, links that resolve, scene examples
that load, and generated pages that are current."""

from __future__ import annotations

import json
import re
import sys
import tomllib
from pathlib import Path

import pytest

from workbench.core.scene_format import scene_from_dict

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: Pages people write (generated pages and their data are checked by their own tests).
WRITTEN = [README, REPO / "CHANGELOG.md", REPO / "docs" / "README.md", REPO / "docs" / "guide.md", REPO / "docs" / "thesis_notes.md",
           REPO / "tutorials" / "README.md", *sorted((REPO / "docs" / "studies").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def fenced_blocks(path: Path, language: str | None = None) -> list[str]:
    return [body for lang, body in FENCE.findall(path.read_text()) if language is None or lang == language]


@pytest.mark.fast
def test_readme_is_a_front_page():
    """The README is a front page, not a notebook: at most ~200 lines, its first code block the two set-up
    commands, and a picture of the shell in its first screen that exists in the repository."""
    lines = README.read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines; move detail to docs/"
    first = fenced_blocks(README)[0]
    assert "make run" in first and "make test" in first, first
    image = next(line for line in lines[:40] if line.startswith("!["))
    target = REPO / LINK.search(image).group(1)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", target


@pytest.mark.fast
@pytest.mark.parametrize("page", WRITTEN, ids=lambda p: str(p.relative_to(REPO)))
def test_links_resolve(page: Path):
    """Every relative link in a written page names a file or folder that exists, so a moved page is caught."""
    broken = [target for target in LINK.findall(page.read_text())
              if "://" not in target and not (page.parent / target).exists()]
    assert not broken, f"{page.relative_to(REPO)}: broken links {broken}"


@pytest.mark.fast
@pytest.mark.parametrize("page", [README, REPO / "docs" / "guide.md"], ids=lambda p: p.name)
def test_scene_examples_load(page: Path):
    """The TOML examples a user copies are valid scenes (the workbench's own loader, every rule of it)."""
    blocks = fenced_blocks(page, "toml")
    scenes = [block for block in blocks if "[study]" in block]
    assert scenes, f"{page.name} shows no scene"
    for block in scenes:
        scene_from_dict(tomllib.loads(block), source=page.name)


@pytest.mark.fast
@pytest.mark.parametrize("page", WRITTEN, ids=lambda p: str(p.relative_to(REPO)))
def test_written_pages_speak_of_the_workbench_only(page: Path):
    """The written pages are for users: no measurement diary (load averages) and no words about how the work
    was organised."""
    text = page.read_text().lower()
    found = [word for word in ("load average", "issue #", "session", "helper") if word in text]
    assert not found, f"{page.relative_to(REPO)} mentions {found}"


@pytest.mark.fast
def test_the_benchmarks_index_is_current():
    """docs/benchmarks/README.md lists every benchmark page with its command; every benchmark run rewrites
    it, so a page added or regenerated without it is caught here."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import _harness
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    index = REPO / "docs" / "benchmarks" / "README.md"
    assert index.read_text() == _harness.index_markdown(index.parent), "rerun a benchmark or make docs"


@pytest.mark.fast
def test_the_accuracy_page_is_the_render_of_its_ladders():
    """docs/accuracy/README.md's generated region is exactly what `make accuracy-docs` renders from the committed
    ladders (docs/accuracy/<study>.json, in the order the command runs them), so a ladder re-run without its page,
    or a page edited by hand, is caught."""
    from workbench.core import accuracy

    docs = REPO / "docs" / "accuracy"
    studies = [json.loads((docs / f"{name}.json").read_text()) for name in ("inflation", "collapse", "modes")]
    region = accuracy.readme_region(studies, {s["study"]: f"{s['study']}.png" for s in studies})
    text = (docs / "README.md").read_text()
    assert text.split(accuracy.BEGIN)[1].split(accuracy.END)[0] == "\n" + region, "run make accuracy-docs"


@pytest.mark.fast
@pytest.mark.parametrize("page", WRITTEN, ids=lambda p: str(p.relative_to(REPO)))
def test_tables_named_in_the_docs_exist(page: Path):
    """Every `[table]` a page names is one a scene or sweep file may have, so a renamed or misremembered table
    (a `[viscosity]` for `[shell_viscosity]`) is caught."""
    from workbench.core.scene_format import schema
    from workbench.core.sweep import SWEEP_TABLES

    known = {row.key.split(".")[0] for row in schema().fields} | set(SWEEP_TABLES) | {"sweep.bases", "plot.series"}
    named = set(re.findall(r"`\[\[?([a-z_.]+)\]\]?`", page.read_text()))
    assert named <= known, f"{page.relative_to(REPO)} names unknown tables {sorted(named - known)}"


@pytest.mark.fast
@pytest.mark.parametrize("page", WRITTEN, ids=lambda p: str(p.relative_to(REPO)))
def test_scene_keys_named_in_the_docs_exist(page: Path):
    """Every dotted scene key a page names (`study.rho_inf`, `output.renders = false`) is a key of the schema."""
    from workbench.core.scene_format import schema

    keys = {row.key for row in schema().fields}
    sections = {key.split(".")[0] for key in keys}
    named = {token for token in re.findall(r"`([a-z_]+\.[a-z_0-9]+)(?:\s*=[^`]*)?`", page.read_text())
             if token.split(".")[0] in sections}
    assert named <= keys, f"{page.relative_to(REPO)} names unknown keys {sorted(named - keys)}"


@pytest.mark.fast
@pytest.mark.parametrize("page", [*WRITTEN, REPO / "docs" / "hard_cases.md"], ids=lambda p: str(p.relative_to(REPO)))
def test_tests_named_in_the_docs_exist(page: Path):
    """Every test a page names as the command that reproduces a number (`pytest tests/x.py::test_y`) exists, so a
    renamed test cannot leave a page pointing nowhere."""
    text = page.read_text()
    missing = [f"{path}::{name}" for path, name in re.findall(r"(tests/test_\w+\.py)::(test_\w+)", text)
               if not re.search(rf"^def {name}\(", (REPO / path).read_text(), re.M)]
    missing += [path for path in re.findall(r"(tests/\w+\.py)", text) if not (REPO / path).is_file()]
    assert not missing, f"{page.relative_to(REPO)} names missing tests {missing}"
