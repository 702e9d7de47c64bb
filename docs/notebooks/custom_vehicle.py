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
# # A vehicle of your own
#
# A vehicle is a TOML file merged over the packaged `paper.toml`: it holds only what differs.
# Here, a quadrotor in X with a 1-DoF arm given as `[[arm.joints]]`, checked on load, its mass
# properties at two arm poses, and the grab on it. The shipped vehicles (`aeromanip list`) are
# files of the same kind.

# %%
import tempfile
from pathlib import Path

import numpy as np

from aeromanip import load_config, mass_properties, run_scenario
from aeromanip.errors import ConfigError

folder = Path(tempfile.mkdtemp(prefix="aeromanip-nb-"))
vehicle = folder / "my-quad.toml"
vehicle.write_text("""
[body]                              # a 1.5 kg X quadrotor
mass = 1.5
inertia = [[0.029, 0, 0], [0, 0.029, 0], [0, 0, 0.055]]

[rotors]                            # rotor hubs and thrust directions, body axes
positions = [[0.16, 0.16, 0], [-0.16, 0.16, 0], [-0.16, -0.16, 0], [0.16, -0.16, 0]]
directions = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1]]
spin = [1, -1, 1, -1]
yaw_moment_coefficient = 0.013
thrust_max = 8.0

[arm]                               # a 2-joint arm about body x, hinged 5 cm below O_h
pivot = [0, 0, -0.05]
torque_limit = [1.5, 1.0]
tip_offset = [0, 0.15, 0]

[[arm.joints]]
name = "shoulder"
axis = [1, 0, 0]
mass = 0.08
com = [0, 0.075, 0]
inertia = [[1.5e-4, 0, 0], [0, 1e-6, 0], [0, 0, 1.5e-4]]

[[arm.joints]]
name = "elbow"
axis = [1, 0, 0]
origin_xyz = [0, 0.15, 0]
mass = 0.06
com = [0, 0.075, 0]
inertia = [[1.1e-4, 0, 0], [0, 1e-6, 0], [0, 0, 1.1e-4]]

[load]
mass = 0.05

[initial]
theta_deg = [-90, 0]
theta_rate_deg = [0, 0]

[control.attitude]
k2 = [0.7, 0.7, 0.7]                # the paper's K2 scaled by the inertia ratio
""")

cfg = load_config(vehicle)
for theta in (-90.0, 0.0):
    p = mass_properties(cfg, np.radians([theta, 0.0]))
    print(f"theta {theta:6.1f} deg: m_tot {p.m_tot:.3f} kg, J_xx {p.J_tot[0, 0]:.4f} kg m^2, "
          f"hover thrust per rotor {np.round(p.hover_thrust_per_rotor, 3)} N")

# %% [markdown]
# Bad input is refused with one line that names the key, the value and the reason:

# %%
try:
    load_config(vehicle, overrides=["rotors.thrust_max=2.0"])
except ConfigError as e:
    print(e)

# %% [markdown]
# It flies: a hover on it with both laws (the `hover` scenario holds the arm still). The grab
# needs an object the arm can reach, which the shipped scenarios give per shipped vehicle
# (`[vehicles.NAME]` tables); a scenario file of your own can do the same for this one.

# %%
for controller in ("pd", "backstepping"):
    m = run_scenario("hover", controller, vehicle=vehicle, seed=0).metrics
    print(f"{controller:>12}: RMS position error {100 * m['rms_position_error_m']:.2f} cm, "
          f"max tilt {m['max_tilt_deg']:.2f} deg, diverged {m['diverged']}")

# %% [markdown]
# And the grab on a shipped vehicle, `quad-hook`:

# %%
for controller in ("pd", "backstepping"):
    m = run_scenario("grab", controller, vehicle="quad-hook", seed=0).metrics
    print(f"quad-hook {controller:>12}: end-effector error {100 * m['ee_error_m']:.2f} cm, grasped {m['grasped']}")
