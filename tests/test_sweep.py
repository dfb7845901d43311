"""`workbench sweep`: cases spread over MPI ranks, resumed after a kill, failures recorded, bad input refused first."""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from conftest import REPO, WORKBENCH, command, kill_session
from workbench.core.sweep import read_csv

#: A thick shell on a coarse mesh, so cases 0-2 take a fraction of a second; case 2 fails on purpose (one Newton
#: iteration allowed for its prestress), so it must be recorded without stopping the others. Case 3 (rank 1's
#: second case under "split") has a mesh five times finer and takes about 3 s, ten times the few tenths of a
#: second between the first finished case and the kill: the kill lands mid-sweep by construction.
SWEEP = """
[sweep]
base = "{base}"
set = ["output.fields=false", "output.plots=false", "geometry.outer_radius=1.1e-6",
       "study.modes=6", "study.max_cutbacks=0", "study.load_steps=1"]
parallel = "{parallel}"

[zip]
"material.poisson_ratio" = [0.3, 0.45, 0.4, 0.35]
"load.inner_pressure" = [0.0, 0.0, 2e5, 0.0]
"solver.max_iterations" = [25, 25, 1, 25]
"geometry.mesh_size" = [3e-7, 3e-7, 3e-7, 6e-8]
"""


def _write(path, parallel="split"):
    path.write_text(SWEEP.format(base=REPO / "runs" / "modes.toml", parallel=parallel))
    return path


def _finished(out):
    return sorted(p.parent.name for p in out.glob("*/summary.json"))


@pytest.mark.mpi
def test_killed_sweep_resumes_with_only_the_missing_cases(tmp_path, spawn):
    """A two-rank sweep killed (SIGKILL) after its first finished case reruns only the unfinished ones.

    Then every breathing frequency matches the exact root of det M within
    0.2 % (the acceptance bound of runs/sweep_poisson.toml), the failing case is
    in sweep.csv with its reason, the exit status says a case failed, and the
    rerun spreads the cases with parallel = "all" (every case on both ranks),
    which must find the same directories.
    """
    sweep_file = _write(tmp_path / "nu.toml")
    out = tmp_path / "out"
    process = spawn(["mpirun", "-n", "2", *WORKBENCH, "sweep", str(sweep_file), "--out", str(out)],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not _finished(out) and time.time() < deadline and process.poll() is None:
        time.sleep(0.2)
    kill_session(process)
    done = _finished(out)
    assert 1 <= len(done) < 4 and not any(name.startswith("003") for name in done), f"killed too late: {done}"
    assert not (out / "sweep.csv").exists()

    _write(sweep_file, parallel="all")
    result = command(["sweep", str(sweep_file), "--out", str(out)], ranks=2)
    assert result.returncode == 1, result.stderr  # case 2 failed, and says so
    report = json.loads((out / "sweep.json").read_text())
    assert report["skipped"] == len(done) and report["ran"] == 4 - len(done)
    assert report["failed"] == [2]
    rows = read_csv(out / "sweep.csv")
    assert [row["material.poisson_ratio"] for row in rows] == [0.3, 0.45, 0.4, 0.35]
    assert "DIVERGED" in rows[2]["failure"] and rows[2]["converged"] is False
    for row in (rows[0], rows[1], rows[3]):
        assert row["converged"] is True
        assert abs(row["breathing_frequency"] / row["reference.linear.breathing_frequency"] - 1) < 2e-3
        assert row["error.linear.breathing_frequency"] < 2e-3


@pytest.mark.fast
def test_a_bad_case_is_refused_before_any_case_runs(tmp_path):
    """Every case is validated first: a bad value in the grid exits 2 naming the case and key, and runs nothing."""
    sweep_file = tmp_path / "bad.toml"
    sweep_file.write_text(f'[sweep]\nbase = "{REPO / "runs" / "modes.toml"}"\n'
                          '[grid]\n"material.poisson_ratio" = [0.3, 0.5]\n')
    result = command(["sweep", str(sweep_file), "--out", str(tmp_path / "out")])
    assert result.returncode == 2
    assert "case 1" in result.stderr and "material.poisson_ratio" in result.stderr and "less than 0.5" in result.stderr
    assert not (tmp_path / "out").exists()
    sweep_file.write_text(f'[sweep]\nbase = "{REPO / "runs" / "modes.toml"}"\n[zip]\n"a.b" = [1]\n"material.density" = [1, 2]\n')
    result = command(["sweep", str(sweep_file), "--out", str(tmp_path / "out")])
    assert result.returncode == 2 and "equal lengths" in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.fast
def test_sweep_poisson_cases_are_the_acceptance_values():
    """runs/sweep_poisson.toml sweeps the modes study over nu = 0.3, 0.4, 0.45, 0.48, 0.49 (the values it ships with)."""
    from workbench.core.sweep import load_sweep

    sweep = load_sweep(REPO / "runs" / "sweep_poisson.toml")
    assert [case.scene.material.poisson_ratio for case in sweep.cases] == [0.3, 0.4, 0.45, 0.48, 0.49]
    assert {case.scene.study.type for case in sweep.cases} == {"modes"}


@pytest.mark.fast
@pytest.mark.parametrize("name", ["trend_shear_modulus", "trend_thickness", "trend_poisson"])
def test_trend_sweeps_pair_each_collapse_with_a_stress_free_modes_case(name):
    """Each trend point is a collapse from p = 0.01 mu and a modes case of the stress-free shell, same material.

    The base's own `set` comes after the swept values, so a zipped inner
    pressure cannot prestress the modes case (which would lower its
    breathing frequency by 17 % and make the comparison meaningless).
    """
    from workbench.core.sweep import load_sweep

    sweep = load_sweep(REPO / "runs" / f"{name}.toml")
    collapse = [case.scene for case in sweep.cases if case.scene.study.type == "collapse"]
    modes = [case.scene for case in sweep.cases if case.scene.study.type == "modes"]
    assert len(collapse) == len(modes) == 5
    for c, m in zip(collapse, modes):
        assert c.pressure_ratio == pytest.approx(0.01) and m.load.inner_pressure == 0.0
        assert (c.material, c.geometry.outer_radius) == (m.material, m.geometry.outer_radius)
