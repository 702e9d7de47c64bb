"""Command filters: Eq. 38 (rate filter, corrected) and Eq. 39 (quaternion filter, corrected).

Eq. 38: x1_dot = x2, x2_dot = -w_n^2 (x1 - u) - 2 xi w_n x2, advanced exactly per period for a
held input by ``rate_filter_step`` with the transition matrix ``second_order_transition``.
Eq. 39: q_d_dot = 1/2 Q(q_d) omega_d, omega_d_dot = -2 w_n^2 sgn(eta~_d) eps~_d - 2 xi w_n omega_d,
one RK4 step per period by ``quat_filter_step``; for a rotation about a fixed axis it is the
pendulum-like e'' = -2 w_n^2 sin(e/2) - 2 xi w_n e', linear with (w_n, xi) for small e.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromanip.control.filters import quat_filter_step, rate_filter_step, second_order_transition
from aeromanip.control.layout import C_DT_ATT, C_PHI_RATE, C_WN_RATE, C_XI_RATE
from aeromanip.sim.run import closed_loop
from control_helpers import axis_angle, cfg_of, qconj, qmul

WN = 50.0  # rad/s, Eq. 38 default


def _phi_closed_form(wn: float, xi: float, t: float) -> np.ndarray:
    """expm([[0, 1], [-wn^2, -2 xi wn]] t) in closed form (under- or critically damped)."""
    if xi < 1.0:
        wd = wn * math.sqrt(1.0 - xi * xi)
        e = math.exp(-xi * wn * t)
        c, s = math.cos(wd * t), math.sin(wd * t)
        return e * np.array([[c + xi * wn / wd * s, s / wd], [-wn * wn / wd * s, c - xi * wn / wd * s]])
    e = math.exp(-wn * t)
    return e * np.array([[1.0 + wn * t, t], [-wn * wn * t, 1.0 - wn * t]])


def _phi_rk4(wn: float, xi: float, t: float, n: int = 20000) -> np.ndarray:
    """The same matrix by RK4 integration of the ODE from the unit vectors, tiny steps."""
    A = np.array([[0.0, 1.0], [-wn * wn, -2.0 * xi * wn]])
    h = t / n
    X = np.eye(2)
    for _ in range(n):
        k1 = A @ X
        k2 = A @ (X + 0.5 * h * k1)
        k3 = A @ (X + 0.5 * h * k2)
        k4 = A @ (X + h * k3)
        X = X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def _rate_filter_run(wn, xi, dt, n, u_of_k):
    phi = tuple(second_order_transition(wn, xi, dt).ravel())
    out = np.zeros((n + 1, 2))
    x1 = x2 = 0.0
    for k in range(n):
        out[k] = (x1, x2)
        x1, x2 = rate_filter_step(x1, x2, u_of_k(k), phi)
    out[n] = (x1, x2)
    return out


# ---------------------------------------------------------------- Eq. 38


@pytest.mark.parametrize(
    "wn, xi, dt", [(50.0, 0.9, 0.002), (50.0, 0.5, 0.002), (50.0, 1.0, 0.002), (15.0, 0.7, 0.05), (50.0, 0.9, 0.5)]
)
def test_transition_matrix_is_the_exact_solution(wn, xi, dt):
    """Phi = expm(A dt): equal to the closed form (to rounding) and to a fine RK4 integration
    (RK4 with h = dt / 20000: error ~ (wn h)^4 / 120 ~ 1e-13 of the matrix scale)."""
    phi = second_order_transition(wn, xi, dt)
    ref = _phi_closed_form(wn, xi, dt)
    scale = max(1.0, np.abs(ref).max())
    assert np.abs(phi - ref).max() < 1e-12 * scale
    assert np.abs(phi - _phi_rk4(wn, xi, dt)).max() < 1e-9 * scale


def test_transition_matrix_poles_are_the_corrected_ones():
    """eig(Phi) = exp(lambda dt) with lambda = wn (-xi +- j sqrt(1 - xi^2)): the corrected Eq. 38
    (the printed -w_n (x1 - u) would put the poles at -89 and -0.56 rad/s for w_n = 50)."""
    dt = 0.002
    lam = np.log(np.linalg.eigvals(second_order_transition(WN, 0.9, dt)).astype(complex)) / dt
    expected = WN * (-0.9 + 1j * math.sqrt(1 - 0.81) * np.array([1.0, -1.0]))
    assert np.allclose(np.sort_complex(lam), np.sort_complex(expected), rtol=1e-10)


def test_controller_uses_the_transition_of_its_own_period():
    """build_cpar stores Phi for (C_WN_RATE, C_XI_RATE, C_DT_ATT)."""
    cpar = closed_loop(cfg_of(), "backstepping").cpar
    phi = cpar[C_PHI_RATE : C_PHI_RATE + 4].reshape(2, 2)
    ref = _phi_closed_form(cpar[C_WN_RATE], cpar[C_XI_RATE], cpar[C_DT_ATT])
    assert np.abs(phi - ref).max() < 1e-12


@pytest.mark.parametrize("xi", [0.5, 0.9])
def test_step_response(xi):
    dt = 1e-4
    y = _rate_filter_run(WN, xi, dt, 10000, lambda k: 1.0)
    t = np.arange(len(y)) * dt
    wd = WN * math.sqrt(1 - xi * xi)
    # exact discretisation: the samples are the continuous step response at the sample times
    exact = 1.0 - np.exp(-xi * WN * t) * (np.cos(wd * t) + xi * WN / wd * np.sin(wd * t))
    assert np.abs(y[:, 0] - exact).max() < 1e-12
    # overshoot exp(-pi xi / sqrt(1 - xi^2)): the sampled peak is within dt / 2 of the true one,
    # an error <= 1/2 |y''| (dt/2)^2 ~ 1e-6 at most
    overshoot = y[:, 0].max() - 1.0
    assert overshoot == pytest.approx(math.exp(-math.pi * xi / math.sqrt(1 - xi * xi)), abs=1e-5)
    assert t[y[:, 0].argmax()] == pytest.approx(math.pi / wd, abs=dt)
    # 2 % settling time: the rule of thumb 4 / (xi wn) (measured 1 % above it for xi = 0.5, 6 % for
    # xi = 0.9) and never later than where the envelope exp(-xi wn t) / sqrt(1 - xi^2) enters 2 %
    outside = np.nonzero(np.abs(y[:, 0] - 1.0) > 0.02)[0]
    t_s = t[outside[-1] + 1]
    assert t_s == pytest.approx(4.0 / (xi * WN), rel=0.10)
    assert t_s <= -math.log(0.02 * math.sqrt(1 - xi * xi)) / (xi * WN) + dt


@pytest.mark.parametrize("xi", [0.5, 0.9, 1.0])
def test_ramp_lag(xi):
    """For u = s t the steady lag of x1 behind u is 2 xi / wn * s, and x2 -> s.

    The input is held over each period (zero-order hold), which adds exactly half a period of
    lag: lag = (2 xi / wn + dt / 2) s at the sample instants, x2 -> s to O((wn dt)^2 / 12)."""
    dt, s, n = 0.002, 3.0, 2000
    y = _rate_filter_run(WN, xi, dt, n, lambda k: s * k * dt)
    lag = s * n * dt - y[-1, 0]
    assert lag / s == pytest.approx(2 * xi / WN + dt / 2, abs=1e-6)
    assert y[-1, 1] == pytest.approx(s, rel=(WN * dt) ** 2 / 10)


# ---------------------------------------------------------------- Eq. 39


def _quat_filter_run(q_raw, wn, xi, dt=0.002, T=3.0, q0=(1.0, 0.0, 0.0, 0.0), w0=(0.0, 0.0, 0.0)):
    qd, wd = tuple(q0), tuple(w0)
    n = int(round(T / dt))
    out = np.zeros((n + 1, 4))
    for k in range(n + 1):
        out[k] = qd
        if k == n:
            break
        qd, wd, _ = quat_filter_step(qd, wd, tuple(q_raw), wn, xi, dt)
    return out


def _x_angle_deg(q):
    """Signed rotation angle about x of quaternions that rotate about x only (continuous sign)."""
    return np.degrees(2.0 * np.arctan2(q[:, 1], q[:, 0]))


def test_small_step_has_natural_frequency_and_damping():
    """5 deg step about x, xi = 0.5, wn = 15 (the Eq. 39 filter's frequency): overshoot and the
    damped period give back (wn, xi). Nonlinearity sin(e/2) ~ e/2 (1 - e^2/24) is 3e-4 at 5 deg and
    RK4 at wn dt = 0.03 is exact to ~1e-8 (measured: xi and wn recovered to 3e-5); the 0.2 %
    tolerance covers the linear interpolation of the zero crossings."""
    wn, xi, dt, step = 15.0, 0.5, 0.002, 5.0
    q = _quat_filter_run(axis_angle((1, 0, 0), math.radians(step)), wn, xi, dt=dt, T=3.0)
    ang = _x_angle_deg(q)
    assert np.abs(q[:, 2:]).max() == 0.0  # stays on the step's axis
    overshoot = ang.max() / step - 1.0
    assert overshoot == pytest.approx(math.exp(-math.pi * xi / math.sqrt(1 - xi * xi)), rel=0.01)
    # zero crossings of the error are pi / w_d apart (linear interpolation between samples)
    e = ang - step
    idx = np.nonzero(np.sign(e[1:]) != np.sign(e[:-1]))[0]
    tc = (idx + e[idx] / (e[idx] - e[idx + 1])) * dt
    w_d = math.pi / (tc[1] - tc[0])
    ln_os = math.log(overshoot)
    xi_fit = -ln_os / math.sqrt(math.pi**2 + ln_os**2)
    wn_fit = w_d / math.sqrt(1.0 - xi_fit**2)
    assert xi_fit == pytest.approx(xi, rel=2e-3)
    assert wn_fit == pytest.approx(wn, rel=2e-3)


def test_critically_damped_has_no_overshoot():
    wn, step = 15.0, 5.0
    q = _quat_filter_run(axis_angle((1, 0, 0), math.radians(step)), wn, 1.0, T=3.0)
    ang = _x_angle_deg(q)
    assert ang.max() <= step * (1 + 1e-9)
    assert np.all(np.diff(ang) >= -1e-12)
    # 1 % time of (1 + wn t) exp(-wn t): wn t = 6.638 (to the sample, 2 ms)
    t = np.arange(len(ang)) * 0.002
    t99 = t[np.argmax(ang >= 0.99 * step)]
    assert t99 == pytest.approx(6.638 / wn, abs=0.004)


def test_q_d_stays_unit_norm():
    """Random steps (seeded) about random axes, random initial omega_d: |q_d| = 1 to rounding."""
    rng = np.random.default_rng(20240611)
    for _ in range(20):
        q0 = axis_angle(rng.normal(size=3), rng.uniform(0, math.pi))
        q_raw = axis_angle(rng.normal(size=3), rng.uniform(0, math.pi))
        q = _quat_filter_run(q_raw, 15.0, rng.uniform(0.3, 1.0), T=1.0, q0=q0, w0=rng.normal(size=3))
        assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() < 1e-14


@pytest.mark.parametrize("xi", [1.0, 0.5])
def test_large_step_short_way_no_overshoot_past_180(xi):
    """150 deg step: q_d turns the short way (+150, not -210) and never passes 180 deg, so the
    sgn(eta~_d) switch is never crossed; it converges to q_d^o."""
    q_raw = axis_angle((1, 0, 0), math.radians(150.0))
    q = _quat_filter_run(q_raw, 15.0, xi, T=3.0)
    ang = _x_angle_deg(q)
    assert ang.min() >= -1e-12
    assert ang.max() < 180.0
    if xi == 1.0:
        assert np.all(np.diff(ang) >= -1e-12) and ang.max() <= 150.0 + 1e-9
    assert abs(ang[-1] - 150.0) < 1e-3


def test_step_beyond_180_goes_the_other_way():
    """A 210 deg step is a -150 deg rotation: the filter goes the short, negative way (sgn term)."""
    q_raw = axis_angle((1, 0, 0), math.radians(210.0))
    q = _quat_filter_run(q_raw, 15.0, 1.0, T=3.0)
    ang = _x_angle_deg(q)
    assert ang.max() <= 1e-12
    assert ang.min() >= -150.0 - 1e-9
    # converged to the same rotation as q_d^o (quaternion up to sign)
    e = qmul(qconj(q_raw), q[-1])
    assert abs(abs(e[0]) - 1.0) < 1e-9
