"""The paper's 2-DoF arm in closed form: the test oracle of the general chain (model/chain.py).

The simulation core uses the general chain; this module keeps the paper's closed forms
(Eq. 8-12, corrected), today's 2-link plants (:func:`oracle_paper_derivative`,
:func:`oracle_full_assemble`) and their own small parameter vector ``ORACLE_PARAMS``
(:func:`oracle_params`), so tests can check the general code against an independent derivation.

The arm has two revolute joints with axes parallel to the body x axis, so it swings in the body
y-z plane. Joint 1 sits at the pivot ``r0`` (body axes; Eq. 10 has ``r0 = 0``), and with
``u(a) = [0, cos a, sin a]``:

* ``rho1 = r0 + lc1 u(t1)``                         (Eq. 10a)
* ``rho2 = r0 + l1 u(t1) + lc2 u(t1 + t2)``         (Eq. 10b, corrected)
* ``rhoL = r0 + l1 u(t1) + l2 u(t1 + t2)``          (Eq. 10c, corrected; end effector / load)

``theta = (0, 0)`` is the arm stretched out along +y_b; ``theta = (-pi/2, 0)`` hangs straight down.

Each link's principal inertia ``Jc = diag(jx, jy, jz)`` is given about its centre of mass in link
axes (x: the joint axis, y: along the link). The grasped load is a point mass at the end
effector, present while ``par[P_M_LOAD] > 0``.

The functions take the joint angles as ``trig = arm_trig(theta) = (cos t1, sin t1, cos(t1+t2),
sin(t1+t2))``, so that one plant evaluation computes four trigonometric functions, and return
tuples (vectors; matrices as tuples of rows).
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.layout import Field, Layout
from aeromanip.model.linalg import (
    Mat3,
    Vec3,
    add,
    cross,
    dot,
    mat_add,
    mat_from_array,
    matvec,
    scale,
    solve2,
    solve3,
    vec3,
)
from aeromanip.quat import quat, quat_derivative, rotate_inv, rotmat

ORACLE_PARAMS = Layout(
    "oracle_params",
    "The 2-link closed forms' own parameter vector (tests only; the core uses model/layout.py PARAMS).",
    [
        Field("g", 1, "m/s^2", "gravity"),
        Field("m_hexa", 1, "kg", "body mass"),
        Field("J_hexa", 9, "kg m^2", "body inertia about O_h, body axes, row-major"),
        Field("m1", 1, "kg", "link 1 mass"),
        Field("m2", 1, "kg", "link 2 mass"),
        Field("l1", 1, "m", "link 1 length (joint 1 to joint 2)"),
        Field("l2", 1, "m", "link 2 length (joint 2 to end effector)"),
        Field("lc1", 1, "m", "joint 1 to link 1 centre of mass"),
        Field("lc2", 1, "m", "joint 2 to link 2 centre of mass"),
        Field("Jc1", 3, "kg m^2", "link 1 principal inertia about its CoM in link axes (x joint axis, y along link)"),
        Field("Jc2", 3, "kg m^2", "link 2 principal inertia, as above"),
        Field("pivot", 3, "m", "joint 1 position in body axes (Eq. 10 has 0)"),
        Field("m_load", 1, "kg", "mass currently carried at the end effector"),
        Field("tau_j_max", 2, "N m", "joint torque limits"),
        Field("drag_lin", 1, "N s/m", "linear drag coefficient"),
        Field("drag_rot", 1, "N m s", "rotational drag coefficient"),
    ],
)
P_G = ORACLE_PARAMS.offset("g")
P_M_HEXA = ORACLE_PARAMS.offset("m_hexa")
P_J_HEXA = ORACLE_PARAMS.offset("J_hexa")
P_M1 = ORACLE_PARAMS.offset("m1")
P_M2 = ORACLE_PARAMS.offset("m2")
P_L1 = ORACLE_PARAMS.offset("l1")
P_L2 = ORACLE_PARAMS.offset("l2")
P_LC1 = ORACLE_PARAMS.offset("lc1")
P_LC2 = ORACLE_PARAMS.offset("lc2")
P_JC1 = ORACLE_PARAMS.offset("Jc1")
P_JC2 = ORACLE_PARAMS.offset("Jc2")
P_PIVOT = ORACLE_PARAMS.offset("pivot")
P_M_LOAD = ORACLE_PARAMS.offset("m_load")
P_TAU_J_MAX = ORACLE_PARAMS.offset("tau_j_max")
P_DRAG_LIN = ORACLE_PARAMS.offset("drag_lin")
P_DRAG_ROT = ORACLE_PARAMS.offset("drag_rot")
N_OPAR = ORACLE_PARAMS.size()
# the 2-joint state of the oracle plants (the core's layout with n_joints = 2, rotors not used)
X_P, X_V, X_Q, X_W, X_TH, X_THD = 0, 3, 6, 10, 13, 15
N_X = 17
D_FORCE, D_TORQUE, D_WIND = 0, 3, 6


def oracle_params(cfg, load_attached: bool | None = None) -> np.ndarray:
    """The closed forms' parameter vector of a paper-arm config (``arm.link1`` / ``arm.link2``)."""
    attached = cfg.load.attached if load_attached is None else load_attached
    par = np.zeros(N_OPAR)
    par[P_G] = cfg.environment.gravity
    par[P_M_HEXA] = cfg.body.mass
    par[P_J_HEXA : P_J_HEXA + 9] = np.array(cfg.body.inertia).ravel()
    l1, l2 = cfg.arm.link1, cfg.arm.link2
    par[P_M1], par[P_M2] = l1.mass, l2.mass
    par[P_L1], par[P_L2] = l1.length, l2.length
    par[P_LC1], par[P_LC2] = l1.com, l2.com
    par[P_JC1 : P_JC1 + 3] = l1.inertia
    par[P_JC2 : P_JC2 + 3] = l2.inertia
    par[P_PIVOT : P_PIVOT + 3] = cfg.arm.pivot
    par[P_M_LOAD] = cfg.load.mass if attached else 0.0
    par[P_TAU_J_MAX : P_TAU_J_MAX + 2] = cfg.arm.torque_limit
    par[P_DRAG_LIN] = cfg.drag.linear
    par[P_DRAG_ROT] = cfg.drag.angular
    return par


