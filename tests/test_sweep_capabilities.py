"""Sweep capabilities beyond spreading and resuming cases: the [plot] table, SIGTERM mid-case then resume,
ranks_per_case under mpirun, a trend sweep of the thesis run small, and the SLURM job script."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import stat
import subprocess
import tomllib

import pytest
from mpi4py import MPI

from conftest import HEADLINE, MPI_ENV, REPO, WORKBENCH, assert_png, command, wait_for_checkpoint
from workbench.core.sweep import load_sweep, read_csv, run_sweep
from workbench.references import breathing

#: A coarse inflation a case: h = 0.12 R_I, one load step, p/mu = 0.001 (about 3 s each).
COARSE = ["output.fields=false", "output.plots=false", "geometry.mesh_size=1.2e-7", "study.load_steps=1"]


def _toml_list(items: list[str]) -> str:
    return "[" + ", ".join(json.dumps(item) for item in items) + "]"


def _captured_lines(monkeypatch, module) -> list[dict]:
    """Record the figure ``module._save`` is given (its axes, lines, labels), then save it as usual."""
    seen = []
    save = module._save

    def record(fig, path):
        ax = fig.axes[0]
        seen.append({"path": path, "xscale": ax.get_xscale(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
                     "title": ax.get_title(), "lines": [(line.get_label(), line.get_xdata().tolist(), line.get_ydata().tolist())
                                                       for line in ax.get_lines()]})
        return save(fig, path)

    monkeypatch.setattr(module, "_save", record)
    return seen


# ---------------------------------------------------------------- the [plot] table

PLOT_SWEEP = """
[sweep]
base = "{base}"
set = {shared}

[zip]
"load.inner_pressure" = [2e4, 1e4, 3e4]
"solver.max_iterations" = [25, 25, 1]

[plot]
x = "load.inner_pressure"
x_scale = 1e-3
x_label = "inner pressure (kPa)"
y_scale = 1e3
y_label = "inner displacement (r - R)/R_I x 1e3"
log_x = true
title = "coarse inflation"
file = "curve.png"

[[plot.series]]
column = "inner_radial_displacement"
label = "3D"
style = "o-"

[[plot.series]]
column = "reference.radial_1d.inner_radial_displacement"
label = "1D"
style = "k:"

