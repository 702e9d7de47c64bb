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
from aeromanip.control.adaptive import adaptive_arm_torque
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
    C_BODY_MASS_NOM,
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
    KIND_BACKSTEPPING_ADAPTIVE,
    KIND_BACKSTEPPING_FF,
    KIND_PD,
    KIND_PD_FF,
    R_ACCELERATION,
    R_POSITION,
    R_VELOCITY,
    R_YAW,
    S_BODY_MASS_EST,
    S_FTOT,
    S_INIT,
    S_LINK_EST,
    S_LOAD_EST,
    S_LOAD_MOMENT_EST,
    S_QD,
    S_QD_RAW,
    S_THDD_REF,
    S_WC,
    S_WC_DOT,
    S_WD,
    S_WD_DOT,
)
from aeromanip.control.position import position_control
from aeromanip.model.chain import (
    CHAIN_SIZE,
    KIN_SIZE,
    chain_fk,
    chain_gravity_torque,
    chain_inertia,
    chain_inertia_partial,
    chain_planar_axis,
    chain_planar_inertia,
    chain_plant_terms_planar,
    chain_torque_sat,
)
from aeromanip.model.full_plant import FW_FS, FW_KIN, FW_M, FW_R, WS_FULL, assemble
from aeromanip.model.layout import (
    MAX_JOINTS,
    MAX_ROTORS,
    N_DIST,
    P_CHAIN,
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
from aeromanip.model.linalg import add, cross, mat_add, mat_from_array, matvec, scale, solve3, vec3
from aeromanip.model.paper_plant import arm_mass
from aeromanip.model.rotors import allocate
from aeromanip.quat import quat, rotmat

# The controller scratch ``tmp``: the full plant's scratch (its kinematics slot holds the
# controller's chain kinematics; M, r and the RNEA slots serve the arm law and the feed-forward),
# then the allocation's 2 n_rotors.
CW_ALLOC = WS_FULL
N_CONTROL_WS = WS_FULL + 2 * MAX_ROTORS
_ZERO_J = np.zeros(MAX_JOINTS)
_ZERO_DIST = np.zeros(N_DIST)


def make_controller_state() -> np.ndarray:
    """A fresh controller state (filters are initialised by the first attitude update)."""
    from aeromanip.control.layout import N_CST

    return np.zeros(N_CST)


@block
def position_update(y: np.ndarray, ref: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray) -> None:
    """Position loop update (Eq. 13-18 corrected); holds ``f_tot`` and ``q_d^o`` in ``cst``.

    ``ref``: ``[p_ref (3), v_ref (3), a_ref (3), yaw_ref]`` in world axes (m, m/s, m/s^2, rad)."""
    m_tot = mpar[P_M_HEXA] + arm_mass(mpar)  # links, then the load (if the controller knows of it)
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
def rotational_model(y: np.ndarray, mpar: np.ndarray, ws: np.ndarray):
    """The controller's model of the rotational dynamics: see :func:`_rotational_model` (any arm)."""
    return _rotational_model(SCOPE_ALL, y, mpar, ws)


@block
def rotational_model_common(y: np.ndarray, mpar: np.ndarray, ws: np.ndarray):
    """:func:`rotational_model` for a planar arm about ``e_x`` only (NaN for any other arm)."""
    return _rotational_model(SCOPE_COMMON, y, mpar, ws)


@kernel
def _rotational_model(scope: int, y: np.ndarray, mpar: np.ndarray, ws: np.ndarray):
    """The controller's model of the paper's rotational dynamics at the measurement ``y``:
    ``(J_tot, J_dot, tau_arm)`` (Eq. 6, 8, 11-12 corrected, any arm), from its parameters
    ``mpar``: ``J_tot = J_h + chain_inertia``, ``J_dot = sum_j thd_j dJ_tot/dtheta_j`` (the subtree
    formula), ``tau_arm = m_arm zeta x g_body``. A planar arm about ``e_x`` (the paper's) takes
    :func:`~aeromanip.model.chain.chain_planar_inertia` (one pass, the same quantities to round-off);
    any other fills the chain kinematics at ``ws[FW_KIN:]``. ``scope``: ``SCOPE_COMMON`` (a
    constant where inlined) compiles the planar path only and gives NaN for any other arm."""
    nj = n_joints(mpar)
    xthd = X_TH + nj
    chain = mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE]
    g = mpar[P_G]
    if chain_planar_axis(chain) == 0:
        J_arm, h_arm, Jdot = chain_planar_inertia(chain, y[X_TH:xthd], y[xthd : xthd + nj], mpar[P_M_LOAD])
        R = rotmat(quat(y, X_Q))
        return (mat_add(mat_from_array(mpar, P_J_HEXA), J_arm), Jdot,
                cross(h_arm, (-g * R[2][0], -g * R[2][1], -g * R[2][2])))
    if scope == SCOPE_COMMON:
        nan3 = (np.nan, np.nan, np.nan)
        return (nan3, nan3, nan3), (nan3, nan3, nan3), nan3
    kin = ws[FW_KIN : FW_KIN + KIN_SIZE]
    chain_fk(chain, y[X_TH:xthd], mpar[P_M_LOAD], kin)
    J = mat_add(mat_from_array(mpar, P_J_HEXA), chain_inertia(kin))
    z = (0.0, 0.0, 0.0)
    Jdot = (z, z, z)
    for j in range(nj):
        D = chain_inertia_partial(kin, j)
        a = y[xthd + j]
        Jdot = (add(Jdot[0], scale(D[0], a)), add(Jdot[1], scale(D[1], a)), add(Jdot[2], scale(D[2], a)))
    R = rotmat(quat(y, X_Q))
    tau_arm = chain_gravity_torque(kin, (-g * R[2][0], -g * R[2][1], -g * R[2][2]))
    return J, Jdot, tau_arm


