"""Attitude laws in closed loop: large-angle recovery the short way, arm-torque compensation (and
the PD's predicted tilt without it), the corrected Eq. 19 ordering with a large desired yaw, and
the fair-PD rule (same linearised poles about hover)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from aeromanip.control.attitude import (
    attitude_error,
    backstepping_torque,
    pd_gains,
    virtual_rate,
    virtual_rate_derivative,
)
from aeromanip.control.controller import N_CONTROL_WS, attitude_torque
from aeromanip.control.layout import C_K1, C_K2, C_KD_ATT, C_KP_ATT, C_WN_RATE, C_XI_RATE, N_CST, S_QD_RAW
from aeromanip.model.arm import P_G as O_G
from aeromanip.model.arm import P_M_HEXA as O_M_HEXA
from aeromanip.model.arm import P_M_LOAD as O_M_LOAD
from aeromanip.model.arm import (
    arm_com,
    arm_gravity_torque,
    arm_mass,
    arm_position_partials,
    arm_positions,
    arm_trig,
    inertia_partials,
    inertia_rate,
    inertia_total,
    oracle_computed_torque,
    oracle_params,
)
from aeromanip.model.layout import P_G, P_M_LOAD, P_N_ROT, X_Q, X_TH, X_W, x_thd
from aeromanip.model.paper_plant import WS_PAPER, paper_derivative
from aeromanip.model.rotors import allocate
from aeromanip.quat import quat_conj, quat_mul, rotmat
from control_helpers import (
    IDENTITY,
    arm_gravity_torque_level,
    assert_thrust_bounds,
    axis_angle,
    cfg_of,
    error_angle_deg,
    hover_thrust,
    inertia_about_oh,
    qmul,
    qz,
    roll_deg,
    rotation_vectors,
    run_attitude,
    setup_of,
    tilt_deg,
)

# ---------------------------------------------------------------- large-angle recovery

X_THD = x_thd(2)  # the paper arm's two joints


def _opar(setup) -> np.ndarray:
    """The 2-link closed forms' parameters (model/arm.py) of the controller's model in ``setup``:
    the test's own law and arm control use them; the plant is the general chain on ``setup.par``."""
    op = oracle_params(setup.cfg)
    op[O_G] = setup.mpar[P_G]
    op[O_M_LOAD] = setup.mpar[P_M_LOAD]
    return op


AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0), "skew": (1.0, -2.0, 1.5)}


@pytest.mark.parametrize("angle", [170.0, 179.0])
@pytest.mark.parametrize("axis", list(AXES))
def test_recovery_from_large_error_takes_the_short_way(axis, angle):
    """Backstepping with its filters, rotor lag and bounds, arm stowed, q_d = identity and
    f_tot = m_tot g held: converges to < 0.5 deg within 8 s without unwinding.

    Measured: about x or y ~1.1 s to 0.5 deg, about z ~5.5-5.8 s (yaw authority is ~30x below
    roll/pitch: c = 0.016 m, and the allocation gives yaw up first), skew axis ~3.3 s."""
    s = setup_of("backstepping")
    ax = np.array(AXES[axis]) / np.linalg.norm(AXES[axis])
    s.x0[X_Q : X_Q + 4] = axis_angle(ax, math.radians(angle))
    tr = run_attitude(s, IDENTITY, 8.0)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    t = tr["t"]
    q = tr["x"][:, X_Q : X_Q + 4]
    err = error_angle_deg(q, IDENTITY)
    assert err[0] == pytest.approx(angle, abs=1e-9)
    # converged: below 0.5 deg over the whole last second
    assert err[t >= 7.0].max() < 0.5
    # short way: the error never grows beyond its initial value (a long-way turn would first have
    # to pass 180 deg); 0.05 deg allows for the first milliseconds of rotor lag (measured 2e-5)
    assert err.max() <= angle + 0.05
    # ... and the integrated attitude never crosses eta = 0 (no passage through 180 deg, which is
    # what unwinding towards -identity would need)
    assert q[:, 0].min() > 0.0
    assert err[np.searchsorted(t, 0.5)] <= angle - 5.0  # decreasing from the start
    v = np.degrees(rotation_vectors(q))
    along = v @ ax
    perp = np.linalg.norm(v - np.outer(along, ax), axis=1)
    if axis != "skew":
        # the rotation stays about the initial axis (measured <= 0.92 deg off it)
        assert perp.max() < 1.5
    else:
        # the skew path bends towards the (slower) yaw axis but never turns back: until the error
        # first falls below 20 deg, its component along the initial axis stays >= 0.3 of the
        # angle (measured >= 0.53)
        first = np.argmax(err < 20.0)
        assert first > 0
        assert np.all(along[:first] >= 0.3 * err[:first])


