"""The compiled closed loop (sim/loop.py): reproducibility, the plant behind the log, the grasp
event, divergence, metrics against the log, sensor noise, the RNG and the wind model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from aeromanip.model import layout as L
from aeromanip.runner import run_scenario
from aeromanip.scenarios.loader import load_scenario
from aeromanip.sim import loop as S
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.rng import normal, uniform
from aeromanip.sim.run import settings_vector, simulate_settings
from sim_helpers import LOG_1KHZ, G, replay_step, run_cached, run_settings, tilt_deg

X_THD, X_F = L.x_thd(2), L.x_rotor(2)  # the paper vehicle: 2 joints, then the rotors

GRAB = load_scenario("grab")
REACH_END = GRAB.arm.reach_start + GRAB.arm.reach_duration  # 12 s
TOL = GRAB.object.grasp_tolerance  # 3 cm
M_LOAD = 0.2
M_EMPTY = 3.0 + 0.35 + 0.35


def ee_distance(r) -> np.ndarray:
    return np.linalg.norm(r.trajectory["ee"] - r.plan.object_position, axis=1)


def vertical_thrust(tr) -> np.ndarray:
    """Actual collective rotor thrust projected on world z: sum f_i * R33."""
    x = tr["x"]
    q = x[:, L.X_Q : L.X_Q + 4]
    r33 = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    return x[:, X_F :].sum(axis=1) * r33


# ---------------------------------------------------------------- reproducibility


def test_same_seed_is_bit_for_bit_reproducible() -> None:
    ov = ["wind.gust_sigma=0.5"]
    a = run_scenario("grab", "backstepping", overrides=ov, seed=3)
    b = run_scenario("grab", "backstepping", overrides=ov, seed=3)
    assert a.trajectory.log.shape == b.trajectory.log.shape
    assert a.trajectory.log.tobytes() == b.trajectory.log.tobytes()
    assert a.trajectory.metrics.tobytes() == b.trajectory.metrics.tobytes()
    assert a.metrics == b.metrics


def test_different_seed_differs_only_where_noise_enters() -> None:
    ov = ("wind.gust_sigma=0.5",)
    a = run_cached("grab", "backstepping", ov, 3).trajectory
    b = run_cached("grab", "backstepping", ov, 4).trajectory
    assert not np.array_equal(a["x"], b["x"])
    assert not np.array_equal(a["wind"], b["wind"])
    # the time axis and the start are not random
    assert np.array_equal(a["t"], b["t"])
    assert np.array_equal(a["x"][0], b["x"][0])
    # two seeds are different realisations of the same run: close, not equal
    assert np.abs(a["x"][:, :3] - b["x"][:, :3]).max() < 0.05


def test_seed_defaults_to_config_seed() -> None:
    a = run_cached("grab", "pd", ("simulation.seed=5",)).trajectory
    b = run_cached("grab", "pd", (), 5).trajectory
    assert a.log.tobytes() == b.log.tobytes()


def test_without_noise_and_wind_the_seed_is_irrelevant() -> None:
    a, _ = run_settings("grab", with_wind=False, seed=0)
    b, _ = run_settings("grab", with_wind=False, seed=12345)
    assert a.log.tobytes() == b.log.tobytes()


# ---------------------------------------------------------------- the log is the plant's state


@pytest.mark.parametrize("controller", ["backstepping", "pd"])
def test_logged_state_replays_open_loop_exactly(controller: str) -> None:
    """Every logged step re-integrated from its row with the logged rotor commands, joint torques
    and wind (held over the step; the load in the plant once grasped) gives the next row."""
    r = run_cached("grab", controller, (LOG_1KHZ, "wind.gust_sigma=0.5"))
    tr = r.trajectory
    assert tr["t"][1] - tr["t"][0] == pytest.approx(1e-3)
    x, f, tj, w, g = tr["x"], tr["f_cmd"], tr["tau_j"], tr["wind"], tr["grasped"]
    worst = 0.0
    for k in range(len(x) - 1):
        nxt = replay_step(r.cfg, x[k], f[k], tj[k], w[k], bool(g[k]))
        worst = max(worst, float(np.abs(nxt - x[k + 1]).max()))
    assert worst <= 1e-12


def test_inputs_are_held_between_controller_updates() -> None:
    """Zero-order hold: the attitude law (500 Hz) and the position loop (250 Hz) update every 2 and
    4 physics steps; in between, commands and reference are constant."""
    tr = run_cached("grab", "backstepping", (LOG_1KHZ, "wind.gust_sigma=0.5")).trajectory
    f, tj, ref = tr["f_cmd"], tr["tau_j"], tr["ref"]
    assert np.array_equal(f[1::2], f[0:-1:2])
    assert np.array_equal(tj[1::2], tj[0:-1:2])
    n = (len(ref) - 1) // 4 * 4
    for j in (1, 2, 3):
        assert np.array_equal(ref[j:n:4], ref[0:n:4])
    # and they do change at the updates
    assert np.mean(np.any(f[2::2] != f[0:-2:2], axis=1)) > 0.99


# ---------------------------------------------------------------- grasp


def test_grasp_fires_once_at_the_reach_end() -> None:
    r = run_cached("grab", "backstepping", (LOG_1KHZ,))
    tr, m = r.trajectory, r.metrics
    g = tr["grasped"]
    assert set(np.unique(g)) == {0.0, 1.0}
    switches = np.flatnonzero(np.diff(g) != 0)
    assert len(switches) == 1 and g[switches[0]] == 0.0 and g[switches[0] + 1] == 1.0
    k = switches[0] + 1
    assert m["grasped"] is True
    assert tr["t"][k] == pytest.approx(m["grasp_time_s"], abs=1e-12)
    assert m["grasp_time_s"] == pytest.approx(REACH_END, abs=1e-12)
    d = ee_distance(r)
    assert d[k] <= TOL
    assert tr["t"][k - 1] < REACH_END  # the step before is before the reach end
    # closed before the reach end it would have been (ee within 3 cm from 11.5 s): the window rules
    assert d[int(11.6 / 1e-3)] <= TOL


def test_grasp_fires_at_the_first_step_within_tolerance_in_the_window() -> None:
    """PD misses at the reach end (9 cm) but its end effector creeps towards the object; with a
    6 s window the gripper closes at the first step where it is within 3 cm."""
    sc = dataclasses.replace(GRAB, object=dataclasses.replace(GRAB.object, grasp_window=6.0))
    r = run_cached(sc, "pd", (LOG_1KHZ,))
    tr, m = r.trajectory, r.metrics
    g = tr["grasped"]
    switches = np.flatnonzero(np.diff(g) != 0)
    assert len(switches) == 1
    k = switches[0] + 1
    t_g = m["grasp_time_s"]
    assert REACH_END < t_g < REACH_END + 6.0
    assert tr["t"][k] == pytest.approx(t_g, abs=1e-12)
    d = ee_distance(r)
    assert d[k] <= TOL < d[k - 1]
    in_window = (tr["t"] >= REACH_END - 1e-9) & (tr["t"] < t_g - 1e-9)
    assert np.all(d[in_window] > TOL)
    assert np.all(g[:k] == 0.0) and np.all(g[k:] == 1.0)


def test_no_grasp_after_the_window() -> None:
    """PD with the shipped 1 s window: the end effector comes within 3 cm only at ~16 s, too late."""
    r = run_cached("grab", "pd")
    m = r.metrics
    assert m["grasped"] is False and m["grasp_time_s"] is None
    assert m["min_ee_distance_m"] < TOL  # close enough, but outside the window
    assert np.all(r.trajectory["grasped"] == 0.0)
    assert m["ee_error_m"] > 3 * TOL


def test_load_joins_the_plant_at_the_grasp() -> None:
    """In steady hover the vertical thrust is the weight: m_empty g before, + m_load g after."""
    tr = run_cached("grab", "backstepping").trajectory
    t, fz = tr["t"], vertical_thrust(tr)
    before = fz[(t >= 7.0) & (t < 9.0)].mean()
    after = fz[t >= 17.0].mean()
    assert before == pytest.approx(M_EMPTY * G, abs=0.03)
    assert after == pytest.approx((M_EMPTY + M_LOAD) * G, abs=0.03)
    assert after - before == pytest.approx(M_LOAD * G, rel=0.015)


def test_controller_told_of_the_load_only_if_knows_load() -> None:
    """With knows_load=false the plant still gets the load (same thrust rise), the controller
    does not: a sag of several cm that the integrator removes, against ~2 mm when told."""
    sc = dataclasses.replace(GRAB, duration=40.0)
    told = run_cached(sc, "backstepping").trajectory
    blind = run_cached(sc, "backstepping", ("control.knows_load=false",)).trajectory
    for tr in (told, blind):
        t = tr["t"]
        rise = vertical_thrust(tr)[t >= 30.0].mean() - vertical_thrust(tr)[(t >= 7.0) & (t < 9.0)].mean()
        assert rise == pytest.approx(M_LOAD * G, rel=0.02)
    sag = {}
    for name, tr in (("told", told), ("blind", blind)):
        t, z = tr["t"], tr["x"][:, L.X_P + 2]
        sag[name] = np.abs(z[t >= REACH_END] - 1.0).max()
        assert np.abs(tr["x"][t >= 35.0, :3] - [0.0, 0.0, 1.0]).max() < 3e-3  # altitude held in the end
    assert sag["told"] < 5e-3
    assert sag["blind"] > 0.03
    assert sag["blind"] > 10 * sag["told"]


# ---------------------------------------------------------------- divergence

DIVERGE = [
    ("tilt-limit", "backstepping", ("simulation.tilt_limit_deg=0.05",), S.STATUS_TILT),
    ("spin-up", "backstepping", ("initial.rate=[50.0, 0.0, 0.0]",), S.STATUS_TILT),
    ("box", "backstepping", ("simulation.box=0.5",), S.STATUS_BOX),
    ("box-on-log-row", "backstepping", ("simulation.box=0.52",), S.STATUS_BOX),  # diverges at step 2130
    ("weak-k2-pd", "pd", ("control.attitude.k2=[0.001,0.001,0.001]",), S.STATUS_BOX),
    ("tilt-1khz-log", "backstepping", ("simulation.tilt_limit_deg=0.05", LOG_1KHZ), S.STATUS_TILT),
    ("box-1khz-log", "backstepping", ("simulation.box=0.5", LOG_1KHZ), S.STATUS_BOX),
]


def written_columns(tr) -> np.ndarray:
    """The log without the estimate channels, which are NaN by design for laws that estimate
    nothing (a row left unwritten is NaN everywhere else)."""
    keep = np.ones(tr.log.shape[1], dtype=bool)
    for name in ("load_mass_estimate", "link_moment_estimate", "load_offset_estimate", "body_mass_estimate"):
        keep[tr.columns[name]] = False
    return tr.log[:, keep]


@pytest.mark.parametrize("name, controller, overrides, status", DIVERGE, ids=[c[0] for c in DIVERGE])
def test_divergence_is_caught_and_the_log_truncated(name, controller, overrides, status) -> None:
    r = run_cached("grab", controller, overrides)
    tr, m, cfg = r.trajectory, r.metrics, r.cfg
    dt = cfg.simulation.dt
    assert m["diverged"] is True
    assert tr.status == status
    assert m["diverged_reason"] == S.STATUS_TEXT[status] == tr.reason
    assert m["diverged_at_s"] == pytest.approx(tr.step * dt, abs=1e-12)
    assert 0.0 < m["diverged_at_s"] < GRAB.duration
    # the log stops at the divergence: every row was written, the last one just before it
    dt_log = tr["t"][1] - tr["t"][0] if len(tr["t"]) > 1 else dt
    n_bad = int(np.sum(~np.isfinite(written_columns(tr)).all(axis=1)))
    assert n_bad == 0, f"{n_bad} unwritten (NaN) row(s) at the end of the {len(tr.log)}-row log (step {tr.step})"
    assert tr["t"][-1] < m["diverged_at_s"] <= tr["t"][-1] + dt_log + 1e-9
    x = tr["x"]
    if status == S.STATUS_TILT:
        assert np.all(tilt_deg(x[:, L.X_Q : L.X_Q + 4]) <= cfg.simulation.tilt_limit_deg)
    if status == S.STATUS_BOX:
        assert np.all(np.abs(x[:, :3]) <= cfg.simulation.box)
        assert np.max(np.abs(x[-1, :3])) > 0.9 * cfg.simulation.box  # it was on its way out


def test_nonfinite_state_is_caught_and_the_log_truncated() -> None:
    """The non-finite check, below the configuration: a config's numbers are bounded (+-1e12,
    issue 14), so a start at 1e200 rad/s comes in through the run's initial state itself."""
    sc, cfg, _ = resolve_run("grab", None)
    ri = assemble_run(cfg, sc, "backstepping")
    x0 = ri.setup.x0.copy()
    x0[L.X_W] = 1e200  # the first RK4 stages overflow
    p = ri.plan
    tr = simulate_settings(dataclasses.replace(ri.setup, x0=x0), ri.sv, p.ref_t, p.ref_wp, p.arm_t, p.arm_wp)
    assert tr.status == S.STATUS_NONFINITE
    assert S.STATUS_TEXT[tr.status] == tr.reason == "state became non-finite"
    assert 0 < tr.step < 10
    assert np.isfinite(written_columns(tr)).all()  # rows up to the divergence, none after


