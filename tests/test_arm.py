"""Arm kinematics and mass properties (Eq. 8-12, corrected per model-notes.md) against
independent numpy computations: discretised rods, rotated principal inertias with the parallel
axis theorem, a Lagrangian mass matrix, a potential-energy gradient and Christoffel symbols."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import arm as A
from aeromanip.quat import rotmat
from helpers import (
    cfg_of,
    opar_of,
    point_inertia,
    random_unit_quats,
    ref_inertia,
    ref_mass_matrix,
    ref_points,
    u,
)

GENERAL_LINK1 = "arm.link1.inertia=[0.01,0.004,0.008]"
PIVOT = "arm.pivot=[0,0,-0.08]"

# (overrides, load attached) covering every term: slender rods, general principal inertia,
# pivot offset, CoM off the middle, and the grasped load.
VARIANTS = [
    ((), False),
    ((), True),
    ((GENERAL_LINK1,), False),
    ((GENERAL_LINK1, PIVOT, "arm.link2.com=0.1", "arm.link2.inertia=[0.003,0.001,0.0025]"), True),
    ((PIVOT,), True),
]
VARIANT_IDS = ["paper", "paper+load", "general-link1", "general+pivot+com+load", "pivot+load"]


def random_poses(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, size=(n, 2))


def kernels(theta, par):
    trig = A.arm_trig(np.asarray(theta, dtype=float))
    rho = A.arm_positions(trig, par)
    drho = A.arm_position_partials(trig, par)
    return trig, rho, drho


def J_of(theta, par) -> np.ndarray:
    trig, rho, _ = kernels(theta, par)
    return np.array(A.inertia_total(trig, par, rho))


# ---------------------------------------------------------------- J_tot


def discretised_inertia(cfg, theta, load_attached: bool, n: int = 50) -> np.ndarray:
    """J_hexa + each slender rod as n equal point masses at segment midpoints (+ the load).

    n midpoint masses on a rod of length l give m l^2/12 (1 - 1/n^2) about transverse axes
    through its centre (and 0 along it), so the missing m l^2 / (12 n^2) (I - e e^T) is added
    back exactly: the comparison is then exact up to rounding."""
    a1, a2 = cfg.arm.link1, cfg.arm.link2
    t1, t12 = theta[0], theta[0] + theta[1]
    r0 = np.array(cfg.arm.pivot, dtype=float)
    s = (np.arange(n) + 0.5) / n
    e1, e2 = u(t1), u(t12)
    J = np.array(cfg.body.inertia, dtype=float)
    joint2 = r0 + a1.length * e1
    for link, start, e in ((a1, r0, e1), (a2, joint2, e2)):
        pts = start + np.outer(s * link.length, e)
        mk = link.mass / n
        J = J + mk * (np.sum(pts * pts) * np.eye(3) - pts.T @ pts)
        J = J + link.mass * link.length**2 / (12 * n**2) * (np.eye(3) - np.outer(e, e))
    if load_attached:
        J = J + point_inertia(cfg.load.mass, joint2 + a2.length * e2)
    return J


@pytest.mark.parametrize("load", [False, True])
def test_inertia_total_equals_discretised_rods(load):
    cfg = cfg_of()
    # precondition of the discretisation: the paper config's default slender rods, CoM mid-link
    for link in (cfg.arm.link1, cfg.arm.link2):
        assert link.com == link.length / 2
        assert link.inertia == pytest.approx((link.mass * link.length**2 / 12, 0.0, link.mass * link.length**2 / 12))
    par = opar_of(load=load)
    assert par[A.P_M_LOAD] == (cfg.load.mass if load else 0.0)
    for theta in random_poses(1, 60):
        J = J_of(theta, par)
        # entries are O(0.1-0.5) kg m^2; summing ~100 terms leaves ~1e-15 rounding
        np.testing.assert_allclose(J, discretised_inertia(cfg, theta, load), rtol=0, atol=1e-13)


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_inertia_total_equals_rotated_principal_plus_parallel_axis(overrides, load):
    cfg = cfg_of(*overrides)
    par = opar_of(*overrides, load=load)
    for theta in random_poses(2, 50):
        np.testing.assert_allclose(J_of(theta, par), ref_inertia(cfg, theta, load), rtol=0, atol=1e-13)


def test_general_link_inertia_has_yz_product_and_rotates_with_the_link():
    """With jy != jz the link's own inertia contributes a J_yz = c s (jy - jz) product term
    (the full 3x3 must be kept); here isolate it by differencing against the slender rod."""
    par_g = opar_of(GENERAL_LINK1)
    par_s = opar_of()
    jc = np.array([0.01, 0.004, 0.008])
    jc_slender = np.array(cfg_of().arm.link1.inertia)
    for theta in random_poses(3, 20):
        dJ = J_of(theta, par_g) - J_of(theta, par_s)
        Rx = np.array([[1, 0, 0], [0, np.cos(theta[0]), -np.sin(theta[0])], [0, np.sin(theta[0]), np.cos(theta[0])]])
        expected = Rx @ np.diag(jc - jc_slender) @ Rx.T
        np.testing.assert_allclose(dJ, expected, rtol=0, atol=1e-14)
    # at t1 = 45 deg the product term is (jy - jz) / 2: -0.002 vs the slender rod's -0.0013125
    theta = np.array([np.pi / 4, 0.0])
    dyz = J_of(theta, par_g)[1, 2] - J_of(theta, par_s)[1, 2]
    assert dyz == pytest.approx(0.5 * ((0.004 - 0.008) - (jc_slender[1] - jc_slender[2])), abs=1e-15)
    assert abs(dyz) > 6e-4


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_inertia_total_symmetric_positive_definite(overrides, load):
    par = opar_of(*overrides, load=load)
    for theta in random_poses(4, 50):
        J = J_of(theta, par)
        # symmetric up to the rounding of m r_i r_j vs m r_j r_i (one ulp of ~0.05)
        np.testing.assert_allclose(J, J.T, rtol=0, atol=1e-16)
        # J_hexa alone has eigenvalues >= 0.166; the arm only adds PSD terms
        assert np.linalg.eigvalsh(J).min() >= 0.166 - 1e-12


def test_jxx_independent_of_theta1_with_pivot_at_origin():
    """Rotation about x_b keeps every distance to the x axis: Jxx depends on theta2 only
    (model-notes: Fig. 4's Jxx rise is not in Eq. 10)."""
    for load in (False, True):
        par = opar_of(load=load)
        for t2 in np.linspace(-3.0, 3.0, 7):
            jxx = [J_of((t1, t2), par)[0, 0] for t1 in np.linspace(-np.pi, np.pi, 13)]
            assert np.ptp(jxx) < 1e-14
        # the sweep of Fig. 4: horizontal (0, 0) to hanging (-90 deg, 0)
        sweep = np.array([J_of((t, 0.0), par) for t in np.linspace(0.0, -np.pi / 2, 11)])
        assert np.ptp(sweep[:, 0, 0]) < 1e-14
        # ... while Jyy rises and Jzz falls by the same amount: the point masses' s_i^2 and the
        # links' own jz - jy move from the z axis to the y axis (notes: Jyy +50 %, Jzz -20 %)
        cfg = cfg_of()
        m, p = ref_points(cfg, (0.0, 0.0), load)
        links = (cfg.arm.link1, cfg.arm.link2)
        moved = np.sum(m * p[:, 1] ** 2) + sum(k.inertia[2] - k.inertia[1] for k in links)
        if not load:
            assert sweep[-1, 1, 1] / sweep[0, 1, 1] == pytest.approx(1.5, abs=0.01)
            assert sweep[-1, 2, 2] / sweep[0, 2, 2] == pytest.approx(0.8, abs=0.01)
        assert sweep[-1, 1, 1] - sweep[0, 1, 1] == pytest.approx(moved, rel=1e-12)
        assert sweep[-1, 2, 2] - sweep[0, 2, 2] == pytest.approx(-moved, rel=1e-12)


def test_jxx_varies_with_theta1_under_a_pivot_offset():
    """Pivot h below O_h: rho_i = -h e3 + s_i u(t1) for the stretched arm, so
    Jxx(t1) = Jxx(0) - 2 h sin(t1) sum m_i s_i and the horizontal-to-hanging rise is
    dJxx = 2 h sum m_i s_i (s_i: distance of mass i from the pivot along the arm)."""
    h = 0.08
    for load in (False, True):
        cfg = cfg_of(PIVOT)
        par = opar_of(PIVOT, load=load)
        a1, a2 = cfg.arm.link1, cfg.arm.link2
        ms = a1.mass * a1.com + a2.mass * (a1.length + a2.com)
        if load:
            ms += cfg.load.mass * (a1.length + a2.length)
        j0 = J_of((0.0, 0.0), par)[0, 0]
        rise = J_of((-np.pi / 2, 0.0), par)[0, 0] - j0
        assert rise == pytest.approx(2 * h * ms, rel=1e-12)
        assert rise > 0.03  # 0.0336 kg m^2 without load: a visible ~13 % rise (Fig. 4)
        for t in np.linspace(-np.pi, np.pi, 9):
            assert J_of((t, 0.0), par)[0, 0] - j0 == pytest.approx(-2 * h * np.sin(t) * ms, abs=1e-14)


# ---------------------------------------------------------------- D_theta J_tot


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_inertia_partials_match_finite_differences(overrides, load):
    """Central differences with h = 1e-6: truncation h^2 |J'''| ~ 1e-13, rounding
    eps |J| / h ~ 1e-10 on entries up to ~0.5; so rtol 1e-7 with an absolute floor of 1e-9
    kg m^2/rad for entries that are (near) zero."""
    par = opar_of(*overrides, load=load)
    h = 1e-6
    for theta in random_poses(5, 25):
        trig, rho, drho = kernels(theta, par)
        D = np.array(A.inertia_partials(trig, par, rho, drho))
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            fd = (J_of(theta + e, par) - J_of(theta - e, par)) / (2 * h)
            np.testing.assert_allclose(D[k], fd, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_inertia_rate_times_equals_jdot_omega(overrides, load):
    par = opar_of(*overrides, load=load)
    rng = np.random.default_rng(6)
    for theta in random_poses(6, 30):
        thd = rng.normal(size=2) * 2.0
        w = rng.normal(size=3)
        trig, rho, drho = kernels(theta, par)
        Jdot = np.array(A.inertia_rate(A.inertia_partials(trig, par, rho, drho), thd))
        np.testing.assert_allclose(Jdot, Jdot.T, rtol=0, atol=1e-15)
        jdw = np.array(A.inertia_rate_times(trig, par, rho, drho, thd, w))
        np.testing.assert_allclose(jdw, Jdot @ w, rtol=0, atol=1e-14)


# ---------------------------------------------------------------- gravity torque, kinematics


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_arm_gravity_torque_is_sum_of_point_torques(overrides, load):
    cfg = cfg_of(*overrides)
    par = opar_of(*overrides, load=load)
    g = cfg.environment.gravity
    rng = np.random.default_rng(7)
    qs = random_unit_quats(rng, 40)
    for q, theta in zip(qs, random_poses(7, 40), strict=True):
        R = rotmat(q)
        trig, rho, _ = kernels(theta, par)
        zeta = A.arm_com(par, rho)
        m_t = A.arm_mass(par)
        tau = np.array(A.arm_gravity_torque(R, zeta, m_t, g))
        m, p = ref_points(cfg, theta, load)
        g_body = np.array(R).T @ np.array([0.0, 0.0, -g])
        expected = sum(np.cross(pi, mi * g_body) for mi, pi in zip(m, p, strict=True))
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-13)
        np.testing.assert_allclose(np.array(A.gravity_in_body(R, g)), g_body, rtol=0, atol=1e-14)
        assert m_t == pytest.approx(m.sum(), abs=1e-15)
        np.testing.assert_allclose(np.array(zeta), (m @ p) / m.sum(), rtol=0, atol=1e-15)


def test_gravity_torque_sign_level_arm_out_along_y():
    """Level, arm stretched along +y_b: the weight on the +y side rolls the vehicle negative
    about x_b, tau_x = -g sum m_i y_i (the printed Eq. 8 sign would give +)."""
    par = opar_of()
    trig, rho, _ = kernels((0.0, 0.0), par)
    R = rotmat(np.array([1.0, 0.0, 0.0, 0.0]))
    tau = np.array(A.arm_gravity_torque(R, A.arm_com(par, rho), A.arm_mass(par), 9.81))
    expected_x = -9.81 * (0.35 * 0.15 + 0.35 * 0.45)
    np.testing.assert_allclose(tau, [expected_x, 0.0, 0.0], rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("load", [False, True])
def test_end_effector_eq10_corrected(load):
    par = opar_of(load=load)
    l1 = l2 = 0.3
    cases = {
        (0.0, 0.0): (0.0, l1 + l2, 0.0),
        (-np.pi / 2, 0.0): (0.0, 0.0, -(l1 + l2)),
        (0.0, np.pi / 2): (0.0, l1, l2),  # the printed Eq. 10c would give (0, 0, l1 + l2)
    }
    for theta, ee in cases.items():
        _, rho, _ = kernels(theta, par)
        np.testing.assert_allclose(np.array(rho[2]), ee, rtol=0, atol=1e-15)
    # all three points against the independent kinematics at random poses
    cfg = cfg_of()
    for theta in random_poses(8, 50):
        _, rho, _ = kernels(theta, par)
        np.testing.assert_allclose(np.array(rho), ref_points(cfg, theta, load)[1], rtol=0, atol=1e-15)


def test_position_partials_match_finite_differences():
    par = opar_of(PIVOT)
    h = 1e-6
    for theta in random_poses(9, 20):
        _, _, drho = kernels(theta, par)
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            fd = (np.array(kernels(theta + e, par)[1]) - np.array(kernels(theta - e, par)[1])) / (2 * h)
            # truncation h^2 |rho'''| ~ 1e-13, rounding eps * 0.6 / h ~ 1e-10
            np.testing.assert_allclose(np.array(drho[k]), fd, rtol=0, atol=1e-9)


# ---------------------------------------------------------------- joint dynamics


def M_of(theta, par) -> np.ndarray:
    m11, m12, m22 = A.arm_mass_matrix(A.arm_trig(np.asarray(theta, dtype=float)), par)
    return np.array([[m11, m12], [m12, m22]])


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_mass_matrix_equals_lagrangian(overrides, load):
    cfg = cfg_of(*overrides)
    par = opar_of(*overrides, load=load)
    for theta in random_poses(10, 50):
        M = M_of(theta, par)
        np.testing.assert_allclose(M, ref_mass_matrix(cfg, theta, load), rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0


def bias(theta, thd, g_body, par) -> np.ndarray:
    trig, _, drho = kernels(theta, par)
    return np.array(A.arm_bias(trig, np.asarray(thd, dtype=float), np.asarray(g_body, dtype=float), par, drho))


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_arm_bias_gravity_is_potential_gradient(overrides, load):
    """G = dV/dtheta with V = -sum_i m_i g_body . rho_i; central difference h = 1e-6 on V ~ 2 J:
    rounding eps V / h ~ 5e-10, truncation ~1e-12, so atol 1e-8 N m (G itself is ~1-3 N m)."""
    cfg = cfg_of(*overrides)
    par = opar_of(*overrides, load=load)
    rng = np.random.default_rng(11)
    h = 1e-6

    def V(theta, g_body):
        m, p = ref_points(cfg, theta, load)
        return -np.sum(m * (p @ g_body))

    for theta in random_poses(11, 30):
        q = random_unit_quats(rng, 1)[0]
        g_body = np.array(rotmat(q)).T @ np.array([0.0, 0.0, -9.81])
        grad = np.array(
            [
                (V(theta + [h, 0], g_body) - V(theta - [h, 0], g_body)) / (2 * h),
                (V(theta + [0, h], g_body) - V(theta - [0, h], g_body)) / (2 * h),
            ]
        )
        G = bias(theta, (0.0, 0.0), g_body, par)
        np.testing.assert_allclose(G, grad, rtol=0, atol=1e-8)
    # the statics check that the plant's gravity compensation relies on, at a known pose:
    # arm stretched along +y, level: joint 1 holds g (m1 lc1 + m2 (l1 + lc2)), joint 2 g m2 lc2
    G = bias((0.0, 0.0), (0.0, 0.0), (0.0, 0.0, -9.81), opar_of())
    np.testing.assert_allclose(G, [9.81 * (0.35 * 0.15 + 0.35 * 0.45), 9.81 * 0.35 * 0.15], rtol=1e-14)


@pytest.mark.parametrize(("overrides", "load"), VARIANTS, ids=VARIANT_IDS)
def test_arm_bias_coriolis_from_christoffel_symbols(overrides, load):
    """c_k = sum_ij Gamma_kij thd_i thd_j, Gamma_kij = 1/2 (dM_kj/dth_i + dM_ki/dth_j - dM_ij/dth_k),
    with dM from central differences (h = 1e-5) of the independent Lagrangian M: error
    ~h^2 |M'''| + eps |M| / h ~ 1e-11 per entry, times |thd|^2 <= ~20, so atol 1e-8 N m."""
    cfg = cfg_of(*overrides)
    par = opar_of(*overrides, load=load)
    rng = np.random.default_rng(12)
    h = 1e-5
    for theta in random_poses(12, 30):
        thd = rng.normal(size=2) * 2.0
        dM = np.array(
            [
                (ref_mass_matrix(cfg, theta + e, load) - ref_mass_matrix(cfg, theta - e, load)) / (2 * h)
                for e in (np.array([h, 0.0]), np.array([0.0, h]))
            ]
        )  # dM[i] = dM/dtheta_i
        gamma = 0.5 * (np.einsum("ikj->kij", dM) + np.einsum("jki->kij", dM) - np.einsum("kij->kij", dM))
        c = np.einsum("kij,i,j->k", gamma, thd, thd)
        np.testing.assert_allclose(bias(theta, thd, (0.0, 0.0, 0.0), par), c, rtol=0, atol=1e-8)
        # the total is the sum of the two parts
        g_body = np.array([0.3, -4.0, -8.9])
        np.testing.assert_allclose(
            bias(theta, thd, g_body, par), c + bias(theta, (0.0, 0.0), g_body, par), rtol=0, atol=1e-8
        )
