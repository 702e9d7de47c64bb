"""The compiled environment step: one control period of one env, and of N envs in parallel.

An env is one closed loop of :mod:`aeromanip.sim.loop` driven by :mod:`aeromanip.sim.stepping`:
the agent's action replaces the position loop (attitude-level action: collective thrust and
desired attitude, tracked by the built-in attitude law, ``EXT_POSITION``) or the position and
attitude loops (rotor-level action: the rotor thrust commands, ``EXT_POSITION | EXT_ATTITUDE``);
the built-in arm law tracks the scenario's joint waypoints in both. One env step is::

    write the action into cst (q_d^o, f_tot) or work (f_cmd)
    events, built-in loops of step k (they see this action)     (stepping.sense less its y)
    advance(k, period)          record, RK4, wind, divergence ... up to k + period
    measure(k + period)         the observation: what the sensors give at the next instant
    reward on the true state

so the step math is the compiled loop's own. ``stepping.sense`` also writes the measurement
``y`` for a caller's controller; the env's agent reads the observation of the previous step
instead, and no built-in loop reads ``y`` without measuring it first, so the env skips that
draw (one of about seven sensor draws per 10-step period; the numbers are the same).
:func:`env_step_batch` runs :func:`env_step` over the rows of stacked arrays with ``prange``: a
row gives the same numbers alone or in a batch (the noise comes from counter-based streams keyed
by each env's seed).

Each env carries a small float vector ``est`` (the ``E_*`` slots below): its step counter, its
fixed choices (task, action kind, period, the hover action) and scratch for the reference and
the measurement.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from aeromanip._jit import entry, kernel
from aeromanip.control.layout import N_REF, R_POSITION, R_VELOCITY, S_FTOT, S_QD_RAW
from aeromanip.control.references import position_reference
from aeromanip.model.layout import MAX_ROTORS, P_F_MAX, P_F_MIN, P_N_ROT, X_P, X_Q, X_TH, X_V, X_W, n_joints
from aeromanip.quat import tilt_angle
from aeromanip.sim.loop import (
    EXT_ATTITUDE,
    EXT_POSITION,
    M_GRASPED,
    M_STATUS,
    STATUS_OK,
    SV_DT,
    SV_N_STEPS,
    SV_OBJECT,
    W_F_CMD,
    end_effector_world,
    measure,
    record_command,
    start,
    tick_controllers,
    tick_events,
)
from aeromanip.sim.stepping import advance

TASK_HOVER = 0
TASK_GRAB = 1
ACTION_ATTITUDE = 0  # [f_tot, roll, pitch, yaw] normalised to [-1, 1]
ACTION_ROTOR = 1  # one normalised thrust per rotor in [-1, 1]

# reward terms (documented in aeromanip.envs.__init__)
# The penalties saturate so that a step that is alive always earns more than 0 (at least
# 1 - 0.5 - 0.25 - 0.2 = 0.05): ending the episode early (CRASH) never pays, whatever the error.
ALIVE = 1.0  # per step while the run is fine
W_POS = 0.5  # per m of position error (hover) or end-effector distance (grab) ...
E_SAT = 1.0  # m: ... up to this error
W_TILT = 0.5  # per rad of tilt ...
TILT_SAT = 0.5  # rad: ... up to this tilt (29 deg)
W_EFFORT = 0.05  # per unit of mean squared action offset from the hover action (at most 4)
GRASP_BONUS = 10.0  # once, at the step the gripper closes (grab)
CRASH = -10.0  # the reward of the step that diverges (the state may be non-finite there)

# the env vector est
E_K = 0  # next physics step index
E_PERIOD = 1  # physics steps per env step
E_TASK = 2
E_ACTION = 3
E_WEIGHT = 4  # N: the collective thrust of a = 0 (the vehicle's weight, arm included)
E_TILT_MAX = 5  # rad: the roll/pitch of |a| = 1
E_GRASPED = 6  # 1 once the grasp was rewarded
E_DURATION = 7  # s: the scenario's duration
E_A_HOVER = 8  # MAX_ROTORS: the action that holds hover (zeros for the attitude action)
E_REF = E_A_HOVER + MAX_ROTORS  # N_REF: the position reference at the observation's time
E_Y = E_REF + N_REF  # the measurement at the observation's time (room for any state)
OUT_REWARD = 0
OUT_TERMINATED = 1
OUT_TRUNCATED = 2
N_OUT = 3


def est_size(nx: int) -> int:
    """Length of ``est`` for a state of ``nx`` entries."""
    return E_Y + nx


def obs_size(task: int, nj: int) -> int:
    """Observation length: 13 + 2 n_joints for hover, 5 more for grab."""
    return 13 + 2 * nj + (5 if task == TASK_GRAB else 0)


def action_size(action: int, n_rot: int) -> int:
    return 4 if action == ACTION_ATTITUDE else n_rot


@kernel
def _clip1(a: float) -> float:
    return min(1.0, max(-1.0, a))


@kernel
def _apply_action(a: np.ndarray, par: np.ndarray, cst: np.ndarray, work: np.ndarray, est: np.ndarray) -> int:
    """Write the action where the loop reads it; returns the ``ext`` bits of the loops it replaces."""
    if int(est[E_ACTION]) == ACTION_ATTITUDE:
        cst[S_FTOT] = est[E_WEIGHT] * (1.0 + _clip1(a[0]))
        # q_d^o from roll, pitch, yaw (Z-Y-X), [eta, eps]
        hr = 0.5 * _clip1(a[1]) * est[E_TILT_MAX]
        hp = 0.5 * _clip1(a[2]) * est[E_TILT_MAX]
        hy = 0.5 * _clip1(a[3]) * math.pi
        cr, sr = math.cos(hr), math.sin(hr)
        cp, sp = math.cos(hp), math.sin(hp)
        cy, sy = math.cos(hy), math.sin(hy)
        cst[S_QD_RAW] = cr * cp * cy + sr * sp * sy
        cst[S_QD_RAW + 1] = sr * cp * cy - cr * sp * sy
        cst[S_QD_RAW + 2] = cr * sp * cy + sr * cp * sy
        cst[S_QD_RAW + 3] = cr * cp * sy - sr * sp * cy
        return EXT_POSITION
    n = int(par[P_N_ROT])
    lo = par[P_F_MIN]
    hi = par[P_F_MAX]
    for i in range(n):
        work[W_F_CMD + i] = lo + 0.5 * (_clip1(a[i]) + 1.0) * (hi - lo)
    return EXT_POSITION | EXT_ATTITUDE


@kernel
def _effort(a: np.ndarray, est: np.ndarray) -> float:
    s = 0.0
    for i in range(a.shape[0]):
        d = _clip1(a[i]) - est[E_A_HOVER + i]
        s += d * d
    return s / a.shape[0]


@kernel
def observe(k: int, x: np.ndarray, mpar: np.ndarray, sv: np.ndarray, ref_t: np.ndarray, ref_wp: np.ndarray,
            metrics: np.ndarray, est: np.ndarray, obs: np.ndarray) -> None:
    """The observation at step ``k`` from the measurement (sensor noise of step ``k``, the same
    numbers the built-in loops see there): p - p_ref, v - v_ref (world, m, m/s), q [eta, eps],
    omega (body, rad/s), theta (rad), theta_dot (rad/s); grab adds the end effector minus the
    object (world, m, from the measured pose), grasped (0/1) and t / duration. Non-finite
    entries (a run that blew up) read 0."""
    nx = x.shape[0]
    nj = n_joints(mpar)
    y = est[E_Y : E_Y + nx]
    ref = est[E_REF : E_REF + N_REF]
    measure(x, y, sv, k, nj)
    t = k * sv[SV_DT]
    position_reference(t, ref_t, ref_wp, ref)
    for i in range(3):
        obs[i] = y[X_P + i] - ref[R_POSITION + i]
        obs[3 + i] = y[X_V + i] - ref[R_VELOCITY + i]
    for i in range(4):
        obs[6 + i] = y[X_Q + i]
    for i in range(3):
        obs[10 + i] = y[X_W + i]
    for i in range(2 * nj):
        obs[13 + i] = y[X_TH + i]
    if int(est[E_TASK]) == TASK_GRAB:
        c = 13 + 2 * nj
        ee = end_effector_world(y, mpar)
        for i in range(3):
            obs[c + i] = ee[i] - sv[SV_OBJECT + i]
        obs[c + 3] = metrics[M_GRASPED]
        obs[c + 4] = t / est[E_DURATION]
    for i in range(obs.shape[0]):
        if not math.isfinite(obs[i]):
            obs[i] = 0.0


@entry
def env_reset(x: np.ndarray, mpar: np.ndarray, sv: np.ndarray, ref_t: np.ndarray, ref_wp: np.ndarray,
              dist: np.ndarray, metrics: np.ndarray, work: np.ndarray, est: np.ndarray, obs: np.ndarray) -> None:
    """Start a run (``x``, ``par``, ``mpar``, ``cst``, ``dist`` fresh copies; the seed in ``sv``)
    and write the first observation."""
    start(x, sv, dist, metrics, work)
    est[E_K] = 0.0
    est[E_GRASPED] = 0.0
    observe(0, x, mpar, sv, ref_t, ref_wp, metrics, est, obs)


@entry
def env_step(
    plant: int, a: np.ndarray, x: np.ndarray, par: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray,
    sv: np.ndarray, ref_t: np.ndarray, ref_wp: np.ndarray, arm_t: np.ndarray, arm_wp: np.ndarray, dist: np.ndarray,
    log: np.ndarray, metrics: np.ndarray, work: np.ndarray, kbuf: np.ndarray, est: np.ndarray, obs: np.ndarray,
    out: np.ndarray,
) -> None:
    """One env step of one control period: the action ``a`` held, the observation at the next
    instant in ``obs``, ``out`` = [reward, terminated, truncated]. ``log``: a (0, w) array."""
    k = int(est[E_K])
    n_total = int(sv[SV_N_STEPS])
    ext = _apply_action(a, par, cst, work, est)
    # stepping.sense without its measurement y for a caller's controller (see the module docstring)
    tick_events(k, x, par, mpar, cpar, cst, sv, metrics)
    tick_controllers(k, x, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, metrics, work, int(par[P_N_ROT]),
                     n_joints(par), ext)
    if ext & EXT_ATTITUDE:
        record_command(0.0, metrics, work, int(par[P_N_ROT]))  # the agent's command, unsaturated
    k_next = advance(plant, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf,
                     k, int(est[E_PERIOD]), ext, True)
    k_obs = min(k_next, n_total)
    est[E_K] = k_obs
    observe(k_obs, x, mpar, sv, ref_t, ref_wp, metrics, est, obs)
    if metrics[M_STATUS] != STATUS_OK:
        out[OUT_REWARD] = CRASH
        out[OUT_TERMINATED] = 1.0
        out[OUT_TRUNCATED] = 0.0
        return
    if int(est[E_TASK]) == TASK_GRAB:
        ee = end_effector_world(x, par)
        e2 = 0.0
        for i in range(3):
            e2 += (ee[i] - sv[SV_OBJECT + i]) ** 2
    else:
        ref = est[E_REF : E_REF + N_REF]
        e2 = 0.0
        for i in range(3):
            e2 += (x[X_P + i] - ref[R_POSITION + i]) ** 2
    tilt = tilt_angle((x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3]))
    r = ALIVE - W_POS * min(math.sqrt(e2), E_SAT) - W_TILT * min(tilt, TILT_SAT) - W_EFFORT * _effort(a, est)
    if metrics[M_GRASPED] != 0.0 and est[E_GRASPED] == 0.0:
        est[E_GRASPED] = 1.0
        r += GRASP_BONUS
    out[OUT_REWARD] = r
    out[OUT_TERMINATED] = 0.0
    out[OUT_TRUNCATED] = 1.0 if k_next >= n_total else 0.0


@njit(parallel=True, cache=True)
def env_step_batch(plant, A, ACTIVE, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, log, METRICS,
                   WORK, KBUF, EST, OBS, OUT):
    """:func:`env_step` on every row ``i`` with ``ACTIVE[i]`` (the others were just reset), in parallel."""
    for i in prange(X.shape[0]):
        if ACTIVE[i]:
            env_step(plant, A[i], X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i],
                     ARM_WP[i], DIST[i], log, METRICS[i], WORK[i], KBUF[i], EST[i], OBS[i], OUT[i])
