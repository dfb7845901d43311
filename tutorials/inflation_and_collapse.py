# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Inflation and collapse of the thesis's shell
#
# The thesis's shell: R_I = 1 um, R_O = 1.02 um, mu = 20 MPa, nu = 0.48
# (beta = nu/(1 - 2 nu) = 12), rho = 1100 kg/m^3, inflated by p = 200 kPa
# (p/mu = 0.01) and released at t = 0. This tutorial shows how to:
# - build a scene from the shipped ones (`runs/inflation.toml`, `runs/collapse.toml`) and run it with `workbench run`,
# - read `summary.json` and compare with the thesis's closed form (2.117) and the 1D nonlinear references,
# - plot the collapse from `history.csv`.
#
# For speed it runs a coarse mesh (in-plane size 0.15 R_I, 3813 dofs, against
# the automatic 0.08 R_I and 12 330 dofs of the shipped scenes) and 0.6
# breathing periods instead of the headline's 1.5: about 15 s in all.

# %%
import csv
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import tomli_w  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
WORKBENCH = Path(sys.executable).with_name("workbench")  # the venv's command, beside its python
OUT = Path(os.environ.get("WORKBENCH_TUTORIAL_OUT", REPO / "results" / "tutorials" / "inflation_and_collapse"))
OUT.mkdir(parents=True, exist_ok=True)
COARSE = 1.5e-7  # m; in-plane element size 0.15 R_I, chosen for speed


def run_scene(shipped: str, changes: dict[str, dict]) -> dict:
    """Write runs/<shipped> with ``changes`` (section -> keys) to OUT, run it with `workbench run`, return its summary."""
    scene = tomllib.loads((REPO / "runs" / shipped).read_text())
    for section, values in changes.items():
        scene.setdefault(section, {}).update(values)
    path = OUT / shipped
    path.write_text(tomli_w.dumps(scene))
    out = OUT / path.stem
    subprocess.run([str(WORKBENCH), "run", str(path), "--out", str(out), "--quiet"], check=True)
    return json.loads((out / "summary.json").read_text())


# %% [markdown]
# ## Inflation
#
# The quasistatic inflation ramps the inner pressure to p/mu = 0.01 in ten
# load steps. The thesis linearises it: the inner face moves by
# (r - R)/R_I = p/mu (A + B) with A = Y_O^3/(4 (Y_O^3 - 1)) and
# B = 1/((6 beta + 2)(Y_O^3 - 1)), (2.115)-(2.117), Y_O = R_O/R_I.

# %%
inflation = run_scene("inflation.toml", {"geometry": {"mesh_size": COARSE}, "output": {"fields": False}})
nd = inflation["nondimensional"]
y_o, beta, p_hat = nd["outer_ratio"], nd["beta"], nd["pressure_ratio"]
closed_form = p_hat * (y_o**3 / (4 * (y_o**3 - 1)) + 1 / ((6 * beta + 2) * (y_o**3 - 1)))
inner = inflation["results"]["inner_radial_displacement"]
print(f"inner (r - R)/R_I: 3D {inner:.6f}, 1D nonlinear {inflation['reference']['radial_1d']['inner_radial_displacement']:.6f}, "
      f"closed form (2.117) {closed_form:.6f}")

# %% [markdown]
# The load is not small for a 2 % shell: the 3D answer is the 1D nonlinear
# one to 1e-4 at this mesh, and 26 % above the closed form (a 5.7 % strain).
#
# ## Collapse
#
# The collapse study inflates the same shell, removes the pressure and follows
# the motion with generalised-alpha (100 steps a linear period). The linear
# theory returns to the undeformed radius at pi/(2 omega_1) = 0.470 gamma
# (3.49 ns, the thesis's "~3.5 ns"; gamma = sqrt(rho R_I^2/mu) = 7.42 ns).

# %%
collapse = run_scene("collapse.toml", {"geometry": {"mesh_size": COARSE}, "study": {"end_periods": 0.6},
                                       "output": {"fields": False, "plots": False}})
times = {"3D": collapse["results"]["collapse_time"], "1D nonlinear": collapse["reference"]["radial_1d"]["collapse_time"],
         "linear": collapse["reference"]["linear"]["collapse_time"]}
gamma_ns = collapse["nondimensional"]["time_scale_s"] * 1e9
print(", ".join(f"{name} {t:.5f} ({t * gamma_ns:.3f} ns)" for name, t in times.items()))

# %% [markdown]
# The nonlinear shell returns 5.4 % later than the linear theory: it starts
# slowly from the inflated state, being softer in extension than in
# compression. The 3D and 1D times differ by the time step's error (7e-4).
#
# ## The collapse curve

# %%
rows = list(csv.DictReader((OUT / "collapse" / "history.csv").read_text().splitlines()))
t = np.array([float(row["time"]) for row in rows])
x = np.array([float(row["inner_radial_displacement"]) for row in rows])
omega = collapse["reference"]["linear"]["breathing_frequency"]
fig, ax = plt.subplots(figsize=(7, 4))
ax.plot(t, x, label="3D (coarse mesh)")
ax.plot(t, x[0] * np.cos(omega * t), "k--", label="linear mode, same start")
for (name, when), colour in zip(times.items(), ("C0", "C1", "k")):
    ax.axvline(when, color=colour, linestyle=":", label=f"collapse time, {name}")
ax.axhline(0, color="0.6", linewidth=0.5)
ax.set(xlabel="t / gamma", ylabel="inner (r - R) / R_I", title="Thesis shell released from p/mu = 0.01")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "collapse_curve.png", dpi=120)

key_results = {"inner_displacement": inner, "inner_displacement_1d": inflation["reference"]["radial_1d"]["inner_radial_displacement"],
               "closed_form_2_117": closed_form, "collapse_time": times["3D"], "collapse_time_1d": times["1D nonlinear"],
               "collapse_time_linear": times["linear"], "collapse_time_ns": times["3D"] * gamma_ns}
(OUT / "key_results.json.tmp").write_text(json.dumps(key_results, indent=1))
(OUT / "key_results.json.tmp").replace(OUT / "key_results.json")
print(f"plot in {OUT / 'collapse_curve.png'}, numbers in {OUT / 'key_results.json'}")
