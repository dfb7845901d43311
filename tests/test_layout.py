"""The package's shape: studies never import studies, no import cycles, no module over the size limit.

These read the source with ``ast`` (nothing is imported), so they take well
under a second. A failure names the modules to change.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from conftest import REPO

pytestmark = pytest.mark.fast
#: The packages whose modules are checked for cycles and size.
PACKAGES = ("workbench", "geometry", "forms")
#: The study layers: a module there that ends with ``STUDY = ...`` is a study.
STUDY_PACKAGES = ("workbench/studies", "workbench/reduced")
#: The registry lists the studies (by importlib); it is not a study and may name them.
REGISTRY = "workbench.studies.registry"
MAX_LINES = 450


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(*packages: str) -> dict[str, Path]:
    """Every module under the packages, by dotted name."""
    return {module_name(path): path for package in packages for path in sorted((REPO / package).rglob("*.py"))}


def _type_checking(node: ast.stmt) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(test)


def imported(path: Path, name: str, known: dict[str, Path], top_level: bool) -> set[str]:
    """The known modules ``path`` (module ``name``) imports: at import time only (``top_level``), or anywhere.

    ``from package import name`` counts as an import of ``package.name`` when that is a module, and of the
    package itself."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    nodes: list[ast.AST] = []
    if top_level:
        pending = [node for node in tree.body if not _type_checking(node)]
        while pending:  # module-level statements, and those nested in top-level if/try blocks
            node = pending.pop()
            nodes.append(node)
            if isinstance(node, (ast.If, ast.Try)):
                pending += [child for child in ast.iter_child_nodes(node) if isinstance(child, ast.stmt)]
    else:
        nodes = list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return {module for module in found if module in known and module != name}


def study_modules() -> set[str]:
    """The modules under the study layers that define a module-level ``STUDY``."""
    found = set()
    for name, path in modules(*STUDY_PACKAGES).items():
        tree = ast.parse(path.read_text(), str(path))
        if any(isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "STUDY" for t in node.targets)
               for node in tree.body):
            found.add(name)
    return found


def test_the_study_modules_are_found():
    """The check below must see the studies (a renamed ``STUDY`` would make it pass vacuously)."""
    assert {"workbench.studies.inflation", "workbench.studies.collapse", "workbench.studies.open_angle",
            "workbench.reduced.rayleigh_plesset"} <= study_modules()


def test_no_study_imports_another_study():
    """A study module imports shared layers (core, fem, solvers, post, references), never another study."""
    studies = study_modules()
    known = modules(*PACKAGES)
    offences = []
    for name, path in modules(*STUDY_PACKAGES).items():
        if name == REGISTRY:
            continue
        for other in sorted(imported(path, name, known, top_level=False) & studies):
            offences.append(f"{name} imports the study {other}")
    assert not offences, "; ".join(offences)


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (a list of modules, the first repeated at the end), or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_cycles():
    """Module-level imports form no cycle (a function-level import of the registry is how core reaches the studies)."""
    known = modules(*PACKAGES)
    graph = {name: imported(path, name, known, top_level=True) for name, path in known.items()}
    cycle = _cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("package", PACKAGES)
def test_no_module_over_the_size_limit(package):
    """A module a reader can hold in mind: at most MAX_LINES lines."""
    long = {name: len(path.read_text().splitlines()) for name, path in modules(package).items()}
    over = {name: lines for name, lines in long.items() if lines > MAX_LINES}
    assert not over, f"modules over {MAX_LINES} lines: {over}"


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


#: What in a test's source starts mpirun: the command helper with two ranks (or with a parametrised count), mpirun
#: itself, the serial-vs-two-ranks helper, a ladder's --ranks.
STARTS_MPIRUN = re.compile(r"ranks\s*=\s*(2|ranks)\b|\"mpirun\"|summaries_serial_and_two_ranks|\"--ranks\"")


def test_every_test_that_starts_mpirun_carries_the_mpi_marker():
    """`make test MARK="not mpi"` must run no mpirun: a test that starts one (directly or through a helper of its
    module) is marked mpi, on itself or on its module."""
    unmarked = []
    for path in sorted((REPO / "tests").glob("test_*.py")):
        source = path.read_text()
        tree = ast.parse(source)
        module_marks = " ".join(ast.unparse(node.value) for node in tree.body if isinstance(node, ast.Assign)
                                and any(getattr(target, "id", "") == "pytestmark" for target in node.targets))
        functions = [node for node in tree.body if isinstance(node, ast.FunctionDef)]
        helpers = {f.name for f in functions if not f.name.startswith("test_") and STARTS_MPIRUN.search(ast.get_source_segment(source, f))}
        for function in functions:
            body = ast.get_source_segment(source, function)
            if not function.name.startswith("test_") or not (STARTS_MPIRUN.search(body) or any(f"{h}(" in body for h in helpers)):
                continue
            marks = " ".join(ast.unparse(d) for d in function.decorator_list) + " " + module_marks
            if "mark.mpi" not in marks:
                unmarked.append(f"{path.name}::{function.name}")
    assert not unmarked, f"start mpirun without the mpi marker: {unmarked}"