Trig = tuple[float, float, float, float]
Positions = tuple[Vec3, Vec3, Vec3]


@kernel
def arm_trig(th) -> Trig:
    """``(cos t1, sin t1, cos(t1 + t2), sin(t1 + t2))`` of the joint angles (rad)."""
    return math.cos(th[0]), math.sin(th[0]), math.cos(th[0] + th[1]), math.sin(th[0] + th[1])


@kernel
def arm_positions(trig: Trig, par: np.ndarray) -> Positions:
    """Eq. 10 (corrected): ``(rho1, rho2, rhoL)``, link CoMs and end effector, body axes, m."""
    c1, s1, c12, s12 = trig
    x0 = par[P_PIVOT]
    y0 = par[P_PIVOT + 1]
    z0 = par[P_PIVOT + 2]
    l1 = par[P_L1]
    lc1 = par[P_LC1]
    lc2 = par[P_LC2]
    l2 = par[P_L2]
    return (
        (x0, y0 + lc1 * c1, z0 + lc1 * s1),
        (x0, y0 + l1 * c1 + lc2 * c12, z0 + l1 * s1 + lc2 * s12),
        (x0, y0 + l1 * c1 + l2 * c12, z0 + l1 * s1 + l2 * s12),
    )


@kernel
def arm_position_partials(trig: Trig, par: np.ndarray) -> tuple[Positions, Positions]:
    """``(d rho / d t1, d rho / d t2)``, each ``(rho1', rho2', rhoL')``, body axes, m/rad.

    Uses ``u'(a) = [0, -sin a, cos a]``."""
    c1, s1, c12, s12 = trig
    l1 = par[P_L1]
    lc1 = par[P_LC1]
    lc2 = par[P_LC2]
    l2 = par[P_L2]
    d1 = (
        (0.0, -lc1 * s1, lc1 * c1),
        (0.0, -l1 * s1 - lc2 * s12, l1 * c1 + lc2 * c12),
        (0.0, -l1 * s1 - l2 * s12, l1 * c1 + l2 * c12),
    )
    d2 = (
        (0.0, 0.0, 0.0),
        (0.0, -lc2 * s12, lc2 * c12),
        (0.0, -l2 * s12, l2 * c12),
    )
    return d1, d2


@kernel
def arm_mass(par: np.ndarray) -> float:
    """``m_t = m1 + m2 + m_load`` (the load only while carried), kg."""
    return par[P_M1] + par[P_M2] + par[P_M_LOAD]


