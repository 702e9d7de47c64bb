"""Position loop (Eq. 13-18 corrected: PID with anti-windup and tilt limit), computed-torque arm
tracking, thrust bounds and the bounded allocation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromanip.control.layout import C_DT_ATT, C_I_LIM, C_KI_POS, C_KP_ARM, C_TILT_MAX, N_CST, S_INT
from aeromanip.control.position import position_control
from aeromanip.model.layout import P_F_MAX, P_F_MIN, P_N_ROT, X_TH
from aeromanip.model.rotors import allocate
from aeromanip.sim.run import run
from control_helpers import (
    STOWED_DEG,
    assert_thrust_bounds,
    axis_angle,
    cfg_of,
    const_arm,
    const_ref,
    qmul,
    qz,
    rotm,
    setup_of,
    tilt_deg,
    total_mass,
)

LAWS = ["backstepping", "pd"]
STOWED = np.radians(STOWED_DEG)
CLIMB_T = np.array([0.0, 4.0])
CLIMB_WP = np.array([[0.0, 0.0, 0.25, 0.0], [0.0, 0.0, 1.0, 0.0]])
AT_HOVER = ("initial.position=[0,0,1]",)


# ---------------------------------------------------------------- closed loop


@pytest.mark.parametrize("law", LAWS)
def test_climb_to_hover_bounded_overshoot(law):
    """From rest at p_z = 0.25 m to (0, 0, 1) along the quintic waypoint reference: overshoot
    below 10 % of the 0.75 m step (measured 0.23 %: the reference's feed-forward does the work)
    and no steady error."""
    s = setup_of(law)
    arm_t, arm_wp = const_arm(STOWED)
    tr = run(s, 15.0, CLIMB_T, CLIMB_WP, arm_t, arm_wp, log_every=1)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    z = tr["x"][:, 2]
    assert (z.max() - 1.0) / 0.75 < 0.10
    assert abs(z[-1] - 1.0) < 1e-3


def _linear_pid_step_overshoot(kp, kd, ki):
    """Step overshoot of z'' = kp (r - z) - kd z' + ki int(r - z) (derivative on the measurement,
    as for a held reference), by RK4 of the 3-state linear model."""
    A = np.array([[0.0, 1.0, 0.0], [-kp, -kd, ki], [-1.0, 0.0, 0.0]])
    b = np.array([0.0, kp, 1.0])
    x = np.zeros(3)
    h = 1e-3
    zmax = 0.0
    for _ in range(30000):
        k1 = A @ x + b
        k2 = A @ (x + 0.5 * h * k1) + b
        k3 = A @ (x + 0.5 * h * k2) + b
        k4 = A @ (x + h * k3) + b
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        zmax = max(zmax, x[0])
    return zmax - 1.0


def test_raw_step_overshoot_is_the_linear_pid_design():
    """A raw step (no quintic) overshoots by what the PID's zeros predict for the vertical loop,
    18.6 % for kp 6, kd 4.5, ki 2 (poles -2, -2, -0.5); measured 18.4 % in closed loop (rotor lag,
    ZOH at 250 Hz): within one percentage point. So the < 10 % bound above is the reference's."""
    cfg = cfg_of()
    c = cfg.control.position
    s = setup_of("backstepping")
    ref_t, ref_wp = const_ref((0.0, 0.0, 1.0))
    arm_t, arm_wp = const_arm(STOWED)
    tr = run(s, 15.0, ref_t, ref_wp, arm_t, arm_wp, log_every=1)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    overshoot = (tr["x"][:, 2].max() - 1.0) / 0.75
    assert overshoot == pytest.approx(_linear_pid_step_overshoot(c.kp[2], c.kd[2], c.ki[2]), abs=0.01)