@pytest.mark.parametrize(
    "overrides, status",
    [(("simulation.tilt_limit_deg=0.05", LOG_1KHZ), S.STATUS_TILT), (("simulation.box=0.5", LOG_1KHZ), S.STATUS_BOX)],
)
def test_divergence_cause_reproduced_by_the_next_step(overrides, status) -> None:
    """With a row per step, stepping the last logged (finite) row once more crosses the limit."""
    r = run_cached("grab", "backstepping", overrides)
    tr, cfg = r.trajectory, r.cfg
    good = np.flatnonzero(np.isfinite(tr["t"]))
    k = good[-1]
    assert tr["t"][k] == pytest.approx(r.metrics["diverged_at_s"] - cfg.simulation.dt, abs=1e-12)
    nxt = replay_step(cfg, tr["x"][k], tr["f_cmd"][k], tr["tau_j"][k], tr["wind"][k], bool(tr["grasped"][k]))
    if status == S.STATUS_TILT:
        before, after = tilt_deg(tr["x"][k, L.X_Q : L.X_Q + 4])[0], tilt_deg(nxt[L.X_Q : L.X_Q + 4])[0]
        assert before <= cfg.simulation.tilt_limit_deg < after
    else:
        assert np.max(np.abs(tr["x"][k, :3])) <= cfg.simulation.box < np.max(np.abs(nxt[:3]))