@kernel
def arm_com(par: np.ndarray, rho: Positions) -> Vec3:
    """Eq. 9: the centre of mass ``zeta`` of links and load relative to O_h, body axes, m.

    (The paper words zeta as the CoM "of the hexacopter w.r.t. the pivot"; Eq. 9 itself, used
    here, is the CoM of the arm and load w.r.t. O_h.)"""
    m1 = par[P_M1]
    m2 = par[P_M2]
    ml = par[P_M_LOAD]
    return scale(add(add(scale(rho[0], m1), scale(rho[1], m2)), scale(rho[2], ml)), 1.0 / (m1 + m2 + ml))


@kernel
def arm_gravity_torque(R: Mat3, zeta: Vec3, m_t: float, g: float) -> Vec3:
    """Eq. 8 (corrected): ``tau_arm = m_t g (R^T e3) x zeta``, body axes, N m.

    Gravity on mass i is ``m_i R^T (-g e3)`` in body axes, so its torque about O_h summed over
    the arm is ``m_t zeta x (-g R^T e3)``. The printed ``m_arm g zeta x R e3`` has the opposite
    sign (and a world-axes vector), which doubles the tilt it should cancel."""
    return scale(cross(R[2], zeta), m_t * g)  # R^T e3 is the third row of R


@kernel
def gravity_in_body(R: Mat3, g: float) -> Vec3:
    """``g_body = R^T (-g e3)``, gravity in body axes, m/s^2."""
    return (-g * R[2][0], -g * R[2][1], -g * R[2][2])


@kernel
def point_inertia(m: float, r: Vec3) -> Mat3:
    """``m (|r|^2 I - r r^T) = -m [r x]^2``: Huygens-Steiner, the sign Eq. 12 prints wrong."""
    rr = dot(r, r)
    return (
        (m * (rr - r[0] * r[0]), -m * r[0] * r[1], -m * r[0] * r[2]),
        (-m * r[1] * r[0], m * (rr - r[1] * r[1]), -m * r[1] * r[2]),
        (-m * r[2] * r[0], -m * r[2] * r[1], m * (rr - r[2] * r[2])),
    )


@kernel
def point_inertia_partial(m: float, r: Vec3, dr: Vec3) -> Mat3:
    """``d/ds [m (|r|^2 I - r r^T)] = m (2 r.r' I - r' r^T - r r'^T)`` for ``r' = dr``."""
    d = 2.0 * dot(r, dr)
    return (
        (m * (d - 2.0 * dr[0] * r[0]), -m * (dr[0] * r[1] + r[0] * dr[1]), -m * (dr[0] * r[2] + r[0] * dr[2])),
        (-m * (dr[1] * r[0] + r[1] * dr[0]), m * (d - 2.0 * dr[1] * r[1]), -m * (dr[1] * r[2] + r[1] * dr[2])),
        (-m * (dr[2] * r[0] + r[2] * dr[0]), -m * (dr[2] * r[1] + r[2] * dr[1]), m * (d - 2.0 * dr[2] * r[2])),
    )


@kernel
def rotated_link_inertia(jc: Vec3, c: float, s: float) -> Mat3:
    """Eq. 12 (corrected): ``R_x(a) diag(jc) R_x(a)^T`` with ``c, s = cos a, sin a``; ``R_x(a)``
    maps the link's y axis onto ``u(a)`` (link axes to body axes)."""
    yz = c * s * (jc[1] - jc[2])
    return (
        (jc[0], 0.0, 0.0),
        (0.0, c * c * jc[1] + s * s * jc[2], yz),
        (0.0, yz, s * s * jc[1] + c * c * jc[2]),
    )


@kernel
def rotated_link_inertia_partial(jc: Vec3, c: float, s: float) -> Mat3:
    """``d/da [R_x(a) diag(jc) R_x(a)^T]`` with ``c, s = cos a, sin a``."""
    d = jc[1] - jc[2]
    s2 = 2.0 * s * c * d
    c2 = (c * c - s * s) * d
    return ((0.0, 0.0, 0.0), (0.0, -s2, c2), (0.0, c2, s2))


