"""backstepping-adaptive (control/adaptive.py): convergence, boundedness, the Lyapunov function
of Eq. A5, the projection, and no loss against the paper's backstepping when the load is known."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aeromanip.analysis.metrics import metrics_dict
from aeromanip.config.loader import load_config
from aeromanip.control import layout as C
from aeromanip.control.controller import N_CONTROL_WS, arm_update, make_controller_state
from aeromanip.control.gains import build_cpar
from aeromanip.errors import ConfigError
from aeromanip.model.chain import CHAIN_SIZE, KIN_SIZE, chain_bias, chain_fk, chain_mass_matrix
from aeromanip.model.layout import P_CHAIN, P_G, P_M_LOAD, X_TH, n_joints
from aeromanip.model.params import build_params, initial_state
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.run import simulate_settings

NO_NOISE = [f"sensors.{k}=0" for k in ("position", "velocity", "attitude_deg", "gyro", "encoder_deg",
                                        "encoder_rate_deg")]
M2, L2C = 0.35, 0.15  # the paper's link 2: mass (kg) and the CoM the controller assumes (m)


def run(controller="backstepping-adaptive", plant=(), ctrl=(), scenario="grab", duration=None):
    """One run with the truth ``plant`` overrides and the controller's belief ``ctrl`` (model mismatch)."""
    sc, pcfg, _ = resolve_run(scenario, overrides=list(plant))
    _, ccfg, _ = resolve_run(scenario, overrides=list(ctrl))
    if duration is not None:
        sc = dataclasses.replace(sc, duration=duration)
    ri = assemble_run(pcfg, sc, controller, controller_cfg=ccfg)
    pl = ri.plan
    return simulate_settings(ri.setup, ri.sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)


def grasp_time(tr) -> float:
    g = tr["grasped"] != 0
    assert g.any(), "the object was not grasped"
    return float(tr["t"][np.argmax(g)])


@pytest.mark.parametrize("m_load", [0.1, 0.5])
def test_without_noise_the_link_com_and_the_load_mass_are_recovered(m_load):
    # the truth: link 2's CoM at 0.2 m where the controller assumes 0.15 m, and an unknown load
    tr = run(plant=NO_NOISE + [f"load.mass={m_load}", "arm.link2.com=0.2"],
             ctrl=NO_NOISE + ["control.knows_load=false"])
    t, m_hat, links = tr["t"], tr["load_mass_estimate"], tr["link_moment_estimate"]
    tg = grasp_time(tr)
    before = links[np.searchsorted(t, tg) - 1]
    true_link2 = M2 * (0.2 - L2C)  # kg m
    assert before[1] == pytest.approx(true_link2, rel=0.02)
    assert abs(before[0]) < 0.05 * true_link2  # link 1 is as modelled
    assert m_hat[np.searchsorted(t, tg + 3.0)] == pytest.approx(m_load, rel=0.05)
    assert np.all(m_hat[t < tg] == 0.0)  # no load estimate while the gripper is open


@pytest.mark.parametrize("m_load, limits", [(0.1, None), (0.3, None), (0.6, None), (1.0, 8.0)])
def test_an_unknown_load_is_estimated_within_5_percent_within_3_s_of_the_grasp(m_load, limits):
    # with the default sensor noise. The paper arm's 4 N m joints hold at most ~0.63 kg in the grab
    # pose (scenarios.loader.holding_torque), so 1 kg is tried on joints of 8 N m
    extra = [] if limits is None else [f"arm.torque_limit=[{limits}, {limits}]"]
    tr = run(plant=[f"load.mass={m_load}"] + extra, ctrl=["control.knows_load=false"] + extra)
    t, m_hat = tr["t"], tr["load_mass_estimate"]
    tg = grasp_time(tr)
    after = m_hat[t >= tg + 3.0]
    assert np.all(np.abs(after / m_load - 1.0) <= 0.05), (after.min(), after.max())


def test_with_noise_and_no_excitation_the_estimates_do_not_drift_in_hover():
    tr = run(scenario="hover", duration=60.0)
    t, links = tr["t"], tr["link_moment_estimate"]
    assert np.all(np.isfinite(links)) and np.all(tr["load_mass_estimate"] == 0.0)
    # a 1e-3 kg m error is a 3 mm CoM shift of a 0.35 kg link (the campaign's errors reach 0.0175)
    assert np.abs(links).max() < 1e-3
    early = links[(t >= 20.0) & (t < 40.0)].mean(axis=0)
    late = links[(t >= 40.0) & (t < 60.0)].mean(axis=0)
    assert np.all(np.abs(late - early) < 2e-4)