# ---------------------------------------------------------------- arm torque: backstepping vs PD

ARM_OUT = ("initial.theta_deg=[0,0]", "drag.angular=0")


def _pd_tilt_theory(cfg, kp_xx):
    """PD at rest: Kp eps~ = tau_arm, eps~ = sin(phi/2) e_x. Small-angle form with tau_arm at level
    attitude, and the exact root with tau_arm(phi) = tau_arm(0) cos(phi)."""
    tau0 = abs(arm_gravity_torque_level(cfg, (0.0, 0.0))[0])
    approx = 2.0 * math.asin(tau0 / kp_xx)
    phi = approx
    for _ in range(50):  # Newton on f(phi) = kp sin(phi/2) - tau0 cos(phi)
        f = kp_xx * math.sin(phi / 2) - tau0 * math.cos(phi)
        phi -= f / (0.5 * kp_xx * math.cos(phi / 2) + tau0 * math.sin(phi))
    return tau0, math.degrees(approx), math.degrees(phi)


def test_backstepping_holds_level_with_arm_out():
    s = setup_of("backstepping", *ARM_OUT)
    tr = run_attitude(s, IDENTITY, 8.0)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    t = tr["t"]
    # feed-forward -tau_arm cancels the arm's 2.06 N m exactly (model = plant): zero steady tilt
    assert tilt_deg(tr["x"][t >= 6.0, X_Q : X_Q + 4]).max() < 0.01


def test_pd_tilt_with_arm_out_matches_theory():
    cfg = cfg_of(*ARM_OUT)
    s = setup_of("pd", *ARM_OUT)
    Kp = s.cpar[C_KP_ATT : C_KP_ATT + 9].reshape(3, 3)
    assert Kp[1, 0] == 0.0 and Kp[2, 0] == 0.0  # only the roll channel is involved
    tau0, approx, exact = _pd_tilt_theory(cfg, Kp[0, 0])
    assert tau0 == pytest.approx(2.0601, abs=1e-4)  # (0.35 * 0.15 + 0.35 * 0.45) m * 9.81
    tr = run_attitude(s, IDENTITY, 8.0)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    t = tr["t"]
    q = tr["x"][:, X_Q : X_Q + 4]
    roll = roll_deg(q)
    late = t >= 6.0
    # settled (slowest pole -3.2/s: transient e^-19 after 6 s) ...
    assert np.ptp(roll[late]) < 1e-6
    # ... rolled towards the arm's side (the +y side sinks: negative roll) ...
    assert roll[-1] < 0.0
    assert tilt_deg(q[-1])[0] == pytest.approx(abs(roll[-1]), abs=1e-9)  # a pure roll
    # ... by 2 asin(|tau_arm| / Kp_xx) to within the cos(tilt) it neglects (~0.5 %: 5.76 vs 5.73) ...
    assert abs(roll[-1]) == pytest.approx(approx, rel=0.01)
    # ... and by the exact root to 1e-6 (what is left is the settling tail and rounding)
    assert abs(roll[-1]) == pytest.approx(exact, rel=1e-6)


# ---------------------------------------------------------------- Eq. 19 ordering, yaw 120 deg


