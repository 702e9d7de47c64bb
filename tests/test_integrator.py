"""Fixed-step RK4 (sim/integrator.py): the classical scheme, its order, and the unit quaternion."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import layout as L
from aeromanip.model.paper_plant import N_DIST
from aeromanip.model.params import euler_to_quat
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step, rollout_constant, rollout_open_loop
from helpers import NO_DRAG, PLANT, deriv, make_state, par_of, simulate, world_momentum

X_THD, X_F = L.x_thd(2), L.x_rotor(2)  # the paper vehicle: 2 joints, then the rotors

F_CMD = np.array([5.0, 7.0, 6.0, 8.0, 4.0, 6.5])  # N, inside [0, 12.1]: no clipping kink
TAU_J = np.array([0.1, -0.05])  # N m, well inside the 4 N m limit


def smooth_state() -> np.ndarray:
    """Tumbling (|omega| ~ 1.4 rad/s), arm swinging near hanging under gravity and constant
    joint torques (joint rates stay below ~5 rad/s over 1 s), thrust lag active (each rotor
    starts 1 N away from its command)."""
    x = make_state(q=euler_to_quat(0.3, -0.2, 0.5), w=(1.0, -0.8, 0.6), theta=(-1.2, 0.3), thd=(0.5, -0.5), f=0.0)
    x[X_F :] = F_CMD + np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    return x


def test_rk4_step_is_the_classical_scheme():
    """One compiled step equals the textbook RK4 combination of four plant evaluations, followed
    by renormalising the quaternion (the only post-processing with rotor lag on)."""
    par = par_of()
    x0 = smooth_state()
    dt = 0.01
    f = lambda x: deriv(x, F_CMD, TAU_J, par)  # noqa: E731
    k1 = f(x0)
    k2 = f(x0 + dt / 2 * k1)
    k3 = f(x0 + dt / 2 * k2)
    k4 = f(x0 + dt * k3)
    expected = x0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    expected[L.X_Q : L.X_Q + 4] /= np.linalg.norm(expected[L.X_Q : L.X_Q + 4])
    x = x0.copy()
    rk4_step(PLANT, x, F_CMD, TAU_J, np.zeros(N_DIST), par, dt, make_rk4_buffer(x.size))
    np.testing.assert_allclose(x, expected, rtol=1e-14, atol=1e-14)
    # rollout_constant is n such steps
    y = x0.copy()
    kbuf = make_rk4_buffer(y.size)
    for _ in range(5):
        rk4_step(PLANT, y, F_CMD, TAU_J, np.zeros(N_DIST), par, dt, kbuf)
    np.testing.assert_array_equal(simulate(x0, F_CMD, TAU_J, par, dt, 5), y)


def test_rk4_convergence_order_is_four():
    """1 s of the smooth open-loop run at dt = 10, 5, 2.5, 1.25 ms against dt = 1.25/16 ms. Global
    error ~ C dt^4 gives ratios of ~16 between halvings; the reference's own error is 16^4 times
    below the finest run's (which is ~2e-9, far above rounding). Observed orders must lie in
    [3.7, 4.3] (a first- or second-order slip, e.g. a wrong stage weight, gives 1-2)."""
    par = par_of()
    x0 = smooth_state()
    dts = [0.01, 0.005, 0.0025, 0.00125]

    def run(dt):
        return simulate(x0, F_CMD, TAU_J, par, dt, int(round(1.0 / dt)))

    ref = run(dts[-1] / 16)
    errors = np.array([np.max(np.abs(run(dt) - ref)) for dt in dts])
    assert errors[-1] > 1e-11  # well above rounding, so the ratios measure truncation
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all((orders > 3.7) & (orders < 4.3)), (errors, orders)


def test_quaternion_stays_unit_over_a_million_steps():
    """10^6 compiled steps (1000 s at 1 ms) of torque-free tumbling with the arm still: the
    per-step renormalisation keeps |q| = 1 to rounding (|norm - 1| < 1e-12), the state stays
    finite, and the world angular momentum is still conserved (RK4 drift ~1e-12 relative per
    second here, so 1e-7 over 1000 s)."""
    par = par_of("environment.gravity=0", *NO_DRAG)
    x0 = make_state(q=euler_to_quat(0.4, -0.3, 1.1), w=(2.0, -1.5, 3.0), theta=(0.4, -0.9), f=0.0)
    x = x0.copy()
    kbuf = make_rk4_buffer(x.size)
    zeros = np.zeros(6)
    for _ in range(10):  # 10 x 10^5 steps, checking the norm along the way
        rollout_constant(PLANT, x, zeros, np.zeros(2), np.zeros(N_DIST), par, 1e-3, 100_000, kbuf)
        assert np.all(np.isfinite(x))
        assert abs(np.linalg.norm(x[L.X_Q : L.X_Q + 4]) - 1.0) < 1e-12
    L0 = world_momentum(x0, par)
    np.testing.assert_allclose(world_momentum(x, par), L0, rtol=0, atol=1e-7 * np.linalg.norm(L0))


def test_rollout_open_loop_records_the_trajectory():
    """rollout_open_loop (documented: traj[k] is the state before step k, traj[-1] the final
    state) must compile under the core's no-runtime (_nrt=False) rule and agree with rk4_step."""
    par = par_of()
    x0 = smooth_state()
    n = 20
    f_cmds = np.tile(F_CMD, (n, 1))
    f_cmds[n // 2 :] *= 1.1  # a step in the command half way
    tau_js = np.tile(TAU_J, (n, 1))
    traj = np.full((n + 1, x0.size), np.nan)
    x = x0.copy()
    rollout_open_loop(PLANT, x, f_cmds, tau_js, np.zeros(N_DIST), par, 1e-3, make_rk4_buffer(x.size), traj)
    y = x0.copy()
    kbuf = make_rk4_buffer(y.size)
    for k in range(n):
        np.testing.assert_array_equal(traj[k], y)
        rk4_step(PLANT, y, f_cmds[k], tau_js[k], np.zeros(N_DIST), par, 1e-3, kbuf)
    np.testing.assert_array_equal(traj[n], y)
    np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("dt", [1e-3, 4e-3])
def test_no_lag_step_sets_thrust_state_to_clipped_command(dt):
    par = par_of("rotors.time_constant=0")
    x = smooth_state()
    f_cmd = np.array([-3.0, 5.0, 20.0, 12.1, 0.0, 6.0])
    rk4_step(PLANT, x, f_cmd, TAU_J, np.zeros(N_DIST), par, dt, make_rk4_buffer(x.size))
    np.testing.assert_array_equal(x[X_F :], np.clip(f_cmd, 0.0, 12.1))


CACHE_SCRIPT = """
import numpy as np
from aeromanip.config.loader import load_config
from aeromanip.model.paper_plant import N_DIST, paper_derivative
from aeromanip.model.params import build_params, initial_state
from aeromanip.sim.integrator import make_rk4_buffer, rollout_constant
from aeromanip.sim.plants import PLANT_PAPER as plant
cfg = load_config()
par = build_params(cfg)
x = initial_state(cfg, par)
rollout_constant(plant, x, x[17:].copy(), np.zeros(2), np.zeros(N_DIST), par, 1e-3, 10, make_rk4_buffer(x.size))
print(repr(x[2]))
"""


def test_compiled_integrator_is_reused_from_the_disk_cache(tmp_path):
    """_jit.entry promises that a warm start does not recompile. Three fresh processes share
    an empty NUMBA_CACHE_DIR: the first compiles and writes the cache, the others must load it,
    so no new cache data file may appear after the first run (and every run must succeed). When
    the cache key holds a dispatcher (a compiled function passed as an argument), numba cannot
    match it across processes: every run recompiles and appends an entry, and after about ten
    entries a fresh process fails with ReferenceError while re-saving the index
    (numba issues #2956, #6264)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env.pop("NUMBA_DISABLE_JIT", None)
    counts, outputs = [], []
    for _ in range(3):
        proc = subprocess.run(
            [sys.executable, "-c", CACHE_SCRIPT], env=env, capture_output=True, text=True, timeout=300
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        outputs.append(proc.stdout.strip())
        counts.append(len(list(tmp_path.rglob("*.nbc"))))
    assert len(set(outputs)) == 1
    assert counts[0] > 0
    assert counts[1:] == [counts[0]] * 2, f"cache data files after each run: {counts}"
