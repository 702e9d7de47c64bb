"""Position loop (Eq. 13-18, corrected): PID on a world-frame reference to thrust and attitude.

``a_d = Kp e + Kd (v_ref - v) + Ki int(e) + a_ref + g e3`` with ``e = p_ref - p`` (Eq. 13 with
the reference's feed-forward velocity and acceleration, which the paper omits); the integral is
clamped so that ``|Ki int(e)|`` never exceeds ``C_I_LIM`` per axis (anti-windup).

Tilt limit: the vertical part of ``a_d`` is kept at or above ``C_AZ_MIN`` (thrust upward) and
the horizontal part is scaled down so that the angle of ``a_d`` from ``e3`` is at most
``C_TILT_MAX``.

Thrust and attitude (Eq. 14-18, corrected): ``f_hat = a_d / |a_d|``;
``q_tilt = normalize([1 + e3.f_hat, e3 x f_hat])`` is the shortest rotation taking ``e3`` onto
``f_hat``; it needs no axis division and is exact at hover, where the paper's
``k_d = e3 x f_hat`` is undefined. The desired yaw enters as ``q_d = q_tilt (x) q_z(psi_d)``.
Collective thrust ``f_tot = m_tot a_d . (R e3)``, floored at 0: the projection on the current
thrust axis (the paper's Eq. 16 is not a valid expression).
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.control.layout import C_AZ_MIN, C_I_LIM, C_KD_POS, C_KI_POS, C_KP_POS, C_TILT_MAX, S_INT
from aeromanip.quat import Quat, quat_mul


@kernel
def attitude_from_acceleration(a, yaw: float) -> Quat:
    """Eq. 17-18 (corrected): ``q_d = normalize([1 + f_z, -f_y, f_x, 0]) (x) q_z(yaw)``, with
    ``f = a / |a|`` (``a . e3 > 0`` required) and ``yaw`` in rad."""
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    fx = a[0] / n
    fy = a[1] / n
    fz = a[2] / n
    w = 1.0 + fz
    m = math.sqrt(w * w + fy * fy + fx * fx)
    q_tilt = (w / m, -fy / m, fx / m, 0.0)
    q_yaw = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
    return quat_mul(q_tilt, q_yaw)


@kernel
def limit_tilt(ax: float, ay: float, az: float, cpar: np.ndarray) -> tuple[float, float, float]:
    """Keep ``a . e3 >= C_AZ_MIN`` and the tilt of ``a`` from ``e3`` at most ``C_TILT_MAX``."""
    az = max(az, cpar[C_AZ_MIN])
    h = math.sqrt(ax * ax + ay * ay)
    h_max = az * math.tan(cpar[C_TILT_MAX])
    if h > h_max:
        s = h_max / h
        ax *= s
        ay *= s
    return ax, ay, az


@kernel
def _pid_axis(k: int, p, v, p_ref, v_ref, a_ref, cpar: np.ndarray, cst: np.ndarray, dt: float) -> float:
    """Eq. 13 on axis ``k`` with the clamped integrator (anti-windup); advances ``cst``."""
    e = p_ref[k] - p[k]
    ki = cpar[C_KI_POS + k]
    integ = cst[S_INT + k] + e * dt
    if ki > 0.0:
        lim = cpar[C_I_LIM + k] / ki
        integ = min(lim, max(-lim, integ))
    cst[S_INT + k] = integ
    return cpar[C_KP_POS + k] * e + cpar[C_KD_POS + k] * (v_ref[k] - v[k]) + ki * integ + a_ref[k]


@block
def position_control(
    p, v, p_ref, v_ref, a_ref, yaw_ref: float, q, m_tot: float, g: float, cpar: np.ndarray, cst: np.ndarray, dt: float
) -> tuple[float, Quat]:
    """One position-loop update: returns ``(f_tot (N), q_d^o)`` and advances the integral in ``cst``.

    ``p, v``: measured position and velocity of O_h (world, m, m/s); ``p_ref, v_ref, a_ref``:
    reference and its feed-forward; ``yaw_ref``: desired yaw, rad; ``q``: measured attitude;
    ``m_tot``: the controller's belief of the total mass (kg, a grasped load included where the
    controller is told of it); ``dt``: update period, s."""
    ax = _pid_axis(0, p, v, p_ref, v_ref, a_ref, cpar, cst, dt)
    ay = _pid_axis(1, p, v, p_ref, v_ref, a_ref, cpar, cst, dt)
    az = _pid_axis(2, p, v, p_ref, v_ref, a_ref, cpar, cst, dt)
    ax, ay, az = limit_tilt(ax, ay, az + g, cpar)
    # thrust axis R e3 is the third column of R(q)
    bx = 2.0 * (q[1] * q[3] + q[0] * q[2])
    by = 2.0 * (q[2] * q[3] - q[0] * q[1])
    bz = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
    f_tot = max(0.0, m_tot * (ax * bx + ay * by + az * bz))
    return f_tot, attitude_from_acceleration((ax, ay, az), yaw_ref)
