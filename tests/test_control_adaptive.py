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
    # the body's mass from the force balance (Eq. A7) under the same noise: bounded near the truth
    b = tr["body_mass_estimate"]
    print(f"\nhover body mass estimate: max |error| {np.abs(b - 3.0).max():.2e} kg, "
          f"drift {abs(b[t >= 40.0].mean() - b[(t >= 20.0) & (t < 40.0)].mean()):.2e} kg")
    assert np.abs(b - 3.0).max() < 0.01
    assert abs(b[t >= 40.0].mean() - b[(t >= 20.0) & (t < 40.0)].mean()) < 2e-3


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
    M), the estimates and the largest |torque| per joint; ``fixed_base.gravity_error`` is then the
    relative error of the final estimated model's holding torque G(theta_d)."""
    lim = [] if torque_limit is None else [f"arm.torque_limit=[{torque_limit}, {torque_limit}]"]
    ccfg = load_config(overrides=lim)
    pcfg = load_config(overrides=[f"arm.link2.com={com2_true}"] + lim)
    cpar = build_cpar(ccfg, "backstepping-adaptive")
    cpar[C.C_DT_ATT] = dt_att
    cpar[C.C_THRUST_GAIN] = 0.0  # no vehicle: Eq. A7's force balance has nothing to read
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
        if phase == "load":  # the true load sits at the end effector: its first moment about it is 0
            h_hat = cst[C.S_LOAD_MOMENT_EST : C.S_LOAD_MOMENT_EST + 3]
            p_err = (cst[C.S_LOAD_EST] - m_true) ** 2 / cpar[C.C_GAMMA_LOAD] + h_hat @ h_hat / cpar[
                C.C_GAMMA_LOAD_MOMENT]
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

    def gravity(ch, m_load):
        chain_fk(ch, th_r, m_load, kin)
        chain_bias(kin, np.zeros(nj), (0.0, 0.0, -g), fs, b)
        return b.copy()

    G_true = gravity(chain, par[P_M_LOAD])
    G_hat = gravity(mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE].copy(), mpar[P_M_LOAD])
    fixed_base.gravity_error = float(np.linalg.norm(G_hat - G_true) / np.linalg.norm(G_true))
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
    T = 12.0 if phase == "load" else 3.0
    ts, V, est, tau_max = fixed_base(phase, com2_true, dt_att=2e-3, substeps=8, T=T, torque_limit=torque_limit)
    assert np.all(tau_max < (4.0 if torque_limit is None else torque_limit))  # no saturation
    grid = V[::50]
    assert np.all(np.diff(grid) < 0.0)
    # s -> 0 and Y p~ -> 0: the estimated model holds the arm with the true torque
    assert fixed_base.gravity_error < 1e-4
    if phase == "link":  # two moments, two joints: identifiable at one pose, so p~ -> 0 and V -> 0
        assert V[-1] < 1e-3 * V[0]
    else:
        # the load's mass and first moment (4 parameters) from two joint torques at one pose: the
        # moment's vertical component (world) and the joint axis' are not seen, so V keeps a floor
        # (measured 0.17 % of V(0)); the mass is seen (link 1 is not vertical): 0.5 kg
        assert est[-1] == pytest.approx(0.5, rel=1e-3)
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
    for k in ("load_mass_estimate", "link_moment_estimate", "load_offset_estimate", "body_mass_estimate"):
        assert np.all(np.isnan(tr[k])), k
    ta = run(scenario="hover", duration=1.0)
    assert ta["load_offset_estimate"].shape == (ta["t"].size, 3) and np.all(ta["load_offset_estimate"] == 0.0)
    assert ta["body_mass_estimate"].shape == ta["t"].shape and np.all(np.isfinite(ta["body_mass_estimate"]))


