"""Attitude laws: quaternion backstepping (Eq. 19-37, corrected) and the fair quaternion PD.

Error (Eq. 19, corrected): ``q~ = q_d^-1 (x) q``, the rotation from the desired to the actual
body frame expressed in body axes. The printed ``q (x) q_d^-1`` is a world-frame error: with a
desired yaw of 120 deg the printed loop diverges. The hemisphere is chosen with ``eta~ >= 0``
(Eq. 20 accepts +-1, which makes the law unwind long ways round), so the shorter rotation is
taken. With ``R~ = R(q~) = R_d^T R``, the error rate is ``omega_e = omega - R~^T omega_d`` and
``eps~_dot = 1/2 (eta~ I + [eps~ x]) omega_e`` (Eq. 21-22 with the transpose).

Backstepping: ``omega_c = -K1 eps~ + R~^T omega_d`` (Eq. 26, corrected), ``omega~ = omega -
omega_c`` and (Eq. 36, with the corrected tau_arm of Eq. 8)

    tau = -K2 omega~ - eps~ - Upsilon - tau_arm + [omega_c x] J omega~ + 1/2 J_dot omega~
    Upsilon = [(J omega_c) x] omega_c - J omega_c_dot - J_dot omega_c          (Eq. 31)

so that ``V2 = eps~^T eps~ + (1 - eta~)^2 + 1/2 omega~^T J omega~`` has
``V2_dot = -eps~^T K1 eps~ - omega~^T K2 omega~`` exactly for the paper plant (Eq. 37).

PD baseline, made fair: ``tau = -Kp eps~ - Kd omega_e``. Linearised about hover (``omega_d = 0``,
small error, ``eps~ ~ delta/2``, ``eps~_dot ~ omega/2``, ``J = J0``, arm still) Upsilon reduces
to ``-J0 omega_c_dot`` with ``omega_c_dot = -K1 eps~_dot = -1/2 K1 omega``, so the backstepping law
is ``tau = -K2 (omega + K1 eps~) - eps~ - 1/2 J0 K1 omega - tau_arm``, i.e.
``-(K2 K1 + I) eps~ - (K2 + 1/2 J0 K1) omega - tau_arm``. The PD with
``Kp = K2 K1 + I`` and ``Kd = K2 + 1/2 J0 K1`` (``J0`` = J_tot at the initial pose) therefore has
the same linearised closed-loop poles; the one difference left is that it does not compensate
the arm (no ``tau_arm``, ``J(theta)`` or ``J_dot``). The match is exact for the law with the
analytic ``omega_c_dot`` (``use_rate_filter = false``); the Eq. 38 command filter adds dynamics
of its own, and with the default ``w_n = 50`` rad/s the backstepping's slowest poles sit at
-6.56 1/s against the PD's -5.15 1/s (the gap shrinks as ``1/w_n``; tests/test_control_attitude.py).
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.model.linalg import Mat3, Vec3, add, cross, mat_t_vec, matvec, scale, sub
from aeromanip.quat import Quat, quat_conj, quat_mul, rotmat


@kernel
def attitude_error(q, qd) -> Quat:
    """Eq. 19-20 (corrected): ``q~ = q_d^-1 (x) q`` in the hemisphere ``eta~ >= 0``."""
    e = quat_mul(quat_conj(qd), q)
    if e[0] < 0.0:
        return (-e[0], -e[1], -e[2], -e[3])
    return e


@kernel
def error_rate(qe: Quat, w, wd) -> Vec3:
    """``omega_e = omega - R(q~)^T omega_d``, body axes, rad/s (Eq. 22, corrected)."""
    return sub((w[0], w[1], w[2]), mat_t_vec(rotmat(qe), (wd[0], wd[1], wd[2])))


@kernel
def virtual_rate(qe: Quat, wd, k1: Vec3) -> Vec3:
    """Eq. 26 (corrected): ``omega_c^o = -K1 eps~ + R(q~)^T omega_d`` (K1 diagonal), rad/s."""
    rw = mat_t_vec(rotmat(qe), (wd[0], wd[1], wd[2]))
    return (rw[0] - k1[0] * qe[1], rw[1] - k1[1] * qe[2], rw[2] - k1[2] * qe[3])


@block
def virtual_rate_derivative(qe: Quat, w, wd, wd_dot, k1: Vec3) -> Vec3:
    """Analytic ``omega_c_dot`` of Eq. 26 (what the command filter of Eq. 38 replaces), rad/s^2.

    ``d/dt R~^T = -[omega_e x] R~^T`` gives
    ``omega_c_dot = -K1 eps~_dot - omega_e x (R~^T omega_d) + R~^T omega_d_dot`` with
    ``eps~_dot = 1/2 (eta~ omega_e + eps~ x omega_e)``."""
    R = rotmat(qe)
    rw = mat_t_vec(R, (wd[0], wd[1], wd[2]))
    we = sub((w[0], w[1], w[2]), rw)
    eps = (qe[1], qe[2], qe[3])
    eps_dot = scale(add(scale(we, qe[0]), cross(eps, we)), 0.5)
    rdd = mat_t_vec(R, (wd_dot[0], wd_dot[1], wd_dot[2]))
    c = cross(we, rw)
    return (
        -k1[0] * eps_dot[0] - c[0] + rdd[0],
        -k1[1] * eps_dot[1] - c[1] + rdd[1],
        -k1[2] * eps_dot[2] - c[2] + rdd[2],
    )


@block
def backstepping_torque(
    qe: Quat,
    w,
    wc: Vec3,
    wc_dot: Vec3,
    J: Mat3,
    Jdot: Mat3,
    tau_arm: Vec3,
    k2: Vec3,
    use_jdot: bool,
    use_tau_arm_ff: bool,
) -> Vec3:
    """Eq. 36 (corrected tau_arm): the backstepping torque, body axes, N m (K2 diagonal).

    ``use_jdot = False`` drops both J_dot terms (in Upsilon and the 1/2 J_dot omega~ term);
    ``use_tau_arm_ff = False`` drops the ``-tau_arm`` feed-forward: ablations."""
    wt = (w[0] - wc[0], w[1] - wc[1], w[2] - wc[2])
    Jwc = matvec(J, wc)
    ups = sub(cross(Jwc, wc), matvec(J, wc_dot))
    tau = add(cross(wc, matvec(J, wt)), scale(ups, -1.0))
    if use_jdot:
        # -Upsilon contributes +J_dot omega_c; the damping term +1/2 J_dot omega~
        tau = add(tau, matvec(Jdot, add(wc, scale(wt, 0.5))))
    if use_tau_arm_ff:
        tau = sub(tau, tau_arm)
    return (
        tau[0] - k2[0] * wt[0] - qe[1],
        tau[1] - k2[1] * wt[1] - qe[2],
        tau[2] - k2[2] * wt[2] - qe[3],
    )


@block
def pd_torque(qe: Quat, we: Vec3, Kp: Mat3, Kd: Mat3) -> Vec3:
    """Quaternion PD: ``tau = -Kp eps~ - Kd omega_e`` (N m), gains from :func:`pd_gains`."""
    return scale(add(matvec(Kp, (qe[1], qe[2], qe[3])), matvec(Kd, we)), -1.0)


def pd_gains(k1: np.ndarray, k2: np.ndarray, J0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fair PD gains: ``Kp = K2 K1 + I``, ``Kd = K2 + 1/2 J0 K1`` (module docstring).

    ``k1``, ``k2``: diagonals of K1 (1/s) and K2 (N m s); ``J0``: J_tot at the initial pose."""
    K1 = np.diag(k1)
    K2 = np.diag(k2)
    return K2 @ K1 + np.eye(3), K2 + 0.5 * np.asarray(J0) @ K1
