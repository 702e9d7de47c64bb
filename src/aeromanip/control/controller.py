"""The controller as the simulation loop calls it: position, attitude and arm updates.

Each update reads a measurement ``y`` in the plant's state layout (position, velocity,
attitude, rate, joint angles and rates; a simulation may add sensor noise to it), the
controller's model ``mpar``, its gains ``cpar`` and its state ``cst`` (layout.py). The loop calls
:func:`position_update` every ``C_DT_POS`` and :func:`attitude_update` and :func:`arm_update`
every ``C_DT_ATT``; outputs are held between updates (zero-order hold).

Initialisation is consistent: the first attitude update starts both command filters at their
inputs (``omega_c = omega_c^o``, ``omega_c_dot = 0``, ``q_d = q_d^o``, ``omega_d = 0``), so that
no filter transient is injected at start-up.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import block, entry, kernel
from aeromanip.control.arm_control import computed_torque, joint_reference
from aeromanip.control.attitude import (
    attitude_error,
    backstepping_torque,
    error_rate,
    pd_torque,
    virtual_rate,
    virtual_rate_derivative,
)
from aeromanip.control.filters import quat_filter_step, rate_filter_step
from aeromanip.control.layout import (
    C_DT_ATT,
    C_DT_POS,
    C_K1,
    C_K2,
    C_KD_ARM,
    C_KD_ATT,
    C_KIND,
    C_KP_ARM,
    C_KP_ATT,
    C_PHI_RATE,
    C_USE_JDOT,
    C_USE_QUAT_FILTER,
    C_USE_RATE_FILTER,
    C_USE_TAU_ARM_FF,
    C_WN_QUAT,
    C_XI_QUAT,
    KIND_BACKSTEPPING_FF,
    KIND_PD,
    S_FTOT,
    S_INIT,
    S_QD,
    S_QD_RAW,
    S_THDD_REF,
    S_WC,
    S_WC_DOT,
    S_WD,
    S_WD_DOT,
)
from aeromanip.control.position import position_control
from aeromanip.model.arm import (
    arm_com,
    arm_gravity_torque,
    arm_mass,
    arm_position_partials,
    arm_positions,
    arm_trig,
    inertia_partials,
    inertia_rate,
    inertia_total,
)
from aeromanip.model.full_plant import N_GEN, assemble
from aeromanip.model.layout import N_DIST, P_DRAG_ROT, P_G, P_M_HEXA, X_P, X_Q, X_TH, X_THD, X_V, X_W
from aeromanip.model.linalg import cross, mat_from_array, matvec, solve3, vec3
from aeromanip.model.rotors import allocate
from aeromanip.quat import quat, rotmat
from aeromanip.sim.layout import R_ACCELERATION, R_POSITION, R_VELOCITY, R_YAW

_ZERO_DIST = np.zeros(N_DIST)


def make_controller_state() -> np.ndarray:
    """A fresh controller state (filters are initialised by the first attitude update)."""
    from aeromanip.control.layout import N_CST

    return np.zeros(N_CST)


@block
def position_update(y: np.ndarray, ref: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray) -> None:
    """Position loop update (Eq. 13-18 corrected); holds ``f_tot`` and ``q_d^o`` in ``cst``.

    ``ref``: ``[p_ref (3), v_ref (3), a_ref (3), yaw_ref]`` in world axes (m, m/s, m/s^2, rad)."""
    m_tot = mpar[P_M_HEXA] + arm_mass(mpar)
    f_tot, qd_raw = position_control(
        vec3(y, X_P),
        vec3(y, X_V),
        vec3(ref, R_POSITION),
        vec3(ref, R_VELOCITY),
        vec3(ref, R_ACCELERATION),
        ref[R_YAW],
        quat(y, X_Q),
        m_tot,
        mpar[P_G],
        cpar,
        cst,
        cpar[C_DT_POS],
    )
    cst[S_FTOT] = f_tot
    for k in range(4):
        cst[S_QD_RAW + k] = qd_raw[k]


@kernel
def _desired_attitude(cpar: np.ndarray, cst: np.ndarray):
    """The filtered ``(q_d, omega_d, omega_d_dot)`` for this update; advances the Eq. 39 filter."""
    qd_raw = quat(cst, S_QD_RAW)
    if cpar[C_USE_QUAT_FILTER] == 0.0:
        return qd_raw, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if cst[S_INIT] == 0.0:
        for k in range(4):
            cst[S_QD + k] = qd_raw[k]
        for k in range(3):
            cst[S_WD + k] = 0.0
            cst[S_WD_DOT + k] = 0.0
    qd = quat(cst, S_QD)
    wd = vec3(cst, S_WD)
    wd_dot = vec3(cst, S_WD_DOT)
    qn, wn, wdn = quat_filter_step(qd, wd, qd_raw, cpar[C_WN_QUAT], cpar[C_XI_QUAT], cpar[C_DT_ATT])
    for k in range(4):
        cst[S_QD + k] = qn[k]
    for k in range(3):
        cst[S_WD + k] = wn[k]
        cst[S_WD_DOT + k] = wdn[k]
    return qd, wd, wd_dot


@block
def rotational_model(y: np.ndarray, mpar: np.ndarray):
    """The controller's model of the paper's rotational dynamics at the measurement ``y``:
    ``(J_tot, J_dot, tau_arm)`` (Eq. 6, 8, 11-12 corrected), from its parameters ``mpar``."""
    trig = arm_trig((y[X_TH], y[X_TH + 1]))
    rho = arm_positions(trig, mpar)
    J = inertia_total(trig, mpar, rho)
    Jdot = inertia_rate(inertia_partials(trig, mpar, rho, arm_position_partials(trig, mpar)), (y[X_THD], y[X_THD + 1]))
    tau_arm = arm_gravity_torque(rotmat(quat(y, X_Q)), arm_com(mpar, rho), arm_mass(mpar), mpar[P_G])
    return J, Jdot, tau_arm


@block
def arm_reaction_feedforward(y: np.ndarray, mpar: np.ndarray, cst: np.ndarray, ws: np.ndarray, tau_law):
    """The torque that makes the exact multibody body respond as the paper's model would to ``tau_law``.

    The backstepping law is designed on Eq. 6, ``J omega_dot = tau + P`` with
    ``P = tau_arm - J_dot omega - omega x J omega - c_w omega``. The exact body rows
    (model/full_plant.py) are ``J omega_dot + M_wu u_dot + M_wth theta_dd = tau + r_w`` and
    ``m_tot u_dot + M_uw omega_dot + M_uth theta_dd = r_u``: the links' relative momentum and
    the coupling of every mass with the body's acceleration. Eliminating ``u_dot`` gives
    ``J_eff omega_dot = tau + r_w'`` with ``J_eff = J - M_wu M_uw / m_tot`` and
    ``r_w' = r_w - M_wu (r_u - M_uth theta_dd) / m_tot - M_wth theta_dd``. With the arm's
    *reference* joint acceleration for ``theta_dd``, the torque
    ``tau = J_eff J^-1 (tau_law + P) - r_w'`` gives the exact body the angular acceleration the
    law intended. Returns that torque (body axes, N m). ``ws``: scratch >= full_plant.WS_FULL."""
    n = N_GEN
    M = ws[0 : n * n]
    r = ws[n * n : n * n + n]
    assemble(y, cst[S_FTOT], (0.0, 0.0, 0.0), (0.0, 0.0), _ZERO_DIST, mpar, M, r)
    a0 = cst[S_THDD_REF]
    a1 = cst[S_THDD_REF + 1]
    m_tot = M[0]
    # translational rows without the omega_dot part: (r_u - M_uth theta_dd) / m_tot
    b = (
        (r[0] - M[6] * a0 - M[7] * a1) / m_tot,
        (r[1] - M[n + 6] * a0 - M[n + 7] * a1) / m_tot,
        (r[2] - M[2 * n + 6] * a0 - M[2 * n + 7] * a1) / m_tot,
    )
    w = vec3(y, X_W)
    J, Jdot, tau_arm = rotational_model(y, mpar)
    jdw = matvec(Jdot, w)
    gyro = cross(w, matvec(J, w))
    cw = mpar[P_DRAG_ROT]
    wdot = solve3(
        J,
        (
            tau_law[0] + tau_arm[0] - jdw[0] - gyro[0] - cw * w[0],
            tau_law[1] + tau_arm[1] - jdw[1] - gyro[1] - cw * w[1],
            tau_law[2] + tau_arm[2] - jdw[2] - gyro[2] - cw * w[2],
        ),
    )
    return (
        _ff_row(0, M, r, b, a0, a1, wdot, m_tot),
        _ff_row(1, M, r, b, a0, a1, wdot, m_tot),
        _ff_row(2, M, r, b, a0, a1, wdot, m_tot),
    )


@kernel
def _ff_row(i: int, M, r, b, a0: float, a1: float, wdot, m_tot: float) -> float:
    """Row ``i`` of ``J_eff omega_dot - r_w'`` (see :func:`arm_reaction_feedforward`)."""
    n = N_GEN
    row = (3 + i) * n
    acc = -r[3 + i] + M[row + 6] * a0 + M[row + 7] * a1
    for k in range(3):
        mwu = M[row + k]
        acc += mwu * b[k]
        # J_eff = J - M_wu M_uw / m_tot, applied to omega_dot
        jeff = M[row + 3 + k]
        for j in range(3):
            jeff -= M[row + j] * M[j * n + 3 + k] / m_tot
        acc += jeff * wdot[k]
    return acc