@numba.njit(cache=True)
def _rk4(x, f_cmd, tau_j, dist, par, dt, kb, ws):
    nx = x.shape[0]
    paper_derivative(x, f_cmd, tau_j, dist, par, kb[0], ws)
    for i in range(nx):
        kb[4, i] = x[i] + 0.5 * dt * kb[0, i]
    paper_derivative(kb[4], f_cmd, tau_j, dist, par, kb[1], ws)
    for i in range(nx):
        kb[4, i] = x[i] + 0.5 * dt * kb[1, i]
    paper_derivative(kb[4], f_cmd, tau_j, dist, par, kb[2], ws)
    for i in range(nx):
        kb[4, i] = x[i] + dt * kb[2, i]
    paper_derivative(kb[4], f_cmd, tau_j, dist, par, kb[3], ws)
    for i in range(nx):
        x[i] += dt / 6.0 * (kb[0, i] + 2.0 * (kb[1, i] + kb[2, i]) + kb[3, i])
    n = math.sqrt(x[X_Q] ** 2 + x[X_Q + 1] ** 2 + x[X_Q + 2] ** 2 + x[X_Q + 3] ** 2)
    for i in range(4):
        x[X_Q + i] /= n


@numba.njit(cache=True)
def _simulate_ordering(printed, x0, par, opar, k1, k2, qd, f_tot, dt, n_att, n_steps):
    """Unfiltered backstepping (omega_d = 0, analytic omega_c_dot, as use_rate_filter=false) with the
    error q~ = q_d^-1 (x) q (corrected) or q (x) q_d^-1 (printed Eq. 19), hemisphere eta~ >= 0;
    attitude law, allocation and arm hold at 1 / (n_att dt), plant RK4 at dt. Returns q per step."""
    x = x0.copy()
    nx = x.shape[0]
    n = int(par[P_N_ROT])
    kb = np.zeros((5, nx))
    f_cmd = np.zeros(n)
    tmp = np.zeros(2 * n)  # allocate's scratch: >= 2 n_rotors
    ws = np.zeros(WS_PAPER)
    wrench = np.zeros(6)
    tau_j = np.zeros(2)
    dist = np.zeros(9)
    th_r = (x0[X_TH], x0[X_TH + 1])
    qlog = np.full((n_steps + 1, 4), np.nan)
    for k in range(n_steps + 1):
        for i in range(4):
            qlog[k, i] = x[X_Q + i]
        if k == n_steps:
            break
        if k % n_att == 0:
            q = (x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3])
            w = (x[X_W], x[X_W + 1], x[X_W + 2])
            if printed:
                e = quat_mul(q, quat_conj(qd))
                if e[0] < 0.0:
                    e = (-e[0], -e[1], -e[2], -e[3])
            else:
                e = attitude_error(q, qd)
            wc = virtual_rate(e, (0.0, 0.0, 0.0), k1)
            wc_dot = virtual_rate_derivative(e, w, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), k1)
            th = (x[X_TH], x[X_TH + 1])
            thd = (x[X_THD], x[X_THD + 1])
            trig = arm_trig(th)
            rho = arm_positions(trig, opar)
            J = inertia_total(trig, opar, rho)
            Jd = inertia_rate(inertia_partials(trig, opar, rho, arm_position_partials(trig, opar)), thd)
            ta = arm_gravity_torque(rotmat(q), arm_com(opar, rho), arm_mass(opar), opar[O_G])
            tau = backstepping_torque(e, w, wc, wc_dot, J, Jd, ta, k2, True, True)
            wrench[2] = f_tot  # body wrench [0, 0, f_tot, tau]
            wrench[3] = tau[0]
            wrench[4] = tau[1]
            wrench[5] = tau[2]
            allocate(wrench, par, f_cmd, tmp)
            a, b = oracle_computed_torque(th, thd, th_r, (0.0, 0.0), (0.0, 0.0), q, opar, 100.0, 20.0)
            tau_j[0] = a
            tau_j[1] = b
        _rk4(x, f_cmd, tau_j, dist, par, dt, kb, ws)
        ok = True
        for i in range(nx):
            if not math.isfinite(x[i]):
                ok = False
        if not ok:
            break
    return qlog


def _yaw_tilt_target(tilt_deg_: float) -> np.ndarray:
    return qmul(axis_angle((1.0, 0.3, 0.0), math.radians(tilt_deg_)), qz(math.radians(120.0)))


@pytest.mark.parametrize("tilt", [15.0, 20.0])
def test_yaw_120_with_tilt_is_reached(tilt):
    """The package's backstepping (filters on) reaches q_d = q_tilt (x) q_z(120 deg).
    Measured: below 0.5 deg after ~4.4 s (yaw torque saturates on the way)."""
    qd = _yaw_tilt_target(tilt)
    s = setup_of("backstepping")
    tr = run_attitude(s, qd, 10.0)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    err = error_angle_deg(tr["x"][:, X_Q : X_Q + 4], qd)
    assert err[tr["t"] >= 8.0].max() < 0.5