def test_stable_run_is_not_diverged() -> None:
    m = run_cached("grab", "backstepping").metrics
    assert m["diverged"] is False and m["diverged_at_s"] is None and m["diverged_reason"] is None
    tr = run_cached("grab", "backstepping").trajectory
    assert len(tr["t"]) == 2001 and tr["t"][-1] == pytest.approx(20.0)


# ---------------------------------------------------------------- metrics against the log


@pytest.mark.parametrize("overrides", [(LOG_1KHZ,), (LOG_1KHZ, "rotors.thrust_max=8.0")], ids=["nominal", "saturating"])
def test_metrics_equal_the_log_at_full_rate(overrides) -> None:
    """Logged every step, the on-the-fly metrics are reductions of the log."""
    r = run_cached("grab", "backstepping", overrides)
    tr, m = r.trajectory, r.metrics
    assert not m["diverged"]
    x = tr["x"]
    tilt = tilt_deg(x[:, L.X_Q : L.X_Q + 4])
    assert m["max_tilt_deg"] == pytest.approx(tilt.max(), rel=1e-9, abs=1e-9)
    e = np.linalg.norm(x[:, :3] - tr["ref"][:, :3], axis=1)
    assert m["max_position_error_m"] == pytest.approx(e.max(), rel=1e-12)
    assert m["rms_position_error_m"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-9)
    d = ee_distance(r)
    assert m["min_ee_distance_m"] == pytest.approx(d.min(), rel=1e-12)
    k_end = int(np.flatnonzero(np.isclose(tr["t"], REACH_END, atol=1e-9))[0])
    assert m["ee_error_m"] == pytest.approx(d[k_end], rel=1e-12)
    assert m["max_rotor_thrust_n"] == pytest.approx(tr["f_cmd"].max(), rel=1e-12)
    flags = tr["alloc_flags"][::2]  # the attitude updates (every 2 steps)
    assert m["saturated_fraction"] == pytest.approx(np.mean(flags != 0), rel=1e-12)
    if "rotors.thrust_max=8.0" in overrides:
        assert 0.01 < m["saturated_fraction"] < 0.5
        assert m["max_rotor_thrust_n"] == pytest.approx(8.0, abs=1e-9)  # commands clipped to the bound
        assert tr["x"][:, X_F :].max() <= 8.0 + 1e-9
    else:
        assert m["saturated_fraction"] == 0.0


