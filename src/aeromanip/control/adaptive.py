"""``backstepping-adaptive``: the arm's and the load's model learned online (Slotine-Li with a
composite thrust channel), used by every loop.

What is learned (held in the controller state, control/layout.py):

* the carried load: its mass ``m_L`` (kg) and its first moment ``h = m_L delta`` (kg m) about the
  end effector in the tip link's frame, ``delta`` the CoM's offset (``load.offset`` in the plant,
  model/chain.py ``C_LOAD_POINT``: a point mass at ``p_ee + R_tip delta``);
* ``delta_k``: each link's first-moment error along its nominal CoM direction ``u_k`` (kg m):
  the link's CoM is ``c_k = c_k0 + u_k delta_k / m_k`` (its inertia about the CoM kept). A link
  mass error at a fixed CoM and a CoM error along the link both move the first moment along
  ``u_k``, which is what gravity sees;
* ``m_b~``: the body's mass error (kg), from the vertical force balance (A7) while the gripper is
  open, so that a wrong body mass is not later blamed on the load.

The load's and the links' estimates are written into the controller's own model ``mpar`` (load
mass, load point, link CoMs) at every arm update, so that the arm's torque, the attitude law's
``tau_arm`` and ``J_tot`` (control/controller.py ``rotational_model``) and the position loop's
hover thrust (``m_tot = m_h + m_arm + m_L``) all use them; the attitude law itself is the
backstepping of control/attitude.py. The body's estimate is not written: it serves (A7) only.
Fed into the hover thrust it cost 5.0 % more rms position error on the known-load grab
(1.331 -> 1.398 mm, 10 seeds, paired SE 0.9 %), because the position loop's integral already
absorbs a constant weight error, and the first seconds' estimate is noise on it.

Arm law: Slotine-Li adaptive computed torque on the fixed-base arm (the body held still, gravity
in body axes). With ``e = theta - theta_d`` (the quintic reference, control/arm_control.py):

    thd_r = thd_d - lambda_1 e,   thdd_r = thdd_d - lambda_1 e_dot,   s = thd - thd_r = e_dot + lambda_1 e  (A1)
    tau = Y(theta, thd, thd_r, thdd_r) p^ - K_D s,   K_D = lambda_2 M^(theta)                                (A2)
    Y p = M(theta) thdd_r + C(theta, thd) thd_r + G(theta)    (linear in the inertia parameters)          (A3)
    p^_dot = -Gamma Y^T s   (then projected onto the physical set K)                                      (A4)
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

Projection: each phase's estimate is replaced by its ``Gamma^-1``-metric projection onto a
closed convex set ``K`` that holds the truth: for the links the box ``|delta_k| <= delta_max``
(a clip, with a diagonal ``Gamma``); for the load the capped cone
``{0 <= m_L <= m_max, |h| <= d_max m_L}`` (``project_load``: every physical load lighter than
``m_max`` with its CoM within ``d_max`` of the end effector). A metric projection onto a convex
set never increases the distance to any of its points (the variational inequality, tested), so
``p~^T Gamma^-1 p~`` does not grow by it and (A6) stays an upper bound.

Composite thrust channel (the mass from the vertical force balance). Along world z the vehicle
obeys ``m_tot (v_z_dot + g) + d^2/dt^2 (R h_arm)_z = F``, ``F = f_tot R_33 - c_v v_z`` (thrust and
drag; ``h_arm`` the arm's first moment about O_h, load included; the exact multibody physics,
model/full_plant.py). It is linear in the load's parameters: ``m_tot = m_0 + m_L`` and
``(R h_arm)_z = u_l + m_L w_m + W_h . h`` with the kinematic signals ``u_l = (R h_links)_z``,
``w_m = (R p_ee)_z`` and ``W_h = (R R_tip)_{z,:}`` (``m_0`` the body and links). Filtered by
``H(s) = 1 / (tau s + 1)^2`` (``control.adaptive.thrust_filter``), each signal through its own
copy, so that no derivative of a measurement is taken (``H[v_dot]`` and ``H[s^2 x]`` are outputs
of the filter's states) and the estimates' own motion is not differentiated:

    phi = H[v_z_dot + g],  psi_m = phi + H[s^2 w_m],  psi_h = H[s^2 W_h],
    eps = m^_0 phi + H[s^2 u_l] + m^_L psi_m + h^ . psi_h - H[F]                                  (A7)
    m^_L_dot = -Gamma_m Y_L^T s - k psi_m eps,  h^_dot = -Gamma_h (Y_h^T s + (k / Gamma_m) psi_h eps)  (closed),
    m^_b~_dot = -k phi eps  (open)                                                                (A8)

with the composite weight ``k = thrust_rate / g^2`` (so a mass error decays at about
``thrust_rate``, since ``psi_m`` is about ``g``), ``h``'s term scaled by ``Gamma_h / Gamma_m`` so
that the two share one gradient in the metric of (A5), and ``m^_0 = m_h + m^_b~ + m_links``.
The filter restarts at the start and at every gripper edge, where ``m_tot`` jumps: each channel
from the steady state of the history that makes (A7) hold before the restart too (``v`` constant,
``F`` and ``g`` zero, each kinematic signal a ramp with its present rate, computed from the
measured ``omega`` and ``theta_dot``), so ``H`` of the true balance is exact from there on and,
with the body and link estimates exact, ``eps = m~_L psi_m + h~ . psi_h``. Then the load's ``V``
of (A5) obeys

    V_dot = -s^T K_D s - (k / Gamma_m) (psi_m m~_L + psi_h . h~)^2 <= 0                          (A9)

the composite term only adds dissipation. It also adds excitation: ``psi_m`` is about ``g`` in
any flight, so the mass error decays at about ``thrust_rate`` even where the arm holds still and
its regressor cannot tell the load's mass from its CoM (below). With the gripper open, the body
error is learned alone, ``V_b = m~_b^2 / (2 k)``, ``V_b_dot = -phi^2 m~_b^2``, clipped to
``|m~_b| <= body_mass_error_max``; with it closed, the body estimate is held. Outside the
argument: the unknown wind's vertical force and a thrust-map error bias ``eps`` by ``d_z``,
hence the mass by ``d_z / g`` (20 g per 0.2 N); ``F`` is the commanded collective, so the rotor
lag and any thrust the allocation clips bias it too; the sensor noise, filtered by ``H``; the
Euler steps, ``O(dt_att / tau)``. The paper plant (model/paper_plant.py) omits the
``d^2/dt^2 (R h_arm)_z`` coupling that (A7) holds, so there the balance is off by it (measured
noise-free with a known load and no rotor lag: the load's mass held to 1-4 g on ``grab`` and
``pick-and-place``, against 0.04 g on the full plant; tests/test_control_adaptive.py).

Anti-windup: where an update's torque reached a joint limit, the plant received ``tau_sat``,
not (A2), so ``M s_dot + C s + K_D s = Y p~ + (tau_sat - tau)`` and the tracking error carries a
term the model did not cause. The next update's (A4) step is skipped (conditional integration;
the thrust channel, which does not read ``s``, goes on), so saturation cannot wind the estimate
up. The argument holds on the unsaturated intervals; over a saturated one ``p~`` moves by the
thrust channel alone, whose term in (A9) is dissipative on its own.
Measured in tests/test_control_adaptive.py's fixed-base setting (0.5 kg from an estimate of 0 on
the paper arm's 4 N m joints, joint 1 asked up to 5.2 N m): V rises by 0.03 % over the
saturated start, where it rose by about 27 % before the pause.

Exactness of (A3): the load is a point mass at ``q = p_ee + R_tip h / m_L``; its gravity and
first moment are linear in ``(m_L, h)``, its inertia ``m_L |q|^2 I - ...`` has ``|h|^2 / m_L``
terms, so the load's columns are the exact derivatives at the estimate (d/dm_L at fixed ``h``,
d/dh_a at fixed ``m_L``), with a remainder ``O(|h~|^2 / m_L)`` in ``Y p~``. A link CoM shift at a
kept inertia about the CoM changes the inertia about O_h by ``2 (p . w) I - p w^T - w p^T`` per
kg m plus ``(d^2 / m_k)(I - w w^T)`` (``w = R_k u_k``): the link columns are likewise exact
derivatives, with a remainder of order ``p~^2 / m_k`` (a 3 mm CoM error of a 0.35 kg link:
3e-6 kg m^2 of inertia).

What the moving base adds (the flying vehicle): the arm's torques there also carry the base
coupling ``M_qb (u_dot, omega_dot) + c(omega, u, thd)`` (model/full_plant.py), which are not in
``Y``. With those as a disturbance ``d``, ``V_dot = -s^T K_D s + s^T d``: ``s`` is ultimately bounded by
``|d| / (lambda_2 lambda_min(M^))`` and the estimate is bounded by the projection, not
convergent to the truth while the body accelerates; in hover and in the slow carry ``d`` is small
(the tests measure the estimate), and gravity is taken along the measured attitude.

Identifiability: a point mass at the tip has the regressor of first moments of the links it
hangs on (``Y_L = sum_k l_k Y_k`` for a straight planar arm), so load and link errors cannot be
told apart from gravity alone. The gripper's report separates them in time: with the gripper
open the link moments (and the body's mass) adapt and ``m_L = 0``; when it closes, the link
moments freeze (learned during the reach) and the load adapts, starting from the controller's
belief (``control.knows_load``, ``load.offset``) or from 0; when it opens, the load estimate
returns to 0. In each phase only that phase's coordinates of ``p^`` move, so (A6) holds for the
load phase only if the frozen link moments are exact: their leftover error ``p~_links`` adds
``s^T Y_links p~_links`` to ``V_dot``, a bounded disturbance as above (small where the reach
learned them: link 2's moment to within 2 % noise-free on the grab,
tests/test_control_adaptive.py). Within the load phase, at one held pose the joint torques see
``m_L`` and the horizontal part of ``R_tip h`` only: the vertical part exerts no torque (and, for
a planar arm, the part along the joint axes none either), so it moves with the transient and is
bounded by the projection (measured on the grab: the offset along link 2 to about 1 mm, the one across
it not identified); the mass itself is fixed by (A7) regardless. Motion of the arm while
holding excites the rest through the inertia columns.

Gains per vehicle: ``Gamma = gamma / m_ref`` with ``gamma`` from ``[control.adaptive]`` and
``m_ref`` the mean diagonal of the controller's ``M(theta_0)`` at the initial pose (gains.py), so
one setting serves arms of different size (``K_D`` scales with ``M^`` by construction).

Discrete time: one explicit Euler step of (A4) and (A8) per arm update (``dt_att``), the gradient
at the estimate the torque of the last update used, each filter stage one Euler step (monotone
for ``dt_att <= tau``, which the gains refuse otherwise); then the torque (A2) on the new
estimate.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, kernel, python_of
from aeromanip.control.arm_control import joint_reference
from aeromanip.control.layout import (
    C_ADAPT_LAMBDA,
    C_BODY_MASS_ERR_MAX,
    C_BODY_MASS_NOM,
    C_COM_NOM,
    C_DT_ATT,
    C_GAMMA_LINK,
    C_GAMMA_LOAD,
    C_GAMMA_LOAD_MOMENT,
    C_KD_ARM,
    C_LINK_MOMENT_MAX,
    C_LOAD_MASS_MAX,
    C_LOAD_OFFSET_MAX,
    C_LOAD_OFFSET_NOM,
    C_THRUST_FILTER,
    C_THRUST_GAIN,
    S_ARM_SAT,
    S_BODY_MASS_EST,
    S_EST_INIT,
    S_FTOT,
    S_GRIPPER,
    S_GRIPPER_SEEN,
    S_LINK_EST,
    S_LOAD_EST,
    S_LOAD_MOMENT_EST,
    S_THDD_REF,
    S_THRUST_FILT,
)
from aeromanip.errors import ConfigError
from aeromanip.model.chain import (
    C_LOAD_POINT,
    C_TIP_OFFSET,
    CHAIN_HEAD,
    CHAIN_SIZE,
    CHAIN_STRIDE,
    CJ_COM,
    CJ_MASS,
    K_HARM,
    K_MARM,
    K_PEE,
    K_TIP,
    KIN_HEAD,
    KIN_SIZE,
    KIN_STRIDE,
    KL_A,
    KL_HS,
    KL_MS,
    KL_O,
    KL_P,
    KL_R,
    chain_fk,
    chain_mass_matrix,
    chain_torque_sat,
)
from aeromanip.model.chain_reference import chain_reference_column, chain_reference_torque
from aeromanip.model.full_plant import FW_FS, FW_KIN, FW_M, N_GEN_MAX
from aeromanip.model.layout import MAX_JOINTS, P_CHAIN, P_DRAG_LIN, P_G, P_M_LOAD, X_Q, X_TH, X_V, X_W, n_joints
from aeromanip.model.linalg import add, cross, mat_add, mat_scale, matvec, point_inertia, scale, sub, vec3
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


@kernel
def load_offset_of(m: float, h0: float, h1: float, h2: float) -> tuple[float, float, float]:
    """The load's CoM offset ``delta = h / m`` (m, tip link's frame) of a mass and first-moment
    estimate; 0 without a mass (the projection keeps ``|h| <= delta_max m``, so it is bounded)."""
    if m <= 0.0:
        return 0.0, 0.0, 0.0
    return h0 / m, h1 / m, h2 / m


@block
def apply_estimates(mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray) -> None:
    """Write the estimates into the controller's model: the load mass, its point
    ``tip_offset + h / m`` on the tip link, and each link's CoM ``c_k = c_k0 + u_k delta_k / m_k``
    (module docstring)."""
    nj = n_joints(mpar)
    m_l = cst[S_LOAD_EST]
    mpar[P_M_LOAD] = m_l
    d = load_offset_of(m_l, cst[S_LOAD_MOMENT_EST], cst[S_LOAD_MOMENT_EST + 1], cst[S_LOAD_MOMENT_EST + 2])
    for a in range(3):
        mpar[P_CHAIN + C_LOAD_POINT + a] = mpar[P_CHAIN + C_TIP_OFFSET + a] + d[a]
    for k in range(nj):
        b = _link(k)
        n = _com_norm(cpar, k)
        m = mpar[b + CJ_MASS]
        if n == 0.0 or m <= 0.0:
            continue
        dk = cst[S_LINK_EST + k] / (m * n)
        for a in range(3):
            mpar[b + CJ_COM + a] = cpar[C_COM_NOM + 3 * k + a] * (1.0 + dk)


@kernel
def project_load(m: float, h0: float, h1: float, h2: float, gm: float, gh: float, d_max: float,
                 m_max: float) -> tuple[float, float, float, float]:
    """The ``Gamma^-1``-metric projection of ``(m, h)`` onto the set of physical loads
    ``{0 <= m <= m_max, |h| <= d_max m}`` (a capped second-order cone; ``Gamma = diag(gm, gh, gh, gh)``).

    In the scaled coordinates ``a = m / sqrt(gm)``, ``b = h / sqrt(gh)`` the metric is Euclidean
    and the set is ``{|b| <= k a, a <= A}`` with ``k = d_max sqrt(gm / gh)``, ``A = m_max / sqrt(gm)``.
    The cone's projection: the point itself inside, 0 in the polar cone ``k |b| <= -a``, else
    ``t (1, k b / |b|)`` with ``t = (a + k |b|) / (1 + k^2)`` (the nearest point of the boundary ray).
    Where that exceeds the cap, the projection onto the intersection lies on the cap
    ``{a = A, |b| <= k A}`` (a convex set's projection that leaves a half-space meets its
    boundary), the original ``b`` clipped to that disc."""
    sm = math.sqrt(gm)
    sh = math.sqrt(gh)
    a = m / sm
    b0 = h0 / sh
    b1 = h1 / sh
    b2 = h2 / sh
    k = d_max * sm / sh
    cap = m_max / sm
    nb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    if nb <= k * a:
        ap, f = a, 1.0
    elif k * nb <= -a:
        ap, f = 0.0, 0.0
    else:
        ap = (a + k * nb) / (1.0 + k * k)
        f = k * ap / nb
    if ap > cap:
        ap = cap
        f = 1.0 if nb <= k * cap else k * cap / nb
    return ap * sm, f * b0 * sh, f * b1 * sh, f * b2 * sh


@kernel
def _start_load(mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, m: float) -> None:
    """Start the load estimate at mass ``m`` (kg) and the configured CoM offset (its first moment
    ``m delta_0``, clipped to the offset bound): the controller's belief at a grasp, 0 when open."""
    d = cpar[C_LOAD_OFFSET_NOM : C_LOAD_OFFSET_NOM + 3]
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    f = 1.0 if n <= cpar[C_LOAD_OFFSET_MAX] else cpar[C_LOAD_OFFSET_MAX] / n
    cst[S_LOAD_EST] = m
    for a in range(3):
        cst[S_LOAD_MOMENT_EST + a] = m * f * d[a]