@pytest.mark.parametrize("law", LAWS)
def test_constant_disturbance_force_is_integrated_out(law):
    """A constant world force [1.5, -1.0, 2.0] N: zero steady error thanks to the integrator
    (needs |Ki int| = |F| / m_tot <= 0.54 m/s^2, inside the 2-3 m/s^2 clamp). Measured ~1e-5 m
    after 30 s (slowest closed-loop pole -0.5/s: e^-15 of the initial transient is left)."""
    s = setup_of(law)
    s.dist[0:3] = [1.5, -1.0, 2.0]
    arm_t, arm_wp = const_arm(STOWED)
    tr = run(s, 30.0, CLIMB_T, CLIMB_WP, arm_t, arm_wp, log_every=10)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    assert np.linalg.norm(tr["x"][-1, 0:3] - [0.0, 0.0, 1.0]) < 1e-3


def test_anti_windup_leaves_the_predicted_offset():
    """10 N along x needs Ki int = -F / m_tot = -2.70 m/s^2, beyond the 2 m/s^2 clamp: the integral
    saturates and the proportional term takes the rest, e_x = (F / m_tot - I_lim) / Kp_x."""
    cfg = cfg_of()
    s = setup_of("backstepping")
    s.dist[0] = 10.0
    arm_t, arm_wp = const_arm(STOWED)
    tr = run(s, 40.0, CLIMB_T, CLIMB_WP, arm_t, arm_wp, log_every=10)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    c = cfg.control.position
    predicted = (10.0 / total_mass(s.par) - c.integral_limit[0]) / c.kp[0]
    p = tr["x"][-1, 0:3]
    assert p[0] == pytest.approx(predicted, abs=1e-4)  # settled: e^-20 of the transient left
    assert abs(p[1]) < 1e-3 and abs(p[2] - 1.0) < 1e-3


def _call(p, v, p_ref, v_ref, a_ref, yaw, q, m, g, cpar, cst, dt):
    return position_control(
        tuple(map(float, p)),
        tuple(map(float, v)),
        tuple(map(float, p_ref)),
        tuple(map(float, v_ref)),
        tuple(map(float, a_ref)),
        float(yaw),
        tuple(map(float, q)),
        m,
        g,
        cpar,
        cst,
        dt,
    )


