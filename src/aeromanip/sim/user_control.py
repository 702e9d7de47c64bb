"""Controllers of one's own in the closed loop: prepare an instant, apply a command, drive.

At every attitude instant ``k`` (the steps where the built-in attitude law would run) a
controller of one's own replaces the attitude law (``loop.EXT_ATTITUDE``); the built-in
position loop and arm law still run, so their outputs are part of what it sees::

    k0 = prepare(k, ...)          # sense (events, position loop, arm law, measurement), fill ci
    ... the controller reads work's y and ci, writes the command cmd (control/protocol.py) ...
    k = conclude(..., k, n)       # apply cmd (allocation or the built-in attitude law), advance

:func:`drive` runs this loop inside numba with a user's ``@numba.njit`` law passed as a
first-class function (numba compiles ``drive`` once per law, in memory: a cached entry cannot
key on a function argument, see sim/plants.py); :func:`drive_batch` runs many such runs in a
``prange`` over the rows of :class:`aeromanip.sim.batch.BatchInputs`. The Python controller loop
(``aeromanip.simulator``) calls :func:`prepare` and :func:`conclude` around the Python call.

A law's signature::

    law(t, y, ci, mpar, upar, ust, cmd) -> None

``t``: time, s; ``y``: the measurement (model/layout.py STATE, noise on); ``ci``: the reference
and model at the measurement (control/protocol.py CONTROL_INPUT); ``mpar``: the controller's
parameter vector (model/layout.py PARAMS; the load joins it at the grasp if it is known);
``upar``: the law's own parameters (float64 array, e.g. gains), ``ust``: its own state (float64
array, zeroed at the start of a run, kept between calls); ``cmd``: the command to write
(control/protocol.py COMMAND; it holds the previous command on entry, zeros at the start).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from aeromanip._jit import block
from aeromanip.control.arm_control import joint_reference
from aeromanip.control.controller import CW_ALLOC, attitude_update, load_mass_estimate, rotational_model
from aeromanip.control.layout import C_DT_ATT, C_USE_QUAT_FILTER, N_REF, S_FTOT, S_GRIPPER, S_QD, S_QD_RAW
from aeromanip.control.protocol import COMMAND, CONTROL_INPUT, LEVEL_ATTITUDE, LEVEL_THRUSTS, LEVEL_WRENCH
from aeromanip.control.references import position_reference
from aeromanip.model.layout import P_M_HEXA, P_N_ROT, n_joints
from aeromanip.model.paper_plant import arm_mass
from aeromanip.model.rotors import allocate
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import METRICS
from aeromanip.sim.loop import (
    EXT_ATTITUDE,
    N_TMP,
    N_WRENCH,
    SV_DT,
    SV_N_STEPS,
    W_F_CMD,
    W_TAU_J,
    W_TMP,
    W_WRENCH,
    W_Y,
    log_width,
    record_command,
    start,
    work_size,
)
from aeromanip.sim.plants import PLANTS
from aeromanip.sim.stepping import advance, sense

__all__ = ["EXT_USER", "conclude", "control_period_steps", "drive", "drive_batch", "prepare", "run_batch"]

EXT_USER = EXT_ATTITUDE  # what a controller of one's own replaces: the attitude law and allocation

CI_POSITION = CONTROL_INPUT.offset("position")
CI_Q_D = CONTROL_INPUT.offset("q_d")
CI_F_TOT = CONTROL_INPUT.offset("f_tot")
CI_MASS = CONTROL_INPUT.offset("mass")
CI_INERTIA = CONTROL_INPUT.offset("inertia")
CI_INERTIA_DOT = CONTROL_INPUT.offset("inertia_dot")
CI_ARM_TORQUE = CONTROL_INPUT.offset("arm_torque")
CI_THETA = CONTROL_INPUT.offset("theta")
CI_THETA_DOT = CONTROL_INPUT.offset("theta_dot")
CI_THETA_DDOT = CONTROL_INPUT.offset("theta_ddot")
CI_GRIPPER = CONTROL_INPUT.offset("gripper")
CI_LOAD_EST = CONTROL_INPUT.offset("load_mass_estimate")
N_CI = CONTROL_INPUT.size()

CMD_LEVEL = COMMAND.offset("level")
CMD_THRUST = COMMAND.offset("thrust")
CMD_FORCE = COMMAND.offset("force")
CMD_TORQUE = COMMAND.offset("torque")
CMD_Q_D = COMMAND.offset("q_d")
CMD_F_TOT = COMMAND.offset("f_tot")
CMD_ARM = COMMAND.offset("arm")
CMD_JOINT_TORQUE = COMMAND.offset("joint_torque")
CMD_Q_TRACK = COMMAND.offset("q_track")
N_CMD = COMMAND.size()


def control_period_steps(cpar: np.ndarray, sv: np.ndarray) -> int:
    """Physics steps per attitude period (as loop.control_periods rounds it)."""
    return max(1, int(round(cpar[C_DT_ATT] / sv[SV_DT])))


@block
def prepare(
    k: int,
    x: np.ndarray,
    par: np.ndarray,
    mpar: np.ndarray,
    cpar: np.ndarray,
    cst: np.ndarray,
    sv: np.ndarray,
    ref_t: np.ndarray,
    ref_wp: np.ndarray,
    arm_t: np.ndarray,
    arm_wp: np.ndarray,
    metrics: np.ndarray,
    work: np.ndarray,
    ci: np.ndarray,
) -> bool:
    """Step ``k`` up to the controller of one's own: :func:`aeromanip.sim.stepping.sense` with
    the attitude law left out (events, position loop, arm law, the measurement in ``work``), then
    ``ci`` (CONTROL_INPUT) at that measurement: the reference at ``t = k dt``, the position
    loop's q_d^o and f_tot, the controller's model (mass, J_tot, J_dot, tau_arm) and the arm's
    joint reference, the gripper's report and the adaptive law's load estimate. Returns True at
    the step the gripper closes."""
    grasp_now = sense(k, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, metrics, work, EXT_USER)
    nx = x.shape[0]
    nj = n_joints(mpar)
    t = k * sv[SV_DT]
    position_reference(t, ref_t, ref_wp, ci[CI_POSITION : CI_POSITION + N_REF])
    for i in range(4):
        ci[CI_Q_D + i] = cst[S_QD_RAW + i]
    ci[CI_F_TOT] = cst[S_FTOT]
    ci[CI_MASS] = mpar[P_M_HEXA] + arm_mass(mpar)
    J, Jdot, tau_arm = rotational_model(work[W_Y : W_Y + nx], mpar, work[W_TMP : W_TMP + N_TMP])
    for r in range(3):
        for c in range(3):
            ci[CI_INERTIA + 3 * r + c] = J[r][c]
            ci[CI_INERTIA_DOT + 3 * r + c] = Jdot[r][c]
        ci[CI_ARM_TORQUE + r] = tau_arm[r]
    for j in range(nj):
        th, thd, thdd = joint_reference(t, arm_t, arm_wp, j)
        ci[CI_THETA + j] = th
        ci[CI_THETA_DOT + j] = thd
        ci[CI_THETA_DDOT + j] = thdd
    # the gripper's report as sense() gave it to the built-in arm law (sim/loop.py), and what the
    # adaptive law has learned from it
    ci[CI_GRIPPER] = cst[S_GRIPPER]
    ci[CI_LOAD_EST] = load_mass_estimate(cpar, cst)
    return grasp_now


@block
def apply_command(
    cmd: np.ndarray, nx: int, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, metrics: np.ndarray,
    work: np.ndarray,
) -> None:
    """Put the command ``cmd`` (COMMAND) into effect: rotor thrusts as they are, a wrench through
    the built-in allocation, an attitude through the built-in attitude law (its ``cst`` holds
    the command as the position loop's output); joint torques if given; then book the command
    as the built-in law does (loop.record_command). For levels 0 and 1 the log's desired
    attitude (the Eq. 39 filter's slot) gets ``q_track``, or q_d^o when that is zero."""
    n = int(mpar[P_N_ROT])
    nj = n_joints(mpar)
    level = int(cmd[CMD_LEVEL])
    f_cmd = work[W_F_CMD : W_F_CMD + n]
    wrench = work[W_WRENCH : W_WRENCH + N_WRENCH]
    tmp = work[W_TMP : W_TMP + N_TMP]
    flags = 0
    if level == LEVEL_ATTITUDE:
        for i in range(4):
            cst[S_QD_RAW + i] = cmd[CMD_Q_D + i]
        cst[S_FTOT] = cmd[CMD_F_TOT]
        flags = attitude_update(work[W_Y : W_Y + nx], mpar, cpar, cst, wrench, f_cmd, tmp)
    else:
        if level == LEVEL_WRENCH:
            for i in range(3):
                wrench[i] = cmd[CMD_FORCE + i]
                wrench[3 + i] = cmd[CMD_TORQUE + i]
            flags = allocate(wrench, mpar, f_cmd, tmp[CW_ALLOC:])
        elif level == LEVEL_THRUSTS:
            for i in range(n):
                f_cmd[i] = cmd[CMD_THRUST + i]
        else:  # not a level: no thrust (the run falls and is reported as diverged)
            for i in range(n):
                f_cmd[i] = np.nan
        if cpar[C_USE_QUAT_FILTER] != 0.0:
            nq = 0.0
            for i in range(4):
                nq += cmd[CMD_Q_TRACK + i] * cmd[CMD_Q_TRACK + i]
            for i in range(4):
                cst[S_QD + i] = cmd[CMD_Q_TRACK + i] if nq > 0.0 else cst[S_QD_RAW + i]
    if cmd[CMD_ARM] != 0.0:
        for j in range(nj):
            work[W_TAU_J + j] = cmd[CMD_JOINT_TORQUE + j]
    record_command(float(flags), metrics, work, n)


@block
def conclude(
    cmd: np.ndarray,
    plant: int,
    x: np.ndarray,
    par: np.ndarray,
    mpar: np.ndarray,
    cpar: np.ndarray,
    cst: np.ndarray,
    sv: np.ndarray,
    ref_t: np.ndarray,
    ref_wp: np.ndarray,
    arm_t: np.ndarray,
    arm_wp: np.ndarray,
    dist: np.ndarray,
    log: np.ndarray,
    metrics: np.ndarray,
    work: np.ndarray,
    kbuf: np.ndarray,
    k0: int,
    n_steps: int,
) -> int:
    """:func:`apply_command` at the prepared step ``k0``, then
    ``advance(..., k0, n_steps, EXT_USER, True)``; returns the next step to run."""
    apply_command(cmd, x.shape[0], mpar, cpar, cst, metrics, work)
    return advance(plant, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf,
                   k0, n_steps, EXT_USER, True)


@njit(cache=False)
def drive(
    law, plant, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf, ci, cmd,
    upar, ust, k0, n_steps, period,
):
    """Run the steps ``k0 .. k0 + n_steps - 1`` (fewer at the end of the run) with the compiled
    ``law`` (module docstring) at every attitude instant (each ``period`` steps); returns the
    next step to run (``n_total + 1`` once the run is over). Arguments as
    :func:`aeromanip.sim.loop.simulate`, plus ``ci`` (N_CI), ``cmd`` (N_CMD), ``upar``, ``ust``."""
    n_total = int(sv[SV_N_STEPS])
    end = min(k0 + n_steps, n_total + 1)
    k = k0
    while k < end:
        nxt = (k // period + 1) * period
        n = min(nxt, end) - k
        if k % period == 0:
            prepare(k, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, metrics, work, ci)
            law(k * sv[SV_DT], work[W_Y : W_Y + x.shape[0]], ci, mpar, upar, ust, cmd)
            k = conclude(cmd, plant, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
                         work, kbuf, k, n)
        else:
            k = advance(plant, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work,
                        kbuf, k, n, EXT_USER, False)
    return k


@njit(cache=False, parallel=True)
def drive_batch(law, plant, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF,
                CI, CMD, UPAR, UST):
    """Whole runs of ``law``, one per row (as sim/batch.py ``simulate_batch``), in a ``prange``;
    each row starts from its ``X``, ``CST``, ``UST`` (modified in place)."""
    for i in prange(X.shape[0]):
        period = max(1, int(round(CPAR[i][C_DT_ATT] / SV[i][SV_DT])))
        start(X[i], SV[i], DIST[i], METRICS[i], WORK[i])
        drive(law, plant, X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i], ARM_WP[i],
              DIST[i], LOG[i], METRICS[i], WORK[i], KBUF[i], CI[i], CMD[i], UPAR[i], UST[i], 0,
              int(SV[i][SV_N_STEPS]) + 1, period)


def run_batch(inputs, law, params=(), state_size: int = 0, plant: str = "paper", log_rows: int = 0):
    """Run the batch ``inputs`` (:func:`aeromanip.sim.batch.stack` of ``RunInputs.batch_row()``)
    with the compiled ``law`` on every run, in parallel; ``params``: the law's ``upar`` (shared
    by every run, or one row per run), ``state_size``: the length of its ``ust``. Returns
    ``(metrics, log)`` as :func:`aeromanip.sim.batch.run_inputs` does."""
    n_runs, nx = inputs.X.shape
    n = int(inputs.PAR[0, P_N_ROT])
    p = np.atleast_2d(np.asarray(params, dtype=float))  # () -> shape (1, 0)
    if p.shape[0] not in (1, n_runs):
        raise ValueError(f"run_batch: params has {p.shape[0]} rows for {n_runs} runs")
    upar = np.ascontiguousarray(np.broadcast_to(p, (n_runs, p.shape[1])))
    metrics = METRICS.zeros(n_runs)
    log = np.full((n_runs, log_rows, log_width(nx, n)), np.nan)
    kb = make_rk4_buffer(nx)
    drive_batch(
        law, PLANTS[plant], inputs.X.copy(), inputs.PAR.copy(), inputs.MPAR.copy(), inputs.CPAR, inputs.CST.copy(),
        inputs.SV, inputs.REF_T, inputs.REF_WP, inputs.ARM_T, inputs.ARM_WP, inputs.DIST.copy(), log, metrics,
        np.zeros((n_runs, work_size(n, nx))), np.zeros((n_runs,) + kb.shape), np.zeros((n_runs, N_CI)),
        np.zeros((n_runs, N_CMD)), upar, np.zeros((n_runs, int(state_size))),
    )
    return metrics, log
