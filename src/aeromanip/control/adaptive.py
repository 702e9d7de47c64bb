"""``backstepping-adaptive``: the arm's model learned online (Slotine-Li), used by every loop.

What is learned (the parameter vector ``p``, held in the controller state, control/layout.py):

* ``m_L``: the carried load's mass (kg), a point mass at the end effector (the plant's load
  model, model/chain.py, has no CoM offset of its own: the offset *is* the tip);
* ``delta_k``: each link's first-moment error along its nominal CoM direction ``u_k`` (kg m):
  the link's CoM is ``c_k = c_k0 + u_k delta_k / m_k`` (its inertia about the CoM kept). A link
  mass error at a fixed CoM and a CoM error along the link both move the first moment along
  ``u_k``, which is what gravity sees.

The estimates are written into the controller's own model ``mpar`` (load mass, link CoMs) at
every arm update, so that the arm's torque, the attitude law's ``tau_arm`` and ``J_tot``
(control/controller.py ``rotational_model``) and the position loop's hover thrust
(``m_tot = m_h + m_arm + m_L``) all use them; the attitude law itself is the backstepping of
control/attitude.py.

Arm law: Slotine-Li adaptive computed torque on the fixed-base arm (the body held still, gravity
in body axes). With ``e = theta - theta_d`` (the quintic reference, control/arm_control.py):

    thd_r = thd_d - lambda_1 e,   thdd_r = thdd_d - lambda_1 e_dot,   s = thd - thd_r = e_dot + lambda_1 e  (A1)
    tau = Y(theta, thd, thd_r, thdd_r) p^ - K_D s,   K_D = lambda_2 M^(theta)                                (A2)
    Y p = M(theta) thdd_r + C(theta, thd) thd_r + G(theta)    (linear in the inertia parameters)          (A3)
    p^_dot = -Gamma Y^T s   (then projected onto the bounds)                                              (A4)
    V = 1/2 s^T M(theta) s + 1/2 p~^T Gamma^-1 p~,   p~ = p^ - p                                          (A5)
    V_dot = -s^T K_D s <= 0                                                                                (A6)

``lambda_1 + lambda_2 = kd``, ``lambda_1 lambda_2 = kp`` (``lambda_1`` the slower root, gains.py;
kd^2 >= 4 kp is required), so with an exact model the joint error has the poles of the paper's
computed torque; (A2) is then ``M^ (thdd_d - kd e_dot - kp e) + C^ thd_r + G^``. ``Y p^`` is one
pass of the reference-velocity RNEA on the estimated model (model/chain_reference.py), the
``C`` of the Christoffel symbols, so ``M_dot - 2 C`` is skew.

Argument (fixed base, constant true ``p``, no torque saturation). The true arm
``M thdd + C thd + G = tau`` with ``thd = s + thd_r`` is ``M s_dot + C s + K_D s = Y p~``. Then
``V_dot = s^T (Y p~ - C s - K_D s) + 1/2 s^T M_dot s + p~^T Gamma^-1 p^_dot``; the skew
``M_dot - 2 C`` removes ``C``, and (A4) cancels ``s^T Y p~``: (A6). V is bounded, so ``s`` and
``p~`` are; Barbalat on the bounded ``V_ddot`` gives ``s -> 0``, so ``e -> 0`` (the filter
``e_dot = -lambda_1 e + s``); ``p~ -> 0`` where ``Y`` is persistently exciting. Unlike a law on
gravity alone, the inertia and Coriolis errors ``(M^ - M) thdd_r`` and ``(C^ - C) thd_r`` are in
``Y p~``, so (A6) also holds right after the grasp of an unknown load, whose inertia ``M^`` lacks.
The projection is a clip of each coordinate onto ``[lo, hi]`` (``0 <= m_L <= m_max``,
``|delta_k| <= delta_max``): with a diagonal ``Gamma`` that is the Gamma-metric projection onto a
box that contains the true ``p``, which never increases ``p~^T Gamma^-1 p~``, so (A6) stays an
upper bound.

Torque saturation is outside the argument: holding 0.5 kg at (-60, 60) deg from an estimate of 0
asks up to 5.2 N m of the paper arm's 4 N m joint 1, which saturates for about 0.25 s while V
rises by about 27 % (measured in tests/test_control_adaptive.py's fixed-base setting, which
therefore checks (A6) on 8 N m joints); the estimate converges all the same.

Exactness of (A3): the load is a point mass at the tip, so the model is linear in ``m_L``
(``Y_L`` is the column of a unit point mass at ``p_ee``). A CoM shift at a kept inertia about the
CoM changes the inertia about O_h by ``2 (p . w) I - p w^T - w p^T`` per kg m plus
``(d^2 / m_k)(I - w w^T)`` (``w = R_k u_k``): the link columns are the exact derivative at the
current estimate, and ``Y p~`` has a remainder of order ``p~^2 / m_k`` in the link phase only (a
3 mm CoM error of a 0.35 kg link: 3e-6 kg m^2 of inertia).

What the moving base adds (the flying vehicle): the arm's torques there also carry the base
coupling ``M_qb (u_dot, omega_dot) + c(omega, u, thd)`` (model/full_plant.py), which are not in
``Y``. With those as a disturbance ``d``, ``V_dot = -s^T K_D s + s^T d``: ``s`` is ultimately bounded by
``|d| / (lambda_2 lambda_min(M^))`` and the estimate is bounded by the projection, not
convergent to the truth while the body accelerates; in hover and in the slow carry ``d`` is small
(the tests measure the estimate), and gravity is taken along the measured attitude.

Identifiability: a point mass at the tip has the regressor of first moments of the links it
hangs on (``Y_L = sum_k l_k Y_k`` for a straight planar arm), so load and link errors cannot be
told apart from gravity alone. The gripper's report separates them in time: with the gripper
open the link moments adapt and ``m_L = 0``; when it closes, the link moments freeze (learned
during the reach) and the load adapts, starting from the controller's belief
(``control.knows_load``) or from 0; when it opens, the load estimate returns to 0. In each phase
only that phase's coordinates of ``p^`` move, so (A6) holds for the load phase only if the frozen
link moments are exact: their leftover error ``p~_links`` adds ``s^T Y_links p~_links`` to
``V_dot``, a bounded disturbance as above (small where the reach learned them: link 2's moment
to within 2 % noise-free on the grab, tests/test_control_adaptive.py).

Gains per vehicle: ``Gamma = gamma / m_ref`` with ``gamma`` from ``[control.adaptive]`` and
``m_ref`` the mean diagonal of the controller's ``M(theta_0)`` at the initial pose (gains.py), so
one setting serves arms of different size (``K_D`` scales with ``M^`` by construction).

Discrete time: one explicit Euler step of (A4) per arm update (``dt_att``), the gradient at the
estimate the torque of the last update used; then the torque (A2) on the new estimate.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, kernel, python_of
from aeromanip.control.arm_control import joint_reference
from aeromanip.control.layout import (
    C_ADAPT_LAMBDA,
    C_COM_NOM,
    C_DT_ATT,
    C_GAMMA_LINK,
    C_GAMMA_LOAD,
    C_KD_ARM,
    C_LINK_MOMENT_MAX,
    C_LOAD_MASS_MAX,
    S_EST_INIT,
    S_GRIPPER,
    S_GRIPPER_SEEN,
    S_LINK_EST,
    S_LOAD_EST,
    S_THDD_REF,
)
from aeromanip.errors import ConfigError
from aeromanip.model.chain import (
    CHAIN_HEAD,
    CHAIN_SIZE,
    CHAIN_STRIDE,
    CJ_COM,
    CJ_MASS,
    K_PEE,
    K_TIP,
    KIN_HEAD,
    KIN_SIZE,
    KIN_STRIDE,
    KL_P,
    KL_R,
    chain_fk,
    chain_mass_matrix,
    chain_torque_sat,
)
from aeromanip.model.chain_reference import chain_reference_column, chain_reference_torque
from aeromanip.model.full_plant import FW_FS, FW_KIN, FW_M, N_GEN_MAX
from aeromanip.model.layout import MAX_JOINTS, P_CHAIN, P_G, P_M_LOAD, X_Q, X_TH, n_joints
from aeromanip.model.linalg import matvec, point_inertia, vec3
from aeromanip.quat import quat, rotmat

# scratch slots after the fixed-base M (n^2 <= MAX_JOINTS^2) in the workspace's mass-matrix block
_W_QDR = FW_M + MAX_JOINTS * MAX_JOINTS  # thd_r (A1)
_W_QDDR = _W_QDR + MAX_JOINTS  # thdd_r (A1), then the commanded acceleration thdd_r - lambda_2 s
_W_S = _W_QDDR + MAX_JOINTS  # s (A1)
_W_COL = _W_S + MAX_JOINTS  # one regressor column (A3)
_W_TAU = _W_COL + MAX_JOINTS  # the torque (A2)
_W_GRAD = _W_TAU + MAX_JOINTS  # Y^T s per parameter (A4)
assert _W_GRAD + MAX_JOINTS <= FW_M + N_GEN_MAX * N_GEN_MAX, "adaptive scratch outgrows the workspace block"


@kernel
def _link(k: int) -> int:
    """Offset of link ``k``'s packed block in ``mpar``."""
    return P_CHAIN + CHAIN_HEAD + k * CHAIN_STRIDE


