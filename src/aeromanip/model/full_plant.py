"""The exact floating-base plant: the body, the arm's links and the carried load as one multibody tree.

The paper's plant (Eq. 5-6) treats the arm as a quasi-static mass distribution. This one does not:
the links' momentum relative to the body and the coupling of every mass with the body's
acceleration are in, and the arm's joint motion results from the joint torques acting on a
moving, rotating base.

Generalised velocity ``nu = [u, omega, theta_dot]`` (``6 + n``): ``u = R^T v`` the velocity of
O_h in body axes, ``omega`` the body rate, ``theta_dot`` the joint rates. ``M nu_dot = Q - h``
with ``M`` by CRBA over body and links and the bias by RNEA (velocity products, gravity on every
mass in body axes), both from :func:`aeromanip.model.chain.chain_floating_assemble`; ``Q`` has the
applied loads on the body at O_h (rotor wrench ``B f``, drag, external) and the limited joint
torques. ``M`` (SPD) is solved by Cholesky in the scratch array. Then
``v_dot = R (u_dot + omega x u)``.

Its blocks are the paper's quantities: ``M_ww = J_tot(theta)``, ``M_uu = m_tot I``,
``M_uw = -m_arm [zeta x]`` and ``M_thth`` the arm's fixed-base mass matrix, which the tests check.
Drag, wind, rotor lag and limits are those of the paper plant.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import block, entry
from aeromanip.model.chain import CHAIN_SIZE, KIN_SIZE, chain_fk, chain_floating_assemble, solve_spd
from aeromanip.model.layout import (
    D_FORCE,
    D_TORQUE,
    D_WIND,
    MAX_JOINTS,
    P_CHAIN,
    P_DRAG_LIN,
    P_DRAG_ROT,
    P_G,
    P_J_HEXA,
    P_M_HEXA,
    P_M_LOAD,
    X_P,
    X_Q,
    X_TH,
    X_V,
    X_W,
    n_joints,
)
from aeromanip.model.linalg import add, cross, mat_from_array, vec3
from aeromanip.model.paper_plant import joint_torque_sat
from aeromanip.model.rotors import acting_wrench
from aeromanip.quat import quat, quat_derivative, rotate, rotate_inv

N_GEN_MAX = 6 + MAX_JOINTS  # generalised velocity: u (3), omega (3), theta_dot (n)
# scratch ``ws``: the chain's kinematics, M ((6 + n)^2, leading dimension 6 + n), r (6 + n),
# the RNEA subtree forces (6 n) and the limited joint torques (n)
FW_KIN = 0
FW_M = FW_KIN + KIN_SIZE
FW_R = FW_M + N_GEN_MAX * N_GEN_MAX
FW_FS = FW_R + N_GEN_MAX
FW_TAU = FW_FS + 6 * MAX_JOINTS
WS_FULL = FW_TAU + MAX_JOINTS


def n_gen(n_joints: int) -> int:
    """Length of the generalised velocity for ``n_joints`` joints."""
    return 6 + n_joints


@block
def assemble(x, f_body, tau_rot, tau_j, dist, par, ws) -> None:
    """Mass matrix ``M`` (row-major ``(6 + n)^2`` at ``ws[FW_M:]``) and right-hand side
    ``r = Q - h`` (at ``ws[FW_R:]``) at state ``x`` for the rotor force ``f_body`` (N) and torque
    ``tau_rot`` (N m), body axes; also fills the chain kinematics at ``ws[FW_KIN:]``."""
    nj = n_joints(par)
    N = 6 + nj
    q = quat(x, X_Q)
    w = vec3(x, X_W)
    v = vec3(x, X_V)
    u = rotate_inv(q, v)
    gb = rotate_inv(q, (0.0, 0.0, -par[P_G]))
    kin = ws[FW_KIN : FW_KIN + KIN_SIZE]
    chain_fk(par[P_CHAIN : P_CHAIN + CHAIN_SIZE], x[X_TH : X_TH + nj], par[P_M_LOAD], kin)
    # loads on the body at O_h: thrust, drag (on the whole vehicle, as in the paper plant), external
    cv = par[P_DRAG_LIN]
    fw = (
        -cv * (v[0] - dist[D_WIND]) + dist[D_FORCE],
        -cv * (v[1] - dist[D_WIND + 1]) + dist[D_FORCE + 1],
        -cv * (v[2] - dist[D_WIND + 2]) + dist[D_FORCE + 2],
    )
    fb = add(rotate_inv(q, fw), (f_body[0], f_body[1], f_body[2]))
    cw = par[P_DRAG_ROT]
    tb = (
        tau_rot[0] - cw * w[0] + dist[D_TORQUE],
        tau_rot[1] - cw * w[1] + dist[D_TORQUE + 1],
        tau_rot[2] - cw * w[2] + dist[D_TORQUE + 2],
    )
    tj = ws[FW_TAU : FW_TAU + nj]
    for k in range(nj):
        tj[k] = joint_torque_sat(tau_j[k], k, par)
    chain_floating_assemble(
        kin,
        par[P_M_HEXA],
        mat_from_array(par, P_J_HEXA),
        u,
        w,
        x[X_TH + nj : X_TH + 2 * nj],
        gb,
        fb,
        tb,
        tj,
        ws[FW_FS : FW_FS + 6 * nj],
        ws[FW_M : FW_M + N * N],
        ws[FW_R : FW_R + N],
    )


@entry
def full_derivative(
    x: np.ndarray,
    f_cmd: np.ndarray,
    tau_j: np.ndarray,
    dist: np.ndarray,
    par: np.ndarray,
    dx: np.ndarray,
    ws: np.ndarray,
) -> None:
    """State derivative of the exact multibody plant (module doc); same state, inputs and
    disturbances as :func:`aeromanip.model.paper_plant.paper_derivative`, scratch ``ws`` of
    length ``>= WS_FULL``."""
    nj = n_joints(par)
    N = 6 + nj
    q = quat(x, X_Q)
    w = vec3(x, X_W)
    F, tau = acting_wrench(x, f_cmd, par, X_TH + 2 * nj, dx)  # rotor lag state or saturated command
    assemble(x, F, tau, tau_j, dist, par, ws)
    r = ws[FW_R : FW_R + N]
    solve_spd(ws[FW_M : FW_M + N * N], r, N)
    u = rotate_inv(q, vec3(x, X_V))
    a = rotate(q, add((r[0], r[1], r[2]), cross(w, u)))
    qd = quat_derivative(q, w)
    for k in range(3):
        dx[X_P + k] = x[X_V + k]
        dx[X_V + k] = a[k]
        dx[X_W + k] = r[3 + k]
    for k in range(4):
        dx[X_Q + k] = qd[k]
    for k in range(nj):
        dx[X_TH + k] = x[X_TH + nj + k]
        dx[X_TH + nj + k] = r[6 + k]