@kernel
def inertia_total(trig: Trig, par: np.ndarray, rho: Positions) -> Mat3:
    """Eq. 11-12 (corrected): ``J_tot(theta)`` about O_h in body axes, kg m^2, full 3x3.

    ``J_tot = J_hexa + sum_i [R_x(a_i) Jc_i R_x(a_i)^T - m_i [rho_i x]^2] - m_load [rhoL x]^2``
    with ``a_1 = t1``, ``a_2 = t1 + t2``. Eq. 11 omits the load; Eq. 12 has the sign of the
    parallel-axis term and the transpose on ``R_x`` wrong. ``rho`` from :func:`arm_positions`."""
    c1, s1, c12, s12 = trig
    J = mat_from_array(par, P_J_HEXA)
    J = mat_add(J, rotated_link_inertia(vec3(par, P_JC1), c1, s1))
    J = mat_add(J, rotated_link_inertia(vec3(par, P_JC2), c12, s12))
    J = mat_add(J, point_inertia(par[P_M1], rho[0]))
    J = mat_add(J, point_inertia(par[P_M2], rho[1]))
    return mat_add(J, point_inertia(par[P_M_LOAD], rho[2]))


@kernel
def inertia_partials(
    trig: Trig, par: np.ndarray, rho: Positions, drho: tuple[Positions, Positions]
) -> tuple[Mat3, Mat3]:
    """``(dJ_tot/dt1, dJ_tot/dt2)``: Eq. 6's ``D_theta J_tot``, analytic, kg m^2/rad.

    ``rho`` from :func:`arm_positions`, ``drho`` from :func:`arm_position_partials`."""
    c1, s1, c12, s12 = trig
    m1 = par[P_M1]
    m2 = par[P_M2]
    ml = par[P_M_LOAD]
    d_link2 = rotated_link_inertia_partial(vec3(par, P_JC2), c12, s12)
    D1 = mat_add(rotated_link_inertia_partial(vec3(par, P_JC1), c1, s1), d_link2)
    D1 = mat_add(D1, point_inertia_partial(m1, rho[0], drho[0][0]))
    D1 = mat_add(D1, point_inertia_partial(m2, rho[1], drho[0][1]))
    D1 = mat_add(D1, point_inertia_partial(ml, rho[2], drho[0][2]))
    D2 = mat_add(d_link2, point_inertia_partial(m2, rho[1], drho[1][1]))
    D2 = mat_add(D2, point_inertia_partial(ml, rho[2], drho[1][2]))
    return D1, D2


@kernel
def inertia_rate(D: tuple[Mat3, Mat3], thd) -> Mat3:
    """``J_dot = [[D_theta J_tot]] theta_dot = D1 thd1 + D2 thd2`` (Eq. 6), kg m^2/s."""
    a = thd[0]
    b = thd[1]
    D1, D2 = D
    return (
        add(scale(D1[0], a), scale(D2[0], b)),
        add(scale(D1[1], a), scale(D2[1], b)),
        add(scale(D1[2], a), scale(D2[2], b)),
    )


@kernel
def arm_mass_matrix(trig: Trig, par: np.ndarray) -> tuple[float, float, float]:
    """Joint-space mass matrix of the arm on a fixed body, as ``(M11, M12, M22)``, kg m^2.

    Link 2 and the carried load form one body: ``a2 = jx2 + m2 lc2^2 + mL l2^2`` about joint 2,
    ``a3 = l1 (m2 lc2 + mL l2)``, ``a1 = jx1 + m1 lc1^2 + (m2 + mL) l1^2``;
    ``M = [[a1 + a2 + 2 a3 cos t2, a2 + a3 cos t2], [a2 + a3 cos t2, a2]]``."""
    c1, s1, c12, s12 = trig
    m2 = par[P_M2]
    ml = par[P_M_LOAD]
    l1 = par[P_L1]
    l2 = par[P_L2]
    lc1 = par[P_LC1]
    lc2 = par[P_LC2]
    a1 = par[P_JC1] + par[P_M1] * lc1 * lc1 + (m2 + ml) * l1 * l1
    a2 = par[P_JC2] + m2 * lc2 * lc2 + ml * l2 * l2
    a3 = l1 * (m2 * lc2 + ml * l2)
    c2 = c12 * c1 + s12 * s1  # cos t2
    return a1 + a2 + 2.0 * a3 * c2, a2 + a3 * c2, a2