@kernel
def _com_norm(cpar: np.ndarray, k: int) -> float:
    """``|c_k0|``: the length of link ``k``'s nominal CoM (0: no direction to adapt along)."""
    b = C_COM_NOM + 3 * k
    return math.sqrt(cpar[b] * cpar[b] + cpar[b + 1] * cpar[b + 1] + cpar[b + 2] * cpar[b + 2])


@block
def apply_estimates(mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray) -> None:
    """Write the estimates into the controller's model: the load mass and each link's CoM
    ``c_k = c_k0 + u_k delta_k / m_k`` (module docstring)."""
    nj = n_joints(mpar)
    mpar[P_M_LOAD] = cst[S_LOAD_EST]
    for k in range(nj):
        b = _link(k)
        n = _com_norm(cpar, k)
        m = mpar[b + CJ_MASS]
        if n == 0.0 or m <= 0.0:
            continue
        d = cst[S_LINK_EST + k] / (m * n)
        for a in range(3):
            mpar[b + CJ_COM + a] = cpar[C_COM_NOM + 3 * k + a] * (1.0 + d)


@kernel
def _dot_s(ws: np.ndarray, nj: int) -> float:
    """``Y_col^T s`` over the scratch slots (A4)."""
    acc = 0.0
    for i in range(nj):
        acc += ws[_W_COL + i] * ws[_W_S + i]
    return acc


