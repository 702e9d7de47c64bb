"""The closed loop on MuJoCo: same controllers, sensors, events and metrics as the compiled loop,
so on the same vehicle it must reproduce the full plant's closed loop (MuJoCo and our full plant
agree to RK4 accuracy, test_mujoco_crosscheck.py)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco", minversion="4.0")

from aeromanip.mujoco.mjcf import inertia_overrides  # noqa: E402
from aeromanip.runner import resolve, run_scenario  # noqa: E402


@pytest.mark.parametrize("controller", ["backstepping", "pd"])
def test_mujoco_closed_loop_reproduces_the_full_plant(controller):
    """The grab on MuJoCo and on the full plant (with MuJoCo's positive link inertia on both):
    the same grasp decision at the same step and end-effector errors equal to 1e-6 m; the logs
    agree to 1e-6 m in position over the 20 s (RK4 differences of the two engines, ~1e-10 per
    step, amplified by the closed loop but far below any physical effect)."""
    _, cfg = resolve("grab")
    ov = inertia_overrides(cfg)
    mj = run_scenario("grab", controller, overrides=ov, plant="mujoco")
    full = run_scenario("grab", controller, overrides=ov, plant="full")
    assert mj.metrics["grasped"] == full.metrics["grasped"]
    assert mj.metrics["grasp_time_s"] == full.metrics["grasp_time_s"]
    assert abs(mj.metrics["ee_error_m"] - full.metrics["ee_error_m"]) < 1e-6
    dp = np.abs(mj.trajectory["x"][:, 0:3] - full.trajectory["x"][:, 0:3]).max()
    assert dp < 1e-6
    if controller == "backstepping":
        assert mj.metrics["grasped"] and mj.metrics["ee_error_m"] < 0.02
    else:
        assert not mj.metrics["grasped"]


def test_unknown_plant_is_refused():
    from aeromanip.config.loader import ConfigError

    with pytest.raises(ConfigError, match="plant 'mujocoo': unknown"):
        run_scenario("hover", "pd", plant="mujocoo")
