"""Bad input and faults on the run path: each is refused in one line before any work, or runs to a valid summary.

The mutation tests change one key of a shipped scene at a time (a wrong type, a sign, zero, NaN, infinity, a
huge or tiny value, a missing or unknown key) and hold the pipeline to its contract: ``prepare`` accepts the
scene or raises a one-line ValueError naming the file; any other exception is a bug. The other tests each
reproduce one fault class: a user's directory, an exception on one MPI rank, output paths, a derived check
``check`` used to miss, a coarse curved mesh's fields, a load ramp creeping toward a bifurcation, a bug.
"""

from __future__ import annotations

import contextlib
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import HEADLINE, MPI_ENV, REPO, WORKBENCH, command, run_process
from workbench.core.prepare import prepare

SCENES = sorted(p for p in (REPO / "runs").glob("**/*.toml") if "sweep" not in tomllib.loads(p.read_text()))
#: Quick settings of a coarse headline inflation (a few seconds).
COARSE = ["--set", "geometry.mesh_size=1.2e-7", "--set", "study.load_steps=1", "--set", "load.inner_pressure=2e4",
          "--quiet"]

VALUES = st.one_of(
    st.integers(-10**20, 10**20), st.booleans(), st.text(max_size=8),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0, 0.0, -1.0, 1e-300, 1e300, "", "1e-6", [1, 2]]),
)


def _mutated(data: dict, draw) -> dict:
    """``data`` with one key changed, removed or added (drawn)."""
    data = json.loads(json.dumps(data))
    section = draw(st.sampled_from(sorted(data)))
    table = data[section]
    kind = draw(st.sampled_from(["change", "remove", "unknown key", "unknown section"]))
    if kind == "unknown section":
        data[draw(st.sampled_from(["mesh", "materials", "Load", "solvers"]))] = {"x": 1}
    elif kind == "unknown key" or not table:
        table[draw(st.sampled_from(["radius", "mesh", "Poisson_ratio", "steps", "tol"]))] = draw(VALUES)
    else:
        key = draw(st.sampled_from(sorted(table)))
        if kind == "remove":
            del table[key]
        else:
            table[key] = draw(VALUES)
    return data


@contextlib.contextmanager
def memory_headroom(extra_bytes: int = 4 * 2**30):
    """At most ``extra_bytes`` more address space for this process inside the block: an allocation past it raises
    MemoryError here (a failing example) instead of growing until the machine's OOM killer stops the whole run."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as handle:
        used = int(handle.read().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (used + extra_bytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@pytest.mark.fast
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(st.data())
def test_a_mutated_shipped_scene_is_accepted_or_refused_in_one_line(data):
    """Any one-key mutation of any shipped scene: accepted, or one line (a ValueError) naming the file, quickly.
    A TypeError, OverflowError, ZeroDivisionError, KeyError or MemoryError here is a bug that would reach the user
    as a traceback (or a machine out of memory). The examples are the same in every run (derandomize), so the
    tier's answer does not depend on the draw."""
    path = data.draw(st.sampled_from(SCENES))
    scene = _mutated(tomllib.loads(path.read_text()), data.draw)
    with tempfile.TemporaryDirectory() as tmp:
        mutant = Path(tmp) / path.name
        mutant.write_text(tomli_w.dumps(scene))
        start = time.perf_counter()
        try:
            with memory_headroom():
                prepare(mutant)
        except ValueError as error:
            message = str(error)
            assert "\n" not in message and message, message
            assert time.perf_counter() - start < 5, f"refused only after {time.perf_counter() - start:.1f} s: {message}"


@pytest.mark.fast
def test_refusals_are_one_line_exit_2_and_fast_from_the_command_line(tmp_path):
    """As a process: exit 2, one line on stderr naming the key, no traceback, in under 5 s (imports included)."""
    cases = {"load.inner_pressure=-2e5": "load.inner_pressure",  # compressive, past the buckling pressure
             "geometry.outer_radius=1.02e300": "geometry.outer_radius",  # R_O/R_I overflows when cubed
             "material.shear_modulus=1e-320": "material.shear_modulus",  # the energy scale underflows
             "study.time_step=1e-6": "study.time_step"}  # longer than the collapse's end time
    for setting, key in cases.items():
        start = time.perf_counter()
        result = command(["check", str(REPO / "runs" / "collapse.toml"), "--set", setting])
        elapsed = time.perf_counter() - start
        assert result.returncode == 2, (setting, result.stdout, result.stderr)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and key in lines[0] and "Traceback" not in result.stderr, result.stderr
        assert elapsed < 5, f"{setting}: {elapsed:.1f} s"


