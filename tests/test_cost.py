"""The cost estimate (workbench.core.cost): close to the real meshes, and refusing in one line what cannot finish.

The estimate is what ``prepare`` refuses on, so a constant that drifts from gmsh's meshes either lets a run that
cannot finish start meshing, or refuses one that would; the rules it repeats from modules that import gmsh and
DOLFINx must stay those modules' rules.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import pytest
from mpi4py import MPI

from conftest import HEADLINE, REPO, command, run_in_process, run_process
from workbench.core import cost
from workbench.core.model import resolve
from workbench.core.prepare import prepare
from workbench.core.scene_format import load_scene
from workbench.core.schema import SceneError
from workbench.core.sweep import SweepError, load_sweep
from workbench.references import breathing

RUNS = REPO / "runs"
#: The estimate's promise for cells and DOFs against a real mesh.
FACTOR = 1.5
#: 1e-3 R_I: about 1e8 cells, which gmsh would mesh until memory ran out.
TINY = "geometry.mesh_size=1e-9"
#: Counts of gmsh 4.8 meshes of shipped scenes (the workbench's own builders): scene, overrides, cells, P2 DOFs.
MEASURED = (
    ("inflation.toml", [], 1965, 12330),
    ("inflation.toml", ["geometry.mesh_size=1.5e-7"], 587, 3813),
    ("inflation.toml", ["geometry.mesh_size=1.4e-8"], 60969, 365292),
    ("inflation.toml", ["geometry.mesh_size=1e-8"], 186186, 980274),
    ("inflation.toml", ["geometry.outer_radius=1.1e-6", "geometry.mesh_size=5e-8"], 8456, 45987),
    ("inflation.toml", ["geometry.outer_radius=3e-6", "geometry.mesh_size=1.2e-7"], 38778, 172191),
    ("hard/excessive_step.toml", [], 1440, 7089),
    ("hard/ultrathin_inflation.toml", [], 579, 3780),
    ("hard/ultrathin_inflation.toml", ["geometry.mesh_size=3e-8", "geometry.thickness_layers=2"], 25674, 130770),
    ("modes_full.toml", [], 10297, 61527),
    ("modes_full.toml", ["geometry.mesh_size=8e-8"], 16007, 95307),
    ("open_angle.toml", [], 3828, 23895),
    ("open_angle.toml", ["geometry.mesh_size=5e-8"], 9442, 58068),
    ("hard/open_nearly_closed.toml", ["geometry.mesh_size=5e-8"], 10003, 61290),
)


def within(estimate: float, real: float, factor: float = FACTOR) -> bool:
    return real / factor <= estimate <= real * factor


@pytest.mark.fast
@pytest.mark.parametrize("scene, sets, cells, dofs", MEASURED, ids=[f"{m[0]} {' '.join(m[1])}" for m in MEASURED])
def test_the_estimate_is_close_to_measured_meshes(scene, sets, cells, dofs):
    """Every sector and regime (one element thick, solid, layered, graded open shell) at 587-186 186 cells."""
    estimate = cost.estimate(load_scene(RUNS / scene, sets))
    assert within(estimate.cells, cells) and within(estimate.dofs, dofs), (estimate, cells, dofs)


@pytest.mark.fast
@pytest.mark.parametrize("scene, sets", [
    ("inflation.toml", []),  # one element through a thin shell
    ("inflation.toml", ["geometry.outer_radius=3e-6", "geometry.mesh_size=3e-7"]),  # a solid
    ("open_angle.toml", ["geometry.mesh_size=1.5e-7"]),  # graded toward the rim
    ("hard/excessive_step.toml", []),  # eight radial layers
    ("hard/ultrathin_inflation.toml", ["solver.element_degree=1"]),  # the automatic layered mesh, P1
])
def test_the_estimate_is_close_to_the_mesh_the_workbench_builds(scene, sets):
    """The same on meshes built here by the workbench's own builder (about a second in all)."""
    from workbench.fem import compat
    from workbench.fem.problem import mesh_shell

    scene = load_scene(RUNS / scene, sets)
    estimate = cost.estimate(scene)
    shell = mesh_shell(resolve(scene).geometry, MPI.COMM_SELF)
    dofs = compat.global_size(compat.vector_space(shell.mesh, scene.solver.element_degree))
    assert within(estimate.cells, shell.report.cells) and within(estimate.dofs, dofs), (estimate, shell.report.cells, dofs)


