"""Small fixed-size linear algebra on tuples for the compiled core.

Vectors are 3-tuples and matrices are 3-tuples of rows, so that the compiled code keeps them in
registers: no arrays, no allocation, no reference counting. ``np.array`` turns any result into
an array at the edges.
"""

from __future__ import annotations

import math

from aeromanip._jit import block, kernel

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


@kernel
def vec3(a, i0: int = 0) -> Vec3:
    """Three consecutive entries of an array (or tuple) starting at ``i0``, as a vector."""
    return (a[i0], a[i0 + 1], a[i0 + 2])


@kernel
def add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def scale(a: Vec3, k: float) -> Vec3:
    return (a[0] * k, a[1] * k, a[2] * k)


@kernel
def dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def matvec(A: Mat3, v: Vec3) -> Vec3:
    return (dot(A[0], v), dot(A[1], v), dot(A[2], v))


@kernel
def mat_t_vec(A: Mat3, v: Vec3) -> Vec3:
    """``A^T v``."""
    return (
        A[0][0] * v[0] + A[1][0] * v[1] + A[2][0] * v[2],
        A[0][1] * v[0] + A[1][1] * v[1] + A[2][1] * v[2],
        A[0][2] * v[0] + A[1][2] * v[1] + A[2][2] * v[2],
    )


@kernel
def mat_add(A: Mat3, B: Mat3) -> Mat3:
    return (add(A[0], B[0]), add(A[1], B[1]), add(A[2], B[2]))


@kernel
def mat_scale(A: Mat3, k: float) -> Mat3:
    return (scale(A[0], k), scale(A[1], k), scale(A[2], k))


@kernel
def mat_from_array(a, i0: int = 0) -> Mat3:
    """A row-major 3x3 matrix stored as 9 consecutive entries starting at ``i0``."""
    return (vec3(a, i0), vec3(a, i0 + 3), vec3(a, i0 + 6))


@kernel
def solve3(A: Mat3, b: Vec3) -> Vec3:
    """``A^-1 b`` for a nonsingular 3x3 ``A`` (adjugate over determinant)."""
    c00 = A[1][1] * A[2][2] - A[1][2] * A[2][1]
    c01 = A[1][2] * A[2][0] - A[1][0] * A[2][2]
    c02 = A[1][0] * A[2][1] - A[1][1] * A[2][0]
    c10 = A[0][2] * A[2][1] - A[0][1] * A[2][2]
    c11 = A[0][0] * A[2][2] - A[0][2] * A[2][0]
    c12 = A[0][1] * A[2][0] - A[0][0] * A[2][1]
    c20 = A[0][1] * A[1][2] - A[0][2] * A[1][1]
    c21 = A[0][2] * A[1][0] - A[0][0] * A[1][2]
    c22 = A[0][0] * A[1][1] - A[0][1] * A[1][0]
    inv_det = 1.0 / (A[0][0] * c00 + A[0][1] * c01 + A[0][2] * c02)
    return (
        (c00 * b[0] + c10 * b[1] + c20 * b[2]) * inv_det,
        (c01 * b[0] + c11 * b[1] + c21 * b[2]) * inv_det,
        (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv_det,
    )


@kernel
def solve2(a00: float, a01: float, a10: float, a11: float, b0: float, b1: float) -> tuple[float, float]:
    """``A^-1 b`` for a nonsingular 2x2 ``A = [[a00, a01], [a10, a11]]``."""
    inv_det = 1.0 / (a00 * a11 - a01 * a10)
    return (a11 * b0 - a01 * b1) * inv_det, (a00 * b1 - a10 * b0) * inv_det


@kernel
def point_inertia(m: float, r: Vec3) -> Mat3:
    """``m (|r|^2 I - r r^T) = -m [r x]^2`` (kg m^2): a point mass ``m`` (kg) at ``r`` (m) about the
    origin (Huygens-Steiner; the sign Eq. 12 of the paper prints wrong)."""
    rr = dot(r, r)
    return (
        (m * (rr - r[0] * r[0]), -m * r[0] * r[1], -m * r[0] * r[2]),
        (-m * r[1] * r[0], m * (rr - r[1] * r[1]), -m * r[1] * r[2]),
        (-m * r[2] * r[0], -m * r[2] * r[1], m * (rr - r[2] * r[2])),
    )


@block
def cholesky_solve(M, r, n: int) -> None:
    """Solve ``M x = r`` in place (``r`` becomes ``x``) for SPD ``M`` (row-major n x n, overwritten
    by its Cholesky factor ``L`` in the lower triangle): ``M = L L^T``, then ``L y = r``, ``L^T x = y``."""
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
