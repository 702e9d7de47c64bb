"""Arm joint control: quintic joint trajectories through waypoints and computed torque.

Trajectory: waypoints ``(t_k, theta_k)``; between consecutive waypoints a rest-to-rest quintic
``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and acceleration at both ends, so the
reference is C2 across waypoints); before the first waypoint and after the last it holds.

Computed torque on the arm model of the foundation (any chain, model/chain.py; the body held still,
gravity in body axes):
``tau = M(theta) (theta_dd_r + Kd (theta_dot_r - theta_dot) + Kp (theta_r - theta)) +
C(theta, theta_dot) theta_dot + G(theta, R)``, saturated at the joint torque limits. It uses the
controller's model ``mpar`` (with the load if the controller is told of it).
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.model.chain import CHAIN_SIZE, KIN_SIZE, chain_bias, chain_fk, chain_mass_matrix, chain_torque_sat
from aeromanip.model.full_plant import FW_FS, FW_KIN, FW_M, FW_R
from aeromanip.model.layout import P_CHAIN, P_G, P_M_LOAD, X_Q, X_TH, n_joints
from aeromanip.quat import quat, rotmat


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
    shape (K, n_joints)."""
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
def computed_torque(y: np.ndarray, mpar: np.ndarray, tau_j: np.ndarray, ws: np.ndarray) -> None:
    """Computed-torque joint torques (N m), saturated at the joint limits (module docstring), for
    any chain: ``tau = M(theta) v + C(theta, theta_dot) theta_dot + G(theta, R)`` at the
    measurement ``y`` with the commanded joint acceleration ``v``, which ``tau_j`` holds on entry
    (n_joints entries, rad/s^2) and which is replaced by the torques. ``M`` by CRBA and the bias
    by RNEA on the controller's model ``mpar``; ``ws``: scratch ``>= full_plant.WS_FULL``."""
    nj = n_joints(mpar)
    if nj == 0:
        return
    chain = mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE]
    kin = ws[FW_KIN : FW_KIN + KIN_SIZE]
    xthd = X_TH + nj
    chain_fk(chain, y[X_TH:xthd], mpar[P_M_LOAD], kin)
    M = ws[FW_M : FW_M + nj * nj]
    b = ws[FW_R : FW_R + nj]
    chain_mass_matrix(kin, M)
    R = rotmat(quat(y, X_Q))
    g = mpar[P_G]
    chain_bias(kin, y[xthd : xthd + nj], (-g * R[2][0], -g * R[2][1], -g * R[2][2]), ws[FW_FS : FW_FS + 6 * nj], b)
    for i in range(nj):
        s = 0.0
        for k in range(nj):
            s += M[i * nj + k] * tau_j[k]
        b[i] += s
    for i in range(nj):
        tau_j[i] = chain_torque_sat(chain, i, b[i])
