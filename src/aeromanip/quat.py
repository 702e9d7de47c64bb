"""Unit-quaternion algebra (Section III-A), compiled.

Conventions (model-notes.md): Hamilton product, scalar first, ``q = [eta, eps]``; ``R(q)`` maps
body axes to world axes; ``omega`` is the body rate in body axes, so ``q_dot = 1/2 Q(q) omega``
(Eq. 4) and ``R_dot = R [omega x]``.

Inputs may be arrays or tuples; results are tuples (matrices as tuples of rows), which the
compiled code keeps in registers. Use ``np.array(...)`` on a result at the edges.
"""

from __future__ import annotations

import math

from aeromanip._jit import kernel
from aeromanip._types import Mat3, Quat, Vec3


@kernel
def quat(a, i0: int = 0) -> Quat:
    """Four consecutive entries of an array (or tuple) starting at ``i0``, as a quaternion."""
    return (a[i0], a[i0 + 1], a[i0 + 2], a[i0 + 3])


@kernel
def skew(v) -> Mat3:
    """``[v x]``, the matrix with ``[v x] w = v x w``."""
    return ((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0))


@kernel
def quat_mul(a, b) -> Quat:
    """Hamilton product ``a (x) b``."""
    return (
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )


@kernel
def quat_conj(q) -> Quat:
    """Conjugate, equal to the inverse for a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


@kernel
def quat_normalized(q) -> Quat:
    """``q / |q|``."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@kernel
def normalize_inplace(x, i0: int) -> None:
    """Scale the quaternion stored at ``x[i0:i0 + 4]`` to unit norm (after each RK4 step)."""
    n = math.sqrt(x[i0] ** 2 + x[i0 + 1] ** 2 + x[i0 + 2] ** 2 + x[i0 + 3] ** 2)
    for k in range(4):
        x[i0 + k] /= n


@kernel
def rotmat(q) -> Mat3:
    """Eq. 2: ``R(q) = I + 2 eta [eps x] + 2 [eps x]^2``, body to world."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


@kernel
def quat_Q(q) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """Eq. 4: the 4x3 matrix ``Q(q) = [-eps^T; eta I + [eps x]]`` (rows)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ((-x, -y, -z), (w, -z, y), (z, w, -x), (-y, x, w))


@kernel
def quat_derivative(q, w) -> Quat:
    """Eq. 4: ``q_dot = 1/2 Q(q) omega`` with ``omega`` in body axes."""
    return (
        0.5 * (-q[1] * w[0] - q[2] * w[1] - q[3] * w[2]),
        0.5 * (q[0] * w[0] - q[3] * w[1] + q[2] * w[2]),
        0.5 * (q[3] * w[0] + q[0] * w[1] - q[1] * w[2]),
        0.5 * (-q[2] * w[0] + q[1] * w[1] + q[0] * w[2]),
    )


@kernel
def rotate(q, v) -> Vec3:
    """``R(q) v``: a body-axes vector in world axes (``v + 2 eta eps x v + 2 eps x (eps x v)``)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    tx = y * v[2] - z * v[1]
    ty = z * v[0] - x * v[2]
    tz = x * v[1] - y * v[0]
    return (
        v[0] + 2.0 * (w * tx + y * tz - z * ty),
        v[1] + 2.0 * (w * ty + z * tx - x * tz),
        v[2] + 2.0 * (w * tz + x * ty - y * tx),
    )


@kernel
def rotate_inv(q, v) -> Vec3:
    """``R(q)^T v``: a world-axes vector in body axes."""
    return rotate(quat_conj(q), v)


@kernel
def quat_from_axis_angle(axis, angle: float) -> Quat:
    """Eq. 3: ``[cos(beta/2), k sin(beta/2)]`` for ``angle`` rad about ``axis`` (any length)."""
    n = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    s = math.sin(0.5 * angle) / n
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


@kernel
def quat_to_euler(q) -> Vec3:
    """Roll, pitch, yaw (rad, Z-Y-X) of ``R(q)``, for plots only."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = min(1.0, max(-1.0, 2.0 * (w * y - z * x)))
    return (
        math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
        math.asin(s),
        math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
    )


@kernel
def tilt_angle(q) -> float:
    """Angle between the body z axis and the world z axis, rad."""
    c = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
    return math.acos(min(1.0, max(-1.0, c)))