@pytest.mark.fast
def test_the_rules_it_repeats_are_the_builders_rules():
    """The automatic mesh size, the automatic layered mesh, the rim grading and the mixed form's ν, which cost.py
    repeats so as not to import gmsh and DOLFINx, and the liquid's automatic degree it derives from that size."""
    from geometry import layered_shell, open_shell
    from geometry.shell import default_mesh_size
    from workbench.core.liquid_degrees import sector_harmonics
    from workbench.core.model import resolve
    from workbench.fem import liquid_shapes
    from workbench.solvers import mixed

    for ratio in (1.002, 1.02, 1.1, 3.0):
        assert min(cost.AUTOMATIC_SIZE_THICKNESSES * (ratio - 1.0), cost.AUTOMATIC_SIZE_CAP) == default_mesh_size(ratio)
    assert (cost.LAYERED_BELOW_THICKNESS, cost.LAYERED_MESH_SIZE) == (layered_shell.LAYERED_BELOW_THICKNESS,
                                                                      layered_shell.LAYERED_MESH_SIZE)
    assert cost.GRADING_DISTANCE == open_shell.GRADING_DISTANCE
    assert cost.MIXED_FROM_POISSON == mixed.MIXED_FROM_POISSON
    for sets in ([], ["geometry.mesh_size=3e-7"], ["liquid.max_degree=5"], ["geometry.sector='full'"]):
        scene = load_scene(RUNS / "modes.toml", ["liquid.density=1000", *sets])
        degree = liquid_shapes.max_degree(resolve(scene))
        assert cost.liquid_shape_terms(scene) == len(sector_harmonics(scene.geometry.sector, degree)), sets


@pytest.mark.fast
def test_the_estimate_needs_neither_gmsh_nor_dolfinx_and_takes_milliseconds():
    code = "import sys, workbench.core.cost; print(sorted({'gmsh', 'dolfinx'} & set(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert result.returncode == 0 and result.stdout.strip() == "[]", result.stdout + result.stderr
    scene = prepare(RUNS / "rupture.toml").scene
    start = time.perf_counter()
    steps = cost.estimate(scene).steps
    assert time.perf_counter() - start < 0.05
    assert steps == 600  # 30 periods of 20 steps


@pytest.mark.fast
def test_time_steps_follow_the_time_keys():
    collapse = RUNS / "collapse.toml"
    assert prepare(collapse).cost.steps == 150  # 1.5 periods of 100 steps
    assert prepare(collapse, ["study.end_time=1e-7", "study.time_step=1e-10"]).cost.steps == 1000
    scene = prepare(collapse).scene
    period = 2 * math.pi / breathing.breathing_frequency(scene.outer_ratio, scene.material.poisson_ratio) * scene.time_scale
    assert prepare(collapse, [f"study.end_time={10 * period!r}"]).cost.steps == 1000
    # a liquid outside the shell lowers its breathing frequency: the same time holds fewer periods
    assert prepare(collapse, ["liquid.density=1000", f"study.end_time={10 * period!r}"]).cost.steps < 300


@pytest.mark.fast
@pytest.mark.parametrize("sets, key", [
    (["study.end_time=1.0"], "study.end_time"),  # about 7e9 steps
    (["study.end_periods=1000", "study.steps_per_period=10000"], "study.end_periods"),
])
def test_more_than_a_million_steps_is_refused_naming_the_key(sets, key):
    with pytest.raises(SceneError, match=f"^{RUNS / 'collapse.toml'}: {key}: .*more than 10\\^6 time steps") as refused:
        prepare(RUNS / "collapse.toml", sets)
    assert "\n" not in str(refused.value) and "--allow-large" in str(refused.value)
    assert prepare(RUNS / "collapse.toml", sets, allow_large=True).cost.steps > cost.MAX_STEPS


@pytest.mark.fast
def test_more_memory_than_available_is_refused_naming_the_mesh_size(monkeypatch):
    monkeypatch.setattr(cost, "available_memory", lambda: 10**8)
    with pytest.raises(SceneError, match="geometry.mesh_size: .*more memory than the 0.1 GB available"):
        prepare(HEADLINE)
    assert prepare(RUNS / "lc_shell.toml").cost.cells is None  # no mesh: nothing to refuse on memory but the base


