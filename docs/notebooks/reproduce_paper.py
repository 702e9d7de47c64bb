# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Reproduce the paper's grab
#
# The paper's claim (Section V, Fig. 5): in the "grab an object" task, the command-filtered
# quaternion backstepping law keeps the end effector on the object and grasps it, the quaternion
# PD misses. This notebook runs both laws on the paper's vehicle and draws Figs. 5-7 from the
# runs. `aeromanip reproduce` does the same from the command line, and the arm sweep (Fig. 4)
# as well.

# %%
import tempfile
from pathlib import Path

from aeromanip import run_scenario, write_run
from aeromanip.viz import figures

out = Path(tempfile.mkdtemp(prefix="aeromanip-nb-"))
runs = {}
for controller in ("pd", "backstepping"):
    result = run_scenario("grab", controller, seed=0)
    m = result.metrics
    print(f"{controller:>12}: end-effector error {100 * m['ee_error_m']:.2f} cm, grasped {m['grasped']}")
    runs[controller] = figures.load_run(write_run(result, out / controller))

# %% [markdown]
# Fig. 5: the diamond is the end effector when the reach motion ends, where the error is
# measured; the lower panel is the distance to the object against time, with the grasp window
# (the gripper may close within `grasp_window` seconds after the reach ends, when the end
# effector is within `grasp_tolerance` of the object).

# %%
figures.fig5_end_effector(runs)

# %%
figures.fig6_attitude(runs)

# %%
figures.fig7_position(runs)

# %% [markdown]
# `figures.scenario_figures("grab", runs, folder)` writes these (and the rotor and joint
# plots) as PNG and SVG files, as `aeromanip reproduce` and `aeromanip plot` do.
