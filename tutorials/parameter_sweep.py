# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A parameter sweep: the breathing frequency against Poisson's ratio
#
# The thesis's shell (R_O/R_I = 1.02, mu = 20 MPa, rho = 1100 kg/m^3) collapses
# in a quarter of its breathing (n = 0) period, so its collapse time follows
# the breathing frequency omega_1, the root of the thesis's det M (2.154).
# This tutorial shows how to:
# - write a sweep file that varies one scene key over a list of values,
# - run it with `workbench sweep` and read each case's `summary.json`,
# - plot the swept result against the parameter, with the reference.
#
# Each case is a modes study (SLEPc shift-invert about the breathing mode) of
# the stress-free shell. For speed the sweep runs a coarse mesh (in-plane size
# 0.15 R_I, 3813 dofs; the shipped `runs/sweep_poisson.toml` uses the automatic
# 0.08 R_I, 12 330 dofs): five cases in about 10 s on one rank.

# %%
import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT = Path(os.environ.get("WORKBENCH_TUTORIAL_OUT", REPO / "results" / "tutorials" / "parameter_sweep"))
OUT.mkdir(parents=True, exist_ok=True)

# %% [markdown]
# ## The sweep file
#
# `[sweep]` names the base scene and the overrides of every case, `[grid]` the
# values of dotted scene keys (every combination, one key here). Every case is
# validated before any runs; under `mpirun -n 2 workbench sweep` the cases are
# spread over the ranks. A rerun skips the cases whose `summary.json` exists
# (so a killed sweep finishes the rest): delete `cases/` after editing the file.

# %%
nus = [0.3, 0.4, 0.45, 0.48, 0.49]
sweep_file = OUT / "sweep_poisson_coarse.toml"
sweep_file.write_text(f"""[sweep]
base = {json.dumps(str(REPO / "runs" / "modes.toml"))}
set = ["output.fields=false", "output.plots=false", "geometry.mesh_size=1.5e-7"]  # 0.15 R_I, chosen for speed

[grid]
"material.poisson_ratio" = {nus}
""")
cases = OUT / "cases"
subprocess.run([str(Path(sys.executable).with_name("workbench")), "sweep", str(sweep_file), "--out", str(cases)], check=True)

# %% [markdown]
# ## Each case's summary
#
# `sweep.csv` lists the cases with their directories (and every scalar result,
# for a spreadsheet); each directory holds an ordinary run's `summary.json`, whose
# `reference.linear` is the exact root of det M for that nu.

# %%
rows = list(csv.DictReader((cases / "sweep.csv").read_text().splitlines()))
summaries = [json.loads((cases / row["directory"] / "summary.json").read_text()) for row in rows]
nu = [float(row["material.poisson_ratio"]) for row in rows]
omega = [s["results"]["breathing_frequency"] for s in summaries]
exact = [s["reference"]["linear"]["breathing_frequency"] for s in summaries]
error = [s["error"]["linear"]["breathing_frequency"] for s in summaries]
gamma_ns = summaries[0]["nondimensional"]["time_scale_s"] * 1e9
for row in zip(nu, omega, exact, error):
    print("nu = {:.2f}: omega gamma 3D {:.6f}, root of det M {:.6f}, error {:.1e}".format(*row))
print(f"linear collapse time pi/(2 omega): {math.pi / (2 * omega[0]) * gamma_ns:.3f} ns at nu = {nu[0]}, "
      f"{math.pi / (2 * omega[-1]) * gamma_ns:.3f} ns at nu = {nu[-1]}")

# %% [markdown]
# The frequency rises with nu: a nearly incompressible shell resists the
# thinning that breathing needs. At nu = 0.48 the collapse time pi/(2 omega)
# is the thesis's 3.49 ns. The coarse mesh is within 1e-4 of the root (the
# shipped mesh within 4e-6); the error grows towards nu = 1/2, where the
# displacement element begins to lock.
#
# ## The plot

# %%
fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
top.plot(nu, exact, "k-", label="exact root of det M (2.154)")
top.plot(nu, omega, "o", label="3D modes study (coarse mesh)")
top.set(ylabel="omega gamma", title="Breathing mode of the R_O/R_I = 1.02 shell")
top.legend()
bottom.semilogy(nu, error, "o-")
bottom.set(xlabel="Poisson ratio nu", ylabel="relative error")
fig.tight_layout()
fig.savefig(OUT / "breathing_frequency.png", dpi=120)

key_results = {"poisson_ratio": nu, "breathing_frequency": omega, "breathing_frequency_reference": exact}
(OUT / "key_results.json.tmp").write_text(json.dumps(key_results, indent=1))
(OUT / "key_results.json.tmp").replace(OUT / "key_results.json")
print(f"plot in {OUT / 'breathing_frequency.png'}, numbers in {OUT / 'key_results.json'}")