def test_with_noise_the_load_estimate_does_not_drift_while_holding():
    tr = run(plant=["load.mass=0.5"], ctrl=["control.knows_load=false"], duration=70.0)
    t, m_hat = tr["t"], tr["load_mass_estimate"]
    hold = t >= grasp_time(tr) + 3.0
    assert np.all(np.abs(m_hat[hold] - 0.5) < 0.005)
    early = m_hat[(t >= 20.0) & (t < 45.0)].mean()
    late = m_hat[(t >= 45.0) & (t < 70.0)].mean()
    assert abs(late - early) < 1e-3


def fixed_base(phase: str, com2_true: float, dt_att: float, substeps: int, m_true: float = 0.5, T: float = 3.0,
               torque_limit: float | None = None):
    """The setting of Eq. A1-A6: the paper arm on a level body held still, holding theta_d =
    (-60, 60) deg, the true arm integrated by RK4 (torque held over each arm period), noise-free.
    ``phase``: "load" (gripper closed on ``m_true`` kg, the estimate starting at 0) or "link"
    (gripper open, link 2's CoM at ``com2_true``); ``torque_limit`` (N m): both joints' limit in
    plant and model (None: the paper's 4 N m). Returns the times, V of Eq. A5 (with the true arm's
    M), the estimates and the largest |torque| per joint."""
    lim = [] if torque_limit is None else [f"arm.torque_limit=[{torque_limit}, {torque_limit}]"]
    ccfg = load_config(overrides=lim)
    pcfg = load_config(overrides=[f"arm.link2.com={com2_true}"] + lim)
    cpar = build_cpar(ccfg, "backstepping-adaptive")
    cpar[C.C_DT_ATT] = dt_att
    mpar, par = build_params(ccfg), build_params(pcfg)
    par[P_M_LOAD] = m_true if phase == "load" else 0.0
    cst = make_controller_state()
    cst[C.S_GRIPPER] = 1.0 if phase == "load" else 0.0
    nj = n_joints(mpar)
    x = initial_state(ccfg, mpar)
    th_r = np.radians([-60.0, 60.0])
    x[X_TH : X_TH + nj] = th_r
    x[X_TH + nj : X_TH + 2 * nj] = 0.0
    wp_t, wp_th = np.array([0.0]), th_r[None, :].copy()
    tmp, tau = np.zeros(N_CONTROL_WS), np.zeros(nj)
    kin, M, b, fs = np.zeros(KIN_SIZE), np.zeros(nj * nj), np.zeros(nj), np.zeros(6 * nj)
    chain, g = par[P_CHAIN : P_CHAIN + CHAIN_SIZE], par[P_G]

    def acc(th, thd):
        chain_fk(chain, th, par[P_M_LOAD], kin)
        chain_mass_matrix(kin, M)
        chain_bias(kin, thd, (0.0, 0.0, -g), fs, b)
        return np.linalg.solve(M.reshape(nj, nj), tau - b)

    d_true = np.array([0.0, pcfg.arm.link2.mass * (com2_true - ccfg.arm.link2.com)])
    lam, h = cpar[C.C_ADAPT_LAMBDA], dt_att / substeps
    ts, V, est, tau_max = [], [], [], np.zeros(nj)
    n = int(round(T / dt_att))
    for k in range(n + 1):
        th, thd = x[X_TH : X_TH + nj].copy(), x[X_TH + nj : X_TH + 2 * nj].copy()
        s = thd + lam * (th - th_r)  # Eq. A1 with theta_d held
        chain_fk(chain, th, par[P_M_LOAD], kin)
        chain_mass_matrix(kin, M)
        sMs = s @ M.reshape(nj, nj) @ s  # the true arm's inertia
        if phase == "load":
            p_err = (cst[C.S_LOAD_EST] - m_true) ** 2 / cpar[C.C_GAMMA_LOAD]
            est.append(cst[C.S_LOAD_EST])
        else:
            p_err = np.sum((cst[C.S_LINK_EST : C.S_LINK_EST + nj] - d_true) ** 2) / cpar[C.C_GAMMA_LINK]
            est.append(cst[C.S_LINK_EST : C.S_LINK_EST + nj].copy())
        ts.append(k * dt_att)
        V.append(0.5 * sMs + 0.5 * p_err)
        if k == n:
            break
        arm_update(k * dt_att, x, wp_t, wp_th, mpar, cpar, cst, tau, tmp)
        tau_max = np.maximum(tau_max, np.abs(tau))
        for _ in range(substeps):
            a1 = acc(th, thd)
            q1, v1 = th + 0.5 * h * thd, thd + 0.5 * h * a1
            a2 = acc(q1, v1)
            q2, v2 = th + 0.5 * h * v1, thd + 0.5 * h * a2
            a3 = acc(q2, v2)
            q3, v3 = th + h * v2, thd + h * a3
            a4 = acc(q3, v3)
            th, thd = th + h / 6 * (thd + 2 * v1 + 2 * v2 + v3), thd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        x[X_TH : X_TH + nj] = th
        x[X_TH + nj : X_TH + 2 * nj] = thd
    return np.array(ts), np.array(V), np.array(est), tau_max