@kernel
def arm_bias(trig: Trig, thd, g_body: Vec3, par: np.ndarray, drho: tuple[Positions, Positions]) -> tuple[float, float]:
    """Coriolis/centrifugal plus gravity joint torques ``C(theta, theta_dot) theta_dot + G``, N m.

    The arm on a body that is held still obeys ``M(theta) theta_dd + bias = tau_joint``. Gravity
    is taken in body axes, ``g_body = R^T (-g e3)``, so it depends on attitude:
    ``G_k = -sum_i m_i g_body . d rho_i / d theta_k``. ``drho`` from :func:`arm_position_partials`."""
    c1, s1, c12, s12 = trig
    m1 = par[P_M1]
    m2 = par[P_M2]
    ml = par[P_M_LOAD]
    h = par[P_L1] * (m2 * par[P_LC2] + ml * par[P_L2]) * (s12 * c1 - c12 * s1)  # a3 sin t2
    d1, d2 = drho
    g1 = -(m1 * dot(g_body, d1[0]) + m2 * dot(g_body, d1[1]) + ml * dot(g_body, d1[2]))
    g2 = -(m2 * dot(g_body, d2[1]) + ml * dot(g_body, d2[2]))
    return -h * (2.0 * thd[0] * thd[1] + thd[1] * thd[1]) + g1, h * thd[0] * thd[0] + g2


@kernel
def inertia_rate_times(trig: Trig, par: np.ndarray, rho: Positions, drho: tuple[Positions, Positions], thd, w) -> Vec3:
    """``J_dot omega`` (kg m^2/s^2), evaluated without forming ``J_dot``.

    With the point velocities ``v_i = drho_i/dt1 thd1 + drho_i/dt2 thd2``,
    ``J_dot omega = sum_i m_i [2 (rho_i.v_i) omega - v_i (rho_i.omega) - rho_i (v_i.omega)]``
    plus the link rotation terms ``a_dot_i d/da(R_x Jc_i R_x^T) omega``. Equal to
    ``inertia_rate(inertia_partials(...), thd) @ omega`` (a test checks it) at about a third of
    the cost, which is why the plant uses it."""
    c1, s1, c12, s12 = trig
    a1 = thd[0]
    a2 = thd[0] + thd[1]
    d1, d2 = drho
    out = (0.0, 0.0, 0.0)
    masses = (par[P_M1], par[P_M2], par[P_M_LOAD])
    for i in range(3):
        r = rho[i]
        v = add(scale(d1[i], thd[0]), scale(d2[i], thd[1]))
        m = masses[i]
        term = add(scale(w, 2.0 * dot(r, v)), scale(add(scale(v, dot(r, w)), scale(r, dot(v, w))), -1.0))
        out = add(out, scale(term, m))
    L1 = rotated_link_inertia_partial(vec3(par, P_JC1), c1, s1)
    L2 = rotated_link_inertia_partial(vec3(par, P_JC2), c12, s12)
    lw1 = (0.0, L1[1][1] * w[1] + L1[1][2] * w[2], L1[2][1] * w[1] + L1[2][2] * w[2])
    lw2 = (0.0, L2[1][1] * w[1] + L2[1][2] * w[2], L2[2][1] * w[1] + L2[2][2] * w[2])
    return add(out, add(scale(lw1, a1), scale(lw2, a2)))


# ---------------------------------------------------------------- today's 2-link plants (oracles)

N_GEN = 8


@kernel
def joint_torque_sat(tau: float, k: int, par: np.ndarray) -> float:
    """Joint torque limit ``|tau_k| <= tau_max_k`` (N m)."""
    lim = par[P_TAU_J_MAX + k]
    return min(lim, max(-lim, tau))


@block
def oracle_paper_derivative(x, f_tot: float, tau, tau_j, dist, par, dx) -> None:
    """Today's (pre-chain) 2-link paper plant, Eq. 5-6 corrected: ``dx[0:17]`` (rigid body and
    joints; the caller handles rotors) for the acting collective thrust ``f_tot`` (N, along z_b)
    and rotor torque ``tau`` (N m); ``par`` from :func:`oracle_params`."""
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