def test_metrics_agree_with_the_100hz_log() -> None:
    r = run_cached("grab", "backstepping")
    tr, m = r.trajectory, r.metrics
    x = tr["x"]
    tilt = tilt_deg(x[:, L.X_Q : L.X_Q + 4])
    # sampled at 100 Hz the maximum can only be missed by what changes between samples
    step = np.abs(np.diff(tilt)).max()
    assert tilt.max() <= m["max_tilt_deg"] + 1e-9 <= tilt.max() + step + 1e-9
    e = np.linalg.norm(x[:, :3] - tr["ref"][:, :3], axis=1)
    assert e.max() <= m["max_position_error_m"] + 1e-12
    assert m["max_position_error_m"] - e.max() < 0.1 * e.max()
    assert m["rms_position_error_m"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=0.02)
    # the reach end (12 s) is a logged instant: the end-effector error is exactly the log's
    k_end = int(round(REACH_END / 0.01))
    assert tr["t"][k_end] == pytest.approx(REACH_END)
    assert m["ee_error_m"] == pytest.approx(ee_distance(r)[k_end], rel=1e-12)
    assert m["ee_error_m"] < 0.005


# ---------------------------------------------------------------- sensor noise


def test_measurement_noise_has_the_configured_sigmas() -> None:
    r = run_cached("grab", "backstepping")
    cfg = r.cfg
    sv = settings_vector(cfg, 1.0, with_noise=True, seed=7)
    x = r.trajectory["x"][1500].copy()  # a real state, tilted and with the arm moving
    y = np.zeros_like(x)
    n = 20000
    Y = np.empty((n, x.size))
    for k in range(n):
        S.measure(x, y, sv, k, 2)
        Y[k] = y
    s = cfg.sensors
    d = Y - x
    q = x[L.X_Q : L.X_Q + 4]
    # attitude error as a body-frame rotation vector: q^-1 (x) y_q ~ [1, phi / 2]
    qc = np.array([q[0], -q[1], -q[2], -q[3]])
    yq = Y[:, L.X_Q : L.X_Q + 4]
    w0, w1, w2, w3 = qc
    dq = np.stack(
        [
            w0 * yq[:, 0] - w1 * yq[:, 1] - w2 * yq[:, 2] - w3 * yq[:, 3],
            w0 * yq[:, 1] + w1 * yq[:, 0] + w2 * yq[:, 3] - w3 * yq[:, 2],
            w0 * yq[:, 2] - w1 * yq[:, 3] + w2 * yq[:, 0] + w3 * yq[:, 1],
            w0 * yq[:, 3] + w1 * yq[:, 2] - w2 * yq[:, 1] + w3 * yq[:, 0],
        ],
        axis=1,
    )
    assert np.allclose(np.linalg.norm(yq, axis=1), 1.0, atol=1e-14)
    phi = 2.0 * dq[:, 1:] / dq[:, :1]
    channels = {
        "position": (d[:, L.X_P : L.X_P + 3], s.position),
        "velocity": (d[:, L.X_V : L.X_V + 3], s.velocity),
        "gyro": (d[:, L.X_W : L.X_W + 3], s.gyro),
        "attitude": (phi, math.radians(s.attitude_deg)),
        "encoder": (d[:, L.X_TH : L.X_TH + 2], math.radians(s.encoder_deg)),
        "encoder rate": (d[:, X_THD : X_THD + 2], math.radians(s.encoder_rate_deg)),
    }
    cols = []
    for name, (v, sigma) in channels.items():
        assert sigma > 0
        std = v.std(axis=0)
        mean = v.mean(axis=0)
        # sampling error of a normal sample's std is sigma / sqrt(2 n), of its mean sigma / sqrt(n)
        assert np.all(np.abs(std / sigma - 1.0) < 5.0 / math.sqrt(2 * n)), (name, std, sigma)
        assert np.all(np.abs(mean) < 5.0 * sigma / math.sqrt(n)), (name, mean, sigma)
        cols.append(v / sigma)
    # 16 independent channels
    c = np.corrcoef(np.hstack(cols).T)
    assert np.abs(c - np.eye(16)).max() < 5.0 / math.sqrt(n)
    # what has no sensor model (rotor thrusts) is passed through unchanged
    assert np.array_equal(Y[:, X_F :], np.broadcast_to(x[X_F :], Y[:, X_F :].shape))