@pytest.mark.fast
def test_a_users_non_empty_directory_survives_two_runs_untouched(tmp_path):
    """A directory without the workbench's marker is never renamed, removed or written to."""
    mine = tmp_path / "my_data"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    for _ in range(2):
        result = command(["run", str(HEADLINE), "--out", str(mine), *COARSE])
        assert result.returncode == 2 and "not a workbench result" in result.stderr, result.stderr
        assert "Traceback" not in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my_data"]
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep me"


@pytest.mark.fast
@pytest.mark.parametrize("out, says", [("a_file", "is a file"), (".", "working directory"),
                                       ("/proc/no/such/dir", "cannot write there")])
def test_bad_output_paths_are_refused_in_one_line(tmp_path, out, says):
    """--out naming a file, the working directory or a place that cannot be written: exit 2, one line."""
    (tmp_path / "a_file").write_text("")
    result = subprocess.run(WORKBENCH + ["run", str(HEADLINE), "--out", out, *COARSE], capture_output=True,
                            text=True, timeout=120, cwd=tmp_path, env=MPI_ENV)
    assert result.returncode == 2 and says in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not result.stdout
    assert (tmp_path / "a_file").read_text() == ""


@pytest.mark.fast
@pytest.mark.mpi
def test_an_output_file_under_mpirun_ends_both_ranks_within_seconds(tmp_path):
    """Rank 0 decides about the directory and tells rank 1, so neither waits in a barrier for the other."""
    (tmp_path / "a_file").write_text("")
    start = time.perf_counter()
    result = command(["run", str(HEADLINE), "--out", str(tmp_path / "a_file"), *COARSE], ranks=2, timeout=60)
    assert result.returncode != 0 and "is a file" in result.stderr
    assert time.perf_counter() - start < 30


#: A run whose rank 1 raises while rank 0 waits in a collective call: the handler must end both.
ONE_RANK_FAILS = """
import sys
from mpi4py import MPI
import workbench.core.runner as runner
from workbench.core import cli

def run_scene(*args, **kwargs):
    if MPI.COMM_WORLD.rank == 1:
        raise {error}
    MPI.COMM_WORLD.barrier()
    return 0

runner.run_scene = run_scene
sys.exit(cli.main(["run", {scene!r}, "--out", {out!r}, "--quiet"]))
"""


@pytest.mark.fast
@pytest.mark.mpi
@pytest.mark.parametrize("error, status, says", [("ZeroDivisionError('x')", 70, "internal error (ZeroDivisionError)"),
                                                 ("OSError(28, 'No space left on device', 'summary.json')", 2,
                                                  "summary.json: No space left on device")])
def test_an_exception_on_one_rank_ends_every_rank(tmp_path, error, status, says):
    """The exception on rank 1 ends rank 0 too (it waits in a barrier), with the status and one line."""
    script = tmp_path / "one_rank_fails.py"
    script.write_text(ONE_RANK_FAILS.format(error=error, scene=str(HEADLINE), out=str(tmp_path / "out")))
    start = time.perf_counter()
    result = run_process(["mpirun", "-n", "2", sys.executable, str(script)], timeout=120)
    assert result.returncode == status, result.stderr
    assert f"[rank 1] error: {says}" in result.stderr
    assert ("Traceback" in result.stderr) == (status == 70), "a traceback for a bug only"
    assert time.perf_counter() - start < 60


@pytest.mark.fast
def test_a_bug_prints_its_traceback_and_says_it_is_a_bug(tmp_path, monkeypatch, capsys):
    """An exception the workbench did not expect: traceback, a line saying it is a bug, exit 70."""
    import workbench.core.runner as runner
    from workbench.core import cli

    monkeypatch.setattr(runner, "run_scene", lambda *a, **k: 1 / 0)
    assert cli.main(["run", str(HEADLINE), "--out", str(tmp_path / "out"), "--quiet"]) == cli.BUG
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError" in err and "a bug in the workbench" in err


@pytest.mark.fast
def test_a_coarse_curved_mesh_keeps_its_answer_and_its_fields(tmp_path):
    """h = 0.3 R_I with curved cells: DOLFINx's XDMF writer cannot evaluate there, so the fields go to VTK with a
    warning, and the converged answer is in the summary (it matches the 1D solution to 2.2e-4, so 2e-3)."""
    out = tmp_path / "out"
    result = command(["run", str(HEADLINE), "--out", str(out), "--quiet", "--set", "geometry.mesh_size=3e-7",
                      "--set", "study.load_steps=2"])
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] and summary["error"]["radial_1d"]["inner_radial_displacement"] < 2e-3
    assert "fields.pvd" in summary["files"] and (out / "fields.pvd").is_file()
    assert any("fields.pvd (VTK)" in w for w in summary["warnings"])
    assert "Traceback" not in result.stdout + result.stderr