@pytest.mark.fast
def test_check_refuses_a_tiny_mesh_size_in_one_line_and_allow_large_lets_it_pass():
    """1e-3 R_I: exit 2 within 5 s, one line naming geometry.mesh_size, no traceback; --allow-large: ok with the estimate."""
    start = time.perf_counter()
    refused = command(["check", str(HEADLINE), "--set", TINY])
    assert time.perf_counter() - start < 5
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.count("\n") == 1 and "Traceback" not in refused.stderr
    assert "geometry.mesh_size" in refused.stderr and "--allow-large" in refused.stderr
    allowed = command(["check", str(HEADLINE), "--set", TINY, "--allow-large"])
    assert allowed.returncode == 0, allowed.stderr
    assert ": ok (" in allowed.stdout and "cells" in allowed.stdout.split("cost: ")[1]


@pytest.mark.fast
def test_a_sweep_with_a_case_too_large_is_refused_unless_allowed(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'[sweep]\nbase = "{HEADLINE}"\n\n[grid]\n"geometry.mesh_size" = [1.5e-7, 1e-9]\n')
    with pytest.raises(SweepError, match="case 1 .*geometry.mesh_size: "):
        load_sweep(sweep)
    assert len(load_sweep(sweep, allow_large=True).cases) == 2


@pytest.mark.fast
def test_a_run_logs_the_estimate_and_keeps_it_in_its_summary(tmp_path):
    summary = run_in_process(tmp_path, ["geometry.mesh_size=1.5e-7", "study.load_steps=1"])
    estimate = summary["cost_estimate"]
    assert within(estimate["cells"], summary["mesh"]["cells"]) and within(estimate["dofs"], summary["dofs"])
    assert estimate["steps"] is None and estimate["memory_bytes"] > cost.BASE_MEMORY
    log = (tmp_path / "out" / "run.log").read_text().splitlines()
    assert "cost estimate: " in log[1], log[:3]
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["cost_estimate"] == estimate


#: `python -m workbench ARGS` that writes its own peak resident set (VmHWM, kB) to the file named first. Not
#: os.wait4's ru_maxrss: Linux gives a child the high-water mark of the memory it was forked from (kept at its
#: exec), so a child of a test process that had grown to 1 GB reported 1 GB.
PEAK_WRAPPER = """
import atexit, re, runpy, sys
path = sys.argv.pop(1)
def write_peak():
    with open(path, "w") as handle:
        handle.write(re.search(r"VmHWM:\\s+(\\d+) kB", open("/proc/self/status").read()).group(1))
atexit.register(write_peak)
runpy.run_module("workbench", run_name="__main__", alter_sys=True)
"""


def _peak_and_estimate(tmp_path, sets: list[str]) -> tuple[float, float]:
    """A serial `workbench run` as a child process: its own peak resident set (bytes) and its summary's estimate."""
    out, peak = tmp_path / "out", tmp_path / "peak_kb"
    args = [sys.executable, "-c", PEAK_WRAPPER, str(peak), "run", str(HEADLINE), "--out", str(out), "--quiet",
            "--set", "output.fields=false", "--set", "output.plots=false",
            *(item for key in sets for item in ("--set", key))]
    result = run_process(args, timeout=600)
    assert result.returncode == 0, result.stderr
    return int(peak.read_text()) * 1024, json.loads((out / "summary.json").read_text())["cost_estimate"]["memory_bytes"]


def test_the_memory_estimate_bounds_the_measured_peak_from_above(tmp_path):
    """The refusal is on memory, so the estimate must not fall below a real run's peak (else a run that cannot
    fit starts) nor far above it (else a run that fits is refused). Measured: 1.04x the peak (0.30 GB) at 12k DOFs,
    1.22x (0.58 GB) at 49k, 1.36x at 177k. The run here is the 49k one, where the estimate's margin (22 %) is
    not in the imports' share of memory, which the machine decides; the bounds are 1x and 2x."""
    peak, estimate = _peak_and_estimate(tmp_path, ["geometry.mesh_size=4e-8"])
    assert peak <= estimate <= 2 * peak, (peak / 1e9, estimate / 1e9)