def test_bad_adaptation_settings_are_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"kd\^2 >= 4 kp"):
        build_cpar(load_config(overrides=["control.arm.kp=200"]), "backstepping-adaptive")
    build_cpar(load_config(overrides=["control.arm.kp=200"]), "backstepping")  # only the adaptive law needs it
    # Eq. A7's Euler stages need tau >= dt_att (the paper's arm updates at 2 ms)
    with pytest.raises(ConfigError, match=r"control\.adaptive\.thrust_filter: 0\.001 s is shorter"):
        build_cpar(load_config(overrides=["control.adaptive.thrust_filter=0.001"]), "backstepping-adaptive")
    build_cpar(load_config(overrides=["control.adaptive.thrust_filter=0.002"]), "backstepping-adaptive")
    with pytest.raises(ConfigError, match="control.adaptive.load_mass_max"):
        load_config(overrides=["control.adaptive.load_mass_max=-1"])
    for bad, field in (("load.offset=[0.0, 0.03]", "load.offset"), ("load.offset=[0.0, nan, 0.0]", "load.offset"),
                       ("control.adaptive.load_offset_max=-0.1", "control.adaptive.load_offset_max"),
                       ("control.adaptive.thrust_filter=0", "control.adaptive.thrust_filter"),
                       ("control.adaptive.thrust_rate=-1", "control.adaptive.thrust_rate"),
                       ("control.adaptive.body_mass_error_max=-0.5", "control.adaptive.body_mass_error_max"),
                       ("control.adaptive.gamma_load_moment=0", "control.adaptive.gamma_load_moment")):
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")) as e:
            load_config(overrides=[bad])
        assert "\n" not in str(e.value), bad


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


@pytest.mark.parametrize("m_load, offset", [(0.1, None), (0.6, None), (0.5, [0.0, 0.03, 0.02])])
def test_pick_and_place_with_an_unknown_load(m_load, offset):
    """Issue 12's acceptance on ``pick-and-place`` (noise and wind on): with the load's mass hidden
    from the controller the estimate is within 5 % 3 s after the grasp and just before the
    release, the load is placed within 2 cm, and the estimate returns to zero once the gripper
    opens (the reset on the gripper's falling edge), so the vehicle does not fly on with a phantom
    load. From grasp + 3 s to the release, the carry and the swing to the place pose included, it
    stays within 5 % (measured: at most 2.7 % for 0.1 kg, 2.2 % for 0.6 kg, 1.0 % for 0.5 kg held
    off the end effector; the law on gravity alone wandered by 11 % there, because it neglected
    the inertia error (M_hat - M) theta_dd, which the Slotine-Li regressor holds)."""
    hidden = [f"load.mass={m_load}", "control.knows_load=false"]
    tr = run(plant=hidden + ([] if offset is None else [f"load.offset={offset}"]), ctrl=hidden,
             scenario="pick-and-place")
    metrics = metrics_dict(tr.metrics, 0.001)
    t, m_hat = tr["t"], tr["load_mass_estimate"]
    tg = grasp_time(tr)
    released = tr["released"] != 0
    t_release = float(t[np.argmax(released)])
    carry = (t >= tg + 3.0) & (t < t_release)
    print(f"\npick-and-place {m_load} kg offset {offset}: max error from grasp + 3 s to the release "
          f"{np.abs(m_hat[carry] / m_load - 1.0).max():.2%}, place error {metrics['place_error_m']:.4f} m")
    assert np.all(np.abs(m_hat[carry] / m_load - 1.0) <= 0.05), (m_hat[carry].min(), m_hat[carry].max())
    assert metrics["load_mass_estimate_kg"] == pytest.approx(m_load, rel=0.05)
    assert metrics["placed"] and metrics["place_error_m"] <= 0.02
    assert np.all(m_hat[t > t_release + 0.05] == 0.0)