# the argument of Eq. A6 assumes the torque is applied as computed: holding 0.5 kg at (-60, 60) deg
# from an estimate of 0 asks up to 5.2 N m of the paper arm's 4 N m joint 1 (measured), so the load
# phase runs on 8 N m joints and asserts that no torque reached the limit
@pytest.mark.parametrize("phase, com2_true, torque_limit", [
    ("load", L2C, 8.0),
    ("link", 0.2, None),
])
def test_the_lyapunov_function_is_non_increasing_along_a_noise_free_run(phase, com2_true, torque_limit):
    # Eq. A6 is continuous-time: the explicit Euler step of Eq. A4 and the torque held over an arm
    # period add O(dt) per-step increases, which must shrink with the period; on a grid of 0.1 s
    # (50 arm periods) V must fall strictly, and V must converge
    ts, V, _, tau_max = fixed_base(phase, com2_true, dt_att=2e-3, substeps=8, torque_limit=torque_limit)
    assert np.all(tau_max < (4.0 if torque_limit is None else torque_limit))  # no saturation
    grid = V[::50]
    assert np.all(np.diff(grid) < 0.0)
    assert V[-1] < 1e-3 * V[0]
    _, V_fine, _, _ = fixed_base(phase, com2_true, dt_att=2e-4, substeps=2, torque_limit=torque_limit)
    assert np.diff(V_fine).max() < 0.2 * max(np.diff(V).max(), 1e-300)


def test_projection_keeps_the_estimates_in_their_bounds():
    # link bound below the true link-2 error (0.0175 kg m): pinned at the bound, never beyond
    tr = run(plant=["arm.link2.com=0.2"], ctrl=["control.adaptive.link_moment_max=0.005"], scenario="hover")
    links = tr["link_moment_estimate"]
    assert np.abs(links).max() <= 0.005 and links[:, 1].max() == 0.005
    # load bound below the true load
    tr = run(plant=["load.mass=0.5"], ctrl=["control.knows_load=false", "control.adaptive.load_mass_max=0.3"])
    m_hat = tr["load_mass_estimate"]
    assert m_hat.max() == 0.3 and m_hat.min() >= 0.0
    # an empty grasp (0 kg) under noise: the estimate jitters but never goes negative
    tr = run(plant=["load.mass=0.0"], ctrl=["control.knows_load=false"])
    grasp_time(tr)
    assert tr["load_mass_estimate"].min() == 0.0


def test_known_load_no_worse_than_backstepping():
    # the paper's grab (0.2 kg, known), same noise and seed: the adaptive law starts from the belief
    ma = metrics_dict(run("backstepping-adaptive").metrics, 0.001)
    mb = metrics_dict(run("backstepping").metrics, 0.001)
    assert ma["grasped"] and mb["grasped"]
    for k in ("ee_error_m", "rms_position_error_m", "max_position_error_m", "max_tilt_deg"):
        assert ma[k] <= 1.01 * mb[k], (k, ma[k], mb[k])


