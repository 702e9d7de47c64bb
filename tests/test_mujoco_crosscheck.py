"""Cross-validation of our floating-base plant (model/full_plant.py) against MuJoCo, and of the
paper plant against both.

(a) Instantaneous: MuJoCo's forward dynamics (mj_forward, qacc) and our full_derivative at random
    states agree to round-off.
(b) Open loop over 3 s (fast arm, tilted and rotating body, varying thrusts, wind): MuJoCo's RK4
    and our RK4 at the same dt agree to integration accuracy, and their gap shrinks ~16x when dt
    halves (both are fourth order; a model error would not shrink). The same RK4 scheme around
    the two derivatives agrees to round-off along the trajectory.
(c) The paper plant against the full plant: large differences at representative states (the
    arm's relative momentum, ~2 N m at fast arm motion) and a growing attitude gap in open loop.

Run with ``-s`` to see the measured numbers.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from aeromanip.config.loader import load_config  # noqa: E402
from aeromanip.model import arm as A  # noqa: E402
from aeromanip.model import layout as L  # noqa: E402
from aeromanip.model.full_plant import WS_FULL, full_derivative  # noqa: E402
from aeromanip.model.paper_plant import N_DIST, WS_PAPER, paper_derivative  # noqa: E402
from aeromanip.model.params import hover_trim  # noqa: E402
from aeromanip.mujoco import crosscheck as C  # noqa: E402
from aeromanip.mujoco.plant import MujocoPlant  # noqa: E402
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step  # noqa: E402
from aeromanip.sim.plants import PLANT_FULL, PLANT_PAPER  # noqa: E402

RICH = (
    "arm.pivot=[0.02, -0.03, -0.08]",
    "body.inertia=[[0.166, 0.01, -0.005], [0.01, 0.17, 0.003], [-0.005, 0.003, 0.33]]",
    "arm.link1.com=0.12",
    "arm.link1.inertia=[0.003, 0.0004, 0.0028]",
    "arm.link2.com=0.17",
    "arm.link2.inertia=[0.0025, 0.0002, 0.0024]",
)
CONFIGS = {"paper": (), "rich": RICH}

# MuJoCo's RK4 advances free-joint orientations at fourth order only since 4.0.0 (changelog:
# "Runge-Kutta-Munthe-Kaas correction"; before, the stage angular velocities were averaged and
# orientations converged at second order). The trajectory checks of MuJoCo's own RK4 need it.
MJ_RK4_FOURTH_ORDER = tuple(int(p) for p in mujoco.__version__.split(".")[:2]) >= (4, 0)
needs_rkmk = pytest.mark.skipif(
    not MJ_RK4_FOURTH_ORDER, reason="MuJoCo < 4.0: RK4 orientations are only second-order accurate"
)


@cache
def plant(config: str, lag: float, load: bool, dt: float = 0.001) -> MujocoPlant:
    overrides = [*CONFIGS[config], f"rotors.time_constant={lag}", f"simulation.dt={dt}"]
    return MujocoPlant(load_config(overrides=overrides), load_attached=load)


def fmt(d: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.2e}" for k, v in d.items())


# ---------------------------------------------------------------- (a) instantaneous


@pytest.mark.parametrize("load", [False, True])
@pytest.mark.parametrize("lag", [0.0, 0.02])
@pytest.mark.parametrize("config", list(CONFIGS))
def test_accelerations_match_mujoco(config, lag, load):
    """300 random states (any attitude, body rates ~2 rad/s, any joint angles, joint rates
    ~5 rad/s, thrusts within bounds) and random inputs (commands beyond the thrust and torque
    limits included), disturbances and wind: every derivative block agrees with MuJoCo's to
    1e-10 relative.

    Why 1e-10: the two sides compute the same Newton-Euler physics by different algorithms
    (MuJoCo: composite-rigid-body mass matrix, recursive Newton-Euler bias in spatial
    coordinates, sparse LDL^T; ours: projected Newton-Euler per body in body axes, dense
    Cholesky), so they differ only by round-off, about cond(M) eps ~ 1e3 * 2.2e-16 relative
    (measured ~1e-15). Any physical term would show far above 1e-10: the smallest in the model,
    the rotational drag 0.01 N m s at ~2 rad/s, moves omega_dot by ~1e-1 rad/s^2."""
    pl = plant(config, lag, load)
    par = pl.par
    rng = np.random.default_rng(11)
    ws = np.zeros(WS_FULL)
    dx = np.zeros(pl.nx)
    worst = dict.fromkeys(("v_dot", "omega_dot", "theta_ddot", "f_dot"), 0.0)
    for _ in range(300):
        x = C.random_state(rng, par)
        f, tau, dist = C.random_inputs(rng, par)
        dx_mj = pl.accelerations(x, f, tau, dist)
        full_derivative(x, f, tau, dist, par, dx, ws)
        np.testing.assert_array_equal(dx_mj[L.X_P : L.X_P + 3], dx[L.X_P : L.X_P + 3])
        np.testing.assert_allclose(dx_mj[L.X_Q : L.X_Q + 4], dx[L.X_Q : L.X_Q + 4], rtol=0, atol=1e-15)
        for k, v in C.block_errors(dx_mj, dx, pl.n_joints).items():
            worst[k] = max(worst[k], v)
    print(f"\n(a) {config} lag={lag} load={load}: max relative error {fmt(worst)}")
    assert max(worst.values()) < 1e-10


# ---------------------------------------------------------------- (b) open-loop trajectories

DURATION = 3.0
DTS = (0.002, 0.001, 0.0005)
CASES = [("paper", 0.0, False), ("paper", 0.02, True), ("rich", 0.0, True)]


@cache
def runs(config: str, lag: float, load: bool):
    """MuJoCo and our RK4 at each dt of DTS, sampled every 10 ms, plus our RK4 at dt = 125 us as
    the reference; inputs on a 4 ms zero-order-hold grid, so every run integrates one ODE."""
    out = {}
    for dt in DTS:
        pl = plant(config, lag, load, dt)
        x0 = C.tumbling_initial_state(pl.par)
        every = int(round(0.01 / dt))
        out[dt] = C.open_loop_run(pl, PLANT_FULL, x0, C.fast_arm_inputs(pl.par), C.constant_dist(), DURATION, every)
    pl = plant(config, lag, load, DTS[0])
    ref = C.our_run(
        PLANT_FULL,
        pl.par,
        C.tumbling_initial_state(pl.par),
        C.fast_arm_inputs(pl.par),
        C.constant_dist(),
        0.000125,
        DURATION,
        every=80,
    )
    return out, ref


@needs_rkmk
@pytest.mark.parametrize(("config", "lag", "load"), CASES)
def test_open_loop_trajectories_agree_to_integration_accuracy(config, lag, load):
    """Same initial state (1 m up, tilted 20/-15/30 deg, rotating, arm swinging) and the same
    inputs held per step (joint 1 at 95 % of its torque limit at 6 Hz, joint 2 at 30 % at
    6.5 Hz, thrusts varying around hover, a force, a torque and wind) for 3 s: the largest gap
    over the run between MuJoCo's RK4 and ours at dt = 1 ms is below 1e-8 m / 1e-8 rad / 1e-6 rad
    on the joints. Both are fourth-order RK4 with identical inputs, so the gap is the
    difference of two O(dt^4) global errors."""
    out, _ = runs(config, lag, load)
    gaps = {dt: C.max_difference(*out[dt], 2) for dt in DTS}
    traj = out[DTS[1]][1]
    turn = np.degrees(max(C.attitude_angle(traj[0, L.X_Q : L.X_Q + 4], r[L.X_Q : L.X_Q + 4]) for r in traj))
    thd = L.x_thd(2)
    print(
        f"\n(b) {config} lag={lag} load={load}: max |theta_dot| {np.abs(traj[:, thd : thd + 2]).max():.1f}"
        f" rad/s, max |omega| {np.linalg.norm(traj[:, L.X_W : L.X_W + 3], axis=1).max():.2f} rad/s,"
        f" max attitude change from the start {turn:.0f} deg"
    )
    for dt in DTS:
        print(f"    dt {dt * 1e3:.1f} ms  MuJoCo vs ours: {fmt(gaps[dt])}")
    g = gaps[0.001]
    assert g["p"] < 1e-8 and g["att"] < 1e-8 and g["v"] < 1e-7 and g["w"] < 1e-7
    assert g["th"] < 1e-6 and g["thd"] < 1e-5 and g["f"] < 1e-8


def oracle_derivative(x, f, tau, dist, opar, par) -> np.ndarray:
    """The exact plant's derivative by the 2-link closed forms (``model/arm.py``, the oracle),
    read like :func:`C.normalized_derivative` (quaternion normalised for the dynamics)."""
    from aeromanip.model.rotors import acting_wrench
    from aeromanip.quat import quat_derivative, rotate, rotate_inv

    xn = x.copy()
    xn[L.X_Q : L.X_Q + 4] /= np.linalg.norm(x[L.X_Q : L.X_Q + 4])
    dx = np.zeros_like(x)
    F, T = acting_wrench(xn, f, par, L.x_rotor(2), dx)
    M = np.zeros(64)
    r = np.zeros(8)
    A.oracle_full_assemble(xn, F[2], T, tau, dist, opar, M, r)
    a = np.linalg.solve(M.reshape(8, 8), r)
    q, w = xn[L.X_Q : L.X_Q + 4], xn[L.X_W : L.X_W + 3]
    u = np.array(rotate_inv(q, xn[L.X_V : L.X_V + 3]))
    dx[L.X_P : L.X_P + 3] = xn[L.X_V : L.X_V + 3]
    dx[L.X_V : L.X_V + 3] = rotate(q, a[:3] + np.cross(w, u))
    dx[L.X_Q : L.X_Q + 4] = quat_derivative(x[L.X_Q : L.X_Q + 4], w)
    dx[L.X_W : L.X_W + 3] = a[3:6]
    dx[L.X_TH : L.X_TH + 2] = xn[L.x_thd(2) : L.x_thd(2) + 2]
    dx[L.x_thd(2) : L.x_thd(2) + 2] = a[6:8]
    return dx


@cache
def model_floor(config: str, lag: float, load: bool, dt: float = 0.0005):
    """The same RK4 scheme (``rk4_step_python``) around MuJoCo's derivative and around ours
    over the 3 s run at ``dt``: the largest gap in the first second and over the whole run, and
    the round-off floor over the whole run. Only round-off separates the two, amplified by the
    chaotic arm (a 1e-15 kick to a joint rate grows ~1e4-fold in 3 s), so this is the floor below
    which no integrator gap can be resolved. One pair of trajectories is one sample of that
    amplified round-off; the floor is the larger of two samples: MuJoCo's derivative against
    ours, and ours (the general chain) against the same physics in the 2-link closed forms."""
    pl = plant(config, lag, load, dt)
    par = pl.par
    x0 = C.tumbling_initial_state(par)
    inputs = C.fast_arm_inputs(par)
    dist = C.constant_dist()
    xa = x0.copy()
    xb = x0.copy()
    xc = x0.copy()
    opar = A.oracle_params(pl.cfg, pl.load_attached)
    first = dict.fromkeys(C.QUANTITIES, 0.0)
    whole = dict.fromkeys(C.QUANTITIES, 0.0)
    floor_whole = dict.fromkeys(C.QUANTITIES, 0.0)
    n = int(round(DURATION / dt))
    for k in range(n):
        f, tau = inputs(k * dt)
        C.rk4_step_python(lambda x, f=f, tau=tau: pl.accelerations(x, f, tau, dist), xa, dt)
        C.rk4_step_python(
            lambda x, f=f, tau=tau: C.normalized_derivative(full_derivative, x, f, tau, dist, par), xb, dt
        )
        # a second sample of the round-off: the same physics by today's 2-link closed forms
        C.rk4_step_python(lambda x, f=f, tau=tau: oracle_derivative(x, f, tau, dist, opar, par), xc, dt)
        for q, v in C.state_difference(xa, xb, 2).items():
            whole[q] = max(whole[q], v)
            if (k + 1) * dt <= 1.0 + 1e-12:
                first[q] = max(first[q], v)
        for q, v in C.state_difference(xb, xc, 2).items():
            floor_whole[q] = max(floor_whole[q], v)
    return first, whole, {q: max(whole[q], floor_whole[q]) for q in whole}


@pytest.mark.parametrize(("config", "lag", "load"), CASES)
def test_same_scheme_on_both_derivatives_agrees_to_round_off(config, lag, load):
    """Our RK4 scheme (in Python) around MuJoCo's forward dynamics and around our full plant
    (reading the quaternion normalised inside the RK4 stages, as MuJoCo does), 3 s of the open-
    loop run at 0.5 ms: the trajectories agree to ~1e-13 over the first second and to round-off
    amplified by the chaotic arm after 3 s, i.e. the two models agree at every one of the 24000
    stage states, not only at sampled ones."""
    first, whole, _ = model_floor(config, lag, load)
    print(f"\n(b) same RK4 scheme on both derivatives, {config} lag={lag} load={load}, dt 0.5 ms:")
    print(f"    max gap over 1 s: {fmt(first)}")
    print(f"    max gap over 3 s: {fmt(whole)}")
    assert max(first.values()) < 1e-11
    assert max(whole.values()) < 1e-7


@needs_rkmk
@pytest.mark.parametrize(("config", "lag", "load"), CASES)
def test_gap_shrinks_sixteen_fold_when_dt_halves(config, lag, load):
    """Halving dt from 2 ms to 1 ms shrinks the MuJoCo-vs-ours gap ~16x (2^4: it is integration
    error, not model error, which would stay), and each integrator's own error against a
    125 us reference shrinks ~16x too; the gap between the two is much smaller than either's
    error (same tableau, same derivative: they differ only in how the quaternion is advanced
    within and across the stages). From 1 ms to 0.5 ms each quantity either shrinks ~16x again
    or has reached the round-off floor of :func:`model_floor`. The 2 -> 1 ms ratios are taken
    over the quantities whose 1 ms gap is above 3x that floor (position and attitude at least):
    in the most chaotic case (paper, no lag, no load) the floor of the joint rates is within a
    few times the 1 ms gap, and a ratio of round-off says nothing about the order."""
    out, ref = runs(config, lag, load)
    gaps = {dt: C.max_difference(*out[dt], 2) for dt in DTS}
    keys = ("p", "v", "att", "w", "th", "thd")
    _, _, floor = model_floor(config, lag, load)
    # a ratio whose 1 ms gap is within 3x the round-off floor measures round-off, not the order
    resolved = [k for k in keys if gaps[0.001][k] > 3.0 * floor[k]]
    ratio = {k: gaps[0.002][k] / gaps[0.001][k] for k in resolved}
    ratio_fine = {k: gaps[0.001][k] / gaps[0.0005][k] for k in keys}
    own = {}
    for dt in DTS:
        mj, us = out[dt]
        assert mj.shape == ref.shape  # both sampled every 10 ms
        own[dt] = (C.max_difference(mj, ref, 2), C.max_difference(us, ref, 2))
    own_ratio_mj = {k: own[0.002][0][k] / own[0.001][0][k] for k in keys}
    own_ratio_us = {k: own[0.002][1][k] / own[0.001][1][k] for k in keys}
    print(f"\n(b) {config} lag={lag} load={load}")
    print(f"    gap ratio 2->1 ms (resolved above 3x the floor at 1 ms): {fmt(ratio)}")
    print(f"    gap ratio 1->0.5 ms: {fmt(ratio_fine)}")
    print(f"    round-off floor (3 s, 0.5 ms): {fmt(floor)}")
    for dt in DTS:
        print(f"    dt {dt * 1e3:.1f} ms error vs reference: MuJoCo {fmt(own[dt][0])}")
        print(f"    dt {dt * 1e3:.1f} ms error vs reference: ours   {fmt(own[dt][1])}")
    print(f"    own-error ratio 2->1 ms: MuJoCo {fmt(own_ratio_mj)}; ours {fmt(own_ratio_us)}")
    geo = float(np.exp(np.mean(np.log(list(ratio.values())))))
    print(f"    geometric mean gap ratio 2->1 ms: {geo:.1f}")
    assert {"p", "att"} <= set(resolved), resolved  # position and attitude at least
    assert 12.0 < geo < 21.0
    assert all(10.0 < r < 26.0 for r in ratio.values())
    for k in keys:
        # the 1 -> 0.5 ms ratio is only measurable where the gap expected at 0.5 ms (the 1 ms gap
        # over 16) is above 3x the floor; below, both the gap and the ratio are round-off
        # (seen: w in the chaotic case, 1.4e-12 at 0.5 ms against a 4.6e-13 floor, ratio 8.7)
        if gaps[0.001][k] / 16.0 > 3.0 * floor[k]:
            assert ratio_fine[k] > 10.0, k
        else:
            # at most the expected truncation (< 3x the floor) plus round-off of the floor's size
            assert gaps[0.0005][k] < 5.0 * floor[k], k
    for r in (own_ratio_mj, own_ratio_us):
        assert all(12.0 < v < 24.0 for v in r.values())
    for dt in DTS:
        for k in keys:
            assert gaps[dt][k] < 1e-3 * own[dt][1][k]


# ---------------------------------------------------------------- (c) paper plant vs full plant


def hover_state(par, theta, theta_dot) -> np.ndarray:
    x = np.zeros(L.state_size(int(par[L.P_N_ROT]), 2))
    x[L.X_P + 2] = 1.0
    x[L.X_Q] = 1.0
    x[L.X_TH : L.X_TH + 2] = theta
    x[L.x_thd(2) : L.x_thd(2) + 2] = theta_dot
    x[L.x_rotor(2) :] = hover_trim(x, par)
    return x


def paper_vs_full(pl, x, f, tau):
    """(paper dx, full dx, MuJoCo dx, J_tot) at one state."""
    par = pl.par
    d = np.zeros(N_DIST)
    dp = np.zeros(pl.nx)
    df = np.zeros(pl.nx)
    paper_derivative(x, f, tau, d, par, dp, np.zeros(WS_PAPER))
    full_derivative(x, f, tau, d, par, df, np.zeros(WS_FULL))
    dm = pl.accelerations(x, f, tau, d)
    opar = A.oracle_params(pl.cfg, pl.load_attached)  # the closed forms read their own layout
    trig = A.arm_trig(x[L.X_TH : L.X_TH + 2])
    J = np.array(A.inertia_total(trig, opar, A.arm_positions(trig, opar)))
    return dp, df, dm, J


QUINTIC_FROM = np.array([0.0, 0.0])  # stretched out along +y_b (Fig. 4's start)
QUINTIC_TO = np.array([-np.pi / 2, 0.0])  # hanging straight down (Fig. 4's end)
QUINTIC_T = 0.6  # s, the "fast arm motion" of model-notes


def quintic_feedforward(opar, t: float) -> np.ndarray:
    """Fixed-base computed torque (no feedback) of a quintic joint move in 0.6 s from stretched out
    to hanging (Fig. 4's move, fast), at hover attitude: what the paper's arm model needs to
    follow it exactly; peak joint acceleration 25 rad/s^2."""
    s = min(max(t / QUINTIC_T, 0.0), 1.0)
    pos, vel, acc = (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        (30 * s**2 - 60 * s**3 + 30 * s**4) / QUINTIC_T,
        (60 * s - 180 * s**2 + 120 * s**3) / QUINTIC_T**2,
    )
    d = QUINTIC_TO - QUINTIC_FROM
    th, thd, thdd = QUINTIC_FROM + pos * d, vel * d, acc * d
    trig = A.arm_trig(th)
    M11, M12, M22 = A.arm_mass_matrix(trig, opar)
    b = A.arm_bias(trig, thd, (0.0, 0.0, -opar[A.P_G]), opar, A.arm_position_partials(trig, opar))
    return np.array([M11 * thdd[0] + M12 * thdd[1] + b[0], M12 * thdd[0] + M22 * thdd[1] + b[1]])


def test_paper_plant_differs_from_full_plant_at_fast_arm_motion():
    """At hover with the arm moving fast, the paper plant's body angular acceleration misses the
    arm's relative-momentum reaction: J_tot (omega_dot_full - omega_dot_paper) is a torque of
    ~2 N m (model-notes: as large as the arm's gravity torque), and MuJoCo sides with the full
    plant to round-off. Asserted large (> 1 N m at every state), so the test fails should the
    full plant ever collapse onto the paper one."""
    pl = plant("paper", 0.0, False)
    par = pl.par
    cases = {
        "stretched out, swinging up": ((0.0, 0.0), (4.0, 0.0), (3.5, 0.5)),
        "hanging, swinging fast": ((-np.pi / 2, 0.0), (5.0, -3.0), (3.0, -1.0)),
        "stowed, unfolding": (tuple(np.radians([-80.0, 164.0])), (3.0, -4.0), (2.0, 1.0)),
    }
    print("\n(c) paper plant vs full plant at hover (level, at rest, hover-trim thrusts):")
    for name, (th, thd, tau) in cases.items():
        x = hover_state(par, th, thd)
        dp, df, dm, J = paper_vs_full(pl, x, x[L.x_rotor(2) :].copy(), np.array(tau))
        dw = df[L.X_W : L.X_W + 3] - dp[L.X_W : L.X_W + 3]
        torque = float(np.linalg.norm(J @ dw))
        dv = float(np.linalg.norm(df[L.X_V : L.X_V + 3] - dp[L.X_V : L.X_V + 3]))
        dth = np.abs(df[L.x_thd(2) : L.x_thd(2) + 2] - dp[L.x_thd(2) : L.x_thd(2) + 2]).max()
        print(
            f"    {name:27s} theta_dot {thd} rad/s, tau_j {tau} N m: |d omega_dot| {np.linalg.norm(dw):6.2f} rad/s^2"
            f" = {torque:4.2f} N m, |d v_dot| {dv:5.2f} m/s^2, |d theta_ddot| {dth:5.1f} rad/s^2;"
            f" MuJoCo vs full {np.abs(dm - df).max():.1e}"
        )
        assert torque > 1.0
        assert np.abs(dm - df).max() < 1e-9 * max(np.abs(df).max(), 1.0)
        assert np.linalg.norm(dm[L.X_W : L.X_W + 3] - dp[L.X_W : L.X_W + 3]) > 0.5 * np.linalg.norm(dw)
    # along a fast arm move (the full plant's own trajectory, 0.6 s)
    x = hover_state(par, QUINTIC_FROM, (0.0, 0.0))
    f = x[L.x_rotor(2) :].copy()
    kbuf = make_rk4_buffer(x.size)
    peak = 0.0
    for k in range(int(round(QUINTIC_T / pl.dt))):
        tau = quintic_feedforward(A.oracle_params(pl.cfg, pl.load_attached), k * pl.dt)
        dp, df, _, J = paper_vs_full(pl, x, f, tau)
        peak = max(peak, float(np.linalg.norm(J @ (df[L.X_W : L.X_W + 3] - dp[L.X_W : L.X_W + 3]))))
        rk4_step(PLANT_FULL, x, f, tau, np.zeros(N_DIST), par, pl.dt, kbuf)
    print(f"    along a 0.6 s quintic move, stretched out -> hanging: peak torque-equivalent gap {peak:.2f} N m")
    assert peak > 1.0


@needs_rkmk
def test_paper_plant_attitude_gap_grows_in_open_loop():
    """Open loop from hover, arm stretched out: hover-trim thrusts held, the 0.6 s quintic move's
    fixed-base feed-forward torques (then holding the hanging pose's feed-forward). The
    attitude of the paper plant and the full plant drift apart (several degrees within the
    move), MuJoCo stays with the full plant to ~1e-12 rad. Printed every 0.1 s."""
    pl = plant("paper", 0.0, False)
    par = pl.par
    x0 = hover_state(par, QUINTIC_FROM, (0.0, 0.0))
    f = x0[L.x_rotor(2) :].copy()
    xp, xf = x0.copy(), x0.copy()
    pl.set_state(x0)
    kbuf = make_rk4_buffer(x0.size)
    d = np.zeros(N_DIST)
    gaps = []
    print("\n(c) open loop, attitude gap paper vs full (deg), MuJoCo vs full (rad), every 0.1 s:")
    opar = A.oracle_params(pl.cfg, pl.load_attached)
    for k in range(1000):
        tau = quintic_feedforward(opar, k * pl.dt)
        rk4_step(PLANT_PAPER, xp, f, tau, d, par, pl.dt, kbuf)
        rk4_step(PLANT_FULL, xf, f, tau, d, par, pl.dt, kbuf)
        pl.step(f, tau, d)
        if (k + 1) % 100 == 0:
            xm = pl.get_state()
            gap = np.degrees(C.attitude_angle(xp[L.X_Q : L.X_Q + 4], xf[L.X_Q : L.X_Q + 4]))
            gap_mj = C.attitude_angle(xm[L.X_Q : L.X_Q + 4], xf[L.X_Q : L.X_Q + 4])
            tilt_p = np.degrees(C.attitude_angle(xp[L.X_Q : L.X_Q + 4], (1.0, 0.0, 0.0, 0.0)))
            tilt_f = np.degrees(C.attitude_angle(xf[L.X_Q : L.X_Q + 4], (1.0, 0.0, 0.0, 0.0)))
            print(
                f"    t {(k + 1) * pl.dt:.1f} s: paper vs full {gap:6.2f} deg (tilt {tilt_p:6.2f} / {tilt_f:6.2f} deg),"
                f" MuJoCo vs full {gap_mj:.1e} rad"
            )
            gaps.append(gap)
            assert gap_mj < 1e-9
    assert gaps[1] > 1.0  # 0.2 s into the move
    assert gaps[5] > 10.0  # at the end of the move
    assert all(b > a for a, b in zip(gaps, gaps[1:], strict=False))


# ---------------------------------------------------------------- (d) every shipped vehicle
# The MuJoCo plant builds every vehicle with MjSpec (mujoco/vehicle_model.py): n joints, rotors
# along any direction with either spin, the shipped rotor lags, the load riding at the gripper.
# The paper vehicle is the "paper" config above; here are the others, each as its file has it.

VEHICLES = ("quad", "quad-hook", "hexa-3dof", "hexa-tilted", "octo-6dof")
# open-loop duration (s) and joint forcing (C.arm_forcing's accel, rad/s^2): the paper's 3 s and
# ~50 rad/s^2 (a two-joint arm keeps the paper's forcing), except hexa-3dof at 20 rad/s^2 (at 50
# its shoulder and elbow sit at 95 % of their limits and RK4 at 2 ms leaves its asymptotic range:
# own-error ratios 25-28 for 2 -> 1 ms; at 20 they are 15.5-15.9) and octo-6dof. Its 6-DoF arm on a
# tumbling base turns its light wrist joints over at ~100 rad/s within 1 s even at 10 rad/s^2
# (driven by the heavy links, whatever the wrist's own torque), so round-off amplified by the
# chaotic arm reaches ~1e-10 rad/s in 1 s; over 3 s, or at 50 rad/s^2 (wrist past 400 rad/s), it
# would hide the integration error of every dt we can afford. hexa-tilted runs 2 s: over 3 s its
# attitude gap at 0.5 ms (3e-13 rad) neither shrinks 16x nor sits within 3x the sampled floor.
VEHICLE_RUN = {
    "quad": (3.0, C.ARM_ACCEL),
    "quad-hook": (3.0, C.ARM_ACCEL),
    "hexa-3dof": (3.0, 20.0),
    "hexa-tilted": (2.0, C.ARM_ACCEL),
    "octo-6dof": (1.0, 10.0),
}


def vehicle_inputs(name: str, par: np.ndarray) -> C.Inputs:
    return C.fast_arm_inputs(par, forcing=C.arm_forcing(par, VEHICLE_RUN[name][1]))


@cache
def vehicle_plant(name: str, dt: float | None = None) -> MujocoPlant:
    """The shipped vehicle ``name`` on MuJoCo (at its own dt, or ``dt``), the load at the gripper."""
    from aeromanip.vehicle.catalog import load_vehicle_config

    cfg = load_vehicle_config(name, overrides=[f"simulation.dt={dt}"] if dt else ())
    return MujocoPlant(cfg, load_attached=cfg.load.mass > 0.0)


@pytest.mark.parametrize("name", VEHICLES)
def test_every_vehicle_plant_accelerations_match_mujoco(name):
    """The MuJoCo *plant* (drag as damping, disturbance and wind as applied forces, the rotor lag
    as actuator filters, thrust and torque saturation) against our full plant at 200 random
    states and inputs: every derivative block to 1e-10 relative, as the paper vehicle's (a)."""
    pl = vehicle_plant(name)
    par = pl.par
    assert pl.n_joints == pl.vehicle.n_joints and pl.nx == L.state_size(pl.n_rotors, pl.n_joints)
    rng = np.random.default_rng(23)
    ws = np.zeros(WS_FULL)
    dx = np.zeros(pl.nx)
    worst = dict.fromkeys(("v_dot", "omega_dot", "theta_ddot", "f_dot"), 0.0)
    for _ in range(200):
        x = C.random_state(rng, par)
        f, tau, dist = C.random_inputs(rng, par)
        dx_mj = pl.accelerations(x, f, tau, dist)
        full_derivative(x, f, tau, dist, par, dx, ws)
        for k, v in C.block_errors(dx_mj, dx, pl.n_joints).items():
            worst[k] = max(worst[k], v)
    print(f"\n(d) {name}: max relative error {fmt(worst)}")
    assert max(worst.values()) < 1e-10
    assert np.abs(dx[L.x_rotor(pl.n_joints) :]).max() > 1.0  # the rotor lag acts (all shipped rotors lag)


@cache
def vehicle_runs(name: str):
    """As :func:`runs` for a shipped vehicle with its ``VEHICLE_RUN`` duration and forcing."""
    duration = VEHICLE_RUN[name][0]
    out = {}
    for dt in DTS:
        pl = vehicle_plant(name, dt)
        x0 = C.tumbling_initial_state(pl.par)
        every = int(round(0.01 / dt))
        out[dt] = C.open_loop_run(pl, PLANT_FULL, x0, vehicle_inputs(name, pl.par), C.constant_dist(), duration, every)
    pl = vehicle_plant(name, DTS[0])
    ref = C.our_run(PLANT_FULL, pl.par, C.tumbling_initial_state(pl.par), vehicle_inputs(name, pl.par),
                    C.constant_dist(), 0.000125, duration, every=80)
    return out, ref


@cache
def vehicle_floor(name: str, dt: float = 0.001):
    """As :func:`model_floor` for a shipped vehicle: the same RK4 scheme around MuJoCo's and our
    derivative (largest gap over the first 0.5 s and over the run), and the round-off floor as the
    largest of two samples of amplified round-off, MuJoCo's derivative against ours and ours
    against ours started one ulp away in every state component (no closed forms exist for these
    vehicles; a one-ulp start is the size of the round-off the two derivatives differ by), and of
    the integrators' own accumulated rounding (below). At ``dt`` = 1 ms (half the paper's cost):
    the amplification of round-off is the trajectory's sensitivity, the same at 0.5 ms."""
    pl = vehicle_plant(name, dt)
    par, nj = pl.par, pl.n_joints
    x0 = C.tumbling_initial_state(par)
    inputs = vehicle_inputs(name, par)
    dist = C.constant_dist()
    xa, xb = x0.copy(), x0.copy()
    first = dict.fromkeys(C.QUANTITIES, 0.0)
    whole = dict.fromkeys(C.QUANTITIES, 0.0)
    duration = VEHICLE_RUN[name][0]
    n = int(round(duration / dt))
    for k in range(n):
        f, tau = inputs(k * dt)
        C.rk4_step_python(lambda x, f=f, tau=tau: pl.accelerations(x, f, tau, dist), xa, dt)
        C.rk4_step_python(
            lambda x, f=f, tau=tau: C.normalized_derivative(full_derivative, x, f, tau, dist, par), xb, dt
        )
        for q, v in C.state_difference(xa, xb, nj).items():
            whole[q] = max(whole[q], v)
            if (k + 1) * dt <= 0.5 + 1e-12:
                first[q] = max(first[q], v)
    # the second sample with our compiled RK4 (the same scheme on both sides), every step
    ta = C.our_run(PLANT_FULL, par, x0, inputs, dist, dt, duration)
    tb = C.our_run(PLANT_FULL, par, np.nextafter(x0, np.inf), inputs, dist, dt, duration)
    kicked = C.max_difference(ta, tb, nj)
    # a third sample: each of the n steps of an integrator rounds every quantity by about an ulp,
    # so two RK4 implementations drift apart by ~sqrt(n) eps |q| (a random walk) even where
    # nothing amplifies it (a bare quadrotor's body rate obeys the same decoupled ODE in both)
    mags = _magnitudes(vehicle_runs(name)[1], nj)
    n_fine = int(round(duration / DTS[-1]))  # the finest run's steps
    drift = {q: np.sqrt(n_fine) * np.finfo(float).eps * mags[q] for q in whole}
    floor = {q: max(whole[q], kicked[q], drift[q]) for q in whole}
    print(f"\n    floor samples of {name}: MuJoCo vs ours {fmt(whole)}")
    print(f"    ours vs ours one ulp away {fmt(kicked)}")
    print(f"    sqrt(n) eps |q| {fmt(drift)}")
    return first, whole, floor


def _magnitudes(ref: np.ndarray, nj: int) -> dict[str, float]:
    """Largest size of each quantity of :func:`C.state_difference` along a trajectory."""
    thd, xf = L.x_thd(nj), L.x_rotor(nj)
    return {
        "p": float(np.linalg.norm(ref[:, L.X_P : L.X_P + 3], axis=1).max()),
        "v": float(np.linalg.norm(ref[:, L.X_V : L.X_V + 3], axis=1).max()),
        "att": np.pi,
        "w": float(np.linalg.norm(ref[:, L.X_W : L.X_W + 3], axis=1).max()),
        "th": float(np.abs(ref[:, L.X_TH : L.X_TH + nj]).max(initial=0.0)),
        "thd": float(np.abs(ref[:, thd : thd + nj]).max(initial=0.0)),
        "f": float(np.abs(ref[:, xf:]).max(initial=0.0)),
    }


@pytest.mark.parametrize("name", VEHICLES)
def test_every_vehicle_same_scheme_on_both_derivatives_agrees_to_round_off(name):
    """As the paper's: the same RK4 scheme around MuJoCo's forward dynamics and our full plant
    agree to round-off over the first 0.5 s (1e-12 relative to each quantity's size along the run,
    at least 1 in SI units: octo-6dof's wrist turns at ~100 rad/s) and to amplified round-off over
    the whole run (1e-7), i.e. at every stage state, not only at sampled ones."""
    first, whole, floor = vehicle_floor(name)
    mags = _magnitudes(vehicle_runs(name)[1], vehicle_plant(name).n_joints)
    print(f"\n(d) same RK4 scheme on both derivatives, {name}, dt 1 ms:")
    print(f"    max gap over 0.5 s: {fmt(first)}")
    print(f"    max gap over {VEHICLE_RUN[name][0]:.0f} s: {fmt(whole)}")
    print(f"    round-off floor: {fmt(floor)}")
    assert all(first[q] < 1e-12 * max(1.0, mags[q]) for q in first), first
    assert max(whole.values()) < 1e-7


@needs_rkmk
@pytest.mark.parametrize("name", VEHICLES)
def test_every_vehicle_open_loop_converges_at_the_rk4_rate(name):
    """The paper's convergence argument for each shipped vehicle (same start, thrusts, force,
    torque and wind; joint torques from :func:`C.arm_forcing` at 6-8.5 Hz, duration and joint
    accelerations from ``VEHICLE_RUN``):

    * at dt = 1 ms MuJoCo's RK4 and ours agree below the paper's bounds (1e-8 m, 1e-8 rad);
    * halving dt from 2 to 1 ms shrinks the gap ~16x (geometric mean within 12-21, each quantity
      within 10-26 or at the round-off floor), and each integrator's own error against a 125 us
      reference ~16x (12-24): integration error of two fourth-order schemes, not model error,
      which would stay;
    * from 1 to 0.5 ms each quantity shrinks ~16x again (> 10) or is within 3x the floor;
    * the two are closer to each other than either is to the reference. (With a heavy, fast arm the
      gap is ~1e-3 of the own errors, as the paper vehicle's; the bare quadrotor's and the light
      hook's small errors are largely how the quaternion is advanced, the one place where MuJoCo's
      RK4 (Munthe-Kaas) and ours differ, so there the gap is 0.15-0.6 of them: a difference of
      two integrators that shrinks with them.)"""
    out, ref = vehicle_runs(name)
    pl = vehicle_plant(name, DTS[0])
    nj = pl.n_joints
    gaps = {dt: C.max_difference(*out[dt], nj) for dt in DTS}
    _, _, floor = vehicle_floor(name)
    keys = ("p", "v", "att", "w") + (("th", "thd") if nj else ())
    own = {dt: (C.max_difference(out[dt][0], ref, nj), C.max_difference(out[dt][1], ref, nj)) for dt in DTS}
    traj = out[DTS[1]][1]
    thd = L.x_thd(nj)
    print(
        f"\n(d) {name} ({nj} joints, forcing {C.arm_forcing(pl.par, VEHICLE_RUN[name][1])}): max |theta_dot|"
        f" {np.abs(traj[:, thd : thd + nj]).max(initial=0.0):.1f} rad/s,"
        f" max |omega| {np.linalg.norm(traj[:, L.X_W : L.X_W + 3], axis=1).max():.2f} rad/s"
    )
    for dt in DTS:
        print(f"    dt {dt * 1e3:.1f} ms  MuJoCo vs ours: {fmt(gaps[dt])}")
        print(f"    dt {dt * 1e3:.1f} ms  own error: MuJoCo {fmt(own[dt][0])}; ours {fmt(own[dt][1])}")
    print(f"    round-off floor: {fmt(floor)}")
    g = gaps[0.001]
    assert g["p"] < 1e-8 and g["att"] < 1e-8 and g["v"] < 1e-7 and g["w"] < 1e-7
    assert g["th"] < 1e-6 and g["thd"] < 1e-5 and g["f"] < 1e-8
    # quantities resolved at 2 ms (above 3x the floor) must shrink at the RK4 rate
    resolved = [k for k in keys if gaps[0.001][k] > 3.0 * floor[k]]
    assert {"p", "att"} <= set(resolved), resolved  # position and attitude at least
    ratio = {k: gaps[0.002][k] / gaps[0.001][k] for k in resolved}
    print(f"    gap ratio 2->1 ms (resolved): {fmt(ratio)}")
    geo = float(np.exp(np.mean(np.log(list(ratio.values())))))
    assert 12.0 < geo < 21.0
    assert all(10.0 < r < 26.0 for r in ratio.values())
    for k in keys:
        assert gaps[0.001][k] / gaps[0.0005][k] > 10.0 or gaps[0.0005][k] < 3.0 * floor[k], k
    for side in (0, 1):
        r = {k: own[0.002][side][k] / own[0.001][side][k] for k in keys}
        print(f"    own-error ratio 2->1 ms ({'MuJoCo' if side == 0 else 'ours'}): {fmt(r)}")
        assert all(12.0 < v < 24.0 for v in r.values())
    for dt in DTS:
        for k in keys:
            assert gaps[dt][k] < min(own[dt][0][k], own[dt][1][k]) or gaps[dt][k] < 3.0 * floor[k], (dt, k)


OFFSET_LOAD = ("load.offset=[0.015, 0.03, -0.02]", "load.mass=0.4")


@pytest.mark.parametrize("vehicle", ["paper", "hexa-3dof"])
def test_a_load_held_off_the_end_effector_matches_mujoco(vehicle):
    """A load whose CoM sits ``load.offset`` from the end effector (tip link's frame): MuJoCo's
    body placed at that point (mujoco/vehicle_model.py) and our point mass at the chain's load
    point (model/chain.py ``C_LOAD_POINT``) give the same derivative at 200 random states to
    1e-10 relative; the offset moves the derivative far above that (so the test sees it)."""
    from aeromanip.vehicle.catalog import load_vehicle_config

    over = [*OFFSET_LOAD, "rotors.time_constant=0.02"]
    cfg = load_config(overrides=over) if vehicle == "paper" else load_vehicle_config(vehicle, overrides=over)
    pl = MujocoPlant(cfg, load_attached=True)
    centred = MujocoPlant(dataclasses.replace(cfg, load=dataclasses.replace(cfg.load, offset=(0.0, 0.0, 0.0))),
                          load_attached=True)
    par = pl.par
    rng = np.random.default_rng(29)
    ws = np.zeros(WS_FULL)
    dx = np.zeros(pl.nx)
    worst = dict.fromkeys(("v_dot", "omega_dot", "theta_ddot", "f_dot"), 0.0)
    moved = 0.0
    for _ in range(200):
        x = C.random_state(rng, par)
        f, tau, dist = C.random_inputs(rng, par)
        dx_mj = pl.accelerations(x, f, tau, dist)
        full_derivative(x, f, tau, dist, par, dx, ws)
        for k, v in C.block_errors(dx_mj, dx, pl.n_joints).items():
            worst[k] = max(worst[k], v)
        moved = max(moved, np.abs(centred.accelerations(x, f, tau, dist) - dx_mj).max())
    print(f"\n(e) {vehicle} with an offset load: max relative error {fmt(worst)}; the offset moves it by {moved:.2e}")
    assert max(worst.values()) < 1e-10
    assert moved > 1e-3