@block
def _gradient(y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, closed: bool, g_body, ws: np.ndarray) -> None:
    """``Y^T s`` (A4) of the active parameters into ``ws[_W_GRAD:]``: the load's (slot 0) with the
    gripper closed, else each link's first moment (slot k). ``ws[FW_KIN:]`` holds the model's
    kinematics at the measured pose; the columns are exact (model/chain_reference.py)."""
    nj = n_joints(mpar)
    kin = ws[FW_KIN : FW_KIN + KIN_SIZE]
    thd = y[X_TH + nj : X_TH + 2 * nj]
    qdr = ws[_W_QDR : _W_QDR + nj]
    qddr = ws[_W_QDDR : _W_QDDR + nj]
    col = ws[_W_COL : _W_COL + nj]
    if closed:  # a unit point mass at the end effector, on the tip link
        pee = vec3(kin, K_PEE)
        chain_reference_column(kin, thd, qdr, qddr, g_body, int(kin[K_TIP]), 1.0, pee, point_inertia(1.0, pee), col)
        ws[_W_GRAD] = _dot_s(ws, nj)
        return
    for k in range(nj):
        ws[_W_GRAD + k] = 0.0
        n = _com_norm(cpar, k)
        if n == 0.0 or mpar[_link(k) + CJ_MASS] <= 0.0:
            continue
        kb = KIN_HEAD + k * KIN_STRIDE
        u = (cpar[C_COM_NOM + 3 * k] / n, cpar[C_COM_NOM + 3 * k + 1] / n, cpar[C_COM_NOM + 3 * k + 2] / n)
        R = ((kin[kb + KL_R], kin[kb + KL_R + 1], kin[kb + KL_R + 2]),
             (kin[kb + KL_R + 3], kin[kb + KL_R + 4], kin[kb + KL_R + 5]),
             (kin[kb + KL_R + 6], kin[kb + KL_R + 7], kin[kb + KL_R + 8]))
        w = matvec(R, u)  # d h / d delta (body axes)
        p = vec3(kin, kb + KL_P)  # the CoM on the current estimate
        pw = 2.0 * (p[0] * w[0] + p[1] * w[1] + p[2] * w[2])
        dJ = ((pw - 2.0 * p[0] * w[0], -p[0] * w[1] - w[0] * p[1], -p[0] * w[2] - w[0] * p[2]),
              (-p[1] * w[0] - w[1] * p[0], pw - 2.0 * p[1] * w[1], -p[1] * w[2] - w[1] * p[2]),
              (-p[2] * w[0] - w[2] * p[0], -p[2] * w[1] - w[2] * p[1], pw - 2.0 * p[2] * w[2]))
        chain_reference_column(kin, thd, qdr, qddr, g_body, k, 0.0, w, dJ, col)
        ws[_W_GRAD + k] = _dot_s(ws, nj)