[[plot.series]]
column = "inner_radial_displacement"
study = "modes"
label = "no modes rows"
"""


@pytest.mark.fast
def test_the_sweep_plot_draws_the_csv_columns_against_the_swept_key(tmp_path, monkeypatch):
    """The [plot] table is the only way a sweep draws its figure, and nothing read it back: every series must be
    the sweep.csv column (times y_scale) against the swept key (times x_scale), sorted by x, the case that failed
    (one Newton iteration allowed) left out, a series filtered to another study drawn not at all, and the PNG
    a real image named in sweep.json."""
    from workbench.post import sweep_plot

    source = tmp_path / "curve.toml"
    source.write_text(PLOT_SWEEP.format(base=HEADLINE, shared=_toml_list([*COARSE, "study.max_cutbacks=0"])))
    seen = _captured_lines(monkeypatch, sweep_plot)
    out = tmp_path / "out"
    assert run_sweep(load_sweep(source), out, MPI.COMM_WORLD, say=lambda message: None) == 1  # case 2 failed
    rows = read_csv(out / "sweep.csv")
    assert [row["converged"] for row in rows] == [True, True, False]
    done = sorted((row for row in rows if row["converged"]), key=lambda row: row["load.inner_pressure"])
    (figure,) = seen
    assert figure["path"] == out / "curve.png" and figure["xscale"] == "log"
    assert (figure["xlabel"], figure["title"]) == ("inner pressure (kPa)", "coarse inflation")
    assert [label for label, _, _ in figure["lines"]] == ["3D", "1D"]
    for (_, xs, ys), column in zip(figure["lines"], ("inner_radial_displacement", "reference.radial_1d.inner_radial_displacement")):
        assert xs == pytest.approx([10.0, 20.0], rel=1e-12)
        assert ys == pytest.approx([row[column] * 1e3 for row in done], rel=1e-11)  # sweep.csv keeps 12 digits
    (_, _, three_d), (_, _, one_d) = figure["lines"]
    assert three_d == pytest.approx(one_d, rel=2e-3)  # the two curves are the same physics
    assert three_d[1] > 1.9 * three_d[0]  # and the load doubled
    assert_png(out / "curve.png")
    assert json.loads((out / "sweep.json").read_text())["files"] == ["sweep.csv", "curve.png"]


# ---------------------------------------------------------------- SIGTERM inside a sweep

#: Two coarse collapses (30 steps each, checkpoints every 5): the coarse collapse of tests/test_restart.py, each step
#: solved to the schema's default Newton tolerance (1e-10 |u|), to which a resumed case repeats the uninterrupted one.
COLLAPSE_SETS = ["output.fields=false", "output.plots=false", "geometry.mesh_size=1.5e-7", "study.load_steps=2",
                 "study.end_periods=0.3", "output.checkpoint_every=5", "study.newton_step_tolerance=1e-10"]


def _collapse_sweep(path):
    path.write_text(f'[sweep]\nbase = "{REPO / "runs" / "collapse.toml"}"\nset = {_toml_list(COLLAPSE_SETS)}\n\n'
                    '[grid]\n"material.poisson_ratio" = [0.45, 0.48]\n')
    return path


def _history_steps(directory) -> list[int]:
    with open(directory / "history.csv", newline="") as handle:
        return [int(row["step"]) for row in csv.DictReader(handle)]


def test_sigterm_mid_case_stops_the_sweep_and_a_rerun_resumes_that_case(tmp_path, spawn):
    """A batch system's SIGTERM lands in a sweep's first collapse after its checkpoint of step 5: the case
    checkpoints its current step, the sweep runs no further case and exits 3; the rerun resumes that case from
    its checkpoint (run.log says so, every step once in its history), runs the other, and every answer is the
    uninterrupted sweep's to 1e-9 (a restart replays the steps exactly; a case restarted from t = 0 would agree
    too, so the log line and the cut history are what prove the resume)."""
    source = _collapse_sweep(tmp_path / "collapse.toml")
    first, second = (case.directory_name for case in load_sweep(source).cases)
    full = tmp_path / "full"
    result = command(["sweep", str(source), "--out", str(full)])
    assert result.returncode == 0, result.stderr

    out = tmp_path / "stopped"
    process = spawn(WORKBENCH + ["sweep", str(source), "--out", str(out)], stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE, text=True)
    wait_for_checkpoint(out / first, 5, process)
    process.send_signal(signal.SIGTERM)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 3, stdout + stderr
    assert "Traceback" not in stdout + stderr
    summary = json.loads((out / first / "summary.json").read_text())
    assert summary["interrupted"] is True and "SIGTERM" in summary["failure"]
    stopped = json.loads((out / first / "checkpoint" / "latest.json").read_text())["step"]
    assert 5 <= stopped < 30
    assert not (out / second).exists()  # the stopped group runs no further case
    assert [row["converged"] for row in read_csv(out / "sweep.csv")] == [False, False]

    result = command(["sweep", str(source), "--out", str(out)])
    assert result.returncode == 0, result.stderr
    assert f"resuming from the checkpoint at step {stopped}," in (out / first / "run.log").read_text()
    assert _history_steps(out / first) == list(range(31))
    report = json.loads((out / "sweep.json").read_text())
    assert (report["ran"], report["skipped"], report["failed"]) == (2, 0, [])
    for resumed, uninterrupted in zip(read_csv(out / "sweep.csv"), read_csv(full / "sweep.csv")):
        for key in ("collapse_time", "outer_collapse_time", "energy_drift"):
            assert resumed[key] == pytest.approx(uninterrupted[key], rel=1e-9), key
    # every step's state, not only the answers: the resumed history is the uninterrupted one to the Newton
    # tolerance (the two runs build their reused Jacobians at different iterates; the Ctrl-C test measured 6e-9)
    with open(full / first / "history.csv", newline="") as a, open(out / first / "history.csv", newline="") as b:
        for expected, got in zip(csv.DictReader(a), csv.DictReader(b), strict=True):
            for key in ("time", "inner_radial_displacement", "total_energy"):
                assert float(got[key]) == pytest.approx(float(expected[key]), rel=1e-7), (expected["step"], key)


# ---------------------------------------------------------------- ranks_per_case

SPLIT_SWEEP = """
[sweep]
base = "{base}"
set = {shared}
parallel = "split"
ranks_per_case = 1