def test_measurement_without_noise_is_the_state() -> None:
    cfg = run_cached("grab", "backstepping").cfg
    sv = settings_vector(cfg, 1.0, with_noise=False, seed=7)
    x = run_cached("grab", "backstepping").trajectory["x"][1500].copy()
    y = np.zeros_like(x)
    S.measure(x, y, sv, 123, 2)
    assert np.array_equal(x, y)


# ---------------------------------------------------------------- random numbers

N_RNG = 100_000


def _normals(seed: int, stream: int, n: int = N_RNG, start: int = 0) -> np.ndarray:
    return np.array([normal(seed, stream, k) for k in range(start, start + n)])


@pytest.mark.parametrize("seed, stream", [(0, 0), (1, 0), (0, 32), (12345, 9)])
def test_normal_moments(seed: int, stream: int) -> None:
    v = _normals(seed, stream)
    n = v.size
    assert abs(v.mean()) < 5.0 / math.sqrt(n)
    assert abs(v.var() - 1.0) < 5.0 * math.sqrt(2.0 / n)
    kurt = np.mean((v - v.mean()) ** 4) / v.var() ** 2
    assert abs(kurt - 3.0) < 5.0 * math.sqrt(24.0 / n)
    skew = np.mean((v - v.mean()) ** 3) / v.std() ** 3
    assert abs(skew) < 5.0 * math.sqrt(6.0 / n)
    # tails: P(|z| > 2) = 4.55 %
    p = np.mean(np.abs(v) > 2.0)
    assert abs(p - 0.0455) < 5.0 * math.sqrt(0.0455 * 0.9545 / n)
    # no serial correlation within a stream
    assert abs(np.corrcoef(v[1:], v[:-1])[0, 1]) < 5.0 / math.sqrt(n)


