# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A coated bubble in water driven by ultrasound
#
# The thesis's shell (R_I = 1 um, R_O = 1.02 um, mu = 20 MPa, nu = 0.48,
# rho = 1100 kg/m^3) oscillates in vacuum. A contrast agent has air inside and
# water outside, and ultrasound drives it. This tutorial shows how to:
# - switch effects on by adding scene tables (`[ambient]`, `[gas]`, `[liquid]`, `[ultrasound]`),
# - run a forced collapse study with `workbench run` and read the forced amplitude from `summary.json`,
# - plot the radius and the driving pressure from `history.csv`.
#
# For speed it runs a coarse mesh (in-plane size 0.15 R_I, 3813 dofs; the
# shipped `runs/bubble_in_liquid.toml` uses the automatic 0.08 R_I, 12 330
# dofs) and 3 periods at 60 steps a period: about 15 s.

# %%
import csv
import json
import math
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
OUT = Path(os.environ.get("WORKBENCH_TUTORIAL_OUT", REPO / "results" / "tutorials" / "bubble_in_water_ultrasound"))
OUT.mkdir(parents=True, exist_ok=True)

# %% [markdown]
# ## The scene
#
# `runs/bubble_in_liquid.toml` holds the shell with air inside (polytropic
# index 1.095), water outside (1000 kg/m^3) and 1 atm ambient pressure; its
# modes study finds the breathing mode at 10.9 MHz, down from the vacuum
# shell's 71.7 MHz, because the water's added mass rho_L R is 45 times the
# shell's rho h. Here the water gets its viscosity (1 mPa s, the damping
# 4 mu_L R_t/R) and a 1 kPa ultrasound wave P_A sin(2 pi f t) at that
# frequency joins the far-field pressure. With no inner pressure the collapse
# study is a forced run from rest.

# %%
scene = tomllib.loads((REPO / "runs" / "bubble_in_liquid.toml").read_text())
scene["geometry"]["mesh_size"] = 1.5e-7  # m; 0.15 R_I, chosen for speed
scene["liquid"]["viscosity"] = 1e-3  # Pa s; water
scene["ultrasound"] = {"amplitude": 1e3, "frequency": 10.9e6}  # Pa, Hz
scene["study"] = {"type": "collapse", "end_periods": 3, "steps_per_period": 60}
scene["output"] = {"fields": False, "plots": False}
scene_file = OUT / "bubble_ultrasound.toml"
scene_file.write_text(tomli_w.dumps(scene))
run = OUT / "run"
subprocess.run([str(Path(sys.executable).with_name("workbench")), "run", str(scene_file), "--out", str(run), "--quiet"],
               check=True)
summary = json.loads((run / "summary.json").read_text())
print("effects simulated:", ", ".join(summary["effects_active"]))

# %% [markdown]
# ## The forced amplitude
#
# The workbench fits the inner displacement with the steady response at the
# drive's frequency plus the free transient of the damped linear root, and
# compares the steady amplitude with the exact linear forced response of the
# shell-gas-liquid system (spherical Bessel functions). At resonance the
# radius lags the compressing force by a quarter period: the phase against
# sin(2 pi f t) is +pi/2.

# %%
tau = summary["nondimensional"]["time_scale_s"]
linear = summary["reference"]["bubble_linear"]
resonance_hz = linear["breathing_frequency"] / (2 * math.pi * tau)
amplitude, phase = summary["results"]["forced_amplitude_m"], summary["results"]["forced_phase"]
print(f"breathing mode in water (linear root) {resonance_hz / 1e6:.3f} MHz, quality factor "
      f"{linear['breathing_frequency'] / (2 * linear['decay_rate']):.1f}")
print(f"forced amplitude {amplitude * 1e9:.4f} nm (linear {linear['forced_amplitude_m'] * 1e9:.4f} nm, "
      f"error {summary['error']['bubble_linear']['forced_amplitude_m']:.1e}), phase {phase:.3f} rad")

# %% [markdown]
# ## Radius and driving pressure
#
# With a quality factor of 18 the amplitude builds up over about Q/pi = 6
# periods, as A (1 - exp(-delta t)) in the linear theory: the 3 periods run
# here reach 40 % of it, and the fit reads the steady amplitude from them.

# %%
rows = list(csv.DictReader((run / "history.csv").read_text().splitlines()))
t_s = np.array([float(row["time_s"]) for row in rows])
radius = summary["nondimensional"]["length_scale_m"] * (1 + np.array([float(row["inner_radial_displacement"]) for row in rows]))
fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
top.plot(t_s * 1e9, radius * 1e9, label="3D (coarse mesh)")
envelope = linear["forced_amplitude_m"] * (1 - np.exp(-linear["decay_rate"] * t_s / tau))
for sign, label in ((1, "linear build-up A (1 - exp(-delta t))"), (-1, None)):
    top.plot(t_s * 1e9, (radius[0] + sign * envelope) * 1e9, "k--", linewidth=0.8, label=label)
top.set(ylabel="inner radius (nm)", title="Coated bubble in water, 1 kPa at 10.9 MHz")
top.legend(fontsize=8)
bottom.plot(t_s * 1e9, scene["ultrasound"]["amplitude"] / 1e3 * np.sin(2 * math.pi * scene["ultrasound"]["frequency"] * t_s),
            color="C3")
bottom.set(xlabel="t (ns)", ylabel="driving pressure (kPa)")
fig.tight_layout()
fig.savefig(OUT / "radius_and_drive.png", dpi=120)

key_results = {"resonance_hz": resonance_hz, "forced_amplitude_m": amplitude, "forced_amplitude_linear_m": linear["forced_amplitude_m"],
               "forced_phase": phase, "effects_active": summary["effects_active"]}
(OUT / "key_results.json.tmp").write_text(json.dumps(key_results, indent=1))
(OUT / "key_results.json.tmp").replace(OUT / "key_results.json")
print(f"plot in {OUT / 'radius_and_drive.png'}, numbers in {OUT / 'key_results.json'}")