[grid]
"material.poisson_ratio" = [0.45, 0.48]
"""


@pytest.mark.fast
@pytest.mark.mpi
def test_ranks_per_case_one_runs_one_case_per_rank_with_the_serial_answers(tmp_path):
    """`parallel = "split"` with ranks_per_case = 1 under mpirun -n 2: each case runs on a communicator of its own
    rank (its provenance says 1 rank), rank 0 reports only its own case 0 (so case 1 ran on rank 1), and every
    result is the serial sweep's to 1e-9 (a one-rank case is the same computation; measured equal to round-off)."""
    source = tmp_path / "split.toml"
    source.write_text(SPLIT_SWEEP.format(base=HEADLINE, shared=_toml_list([*COARSE, "load.inner_pressure=2e4"])))
    first, second = (case.directory_name for case in load_sweep(source).cases)
    result = command(["sweep", str(source), "--out", str(tmp_path / "n2")], ranks=2)
    assert result.returncode == 0, result.stderr
    assert f"case 0 {first}: ok" in result.stdout and f"case 1 {second}" not in result.stdout
    report = json.loads((tmp_path / "n2" / "sweep.json").read_text())
    assert (report["ranks"], report["parallel"], report["ranks_per_case"], report["ran"]) == (2, "split", 1, 2)
    for name in (first, second):
        assert json.loads((tmp_path / "n2" / name / "provenance.json").read_text())["ranks"] == 1
        assert json.loads((tmp_path / "n2" / name / "summary.json").read_text())["ranks"] == 1
    result = command(["sweep", str(source), "--out", str(tmp_path / "n1")])
    assert result.returncode == 0, result.stderr
    parallel, serial = read_csv(tmp_path / "n2" / "sweep.csv"), read_csv(tmp_path / "n1" / "sweep.csv")
    assert len(parallel) == len(serial) == 2
    for p, s in zip(parallel, serial):
        numbers = [key for key, value in s.items() if isinstance(value, float) and not key.startswith("wall_time")]
        assert "inner_radial_displacement" in numbers
        for key in numbers:  # an error column is a difference of nearly equal numbers: round-off shows at 1e-11
            assert p[key] == pytest.approx(s[key], rel=1e-9, abs=1e-12 if key.startswith("error.") else 0.0), key


# ---------------------------------------------------------------- a trend sweep, small

def _small_trend(path):
    """runs/trend_shear_modulus.toml with its first two points (20 and 40 MPa) on a coarse mesh."""
    text = (REPO / "runs" / "trend_shear_modulus.toml").read_text()
    small = text.replace('scene = "', f'scene = "{REPO / "runs"}/')
    small = small.replace('set = ["output.fields=false", "output.plots=false"]\n',
                          f'set = {_toml_list(["output.fields=false", "output.plots=false", "geometry.mesh_size=1.5e-7", "study.load_steps=2"])}\n')
    small = small.replace('set = ["load.inner_pressure=0.0"]', 'set = ["load.inner_pressure=0.0", "study.modes=6"]')
    small = re.sub(r'"material.shear_modulus" = \[.*\]', '"material.shear_modulus" = [20e6, 40e6]', small)
    small = re.sub(r'"load.inner_pressure" = \[.*\]', '"load.inner_pressure" = [2e5, 4e5]', small)
    original, reduced = tomllib.loads(text), tomllib.loads(small)
    assert reduced["plot"] == original["plot"] and len(reduced["sweep"]["bases"]) == 2  # only the size changed
    assert "geometry.mesh_size=1.5e-7" in reduced["sweep"]["set"] and "study.modes=6" in reduced["sweep"]["bases"][1]["set"]
    assert [len(values) for values in reduced["zip"].values()] == [2, 2]
    path.write_text(small)
    return path