@kernel
def _dot_s(ws: np.ndarray, nj: int) -> float:
    """``Y_col^T s`` over the scratch slots (A4)."""
    acc = 0.0
    for i in range(nj):
        acc += ws[_W_COL + i] * ws[_W_S + i]
    return acc


@kernel
def _rot(kin: np.ndarray, kb: int):
    """The rotation ``R_k`` (link frame -> body axes) stored at link offset ``kb`` of ``kin``."""
    return ((kin[kb + KL_R], kin[kb + KL_R + 1], kin[kb + KL_R + 2]),
            (kin[kb + KL_R + 3], kin[kb + KL_R + 4], kin[kb + KL_R + 5]),
            (kin[kb + KL_R + 6], kin[kb + KL_R + 7], kin[kb + KL_R + 8]))


@kernel
def _moment_inertia(p, w):
    """``dJ`` of moving a first moment by ``w`` (kg m, body axes) at a point mass's position ``p``,
    mass kept: ``d/dh [m (|p|^2 I - p p^T)] = 2 (p . w) I - p w^T - w p^T`` with ``p = h / m``."""
    pw = 2.0 * (p[0] * w[0] + p[1] * w[1] + p[2] * w[2])
    return ((pw - 2.0 * p[0] * w[0], -p[0] * w[1] - w[0] * p[1], -p[0] * w[2] - w[0] * p[2]),
            (-p[1] * w[0] - w[1] * p[0], pw - 2.0 * p[1] * w[1], -p[1] * w[2] - w[1] * p[2]),
            (-p[2] * w[0] - w[2] * p[0], -p[2] * w[1] - w[2] * p[1], pw - 2.0 * p[2] * w[2]))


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
    if closed:
        # the load (m, h) on the tip link: a point mass m at q = p_ee + R_tip h / m; the columns
        # are the derivatives at the estimate, d/dm at fixed h (slot 0) and d/dh_a at fixed m
        # (slots 1-3, h_a along the tip link's axis a)
        tip = int(kin[K_TIP])
        tb = KIN_HEAD + tip * KIN_STRIDE
        pee = vec3(kin, K_PEE)
        q = add(matvec(_rot(kin, tb), vec3(mpar, P_CHAIN + C_LOAD_POINT)), vec3(kin, tb + KL_O))
        r = sub(q, pee)
        Jm = mat_add(point_inertia(1.0, pee), mat_scale(point_inertia(1.0, r), -1.0))
        chain_reference_column(kin, thd, qdr, qddr, g_body, tip, 1.0, pee, Jm, col)
        ws[_W_GRAD] = _dot_s(ws, nj)
        for a in range(3):
            w = (kin[tb + KL_R + a], kin[tb + KL_R + 3 + a], kin[tb + KL_R + 6 + a])  # R_tip e_a
            chain_reference_column(kin, thd, qdr, qddr, g_body, tip, 0.0, w, _moment_inertia(q, w), col)
            ws[_W_GRAD + 1 + a] = _dot_s(ws, nj)
        return
    for k in range(nj):
        ws[_W_GRAD + k] = 0.0
        n = _com_norm(cpar, k)
        if n == 0.0 or mpar[_link(k) + CJ_MASS] <= 0.0:
            continue
        kb = KIN_HEAD + k * KIN_STRIDE
        u = (cpar[C_COM_NOM + 3 * k] / n, cpar[C_COM_NOM + 3 * k + 1] / n, cpar[C_COM_NOM + 3 * k + 2] / n)
        w = matvec(_rot(kin, kb), u)  # d h / d delta (body axes)
        # the CoM on the current estimate
        chain_reference_column(kin, thd, qdr, qddr, g_body, k, 0.0, w, _moment_inertia(vec3(kin, kb + KL_P), w), col)
        ws[_W_GRAD + k] = _dot_s(ws, nj)


