"""The exact floating-base plant: hexacopter, two links and the carried load as one multibody tree.

The paper's plant (Eq. 5-6) treats the arm as a quasi-static mass distribution. This one does not:
the links' momentum relative to the body and the coupling of every mass with the body's
acceleration are in, and the arm's joint motion results from the joint torques acting on a
moving, rotating base.

Generalised velocity ``nu = [u, omega, theta_dot]`` (8): ``u = R^T v`` the velocity of O_h in body
axes, ``omega`` the body rate, ``theta_dot`` the joint rates. Projected Newton-Euler (Kane's
equations) over the bodies, all in body axes:

* point masses (link CoMs, the load; the hexacopter's CoM is O_h): the acceleration of a point at
  ``rho(theta)`` is ``a = A nu_dot + c`` with ``A = [I, -[rho x], Jr]`` (``Jr = d rho / d theta``) and
  ``c = omega x u + omega x (omega x rho) + 2 omega x rho_dot + rho_dd0`` (``rho_dd0``: the
  second derivative of ``rho`` at zero joint acceleration);
* link rotations: angular velocity ``Omega = omega + a_dot e1`` (``a = t1`` or ``t1 + t2``),
  angular acceleration ``omega_dot + a_dd e1 + a_dot omega x e1``, inertia
  ``I_B = R_x(a) Jc R_x(a)^T``; the body's own rotation has ``J_hexa``.

``M nu_dot = Q - h`` with ``M = sum m A^T A + sum B^T I B`` and ``h`` the bias (velocity products,
gravity on every mass in body axes, thrust, drag and external loads on the body); ``Q`` has the
joint torques in the ``theta`` rows. ``M`` (8x8, symmetric positive definite) is solved by
Cholesky in a scratch array. Then ``v_dot = R (u_dot + omega x u)``.

Its blocks are the paper's quantities: ``M_ww = J_tot(theta)``, ``M_uu = m_tot I``,
``M_uw = -m_t [zeta x]`` and ``M_thth`` the arm's fixed-base mass matrix, which the tests check.
Drag, wind, rotor lag and limits are those of the paper plant.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, entry
from aeromanip.model.arm import arm_position_partials, arm_positions, arm_trig, rotated_link_inertia
from aeromanip.model.layout import (
    P_DRAG_LIN,
    P_DRAG_ROT,
    P_G,
    P_J_HEXA,
    P_JC1,
    P_JC2,
    P_L1,
    P_L2,
    P_LC1,
    P_LC2,
    P_M1,
    P_M2,
    P_M_HEXA,
    P_M_LOAD,
    X_F,
    X_P,
    X_Q,
    X_TH,
    X_THD,
    X_V,
    X_W,
)
from aeromanip.model.linalg import add, cross, matvec, scale, vec3
from aeromanip.model.paper_plant import D_FORCE, D_TORQUE, D_WIND, joint_torque_sat
from aeromanip.model.rotors import acting_wrench
from aeromanip.quat import quat, quat_derivative, rotate, rotate_inv

N_GEN = 8  # generalised coordinates' velocity: u (3), omega (3), theta_dot (2)
WS_FULL = N_GEN * N_GEN + N_GEN  # scratch the full plant needs: M and the right-hand side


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
def _cholesky_solve(M, r, n: int) -> None:
    """Solve ``M x = r`` in place (``r`` becomes ``x``) for SPD ``M`` (row-major, n x n)."""
    for j in range(n):
        s = M[j * n + j]
        for k in range(j):
            s -= M[j * n + k] * M[j * n + k]
        d = math.sqrt(s)
        M[j * n + j] = d
        for i in range(j + 1, n):
            s = M[i * n + j]
            for k in range(j):
                s -= M[i * n + k] * M[j * n + k]
            M[i * n + j] = s / d
    for i in range(n):  # L y = r
        s = r[i]
        for k in range(i):
            s -= M[i * n + k] * r[k]
        r[i] = s / M[i * n + i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        s = r[i]
        for k in range(i + 1, n):
            s -= M[k * n + i] * r[k]
        r[i] = s / M[i * n + i]


@block
def assemble(x, f_tot, tau_rot, tau_j, dist, par, M, r) -> None:
    """Mass matrix ``M`` (row-major 8x8) and right-hand side ``r = Q - h`` at state ``x`` for a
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
    Jh = ((par[P_J_HEXA], par[P_J_HEXA + 1], par[P_J_HEXA + 2]),
          (par[P_J_HEXA + 3], par[P_J_HEXA + 4], par[P_J_HEXA + 5]),
          (par[P_J_HEXA + 6], par[P_J_HEXA + 7], par[P_J_HEXA + 8]))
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
    disturbances as :func:`aeromanip.model.paper_plant.paper_derivative`, plus scratch ``ws`` of
    length ``>= WS_FULL``."""
    q = quat(x, X_Q)
    w = vec3(x, X_W)
    f_tot, tau = acting_wrench(x, f_cmd, par, X_F, dx)  # rotor lag state or saturated command
    M = ws[0 : N_GEN * N_GEN]
    r = ws[N_GEN * N_GEN : N_GEN * N_GEN + N_GEN]
    assemble(x, f_tot, tau, tau_j, dist, par, M, r)
    _cholesky_solve(M, r, N_GEN)
    u = rotate_inv(q, vec3(x, X_V))
    a = rotate(q, add((r[0], r[1], r[2]), cross(w, u)))
    qd = quat_derivative(q, w)
    for k in range(3):
        dx[X_P + k] = x[X_V + k]
        dx[X_V + k] = a[k]
        dx[X_W + k] = r[3 + k]
    for k in range(4):
        dx[X_Q + k] = qd[k]
    dx[X_TH] = x[X_THD]
    dx[X_TH + 1] = x[X_THD + 1]
    dx[X_THD] = r[6]
    dx[X_THD + 1] = r[7]
