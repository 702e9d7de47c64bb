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


ARM_VEHICLES = ("quad-hook", "hexa-3dof", "hexa-tilted", "octo-6dof")  # the paper's: above, both laws


@pytest.mark.parametrize("vehicle", ARM_VEHICLES)
def test_backstepping_grasps_on_mujoco_for_every_vehicle_with_an_arm(vehicle):
    """The grab on each shipped vehicle with an arm (its own reach, object and gains from the
    scenario's [vehicles.NAME] tables), backstepping on MuJoCo's model of that vehicle (MjSpec:
    its n joints, its rotors' directions and spins, its rotor lag; the object welded at the
    grasp) against the full plant: both grasp, at the same step, with end-effector errors equal
    to 1e-6 m, and the positions agree to 1e-6 m over the 20 s."""
    _, cfg = resolve("grab", vehicle=vehicle)
    ov = inertia_overrides(cfg)  # the paper arm's links need MuJoCo's positive inertia on both plants
    mj = run_scenario("grab", "backstepping", overrides=ov, plant="mujoco", vehicle=vehicle)
    full = run_scenario("grab", "backstepping", overrides=ov, plant="full", vehicle=vehicle)
    m, f = mj.metrics, full.metrics
    dp = np.abs(mj.trajectory["x"][:, 0:3] - full.trajectory["x"][:, 0:3]).max()
    print(f"\n{vehicle}: MuJoCo grasped {m['grasped']} at {m['grasp_time_s']} s, ee error {m['ee_error_m']:.3e} m,"
          f" max tilt {m['max_tilt_deg']:.3f} deg; full ee error {f['ee_error_m']:.3e} m; max |dp| {dp:.2e} m")
    assert not m["diverged"] and m["grasped"] and f["grasped"]
    assert m["grasp_time_s"] == f["grasp_time_s"]
    assert abs(m["ee_error_m"] - f["ee_error_m"]) < 1e-6
    assert dp < 1e-6


def test_hover_on_mujoco_for_the_bare_quadrotor():
    """A vehicle without an arm (no joints, no gripper, no object) on MuJoCo: the hover equals the
    full plant's to 1e-6 m and holds the position."""
    mj = run_scenario("hover", "backstepping", plant="mujoco", vehicle="quad")
    full = run_scenario("hover", "backstepping", plant="full", vehicle="quad")
    assert mj.trajectory["x"].shape == full.trajectory["x"].shape
    dp = np.abs(mj.trajectory["x"][:, 0:3] - full.trajectory["x"][:, 0:3]).max()
    print(f"\nquad hover: MuJoCo rms position error {mj.metrics['rms_position_error_m']:.3e} m, max |dp| {dp:.2e} m")
    assert not mj.metrics["diverged"] and dp < 1e-6
    assert mj.metrics["rms_position_error_m"] < 0.01