def test_different_seed_and_stream_are_uncorrelated() -> None:
    n = 50_000
    seqs = [_normals(s, st, n) for s, st in [(0, 0), (0, 1), (1, 0), (1, 1), (2, 32), (0, 33)]]
    c = np.corrcoef(np.array(seqs))
    assert np.abs(c - np.eye(len(seqs))).max() < 5.0 / math.sqrt(n)
    # no two are shifted copies of each other either (a shared counter offset)
    a = seqs[0]
    for b in seqs[1:]:
        assert not np.any(np.isin(a[:1000], b))


def test_rng_is_a_pure_function_of_seed_stream_counter() -> None:
    fwd = _normals(4, 7, 200)
    back = np.array([normal(4, 7, k) for k in reversed(range(200))])[::-1]
    assert np.array_equal(fwd, back)
    assert np.array_equal(_normals(4, 7, 100, start=100), fwd[100:])
    u = np.array([uniform(4, 7, k) for k in range(20000)])
    assert np.all((u > 0.0) & (u < 1.0))
    assert abs(u.mean() - 0.5) < 5.0 * math.sqrt(1 / 12 / u.size)


# ---------------------------------------------------------------- wind


def test_gust_discretisation_is_exact_gauss_markov() -> None:
    """w[k+1] - w_mean = a (w[k] - w_mean) + sigma sqrt(1 - a^2) n_k, a = exp(-dt/tau), with the
    stationary start w[0] = w_mean + sigma n_0 (stream 32 + axis, counter k)."""
    sigma, tau, mean, seed = 0.7, 0.3, np.array([1.0, -0.5, 0.2]), 11
    tr, cfg = run_settings(
        "hover",
        (f"wind.gust_sigma={sigma}", f"wind.gust_time_constant={tau}", "wind.mean=[1.0, -0.5, 0.2]"),
        duration=1.0,
        seed=seed,
        log_every=1,
    )
    w = tr["wind"]
    dt = cfg.simulation.dt
    a = math.exp(-dt / tau)
    b = sigma * math.sqrt(1.0 - a * a)
    for i in range(3):
        assert w[0, i] == pytest.approx(mean[i] + sigma * normal(seed, 32 + i, 0), abs=1e-15)
        nk = np.array([normal(seed, 32 + i, k + 1) for k in range(len(w) - 1)])
        pred = mean[i] + a * (w[:-1, i] - mean[i]) + b * nk
        assert np.abs(pred - w[1:, i]).max() < 1e-14