@block
def arm_reaction_feedforward(y: np.ndarray, mpar: np.ndarray, cst: np.ndarray, ws: np.ndarray, tau_law, J, Jdot,
                             tau_arm):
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
    law intended. ``(J, Jdot, tau_arm)``: :func:`rotational_model` at ``y``. Returns that torque
    (body axes, N m). ``ws``: scratch >= full_plant.WS_FULL."""
    nj = n_joints(mpar)
    n = 6 + nj
    assemble(y, (0.0, 0.0, cst[S_FTOT]), (0.0, 0.0, 0.0), _ZERO_J, _ZERO_DIST, mpar, ws)
    M = ws[FW_M : FW_M + n * n]
    r = ws[FW_R : FW_R + n]
    m_tot = M[0]
    # translational rows without the omega_dot part: (r_u - M_uth theta_dd) / m_tot
    b0 = r[0]
    b1 = r[1]
    b2 = r[2]
    for j in range(nj):
        a = cst[S_THDD_REF + j]
        b0 -= M[6 + j] * a
        b1 -= M[n + 6 + j] * a
        b2 -= M[2 * n + 6 + j] * a
    b = (b0 / m_tot, b1 / m_tot, b2 / m_tot)
    w = vec3(y, X_W)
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
        _ff_row(0, M, r, b, cst, nj, wdot, m_tot),
        _ff_row(1, M, r, b, cst, nj, wdot, m_tot),
        _ff_row(2, M, r, b, cst, nj, wdot, m_tot),
    )


@kernel
def _ff_row(i: int, M, r, b, cst, nj: int, wdot, m_tot: float) -> float:
    """Row ``i`` of ``J_eff omega_dot - r_w'`` (see :func:`arm_reaction_feedforward`)."""
    n = 6 + nj
    row = (3 + i) * n
    acc = -r[3 + i]
    for j in range(nj):
        acc += M[row + 6 + j] * cst[S_THDD_REF + j]
    for k in range(3):
        mwu = M[row + k]
        acc += mwu * b[k]
        # J_eff = J - M_wu M_uw / m_tot, applied to omega_dot
        jeff = M[row + 3 + k]
        for j in range(3):
            jeff -= M[row + j] * M[j * n + 3 + k] / m_tot
        acc += jeff * wdot[k]
    return acc