def test_the_shear_modulus_trend_scales_as_the_thesis_says(tmp_path, monkeypatch):
    """Fig 2.16's sweep (runs/trend_shear_modulus.toml) run small: at fixed p/mu, nu and R_O/R_I the collapse
    time in units of gamma = sqrt(rho R_I^2 / mu) does not depend on mu, so t* in ns goes as mu^(-1/2): every
    series of the trend plot at 40 MPa is the one at 20 MPa over sqrt(2) (1e-9; the nondimensional problems are
    the same). The points themselves: the linear series is the thesis's pi/(2 omega_1) (0.47015, 3.487 ns at
    20 MPa), the 3D breathing mode is within 4e-4 of it, and the 3D collapse within 5e-3 of the 1D nonlinear
    dynamics and 4.5-6.5 % slower than the linear theory (the load p = 0.01 mu is not small)."""
    from workbench.post import sweep_plot

    seen = _captured_lines(monkeypatch, sweep_plot)
    out = tmp_path / "trend"
    assert run_sweep(load_sweep(_small_trend(tmp_path / "trend.toml")), out, MPI.COMM_WORLD, say=lambda message: None) == 0
    rows = read_csv(out / "sweep.csv")
    collapse = [row for row in rows if row["study"] == "collapse"]
    modes = [row for row in rows if row["study"] == "modes"]
    assert [row["material.shear_modulus"] for row in collapse] == [row["material.shear_modulus"] for row in modes] == [20e6, 40e6]
    linear = breathing.collapse_time_linear(1.02, 0.48)  # the thesis's pi/(2 omega_1) = 0.47015
    for row in collapse:
        assert row["error.radial_1d.collapse_time"] < 5e-3
        # slower than the linear theory by the 1D nonlinear model's own excess (as tests/test_collapse.py checks)
        excess = row["reference.radial_1d.collapse_time"] / linear - 1
        assert excess > 0.04 and row["collapse_time"] / linear - 1 == pytest.approx(excess, abs=5e-3)
        assert row["reference.linear.collapse_time"] == pytest.approx(linear, rel=1e-10)
    for row in modes:
        assert row["breathing_collapse_time"] == pytest.approx(collapse[0]["reference.linear.collapse_time"], rel=4e-4)
    gamma = math.sqrt(1100 * 1e-6**2 / 20e6)  # rho R_I^2 / mu of the 20 MPa point, in seconds
    assert collapse[0]["time_scale_s"] == pytest.approx(gamma, rel=1e-12)  # so t* = 0.47015 gamma = 3.487 ns

    (figure,) = seen
    assert figure["path"] == out / "trend_shear_modulus.png" and figure["ylabel"] == "collapse time (ns)"
    lines = {label: (xs, ys) for label, xs, ys in figure["lines"]}
    assert len(lines) == 3
    columns = {"3D nonlinear collapse (p = 0.01 mu)": (collapse, "collapse_time"),
               "3D breathing mode, pi / (2 omega)": (modes, "breathing_collapse_time"),
               "linear theory pi / (2 omega_1), det M (2.154)": (collapse, "reference.linear.collapse_time")}
    for label, (xs, ys) in lines.items():
        group, column = columns[label]
        assert xs == pytest.approx([20.0, 40.0], rel=1e-12)
        assert ys == pytest.approx([row[column] * row["time_scale_s"] * 1e9 for row in group], rel=1e-11)
        assert ys[1] / ys[0] == pytest.approx(1 / math.sqrt(2), rel=1e-9), label
    assert_png(out / "trend_shear_modulus.png")


# ---------------------------------------------------------------- the SLURM job script

SLURM = REPO / "runs" / "slurm_sweep.sh"
#: A fake srun: records its arguments (one JSON list a line) in $RECORD and runs nothing.
FAKE_SRUN = '#!/usr/bin/env python3\nimport json, os, sys\nwith open(os.environ["RECORD"], "a") as f:\n    f.write(json.dumps(sys.argv[1:]) + "\\n")\n'
#: Appended to a recorded `run` command: an unknown key the scene loader names, after every key the script set.
SENTINEL = "zz_not_a_section.key=1"