UNFILTERED = ("control.attitude.use_rate_filter=false", "control.attitude.use_quat_filter=false")


def test_ordering_variant_loop_reproduces_the_package():
    """The test's variant loop with the corrected ordering is the package's unfiltered
    backstepping step for step (same plant, rates, allocation, arm hold): so the printed variant
    below differs from the package's law by the error ordering only."""
    qd = _yaw_tilt_target(15.0)
    s = setup_of("backstepping", *UNFILTERED)
    tr = run_attitude(s, qd, 2.0)
    k1 = tuple(s.cpar[C_K1 : C_K1 + 3])
    k2 = tuple(s.cpar[C_K2 : C_K2 + 3])
    ql = _simulate_ordering(False, s.x0, s.par, _opar(s), k1, k2, tuple(qd), hover_thrust(s.par), 0.001, 2, 2000)
    # measured bit-identical; 1e-12 leaves room for a compiler's different operation order only
    assert np.abs(ql - tr["x"][:, X_Q : X_Q + 4]).max() < 1e-12


@pytest.mark.parametrize("tilt", [15.0, 20.0])
def test_printed_eq19_ordering_does_not_reach_yaw_120(tilt):
    """q (x) q_d^-1 is the error in world axes; fed back as a body torque it is rotated by the
    desired yaw (cos 120 deg < 0: positive feedback in roll/pitch). The corrected ordering
    converges in the same loop; the printed one never gets within 10 deg (measured: it wanders
    between ~35 and ~150 deg)."""
    qd = _yaw_tilt_target(tilt)
    s = setup_of("backstepping", *UNFILTERED)
    k1 = tuple(s.cpar[C_K1 : C_K1 + 3])
    k2 = tuple(s.cpar[C_K2 : C_K2 + 3])
    args = (s.x0, s.par, _opar(s), k1, k2, tuple(qd), hover_thrust(s.par), 0.001, 2, 10000)
    t = np.arange(10001) * 0.001
    good = error_angle_deg(_simulate_ordering(False, *args), qd)
    assert good[t >= 8.0].max() < 0.5
    bad = error_angle_deg(_simulate_ordering(True, *args), qd)
    bad = np.where(np.isfinite(bad), bad, 180.0)  # a diverged run counts as not reached
    assert bad[t >= 5.0].min() > 10.0


# ---------------------------------------------------------------- fair PD


def test_pd_gains_are_the_fair_rule():
    """Kp = K2 K1 + I, Kd = K2 + 1/2 J0 K1 with J0 = J_tot at the initial arm pose (independent J0)."""
    cfg = cfg_of()
    s = setup_of("pd")
    k1, k2 = np.array(cfg.control.attitude.k1), np.array(cfg.control.attitude.k2)
    J0 = inertia_about_oh(cfg, np.radians(cfg.initial.theta_deg))
    assert abs(J0[1, 2]) > 1e-4  # the stowed arm's product of inertia: Kd is not diagonal
    Kp_ref = np.diag(k2) @ np.diag(k1) + np.eye(3)
    Kd_ref = np.diag(k2) + 0.5 * J0 @ np.diag(k1)
    Kp, Kd = pd_gains(k1, k2, J0)
    assert np.abs(Kp - Kp_ref).max() < 1e-14 and np.abs(Kd - Kd_ref).max() < 1e-14
    assert np.abs(s.cpar[C_KP_ATT : C_KP_ATT + 9].reshape(3, 3) - Kp_ref).max() < 1e-12
    assert np.abs(s.cpar[C_KD_ATT : C_KD_ATT + 9].reshape(3, 3) - Kd_ref).max() < 1e-12


def _no_gravity(setup):
    """Gravity off in plant and controller model: tau_arm = 0 for both, so that the linearisation
    compares the attitude laws themselves (rotors are not used: torque via the dist slot)."""
    setup.par[P_G] = 0.0
    setup.mpar[P_G] = 0.0
    return setup


