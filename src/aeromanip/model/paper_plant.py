"""The paper's plant (Eq. 5-6, corrected) as a compiled state-derivative function.

Translational (Eq. 5; p, v of O_h in world axes, the paper's "body frame" wording is wrong):
    ``p_dot = v``
    ``m_tot v_dot = -m_tot g e3 + R(q) [0, 0, f_tot] - c_v (v - v_wind) + F_ext``

Rotational (Eq. 6, with the corrected Eq. 8 and Eq. 11-12):
    ``q_dot = 1/2 Q(q) omega``
    ``J_tot(theta) omega_dot + J_dot omega = -omega x J_tot omega + tau + tau_arm - c_w omega + tau_ext``

Arm (the 2-link arm on a body that is treated as fixed, gravity in body axes):
    ``M(theta) theta_dd + C(theta, theta_dot) theta_dot + G(theta, R) = sat(tau_joint)``

Rotors: ``f_dot = (sat(f_cmd) - f) / T_rot``, or ``f = sat(f_cmd)`` when ``T_rot = 0``.

This model treats the arm as a quasi-static mass distribution: it omits the links' momentum
relative to the body and the coupling of the composite centre of mass to the body's acceleration
(model-notes.md). That is the paper's model, which its controller is designed on.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import entry, kernel
from aeromanip.model.arm import (
    arm_bias,
    arm_com,
    arm_gravity_torque,
    arm_mass,
    arm_mass_matrix,
    arm_position_partials,
    arm_positions,
    arm_trig,
    gravity_in_body,
    inertia_rate_times,
    inertia_total,
)
from aeromanip.model.layout import (
    P_DRAG_LIN,
    P_DRAG_ROT,
    P_G,
    P_M_HEXA,
    P_TAU_J_MAX,
    X_F,
    X_P,
    X_Q,
    X_TH,
    X_THD,
    X_V,
    X_W,
)
from aeromanip.model.linalg import cross, matvec, solve2, solve3, vec3
from aeromanip.model.rotors import acting_wrench
from aeromanip.quat import quat, quat_derivative, rotmat

# Layout of the disturbance input ``dist`` (length N_DIST).
D_FORCE = 0  # external force on O_h, world axes, N
D_TORQUE = 3  # external torque, body axes, N m
D_WIND = 6  # air velocity, world axes, m/s
N_DIST = 9


@kernel
def joint_torque_sat(tau: float, k: int, par: np.ndarray) -> float:
    """Joint torque limit ``|tau_k| <= tau_max_k`` (N m)."""
    lim = par[P_TAU_J_MAX + k]
    return min(lim, max(-lim, tau))


@entry
def paper_derivative(
    x: np.ndarray, f_cmd: np.ndarray, tau_j: np.ndarray, dist: np.ndarray, par: np.ndarray, dx: np.ndarray
) -> None:
    """State derivative ``dx = f(x, u)`` of the paper plant (Eq. 5-6 corrected), see module doc.

    ``x``: state (layout.py); ``f_cmd``: commanded rotor thrusts, N; ``tau_j``: commanded joint
    torques, N m; ``dist``: external force (world, N), torque (body, N m) and wind (world, m/s)
    at ``D_FORCE``, ``D_TORQUE``, ``D_WIND``; ``par``: parameter vector; ``dx``: output.
    """
    q = quat(x, X_Q)
    w = vec3(x, X_W)
    th = (x[X_TH], x[X_TH + 1])
    thd = (x[X_THD], x[X_THD + 1])
    g = par[P_G]
    R = rotmat(q)
    trig = arm_trig(th)
    rho = arm_positions(trig, par)
    drho = arm_position_partials(trig, par)
    m_t = arm_mass(par)
    m_tot = par[P_M_HEXA] + m_t

    f_tot, tau = acting_wrench(x, f_cmd, par, X_F, dx)  # rotor lag state or saturated command

    # Eq. 5: translational dynamics of O_h, world axes
    cv = par[P_DRAG_LIN]
    for k in range(3):
        dx[X_P + k] = x[X_V + k]
        dx[X_V + k] = (R[k][2] * f_tot - cv * (x[X_V + k] - dist[D_WIND + k]) + dist[D_FORCE + k]) / m_tot
    dx[X_V + 2] -= g

    # Eq. 6: rotational dynamics with J_tot(theta) and J_dot
    qd = quat_derivative(q, w)
    for k in range(4):
        dx[X_Q + k] = qd[k]
    J = inertia_total(trig, par, rho)
    tau_arm = arm_gravity_torque(R, arm_com(par, rho), m_t, g)
    gyro = cross(w, matvec(J, w))
    jdw = inertia_rate_times(trig, par, rho, drho, thd, w)
    cw = par[P_DRAG_ROT]
    rhs = (
        tau[0] + tau_arm[0] - cw * w[0] + dist[D_TORQUE] - gyro[0] - jdw[0],
        tau[1] + tau_arm[1] - cw * w[1] + dist[D_TORQUE + 1] - gyro[1] - jdw[1],
        tau[2] + tau_arm[2] - cw * w[2] + dist[D_TORQUE + 2] - gyro[2] - jdw[2],
    )
    wdot = solve3(J, rhs)
    for k in range(3):
        dx[X_W + k] = wdot[k]

    # arm joints on the body, gravity in body axes
    b0, b1 = arm_bias(trig, thd, gravity_in_body(R, g), par, drho)
    m11, m12, m22 = arm_mass_matrix(trig, par)
    a0, a1 = solve2(
        m11, m12, m12, m22, joint_torque_sat(tau_j[0], 0, par) - b0, joint_torque_sat(tau_j[1], 1, par) - b1
    )
    dx[X_TH] = thd[0]
    dx[X_TH + 1] = thd[1]
    dx[X_THD] = a0
    dx[X_THD + 1] = a1