def test_gust_statistics() -> None:
    """Noise off, gust_sigma = 1 m/s, tau = 0.2 s, 300 s at 100 Hz: the logged wind has std 1 and
    lag-1 autocorrelation exp(-dt_log / tau), within the sampling error of an AR(1) series."""
    tau, dur = 0.2, 300.0
    tr, _ = run_settings("hover", ("wind.gust_sigma=1.0", f"wind.gust_time_constant={tau}"), duration=dur, seed=2)
    assert not tr.diverged
    w = tr["wind"]
    n = w.shape[0]
    dt_log = tr["t"][1] - tr["t"][0]
    rho = math.exp(-dt_log / tau)
    # var of an AR(1) sample variance: 2 sigma^4 / n (1 + rho^2) / (1 - rho^2); pooled over 3 axes
    sd_var = math.sqrt(2.0 / (3 * n) * (1 + rho**2) / (1 - rho**2))
    assert abs(np.mean(w.var(axis=0)) - 1.0) < 5.0 * sd_var
    assert np.all(np.abs(w.var(axis=0) - 1.0) < 5.0 * sd_var * math.sqrt(3))
    assert np.all(np.abs(w.mean(axis=0)) < 5.0 * math.sqrt((1 + rho) / (1 - rho) / n))
    lag1 = [np.dot(a[1:], a[:-1]) / np.dot(a, a) for a in (w - w.mean(axis=0)).T]
    sd_rho = math.sqrt((1 - rho**2) / n)
    assert np.all(np.abs(np.array(lag1) - rho) < 5.0 * sd_rho), (lag1, rho)
    h = 20  # Bartlett's variance of the lag-h sample autocorrelation of an AR(1) series
    lag_h = [np.dot(a[h:], a[:-h]) / np.dot(a, a) for a in (w - w.mean(axis=0)).T]
    var_h = ((1 + rho**2) * (1 - rho ** (2 * h)) / (1 - rho**2) - 2 * h * rho ** (2 * h)) / n
    assert np.all(np.abs(np.array(lag_h) - rho**h) < 5.0 * math.sqrt(var_h)), (lag_h, rho**h)
    # the vehicle rides it out: errors of a few cm
    e = np.abs(tr["x"][:, :3] - tr["ref"][:, :3]).max()
    assert 0.005 < e < 0.1


def test_mean_wind_drifts_until_the_integrator_catches_it() -> None:
    tr, _ = run_settings("hover", ("wind.mean=[3.0, -2.0, 0.0]",), duration=30.0)
    assert np.all(tr["wind"] == [3.0, -2.0, 0.0])  # no gusts: the mean, exactly
    t = tr["t"]
    e = tr["x"][:, :3] - tr["ref"][:, :3]
    k = int(np.argmax(np.linalg.norm(e[:, :2], axis=1)))
    # drag pushes downwind: the error points along the wind (3, -2)
    assert e[k, 0] > 0.03 and e[k, 1] < -0.02
    assert e[k, 0] / e[k, 1] == pytest.approx(-1.5, rel=0.05)
    assert np.linalg.norm(e[t >= 25.0], axis=1).max() < 1e-3
    # without the wind the same run stays within millimetres
    calm, _ = run_settings("hover", (), duration=30.0)
    ec = calm["x"][:, :3] - calm["ref"][:, :3]
    assert np.abs(ec[:, :2]).max() < 0.1 * np.abs(e[:, :2]).max()


def test_normal_pair_first_is_normal_and_the_two_are_independent() -> None:
    from aeromanip.sim.rng import normal_pair

    n = 50_000
    pairs = np.array([normal_pair(5, 3, k) for k in range(n)])
    np.testing.assert_array_equal(pairs[:, 0], _normals(5, 3, n))
    z = pairs[:, 1]
    assert abs(z.mean()) < 5 / math.sqrt(n) and abs(z.std() - 1) < 5 / math.sqrt(2 * n)
    # independent, not merely uncorrelated: their squares are uncorrelated too (r^2 is shared)
    assert abs(np.corrcoef(pairs[:, 0], z)[0, 1]) < 5 / math.sqrt(n)
    assert abs(np.corrcoef(pairs[:, 0] ** 2, z**2)[0, 1]) < 5 / math.sqrt(n)
