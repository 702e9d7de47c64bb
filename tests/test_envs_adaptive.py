"""The Gymnasium env with ``controller="backstepping-adaptive"``: the agent flies the vehicle, the
arm law under it learns an unknown load (control/adaptive.py), and the other laws learn nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from aeromanip.control.controller import load_mass_estimate  # noqa: E402
from aeromanip.envs import AeromanipEnv, kernels  # noqa: E402

G = 9.81
KP, KD = 6.0, 5.0  # 1/s^2, 1/s: a plain PD on the observed position error (poles about 2.5 rad/s)


def pd_policy(obs: np.ndarray, tilt_max: float) -> np.ndarray:
    """``[f, roll, pitch, yaw]`` from the observed position and velocity errors (world axes): the
    desired acceleration ``a = -KP e - KD e_dot``; thrust ``W (1 + a_z / g)``; small-angle Z-Y-X
    attitude ``pitch = atan(a_x / g)``, ``roll = -atan(a_y / g)`` (yaw held at 0)."""
    a = -KP * obs[0:3] - KD * obs[3:6]
    act = np.array([a[2] / G, -math.atan(a[1] / G) / tilt_max, math.atan(a[0] / G) / tilt_max, 0.0])
    return np.clip(act, -1.0, 1.0)


def fly(controller: str, m_load: float):
    env = AeromanipEnv("grab", controller=controller, overrides=[f"load.mass={m_load}", "control.knows_load=false"])
    obs, info = env.reset(seed=5)
    tilt_max = float(env.setup.rows["est"][kernels.E_TILT_MAX])  # rad
    cpar, cst = env._a["cpar"], env._a["cst"]
    t, est, grasped = [], [], []
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(pd_policy(obs, tilt_max))
        done = terminated or truncated
        t.append(info["time"])
        est.append(load_mass_estimate(cpar, cst))
        grasped.append(info["grasped"])
    assert not terminated, info["status"]
    return np.array(t), np.array(est), np.array(grasped)


def test_the_env_with_the_adaptive_law_learns_an_unknown_load():
    t, est, grasped = fly("backstepping-adaptive", 0.3)
    assert grasped.any(), "the PD policy did not bring the end effector to the object"
    tg = t[np.argmax(grasped)]
    assert np.all(est[t < tg - 0.01] == 0.0)  # nothing to estimate while the gripper is open
    after = est[t >= tg + 3.0]
    assert after.size > 0 and np.all(np.abs(after / 0.3 - 1.0) <= 0.05), (after.min(), after.max())


def test_the_env_with_backstepping_estimates_nothing():
    _, est, grasped = fly("backstepping", 0.3)
    assert grasped.any() and np.all(np.isnan(est))
