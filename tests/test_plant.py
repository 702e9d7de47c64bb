"""The paper plant (Eq. 5-6 corrected): equilibria, free fall, conservation laws, rotor lag,
joint torque limits, drag and disturbance inputs."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import arm as A
from aeromanip.model import layout as L
from aeromanip.model.chain import chain_torque_sat
from aeromanip.model.paper_plant import D_FORCE, D_TORQUE, D_WIND, N_DIST
from aeromanip.model.params import chain_of, euler_to_quat, initial_state
from aeromanip.model.properties import mass_properties
from aeromanip.model.rotors import allocation_matrix, hexacopter_positions, rotor_wrench
from aeromanip.quat import quat_mul, rotmat
from helpers import (
    NO_DRAG,
    J_of,
    cfg_of,
    deriv,
    kinetic_energy,
    make_state,
    opar_of,
    par_of,
    random_unit_quats,
    simulate,
    world_momentum,
)

G = 9.81
X_THD, X_F = L.x_thd(2), L.x_rotor(2)  # the paper vehicle's state: 2 joints, then the rotors
POSES = [(0.0, 0.0), np.radians([-80.0, 164.0]), (-np.pi / 2, 0.0), (0.3, -0.7), (-1.2, 0.9), (2.5, 1.0)]


def qz(yaw: float) -> np.ndarray:
    return euler_to_quat(0.0, 0.0, yaw)


def arm_state(theta, par):
    trig = A.arm_trig(np.asarray(theta, dtype=float))
    return trig, A.arm_positions(trig, par), A.arm_position_partials(trig, par)


def gravity_compensation(theta, q, par) -> np.ndarray:
    """Joint torques that hold the arm still: arm_bias at zero joint rates."""
    trig, _, drho = arm_state(theta, par)
    g_body = np.array(A.gravity_in_body(rotmat(np.asarray(q, dtype=float)), par[L.P_G]))
    return np.array(A.arm_bias(trig, np.zeros(2), g_body, par, drho))


# ---------------------------------------------------------------- equilibrium


@pytest.mark.parametrize("load", [False, True])
@pytest.mark.parametrize("pose", range(len(POSES)))
def test_exact_hover_equilibrium(pose, load):
    """Level (any yaw), at rest, thrusts = mass_properties' hover thrusts (collective m_tot g,
    torque -tau_arm), joints held by gravity compensation: every derivative vanishes. The
    residuals are sums of ~10 terms of size <= 40 N, so rounding leaves <~1e-14; 1e-12 is the
    bound asked for (a wrong sign of tau_arm alone would give omega_dot ~ 10 rad/s^2)."""
    cfg = cfg_of()
    par = par_of(load=load)
    opar = opar_of(load=load)
    theta = np.asarray(POSES[pose], dtype=float)
    mp = mass_properties(cfg, theta, load_attached=load)
    assert mp.hover_feasible
    f_h = mp.hover_thrust_per_rotor
    assert f_h.sum() == pytest.approx(mp.m_tot * G, abs=1e-12)
    for yaw in (0.0, 0.7):
        q = qz(yaw)
        x = make_state(p=(0.3, -0.2, 1.0), q=q, theta=theta, f=0.0)
        x[X_F :] = f_h
        dx = deriv(x, f_h, gravity_compensation(theta, q, opar), par)
        np.testing.assert_allclose(dx, 0.0, rtol=0, atol=1e-12)
    # negative control at the stretched pose: equal thrusts leave the arm's torque unbalanced,
    # and the vehicle rolls toward the arm, J omega_dot = tau_arm (here tau_x < 0)
    if pose == 0:
        assert np.ptp(f_h) > 1.0
        x[X_F :] = f_h.mean()
        dx = deriv(x, x[X_F :], gravity_compensation(theta, q, opar), par)
        wdot = dx[L.X_W : L.X_W + 3]
        np.testing.assert_allclose(J_of(x, par) @ wdot, mp.tau_arm, rtol=1e-12, atol=1e-12)
        assert wdot[0] < -5.0


def test_initial_state_of_the_config_is_in_hover_weight_balance():
    cfg = cfg_of(*NO_DRAG)
    par = par_of(*NO_DRAG)
    opar = opar_of(*NO_DRAG)
    x = initial_state(cfg, par)
    F, _ = rotor_wrench(x, par, X_F)
    ft = F[2]
    assert F[0] == 0.0 and F[1] == 0.0
    m_tot = opar[A.P_M_HEXA] + A.arm_mass(opar)
    assert ft == pytest.approx(m_tot * G, rel=1e-15)
    dx = deriv(x, x[X_F :], np.zeros(2), par)
    assert abs(dx[L.X_V + 2]) < 1e-14  # vertical balance (the arm torque is not trimmed here)


# ---------------------------------------------------------------- free fall and momentum


@pytest.mark.parametrize("load", [False, True])
def test_free_fall(load):
    """Zero thrust and no drag: O_h accelerates at exactly -g e3, whatever the attitude, rates,
    arm pose and arm motion (Eq. 5 with F_b = 0)."""
    par = par_of(*NO_DRAG, load=load)
    rng = np.random.default_rng(40)
    for q in random_unit_quats(rng, 20):
        x = make_state(
            p=rng.normal(size=3),
            v=rng.normal(size=3),
            q=q,
            w=rng.normal(size=3),
            theta=rng.uniform(-3, 3, 2),
            thd=rng.normal(size=2),
            f=0.0,
        )
        dx = deriv(x, np.zeros(6), rng.normal(size=2), par)
        np.testing.assert_allclose(dx[L.X_V : L.X_V + 3], [0.0, 0.0, -G], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(dx[L.X_P : L.X_P + 3], x[L.X_V : L.X_V + 3])
        np.testing.assert_array_equal(dx[X_F :], 0.0)  # thrust state stays at the 0 command


TORQUE_FREE = ("environment.gravity=0", "rotors.time_constant=0", "rotors.thrust_min=0", *NO_DRAG)


def tumbling_state(theta, thd):
    q = euler_to_quat(0.4, -0.3, 1.1)
    return make_state(q=q, w=(2.0, -1.5, 3.0), theta=theta, thd=thd, f=0.0)


def test_torque_free_tumbling_conserves_momentum_and_energy():
    """g = 0, zero thrust, no drag, arm held still: R J omega and 1/2 omega^T J omega are
    invariants. RK4 at dt = 1 ms with |omega| ~ 4 rad/s drifts by ~(|omega| dt)^4 ~ 1e-10
    relative per second; 1e-8 over 3 s is a safe bound (a missing or wrong-signed gyroscopic
    term breaks both at O(1))."""
    par = par_of(*TORQUE_FREE)
    x0 = tumbling_state((0.4, -0.9), (0.0, 0.0))
    traj = simulate(x0, np.zeros(6), np.zeros(2), par, 1e-3, 3000, record_every=50)
    L0, E0 = world_momentum(x0, par), kinetic_energy(x0, par)
    for x in traj:
        np.testing.assert_allclose(world_momentum(x, par), L0, rtol=0, atol=1e-8 * np.linalg.norm(L0))
        assert kinetic_energy(x, par) == pytest.approx(E0, rel=1e-8)
        np.testing.assert_array_equal(x[L.X_TH : L.X_TH + 2], x0[L.X_TH : L.X_TH + 2])  # arm still
    # the motion is a genuine tumble: the body rate swings far from its initial direction
    w0, w = x0[L.X_W : L.X_W + 3], traj[:, L.X_W : L.X_W + 3]
    cosang = w @ w0 / (np.linalg.norm(w, axis=1) * np.linalg.norm(w0))
    assert cosang.min() < np.cos(np.radians(30))


def test_moving_arm_conserves_world_momentum_but_not_energy():
    """In the paper model d/dt (J omega) = J omega_dot + J_dot omega = -omega x J omega + tau, so
    d/dt (R J omega) = R (omega x J omega - omega x J omega + tau) = R tau: with no torque the
    world momentum R J omega is conserved even while J changes. The energy is not:
    d/dt (1/2 omega^T J omega) = -1/2 omega^T J_dot omega. Both are checked along the run."""
    par = par_of(*TORQUE_FREE)
    opar = opar_of(*TORQUE_FREE)
    x0 = tumbling_state((0.4, -0.9), (0.8, -1.0))
    tau_j = np.array([0.02, -0.01])  # moves the arm by ~3 rad at joint rates below ~4 rad/s
    dt, every = 1e-3, 10
    traj = simulate(x0, np.zeros(6), tau_j, par, dt, 3000, record_every=every)
    L0 = world_momentum(x0, par)
    for x in traj:
        np.testing.assert_allclose(world_momentum(x, par), L0, rtol=0, atol=1e-8 * np.linalg.norm(L0))
    assert np.ptp(traj[:, L.X_TH]) > 1.0  # the arm really moved (J changed)
    E = np.array([kinetic_energy(x, par) for x in traj])
    assert np.ptp(E) / E[0] > 0.05  # energy is not conserved: a >5 % swing

    def edot(x):
        trig, rho, drho = arm_state(x[L.X_TH : L.X_TH + 2], opar)
        Jdot = np.array(A.inertia_rate(A.inertia_partials(trig, opar, rho, drho), x[X_THD : X_THD + 2]))
        w = x[L.X_W : L.X_W + 3]
        return -0.5 * w @ Jdot @ w

    # E(T) - E(0) = integral of -1/2 w^T J_dot w (Simpson over samples 10 ms apart: the
    # integrand varies on ~0.3 s scales, so the quadrature error is ~1e-7 of the change)
    r = np.array([edot(x) for x in traj])
    h = every * dt
    integral = h / 3 * (r[0] + r[-1] + 4 * r[1:-1:2].sum() + 2 * r[2:-1:2].sum())
    assert E[-1] - E[0] == pytest.approx(integral, rel=1e-5)
    assert abs(E[-1] - E[0]) > 0.01 * E[0]


# ---------------------------------------------------------------- Eq. 5-6 term by term


def test_rotational_and_translational_equations_at_random_states():
    """At random states, the derivative satisfies Eq. 5 and Eq. 6 assembled from the pieces:
    J w_dot + J_dot w = -w x J w + tau + tau_arm - c_w w + tau_ext, with J_dot formed from the
    analytic D_theta J (not inertia_rate_times, which the plant uses) and tau from B f."""
    cfg = cfg_of()
    par = par_of(load=True)
    opar = opar_of(load=True)
    rng = np.random.default_rng(41)
    m_tot = opar[A.P_M_HEXA] + A.arm_mass(opar)
    for q in random_unit_quats(rng, 20):
        x = make_state(
            v=rng.normal(size=3),
            q=q,
            w=rng.normal(size=3) * 2,
            theta=rng.uniform(-3, 3, 2),
            thd=rng.normal(size=2),
            f=0.0,
        )
        x[X_F :] = rng.uniform(0, 12.1, size=6)
        dist = rng.normal(size=N_DIST)
        dx = deriv(x, rng.uniform(0, 12.1, 6), rng.normal(size=2), par, dist)
        R = np.array(rotmat(q))
        B = allocation_matrix(hexacopter_positions(cfg.rotors.radius, cfg.rotors.angles_deg), cfg.rotors.spin,
                              cfg.rotors.yaw_moment_coefficient)  # Eq. 7 from the geometry
        wrench = B @ x[X_F :]
        v = x[L.X_V : L.X_V + 3]
        lhs = m_tot * dx[L.X_V : L.X_V + 3]
        drag = -cfg.drag.linear * (v - dist[D_WIND : D_WIND + 3])
        rhs = -m_tot * G * np.array([0, 0, 1]) + R @ [0, 0, wrench[0]] + drag + dist[D_FORCE : D_FORCE + 3]
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)
        trig, rho, drho = arm_state(x[L.X_TH : L.X_TH + 2], opar)
        J = np.array(A.inertia_total(trig, opar, rho))
        Jdot = np.array(A.inertia_rate(A.inertia_partials(trig, opar, rho, drho), x[X_THD : X_THD + 2]))
        w = x[L.X_W : L.X_W + 3]
        tau_arm = np.array(A.arm_gravity_torque(R, A.arm_com(opar, rho), A.arm_mass(opar), G))
        rhs = -np.cross(w, J @ w) + wrench[1:] + tau_arm - cfg.drag.angular * w + dist[D_TORQUE : D_TORQUE + 3]
        np.testing.assert_allclose(J @ dx[L.X_W : L.X_W + 3] + Jdot @ w, rhs, rtol=0, atol=1e-12)
        # quaternion kinematics q_dot = 1/2 q (x) [0, w]
        np.testing.assert_allclose(dx[L.X_Q : L.X_Q + 4], 0.5 * np.array(quat_mul(q, np.array([0.0, *w]))), atol=1e-15)


# ---------------------------------------------------------------- rotors, joints, drag


def test_rotor_lag_is_first_order_with_20ms():
    """f_dot = (clip(f_cmd) - f) / T with T = 0.02 s: f(t) = f_c + (f0 - f_c) exp(-t/T), commands
    outside [0, 12.1] N clipped. RK4 at dt = 1 ms (dt/T = 0.05) has a relative error per step of
    (dt/T)^5/120 ~ 3e-9, so ~3e-7 N over 100 steps on a 12 N step; 1e-6 N is the bound."""
    par = par_of()
    assert par[L.P_T_ROT] == 0.02
    f0 = np.array([3.0, 6.0, 0.0, 12.1, 5.0, 8.0])
    f_cmd = np.array([9.0, 20.0, -4.0, 0.0, 5.0, 2.0])
    f_c = np.clip(f_cmd, 0.0, 12.1)
    x0 = make_state(q=(1, 0, 0, 0), f=0.0)
    x0[X_F :] = f0
    dx = deriv(x0, f_cmd, np.zeros(2), par)
    np.testing.assert_allclose(dx[X_F :], (f_c - f0) / 0.02, rtol=1e-15)
    traj = simulate(x0, f_cmd, np.zeros(2), par, 1e-3, 100, record_every=1)
    t = np.arange(101) * 1e-3
    expected = f_c + (f0 - f_c) * np.exp(-t[:, None] / 0.02)
    np.testing.assert_allclose(traj[:, X_F :], expected, rtol=0, atol=1e-6)
    # one time constant: 63.2 % of the step done
    np.testing.assert_allclose((traj[20, X_F :] - f0)[f_c != f0] / (f_c - f0)[f_c != f0], 1 - np.exp(-1), atol=1e-8)
    # the lagged state, not the command, produces the wrench: hover state, zero command
    x = make_state(f=0.0)
    x[X_F :] = 3.7 * G / 6
    dx = deriv(x, np.zeros(6), np.zeros(2), par_of(*NO_DRAG))
    assert abs(dx[L.X_V + 2]) < 1e-14


def test_no_lag_thrust_equals_clipped_command():
    par = par_of("rotors.time_constant=0")
    f_cmd = np.array([9.0, 20.0, -4.0, 0.0, 5.0, 2.0])
    x = make_state(f=1.0)
    dx = deriv(x, f_cmd, np.zeros(2), par)
    np.testing.assert_array_equal(dx[X_F :], 0.0)
    # level and at rest: v_z_dot = sum clip(f_cmd) / m_tot - g, the state's 1 N ignored
    assert dx[L.X_V + 2] == pytest.approx(np.clip(f_cmd, 0.0, 12.1).sum() / 3.7 - G, abs=1e-14)
    x1 = simulate(x, f_cmd, np.zeros(2), par, 1e-3, 1)
    np.testing.assert_array_equal(x1[X_F :], np.clip(f_cmd, 0.0, 12.1))


def test_joint_torque_saturation():
    """|tau_j| is limited to arm.torque_limit = 4 N m per joint; inside the limit the joint
    accelerations obey M(theta) theta_dd = tau - bias, so M (a(tau_a) - a(tau_b)) = tau_a - tau_b."""
    par = par_of()
    opar = opar_of()
    assert tuple(opar[A.P_TAU_J_MAX : A.P_TAU_J_MAX + 2]) == (4.0, 4.0)
    assert [chain_torque_sat(chain_of(par), k, 1e3) for k in range(2)] == [4.0, 4.0]
    rng = np.random.default_rng(42)
    for q in random_unit_quats(rng, 10):
        theta = rng.uniform(-3, 3, 2)
        x = make_state(q=q, w=rng.normal(size=3), theta=theta, thd=rng.normal(size=2), f=5.0)

        def acc(tau, x=x):
            return deriv(x, np.full(6, 5.0), tau, par)[X_THD : X_THD + 2]

        np.testing.assert_array_equal(acc([10.0, -7.0]), acc([4.0, -4.0]))
        np.testing.assert_array_equal(acc([-1e6, 4.5]), acc([-4.0, 4.0]))
        m11, m12, m22 = A.arm_mass_matrix(A.arm_trig(theta), opar)
        M = np.array([[m11, m12], [m12, m22]])
        np.testing.assert_allclose(M @ (acc([4.0, -4.0]) - acc([3.9, -3.5])), [0.1, -0.5], rtol=1e-10)
        # rest of the state derivative does not see the joint torque (paper model)
        d_hi = deriv(x, np.full(6, 5.0), [4.0, -4.0], par)
        d_lo = deriv(x, np.full(6, 5.0), [0.0, 0.0], par)
        np.testing.assert_array_equal(np.delete(d_hi, [X_THD, X_THD + 1]), np.delete(d_lo, [X_THD, X_THD + 1]))


def test_drag_and_disturbance_inputs():
    """Drag force -0.3 (v - wind) N in world axes, drag torque -0.01 omega N m in body axes, and
    the external force/torque inputs enter Eq. 5/6 additively."""
    par = par_of()
    par_nd = par_of(*NO_DRAG)
    q = euler_to_quat(0.2, -0.4, 0.9)
    x = make_state(v=(1.0, -2.0, 0.5), q=q, w=(0.5, -0.2, 0.1), theta=(0.3, 0.4), f=4.0)
    wind = np.array([0.3, 0.4, -0.2])
    dist = np.zeros(N_DIST)
    dist[D_WIND : D_WIND + 3] = wind
    m_tot = 3.7
    d = deriv(x, np.full(6, 4.0), np.zeros(2), par, dist)
    d0 = deriv(x, np.full(6, 4.0), np.zeros(2), par_nd, dist)
    v = x[L.X_V : L.X_V + 3]
    np.testing.assert_allclose(m_tot * (d - d0)[L.X_V : L.X_V + 3], -0.3 * (v - wind), rtol=1e-12)
    J = J_of(x, par)
    np.testing.assert_allclose(J @ (d - d0)[L.X_W : L.X_W + 3], -0.01 * x[L.X_W : L.X_W + 3], rtol=1e-10)
    # wind with v = wind: no drag force
    x_w = x.copy()
    x_w[L.X_V : L.X_V + 3] = wind
    dw = deriv(x_w, np.full(6, 4.0), np.zeros(2), par, dist)
    dw0 = deriv(x_w, np.full(6, 4.0), np.zeros(2), par_nd, dist)
    np.testing.assert_allclose(dw[L.X_V : L.X_V + 3], dw0[L.X_V : L.X_V + 3], rtol=0, atol=1e-15)
    # external force (world) and torque (body)
    ext = dist.copy()
    ext[D_FORCE : D_FORCE + 3] = [1.0, -2.0, 3.0]
    ext[D_TORQUE : D_TORQUE + 3] = [0.2, 0.1, -0.3]
    de = deriv(x, np.full(6, 4.0), np.zeros(2), par, ext)
    np.testing.assert_allclose(m_tot * (de - d)[L.X_V : L.X_V + 3], [1.0, -2.0, 3.0], rtol=1e-12)
    np.testing.assert_allclose(J @ (de - d)[L.X_W : L.X_W + 3], [0.2, 0.1, -0.3], rtol=1e-10, atol=1e-15)
