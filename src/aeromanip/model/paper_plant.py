"""The paper's plant (Eq. 5-6, corrected) for any vehicle, as a compiled state-derivative function.

Translational (Eq. 5; p, v of O_h in world axes, the paper's "body frame" wording is wrong):
    ``p_dot = v``
    ``m_tot v_dot = -m_tot g e3 + R(q) F_body - c_v (v - v_wind) + F_ext``
with the rotors' body force ``F_body = B[0:3] f`` (``(0, 0, f_tot)`` for rotors along +z_b; a
tilted rotor's lateral force acts).

Rotational (Eq. 6, with the corrected Eq. 8 and Eq. 11-12 for any arm, model/chain.py):
    ``q_dot = 1/2 Q(q) omega``
    ``J_tot(theta) omega_dot + J_dot omega = -omega x J_tot omega + tau + tau_arm - c_w omega + tau_ext``
with ``J_tot = J_h + chain_inertia``, ``tau_arm = m_arm zeta x g_body`` and ``J_dot omega`` by the
subtree formula (general-core.md).

Arm (the chain on a body that is treated as fixed, gravity in body axes):
    ``M(theta) theta_dd + C(theta, theta_dot) theta_dot + G(theta, R) = sat(tau_joint)``
with ``M`` by CRBA and the bias by RNEA (model/chain.py), solved by Cholesky (n x n, SPD; 1 x 1 and 2 x 2 directly).

Rotors: ``f_dot = (sat(f_cmd) - f) / T_rot``, or ``f = sat(f_cmd)`` when ``T_rot = 0``.

This model treats the arm as a quasi-static mass distribution: it omits the links' momentum
relative to the body and the coupling of the composite centre of mass to the body's acceleration
(model-notes.md). That is the paper's model, which its controller is designed on.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import entry, kernel
from aeromanip.model.chain import (
    CHAIN_HEAD,
    CHAIN_SIZE,
    CHAIN_STRIDE,
    CJ_MASS,
    CJ_TAU,
    KIN_SIZE,
    PLANAR_REC_SIZE,
    chain_paper_terms,
    chain_planar_axis_at,
    planar_plant_terms_at,
)
from aeromanip.model.layout import (
    D_FORCE,
    D_TORQUE,
    D_WIND,
    MAX_JOINTS,
    N_DIST,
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
from aeromanip.model.linalg import cholesky_solve, cross, mat_add, mat_from_array, matvec, solve2, solve3, vec3
from aeromanip.model.rotors import acting_wrench
from aeromanip.quat import quat, quat_derivative, rotmat

__all__ = ["D_FORCE", "D_TORQUE", "D_WIND", "N_DIST", "WS_PAPER", "arm_mass", "joint_torque_sat", "paper_derivative"]

# scratch ``ws`` of the paper plant: the chain's kinematics (or the planar pass's records), the arm's
# M (n x n), RNEA forces, bias
PW_KIN = 0
PW_M = PW_KIN + max(KIN_SIZE, PLANAR_REC_SIZE)
PW_FS = PW_M + MAX_JOINTS * MAX_JOINTS
PW_B = PW_FS + 6 * MAX_JOINTS
WS_PAPER = PW_B + MAX_JOINTS


@kernel
def arm_mass(par: np.ndarray) -> float:
    """``m_arm = sum_k m_k + m_load`` (links, then the load while carried), kg."""
    return arm_mass_n(par, n_joints(par))


@kernel
def arm_mass_n(par: np.ndarray, n: int) -> float:
    """:func:`arm_mass` with the joint count ``n`` given (a constant where the caller knows it)."""
    m = 0.0
    for k in range(n):
        m += par[P_CHAIN + CHAIN_HEAD + k * CHAIN_STRIDE + CJ_MASS]
    return m + par[P_M_LOAD]


@kernel
def joint_torque_sat(tau: float, k: int, par: np.ndarray) -> float:
    """Joint torque limit ``|tau_k| <= tau_max_k`` (N m), from the packed chain (read in place, as
    :func:`~aeromanip.model.chain.chain_torque_sat`)."""
    lim = par[P_CHAIN + CHAIN_HEAD + k * CHAIN_STRIDE + CJ_TAU]
    return min(lim, max(-lim, tau))


@kernel
def gravity_in_body(R, g: float):
    """``g_body = R^T (-g e3)``, gravity in body axes, m/s^2."""
    return (-g * R[2][0], -g * R[2][1], -g * R[2][2])


@entry
def paper_derivative(
    x: np.ndarray,
    f_cmd: np.ndarray,
    tau_j: np.ndarray,
    dist: np.ndarray,
    par: np.ndarray,
    dx: np.ndarray,
    ws: np.ndarray,
) -> None:
    """State derivative ``dx = f(x, u)`` of the paper plant (Eq. 5-6 corrected), see module doc.

    ``x``: state (layout.py); ``f_cmd``: commanded rotor thrusts, N; ``tau_j``: commanded joint
    torques (n_joints), N m; ``dist``: external force (world, N), torque (body, N m) and wind
    (world, m/s) at ``D_FORCE``, ``D_TORQUE``, ``D_WIND``; ``par``: parameter vector; ``dx``:
    output; ``ws``: scratch of length ``>= WS_PAPER``.
    """
    paper_derivative_body(1, chain_planar_axis_at(par, P_CHAIN) == 0, x, f_cmd, tau_j, dist, par, dx, ws)


@entry
def paper_derivative_planar(
    x: np.ndarray,
    f_cmd: np.ndarray,
    tau_j: np.ndarray,
    dist: np.ndarray,
    par: np.ndarray,
    dx: np.ndarray,
    ws: np.ndarray,
) -> None:
    """:func:`paper_derivative` for an arm planar about ``e_x`` (the paper's) only, NaN for any
    other: the general chain pass is not compiled into it (a shorter cold start)."""
    paper_derivative_body(0, chain_planar_axis_at(par, P_CHAIN) == 0, x, f_cmd, tau_j, dist, par, dx, ws)


@kernel
def paper_derivative_body(general: int, planar: bool, x, f_cmd, tau_j, dist, par, dx, ws) -> None:
    """:func:`paper_derivative`'s body, inlined where it is used (the RK4 step inlines it once, in
    its loop over the stages); ``general`` (a constant where inlined): 1 for any arm, 0 for the
    planar fast path only (NaN for another arm); ``planar``: ``chain_planar_axis_at(par, P_CHAIN)
    == 0``, which depends on ``par`` alone (the RK4 step finds it once, not once per stage).

    The planar pass reads the state, the packed chain in ``par`` and the scratch in place at their
    offsets (no numba slices: each built an array struct, about 10 per evaluation); only the
    general chain pass, a separate compiled function, takes slices."""
    nj = n_joints(par)
    xthd = X_TH + nj
    q = quat(x, X_Q)
    w = vec3(x, X_W)
    g = par[P_G]
    R = rotmat(q)
    gb = gravity_in_body(R, g)
    # one pass over the chain: J_tot - J_h, m_arm zeta, J_dot omega, and the arm's M and C thd + G
    if planar and nj == 2:  # the paper arm: a constant joint count, so the passes are unrolled
        J_arm, h_arm, jdw = planar_plant_terms_at(par, P_CHAIN, 2, x, X_TH, x, X_TH + 2, w, gb, par[P_M_LOAD],
                                                  ws, PW_KIN, ws, PW_M, ws, PW_B)
        m_tot = par[P_M_HEXA] + arm_mass_n(par, 2)
    elif planar:
        J_arm, h_arm, jdw = planar_plant_terms_at(par, P_CHAIN, nj, x, X_TH, x, xthd, w, gb, par[P_M_LOAD],
                                                  ws, PW_KIN, ws, PW_M, ws, PW_B)
        m_tot = par[P_M_HEXA] + arm_mass_n(par, nj)
    elif general == 1:
        J_arm, h_arm, jdw = chain_paper_terms(par[P_CHAIN : P_CHAIN + CHAIN_SIZE], x[X_TH:xthd],
                                              x[xthd : xthd + nj], w, gb, par[P_M_LOAD], ws[PW_KIN:PW_M],
                                              ws[PW_M : PW_M + nj * nj], ws[PW_B : PW_B + nj],
                                              ws[PW_FS : PW_FS + 6 * nj])
        m_tot = par[P_M_HEXA] + arm_mass_n(par, nj)
    else:  # the planar-only plant handed another arm
        nan3 = (np.nan, np.nan, np.nan)
        J_arm, h_arm, jdw = (nan3, nan3, nan3), nan3, nan3
        m_tot = par[P_M_HEXA] + arm_mass_n(par, nj)

    F, tau = acting_wrench(x, f_cmd, par, X_TH + 2 * nj, dx)  # rotor lag state or saturated command

    # Eq. 5: translational dynamics of O_h, world axes
    RF = matvec(R, F)
    cv = par[P_DRAG_LIN]
    for k in range(3):
        dx[X_P + k] = x[X_V + k]
        dx[X_V + k] = (RF[k] - cv * (x[X_V + k] - dist[D_WIND + k]) + dist[D_FORCE + k]) / m_tot
    dx[X_V + 2] -= g

    # Eq. 6: rotational dynamics with J_tot(theta) and J_dot
    qd = quat_derivative(q, w)
    for k in range(4):
        dx[X_Q + k] = qd[k]
    J = mat_add(mat_from_array(par, P_J_HEXA), J_arm)
    tau_arm = cross(h_arm, gb)  # Eq. 8 (corrected): m_arm zeta x g_body
    gyro = cross(w, matvec(J, w))
    cw = par[P_DRAG_ROT]
    rhs = (
        tau[0] + tau_arm[0] - cw * w[0] + dist[D_TORQUE] - gyro[0] - jdw[0],
        tau[1] + tau_arm[1] - cw * w[1] + dist[D_TORQUE + 1] - gyro[1] - jdw[1],
        tau[2] + tau_arm[2] - cw * w[2] + dist[D_TORQUE + 2] - gyro[2] - jdw[2],
    )
    wdot = solve3(J, rhs)
    for k in range(3):
        dx[X_W + k] = wdot[k]

    # arm joints on the body, gravity in body axes: M theta_dd = sat(tau) - (C thd + G), M at
    # ws[PW_M:] (row-major nj x nj) and C thd + G at ws[PW_B:]
    for k in range(nj):
        dx[X_TH + k] = x[xthd + k]
        ws[PW_B + k] = joint_torque_sat(tau_j[k], k, par) - ws[PW_B + k]
    if nj == 2:  # the paper arm: the 2 x 2 SPD system directly (no square roots)
        a0, a1 = solve2(ws[PW_M], ws[PW_M + 1], ws[PW_M + 2], ws[PW_M + 3], ws[PW_B], ws[PW_B + 1])
        dx[xthd] = a0
        dx[xthd + 1] = a1
    elif nj == 1:
        dx[xthd] = ws[PW_B] / ws[PW_M]
    elif nj > 2:
        b = ws[PW_B : PW_B + nj]
        cholesky_solve(ws[PW_M : PW_M + nj * nj], b, nj)
        for k in range(nj):
            dx[xthd + k] = b[k]