def test_the_load_projection_is_the_metric_projection_onto_the_physical_loads():
    """``project_load`` against the definition of a projection onto a closed convex set K in the
    Gamma^-1 metric: P(x) in K, P(P(x)) = P(x), and the variational inequality
    <x - P(x), z - P(x)>_Gamma^-1 <= 0 for every z in K, which is what keeps Eq. A5's
    p~^T Gamma^-1 p~ from growing (the true load is in K)."""
    from aeromanip.control.adaptive import project_load

    rng = np.random.default_rng(5)
    for _ in range(300):
        gm, gh = 10.0 ** rng.uniform(-3, 1), 10.0 ** rng.uniform(-5, 0)
        d_max, m_max = rng.uniform(0.0, 0.2), rng.uniform(0.1, 2.0)
        x = np.r_[rng.uniform(-1.0, 3.0), rng.normal(0.0, 0.3, 3)]
        p = np.array(project_load(*x, gm, gh, d_max, m_max))
        assert -1e-15 <= p[0] <= m_max * (1 + 1e-15) and np.linalg.norm(p[1:]) <= d_max * p[0] * (1 + 1e-12) + 1e-15
        np.testing.assert_allclose(project_load(*p, gm, gh, d_max, m_max), p, rtol=1e-12, atol=1e-15)
        if x[0] >= 0 and x[0] <= m_max and np.linalg.norm(x[1:]) <= d_max * x[0]:
            np.testing.assert_array_equal(p, x)  # inside: untouched
        w = np.array([1.0 / gm, 1.0 / gh, 1.0 / gh, 1.0 / gh])
        for _ in range(20):  # points of K, on its boundary included
            m = rng.uniform(0.0, m_max) if rng.uniform() < 0.7 else m_max
            u = rng.normal(size=3)
            z = np.r_[m, u / np.linalg.norm(u) * d_max * m * min(1.0, rng.uniform(0.0, 1.3))]
            assert np.sum(w * (x - p) * (z - p)) <= 1e-12 * np.sum(w * (x - p) ** 2) + 1e-15


def test_an_unknown_load_off_the_end_effector_is_learned():
    """Noise-free grab, 0.5 kg held 3 cm along link 2 beyond the end effector and 2 cm across it,
    both unknown: the mass to 1 % and the offset along the link (tip frame y) to 2 mm within 6 s of
    the grasp. At the hold pose the tip's z axis is near vertical, and a first moment along the
    vertical exerts no torque on horizontal joint axes: that component is not identifiable there
    (measured: it settles near 0.037 m whatever the truth), and the projection keeps it within
    ``load_offset_max``; gravity at the pose is right all the same (the end effector holds the
    object's position)."""
    hidden = ["load.mass=0.5", "load.offset=[0.0, 0.03, 0.02]", "control.knows_load=false"]
    tr = run(plant=NO_NOISE + hidden, ctrl=NO_NOISE + ["control.knows_load=false"])
    t, m_hat, off = tr["t"], tr["load_mass_estimate"], tr["load_offset_estimate"]
    tg = grasp_time(tr)
    late = t >= tg + 6.0
    assert np.all(np.abs(m_hat[late] / 0.5 - 1.0) < 0.01), (m_hat[late].min(), m_hat[late].max())
    assert np.all(np.abs(off[late, 1] - 0.03) < 0.002), (off[late, 1].min(), off[late, 1].max())
    assert metrics_dict(tr.metrics, 0.001)["ee_error_m"] < 0.002


def test_a_wrong_body_mass_is_learned_from_the_thrust():
    """The body 10 % heavier than the controller believes (the campaign draws +-10 %): noise-free
    hover, the force balance of Eq. A7 recovers it monotonically; with noise and an unknown 0.5 kg load
    on the grab, the body estimate is within 10 g before the grasp and the load's within 5 % from
    3 s after it (without the body estimate, its 0.3 kg would be blamed on the load)."""
    tr = run(plant=NO_NOISE + ["body.mass=3.3"], ctrl=NO_NOISE, scenario="hover", duration=10.0)
    t, b = tr["t"], tr["body_mass_estimate"]
    # the error falls about e-fold per second (control.adaptive.thrust_rate = 1/s): measured 2.4 g
    # at 5 s, 0.01 g at 10 s
    err = np.abs(b - 3.3)
    assert np.all(np.diff(err[t >= 1.0]) <= 0.0) and err[t >= 8.0].max() < 1e-3 and err[-1] < 1e-4
    hidden = ["load.mass=0.5", "control.knows_load=false"]
    tr = run(plant=["body.mass=3.3", *hidden], ctrl=["control.knows_load=false"])
    t, b, m_hat = tr["t"], tr["body_mass_estimate"], tr["load_mass_estimate"]
    tg = grasp_time(tr)
    assert abs(b[np.searchsorted(t, tg) - 1] - 3.3) < 0.01
    after = m_hat[t >= tg + 3.0]
    assert np.all(np.abs(after / 0.5 - 1.0) <= 0.05), (after.min(), after.max())


