"""Shared helpers for the controller tests (tests/test_control_*.py).

Everything here is either plumbing (configs, fresh closed-loop setups, constant references) or an
*independent* numpy computation written from the physics (quaternion algebra, the arm's centre
of mass and inertia), so that the tests do not check the code under test against itself.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from aeromanip.config.loader import load_config
from aeromanip.model import layout as L
from aeromanip.sim.run import closed_loop, hold_attitude, run

NO_DRAG = ("drag.linear=0", "drag.angular=0")
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
STOWED_DEG = (-80.0, 164.0)  # paper, Section V


@cache
def cfg_of(*overrides: str):
    """``load_config`` with overrides, cached (configs are frozen)."""
    return load_config(overrides=list(overrides))


def setup_of(controller: str, *overrides: str):
    """A fresh closed loop (plant, controller model, gains, controller state) for ``overrides``."""
    return closed_loop(cfg_of(*overrides), controller)


def total_mass(par: np.ndarray) -> float:
    """Body, links (summed from the packed chain's joint masses) and carried load, kg."""
    from aeromanip.model.chain import CHAIN_HEAD, CHAIN_STRIDE, CJ_MASS

    nj = L.n_joints(par)
    links = sum(par[L.P_CHAIN + CHAIN_HEAD + k * CHAIN_STRIDE + CJ_MASS] for k in range(nj))
    return float(par[L.P_M_HEXA] + links + par[L.P_M_LOAD])


def hover_thrust(par: np.ndarray) -> float:
    """Collective thrust that holds the weight, N."""
    return total_mass(par) * float(par[L.P_G])


def const_ref(p=(0.0, 0.0, 1.0), yaw: float = 0.0):
    """Position/yaw waypoints holding one point from t = 0."""
    return np.array([0.0]), np.array([[p[0], p[1], p[2], yaw]], dtype=float)


def const_arm(theta_rad):
    """Joint waypoints holding ``theta_rad`` from t = 0."""
    th = np.asarray(theta_rad, dtype=float)
    return np.array([0.0]), th.reshape(1, th.size)


def run_attitude(setup, q_d, duration: float, f_tot: float | None = None, log_every: int = 1):
    """Attitude-only run (q_d^o and collective thrust held), arm held at its initial pose."""
    hold_attitude(setup, np.asarray(q_d, dtype=float), hover_thrust(setup.par) if f_tot is None else f_tot)
    ref_t, ref_wp = const_ref()
    nj = L.n_joints(setup.par)
    arm_t, arm_wp = const_arm(setup.x0[L.X_TH : L.X_TH + nj])
    return run(setup, duration, ref_t, ref_wp, arm_t, arm_wp, mode="attitude", log_every=log_every)


def assert_thrust_bounds(tr, par: np.ndarray) -> None:
    """Rotor thrust commands and actual thrusts within [thrust_min, thrust_max] at every sample."""
    lo, hi = par[L.P_F_MIN], par[L.P_F_MAX]
    n = int(par[L.P_N_ROT])
    f_cmd = tr["f_cmd"]
    xf = L.x_rotor(L.n_joints(par))
    f_act = tr["x"][:, xf : xf + n]
    assert np.all(np.isfinite(f_cmd))
    # commands are clipped inside the allocation: exact bounds (1e-12 N for rounding only)
    assert f_cmd.min() >= lo - 1e-12 and f_cmd.max() <= hi + 1e-12, (f_cmd.min(), f_cmd.max())
    # the lagged thrust is a convex combination of bounded commands: also within the bounds
    assert f_act.min() >= lo - 1e-9 and f_act.max() <= hi + 1e-9, (f_act.min(), f_act.max())


# ---------------------------------------------------------------- quaternions (independent numpy)


def qmul(a, b) -> np.ndarray:
    """Hamilton product, scalar first."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ]
    )


def qconj(q) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def axis_angle(axis, angle_rad: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    return np.concatenate([[math.cos(angle_rad / 2)], a * math.sin(angle_rad / 2)])


def qz(yaw: float) -> np.ndarray:
    return axis_angle((0.0, 0.0, 1.0), yaw)


def rotm(q) -> np.ndarray:
    """R(q), body to world (Eq. 2)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def error_angle_deg(q: np.ndarray, q_d) -> np.ndarray:
    """Angle of the rotation between ``q`` (rows) and ``q_d`` (one or rows), shortest way, deg."""
    d = np.abs(np.sum(np.atleast_2d(q) * np.atleast_2d(q_d), axis=1))
    return np.degrees(2.0 * np.arccos(np.clip(d, -1.0, 1.0)))


def rotation_vectors(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle, rad) of each row of ``q`` *as signed*: a row with
    eta < 0 gives an angle beyond pi, which is how unwinding would show."""
    q = np.atleast_2d(q)
    n = np.linalg.norm(q[:, 1:], axis=1)
    ang = 2.0 * np.arctan2(n, q[:, 0])
    return (ang / np.maximum(n, 1e-300))[:, None] * q[:, 1:]


def tilt_deg(q: np.ndarray) -> np.ndarray:
    """Angle between the body z axis and world z, deg (rows of ``q``)."""
    q = np.atleast_2d(q)
    return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1.0, 1.0)))


def roll_deg(q: np.ndarray) -> np.ndarray:
    """Z-Y-X roll angle, deg (rows of ``q``)."""
    q = np.atleast_2d(q)
    w, x, y, z = q.T
    return np.degrees(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))


# ---------------------------------------------------------------- arm mass properties (independent)


def _u(a: float) -> np.ndarray:
    return np.array([0.0, math.cos(a), math.sin(a)])


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def arm_points(cfg, theta):
    """Masses and body-axes positions of link 1 CoM and link 2 CoM (planar 2R kinematics, pivot
    from the config, no load)."""
    l1, l2 = cfg.arm.link1, cfg.arm.link2
    r0 = np.asarray(cfg.arm.pivot, dtype=float)
    t1, t12 = theta[0], theta[0] + theta[1]
    return np.array([l1.mass, l2.mass]), np.array([r0 + l1.com * _u(t1), r0 + l1.length * _u(t1) + l2.com * _u(t12)])


def arm_gravity_torque_level(cfg, theta) -> np.ndarray:
    """tau_arm = sum_i rho_i x (m_i g_body) in level attitude (g_body = -g e3), N m."""
    m, r = arm_points(cfg, theta)
    g = cfg.environment.gravity
    return sum(np.cross(r[i], m[i] * np.array([0.0, 0.0, -g])) for i in range(2))


def inertia_about_oh(cfg, theta) -> np.ndarray:
    """J_tot(theta) about O_h, body axes: J_hexa + each link's rotated central inertia + m (|r|^2 I - r r^T)."""
    J = np.array(cfg.body.inertia, dtype=float)
    m, r = arm_points(cfg, theta)
    angles = (theta[0], theta[0] + theta[1])
    for i, link in enumerate((cfg.arm.link1, cfg.arm.link2)):
        Rx = _rot_x(angles[i])
        J = J + Rx @ np.diag(link.inertia) @ Rx.T + m[i] * (r[i] @ r[i] * np.eye(3) - np.outer(r[i], r[i]))
    return J