def _job(tmp_path, script, **variables) -> list[list[str]]:
    """Run the job script from the repository root with srun faked; the commands it launched."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    (bin_dir / "srun").write_text(FAKE_SRUN)
    (bin_dir / "srun").chmod(0o755)
    record = tmp_path / "srun.jsonl"
    record.unlink(missing_ok=True)
    env = {key: value for key, value in os.environ.items() if key not in ("SCENE", "SWEEP", "OUT")}
    env.update(PATH=f"{bin_dir}:{os.environ['PATH']}", RECORD=str(record), SLURM_JOB_NAME="test", **variables)
    result = subprocess.run(["bash", str(script)], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return [json.loads(line) for line in record.read_text().splitlines()]


def _cli_accepts(argv: list[str], *extra: str) -> subprocess.CompletedProcess:
    """The recorded command run for real with ``extra`` appended (which makes it stop at validation, exit 2)."""
    return subprocess.run([str(REPO / argv[0]), *argv[1:], *extra], cwd=REPO, env=MPI_ENV, capture_output=True,
                          text=True, timeout=120)


def _flags_accepted(result: subprocess.CompletedProcess, named: str) -> bool:
    """The command line took every flag (argparse would exit 2 with usage) and stopped at ``named``."""
    return result.returncode == 2 and "usage:" not in result.stderr and named in result.stderr


@pytest.mark.fast
def test_the_slurm_script_parses_and_every_command_it_runs_takes_its_flags(tmp_path):
    """runs/slurm_sweep.sh is the cluster entry point and nothing ran it: `bash -n` must pass, and with srun
    faked both branches must launch the repository's workbench with flags and keys its command line accepts
    (each command is run for real up to validation: a flag it does not take, a misspelt --set key or a bad sweep
    file makes it exit differently). --resume is added only when the run directory has a checkpoint. A copy of
    the script with an unknown flag fails the same check, so the check can fail."""
    assert subprocess.run(["bash", "-n", str(SLURM)], capture_output=True).returncode == 0
    out = tmp_path / "job"
    (run,) = _job(tmp_path, SLURM, SCENE="runs/collapse.toml", OUT=str(out))
    executable = REPO / run[0]
    assert run[0] == ".venv/bin/workbench" and executable.is_file() and executable.stat().st_mode & stat.S_IXUSR
    assert run[1:4] == ["run", "runs/collapse.toml", "--out"] and "--resume" not in run
    assert "--set" in run and "output.checkpoint_every=50" in run
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / "latest.json").write_text("{}")
    (resumed,) = _job(tmp_path, SLURM, SCENE="runs/collapse.toml", OUT=str(out))
    assert resumed == [*run, "--resume"]
    assert _flags_accepted(_cli_accepts(resumed, "--set", SENTINEL), SENTINEL)  # every flag of both branches' run

    (sweep,) = _job(tmp_path, SLURM, OUT=str(tmp_path / "sweep"))
    assert sweep[:3] == [".venv/bin/workbench", "sweep", "runs/sweep_poisson.toml"] and sweep[3:] == ["--out", str(tmp_path / "sweep")]
    assert len(load_sweep(REPO / sweep[2]).cases) == 5  # the default sweep file is valid
    broken = tmp_path / "broken.toml"  # `sweep` takes no --set: a sweep file with a bad case stops it at validation
    broken.write_text(f'[sweep]\nbase = "{REPO / "runs" / "modes.toml"}"\n[grid]\n"material.poisson_ratio" = [0.5]\n')
    (sweep,) = _job(tmp_path, SLURM, SWEEP=str(broken), OUT=str(tmp_path / "sweep"))
    assert _flags_accepted(_cli_accepts(sweep), "material.poisson_ratio")
    assert not (tmp_path / "sweep").exists()

    mutated = tmp_path / "mutated.sh"
    mutated.write_text(SLURM.read_text().replace("$resume\n", "$resume --no-such-flag\n"))
    (bad,) = _job(tmp_path, mutated, SCENE="runs/collapse.toml", OUT=str(out))
    assert "--no-such-flag" in bad and not _flags_accepted(_cli_accepts(bad, "--set", SENTINEL), SENTINEL)