@kernel
def _wz(R, x) -> float:
    """The world z component ``(R x)_z`` of a body-axes vector ``x``."""
    return R[2][0] * x[0] + R[2][1] * x[1] + R[2][2] * x[2]


@kernel
def _stage_start(cst: np.ndarray, i: int, x: float, x_rate: float, tau: float) -> None:
    """Start the two stages of channel ``i`` of Eq. A7's filter ``H`` from the steady state of a
    ramp through ``x`` with slope ``x_rate``: the history in which ``s^2 x`` has no impulse at the
    restart (the kinematic channels), so that ``H[s^2 x]`` is exact from there on."""
    cst[S_THRUST_FILT + 2 * i] = x - tau * x_rate
    cst[S_THRUST_FILT + 2 * i + 1] = x - 2.0 * tau * x_rate


@kernel
def _stage_step(cst: np.ndarray, i: int, x: float, a: float) -> None:
    """One explicit Euler step (``a = dt / tau``) of channel ``i``'s two first-order stages."""
    f = S_THRUST_FILT + 2 * i
    x1 = cst[f]
    cst[f] = x1 + a * (x - x1)
    cst[f + 1] += a * (x1 - cst[f + 1])


@kernel
def _s2(cst: np.ndarray, i: int, x: float, tau: float) -> float:
    """``H[s^2 x]`` of channel ``i`` from its stages (no derivative of a measurement taken)."""
    f = S_THRUST_FILT + 2 * i
    return (x - 2.0 * cst[f] + cst[f + 1]) / (tau * tau)