def test_a_saturated_torque_pauses_the_arm_adaptation():
    """Anti-windup: after an arm update whose torque reached a joint limit, the next update's
    estimate takes no step from the tracking error (that torque was not the law's, so the error
    says nothing about the model); with the limits out of reach the same update does step."""
    def two_updates(limit: float) -> tuple[float, float, float, float]:
        cfg = load_config(overrides=[f"arm.torque_limit=[{limit}, {limit}]"])
        cpar = build_cpar(cfg, "backstepping-adaptive")
        cpar[C.C_THRUST_GAIN] = 0.0  # the force balance's own step is not under test
        mpar = build_params(cfg)
        mpar[P_M_LOAD] = 0.0
        cst = make_controller_state()
        cst[C.S_GRIPPER] = 1.0  # holding an unknown load from the first update
        nj = n_joints(mpar)
        x = initial_state(cfg, mpar)
        x[X_TH : X_TH + nj] = np.radians([-60.0, 60.0])
        x[X_TH + nj : X_TH + 2 * nj] = [0.4, -0.3]  # off the reference: s != 0
        wp_t, wp_th = np.array([0.0]), np.radians([[-50.0, 50.0]])
        tmp, tau = np.zeros(N_CONTROL_WS), np.zeros(nj)
        arm_update(0.0, x, wp_t, wp_th, mpar, cpar, cst, tau, tmp)
        m1, sat = cst[C.S_LOAD_EST], cst[C.S_ARM_SAT]
        arm_update(0.002, x, wp_t, wp_th, mpar, cpar, cst, tau, tmp)
        return m1, cst[C.S_LOAD_EST], sat, cst[C.S_ARM_SAT]

    m1, m2, sat1, sat2 = two_updates(0.2)
    assert sat1 == 1.0 and sat2 == 1.0 and m2 == m1
    m1, m2, sat1, _ = two_updates(100.0)
    assert sat1 == 0.0 and m2 != m1


def test_with_anti_windup_saturation_does_not_raise_the_lyapunov_function():
    """The paper arm's 4 N m joints saturate when holding 0.5 kg at (-60, 60) deg from an
    estimate of 0 (joint 1 asks up to 5.2 N m): with the arm's adaptation paused after each
    saturated update, V of Eq. A5 rises by at most 0.1 % over the saturated start (measured
    0.03 %; before the anti-windup it rose by about 27 %) and the estimate converges as on
    unsaturated joints."""
    ts, V, est, tau_max = fixed_base("load", L2C, dt_att=2e-3, substeps=8, T=12.0)
    assert tau_max[0] == 4.0  # joint 1 reached its limit
    assert V.max() <= 1.001 * V[0]
    assert V[-1] < 0.01 * V[0]
    assert fixed_base.gravity_error < 1e-4 and est[-1] == pytest.approx(0.5, rel=1e-3)


@pytest.mark.parametrize("scenario", ["grab", "pick-and-place"])
def test_the_force_balance_is_exact_on_the_multibody_plant(scenario):
    """Eq. A7 holds the exact vertical dynamics, the arm's CoM acceleration included: with a
    known 0.2 kg load, a perfect model, no noise, no rotor lag, and the arm's adaptation made
    negligible (gamma 1e-12), the thrust channel alone holds the load's mass to 0.2 g and the
    body's to 0.5 g on the full plant (measured 0.04 g and 0.12 g: the Euler steps). The paper
    plant omits that coupling, which shows as a bias at the gram level (measured 1-4 g): the
    test sees the term."""
    base = NO_NOISE + ["rotors.time_constant=0"]
    ctrl = base + ["control.adaptive.gamma_load=1e-12", "control.adaptive.gamma_load_moment=1e-12"]
    sc, pcfg, _ = resolve_run(scenario, overrides=base)
    _, ccfg, _ = resolve_run(scenario, overrides=ctrl)
    ri = assemble_run(pcfg, sc, "backstepping-adaptive", controller_cfg=ccfg)
    pl = ri.plan
    worst = {}
    for kind in ("full", "paper"):
        tr = simulate_settings(ri.setup, ri.sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp, plant=kind)
        t, m_hat, b = tr["t"], tr["load_mass_estimate"], tr["body_mass_estimate"]
        tg = grasp_time(tr)
        held = (t > tg) & (m_hat > 0.0)
        worst[kind] = (np.abs(m_hat[held] - 0.2).max(), np.abs(b[t < tg] - 3.0).max())
    assert worst["full"][0] < 2e-4 and worst["full"][1] < 5e-4, worst
    assert worst["paper"][0] > 5e-4, worst