@block
def attitude_torque(y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, ws: np.ndarray):
    """The attitude law's torque (body axes, N m) for the measurement ``y``; advances filters.
    ``ws``: scratch of length >= full_plant.WS_FULL (used by ``backstepping-ff``)."""
    q = quat(y, X_Q)
    w = vec3(y, X_W)
    qd, wd, wd_dot = _desired_attitude(cpar, cst)
    qe = attitude_error(q, qd)
    kind = int(cpar[C_KIND])
    if kind == KIND_PD:
        cst[S_INIT] = 1.0
        return pd_torque(qe, error_rate(qe, w, wd), mat_from_array(cpar, C_KP_ATT), mat_from_array(cpar, C_KD_ATT))
    k1 = vec3(cpar, C_K1)
    wco = virtual_rate(qe, wd, k1)
    if cpar[C_USE_RATE_FILTER] == 0.0:
        # the law of Section IV-B without the command filter: omega_c_dot in closed form
        wc = wco
        wc_dot = virtual_rate_derivative(qe, w, wd, wd_dot, k1)
    else:
        if cst[S_INIT] == 0.0:
            for k in range(3):
                cst[S_WC + k] = wco[k]
                cst[S_WC_DOT + k] = 0.0
        wc = vec3(cst, S_WC)
        wc_dot = vec3(cst, S_WC_DOT)
        phi = (cpar[C_PHI_RATE], cpar[C_PHI_RATE + 1], cpar[C_PHI_RATE + 2], cpar[C_PHI_RATE + 3])
        for k in range(3):
            x1, x2 = rate_filter_step(cst[S_WC + k], cst[S_WC_DOT + k], wco[k], phi)
            cst[S_WC + k] = x1
            cst[S_WC_DOT + k] = x2
    cst[S_INIT] = 1.0
    J, Jdot, tau_arm = rotational_model(y, mpar)
    tau = backstepping_torque(
        qe, w, wc, wc_dot, J, Jdot, tau_arm, vec3(cpar, C_K2), cpar[C_USE_JDOT] != 0.0, cpar[C_USE_TAU_ARM_FF] != 0.0
    )
    if kind == KIND_BACKSTEPPING_FF:
        return arm_reaction_feedforward(y, mpar, cst, ws, tau)
    return tau