def test_with_a_link_com_error_it_grasps_where_backstepping_does_not():
    plant, ctrl = ["arm.link2.com=0.2", "load.mass=0.4"], ["control.knows_load=false"]
    assert not metrics_dict(run("backstepping", plant, ctrl).metrics, 0.001)["grasped"]
    ma = metrics_dict(run("backstepping-adaptive", plant, ctrl).metrics, 0.001)
    assert ma["grasped"] and ma["ee_error_m"] < 0.005


def test_the_other_laws_log_no_estimate():
    tr = run("backstepping", scenario="hover", duration=1.0)
    assert np.all(np.isnan(tr["load_mass_estimate"])) and np.all(np.isnan(tr["link_moment_estimate"]))


def test_bad_adaptation_settings_are_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"kd\^2 >= 4 kp"):
        build_cpar(load_config(overrides=["control.arm.kp=200"]), "backstepping-adaptive")
    build_cpar(load_config(overrides=["control.arm.kp=200"]), "backstepping")  # only the adaptive law needs it
    with pytest.raises(ConfigError, match="control.adaptive.load_mass_max"):
        load_config(overrides=["control.adaptive.load_mass_max=-1"])


def test_estimate_figure():
    from aeromanip.viz.estimates import estimate_figure

    tr = run(plant=NO_NOISE + ["load.mass=0.5"], ctrl=NO_NOISE + ["control.knows_load=false"], duration=16.0)
    fig = estimate_figure({"time": tr["t"], "load_mass_estimate": tr["load_mass_estimate"],
                           "link_moment_estimate": tr["link_moment_estimate"], "grasped": tr["grasped"]},
                          true_load_kg=0.5, true_link_moments=[0.0, 0.0])
    ax_m, ax_l = fig.axes
    assert ax_m.lines[0].get_ydata()[-1] == pytest.approx(0.5, rel=0.05)
    assert len(ax_l.lines) >= 2


@pytest.mark.parametrize("vehicle", ["hexa-tilted", "quad-hook", "hexa-3dof", "octo-6dof"])
def test_every_shipped_arm_learns_an_unknown_load(vehicle):
    # the regressor columns come from each chain's own RNEA: non-planar and redundant arms included
    from aeromanip.runner import run_scenario

    r = run_scenario("grab", "backstepping-adaptive", vehicle=vehicle, overrides=["control.knows_load=false"])
    tr = r.trajectory
    tg = grasp_time(tr)
    m_hat = tr["load_mass_estimate"][tr["t"] >= tg + 3.0]
    assert np.all(np.abs(m_hat / r.cfg.load.mass - 1.0) <= 0.05), (m_hat.min(), m_hat.max())


@pytest.mark.parametrize("m_load", [0.1, 0.6])
def test_pick_and_place_with_an_unknown_load(m_load):
    """Issue 12's acceptance on ``pick-and-place`` (noise and wind on): with the load's mass hidden
    from the controller the estimate is within 5 % 3 s after the grasp and just before the
    release, the load is placed within 2 cm, and the estimate returns to zero once the gripper
    opens (the reset on the gripper's falling edge), so the vehicle does not fly on with a phantom
    load. From grasp + 3 s to the release, the carry and the swing to the place pose included, it
    stays within 5 % (measured: at most 4.5 % for 0.6 kg, 1.5 % for 0.1 kg; the law on gravity
    alone wandered by 11 % there, because it neglected the inertia error (M_hat - M) theta_dd,
    which the Slotine-Li regressor holds)."""
    hidden = [f"load.mass={m_load}", "control.knows_load=false"]
    tr = run(plant=hidden, ctrl=hidden, scenario="pick-and-place")
    metrics = metrics_dict(tr.metrics, 0.001)
    t, m_hat = tr["t"], tr["load_mass_estimate"]
    tg = grasp_time(tr)
    released = tr["released"] != 0
    t_release = float(t[np.argmax(released)])
    carry = (t >= tg + 3.0) & (t < t_release)
    assert np.all(np.abs(m_hat[carry] / m_load - 1.0) <= 0.05), (m_hat[carry].min(), m_hat[carry].max())
    assert metrics["load_mass_estimate_kg"] == pytest.approx(m_load, rel=0.05)
    assert metrics["placed"] and metrics["place_error_m"] <= 0.02
    assert np.all(m_hat[t > t_release + 0.05] == 0.0)