# What a compiled controller update holds (a compile-time constant of each variant): everything
# (SCOPE_ALL); the common case (SCOPE_COMMON): every law but backstepping-ff, and an arm that is
# planar about e_x (the paper's) or none; or the common case without the adaptive law
# (SCOPE_FIXED: the laws on a fixed model, pd, pd-ff and backstepping, as the paper's runs). The
# feed-forward pulls in the full multibody assembly (full_plant.assemble, CRBA, RNEA) and a general
# arm the chain's kinematics and computed torque: together about a quarter of a cold compile that a
# common run never calls; backstepping-adaptive's estimator (adaptive.py) about a quarter of the
# common scope's. The loop picks the variant in Python (sim/loop.py ``simulate_entry``); a variant
# asked for what it does not hold gives NaN (the run stops as diverged), never another law.
SCOPE_ALL = 1
SCOPE_COMMON = 0
SCOPE_FIXED = 2


@kernel
def _attitude_torque(scope: int, y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, ws: np.ndarray):
    """:func:`attitude_torque` of the scope ``scope`` (``SCOPE_*``, a constant where it is
    inlined, so the branches outside it are pruned before they are typed)."""
    q = quat(y, X_Q)
    w = vec3(y, X_W)
    qd, wd, wd_dot = _desired_attitude(cpar, cst)
    qe = attitude_error(q, qd)
    kind = int(cpar[C_KIND])
    if kind == KIND_PD or kind == KIND_PD_FF:
        cst[S_INIT] = 1.0
        tau_pd = pd_torque(qe, error_rate(qe, w, wd), mat_from_array(cpar, C_KP_ATT), mat_from_array(cpar, C_KD_ATT))
        if kind == KIND_PD:
            return tau_pd
        # pd-ff: the same PD plus the -tau_arm term of Eq. 36 from the controller's model (the
        # arm's gravity torque about O_h); no J(theta), J_dot or filters, so that the two differ
        # by the feed-forward alone
        if scope == SCOPE_ALL:
            _, _, tau_arm = rotational_model(y, mpar, ws)
        else:
            _, _, tau_arm = rotational_model_common(y, mpar, ws)
        return (tau_pd[0] - tau_arm[0], tau_pd[1] - tau_arm[1], tau_pd[2] - tau_arm[2])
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
    if scope == SCOPE_ALL:
        J, Jdot, tau_arm = rotational_model(y, mpar, ws)
    else:
        J, Jdot, tau_arm = rotational_model_common(y, mpar, ws)
    tau = backstepping_torque(
        qe, w, wc, wc_dot, J, Jdot, tau_arm, vec3(cpar, C_K2), cpar[C_USE_JDOT] != 0.0, cpar[C_USE_TAU_ARM_FF] != 0.0
    )
    if kind == KIND_BACKSTEPPING_FF:
        if scope == SCOPE_ALL:
            return arm_reaction_feedforward(y, mpar, cst, ws, tau, J, Jdot, tau_arm)
        # a variant without the feed-forward asked for it (the Python dispatch never does):
        # a non-finite torque, so the run stops as diverged rather than run another law
        return (np.nan, np.nan, np.nan)
    return tau



@block
def attitude_torque(y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, ws: np.ndarray):
    """The attitude law's torque (body axes, N m) for the measurement ``y``; advances filters.
    ``ws``: scratch of length >= full_plant.WS_FULL (the chain kinematics; ``backstepping-ff``)."""
    return _attitude_torque(SCOPE_ALL, y, mpar, cpar, cst, ws)


@block
def attitude_torque_common(y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, ws: np.ndarray):
    """:func:`attitude_torque` in the common scope (``SCOPE_COMMON``; NaN outside it)."""
    return _attitude_torque(SCOPE_COMMON, y, mpar, cpar, cst, ws)


