"""Command filters: Eq. 38 on the virtual rate and Eq. 39 on the desired attitude (corrected).

Eq. 38 (corrected): ``x1_dot = x2``, ``x2_dot = -w_n^2 (x1 - u) - 2 xi w_n x2`` per axis, with
``x1 -> omega_c`` and ``x2 -> omega_c_dot``. The printed ``-w_n (x1 - u)`` puts the poles at
-89 and -0.56 rad/s for ``w_n = 50``: omega_c then lags the command by about 1.8 s. The filter is
linear, so each controller update advances it exactly for an input held over the period
(zero-order hold): ``[x1 - u, x2]_next = Phi [x1 - u, x2]`` with ``Phi = expm(A dt)``.

Eq. 39 (corrected): ``q_d_dot = 1/2 Q(q_d) omega_d``,
``omega_d_dot = -2 w_n^2 sgn(eta~_d) eps~_d - 2 xi w_n omega_d`` with ``q~_d = (q_d^o)^-1 (x) q_d``.
The printed ``-w_n^2 eps~`` uses the vehicle's tracking error instead of the filter's, and
without the factor 2 (``eps ~ angle / 2``) the natural frequency would be ``w_n / sqrt(2)``. The
filter is advanced by one RK4 step per update with ``q_d^o`` held, then renormalised.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.quat import quat_conj, quat_derivative, quat_mul, quat_normalized


def second_order_transition(wn: float, xi: float, dt: float) -> np.ndarray:
    """``expm(A dt)`` for ``A = [[0, 1], [-w_n^2, -2 xi w_n]]`` (2x2), by scaling and squaring
    of a Taylor series (exact to rounding for the step sizes used here)."""
    A = np.array([[0.0, 1.0], [-wn * wn, -2.0 * xi * wn]]) * dt
    squarings = max(0, int(np.ceil(np.log2(max(np.abs(A).sum(axis=1).max(), 1e-300)))) + 4)
    A = A / 2.0**squarings
    term = np.eye(2)
    Phi = np.eye(2)
    for k in range(1, 20):
        term = term @ A / k
        Phi = Phi + term
    for _ in range(squarings):
        Phi = Phi @ Phi
    return Phi


@kernel
def rate_filter_step(x1: float, x2: float, u: float, phi) -> tuple[float, float]:
    """Eq. 38 (corrected) advanced exactly over one period for a held input ``u``.

    ``phi`` is the row-major transition matrix from :func:`second_order_transition`."""
    e = x1 - u
    return u + phi[0] * e + phi[1] * x2, phi[2] * e + phi[3] * x2


@kernel
def quat_filter_rates(qd, wd, qd_raw, wn: float, xi: float):
    """Eq. 39 (corrected): ``(q_d_dot, omega_d_dot)`` of the quaternion command filter."""
    e = quat_mul(quat_conj(qd_raw), qd)
    s = 1.0 if e[0] >= 0.0 else -1.0
    k = 2.0 * wn * wn * s
    c = 2.0 * xi * wn
    wd_dot = (-k * e[1] - c * wd[0], -k * e[2] - c * wd[1], -k * e[3] - c * wd[2])
    return quat_derivative(qd, wd), wd_dot


@block
def quat_filter_step(qd, wd, qd_raw, wn: float, xi: float, dt: float):
    """One RK4 step of Eq. 39 over ``dt`` with ``q_d^o = qd_raw`` held; returns the new
    ``(q_d, omega_d, omega_d_dot)``, ``q_d`` renormalised and ``omega_d_dot`` at the new state."""
    a_q, a_w = quat_filter_rates(qd, wd, qd_raw, wn, xi)
    h = 0.5 * dt
    q2 = (qd[0] + h * a_q[0], qd[1] + h * a_q[1], qd[2] + h * a_q[2], qd[3] + h * a_q[3])
    w2 = (wd[0] + h * a_w[0], wd[1] + h * a_w[1], wd[2] + h * a_w[2])
    b_q, b_w = quat_filter_rates(q2, w2, qd_raw, wn, xi)
    q3 = (qd[0] + h * b_q[0], qd[1] + h * b_q[1], qd[2] + h * b_q[2], qd[3] + h * b_q[3])
    w3 = (wd[0] + h * b_w[0], wd[1] + h * b_w[1], wd[2] + h * b_w[2])
    c_q, c_w = quat_filter_rates(q3, w3, qd_raw, wn, xi)
    q4 = (qd[0] + dt * c_q[0], qd[1] + dt * c_q[1], qd[2] + dt * c_q[2], qd[3] + dt * c_q[3])
    w4 = (wd[0] + dt * c_w[0], wd[1] + dt * c_w[1], wd[2] + dt * c_w[2])
    d_q, d_w = quat_filter_rates(q4, w4, qd_raw, wn, xi)
    s = dt / 6.0
    qn = quat_normalized(
        (
            qd[0] + s * (a_q[0] + 2.0 * (b_q[0] + c_q[0]) + d_q[0]),
            qd[1] + s * (a_q[1] + 2.0 * (b_q[1] + c_q[1]) + d_q[1]),
            qd[2] + s * (a_q[2] + 2.0 * (b_q[2] + c_q[2]) + d_q[2]),
            qd[3] + s * (a_q[3] + 2.0 * (b_q[3] + c_q[3]) + d_q[3]),
        )
    )
    wn_ = (
        wd[0] + s * (a_w[0] + 2.0 * (b_w[0] + c_w[0]) + d_w[0]),
        wd[1] + s * (a_w[1] + 2.0 * (b_w[1] + c_w[1]) + d_w[1]),
        wd[2] + s * (a_w[2] + 2.0 * (b_w[2] + c_w[2]) + d_w[2]),
    )
    _, wd_dot = quat_filter_rates(qn, wn_, qd_raw, wn, xi)
    return qn, wn_, wd_dot
