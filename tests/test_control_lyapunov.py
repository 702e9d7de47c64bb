"""Eq. 32-37: the ideal (unfiltered) backstepping law makes V2_dot = -eps~^T K1 eps~ - omega~^T K2 omega~
*exactly* on the paper plant (Eq. 5-6 corrected), with the arm moving fast; dropping the J_dot terms
breaks the identity by exactly the terms the derivation predicts.

The closed loop is integrated here with the law evaluated continuously (inside the derivative at
every RK4 stage), so no zero-order hold blurs the identity:

* q_d(t) = rotation by a(t) = A sin(w t) about a fixed unit axis n, so omega_d = n a_dot and
  omega_d_dot = n a_ddot are exact (a rotation about a fixed axis has equal body and world rates);
* tau from ``backstepping_torque`` with omega_c = ``virtual_rate``, omega_c_dot =
  ``virtual_rate_derivative``, exact J_tot, J_dot and tau_arm from the plant's own parameters,
  fed to the plant through the external-torque slot of ``dist``;
* the rotors give uniform hover thrust, which has zero torque (Eq. 7: sum y_i = sum x_i = sum
  s_i = 0 for the hexacopter), drag and rotor lag are off: the plant is exactly Eq. 5-6;
* the joints follow a fast sinusoid (1.2 Hz, joint rates up to ~8 rad/s) by computed torque,
  evaluated continuously too.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from aeromanip.control.attitude import attitude_error, backstepping_torque, virtual_rate, virtual_rate_derivative
from aeromanip.model.arm import (
    P_G,
    P_M_HEXA,
    arm_com,
    arm_gravity_torque,
    arm_mass,
    arm_position_partials,
    arm_positions,
    arm_trig,
    inertia_partials,
    inertia_rate,
    inertia_total,
    oracle_computed_torque,
    oracle_params,
)
from aeromanip.model.layout import X_Q, X_TH, X_W, x_thd
from aeromanip.model.paper_plant import WS_PAPER, paper_derivative
from aeromanip.model.params import build_params, initial_state
from aeromanip.quat import quat_from_axis_angle, rotmat
from control_helpers import cfg_of

EXACT_PLANT = ("drag.linear=0", "drag.angular=0", "rotors.time_constant=0")
K1 = (10.0, 10.0, 6.0)  # paper.toml [control.attitude]
K2 = (4.0, 4.0, 4.0)
LAW_EXACT = 0  # Eq. 36 as corrected
LAW_NO_JDOT = 1  # use_jdot=False: drops -Upsilon's J_dot omega_c and the 1/2 J_dot omega~ term
LAW_NO_HALF_JDOT = 2  # drops only 1/2 J_dot omega~ (J_dot omega_c added back in the test)
DURATION = 2.0
X_THD = x_thd(2)  # the paper arm's two joints
# The law's model (J_tot, J_dot, tau_arm, computed torque) is the 2-link closed form of
# model/arm.py on its own parameters ``opar``; the plant is the general chain on ``par``.


@numba.njit(cache=True)
def _desired(t, ref):
    """q_d, omega_d, omega_d_dot of the rotation by A sin(W t) about the unit axis ref[0:3]."""
    A = ref[3]
    W = ref[4]
    a = A * math.sin(W * t)
    ad = A * W * math.cos(W * t)
    add = -A * W * W * math.sin(W * t)
    n = (ref[0], ref[1], ref[2])
    return quat_from_axis_angle(n, a), (n[0] * ad, n[1] * ad, n[2] * ad), (n[0] * add, n[1] * add, n[2] * add)


@numba.njit(cache=True)
def _mv(M, v):
    return (
        M[0][0] * v[0] + M[0][1] * v[1] + M[0][2] * v[2],
        M[1][0] * v[0] + M[1][1] * v[1] + M[1][2] * v[2],
        M[2][0] * v[0] + M[2][1] * v[1] + M[2][2] * v[2],
    )


@numba.njit(cache=True)
def _law(t, x, par, k1, k2, ref, law):
    """The ideal law at (t, x): returns tau and the quantities V2 is made of."""
    qd, wd, wdd = _desired(t, ref)
    q = (x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3])
    w = (x[X_W], x[X_W + 1], x[X_W + 2])
    th = (x[X_TH], x[X_TH + 1])
    thd = (x[X_THD], x[X_THD + 1])
    qe = attitude_error(q, qd)
    wc = virtual_rate(qe, wd, k1)
    wcd = virtual_rate_derivative(qe, w, wd, wdd, k1)
    trig = arm_trig(th)
    rho = arm_positions(trig, par)
    J = inertia_total(trig, par, rho)
    Jd = inertia_rate(inertia_partials(trig, par, rho, arm_position_partials(trig, par)), thd)
    tau_arm = arm_gravity_torque(rotmat(q), arm_com(par, rho), arm_mass(par), par[P_G])
    tau = backstepping_torque(qe, w, wc, wcd, J, Jd, tau_arm, k2, law == LAW_EXACT, True)
    if law == LAW_NO_HALF_JDOT:
        jwc = _mv(Jd, wc)
        tau = (tau[0] + jwc[0], tau[1] + jwc[1], tau[2] + jwc[2])
    return tau, qe, wc, wcd, J, Jd


@numba.njit(cache=True)
def _arm_ref(t, arm):
    """theta_r = c + B sin(W t) per joint: arm = [c1, c2, B1, B2, W]."""
    W = arm[4]
    s = math.sin(W * t)
    c = math.cos(W * t)
    return (
        (arm[0] + arm[2] * s, arm[1] + arm[3] * s),
        (arm[2] * W * c, arm[3] * W * c),
        (-arm[2] * W * W * s, -arm[3] * W * W * s),
    )


@numba.njit(cache=True)
def _closed_loop_derivative(t, x, par, opar, k1, k2, ref, arm, law, f_cmd, tau_j, dist, dx, ws):
    tau, qe, wc, wcd, J, Jd = _law(t, x, opar, k1, k2, ref, law)
    r, rd, rdd = _arm_ref(t, arm)
    q = (x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3])
    a, b = oracle_computed_torque((x[X_TH], x[X_TH + 1]), (x[X_THD], x[X_THD + 1]), r, rd, rdd, q, opar, 100.0,
                                  20.0)
    tau_j[0] = a
    tau_j[1] = b
    dist[3] = tau[0]
    dist[4] = tau[1]
    dist[5] = tau[2]
    paper_derivative(x, f_cmd, tau_j, dist, par, dx, ws)


@numba.njit(cache=True)
def _log_row(t, x, par, k1, k2, ref, law, row):
    """t, V2 (Eq. 32), V2_dot of Eq. 37, w~^T J_dot w~ / 2, w~^T J_dot w_c, w_c (3), w_c_dot (3)."""
    tau, qe, wc, wcd, J, Jd = _law(t, x, par, k1, k2, ref, law)
    wt = (x[X_W] - wc[0], x[X_W + 1] - wc[1], x[X_W + 2] - wc[2])
    Jwt = _mv(J, wt)
    Jdwt = _mv(Jd, wt)
    Jdwc = _mv(Jd, wc)
    row[0] = t
    row[1] = (
        qe[1] ** 2
        + qe[2] ** 2
        + qe[3] ** 2
        + (1.0 - qe[0]) ** 2
        + 0.5 * (wt[0] * Jwt[0] + wt[1] * Jwt[1] + wt[2] * Jwt[2])
    )
    row[2] = -(k1[0] * qe[1] ** 2 + k1[1] * qe[2] ** 2 + k1[2] * qe[3] ** 2) - (
        k2[0] * wt[0] ** 2 + k2[1] * wt[1] ** 2 + k2[2] * wt[2] ** 2
    )
    row[3] = 0.5 * (wt[0] * Jdwt[0] + wt[1] * Jdwt[1] + wt[2] * Jdwt[2])
    row[4] = wt[0] * Jdwc[0] + wt[1] * Jdwc[1] + wt[2] * Jdwc[2]
    for i in range(3):
        row[5 + i] = wc[i]
        row[8 + i] = wcd[i]


@numba.njit(cache=True)
def _simulate(x0, par, opar, k1, k2, ref, arm, law, dt, n):
    """Classical RK4 of the continuous closed loop; log rows (see _log_row) then the state."""
    nx = x0.shape[0]
    x = x0.copy()
    log = np.zeros((n + 1, 11 + nx))
    kb = np.zeros((4, nx))
    f_cmd = np.full(6, (opar[P_M_HEXA] + arm_mass(opar)) * opar[P_G] / 6.0)
    ws = np.zeros(WS_PAPER)
    tau_j = np.zeros(2)
    dist = np.zeros(9)
    for k in range(n + 1):
        t = k * dt
        _log_row(t, x, opar, k1, k2, ref, law, log[k])
        log[k, 11:] = x
        if k == n:
            break
        h = 0.5 * dt
        _closed_loop_derivative(t, x, par, opar, k1, k2, ref, arm, law, f_cmd, tau_j, dist, kb[0], ws)
        _closed_loop_derivative(t + h, x + h * kb[0], par, opar, k1, k2, ref, arm, law, f_cmd, tau_j, dist, kb[1], ws)
        _closed_loop_derivative(t + h, x + h * kb[1], par, opar, k1, k2, ref, arm, law, f_cmd, tau_j, dist, kb[2], ws)
        _closed_loop_derivative(t + dt, x + dt * kb[2], par, opar, k1, k2, ref, arm, law, f_cmd, tau_j, dist, kb[3], ws)
        x = x + dt / 6.0 * (kb[0] + 2.0 * kb[1] + 2.0 * kb[2] + kb[3])
        x[X_Q : X_Q + 4] /= math.sqrt(x[X_Q] ** 2 + x[X_Q + 1] ** 2 + x[X_Q + 2] ** 2 + x[X_Q + 3] ** 2)
    return log


def _problem():
    """Plant parameters, initial state and references (deterministic)."""
    par = build_params(cfg_of(*EXACT_PLANT))
    opar = oracle_params(cfg_of(*EXACT_PLANT))
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    ref = np.array([axis[0], axis[1], axis[2], 0.6, 3.0])  # 0.6 rad amplitude at 3 rad/s
    arm = np.array([-0.6, 1.2, 0.9, -1.1, 2 * np.pi * 1.2])  # +-52 deg / +-63 deg at 1.2 Hz
    x0 = initial_state(cfg_of(*EXACT_PLANT), par)
    # 100 deg initial error (q_d(0) = identity) about a skew axis
    x0[X_Q : X_Q + 4] = quat_from_axis_angle((0.3, 1.0, -0.4), np.radians(100.0))
    x0[X_TH : X_TH + 2] = arm[0:2]
    x0[X_THD : X_THD + 2] = arm[2:4] * arm[4]  # on the reference from the start
    # body rate: omega_c(0) plus an offset, so that omega~(0) != 0 but V2(0) < 2 (see test)
    qe0 = attitude_error(tuple(x0[X_Q : X_Q + 4]), (1.0, 0.0, 0.0, 0.0))
    wc0 = np.array(virtual_rate(qe0, tuple(axis * ref[3] * ref[4]), K1))
    x0[X_W : X_W + 3] = wc0 + np.array([0.5, -0.8, 1.0])
    return x0, par, opar, ref, arm


_CACHE: dict = {}


def _run(law: int, dt: float) -> np.ndarray:
    key = (law, dt)
    if key not in _CACHE:
        x0, par, opar, ref, arm = _problem()
        _CACHE[key] = _simulate(x0, par, opar, K1, K2, ref, arm, law, dt, int(round(DURATION / dt)))
    return _CACHE[key]


def _d4(v: np.ndarray, dt: float) -> np.ndarray:
    """Fourth-order central difference (interior points 2..n-3)."""
    return (-v[4:] + 8.0 * v[3:-1] - 8.0 * v[1:-3] + v[:-4]) / (12.0 * dt)


def test_v2_never_increases_and_arm_is_fast():
    log = _run(LAW_EXACT, 1e-3)
    V = log[:, 1]
    # V1 = eps~^2 + (1 - eta~)^2 = 2 (1 - eta~) for a unit quaternion with eta~ >= 0, so V2(0) < 2
    # keeps eta~ > 0 along the run (V1 <= V2 <= V2(0)): no hemisphere switch can occur.
    assert V[0] < 2.0
    # integration error of RK4 at dt = 1 ms is ~(lambda dt)^5 ~ 1e-9 relative per step at most for
    # closed-loop rates lambda <~ 40/s; an increase beyond that would contradict Eq. 37
    inc = np.diff(V) / V[:-1]
    assert inc.max() <= 1e-9, inc.max()
    assert V[-1] < 1e-5 * V[0]  # and it does converge
    # the arm really moves fast: joint rates of several rad/s over wide angles (J_dot is large)
    thd = log[:, 11 + X_THD : 11 + X_THD + 2]
    assert np.abs(thd).max(axis=0).min() > 5.0
    th = log[:, 11 + X_TH : 11 + X_TH + 2]
    assert np.ptp(th, axis=0).min() > np.radians(90.0)


def test_v2_dot_matches_eq37():
    """d/dt V2 (central differences of the logged V2) = -eps~^T K1 eps~ - omega~^T K2 omega~."""
    dt = 1e-3
    log = _run(LAW_EXACT, dt)
    V, vdot = log[:, 1], log[:, 2]
    assert np.all(vdot[:-1] < 0.0)
    # 4th-order stencil: truncation dt^4 / 30 |V^(5)| ~ (lambda dt)^4 / 30 |V_dot| ~ 1e-7 relative for
    # lambda ~ 40/s; 1e-6 leaves a factor ~10. A wrong law leaves O(1) relative residuals.
    res = _d4(V, dt) - vdot[2:-2]
    assert np.max(np.abs(res) / np.abs(vdot[2:-2])) < 1e-6
    # plain 2nd-order central difference: truncation dt^2 / 6 |V'''| ~ (lambda dt)^2 / 6 ~ 3e-4 relative
    res2 = (V[2:] - V[:-2]) / (2 * dt) - vdot[1:-1]
    assert np.max(np.abs(res2)) < 2e-3 * np.abs(vdot).max()
    # the residual is truncation error only: halving dt divides it by ~2^4 = 16
    log_h = _run(LAW_EXACT, dt / 2)
    res_h = _d4(log_h[:, 1], dt / 2) - log_h[2:-2, 2]
    assert np.abs(res).max() / np.abs(res_h).max() > 8.0


def test_virtual_rate_derivative_is_the_time_derivative_of_omega_c():
    """The analytic omega_c_dot the ideal law uses equals d/dt omega_c along the run."""
    dt = 1e-3
    log = _run(LAW_EXACT, dt)
    wc, wcd = log[:, 5:8], log[:, 8:11]
    num = np.vstack([_d4(wc[:, i], dt) for i in range(3)]).T
    # same truncation argument as above (measured 2e-9 of the largest omega_c_dot of the run)
    assert np.abs(num - wcd[2:-2]).max() < 1e-7 * np.abs(wcd).max()


@pytest.mark.parametrize("law", [LAW_NO_JDOT, LAW_NO_HALF_JDOT])
def test_dropping_jdot_terms_breaks_the_identity(law):
    """Without the J_dot terms the Eq. 37 identity fails by exactly what the derivation predicts:
    V2_dot - (Eq. 37) = -omega~^T J_dot (omega_c + omega~/2) with use_jdot=False, and
    -1/2 omega~^T J_dot omega~ when only the 1/2 J_dot omega~ term is dropped."""
    dt = 1e-3
    log = _run(law, dt)
    V, vdot, half, cross = log[:, 1], log[:, 2], log[:, 3], log[:, 4]
    res = _d4(V, dt) - vdot[2:-2]
    predicted = (-half - cross) if law == LAW_NO_JDOT else -half
    scale = np.abs(vdot).max()
    # the prediction holds to the stencil's truncation error, as for the exact law (measured 3e-8 of
    # scale at dt = 1 ms; bound 1e-6 as in test_v2_dot_matches_eq37)
    assert np.abs(res - predicted[2:-2]).max() < 1e-6 * scale
    # ... and the residual is far from zero: of the size of omega~^T J_dot omega~ / 2 (measured 2.4 %
    # of max |V2_dot| with only 1/2 J_dot omega~ dropped, 17 % with use_jdot=False), four orders
    # above what the exact law leaves (test above: < 1e-6 relative)
    assert np.abs(res).max() > 1e-3 * scale
    assert np.abs(res).max() > 0.5 * np.abs(half).max()
    if law == LAW_NO_JDOT:
        # with both terms gone V2 even increases at times: the Lyapunov argument no longer holds
        assert (np.diff(V) / V[:-1]).max() > 1e-3