@kernel
def _attitude_update(
    scope: int, y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, wrench: np.ndarray,
    f_cmd: np.ndarray, tmp: np.ndarray,
) -> int:
    """:func:`attitude_update` of the scope ``scope`` (``SCOPE_*``, a constant where inlined)."""
    if scope == SCOPE_ALL:
        tau = attitude_torque(y, mpar, cpar, cst, tmp)
    else:
        tau = attitude_torque_common(y, mpar, cpar, cst, tmp)
    wrench[0] = 0.0
    wrench[1] = 0.0
    wrench[2] = cst[S_FTOT]
    wrench[3] = tau[0]
    wrench[4] = tau[1]
    wrench[5] = tau[2]
    return allocate(wrench, mpar, f_cmd, tmp[CW_ALLOC:])


@block
def attitude_update_common(
    y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, wrench: np.ndarray, f_cmd: np.ndarray,
    tmp: np.ndarray,
) -> int:
    """:func:`attitude_update` in the common scope (``SCOPE_COMMON``; NaN outside it)."""
    return _attitude_update(SCOPE_COMMON, y, mpar, cpar, cst, wrench, f_cmd, tmp)


@block
def attitude_update(
    y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, wrench: np.ndarray, f_cmd: np.ndarray,
    tmp: np.ndarray,
) -> int:
    """Attitude update: torque from the selected law, then the bounded allocation (shared by
    both laws) of the body wrench ``[0, 0, f_tot, tau]`` to rotor thrust commands ``f_cmd`` (N);
    the laws are under-actuated, so a fully actuated layout holds zero lateral force and tilts
    like a multirotor. ``wrench`` (6) and ``tmp`` (``>= N_CONTROL_WS``) are scratch. Returns the
    allocation's saturation flags."""
    return _attitude_update(SCOPE_ALL, y, mpar, cpar, cst, wrench, f_cmd, tmp)


@block
def arm_update(t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp) -> None:
    """Computed-torque arm update: see :func:`_arm_update` (any arm)."""
    _arm_update(SCOPE_ALL, t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp)


@block
def arm_update_common(t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp) -> None:
    """:func:`arm_update` for a planar arm about ``e_x`` (or none) only: NaN torques for another."""
    _arm_update(SCOPE_COMMON, t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp)


@block
def arm_update_fixed(t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp) -> None:
    """:func:`arm_update_common` without the adaptive law (``SCOPE_FIXED``): NaN torques for it."""
    _arm_update(SCOPE_FIXED, t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp)


