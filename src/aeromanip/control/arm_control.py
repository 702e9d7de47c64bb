"""Arm joint control: quintic joint trajectories through waypoints and computed torque.

Trajectory: waypoints ``(t_k, theta_k)``; between consecutive waypoints a rest-to-rest quintic
``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and acceleration at both ends, so the
reference is C2 across waypoints); before the first waypoint and after the last it holds.

Computed torque on the arm model of the foundation (the body held still, gravity in body axes):
``tau = M(theta) (theta_dd_r + Kd (theta_dot_r - theta_dot) + Kp (theta_r - theta)) +
C(theta, theta_dot) theta_dot + G(theta, R)``, saturated at the joint torque limits. It uses the
controller's model ``mpar`` (with the load if the controller is told of it).
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.model.arm import arm_bias, arm_mass_matrix, arm_position_partials, arm_trig, gravity_in_body
from aeromanip.model.layout import P_G, P_TAU_J_MAX
from aeromanip.quat import rotmat


@kernel
def quintic_blend(tau: float) -> tuple[float, float, float]:
    """``s, ds/dtau, d2s/dtau2`` of the rest-to-rest quintic on ``tau`` in [0, 1]."""
    t2 = tau * tau
    t3 = t2 * tau
    return (
        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * tau + t2),
        60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2),
    )


@kernel
def joint_reference(t: float, wp_t: np.ndarray, wp_theta: np.ndarray, k: int) -> tuple[float, float, float]:
    """Reference ``(theta_k, theta_dot_k, theta_dd_k)`` of joint ``k`` at time ``t`` (s, rad).

    ``wp_t``: increasing waypoint times (s), shape (K,); ``wp_theta``: joint angles (rad),
    shape (K, 2)."""
    n = wp_t.shape[0]
    if t <= wp_t[0]:
        return wp_theta[0, k], 0.0, 0.0
    if t >= wp_t[n - 1]:
        return wp_theta[n - 1, k], 0.0, 0.0
    i = 0
    while t >= wp_t[i + 1]:
        i += 1
    T = wp_t[i + 1] - wp_t[i]
    d = wp_theta[i + 1, k] - wp_theta[i, k]
    s, ds, dds = quintic_blend((t - wp_t[i]) / T)
    return wp_theta[i, k] + d * s, d * ds / T, d * dds / (T * T)


@block
def computed_torque(th, thd, th_r, thd_r, thdd_r, q, mpar: np.ndarray, kp: float, kd: float) -> tuple[float, float]:
    """Computed-torque joint torques (N m), saturated at the joint limits (module docstring)."""
    trig = arm_trig(th)
    m11, m12, m22 = arm_mass_matrix(trig, mpar)
    b0, b1 = arm_bias(trig, thd, gravity_in_body(rotmat(q), mpar[P_G]), mpar, arm_position_partials(trig, mpar))
    v0 = thdd_r[0] + kd * (thd_r[0] - thd[0]) + kp * (th_r[0] - th[0])
    v1 = thdd_r[1] + kd * (thd_r[1] - thd[1]) + kp * (th_r[1] - th[1])
    lim0 = mpar[P_TAU_J_MAX]
    lim1 = mpar[P_TAU_J_MAX + 1]
    return (
        min(lim0, max(-lim0, m11 * v0 + m12 * v1 + b0)),
        min(lim1, max(-lim1, m12 * v0 + m22 * v1 + b1)),
    )
