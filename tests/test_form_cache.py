"""A compile killed mid-way must not poison the form cache for every later run.

FFCx claims a kernel by creating its empty ``.c`` file in the cache; a process killed
before the compile finishes leaves that claim, and every later compile of the same form
waited for it and failed ("JIT compilation timed out"). workbench.fem.compat removes an
empty claim that outlives its first wait and compiles again.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

#: A form no other test compiles: its literal is new on every run, so its kernel is not cached.
FORM = """
import ufl, dolfinx.mesh
from mpi4py import MPI
from workbench.fem import compat
mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, 1, 1, 1)
x = ufl.SpatialCoordinate(mesh)
form = compat.compile_form({value} * x[0] ** 2 * ufl.dx(domain=mesh))
print(compat.assemble_scalar(form, MPI.COMM_WORLD))
"""


def _cache_dir() -> Path:
    import dolfinx.jit

    return Path(dolfinx.jit.get_parameters({})["cache_dir"])


@pytest.mark.fast
def test_a_compile_killed_while_claiming_its_kernel_does_not_block_the_next(tmp_path, monkeypatch):
    """Kill a process while its fresh kernel's claim is still empty, then compile the same form here."""

    from workbench.fem import compat

    value = 1.0 + uuid.uuid4().int % 10**6 / 10**7
    cache = _cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    before = set(cache.glob("libffcx_forms_*.c"))
    script = tmp_path / "compile.py"
    script.write_text(FORM.format(value=value))
    victim = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    claim, deadline = None, time.monotonic() + 120
    while claim is None and victim.poll() is None and time.monotonic() < deadline:
        fresh = [c for c in set(cache.glob("libffcx_forms_*.c")) - before if c.stat().st_size == 0]
        claim = fresh[0] if fresh else None
        time.sleep(0.005)
    os.killpg(victim.pid, signal.SIGKILL)
    victim.wait()
    assert claim is not None, "the compiling process finished before its claim could be seen"
    assert claim.exists() and not claim.with_suffix(".c.cached").exists(), "the kill did not leave a claim behind"

    monkeypatch.setattr(compat, "JIT_FIRST_WAIT", 2)
    import dolfinx.mesh
    import ufl
    from mpi4py import MPI

    mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, 1, 1, 1)
    x = ufl.SpatialCoordinate(mesh)
    with pytest.warns(UserWarning, match="left by a killed compile"):
        form = compat.compile_form(value * x[0] ** 2 * ufl.dx(domain=mesh))
    assert compat.assemble_scalar(form, MPI.COMM_WORLD) == pytest.approx(value / 3, rel=1e-12)
    assert claim.with_suffix(".c.cached").exists()


@pytest.mark.slow
def test_a_run_killed_while_compiling_its_forms_does_not_break_the_next_run(tmp_path):
    """SIGKILL a `workbench run` once its first kernel's claim appears in a fresh form cache (every form is
    new to it), then run the same scene again on that cache: it waits out the claim, compiles and succeeds."""
    from conftest import HEADLINE, MPI_ENV, WORKBENCH, run_process

    env = dict(MPI_ENV, XDG_CACHE_HOME=str(tmp_path / "cache"))
    cache = tmp_path / "cache" / "fenics"
    args = WORKBENCH + ["run", str(HEADLINE), "--out", str(tmp_path / "out"), "--quiet", "--set", "geometry.mesh_size=1.2e-7",
                        "--set", "study.load_steps=1", "--set", "load.inner_pressure=2e4", "--set", "output.plots=false"]
    victim = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    claim, deadline = None, time.monotonic() + 300
    while claim is None and victim.poll() is None and time.monotonic() < deadline:
        empty = [c for c in cache.glob("libffcx_forms_*.c") if c.stat().st_size == 0]
        claim = empty[0] if empty else None
        time.sleep(0.005)
    os.killpg(victim.pid, signal.SIGKILL)
    victim.wait()
    assert claim is not None and claim.exists(), "the kill did not land while a kernel was being compiled"

    rerun = run_process(args, env=env, timeout=900)
    assert rerun.returncode == 0, rerun.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["converged"] and summary["error"]["radial_1d"]["inner_radial_displacement"] < 1e-3
    assert "left by a killed compile" in rerun.stderr