@kernel
def _arm_update(
    scope: int,
    t: float, y: np.ndarray, wp_t: np.ndarray, wp_theta: np.ndarray, mpar: np.ndarray, cpar: np.ndarray,
    cst: np.ndarray, tau_j: np.ndarray, tmp: np.ndarray,
) -> None:
    """Computed-torque arm update toward the quintic reference through the waypoints (``wp_theta``
    shape (K, n_joints), rad): the joint torques ``tau_j`` (n_joints, N m); keeps the reference
    joint acceleration in ``cst`` (for the arm feed-forward of the attitude law). ``tmp``:
    scratch ``>= full_plant.WS_FULL``."""
    nj = n_joints(mpar)
    xthd = X_TH + nj
    if int(cpar[C_KIND]) == KIND_BACKSTEPPING_ADAPTIVE:
        if scope == SCOPE_FIXED:  # a variant without the adaptive law (the Python dispatch never asks)
            for k in range(nj):
                tau_j[k] = np.nan
            return
        # Slotine-Li: learn the load and the links' first moments, written into the model that this
        # torque and the attitude and position loops use (control/adaptive.py); any chain
        adaptive_arm_torque(t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp)
        return
    kp = cpar[C_KP_ARM]
    kd = cpar[C_KD_ARM]
    for k in range(nj):
        r, rd, rdd = joint_reference(t, wp_t, wp_theta, k)
        cst[S_THDD_REF + k] = rdd
        tau_j[k] = rdd + kd * (rd - y[xthd + k]) + kp * (r - y[X_TH + k])  # commanded acceleration
    chain = mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE]
    if chain_planar_axis(chain) != 0:
        if scope == SCOPE_ALL:
            computed_torque(y, mpar, tau_j, tmp)
        else:  # outside the common scope (the Python dispatch never asks): a divergence, not a wrong law
            for k in range(nj):
                tau_j[k] = np.nan
        return
    # a planar arm about e_x (the paper's): computed_torque's tau = M v + C thd + G, saturated, with M
    # and the bias from the plant's planar pass (the same quantities to round-off, a test checks it)
    R = rotmat(quat(y, X_Q))
    g = mpar[P_G]
    M = tmp[FW_M : FW_M + nj * nj]
    b = tmp[FW_R : FW_R + nj]
    z = (0.0, 0.0, 0.0)
    g_body = (-g * R[2][0], -g * R[2][1], -g * R[2][2])
    chain_plant_terms_planar(chain, y[X_TH:xthd], y[xthd : xthd + nj], z, g_body, mpar[P_M_LOAD],
                             tmp[FW_KIN : FW_KIN + KIN_SIZE], M, b, tmp[FW_FS : FW_FS + 6 * nj],
                             False)  # only M and b: the pass skips J_dot omega (omega = 0 here)
    for i in range(nj):  # b += M v first: tau_j holds v until every row is done
        s = 0.0
        for k in range(nj):
            s += M[i * nj + k] * tau_j[k]
        b[i] += s
    for i in range(nj):
        tau_j[i] = chain_torque_sat(chain, i, b[i])


@kernel
def load_mass_estimate(cpar: np.ndarray, cst: np.ndarray) -> float:
    """The controller's estimate of the carried load's mass (kg): ``backstepping-adaptive``'s
    (0 while its gripper is open), NaN for the laws that estimate nothing."""
    if int(cpar[C_KIND]) == KIND_BACKSTEPPING_ADAPTIVE:
        return cst[S_LOAD_EST]
    return np.nan


@kernel
def body_mass_estimate(cpar: np.ndarray, cst: np.ndarray) -> float:
    """``backstepping-adaptive``'s estimate of the body's mass (kg, control/adaptive.py Eq. A7),
    NaN for the other laws."""
    if int(cpar[C_KIND]) == KIND_BACKSTEPPING_ADAPTIVE:
        return cpar[C_BODY_MASS_NOM] + cst[S_BODY_MASS_EST]
    return np.nan


@kernel
def load_offset_estimate(cpar: np.ndarray, cst: np.ndarray, a: int) -> float:
    """``backstepping-adaptive``'s estimate of the load's CoM offset from the end effector along
    the tip link's axis ``a`` (m; 0 while its gripper is open), NaN for the other laws."""
    if int(cpar[C_KIND]) == KIND_BACKSTEPPING_ADAPTIVE:
        m = cst[S_LOAD_EST]
        return cst[S_LOAD_MOMENT_EST + a] / m if m > 0.0 else 0.0
    return np.nan


@kernel
def link_moment_estimate(cpar: np.ndarray, cst: np.ndarray, k: int) -> float:
    """``backstepping-adaptive``'s estimate of link ``k``'s first-moment error along its nominal
    CoM direction (kg m, control/adaptive.py); NaN for the other laws."""
    if int(cpar[C_KIND]) == KIND_BACKSTEPPING_ADAPTIVE:
        return cst[S_LINK_EST + k]
    return np.nan


@entry
def full_update(
    t: float, y, ref, wp_t, wp_theta, mpar, cpar, cst, wrench, f_cmd, tmp, tau_j
) -> int:
    """Position + attitude + arm + allocation in one call (what one 1 kHz tick costs at most)."""
    position_update(y, ref, mpar, cpar, cst)
    arm_update(t, y, wp_t, wp_theta, mpar, cpar, cst, tau_j, tmp)
    return attitude_update(y, mpar, cpar, cst, wrench, f_cmd, tmp)