@block
def attitude_update(
    y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, wrench: np.ndarray, f_cmd: np.ndarray,
    tmp: np.ndarray,
) -> int:
    """Attitude update: torque from the selected law, then the bounded allocation (shared by
    both laws) of ``[f_tot, tau]`` to rotor thrust commands ``f_cmd`` (N). ``wrench`` (4) and
    ``tmp`` (``>= max(2 n_rotors, WS_FULL)``) are scratch. Returns the allocation's saturation flags."""
    tau = attitude_torque(y, mpar, cpar, cst, tmp)
    wrench[0] = cst[S_FTOT]
    wrench[1] = tau[0]
    wrench[2] = tau[1]
    wrench[3] = tau[2]
    return allocate(wrench, mpar, f_cmd, tmp)


@block
def arm_update(
    t: float, y: np.ndarray, wp_t: np.ndarray, wp_theta: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray
) -> tuple[float, float]:
    """Computed-torque arm update toward the quintic reference through the waypoints, N m; keeps
    the reference joint acceleration in ``cst`` (for the arm feed-forward of the attitude law)."""
    r0, rd0, rdd0 = joint_reference(t, wp_t, wp_theta, 0)
    r1, rd1, rdd1 = joint_reference(t, wp_t, wp_theta, 1)
    cst[S_THDD_REF] = rdd0
    cst[S_THDD_REF + 1] = rdd1
    return computed_torque(
        (y[X_TH], y[X_TH + 1]),
        (y[X_THD], y[X_THD + 1]),
        (r0, r1),
        (rd0, rd1),
        (rdd0, rdd1),
        quat(y, X_Q),
        mpar,
        cpar[C_KP_ARM],
        cpar[C_KD_ARM],
    )


@entry
def full_update(
    t: float, y, ref, wp_t, wp_theta, mpar, cpar, cst, wrench, f_cmd, tmp, tau_j
) -> int:
    """Position + attitude + arm + allocation in one call (what one 1 kHz tick costs at most)."""
    position_update(y, ref, mpar, cpar, cst)
    a, b = arm_update(t, y, wp_t, wp_theta, mpar, cpar, cst)
    flags = attitude_update(y, mpar, cpar, cst, wrench, f_cmd, tmp)
    tau_j[0] = a
    tau_j[1] = b
    return flags

