"""End to end on every shipped vehicle: ``grab`` with backstepping grasps the object with every
vehicle that has an arm, and ``hover`` on the bare quadrotor holds its position; the same runs
through the batch engine give the same metrics (one assembly, :func:`aeromanip.sim.assemble.assemble_run`).

The tolerances are the scenario's own (the gripper closes within ``grasp_tolerance`` = 3 cm) and
closed-loop bounds from the paper vehicle's numbers (README: about 1 cm at the end of the reach)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from aeromanip.runner import run_scenario
from aeromanip.sim.batch import run_batch

ARMED = ("quad-hook", "hexa-3dof", "hexa-tilted", "octo-6dof")


@functools.cache
def _grab(vehicle: str):
    return run_scenario("grab", "backstepping", vehicle=vehicle, with_log=False)


@pytest.mark.parametrize("vehicle", ARMED)
def test_backstepping_grasps_with_every_armed_vehicle(vehicle: str) -> None:
    r = _grab(vehicle)
    m = r.metrics
    assert not m["diverged"], m["diverged_reason"]
    assert m["grasped"], f"{vehicle}: closest approach {m['min_ee_distance_m']:.4f} m"
    a, o = r.scenario.arm, r.scenario.object
    assert m["grasp_time_s"] <= a.reach_start + a.reach_duration + o.grasp_window
    assert m["max_tilt_deg"] < 30.0  # the tilt limit of the position loop is never reached
    assert r.vehicle.name == vehicle and r.meta()["vehicle"]["sha256"]


def test_quadrotor_hovers_in_place() -> None:
    r = run_scenario("hover", "backstepping", vehicle="quad")
    m = r.metrics
    assert not m["diverged"]
    x = r.trajectory.view("x")
    t = r.trajectory["t"]
    late = t > 8.0  # 3 s after the climb ends at 5 s
    err = np.linalg.norm(x.p[late] - np.array([0.0, 0.0, 1.0]), axis=1)
    assert err.max() < 0.02  # 2 cm with sensor noise and gusts
    assert r.trajectory["f_cmd"].shape[1] == 4


def test_batch_equals_single_runs_on_another_vehicle() -> None:
    r = _grab("hexa-3dof")
    m = run_batch("grab", "backstepping", [r.seed], vehicle="hexa-3dof")
    assert np.allclose(m[0], r.trajectory.metrics, rtol=1e-12, atol=0, equal_nan=True)
