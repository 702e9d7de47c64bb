"""Numerical inverse kinematics (model/ik.py) against the planar 2R arm's closed form, and on a
redundant 6-joint arm: the end effector lands on the target, within the joint limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromanip.config.loader import load_config
from aeromanip.errors import ConfigError
from aeromanip.model import chain as C
from aeromanip.model import ik
from aeromanip.vehicle.build import arm_spec, vehicle_spec
from aeromanip.vehicle.catalog import load_vehicle_config


def closed_form_2r(cfg, target: np.ndarray, elbow: str) -> np.ndarray:
    """The paper arm's IK in closed form (joints about x_b, pivot r0): law of cosines."""
    rel = target - np.asarray(cfg.arm.pivot)
    l1, l2 = cfg.arm.link1.length, cfg.arm.link2.length
    c2 = (rel[1] ** 2 + rel[2] ** 2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    t2 = math.acos(c2) * (1.0 if elbow == "positive" else -1.0)
    t1 = math.atan2(rel[2], rel[1]) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    return np.array([t1, t2])


def test_paper_arm_equals_the_closed_form_on_both_elbows() -> None:
    cfg = load_config(None, ["arm.pivot=[0.0, 0.03, -0.05]"])
    ch = C.pack_chain(arm_spec(cfg))
    seed = np.radians(cfg.initial.theta_deg)
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(200):
        target = ik.tip_position(ch, rng.uniform(-np.pi, np.pi, 2))
        for elbow in ("positive", "negative"):
            ours = ik.reach_pose(ch, target, seed, elbow)
            ref = closed_form_2r(cfg, target, elbow)
            d = np.remainder(ours - ref + np.pi, 2 * np.pi) - np.pi  # equal modulo a turn
            worst = max(worst, float(np.abs(d).max()))
            np.testing.assert_allclose(ik.tip_position(ch, ours), target, rtol=0, atol=1e-12)
    assert worst < 1e-10, worst


def test_refusals_name_the_reason() -> None:
    cfg = load_config()
    ch = C.pack_chain(arm_spec(cfg))
    seed = np.radians(cfg.initial.theta_deg)
    with pytest.raises(ConfigError, match=r"off the arm's plane"):
        ik.reach_pose(ch, np.array([0.1, 0.3, -0.2]), seed, what="t")
    with pytest.raises(ConfigError, match=r"outside the arm's reach \[0.000, 0.600\] m"):
        ik.reach_pose(ch, np.array([0.0, 0.5, -0.5]), seed, what="t")
    bare = C.pack_chain(vehicle_spec(load_vehicle_config("quad")).arm)
    with pytest.raises(ConfigError, match="no arm"):
        ik.reach_pose(bare, np.zeros(3), np.zeros(0), what="t")


def test_redundant_arm_reaches_within_its_limits() -> None:
    """octo-6dof (6 joints from its URDF): targets the arm reaches at random poses within its
    limits are reached again from the stowed pose, within the limits."""
    cfg = load_vehicle_config("octo-6dof")
    spec = vehicle_spec(cfg).arm
    ch = C.pack_chain(spec)
    lo = np.array([max(j.lower, -np.pi) for j in spec.joints])
    hi = np.array([min(j.upper, np.pi) for j in spec.joints])
    seed = np.radians(cfg.initial.theta_deg)
    rng = np.random.default_rng(6)
    for _ in range(20):
        target = ik.tip_position(ch, rng.uniform(lo, hi))
        theta = ik.reach_pose(ch, target, seed)
        np.testing.assert_allclose(ik.tip_position(ch, theta), target, rtol=0, atol=1e-9)
        assert np.all(theta >= [j.lower for j in spec.joints]) and np.all(theta <= [j.upper for j in spec.joints])
