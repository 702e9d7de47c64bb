"""Direct tests for two model terms that mutation testing showed only incidental tests guarded
(issue 14): the end effector's body-to-world transform (R, not R^T) and the sign of J_dot in the
controller's rotational model."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model.full_plant import WS_FULL
from aeromanip.model.layout import X_P, X_Q, X_TH, n_joints
from aeromanip.model.params import build_params, initial_state
from aeromanip.vehicle.catalog import load_vehicle_config


def _R(q: np.ndarray) -> np.ndarray:
    """Rotation matrix body -> world of a unit quaternion (w, x, y, z), written out by hand."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _quat(axis, angle_deg: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    h = np.radians(angle_deg) / 2
    return np.array([np.cos(h), *(np.sin(h) * a)])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


@pytest.mark.parametrize("vehicle", [None, "octo-6dof"])
def test_end_effector_world_is_p_plus_R_times_the_body_vector(vehicle):
    from aeromanip.model.chain import pack_chain
    from aeromanip.model.ik import tip_position
    from aeromanip.sim.loop import end_effector_world
    from aeromanip.vehicle.build import vehicle_spec

    cfg = load_vehicle_config(vehicle)
    par = build_params(cfg)
    x = initial_state(cfg, par)
    nj = n_joints(par)
    rng = np.random.default_rng(4)
    chain = pack_chain(vehicle_spec(cfg).arm)
    for _ in range(5):
        # yaw, then pitch, then roll: a rotation far from symmetric, so R and R^T differ by metres
        q = _qmul(_qmul(_quat([0, 0, 1], rng.uniform(30, 150)), _quat([0, 1, 0], rng.uniform(20, 60))),
                  _quat([1, 0, 0], rng.uniform(-60, -20)))
        x[X_P : X_P + 3] = rng.uniform(-2, 2, 3)
        x[X_Q : X_Q + 4] = q
        x[X_TH : X_TH + nj] = rng.uniform(-1, 1, nj)
        ee_body = tip_position(chain, x[X_TH : X_TH + nj])
        want = x[X_P : X_P + 3] + _R(q) @ ee_body
        wrong = x[X_P : X_P + 3] + _R(q).T @ ee_body
        got = np.array(end_effector_world(x, par))
        assert np.allclose(got, want, rtol=0, atol=1e-12), (got, want)
        assert np.linalg.norm(wrong - want) > 0.05  # the test tells R from R^T on this arm


@pytest.mark.parametrize("vehicle", [None, "hexa-3dof", "octo-6dof"])
def test_controller_J_dot_is_the_time_derivative_of_J(vehicle):
    """``rotational_model``'s J_dot against a central difference of its own J(theta) along the
    joint rates: a sign flip (or a dropped term) is off by 2|J_dot|."""
    from aeromanip.control.controller import rotational_model

    cfg = load_vehicle_config(vehicle)
    par = build_params(cfg)
    nj = n_joints(par)
    y = initial_state(cfg, par)
    rng = np.random.default_rng(11)
    ws = np.zeros(WS_FULL)

    def J_at(th: np.ndarray, thd: np.ndarray) -> np.ndarray:
        yy = y.copy()
        yy[X_TH : X_TH + nj] = th
        yy[X_TH + nj : X_TH + 2 * nj] = thd
        return np.array(rotational_model(yy, par, ws)[0])

    for _ in range(4):
        theta = rng.uniform(-1.2, 1.2, nj)
        thd = rng.uniform(-2, 2, nj)
        h = 1e-6
        fd = (J_at(theta + h * thd, thd) - J_at(theta - h * thd, thd)) / (2 * h)
        yy = y.copy()
        yy[X_TH : X_TH + nj] = theta
        yy[X_TH + nj : X_TH + 2 * nj] = thd
        _, Jdot, _ = rotational_model(yy, par, ws)
        Jdot = np.array(Jdot)
        scale = np.abs(fd).max()
        assert scale > 1e-3  # the arm's motion changes the inertia: the test has something to see
        assert np.allclose(Jdot, fd, rtol=0, atol=1e-6 * scale + 1e-9), (Jdot, fd)
        assert np.abs(-Jdot - fd).max() > scale  # a sign flip fails by far