# the channels of Eq. A7's filter: v_z, F, g, then the kinematic regressors (module docstring)
_CH_V, _CH_F, _CH_G, _CH_UL, _CH_WM, _CH_WH = 0, 1, 2, 3, 4, 5  # _CH_WH .. _CH_WH + 2: the three columns


@kernel
def _force_balance(y: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, R, kin: np.ndarray,
                   restart: bool):
    """``(phi, eps, psi_m, psi_h)`` of the vertical force balance (A7) at this update, then one
    Euler step of its filter; ``restart``: the filter starts again (module docstring). ``kin``:
    the model's kinematics at the estimate (its ``m_arm``, ``h_arm`` hold the load's estimate,
    which is taken out: the load's part is ``m^ w_m + W_h . h^`` with the regressors' own
    filters)."""
    nj = n_joints(mpar)
    tau = cpar[C_THRUST_FILTER]
    a = cpar[C_DT_ATT] / tau
    g = mpar[P_G]
    v = y[X_V + 2]
    F = cst[S_FTOT] * R[2][2] - mpar[P_DRAG_LIN] * v  # thrust and drag along world z (no wind known)
    m_hat = cst[S_LOAD_EST]
    tip = int(kin[K_TIP])
    tb = KIN_HEAD + tip * KIN_STRIDE
    Rt = _rot(kin, tb)
    pee = vec3(kin, K_PEE)
    q = add(matvec(Rt, vec3(mpar, P_CHAIN + C_LOAD_POINT)), vec3(kin, tb + KL_O))  # the load point
    h_links = sub(vec3(kin, K_HARM), scale(q, m_hat))  # the arm's first moment without the load
    w_m = _wz(R, pee)  # (R p_ee)_z: the load's mass column
    if restart:
        # the rates of the kinematic channels from the measured omega and theta_dot (no
        # derivative of a measurement): a joint j turns the links j.. about its axis a_j at o_j
        w = vec3(y, X_W)
        thd = y[X_TH + nj : X_TH + 2 * nj]
        om_tip = w
        pee_r = (0.0, 0.0, 0.0)
        q_r = (0.0, 0.0, 0.0)
        h_r = (0.0, 0.0, 0.0)
        for j in range(nj):
            jb = KIN_HEAD + j * KIN_STRIDE
            aj = scale(vec3(kin, jb + KL_A), thd[j])
            oj = vec3(kin, jb + KL_O)
            h_r = add(h_r, cross(aj, sub(vec3(kin, jb + KL_HS), scale(oj, kin[jb + KL_MS]))))
            if j <= tip:
                om_tip = add(om_tip, aj)
                pee_r = add(pee_r, cross(aj, sub(pee, oj)))
                q_r = add(q_r, cross(aj, sub(q, oj)))
        hl_r = sub(h_r, scale(q_r, m_hat))
        _stage_start(cst, _CH_UL, _wz(R, h_links), _wz(R, add(cross(w, h_links), hl_r)), tau)
        _stage_start(cst, _CH_WM, w_m, _wz(R, add(cross(w, pee), pee_r)), tau)
        for c in range(3):
            col = (Rt[0][c], Rt[1][c], Rt[2][c])  # R_tip e_c
            _stage_start(cst, _CH_WH + c, _wz(R, col), _wz(R, cross(om_tip, col)), tau)
        _stage_start(cst, _CH_V, v, 0.0, tau)  # v_dot = 0 before: H[v_dot] = (v1 - v2) / tau starts at 0
        _stage_start(cst, _CH_F, 0.0, 0.0, tau)  # F and g from zero: H of the balance from the restart on
        _stage_start(cst, _CH_G, 0.0, 0.0, tau)
    f = S_THRUST_FILT
    phi = (cst[f + 2 * _CH_V] - cst[f + 2 * _CH_V + 1]) / tau + cst[f + 2 * _CH_G + 1]  # H(v_dot + g)
    psi_m = phi + _s2(cst, _CH_WM, w_m, tau)
    psi_h = (_s2(cst, _CH_WH, R[2][0] * Rt[0][0] + R[2][1] * Rt[1][0] + R[2][2] * Rt[2][0], tau),
             _s2(cst, _CH_WH + 1, R[2][0] * Rt[0][1] + R[2][1] * Rt[1][1] + R[2][2] * Rt[2][1], tau),
             _s2(cst, _CH_WH + 2, R[2][0] * Rt[0][2] + R[2][1] * Rt[1][2] + R[2][2] * Rt[2][2], tau))
    h = S_LOAD_MOMENT_EST
    m_base = cpar[C_BODY_MASS_NOM] + cst[S_BODY_MASS_EST] + kin[K_MARM] - m_hat  # body and links
    u_l = _wz(R, h_links)
    eps = (m_base * phi + _s2(cst, _CH_UL, u_l, tau) + m_hat * psi_m
           + cst[h] * psi_h[0] + cst[h + 1] * psi_h[1] + cst[h + 2] * psi_h[2] - cst[f + 2 * _CH_F + 1])  # (A7)
    _stage_step(cst, _CH_V, v, a)
    _stage_step(cst, _CH_F, F, a)
    _stage_step(cst, _CH_G, g, a)
    _stage_step(cst, _CH_UL, u_l, a)
    _stage_step(cst, _CH_WM, w_m, a)
    for c in range(3):
        _stage_step(cst, _CH_WH + c, R[2][0] * Rt[0][c] + R[2][1] * Rt[1][c] + R[2][2] * Rt[2][c], a)
    return phi, eps, psi_m, psi_h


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
    start = cst[S_EST_INIT] == 0.0
    if start:
        for k in range(nj):
            cst[S_LINK_EST + k] = 0.0
        _start_load(mpar, cpar, cst, mpar[P_M_LOAD])
        cst[S_BODY_MASS_EST] = 0.0
        cst[S_ARM_SAT] = 0.0
        cst[S_GRIPPER_SEEN] = cst[S_GRIPPER]
        cst[S_EST_INIT] = 1.0
    closed = cst[S_GRIPPER] != 0.0
    restart = start
    if closed != (cst[S_GRIPPER_SEEN] != 0.0):
        # gripper edge: closing starts from what the model was told (the loop has just written the
        # belief into mpar, or left it at the open gripper's 0); opening drops the load. The
        # force balance restarts: the total mass has just changed (module docstring)
        _start_load(mpar, cpar, cst, mpar[P_M_LOAD] if closed else 0.0)
        cst[S_GRIPPER_SEEN] = cst[S_GRIPPER]
        restart = True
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
    phi, eps, psi_m, psi_h = _force_balance(y, mpar, cpar, cst, R, kin, restart)
    _gradient(y, mpar, cpar, closed, g_body, ws)
    dt = cpar[C_DT_ATT]
    # anti-windup: a saturated torque was not applied as (A2) computed it, so its tracking error
    # says nothing about the model; the arm's gradient pauses (the force balance goes on)
    arm = 0.0 if cst[S_ARM_SAT] != 0.0 else 1.0
    k_eps = cpar[C_THRUST_GAIN] * eps
    if closed:  # (A4) + (A8), projected onto the capped cone
        gm = cpar[C_GAMMA_LOAD]
        gh = cpar[C_GAMMA_LOAD_MOMENT]
        h = S_LOAD_MOMENT_EST
        kh = gh / gm * k_eps  # Gamma-weighted like (A4), so that (A9) has no cross term
        m_p, h0, h1, h2 = project_load(
            cst[S_LOAD_EST] - dt * (arm * gm * ws[_W_GRAD] + k_eps * psi_m),
            cst[h] - dt * (arm * gh * ws[_W_GRAD + 1] + kh * psi_h[0]),
            cst[h + 1] - dt * (arm * gh * ws[_W_GRAD + 2] + kh * psi_h[1]),
            cst[h + 2] - dt * (arm * gh * ws[_W_GRAD + 3] + kh * psi_h[2]),
            gm, gh, cpar[C_LOAD_OFFSET_MAX], cpar[C_LOAD_MASS_MAX])
        cst[S_LOAD_EST] = m_p
        cst[h] = h0
        cst[h + 1] = h1
        cst[h + 2] = h2
    else:
        lim = cpar[C_LINK_MOMENT_MAX]
        for k in range(nj):
            d_new = cst[S_LINK_EST + k] - dt * arm * cpar[C_GAMMA_LINK] * ws[_W_GRAD + k]
            cst[S_LINK_EST + k] = min(lim, max(-lim, d_new))
        bm = cpar[C_BODY_MASS_ERR_MAX]
        cst[S_BODY_MASS_EST] = min(bm, max(-bm, cst[S_BODY_MASS_EST] - dt * k_eps * phi))  # (A8)
    apply_estimates(mpar, cpar, cst)
    # (A2) on the new estimate: Y p^ - lambda_2 M^ s = the reference RNEA at thdd_r - lambda_2 s
    chain_fk(chain, y[X_TH:xthd], cst[S_LOAD_EST], kin)
    for k in range(nj):
        ws[_W_QDDR + k] -= lam2 * ws[_W_S + k]
    tau = ws[_W_TAU : _W_TAU + nj]
    chain_reference_torque(kin, y[xthd : xthd + nj], ws[_W_QDR : _W_QDR + nj], ws[_W_QDDR : _W_QDDR + nj], g_body,
                           ws[FW_FS : FW_FS + 6 * nj], tau)
    sat = 0.0
    for i in range(nj):
        tau_j[i] = chain_torque_sat(chain, i, tau[i])
        if tau_j[i] != tau[i]:
            sat = 1.0
    cst[S_ARM_SAT] = sat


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
