"""The exact multibody plant (model/full_plant.py): invariants, equilibria, structure, and what
the paper's plant misses. The independent check against MuJoCo is in test_mujoco_crosscheck.py."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import arm as A
from aeromanip.model import layout as L
from aeromanip.model.full_plant import FW_M, FW_R, WS_FULL, assemble, full_derivative
from aeromanip.model.paper_plant import N_DIST, WS_PAPER, paper_derivative
from aeromanip.model.params import build_params
from aeromanip.model.properties import mass_properties
from aeromanip.quat import rotmat
from aeromanip.sim.integrator import make_rk4_buffer, rollout_constant
from aeromanip.sim.plants import PLANT_FULL
from helpers import cfg_of, opar_of, rot_x, skew

X_THD, X_F = L.x_thd(2), L.x_rotor(2)  # the paper vehicle: 2 joints, then the rotors

FREE = ("environment.gravity=0", "drag.linear=0", "drag.angular=0", "rotors.time_constant=0")


def _bodies(x: np.ndarray, par: np.ndarray):
    """Every body's mass, CoM position and velocity (world), inertia (world axes) and angular
    velocity (world): an independent kinematic description of the tree, in numpy (``par``: the
    2-link oracle's parameters, model/arm.py)."""
    R = np.array(rotmat(x[L.X_Q : L.X_Q + 4]))
    p, v, w = x[L.X_P : L.X_P + 3], x[L.X_V : L.X_V + 3], x[L.X_W : L.X_W + 3]
    t1, t2 = x[L.X_TH : L.X_TH + 2]
    d1, d2 = x[X_THD : X_THD + 2]
    l1, l2, lc1, lc2 = par[A.P_L1], par[A.P_L2], par[A.P_LC1], par[A.P_LC2]
    r0 = par[A.P_PIVOT : A.P_PIVOT + 3]
    u = lambda a: np.array([0.0, np.cos(a), np.sin(a)])  # noqa: E731
    du = lambda a: np.array([0.0, -np.sin(a), np.cos(a)])  # noqa: E731
    pts = [
        (par[A.P_M1], r0 + lc1 * u(t1), lc1 * du(t1) * d1, par[A.P_JC1 : A.P_JC1 + 3], t1, d1),
        (par[A.P_M2], r0 + l1 * u(t1) + lc2 * u(t1 + t2), l1 * du(t1) * d1 + lc2 * du(t1 + t2) * (d1 + d2),
         par[A.P_JC2 : A.P_JC2 + 3], t1 + t2, d1 + d2),
        (par[A.P_M_LOAD], r0 + l1 * u(t1) + l2 * u(t1 + t2), l1 * du(t1) * d1 + l2 * du(t1 + t2) * (d1 + d2),
         np.zeros(3), t1 + t2, d1 + d2),
    ]
    out = [(par[A.P_M_HEXA], p, v, R @ par[A.P_J_HEXA : A.P_J_HEXA + 9].reshape(3, 3) @ R.T, R @ w)]
    for m, rho, rho_dot, jc, a, adot in pts:
        Ib = R @ rot_x(a) @ np.diag(jc) @ rot_x(a).T @ R.T
        out.append((m, p + R @ rho, v + R @ (np.cross(w, rho) + rho_dot), Ib, R @ (w + np.array([adot, 0, 0]))))
    return out


def momenta(x: np.ndarray, par: np.ndarray):
    """Linear momentum, angular momentum about the world origin, kinetic energy (world)."""
    P, H, T = np.zeros(3), np.zeros(3), 0.0
    for m, c, v, I, w in _bodies(x, par):
        P += m * v
        H += m * np.cross(c, v) + I @ w
        T += 0.5 * m * v @ v + 0.5 * w @ I @ w
    return P, H, T


def _random_state(rng, par, n=6) -> np.ndarray:
    x = np.zeros(L.state_size(n, 2))
    x[L.X_P : L.X_P + 3] = rng.normal(size=3)
    x[L.X_V : L.X_V + 3] = rng.normal(size=3)
    q = rng.normal(size=4)
    x[L.X_Q : L.X_Q + 4] = q / np.linalg.norm(q)
    x[L.X_W : L.X_W + 3] = rng.normal(size=3)
    x[L.X_TH : L.X_TH + 2] = rng.uniform(-np.pi, np.pi, 2)
    x[X_THD : X_THD + 2] = rng.normal(scale=2.0, size=2)
    return x


def _drifts(x0, par, opar, dt, T=2.0):
    x = x0.copy()
    P0, H0, T0 = momenta(x, opar)
    kb = make_rk4_buffer(x.size)
    rollout_constant(PLANT_FULL, x, np.zeros(6), np.zeros(2), np.zeros(N_DIST), par, dt, int(round(T / dt)), kb)
    P1, H1, T1 = momenta(x, opar)
    return np.array([np.abs(P1 - P0).max(), np.abs(H1 - H0).max(), abs(T1 - T0) / T0])


@pytest.mark.parametrize("load", [False, True])
def test_free_tree_conserves_momentum_and_energy(load):
    """No gravity, no drag, no thrust, no joint torque: the tree conserves linear and angular
    momentum and kinetic energy while the arm flails and the body tumbles. Over 2 s the drift is
    RK4's truncation error only: ~1e-10 at dt = 1 ms and 16x smaller at dt / 2 (fourth order;
    measured ratios 15.9-16.1). A missing relative-momentum or coupling term would leave a drift
    that does not shrink with dt."""
    par = build_params(cfg_of(*FREE), load_attached=load)
    opar = opar_of(*FREE, load=load)
    rng = np.random.default_rng(11)
    for _ in range(2):
        x = _random_state(rng, par)
        d1 = _drifts(x, par, opar, 1e-3)
        d2 = _drifts(x, par, opar, 5e-4)
        assert d1.max() < 1e-8
        assert np.all((d1 / d2 > 12.0) & (d1 / d2 < 20.0))


def test_joint_torques_change_energy_by_their_work_and_keep_momentum():
    """Joint torques are internal: momenta stay; kinetic energy changes by int tau . theta_dot dt
    (trapezoid over the RK4 steps: error O(dt^2) of the work, here < 1e-6 relative)."""
    par = build_params(cfg_of(*FREE), load_attached=True)
    opar = opar_of(*FREE, load=True)
    x = _random_state(np.random.default_rng(3), par)
    tau = np.array([0.8, -0.5])
    P0, H0, T0 = momenta(x, opar)
    kb = make_rk4_buffer(x.size)
    work = 0.0
    dt = 1e-4
    for _ in range(5000):
        p0 = tau @ x[X_THD : X_THD + 2]
        rollout_constant(PLANT_FULL, x, np.zeros(6), tau, np.zeros(N_DIST), par, dt, 1, kb)
        work += 0.5 * dt * (p0 + tau @ x[X_THD : X_THD + 2])
    P1, H1, T1 = momenta(x, opar)
    assert np.abs(P1 - P0).max() < 1e-10
    assert np.abs(H1 - H0).max() < 1e-10
    assert abs((T1 - T0) - work) < 1e-6 * max(abs(work), T0)
    assert abs(work) > 1e-2  # the torques did real work: the test is not vacuous


@pytest.mark.parametrize("theta_deg", [(0.0, 0.0), (-80.0, 164.0), (-90.0, 0.0), (30.0, -70.0)])
def test_static_hover_is_an_exact_equilibrium(theta_deg):
    """At rest and level, thrust = total weight, rotor torque = -tau_arm and joint torques =
    the arm's gravity moments (arm_bias at rest) hold every body still: dx = 0 to rounding."""
    cfg = cfg_of("drag.linear=0", "drag.angular=0", "rotors.time_constant=0")
    par = build_params(cfg, load_attached=True)
    opar = A.oracle_params(cfg, load_attached=True)
    th = np.radians(theta_deg)
    mp = mass_properties(cfg, th, load_attached=True)
    x = np.zeros(L.state_size(6, 2))
    x[L.X_Q] = 1.0
    x[L.X_TH : L.X_TH + 2] = th
    trig = A.arm_trig(th)
    tau_j = np.array(A.arm_bias(trig, (0.0, 0.0), A.gravity_in_body(np.eye(3), opar[A.P_G]), opar,
                                A.arm_position_partials(trig, opar)))
    dx = np.zeros_like(x)
    full_derivative(x, mp.hover_thrust_per_rotor, tau_j, np.zeros(N_DIST), par, dx, np.zeros(WS_FULL))
    assert mp.hover_feasible
    assert np.abs(dx).max() < 1e-12


def test_mass_matrix_blocks_are_the_papers_quantities():
    """M_ww = J_tot(theta), M_uu = m_tot I, M_uw = -m_t [zeta x], M_thth = the arm's fixed-base
    mass matrix: the full model contains the paper's quantities exactly."""
    rng = np.random.default_rng(5)
    for load in (False, True):
        par = build_params(cfg_of(), load_attached=load)
        opar = opar_of(load=load)
        ws = np.zeros(WS_FULL)
        for _ in range(10):
            x = _random_state(rng, par)
            assemble(x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.zeros(2), np.zeros(N_DIST), par, ws)
            M = ws[FW_M : FW_M + 64].reshape(8, 8).copy()
            assert np.all(np.isfinite(ws[FW_R : FW_R + 8]))
            trig = A.arm_trig(x[L.X_TH : L.X_TH + 2])
            rho = A.arm_positions(trig, opar)
            m_t = A.arm_mass(opar)
            zeta = np.array(A.arm_com(opar, rho))
            np.testing.assert_allclose(M, M.T, atol=1e-15)
            np.testing.assert_allclose(M[3:6, 3:6], np.array(A.inertia_total(trig, opar, rho)), atol=1e-14)
            np.testing.assert_allclose(M[0:3, 0:3], (opar[A.P_M_HEXA] + m_t) * np.eye(3), atol=1e-14)
            np.testing.assert_allclose(M[0:3, 3:6], -m_t * skew(zeta), atol=1e-14)
            m11, m12, m22 = A.arm_mass_matrix(trig, opar)
            np.testing.assert_allclose(M[6:8, 6:8], [[m11, m12], [m12, m22]], atol=1e-14)
            assert np.linalg.eigvalsh(M).min() > 0


def test_paper_plant_misses_the_arms_reaction_when_the_arm_accelerates():
    """With the arm accelerating in hover (a joint torque beyond gravity compensation), the full
    plant's roll acceleration differs from the paper plant's by the reaction of the arm: the
    paper's Eq. 6 has no M_wtheta theta_dd term. At the paper's stretched-out pose a 2 N m joint
    torque makes roll accelerations differ by several rad/s^2 (so the two plants are not the same
    model), while with the arm still they agree in the rotational rows except for the CoM
    coupling, which vanishes when the body does not accelerate (level hover trim)."""
    cfg = cfg_of("drag.linear=0", "drag.angular=0", "rotors.time_constant=0")
    par = build_params(cfg)
    opar = A.oracle_params(cfg)
    th = np.radians((0.0, 0.0))
    mp = mass_properties(cfg, th)
    x = np.zeros(L.state_size(6, 2))
    x[L.X_Q] = 1.0
    x[L.X_TH : L.X_TH + 2] = th
    trig = A.arm_trig(th)
    hold = np.array(A.arm_bias(trig, (0.0, 0.0), A.gravity_in_body(np.eye(3), opar[A.P_G]), opar,
                               A.arm_position_partials(trig, opar)))
    dxf, dxp = np.zeros_like(x), np.zeros_like(x)
    for extra, expect_gap in ((0.0, False), (2.0, True)):
        tau_j = hold + np.array([extra, 0.0])
        full_derivative(x, mp.hover_thrust_per_rotor, tau_j, np.zeros(N_DIST), par, dxf, np.zeros(WS_FULL))
        paper_derivative(x, mp.hover_thrust_per_rotor, tau_j, np.zeros(N_DIST), par, dxp, np.zeros(WS_PAPER))
        gap = abs(dxf[L.X_W] - dxp[L.X_W])
        if expect_gap:
            assert gap > 1.0
        else:
            assert gap < 1e-12


def test_full_plant_runs_the_grab_and_backstepping_still_grasps():
    """The paper's result on the exact plant: backstepping grasps within 2 cm, the fair PD misses."""
    from aeromanip.runner import run_scenario

    bs = run_scenario("grab", "backstepping", plant="full", with_log=False).metrics
    pd = run_scenario("grab", "pd", plant="full", with_log=False).metrics
    assert bs["grasped"] and bs["ee_error_m"] < 0.02
    assert not pd["grasped"] and pd["ee_error_m"] > 0.05


def test_feedforward_reduces_fast_arm_attitude_error_on_the_full_plant():
    """backstepping-ff cancels the arm's reaction that the paper's law does not model: with the
    arm swung from stretched out to hanging in 0.6 s and back while the attitude is held level,
    the peak attitude error on the full plant drops several-fold (measured 3.9 -> 0.5 deg)."""
    from aeromanip.sim.run import closed_loop, hold_attitude, run

    cfg = cfg_of("initial.theta_deg=[0,0]", "initial.position=[0,0,1]")
    peaks = {}
    for c in ("backstepping", "backstepping-ff"):
        s = closed_loop(cfg, c)
        hold_attitude(s, np.array([1.0, 0.0, 0.0, 0.0]), mass_properties(cfg, np.zeros(2)).m_tot * 9.81)
        arm_t = np.array([0.0, 0.5, 1.1, 1.7])
        arm_wp = np.radians([[0, 0], [0, 0], [-90, 0], [0, 0]])
        tr = run(s, 2.7, np.array([0.0]), np.zeros((1, 4)), arm_t, arm_wp, mode="attitude", log_every=1, plant="full")
        q = tr["x"][:, L.X_Q : L.X_Q + 4]
        peaks[c] = np.degrees(2 * np.arcsin(np.clip(np.linalg.norm(q[:, 1:], axis=1), 0, 1))).max()
    assert peaks["backstepping"] > 2.0
    assert peaks["backstepping-ff"] < peaks["backstepping"] / 4



@pytest.mark.parametrize("theta_deg", [(-60.0, 60.0), (30.0, -70.0)])
def test_static_hover_holds_a_load_off_the_end_effector(theta_deg):
    """A load held 3 cm along link 2 beyond the end effector, 2 cm across it and 1 cm along the
    joint axis: mass_properties' hover thrust (its tau_arm) and scenarios.loader.holding_torque
    both place it at the offset, so together they hold every body still (dx = 0 to rounding);
    the same thrust computed for a centred load does not."""
    from aeromanip.scenarios.loader import holding_torque

    base = ("drag.linear=0", "drag.angular=0", "rotors.time_constant=0", "load.mass=0.4")
    cfg = cfg_of(*base, "load.offset=[0.01, 0.03, 0.02]")
    centred = cfg_of(*base)
    th = np.radians(theta_deg)
    x = np.zeros(L.state_size(6, 2))
    x[L.X_Q] = 1.0
    x[L.X_TH : L.X_TH + 2] = th
    par = build_params(cfg, load_attached=True)
    tau_j = holding_torque(cfg, th, cfg.load.mass)
    dx = np.zeros_like(x)
    for c, still in ((cfg, True), (centred, False)):
        mp = mass_properties(c, th, load_attached=True)
        assert mp.hover_feasible
        full_derivative(x, mp.hover_thrust_per_rotor, tau_j, np.zeros(N_DIST), par, dx, np.zeros(WS_FULL))
        assert (np.abs(dx).max() < 1e-12) == still, np.abs(dx).max()