def _attitude_rhs(setup, z, tau):
    """[eps_dot, omega_dot] at eps = z[0:3], omega = z[3:6], arm still at its initial pose."""
    x = setup.x0.copy()
    eps = z[0:3]
    x[X_Q] = math.sqrt(1.0 - eps @ eps)
    x[X_Q + 1 : X_Q + 4] = eps
    x[X_W : X_W + 3] = z[3:6]
    x[X_THD : X_THD + 2] = 0.0
    dist = np.zeros(9)
    dist[3:6] = tau
    dx = np.zeros_like(x)
    # uniform thrust: zero rotor torque (Eq. 7), so the torque acting is the law's alone
    op = _opar(setup)
    f = np.full(int(setup.par[P_N_ROT]), (op[O_M_HEXA] + arm_mass(op)) * 9.81 / 6)
    paper_derivative(x, f, np.zeros(2), dist, setup.par, dx, np.zeros(WS_PAPER))
    w = z[3:6]
    return np.concatenate([0.5 * (x[X_Q] * w + np.cross(eps, w)), dx[X_W : X_W + 3]]), x


def _f_package(setup, z):
    """The package's attitude law (PD or backstepping, filters off) at state z."""
    x = _attitude_rhs(setup, z, np.zeros(3))[1]
    cst = np.zeros(N_CST)
    cst[S_QD_RAW : S_QD_RAW + 4] = IDENTITY
    tau = np.array(attitude_torque(x, setup.mpar, setup.cpar, cst, np.zeros(N_CONTROL_WS)))
    return _attitude_rhs(setup, z, tau)[0]


def _ideal_torque(setup, x, wc, wc_dot):
    q = tuple(x[X_Q : X_Q + 4])
    qe = attitude_error(q, tuple(IDENTITY))
    m = _opar(setup)
    trig = arm_trig(tuple(x[X_TH : X_TH + 2]))
    rho = arm_positions(trig, m)
    J = inertia_total(trig, m, rho)
    zero = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # J_dot = 0: arm still
    ta = arm_gravity_torque(rotmat(q), arm_com(m, rho), arm_mass(m), m[O_G])
    k2 = tuple(setup.cpar[C_K2 : C_K2 + 3])
    return np.array(backstepping_torque(qe, tuple(x[X_W : X_W + 3]), wc, wc_dot, J, zero, ta, k2, True, True))


def _f_ideal(setup, z):
    """Unfiltered backstepping with the analytic omega_c_dot (the law the fair rule is derived for)."""
    x = _attitude_rhs(setup, z, np.zeros(3))[1]
    qe = attitude_error(tuple(x[X_Q : X_Q + 4]), tuple(IDENTITY))
    k1 = tuple(setup.cpar[C_K1 : C_K1 + 3])
    zero = (0.0, 0.0, 0.0)
    wc = virtual_rate(qe, zero, k1)
    wcd = virtual_rate_derivative(qe, tuple(z[3:6]), zero, zero, k1)
    return _attitude_rhs(setup, z, _ideal_torque(setup, x, wc, wcd))[0]


def _f_filtered(setup, z):
    """Command-filtered backstepping: z = [eps, omega, x1 (omega_c), x2 (omega_c_dot)], with the
    continuous Eq. 38 that the package's exact per-period step discretises."""
    x = _attitude_rhs(setup, z[:6], np.zeros(3))[1]
    qe = attitude_error(tuple(x[X_Q : X_Q + 4]), tuple(IDENTITY))
    u = np.array(virtual_rate(qe, (0.0, 0.0, 0.0), tuple(setup.cpar[C_K1 : C_K1 + 3])))
    x1, x2 = z[6:9], z[9:12]
    wn, xi = setup.cpar[C_WN_RATE], setup.cpar[C_XI_RATE]
    rhs = _attitude_rhs(setup, z[:6], _ideal_torque(setup, x, tuple(x1), tuple(x2)))[0]
    return np.concatenate([rhs, x2, -wn * wn * (x1 - u) - 2.0 * xi * wn * x2])


def _jacobian(f, setup, n, h=1e-6):
    """Central differences about hover (zero error, zero rates): truncation O(h^2) ~ 1e-10."""
    A = np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        A[:, i] = (f(setup, e) - f(setup, -e)) / (2 * h)
    return A