@block
def adaptive_arm_torque(t: float, y: np.ndarray, wp_t: np.ndarray, wp_theta: np.ndarray, mpar: np.ndarray,
                        cpar: np.ndarray, cst: np.ndarray, tau_j: np.ndarray, ws: np.ndarray) -> None:
    """The arm update of ``backstepping-adaptive``: one Euler step of (A4) with projection, the
    estimates into ``mpar``, then the joint torques (A2) into ``tau_j`` (N m, saturated at the
    joint limits); keeps the reference joint acceleration in ``cst`` for the attitude law's arm
    feed-forward. ``ws``: scratch ``>= full_plant.WS_FULL`` (overwritten)."""
    nj = n_joints(mpar)
    if nj == 0:
        return
    if cst[S_EST_INIT] == 0.0:
        for k in range(nj):
            cst[S_LINK_EST + k] = 0.0
        cst[S_LOAD_EST] = mpar[P_M_LOAD]
        cst[S_GRIPPER_SEEN] = cst[S_GRIPPER]
        cst[S_EST_INIT] = 1.0
    closed = cst[S_GRIPPER] != 0.0
    if closed != (cst[S_GRIPPER_SEEN] != 0.0):
        # gripper edge: closing starts from what the model was told (the loop has just written the
        # belief into mpar, or left it at the open gripper's 0); opening drops the load
        cst[S_LOAD_EST] = mpar[P_M_LOAD] if closed else 0.0
        cst[S_GRIPPER_SEEN] = cst[S_GRIPPER]
    apply_estimates(mpar, cpar, cst)
    lam1 = cpar[C_ADAPT_LAMBDA]
    lam2 = cpar[C_KD_ARM] - lam1
    xthd = X_TH + nj
    for k in range(nj):  # (A1)
        r, rd, rdd = joint_reference(t, wp_t, wp_theta, k)
        cst[S_THDD_REF + k] = rdd
        e = y[X_TH + k] - r
        ed = y[xthd + k] - rd
        ws[_W_QDR + k] = rd - lam1 * e
        ws[_W_QDDR + k] = rdd - lam1 * ed
        ws[_W_S + k] = ed + lam1 * e
    chain = mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE]
    kin = ws[FW_KIN : FW_KIN + KIN_SIZE]
    R = rotmat(quat(y, X_Q))
    g = mpar[P_G]
    g_body = (-g * R[2][0], -g * R[2][1], -g * R[2][2])
    chain_fk(chain, y[X_TH:xthd], cst[S_LOAD_EST], kin)
    _gradient(y, mpar, cpar, closed, g_body, ws)
    dt = cpar[C_DT_ATT]
    if closed:  # (A4), projected
        m_new = cst[S_LOAD_EST] - dt * cpar[C_GAMMA_LOAD] * ws[_W_GRAD]
        cst[S_LOAD_EST] = min(cpar[C_LOAD_MASS_MAX], max(0.0, m_new))
    else:
        lim = cpar[C_LINK_MOMENT_MAX]
        for k in range(nj):
            d_new = cst[S_LINK_EST + k] - dt * cpar[C_GAMMA_LINK] * ws[_W_GRAD + k]
            cst[S_LINK_EST + k] = min(lim, max(-lim, d_new))
    apply_estimates(mpar, cpar, cst)
    # (A2) on the new estimate: Y p^ - lambda_2 M^ s = the reference RNEA at thdd_r - lambda_2 s
    chain_fk(chain, y[X_TH:xthd], cst[S_LOAD_EST], kin)
    for k in range(nj):
        ws[_W_QDDR + k] -= lam2 * ws[_W_S + k]
    tau = ws[_W_TAU : _W_TAU + nj]
    chain_reference_torque(kin, y[xthd : xthd + nj], ws[_W_QDR : _W_QDR + nj], ws[_W_QDDR : _W_QDDR + nj], g_body,
                           ws[FW_FS : FW_FS + 6 * nj], tau)
    for i in range(nj):
        tau_j[i] = chain_torque_sat(chain, i, tau[i])


def reference_inertia(mpar: np.ndarray, theta: np.ndarray) -> float:
    """``m_ref`` (kg m^2): the mean diagonal of the fixed-base ``M(theta)`` of the model ``mpar``
    without a load, the scale of ``Gamma = gamma / m_ref`` (module docstring); 1 without an arm."""
    # called once per run's setup: interpreted (python_of, the same operations), so that setting
    # up an adaptive run compiles nothing (the cold start)
    nj = python_of(n_joints)(mpar)
    if nj == 0:
        return 1.0
    kin, M = np.zeros(KIN_SIZE), np.zeros(nj * nj)
    python_of(chain_fk)(mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE].copy(), np.asarray(theta, dtype=float), 0.0, kin)
    python_of(chain_mass_matrix)(kin, M)
    return float(np.trace(M.reshape(nj, nj))) / nj


def adaptation_roots(kp: float, kd: float) -> tuple[float, float]:
    """``(lambda_1, lambda_2)`` of (A2): the roots of ``s^2 + kd s + kp``, ``lambda_1`` the slower
    (1/s). Raises ConfigError unless ``kd^2 >= 4 kp`` (real roots)."""
    disc = 0.25 * kd * kd - kp
    if disc < 0.0:
        raise ConfigError(
            f"control.arm: backstepping-adaptive needs real arm poles, kd^2 >= 4 kp (kd = {kd}, kp = {kp})"
        )
    r = math.sqrt(disc)
    return 0.5 * kd - r, 0.5 * kd + r