def test_anti_windup_clamps_ki_times_integral():
    s = setup_of("backstepping")
    cpar = s.cpar
    ki = cpar[C_KI_POS : C_KI_POS + 3]
    lim = cpar[C_I_LIM : C_I_LIM + 3]
    cst = np.zeros(N_CST)
    m, g, dt = total_mass(s.par), 9.81, 0.004
    e = np.array([5.0, -5.0, 5.0])
    for _ in range(2000):  # 8 s of a 5 m error: the unclamped integral would reach 40 m s
        _call(-e, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.0, (1, 0, 0, 0), m, g, cpar, cst, dt)
        assert np.all(np.abs(ki * cst[S_INT : S_INT + 3]) <= lim * (1 + 1e-12))
    assert np.allclose(ki * cst[S_INT : S_INT + 3], np.sign(e) * lim, rtol=1e-12)
    # no windup to unwind: once the error reverses, the integral leaves the clamp at once
    before = cst[S_INT : S_INT + 3].copy()
    _call(e, (0, 0, 0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.0, (1, 0, 0, 0), m, g, cpar, cst, dt)
    assert np.allclose(cst[S_INT : S_INT + 3], before - e * dt, rtol=1e-12)


@pytest.mark.parametrize("law", LAWS)
def test_tilt_limit_holds_for_a_10m_step(law):
    """q_d^o never asks for more than tilt_max (30 deg) and the vehicle follows within the
    attitude loop's transient (measured 31.4 deg backstepping, 31.0 deg PD: margin 2.5 deg)."""
    cfg = cfg_of(*AT_HOVER)
    s = setup_of(law, *AT_HOVER)
    ref_t, ref_wp = const_ref((10.0, 0.0, 1.0))
    arm_t, arm_wp = const_arm(STOWED)
    tr = run(s, 15.0, ref_t, ref_wp, arm_t, arm_wp, log_every=1)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    tilt_max = cfg.control.position.tilt_max_deg
    assert tilt_deg(tr["q_d"]).max() <= tilt_max + 1e-6
    assert tilt_deg(tr["x"][:, 6:10]).max() <= tilt_max + 2.5
    assert tilt_deg(tr["x"][:, 6:10]).max() > tilt_max - 1.0  # the limit was actually reached
    assert abs(tr["x"][-1, 0] - 10.0) < 0.02
    assert tr["x"][:, 2].min() > 0.9  # altitude held while tilted (thrust on the a_d axis)


# ---------------------------------------------------------------- position_control, directly


def _reference_position_control(p, v, p_ref, v_ref, a_ref, q, m, g, c, integ, dt):
    """Eq. 13 corrected, tilt limit and thrust projection, from the configuration (numpy)."""
    e = p_ref - p
    ki = np.array(c.ki)
    integ = np.clip(integ + e * dt, -np.array(c.integral_limit) / ki, np.array(c.integral_limit) / ki)
    a = np.array(c.kp) * e + np.array(c.kd) * (v_ref - v) + ki * integ + a_ref + [0.0, 0.0, g]
    a[2] = max(a[2], c.min_vertical_accel)
    h, hmax = np.hypot(a[0], a[1]), a[2] * math.tan(math.radians(c.tilt_max_deg))
    if h > hmax:
        a[:2] *= hmax / h
    f_tot = max(0.0, m * a @ (rotm(q) @ [0.0, 0.0, 1.0]))
    return f_tot, a / np.linalg.norm(a), integ


def test_desired_attitude_exact_at_hover():
    s = setup_of("backstepping")
    m, g = total_mass(s.par), 9.81
    p = (0.3, -0.2, 1.0)
    for yaw in (0.0, 0.7, -2.5, math.pi):
        cst = np.zeros(N_CST)
        f_tot, qd = _call(p, (0, 0, 0), p, (0, 0, 0), (0, 0, 0), yaw, (1, 0, 0, 0), m, g, s.cpar, cst, 0.004)
        assert f_tot == pytest.approx(m * g, rel=1e-14)
        # zero error: no tilt, and the yaw input is the whole of q_d
        assert np.abs(np.array(qd) - qz(yaw)).max() < 1e-15


def test_desired_attitude_random_inputs():
    """Seeded random states and references: q_d is a unit quaternion, its thrust axis R(q_d) e3 is
    the direction of the (tilt-limited) a_d computed independently, the part of q_d left after
    removing q_z(yaw) is a pure tilt (no twist about z), and f_tot and the integral match."""
    cfg = cfg_of()
    c = cfg.control.position
    s = setup_of("backstepping")
    m, g, dt = total_mass(s.par), cfg.environment.gravity, 0.004
    tilt_max = s.cpar[C_TILT_MAX]
    rng = np.random.default_rng(7)
    for _ in range(300):
        p, p_ref = rng.normal(size=3) * 2.0, rng.normal(size=3) * 2.0
        v, v_ref, a_ref = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        q = axis_angle(rng.normal(size=3), rng.uniform(0.0, 0.6))
        yaw = rng.uniform(-math.pi, math.pi)
        integ = rng.normal(size=3) * 0.3
        cst = np.zeros(N_CST)
        cst[S_INT : S_INT + 3] = integ
        f_tot, qd = _call(p, v, p_ref, v_ref, a_ref, yaw, q, m, g, s.cpar, cst, dt)
        f_ref, f_hat, integ_ref = _reference_position_control(p, v, p_ref, v_ref, a_ref, q, m, g, c, integ, dt)
        qd = np.array(qd)
        assert abs(np.linalg.norm(qd) - 1.0) < 1e-14
        assert np.abs(rotm(qd)[:, 2] - f_hat).max() < 1e-12
        assert math.acos(min(1.0, f_hat[2])) <= tilt_max + 1e-12
        tilt_part = qmul(qd, qz(-yaw))
        assert abs(tilt_part[3]) < 1e-14 and tilt_part[0] > 0.0
        assert f_tot == pytest.approx(f_ref, rel=1e-12, abs=1e-12)
        assert np.abs(cst[S_INT : S_INT + 3] - integ_ref).max() < 1e-14


# ---------------------------------------------------------------- arm: computed torque


def _quintic(t, t0, T, a, b):
    tau = np.clip((t - t0) / T, 0.0, 1.0)
    return a + (b - a) * tau**3 * (10 - 15 * tau + 6 * tau**2)


@pytest.mark.parametrize("law", LAWS)
def test_fast_arm_move_is_tracked(law):
    """Stowed (-80, 164) deg to (0, 0) in 0.6 s while hovering. The controller's arm model is the
    plant's, so the error obeys e'' + Kd e' + Kp e = d with d the zero-order-hold mismatch of the
    500 Hz torque, |d| <~ (max jerk of the reference) * dt_att. Kd = 20, Kp = 100 is critically
    damped: the impulse response is >= 0 with integral 1 / Kp, hence
    |e| <= 60 |delta| / T^3 * dt_att / Kp = 0.44 deg (joint 1), 0.91 deg (joint 2).
    Measured 0.08 and 0.20 deg. Joint torques stay within their limits."""
    s = setup_of(law, *AT_HOVER)
    t0, T = 1.0, 0.6
    a, b = STOWED, np.zeros(2)
    arm_t = np.array([0.0, t0, t0 + T])
    arm_wp = np.array([a, a, b])
    ref_t, ref_wp = const_ref((0.0, 0.0, 1.0))
    tr = run(s, 3.0, ref_t, ref_wp, arm_t, arm_wp, log_every=1)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    t = tr["t"]
    th = tr["x"][:, X_TH : X_TH + 2]
    ref = np.column_stack([_quintic(t, t0, T, a[k], b[k]) for k in range(2)])
    err = np.abs(th - ref).max(axis=0)
    bound = 60.0 * np.abs(b - a) / T**3 * s.cpar[C_DT_ATT] / s.cpar[C_KP_ARM]
    assert np.all(err < bound), (np.degrees(err), np.degrees(bound))
    assert np.all(err < np.radians(1.0))
    assert np.abs(th[-1] - b).max() < 1e-4  # arrived
    lim = np.array(cfg_of(*AT_HOVER).arm.torque_limit)
    assert np.all(np.abs(tr["tau_j"]) <= lim + 1e-12)


# ---------------------------------------------------------------- allocation under saturation


def _B(cfg):
    """Eq. 7 from the geometry: columns [1, y_i, -x_i, s_i c]."""
    a = np.radians(cfg.rotors.angles_deg)
    r = cfg.rotors.radius
    yaw = np.array(cfg.rotors.spin) * cfg.rotors.yaw_moment_coefficient
    return np.vstack([np.ones(a.size), r * np.sin(a), -r * np.cos(a), yaw])


def test_allocate_keeps_collective_thrust_when_torque_saturates():
    cfg = cfg_of()
    s = setup_of("backstepping")
    par = s.par
    n = int(par[P_N_ROT])
    lo, hi = par[P_F_MIN], par[P_F_MAX]
    B = _B(cfg)
    rng = np.random.default_rng(11)
    f = np.zeros(n)
    tmp = np.zeros(2 * n)  # allocate's scratch: >= 2 n_rotors (rotors.py)
    saturated = 0
    for _ in range(500):
        f_tot = rng.uniform(n * lo + 1.0, n * hi - 1.0)
        tau = rng.normal(size=3) * rng.choice([0.05, 1.0, 20.0, 200.0])
        flags = allocate(np.array([0.0, 0.0, f_tot, *tau]), par, f, tmp)
        assert f.min() >= lo - 1e-12 and f.max() <= hi + 1e-12
        w = B @ f
        assert w[0] == pytest.approx(f_tot, abs=1e-9)  # collective kept, saturated or not
        if flags == 0:
            assert np.abs(w[1:] - tau).max() < 1e-9  # met exactly when feasible
        else:
            saturated += 1
            # roll/pitch scaled down, never turned: same direction as asked
            rp, rp_req = w[1:3], tau[0:2]
            assert abs(rp[0] * rp_req[1] - rp[1] * rp_req[0]) < 1e-9 * max(1.0, np.linalg.norm(rp_req)) ** 2
            assert rp @ rp_req >= -1e-12
            assert np.linalg.norm(rp) <= np.linalg.norm(rp_req) + 1e-9
            assert w[3] * tau[2] >= -1e-12 and abs(w[3]) <= abs(tau[2]) + 1e-12  # yaw: scaled too
    assert saturated > 100  # the test did exercise saturation
