"""Quaternion algebra (Eq. 2-4) against independent constructions.

Tolerances: every quantity here is O(1) and computed in a handful of float64 operations, so
agreement to 1e-14..1e-13 (a few tens of ulps) is what correct code gives; a convention error
(sign of eps, transpose, product order) shows up as O(1).
"""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip import quat as Q
from aeromanip.model.params import euler_to_quat
from helpers import random_unit_quats, rodrigues, skew

ATOL = 1e-14 * 20  # a few tens of ulps on O(1) entries


def R(q) -> np.ndarray:
    return np.array(Q.rotmat(np.asarray(q, dtype=float)))


@pytest.fixture
def rng():
    return np.random.default_rng(20240601)


def test_rotmat_is_a_rotation(rng):
    for q in random_unit_quats(rng, 200):
        Rq = R(q)
        np.testing.assert_allclose(Rq @ Rq.T, np.eye(3), rtol=0, atol=ATOL)
        assert np.linalg.det(Rq) == pytest.approx(1.0, abs=ATOL)
        # q and -q are the same attitude
        np.testing.assert_allclose(R(-q), Rq, rtol=0, atol=ATOL)


def test_rotmat_matches_rodrigues(rng):
    for _ in range(200):
        axis = rng.normal(size=3)
        beta = rng.uniform(-2 * np.pi, 2 * np.pi)
        k = axis / np.linalg.norm(axis)
        q = np.concatenate([[np.cos(beta / 2)], k * np.sin(beta / 2)])  # Eq. 3
        np.testing.assert_allclose(R(q), rodrigues(axis, beta), rtol=0, atol=ATOL)
        # quat_from_axis_angle accepts an axis of any length
        np.testing.assert_allclose(np.array(Q.quat_from_axis_angle(axis * 3.7, beta)), q, rtol=0, atol=ATOL)


def test_rotmat_is_body_to_world():
    # +90 deg yaw: the body x axis points along world +y (R maps body to world)
    q = np.array(Q.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi / 2))
    np.testing.assert_allclose(R(q) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=ATOL)
    # +90 deg roll: body y goes to world z
    q = np.array(Q.quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2))
    np.testing.assert_allclose(R(q) @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=ATOL)


def test_quat_mul_composes_rotations(rng):
    qs = random_unit_quats(rng, 200)
    for a, b in zip(qs[::2], qs[1::2], strict=True):
        ab = np.array(Q.quat_mul(a, b))
        assert np.linalg.norm(ab) == pytest.approx(1.0, abs=ATOL)
        np.testing.assert_allclose(R(ab), R(a) @ R(b), rtol=0, atol=ATOL)
        # conjugate is the inverse
        e = np.array(Q.quat_mul(a, np.array(Q.quat_conj(a))))
        np.testing.assert_allclose(e, [1.0, 0.0, 0.0, 0.0], rtol=0, atol=ATOL)
    # Hamilton product is not commutative: i j = k, j i = -k
    i, j = np.array([0.0, 1, 0, 0]), np.array([0.0, 0, 1, 0])
    np.testing.assert_array_equal(np.array(Q.quat_mul(i, j)), [0, 0, 0, 1])
    np.testing.assert_array_equal(np.array(Q.quat_mul(j, i)), [0, 0, 0, -1])


def test_rotate_and_rotate_inv(rng):
    for q in random_unit_quats(rng, 200):
        v = rng.normal(size=3)
        np.testing.assert_allclose(np.array(Q.rotate(q, v)), R(q) @ v, rtol=0, atol=ATOL * 3)
        np.testing.assert_allclose(np.array(Q.rotate_inv(q, v)), R(q).T @ v, rtol=0, atol=ATOL * 3)


def test_quat_derivative_gives_R_dot_equal_R_omega_cross(rng):
    """Along q_dot = 1/2 Q(q) omega (body rate), R_dot = R [omega x]. R(q) is a homogeneous
    quadratic in q, so the central difference along q_dot is exact up to rounding: with
    h = 1e-3 the rounding error is ~eps/h ~ 1e-13, hence the 1e-11 tolerance (a wrong frame,
    i.e. [omega x] R, is off by O(|omega|))."""
    h = 1e-3
    for q in random_unit_quats(rng, 100):
        w = rng.normal(size=3) * 2.0
        qd = np.array(Q.quat_derivative(q, w))
        Rdot = (R(q + h * qd) - R(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(Rdot, R(q) @ skew(w), rtol=0, atol=1e-11)
        # and q_dot is tangent to the unit sphere
        assert abs(q @ qd) < ATOL


def test_quat_Q_matrix(rng):
    for q in random_unit_quats(rng, 100):
        w = rng.normal(size=3)
        Qm = np.array(Q.quat_Q(q))
        assert Qm.shape == (4, 3)
        np.testing.assert_allclose(Qm @ w, 2.0 * np.array(Q.quat_derivative(q, w)), rtol=0, atol=ATOL)
        # Eq. 4 block form: [-eps^T; eta I + [eps x]]
        expected = np.vstack([-q[1:], q[0] * np.eye(3) + skew(q[1:])])
        np.testing.assert_allclose(Qm, expected, rtol=0, atol=0)


def test_euler_round_trip(rng):
    for _ in range(200):
        roll = rng.uniform(-np.pi, np.pi)
        pitch = rng.uniform(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3)
        yaw = rng.uniform(-np.pi, np.pi)
        q = euler_to_quat(roll, pitch, yaw)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=ATOL)
        # Z-Y-X: R = Rz(yaw) Ry(pitch) Rx(roll), built independently
        Rz = rodrigues([0, 0, 1], yaw)
        Ry = rodrigues([0, 1, 0], pitch)
        Rx = rodrigues([1, 0, 0], roll)
        np.testing.assert_allclose(R(q), Rz @ Ry @ Rx, rtol=0, atol=ATOL)
        # asin near |pitch| -> pi/2 loses digits: d(asin s)/ds ~ 1/cos(pitch) <= 1e3, so 1e-10
        np.testing.assert_allclose(np.array(Q.quat_to_euler(q)), [roll, pitch, yaw], rtol=0, atol=1e-10)
        # tilt of body z from world z: cos(tilt) = cos(roll) cos(pitch)
        assert np.cos(Q.tilt_angle(q)) == pytest.approx(np.cos(roll) * np.cos(pitch), abs=1e-12)


def test_normalize_inplace():
    x = np.array([9.0, 2.0, -1.0, 0.5, 3.0, 99.0])
    Q.normalize_inplace(x, 1)
    assert np.linalg.norm(x[1:5]) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(x[1:5], np.array([2.0, -1.0, 0.5, 3.0]) / np.sqrt(14.25), rtol=1e-15)
    assert x[0] == 9.0 and x[5] == 99.0