def _eig(A):
    ev = np.linalg.eigvals(A)
    return ev[np.lexsort((ev.imag, ev.real))]


def _slowest(A, k=6):
    ev = np.linalg.eigvals(A)
    ev = ev[np.argsort(-ev.real)][:k]
    return ev[np.lexsort((ev.imag, ev.real))]


def test_fair_pd_has_the_same_linearised_poles_as_backstepping():
    """About hover with the arm still, the PD (package law, filters off) and the ideal
    backstepping law have the same closed-loop Jacobian, hence the same poles."""
    pd = _no_gravity(setup_of("pd", *UNFILTERED))
    bs = _no_gravity(setup_of("backstepping", *UNFILTERED))
    A_pd = _jacobian(_f_package, pd, 6)
    A_bs = _jacobian(_f_ideal, bs, 6)
    assert np.abs(A_pd - A_bs).max() < 1e-7 * np.abs(A_pd).max()
    ev_pd, ev_bs = _eig(A_pd), _eig(A_bs)
    assert np.all(ev_pd.real < 0)
    assert np.abs(ev_pd - ev_bs).max() < 1e-6 * np.abs(ev_pd).max()


def test_command_filtered_backstepping_tends_to_the_fair_poles():
    """With the Eq. 38 filter in the loop the six slow poles deviate from the PD's by O(1/w_n):
    measured 27 % at w_n = 50 (the default; -6.56 vs -5.15 /s on the slow pair), 11 % at 100,
    0.46 % at 2000. So the fair rule is exact for the ideal law and approximate for the filtered
    one."""
    pd = _no_gravity(setup_of("pd", *UNFILTERED))
    ev_pd = _eig(_jacobian(_f_package, pd, 6))
    devs = []
    for wn in (50.0, 200.0, 2000.0):
        bs = _no_gravity(setup_of("backstepping"))
        bs.cpar[C_WN_RATE] = wn
        ev = _slowest(_jacobian(_f_filtered, bs, 12))
        devs.append(np.max(np.abs(ev - ev_pd) / np.abs(ev_pd)))
    devs = np.array(devs)
    assert np.all(np.diff(devs) < 0)
    assert devs[-1] < 0.01
    assert np.all((devs * np.array([50.0, 200.0, 2000.0]) > 3.0) & (devs * np.array([50.0, 200.0, 2000.0]) < 30.0))


def test_rate_filter_off_switch_is_the_ideal_law():
    """use_rate_filter=false replaces the Eq. 38 filter by the analytic omega_c_dot (layout.py):
    the package's law then has the ideal law's Jacobian, hence exactly the fair PD's poles."""
    pd = _no_gravity(setup_of("pd", *UNFILTERED))
    bs = _no_gravity(setup_of("backstepping", *UNFILTERED))
    A_bs = _jacobian(_f_package, bs, 6)
    A_ideal = _jacobian(_f_ideal, bs, 6)
    A_pd = _jacobian(_f_package, pd, 6)
    assert np.abs(A_bs - A_ideal).max() < 1e-7 * np.abs(A_pd).max()
    assert np.max(np.abs(_eig(A_bs) - _eig(A_pd))) < 1e-6 * np.abs(_eig(A_pd)).max()


def test_only_backstepping_cancels_the_arm_gravity_stiffness():
    """With gravity on, d tau_arm / d attitude enters the PD's linearisation (its poles move, here by
    ~7 % on the slow pair) while backstepping cancels tau_arm(q) exactly: its poles do not move."""
    ev_bs0 = _eig(_jacobian(_f_ideal, _no_gravity(setup_of("backstepping", *UNFILTERED)), 6))
    ev_bs = _eig(_jacobian(_f_ideal, setup_of("backstepping", *UNFILTERED), 6))
    ev_pd0 = _eig(_jacobian(_f_package, _no_gravity(setup_of("pd", *UNFILTERED)), 6))
    ev_pd = _eig(_jacobian(_f_package, setup_of("pd", *UNFILTERED), 6))
    assert np.abs(ev_bs - ev_bs0).max() < 1e-6 * np.abs(ev_bs0).max()
    assert np.abs(ev_pd - ev_pd0).max() > 0.01 * np.abs(ev_pd0).min()