@block
def _add_point_body(M, r, m, rho, j1, j2, rdd0, w, u, thd, gb) -> None:
    """Add a point mass ``m`` at ``rho`` (Jacobian columns ``j1``, ``j2``) to ``M`` and to the
    right-hand side ``r = Q - h`` (gravity ``m gb`` acts on it).

    With ``A = [I, -[rho x], Jr]``: ``A^T A`` has the blocks ``I``, ``-[rho x]``, ``Jr``,
    ``|rho|^2 I - rho rho^T``, ``rho x Jr`` and ``Jr^T Jr``; ``A^T f = [f, rho x f, Jr^T f]``."""
    rho_dot = add(scale(j1, thd[0]), scale(j2, thd[1]))
    c = add(add(cross(w, u), cross(w, cross(w, rho))), add(scale(cross(w, rho_dot), 2.0), rdd0))
    f = (m * (gb[0] - c[0]), m * (gb[1] - c[1]), m * (gb[2] - c[2]))  # F - m c
    tf = cross(rho, f)
    n = N_GEN
    for i in range(3):
        r[i] += f[i]
        r[3 + i] += tf[i]
        M[i * n + i] += m
    r[6] += j1[0] * f[0] + j1[1] * f[1] + j1[2] * f[2]
    r[7] += j2[0] * f[0] + j2[1] * f[1] + j2[2] * f[2]
    # u-omega block: m (-[rho x]) and its transpose
    x, y, z = rho[0], rho[1], rho[2]
    skew = ((0.0, z, -y), (-z, 0.0, x), (y, -x, 0.0))  # -[rho x]
    rr = x * x + y * y + z * z
    c1 = cross(rho, j1)
    c2 = cross(rho, j2)
    for i in range(3):
        for k in range(3):
            M[i * n + 3 + k] += m * skew[i][k]
            M[(3 + k) * n + i] += m * skew[i][k]
            M[(3 + i) * n + 3 + k] += m * ((rr if i == k else 0.0) - rho[i] * rho[k])
        M[i * n + 6] += m * j1[i]
        M[6 * n + i] += m * j1[i]
        M[i * n + 7] += m * j2[i]
        M[7 * n + i] += m * j2[i]
        M[(3 + i) * n + 6] += m * c1[i]
        M[6 * n + 3 + i] += m * c1[i]
        M[(3 + i) * n + 7] += m * c2[i]
        M[7 * n + 3 + i] += m * c2[i]
    j11 = m * (j1[0] * j1[0] + j1[1] * j1[1] + j1[2] * j1[2])
    j12 = m * (j1[0] * j2[0] + j1[1] * j2[1] + j1[2] * j2[2])
    j22 = m * (j2[0] * j2[0] + j2[1] * j2[1] + j2[2] * j2[2])
    M[6 * n + 6] += j11
    M[6 * n + 7] += j12
    M[7 * n + 6] += j12
    M[7 * n + 7] += j22


@block
def _add_link_rotation(M, r, IB, adot, s2: float, w) -> None:
    """Add a link's rotation: inertia ``IB`` (body axes), relative rate ``adot`` about e1, and
    ``s2`` (0 for link 1, 1 for link 2: whether theta2 turns it)."""
    Om = (w[0] + adot, w[1], w[2])
    d = scale(cross(w, (1.0, 0.0, 0.0)), adot)
    e = add(matvec(IB, d), cross(Om, matvec(IB, Om)))  # bias torque, body axes
    s = (1.0, s2)
    for i in range(3):
        r[3 + i] -= e[i]
        for k in range(3):
            M[(3 + i) * N_GEN + 3 + k] += IB[i][k]
    for j in range(2):
        if s[j] != 0.0:
            r[6 + j] -= e[0]
            for i in range(3):
                M[(3 + i) * N_GEN + 6 + j] += IB[i][0]
                M[(6 + j) * N_GEN + 3 + i] += IB[i][0]
            for k in range(2):
                if s[k] != 0.0:
                    M[(6 + j) * N_GEN + 6 + k] += IB[0][0]