@pytest.mark.fast
def test_a_zero_load_reports_absolute_errors(tmp_path):
    """p = 0: the exact displacement is 0, so the errors are absolute (labelled) and tiny, not a division by 0."""
    out = tmp_path / "out"
    result = command(["run", str(HEADLINE), "--out", str(out), *COARSE, "--set", "load.inner_pressure=0"])
    assert result.returncode == 0, result.stderr
    errors = json.loads((out / "summary.json").read_text())["error"]["radial_1d"]
    assert set(errors) == {"inner_radial_displacement_absolute", "outer_radial_displacement_absolute"}
    assert max(errors.values()) < 1e-12


class _Vector:
    def copy(self, target=None):
        return self


class _Field:
    vector = _Vector()

    class x:  # noqa: N801 - the attribute DOLFINx's Function has
        @staticmethod
        def scatter_forward():
            pass


class _Report:
    def __init__(self, converged: bool):
        self.converged, self.reason, self.iterations = converged, "DIVERGED_TEST", 3


class _SolverBelow:
    """Converges for any load factor below ``limit``: a ramp toward a load it cannot pass."""

    def __init__(self, limit: float):
        self.limit, self.u, self.load, self.solves = limit, _Field(), 0.0, 0

    def solve(self):
        self.solves += 1
        assert self.solves < 10_000, "the ramp does not stop"
        return _Report(self.load < self.limit)


@pytest.mark.fast
def test_a_ramp_toward_a_load_it_cannot_pass_stops():
    """Each failure halves the step and each success grows it by 1.5: without a smallest increment the load
    creeps toward the limit forever. It must stop, with the last converged load just below the limit."""
    from workbench.solvers.continuation import LoadSteppingError, step_load

    solver = _SolverBelow(0.9371)
    with pytest.raises(LoadSteppingError, match="at its smallest") as failure:
        step_load(solver, lambda lam: setattr(solver, "load", lam), steps=3, max_cutbacks=6, on_step=lambda s: None)
    reached = float(str(failure.value).split("load factor ")[1].split(" ")[0])
    assert 0.9371 - (1 / 3) * 0.5**6 <= reached < 0.9371
    assert solver.solves < 100


@pytest.mark.fast
def test_scales_are_checked_before_any_work():
    """A radius that overflows when cubed, and the thinnest shell coordinates can resolve (1e-8 R_I)."""
    from workbench.core.schema import SceneError

    with pytest.raises(SceneError, match="overflows"):
        prepare(HEADLINE, ["geometry.outer_radius=1.02e300"])
    with pytest.raises(SceneError, match="cannot resolve the thickness"):
        prepare(HEADLINE, ["geometry.outer_radius=1.000000001e-6"])
    with pytest.raises(ValueError, match="does not solve this shell"):  # below the 1D reference's reach
        prepare(HEADLINE, ["geometry.outer_radius=1.0001e-6"])
    thin = prepare(HEADLINE, ["geometry.outer_radius=1.001e-6", "load.inner_pressure=2e4"])
    assert math.isclose(thin.scene.outer_ratio, 1.001)


#: Borderline but legal changes of the coarse headline inflation: each must end, on two ranks, in a summary.
#: Two run in the fast tier: the mixed displacement-pressure form (nu = 0.499) and a near-limit load.
BORDERLINE = ["load.inner_pressure=0", "load.inner_pressure=-1e3", "material.shear_modulus=1e15", "material.poisson_ratio=0.0",
              pytest.param("material.poisson_ratio=0.499", marks=pytest.mark.fast), "geometry.outer_radius=1.5e-6",
              "geometry.geometric_order=1", pytest.param("load.inner_pressure=2.4e5", marks=pytest.mark.fast)]


@pytest.mark.mpi
@pytest.mark.parametrize("setting", BORDERLINE)
def test_borderline_scenes_end_in_a_summary_on_two_ranks(tmp_path, setting):
    """Zero, compressive or near-limit loads, extreme moduli, nu at 0 and near 1/2, a thick shell, straight cells:
    under mpirun -n 2 each converges in its one load step (exit 0, measured for every setting) with a valid
    summary; never a traceback, never a hang (the timeout)."""
    out = tmp_path / "out"
    args = ["run", str(HEADLINE), "--out", str(out), *COARSE, "--set", "output.plots=false", "--set", setting]
    result = command(args, ranks=2, timeout=600)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ranks"] == 2 and summary["converged"] is True and not summary.get("failure")


@pytest.mark.mpi
def test_refusals_end_both_ranks_with_one_line(tmp_path):
    """A refused scene under mpirun -n 2: exit 2 and the line once (from rank 0), quickly."""
    start = time.perf_counter()
    result = command(["check", str(REPO / "runs" / "collapse.toml"), "--set", "study.time_step=1e-6"], ranks=2, timeout=120)
    assert result.returncode == 2 and result.stderr.count("study.time_step: the step") == 1, result.stderr
    assert time.perf_counter() - start < 30
