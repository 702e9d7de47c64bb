"""The 2-DoF arm: kinematics, mass properties and joint dynamics (Eq. 8-12, corrected).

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

from aeromanip._jit import kernel
from aeromanip.model.layout import (
    P_J_HEXA,
    P_JC1,
    P_JC2,
    P_L1,
    P_L2,
    P_LC1,
    P_LC2,
    P_M1,
    P_M2,
    P_M_LOAD,
    P_PIVOT,
)
from aeromanip.model.linalg import Mat3, Vec3, add, cross, dot, mat_add, mat_from_array, scale, vec3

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
def arm_bias(
    trig: Trig, thd, g_body: Vec3, par: np.ndarray, drho: tuple[Positions, Positions]
) -> tuple[float, float]:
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