@block
def oracle_full_assemble(x, f_tot, tau_rot, tau_j, dist, par, M, r) -> None:
    """Today's (pre-chain) exact 2-link floating-base system: mass matrix ``M`` (row-major 8x8)
    and right-hand side ``r = Q - h`` at state ``x`` for a
    collective thrust ``f_tot`` (N) and rotor torque ``tau_rot`` (body, N m); see module doc."""
    q = quat(x, X_Q)
    w = vec3(x, X_W)
    thd = (x[X_THD], x[X_THD + 1])
    v = vec3(x, X_V)
    u = rotate_inv(q, v)
    g = par[P_G]
    gb = rotate_inv(q, (0.0, 0.0, -g))
    for i in range(N_GEN * N_GEN):
        M[i] = 0.0
    # loads on the body at O_h: thrust, drag (on the whole vehicle, as in the paper plant), external
    cv = par[P_DRAG_LIN]
    fw = (
        -cv * (v[0] - dist[D_WIND]) + dist[D_FORCE],
        -cv * (v[1] - dist[D_WIND + 1]) + dist[D_FORCE + 1],
        -cv * (v[2] - dist[D_WIND + 2]) + dist[D_FORCE + 2],
    )
    fb = rotate_inv(q, fw)
    cw = par[P_DRAG_ROT]
    for i in range(3):
        r[i] = fb[i]
        r[3 + i] = tau_rot[i] - cw * w[i] + dist[D_TORQUE + i]
    r[2] += f_tot
    r[6] = joint_torque_sat(tau_j[0], 0, par)
    r[7] = joint_torque_sat(tau_j[1], 1, par)
    # the body: point mass at O_h and its rotation
    zero = (0.0, 0.0, 0.0)
    _add_point_body(M, r, par[P_M_HEXA], zero, zero, zero, zero, w, u, thd, gb)
    Jh = (
        (par[P_J_HEXA], par[P_J_HEXA + 1], par[P_J_HEXA + 2]),
        (par[P_J_HEXA + 3], par[P_J_HEXA + 4], par[P_J_HEXA + 5]),
        (par[P_J_HEXA + 6], par[P_J_HEXA + 7], par[P_J_HEXA + 8]),
    )
    gyro = cross(w, matvec(Jh, w))
    for i in range(3):
        r[3 + i] -= gyro[i]
        for k in range(3):
            M[(3 + i) * N_GEN + 3 + k] += Jh[i][k]
    # the arm: link CoMs and the load as point masses, link rotations
    trig = arm_trig((x[X_TH], x[X_TH + 1]))
    c1, s1, c12, s12 = trig
    rho = arm_positions(trig, par)
    d1, d2 = arm_position_partials(trig, par)
    w1 = thd[0] * thd[0]
    w12 = (thd[0] + thd[1]) * (thd[0] + thd[1])
    l1 = par[P_L1]
    # second derivatives at zero joint acceleration: -a t1d^2 u(t1) - c (t1d + t2d)^2 u(t1 + t2)
    lc1 = par[P_LC1]
    rdd1 = (0.0, -lc1 * w1 * c1, -lc1 * w1 * s1)
    lc2 = par[P_LC2]
    rdd2 = (0.0, -l1 * w1 * c1 - lc2 * w12 * c12, -l1 * w1 * s1 - lc2 * w12 * s12)
    l2 = par[P_L2]
    rddl = (0.0, -l1 * w1 * c1 - l2 * w12 * c12, -l1 * w1 * s1 - l2 * w12 * s12)
    _add_point_body(M, r, par[P_M1], rho[0], d1[0], d2[0], rdd1, w, u, thd, gb)
    _add_point_body(M, r, par[P_M2], rho[1], d1[1], d2[1], rdd2, w, u, thd, gb)
    if par[P_M_LOAD] > 0.0:
        _add_point_body(M, r, par[P_M_LOAD], rho[2], d1[2], d2[2], rddl, w, u, thd, gb)
    _add_link_rotation(M, r, rotated_link_inertia(vec3(par, P_JC1), c1, s1), thd[0], 0.0, w)
    _add_link_rotation(M, r, rotated_link_inertia(vec3(par, P_JC2), c12, s12), thd[0] + thd[1], 1.0, w)


@block
def oracle_computed_torque(th, thd, th_r, thd_r, thdd_r, q, par, kp: float, kd: float) -> tuple[float, float]:
    """Today's (pre-chain) 2-link computed torque (N m), saturated: ``M (thdd_r + Kd e_dot + Kp e)
    + C thd + G`` with the closed forms above; ``par`` from :func:`oracle_params`."""
    trig = arm_trig(th)
    m11, m12, m22 = arm_mass_matrix(trig, par)
    b0, b1 = arm_bias(trig, thd, gravity_in_body(rotmat(q), par[P_G]), par, arm_position_partials(trig, par))
    v0 = thdd_r[0] + kd * (thd_r[0] - thd[0]) + kp * (th_r[0] - th[0])
    v1 = thdd_r[1] + kd * (thd_r[1] - thd[1]) + kp * (th_r[1] - th[1])
    lim0 = par[P_TAU_J_MAX]
    lim1 = par[P_TAU_J_MAX + 1]
    return (
        min(lim0, max(-lim0, m11 * v0 + m12 * v1 + b0)),
        min(lim1, max(-lim1, m12 * v0 + m22 * v1 + b1)),
    )
