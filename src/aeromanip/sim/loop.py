"""The compiled closed-loop simulation: plant at the physics rate, controllers at their rates.

One call runs a whole trajectory inside numba, without Python per step:

* the plant is integrated by RK4 every ``dt`` (rotor lag, thrust bounds, joint torque limits,
  drag inside the plant derivative);
* the position loop runs every ``n_pos`` steps and the attitude law, allocation and arm control
  every ``n_att`` steps, their outputs held in between (zero-order hold);
* the controllers see a measurement with sensor noise (position, velocity, attitude as a small
  random rotation, rate, joint angles and rates), drawn from counter-based streams (rng.py), so
  the same seed gives the same run bit for bit;
* wind is a constant plus first-order Gauss-Markov gusts per axis (exact discretisation);
* the grasp event: from the end of the reach motion for ``grasp_window`` seconds, the first step
  at which the end effector is within the tolerance of the object closes the gripper, once; the
  load then joins the plant (mass, CoM, inertia) and, if ``knows_load``, the controller's model;
* the release event (pick and place): at the scheduled step ``release_step``, if the gripper
  holds the load, it opens, once: the load leaves the plant and the controller's model (the
  reverse of the grasp); ``place_error`` is the end effector's distance to the place target at
  that step and ``placed`` says whether it is within ``place_tol``; the controller's
  :func:`~aeromanip.control.controller.load_mass_estimate` is recorded from the state it holds
  then (that of the last update before the release);
* every ``log_every`` steps a row of the log (``sim.layout.LOG_ROW``) is written;
* metrics are accumulated on the fly (``M_*``), so batch runs need no log at all;
* divergence (non-finite state, tilt beyond a limit, O_h leaving a box) stops the run with its
  cause and step.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from aeromanip._jit import block, entry, kernel, python_of
from aeromanip._parallel_compile import Job
from aeromanip.control.adaptive import adaptive_arm_torque
from aeromanip.control.controller import (
    SCOPE_ALL,
    SCOPE_COMMON,
    SCOPE_FIXED,
    arm_update,
    arm_update_common,
    arm_update_fixed,
    attitude_update,
    attitude_update_common,
    body_mass_estimate,
    link_moment_estimate,
    load_mass_estimate,
    load_offset_estimate,
    position_update,
)
from aeromanip.control.layout import (
    C_DT_ATT,
    C_DT_POS,
    C_KIND,
    C_USE_QUAT_FILTER,
    KIND_BACKSTEPPING_ADAPTIVE,
    KIND_BACKSTEPPING_FF,
    N_REF,
    R_POSITION,
    S_GRIPPER,
    S_QD,
    S_QD_RAW,
)
from aeromanip.control.references import position_reference
from aeromanip.model.chain import (
    C_PIVOT,
    C_TIP,
    C_TIP_OFFSET,
    CHAIN_HEAD,
    CHAIN_SIZE,
    CHAIN_STRIDE,
    CJ_ROT,
    CJ_ROT_K,
    CJ_ROT_K2,
    CJ_XYZ,
    chain_planar_axis,
    chain_planar_tip,
)
from aeromanip.model.layout import D_WIND, N_RIGID, P_CHAIN, P_M_LOAD, P_N_ROT, X_P, X_Q, X_TH, X_V, X_W, n_joints
from aeromanip.model.linalg import add, mat_from_array, matvec, vec3
from aeromanip.quat import quat_mul, quat_normalized, rotate, tilt_angle
from aeromanip.sim.integrator import rk4_step_full, rk4_step_paper, rk4_step_paper_planar
from aeromanip.sim.layout import LOG_ROW, METRICS, SENSOR_NOISE, SETTINGS, WORK
from aeromanip.sim.plants import PLANT_FULL, PLANT_PAPER
from aeromanip.sim.rng import normal, normal_pair_call, normal_pairs_into

MODE_POSITION = 0  # position loop computes thrust and q_d^o
MODE_ATTITUDE = 1  # q_d^o and collective thrust held as preset in the controller state

# loops a caller runs instead of the built-in ones (bits of ``ext`` in :func:`tick_controllers`)
EXT_POSITION = 1  # q_d^o and the collective thrust f_tot, held in the controller state
EXT_ATTITUDE = 2  # the rotor thrust commands (work's f_cmd), after the caller's own allocation
EXT_ARM = 4  # the joint torques (work's tau_j)
EXT_MEASURE = 8  # the measurement (work's y), filled by the caller for the step (the lane engine's, packed)

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_TILT = 2
STATUS_BOX = 3
STATUS_SCOPE = 4  # refused at the start: the compiled variant does not hold the run's law or arm
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "state became non-finite",
    STATUS_TILT: "tilt exceeded simulation.tilt_limit_deg",
    STATUS_BOX: "position left the box |p| <= simulation.box",
    STATUS_SCOPE: "internal: the compiled loop variant does not hold this controller or arm (see loop.simulate_entry)",
}

# ---- the arrays, declared in sim/layout.py: their index constants ----
SV_DT = SETTINGS.offset("dt")
SV_N_STEPS = SETTINGS.offset("n_steps")
SV_LOG_EVERY = SETTINGS.offset("log_every")
SV_MODE = SETTINGS.offset("mode")
SV_TILT_LIMIT = SETTINGS.offset("tilt_limit")
SV_BOX = SETTINGS.offset("box")
SV_OBJECT = SETTINGS.offset("object")
SV_OBJECT_ON = SETTINGS.offset("object_on")
SV_GRASP_TOL = SETTINGS.offset("grasp_tol")
SV_REACH_END = SETTINGS.offset("reach_end")
SV_GRASP_WINDOW = SETTINGS.offset("grasp_window")
SV_M_LOAD = SETTINGS.offset("m_load")
SV_KNOWS_LOAD = SETTINGS.offset("knows_load")
SV_NOISE = SETTINGS.offset("noise")
SV_WIND = SETTINGS.offset("wind")
SV_GUST_SIGMA = SETTINGS.offset("gust_sigma")
SV_GUST_TAU = SETTINGS.offset("gust_tau")
SV_SEED = SETTINGS.offset("seed")
SV_GUST_A = SETTINGS.offset("gust_a")
SV_GUST_B = SETTINGS.offset("gust_b")
SV_REACH_STEP = SETTINGS.offset("reach_step")
SV_GRASP_LAST_STEP = SETTINGS.offset("grasp_last_step")
SV_M_LOAD_BELIEF = SETTINGS.offset("m_load_belief")
SV_COS_TILT_LIMIT = SETTINGS.offset("cos_tilt_limit")
SV_PLACE_ON = SETTINGS.offset("place_on")
SV_PLACE_TARGET = SETTINGS.offset("place_target")
SV_PLACE_TOL = SETTINGS.offset("place_tol")
SV_RELEASE_STEP = SETTINGS.offset("release_step")
N_SV = SETTINGS.size()

# within the settings' noise field
SN_POSITION = SENSOR_NOISE.offset("position")
SN_VELOCITY = SENSOR_NOISE.offset("velocity")
SN_ATTITUDE = SENSOR_NOISE.offset("attitude")
SN_GYRO = SENSOR_NOISE.offset("gyro")
SN_ENCODER = SENSOR_NOISE.offset("encoder")
SN_ENCODER_RATE = SENSOR_NOISE.offset("encoder_rate")

M_STATUS = METRICS.offset("status")
M_STATUS_STEP = METRICS.offset("status_step")
M_GRASPED = METRICS.offset("grasped")
M_GRASP_TIME = METRICS.offset("grasp_time")
M_EE_ERROR = METRICS.offset("ee_error")
M_MIN_EE_DIST = METRICS.offset("min_ee_dist")
M_MAX_TILT = METRICS.offset("max_tilt")
M_SUM_SQ_POS_ERR = METRICS.offset("sum_sq_pos_err")
M_N_POS_ERR = METRICS.offset("n_pos_err")
M_MAX_POS_ERR = METRICS.offset("max_pos_err")
M_MAX_THRUST = METRICS.offset("max_thrust")
M_N_SAT = METRICS.offset("n_sat")
M_N_ATT = METRICS.offset("n_att")
M_MAX_THRUST_ACT = METRICS.offset("max_thrust_act")
M_RELEASED = METRICS.offset("released")
M_RELEASE_TIME = METRICS.offset("release_time")
M_PLACED = METRICS.offset("placed")
M_PLACE_ERROR = METRICS.offset("place_error")
M_LOAD_MASS_ESTIMATE = METRICS.offset("load_mass_estimate")
N_METRICS = METRICS.size()

# log row: t and x at constant offsets; every channel after x at nx + its constant, and after
# f_cmd at nx + n_rotors + its constant (LOG_ROW.after; checked by tests/test_layouts.py)
LOG_T = LOG_ROW.offset("t")
LOG_X = LOG_ROW.offset("x")
LOG_F_CMD = LOG_ROW.base_offset("f_cmd")
LOG_TAU_J = LOG_ROW.base_offset("tau_j")
LOG_Q_D = LOG_ROW.base_offset("q_d")
LOG_REF = LOG_ROW.base_offset("ref")
LOG_ALLOC_FLAGS = LOG_ROW.base_offset("alloc_flags")
LOG_GRASPED = LOG_ROW.base_offset("grasped")
LOG_EE = LOG_ROW.base_offset("ee")
LOG_WIND = LOG_ROW.base_offset("wind")
LOG_RELEASED = LOG_ROW.base_offset("released")
LOG_LOAD_EST = LOG_ROW.base_offset("load_mass_estimate")
LOG_LINK_EST = LOG_ROW.base_offset("link_moment_estimate")
LOG_LOAD_OFFSET_EST = LOG_ROW.base_offset("load_offset_estimate")
LOG_BODY_MASS_EST = LOG_ROW.base_offset("body_mass_estimate")
N_Q_D = LOG_ROW.width("q_d")
N_EE = LOG_ROW.width("ee")
N_WIND = LOG_ROW.width("wind")

W_REF = WORK.offset("ref")
W_WRENCH = WORK.offset("wrench")
W_TAU_J = WORK.offset("tau_j")
W_F_CMD = WORK.offset("f_cmd")
W_TMP = WORK.offset("tmp")
W_Y = WORK.offset("y")
W_ALLOC_FLAGS = WORK.offset("alloc_flags")
W_MIN_COS_TILT = WORK.offset("min_cos_tilt")
N_WRENCH = WORK.width("wrench")
N_TAU_J = WORK.width("tau_j")
N_TMP = WORK.width("tmp")
N_WORK = WORK.size()

# noise streams (one Box-Muller pair per even stream; see :func:`measure`)
ST_NOISE = 0  # 16 channels from here: the rigid body and joints 1-2
_ST_JOINTS_MORE = 16  # joint pairs 2, 3, ...: angles at 16 + 2 (j - 1), rates at 24 + 2 (j - 1)
_ST_GUST = 32  # 3 axes


def work_size(n_rot: int, nx: int) -> int:
    """Length of the scratch array :func:`simulate` needs (one length for every vehicle: the
    scratch has room for MAX_ROTORS rotors and MAX_JOINTS joints)."""
    if n_rot > WORK.width("f_cmd") or nx > WORK.width("y"):
        raise ValueError(f"work_size: {n_rot} rotors / state of {nx} exceed the scratch's room")
    return N_WORK


def _joints_of(nx: int, n_rot: int, n_joints: int | None) -> int:
    nj = (nx - N_RIGID - n_rot) // 2 if n_joints is None else n_joints
    if N_RIGID + 2 * nj + n_rot != nx:
        raise ValueError(f"a state of {nx} entries does not hold {n_rot} rotors and {nj} joints")
    return nj


def log_layout(nx: int, n_rot: int, n_joints: int | None = None) -> dict[str, slice]:
    """Column slices of a log row for a state of length ``nx``, ``n_rot`` rotors and
    ``n_joints`` joints (derived from ``nx`` when not given)."""
    return LOG_ROW.slices(nx=nx, n_rotors=n_rot, n_joints=_joints_of(nx, n_rot, n_joints))


def LOG_CHANNELS(n_rot: int, n_joints: int) -> tuple[tuple[str, int], ...]:
    """The log channels after ``t`` and ``x``, as (name, width)."""
    return tuple(
        (f.name, LOG_ROW.width(f.name, n_rotors=n_rot, n_joints=n_joints)) for f in LOG_ROW if f.name not in ("t", "x")
    )


def log_width(nx: int, n_rot: int, n_joints: int | None = None) -> int:
    return LOG_ROW.size(nx=nx, n_rotors=n_rot, n_joints=_joints_of(nx, n_rot, n_joints))


@kernel
def end_effector_body(x: np.ndarray, par: np.ndarray):
    """End effector in body axes from O_h, m (zeros without an arm). A planar chain about ``e_x``
    (the paper arm) by its cumulative angles (``chain.chain_planar_tip``, as the planar plant pass
    places the load); any other by :func:`end_effector_body_general`."""
    nj = n_joints(par)
    if nj == 0 or int(par[P_CHAIN + C_TIP]) < 0:
        return (0.0, 0.0, 0.0)
    chain = par[P_CHAIN : P_CHAIN + CHAIN_SIZE]
    if chain_planar_axis(chain) == 0:
        return chain_planar_tip(chain, x[X_TH : X_TH + nj])
    return end_effector_body_general(x, par)


# A separate function: inlined, its unrolled rotations were copied into every caller of
# end_effector_world (the grasp, the release, the log row) though the paper arm never runs them
@block
def end_effector_body_general(x: np.ndarray, par: np.ndarray):
    """End effector in body axes from O_h, m (zeros without an arm), any chain: the chain's frames
    from the root to the tip link only (one sin/cos per joint; the same rotations as ``chain_fk``)."""
    nj = n_joints(par)
    c0 = P_CHAIN
    tip = int(par[c0 + C_TIP])
    if nj == 0 or tip < 0:
        return (0.0, 0.0, 0.0)
    Rp = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    o = vec3(par, c0 + C_PIVOT)
    for k in range(tip + 1):
        b = c0 + CHAIN_HEAD + k * CHAIN_STRIDE
        c = math.cos(x[X_TH + k])
        s = math.sin(x[X_TH + k])
        Ro = mat_from_array(par, b + CJ_ROT)
        K1 = mat_from_array(par, b + CJ_ROT_K)
        K2 = mat_from_array(par, b + CJ_ROT_K2)
        d = 1.0 - c
        Rl = (
            (Ro[0][0] + s * K1[0][0] + d * K2[0][0], Ro[0][1] + s * K1[0][1] + d * K2[0][1],
             Ro[0][2] + s * K1[0][2] + d * K2[0][2]),
            (Ro[1][0] + s * K1[1][0] + d * K2[1][0], Ro[1][1] + s * K1[1][1] + d * K2[1][1],
             Ro[1][2] + s * K1[1][2] + d * K2[1][2]),
            (Ro[2][0] + s * K1[2][0] + d * K2[2][0], Ro[2][1] + s * K1[2][1] + d * K2[2][1],
             Ro[2][2] + s * K1[2][2] + d * K2[2][2]),
        )
        o = add(o, matvec(Rp, vec3(par, b + CJ_XYZ)))
        c1 = (Rl[0][0], Rl[1][0], Rl[2][0])
        c2 = (Rl[0][1], Rl[1][1], Rl[2][1])
        c3 = (Rl[0][2], Rl[1][2], Rl[2][2])
        a1 = matvec(Rp, c1)
        a2 = matvec(Rp, c2)
        a3 = matvec(Rp, c3)
        Rp = ((a1[0], a2[0], a3[0]), (a1[1], a2[1], a3[1]), (a1[2], a2[2], a3[2]))
    return add(o, matvec(Rp, vec3(par, c0 + C_TIP_OFFSET)))


@kernel
def end_effector_world(x: np.ndarray, par: np.ndarray):
    """End effector position in world axes, m (the chain's tip, rotated and translated)."""
    r = rotate((x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3]), end_effector_body(x, par))
    return (x[X_P] + r[0], x[X_P + 1] + r[1], x[X_P + 2] + r[2])


# A separate function rather than inlined: each Box-Muller pair inlined is a log, a sqrt and a
# sincos more for the compiler (a large part of tick_control's compile); it runs once per
# control update, where a call costs a few nanoseconds against the draws' hundreds.
@block
def measure(x: np.ndarray, y: np.ndarray, sv: np.ndarray, k: int, nj: int) -> None:
    """Sensor model: ``y`` = ``x`` plus noise drawn for step ``k`` (what the controllers see).

    The channels are drawn in Box-Muller pairs, pair ``j`` from stream ``ST_NOISE + 2 j``:
    (p_x, p_y), (p_z, v_x), (v_y, v_z), (w_x, w_y), (w_z, a_x), (a_y, a_z), (theta_1, theta_2),
    (rate_1, rate_2), a being the small attitude error; further joints in pairs (theta_3,
    theta_4), ... from stream ``_ST_JOINTS_MORE``, their rates from ``_ST_JOINTS_MORE + 8`` (the
    paper's two joints keep their streams). Without noise nothing is drawn. ``y`` is scratch
    until it is filled, so it must not be ``x``."""
    sp = sv[SV_NOISE + SN_POSITION]
    sv_ = sv[SV_NOISE + SN_VELOCITY]
    sa = sv[SV_NOISE + SN_ATTITUDE]
    sg = sv[SV_NOISE + SN_GYRO]
    se = sv[SV_NOISE + SN_ENCODER]
    ser = sv[SV_NOISE + SN_ENCODER_RATE]
    if sp == 0.0 and sv_ == 0.0 and sa == 0.0 and sg == 0.0 and se == 0.0 and ser == 0.0:
        for i in range(x.shape[0]):
            y[i] = x[i]
        return
    seed = int(sv[SV_SEED])
    # the first eight pairs (streams ST_NOISE + 2 p) drawn together, packed, into y as scratch
    # before y is filled: a state has room (13 rigid-body entries and at least 4 rotor states;
    # one shorter cannot come from a vehicle, and is measured as NaN, so that its run stops as
    # diverged rather than run on wrong numbers). Without joints the last two pairs go unused.
    if y.shape[0] < 16:
        for i in range(y.shape[0]):
            y[i] = np.nan
        return
    normal_pairs_into(seed, ST_NOISE, k, 8, y)
    n0, n1, n2, n3, n4, n5, n6, n7 = y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7]
    n8, n9, n10, n11, n12, n13, n14, n15 = y[8], y[9], y[10], y[11], y[12], y[13], y[14], y[15]
    for i in range(x.shape[0]):
        y[i] = x[i]
    y[X_P] += sp * n0
    y[X_P + 1] += sp * n1
    y[X_P + 2] += sp * n2
    y[X_V] += sv_ * n3
    y[X_V + 1] += sv_ * n4
    y[X_V + 2] += sv_ * n5
    y[X_W] += sg * n6
    y[X_W + 1] += sg * n7
    y[X_W + 2] += sg * n8
    if sa > 0.0:
        dq = quat_normalized((1.0, 0.5 * sa * n9, 0.5 * sa * n10, 0.5 * sa * n11))
        qn = quat_mul((x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3]), dq)
        for i in range(4):
            y[X_Q + i] = qn[i]
    xthd = X_TH + nj
    for p in range((nj + 1) // 2):
        if p == 0:
            a0, a1, r0, r1 = n12, n13, n14, n15
        else:
            a0, a1 = normal_pair_call(seed, _ST_JOINTS_MORE + 2 * (p - 1), k)
            r0, r1 = normal_pair_call(seed, _ST_JOINTS_MORE + 8 + 2 * (p - 1), k)
        j = 2 * p
        y[X_TH + j] += se * a0
        y[xthd + j] += ser * r0
        if j + 1 < nj:
            y[X_TH + j + 1] += se * a1
            y[xthd + j + 1] += ser * r1


# A separate function rather than inlined: it runs every log_every steps only, and inlining
# it put a second copy of the end-effector chain into tick_control (compile time, not speed).
@block
def _write_log_row(row, t, x, f_cmd, tau_j, cst, cpar, ref, flags, par, dist, n, nj, grasped, released) -> None:
    nx = x.shape[0]
    row[LOG_T] = t
    for i in range(nx):
        row[LOG_X + i] = x[i]
    c = nx  # f_cmd comes after the state
    for i in range(n):
        row[c + LOG_F_CMD + i] = f_cmd[i]
    c += n  # the channels after it come after the rotor commands too
    for i in range(nj):
        row[c + LOG_TAU_J + i] = tau_j[i]
    c += nj  # and those after tau_j after the joint torques
    src = S_QD if cpar[C_USE_QUAT_FILTER] != 0.0 else S_QD_RAW
    for i in range(N_Q_D):
        row[c + LOG_Q_D + i] = cst[src + i]
    for i in range(N_REF):
        row[c + LOG_REF + i] = ref[i]
    row[c + LOG_ALLOC_FLAGS] = flags
    row[c + LOG_GRASPED] = 1.0 if grasped else 0.0
    ee = end_effector_world(x, par)
    for i in range(N_EE):
        row[c + LOG_EE + i] = ee[i]
    for i in range(N_WIND):
        row[c + LOG_WIND + i] = dist[D_WIND + i]
    row[c + LOG_RELEASED] = 1.0 if released else 0.0
    row[c + LOG_LOAD_EST] = load_mass_estimate(cpar, cst)
    for i in range(nj):
        row[c + LOG_LINK_EST + i] = link_moment_estimate(cpar, cst, i)
    for i in range(3):
        row[c + nj + LOG_LOAD_OFFSET_EST + i] = load_offset_estimate(cpar, cst, i)  # after the link estimates
    row[c + nj + LOG_BODY_MASS_EST] = body_mass_estimate(cpar, cst)


@block
def start(x: np.ndarray, sv: np.ndarray, dist: np.ndarray, metrics: np.ndarray, work: np.ndarray) -> None:
    """Initialise a run: metrics, the wind (stationary start of the gusts), the reference slot."""
    seed = int(sv[SV_SEED])
    for i in range(N_METRICS):
        metrics[i] = 0.0
    metrics[M_GRASP_TIME] = np.nan
    metrics[M_EE_ERROR] = np.nan
    metrics[M_MIN_EE_DIST] = np.inf
    metrics[M_RELEASE_TIME] = np.nan
    metrics[M_PLACE_ERROR] = np.nan
    metrics[M_LOAD_MASS_ESTIMATE] = np.nan
    for i in range(3):
        dist[D_WIND + i] = sv[SV_WIND + i] + sv[SV_GUST_SIGMA] * normal(seed, _ST_GUST + i, 0)
    for i in range(work.shape[0]):
        work[i] = 0.0
    work[W_MIN_COS_TILT] = 2.0  # smallest cos(tilt) so far: above any cosine


@kernel
def tick_events(
    k: int, x: np.ndarray, par: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, sv: np.ndarray,
    metrics: np.ndarray,
) -> bool:
    """The gripper at step ``k``, checked on the true state: the end-effector distance metrics
    and, the first time the end effector is within the tolerance inside the grasp window, the
    grasp (the load joins ``par``, and ``mpar`` if the controller knows it); with a place, the
    release at its step (:func:`tick_release`). Returns True at the step the gripper closes."""
    if sv[SV_OBJECT_ON] == 0.0:
        return False
    if sv[SV_PLACE_ON] != 0.0 and k == int(sv[SV_RELEASE_STEP]):
        tick_release(k, x, par, mpar, cpar, cst, sv, metrics)
    reach_end_step = int(sv[SV_REACH_STEP])
    grasp_last_step = int(sv[SV_GRASP_LAST_STEP])
    ee = end_effector_world(x, par)
    dx, dy, dz = ee[0] - sv[SV_OBJECT], ee[1] - sv[SV_OBJECT + 1], ee[2] - sv[SV_OBJECT + 2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    metrics[M_MIN_EE_DIST] = min(metrics[M_MIN_EE_DIST], d)
    if k == reach_end_step:
        metrics[M_EE_ERROR] = d
    if metrics[M_GRASPED] == 0.0 and reach_end_step <= k <= grasp_last_step and d <= sv[SV_GRASP_TOL]:
        grasp(k, par, mpar, sv, metrics)
        return True
    return False


@kernel
def grasp(k: int, par: np.ndarray, mpar: np.ndarray, sv: np.ndarray, metrics: np.ndarray) -> None:
    """The gripper closes at step ``k``: the grasp's metrics, and the load joins ``par`` (and
    ``mpar``, as the controller believes it, if the controller knows of it)."""
    metrics[M_GRASPED] = 1.0
    metrics[M_GRASP_TIME] = k * sv[SV_DT]
    par[P_M_LOAD] = sv[SV_M_LOAD]
    if sv[SV_KNOWS_LOAD] != 0.0:
        mpar[P_M_LOAD] = sv[SV_M_LOAD_BELIEF]


# A separate function: it runs once per run, so inlining it bought nothing but compile time
@block
def tick_release(
    k: int, x: np.ndarray, par: np.ndarray, mpar: np.ndarray, cpar: np.ndarray, cst: np.ndarray, sv: np.ndarray,
    metrics: np.ndarray,
) -> None:
    """The release at step ``k`` (the scheduled ``release_step``), if the gripper holds the load:
    the controller's load mass estimate from ``cst`` (its last update came before this step),
    the end effector's distance to the place target, ``placed``; then the load leaves ``par``
    and ``mpar`` (the grasp put it in ``mpar`` only if the controller knew of it; a load the
    controller never modelled is 0 there already)."""
    if metrics[M_GRASPED] == 0.0 or metrics[M_RELEASED] != 0.0:
        return
    metrics[M_LOAD_MASS_ESTIMATE] = load_mass_estimate(cpar, cst)
    ee = end_effector_world(x, par)
    dx = ee[0] - sv[SV_PLACE_TARGET]
    dy = ee[1] - sv[SV_PLACE_TARGET + 1]
    dz = ee[2] - sv[SV_PLACE_TARGET + 2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    metrics[M_RELEASED] = 1.0
    metrics[M_RELEASE_TIME] = k * sv[SV_DT]
    metrics[M_PLACE_ERROR] = d
    metrics[M_PLACED] = 1.0 if d <= sv[SV_PLACE_TOL] else 0.0
    par[P_M_LOAD] = 0.0
    if sv[SV_KNOWS_LOAD] != 0.0:
        mpar[P_M_LOAD] = 0.0


@kernel
def control_periods(k: int, sv: np.ndarray, cpar: np.ndarray) -> tuple[bool, bool]:
    """Whether the position loop and the attitude loop (attitude law, allocation, arm) run at
    step ``k`` (each every round(period / dt) steps; the position loop only in position mode)."""
    n_pos, n_att = control_divisors(sv, cpar)
    return n_pos > 0 and k % n_pos == 0, k % n_att == 0


@kernel
def control_divisors(sv: np.ndarray, cpar: np.ndarray) -> tuple[int, int]:
    """The position loop's and the attitude loop's periods in steps (round(period / dt), at
    least 1); the position loop's 0 outside position mode, where it never runs."""
    dt = sv[SV_DT]
    n_att = max(1, int(round(cpar[C_DT_ATT] / dt)))
    n_pos = max(1, int(round(cpar[C_DT_POS] / dt)))
    return (n_pos if int(sv[SV_MODE]) == MODE_POSITION else 0), n_att


@kernel
def tick_controllers(
    k: int,
    x: np.ndarray,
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
    n: int,
    nj: int,
    ext: int,
) -> None:
    """The built-in controllers at step ``k`` at their rates, on the measurement: the position
    loop (reference, thrust and q_d^o), then the arm and the attitude law with the allocation;
    their commands (``work``'s f_cmd, tau_j, wrench, alloc_flags) are held in between.

    ``ext``: the loops a caller runs instead (``EXT_*`` bits, 0 for none): with EXT_POSITION
    the caller holds q_d^o and f_tot in ``cst`` (the position reference is still evaluated,
    for the metrics); with EXT_ATTITUDE the rotor commands in ``work``; with EXT_ARM the joint
    torques in ``work``; with EXT_MEASURE the measurement in ``work``'s y (``x`` then gives only
    the state's length)."""
    _tick_controllers(SCOPE_ALL, k, x, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, metrics, work, n, nj, ext)


@kernel
def _tick_controllers(
    scope: int,
    k: int,
    x: np.ndarray,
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
    n: int,
    nj: int,
    ext: int,
) -> None:
    """:func:`tick_controllers` of the scope ``scope`` (controller.py ``SCOPE_*``, a constant
    where inlined: the common variant compiles neither the feed-forward nor a general arm)."""
    t = k * sv[SV_DT]
    pos_due, att_due = control_periods(k, sv, cpar)
    ref = work[W_REF : W_REF + N_REF]
    wrench = work[W_WRENCH : W_WRENCH + N_WRENCH]
    tau_j = work[W_TAU_J : W_TAU_J + nj]
    f_cmd = work[W_F_CMD : W_F_CMD + n]
    tmp = work[W_TMP : W_TMP + N_TMP]
    y = work[W_Y : W_Y + x.shape[0]]
    if (att_due or pos_due) and ext & EXT_MEASURE == 0:
        measure(x, y, sv, k, nj)
    if pos_due:
        position_reference(t, ref_t, ref_wp, ref)
        if ext & EXT_POSITION == 0:
            position_update(y, ref, mpar, cpar, cst)
    if att_due:
        # the gripper reports whether it holds the load (closed and not yet opened): adaptive laws read it
        cst[S_GRIPPER] = 1.0 if metrics[M_GRASPED] != 0.0 and metrics[M_RELEASED] == 0.0 else 0.0
        if ext & EXT_ARM == 0:
            if scope == SCOPE_ALL:
                arm_update(t, y, arm_t, arm_wp, mpar, cpar, cst, tau_j, tmp)
            elif scope == SCOPE_COMMON:
                arm_update_common(t, y, arm_t, arm_wp, mpar, cpar, cst, tau_j, tmp)
            else:
                arm_update_fixed(t, y, arm_t, arm_wp, mpar, cpar, cst, tau_j, tmp)
        if ext & EXT_ATTITUDE == 0:
            if scope == SCOPE_ALL:
                flags = attitude_update(y, mpar, cpar, cst, wrench, f_cmd, tmp)
            else:
                flags = attitude_update_common(y, mpar, cpar, cst, wrench, f_cmd, tmp)
            record_command(flags, metrics, work, n)


@kernel
def record_command(flags: float, metrics: np.ndarray, work: np.ndarray, n: int) -> None:
    """Book a new command of the attitude loop: its allocation flags, the count of attitude
    updates and of saturated ones, the largest commanded thrust."""
    work[W_ALLOC_FLAGS] = flags
    metrics[M_N_ATT] += 1.0
    if flags != 0:
        metrics[M_N_SAT] += 1.0
    for i in range(n):
        metrics[M_MAX_THRUST] = max(metrics[M_MAX_THRUST], work[W_F_CMD + i])


@kernel
def tick_record(
    k: int,
    x: np.ndarray,
    par: np.ndarray,
    cpar: np.ndarray,
    cst: np.ndarray,
    sv: np.ndarray,
    dist: np.ndarray,
    log: np.ndarray,
    metrics: np.ndarray,
    work: np.ndarray,
    n: int,
    nj: int,
) -> None:
    """Metrics on the true state at step ``k`` (actual thrust, tilt, position error against the
    reference in ``work``) and, every ``log_every`` steps, the log row."""
    ref = work[W_REF : W_REF + N_REF]
    xf = X_TH + 2 * nj
    for i in range(n):
        metrics[M_MAX_THRUST_ACT] = max(metrics[M_MAX_THRUST_ACT], x[xf + i])
    # the largest tilt is the smallest cos(tilt): the arccosine only when a new extreme comes
    c_tilt = 1.0 - 2.0 * (x[X_Q + 1] * x[X_Q + 1] + x[X_Q + 2] * x[X_Q + 2])
    if c_tilt < work[W_MIN_COS_TILT]:
        work[W_MIN_COS_TILT] = c_tilt
        metrics[M_MAX_TILT] = max(metrics[M_MAX_TILT], tilt_angle((x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3])))
    if int(sv[SV_MODE]) == MODE_POSITION:
        e2 = (
            (x[X_P] - ref[R_POSITION]) ** 2
            + (x[X_P + 1] - ref[R_POSITION + 1]) ** 2
            + (x[X_P + 2] - ref[R_POSITION + 2]) ** 2
        )
        metrics[M_SUM_SQ_POS_ERR] += e2
        metrics[M_N_POS_ERR] += 1.0
        metrics[M_MAX_POS_ERR] = max(metrics[M_MAX_POS_ERR], math.sqrt(e2))
    record_log(k, x, par, cpar, cst, sv, dist, log, metrics, work, n, nj)


@kernel
def record_log(
    k: int,
    x: np.ndarray,
    par: np.ndarray,
    cpar: np.ndarray,
    cst: np.ndarray,
    sv: np.ndarray,
    dist: np.ndarray,
    log: np.ndarray,
    metrics: np.ndarray,
    work: np.ndarray,
    n: int,
    nj: int,
) -> None:
    """The log row of step ``k``, every ``log_every`` steps (none without log rows)."""
    log_every = int(sv[SV_LOG_EVERY])
    if log.shape[0] > 0 and k % log_every == 0:
        _write_log_row(
            log[k // log_every], k * sv[SV_DT], x, work[W_F_CMD : W_F_CMD + n], work[W_TAU_J : W_TAU_J + nj], cst,
            cpar, work[W_REF : W_REF + N_REF], work[W_ALLOC_FLAGS], par, dist, n, nj, metrics[M_GRASPED] != 0.0,
            metrics[M_RELEASED] != 0.0,
        )


@kernel
def _tick_control(
    scope: int,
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
    dist: np.ndarray,
    log: np.ndarray,
    metrics: np.ndarray,
    work: np.ndarray,
) -> bool:
    """:func:`tick_control`'s body in the scope ``scope`` (controller.py ``SCOPE_*``, a constant
    where inlined)."""
    n = int(par[P_N_ROT])
    nj = n_joints(par)
    grasp_now = tick_events(k, x, par, mpar, cpar, cst, sv, metrics)
    _tick_controllers(scope, k, x, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, metrics, work, n, nj, 0)
    tick_record(k, x, par, cpar, cst, sv, dist, log, metrics, work, n, nj)
    return grasp_now


@block
def tick_control(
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
    dist: np.ndarray,
    log: np.ndarray,
    metrics: np.ndarray,
    work: np.ndarray,
) -> bool:
    """Everything at step ``k`` before the plant advances: :func:`tick_events` (the grasp),
    :func:`tick_controllers` (the built-in laws at their rates, on the measurement) and
    :func:`tick_record` (metrics and the log row). Returns True at the step the gripper closes
    (a plant outside numba, like MuJoCo, then attaches the load itself). A controller of one's
    own replaces only the middle part. Every attitude law is compiled into it."""
    return _tick_control(SCOPE_ALL, k, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
                         work)


@kernel
def tick_controllers_common(
    k: int,
    x: np.ndarray,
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
    n: int,
    nj: int,
) -> None:
    """:func:`tick_controllers` in the common scope (controller.py ``SCOPE_COMMON``) on the
    measurement the caller put in ``work``'s y (``EXT_MEASURE``; ``x`` gives only the state's
    length): what the lane engine (sim/lanes.py) runs per run at the steps a controller is due,
    its measurement drawn for all its lanes together. Inlined there: a call with its eleven
    arrays pushed eighty words onto the stack, about 7 % of a lane step in perf's samples."""
    _tick_controllers(SCOPE_COMMON, k, x, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, metrics, work, n, nj,
                      EXT_MEASURE)


@block
def tick_after(k: int, x: np.ndarray, sv: np.ndarray, dist: np.ndarray, metrics: np.ndarray) -> int:
    """After the plant advanced from step ``k``: the gusts' next value and the divergence check.
    Returns the status (``STATUS_OK`` or the cause, recorded in ``metrics``)."""
    a_g = sv[SV_GUST_A]
    b_g = sv[SV_GUST_B]
    seed = int(sv[SV_SEED])
    for i in range(3):
        w = sv[SV_WIND + i] + a_g * (dist[D_WIND + i] - sv[SV_WIND + i])
        if b_g != 0.0:  # without gusts the innovation is exactly 0: skip drawing it
            w += b_g * gust_draw(seed, i, k)
        dist[D_WIND + i] = w
    return check_state(k, x, sv, metrics)


@kernel
def gust_draw(seed: int, axis: int, k: int) -> float:
    """The standard normal innovation of the gusts on ``axis`` after the step from ``k``."""
    return normal(seed, _ST_GUST + axis, k + 1)


@kernel
def check_state(k: int, x: np.ndarray, sv: np.ndarray, metrics: np.ndarray) -> int:
    """The divergence check of the state ``x`` after the step from ``k``: non-finite, past the
    tilt limit or out of the box. Returns the status (``STATUS_OK`` or the cause, recorded in
    ``metrics`` with the step)."""
    status = STATUS_OK
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            status = STATUS_NONFINITE
    c_tilt = 1.0 - 2.0 * (x[X_Q + 1] * x[X_Q + 1] + x[X_Q + 2] * x[X_Q + 2])
    # cheap test on the cosine first; the exact test on the angle only near the limit
    if status == STATUS_OK and c_tilt < sv[SV_COS_TILT_LIMIT] + 1e-9:
        if tilt_angle((x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3])) > sv[SV_TILT_LIMIT]:
            status = STATUS_TILT
    box = sv[SV_BOX]
    if status == STATUS_OK and (abs(x[X_P]) > box or abs(x[X_P + 1]) > box or abs(x[X_P + 2]) > box):
        status = STATUS_BOX
    if status != STATUS_OK:
        metrics[M_STATUS] = status
        metrics[M_STATUS_STEP] = k + 1
    return status


@kernel
def finish(metrics: np.ndarray, n_steps: int) -> None:
    if metrics[M_STATUS] == STATUS_OK:
        metrics[M_STATUS_STEP] = n_steps


def f_cmd_view(work: np.ndarray, n_rot: int, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """The rotor commands and joint torques the controllers hold in ``work`` (for a plant
    stepped from Python)."""
    return work[W_F_CMD : W_F_CMD + n_rot], work[W_TAU_J : W_TAU_J + n_joints]


@kernel
def in_common_scope(cpar: np.ndarray, par: np.ndarray, mpar: np.ndarray) -> bool:
    """Whether a run fits the common scope (controller.py ``SCOPE_COMMON``): not backstepping-ff,
    and plant and controller arms planar about e_x (the paper's)."""
    return (
        int(cpar[C_KIND]) != KIND_BACKSTEPPING_FF
        and chain_planar_axis(par[P_CHAIN : P_CHAIN + CHAIN_SIZE]) == 0
        and chain_planar_axis(mpar[P_CHAIN : P_CHAIN + CHAIN_SIZE]) == 0
    )


@kernel
def in_scope(scope: int, cpar: np.ndarray, par: np.ndarray, mpar: np.ndarray) -> bool:
    """Whether a run fits the controller scope ``scope`` (controller.py ``SCOPE_*``)."""
    if scope == SCOPE_ALL:
        return True
    if scope == SCOPE_FIXED and int(cpar[C_KIND]) == KIND_BACKSTEPPING_ADAPTIVE:
        return False
    return in_common_scope(cpar, par, mpar)


@kernel
def _simulate(
    plant: int,
    scope: int,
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
) -> None:
    """:func:`simulate`'s body for plant ``plant`` and the controller scope ``scope``
    (controller.py ``SCOPE_*``): inlined where both are constants (the ``simulate_*`` variants),
    so only that plant and that scope are typed and compiled (the cold start); an unknown plant
    leaves a non-finite state (a divergence)."""
    n = int(par[P_N_ROT])
    nj = n_joints(par)
    n_steps = int(sv[SV_N_STEPS])
    start(x, sv, dist, metrics, work)
    if not in_scope(scope, cpar, par, mpar):
        # the Python dispatch never asks this; a saturating allocation would turn the NaN of a law
        # left out into finite thrust, so the run is refused here rather than flown with another law
        metrics[M_STATUS] = STATUS_SCOPE
        metrics[M_STATUS_STEP] = 0
        return
    f_cmd = work[W_F_CMD : W_F_CMD + n]
    tau_j = work[W_TAU_J : W_TAU_J + nj]
    for k in range(n_steps + 1):
        if scope == SCOPE_ALL:
            tick_control(k, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work)
        else:  # inlined: one compiled function fewer on the cold start's longest chain, the same speed
            _tick_control(scope, k, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work)
        if k == n_steps:
            break
        if plant == PLANT_PAPER and scope == SCOPE_ALL:
            rk4_step_paper(x, f_cmd, tau_j, dist, par, sv[SV_DT], kbuf)
        elif plant == PLANT_PAPER:
            rk4_step_paper_planar(x, f_cmd, tau_j, dist, par, sv[SV_DT], kbuf)
        elif plant == PLANT_FULL:
            rk4_step_full(x, f_cmd, tau_j, dist, par, sv[SV_DT], kbuf)
        else:
            for i in range(x.shape[0]):
                x[i] = np.nan
        if tick_after(k, x, sv, dist, metrics) != STATUS_OK:
            break
    finish(metrics, n_steps)


@entry
def simulate(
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
) -> None:
    """Run the closed loop of plant ``plant`` (sim/plants.py) from ``x`` (advanced in place)
    with settings ``sv`` (``SV_*``): :func:`start`, then per step :func:`tick_control`, an RK4
    step and :func:`tick_after`.

    ``par``: the plant's parameters and ``mpar`` the controller's model of them (both modified
    at the grasp: pass copies); ``cst``: controller state; ``ref_t, ref_wp``: position and yaw
    waypoints (references.py); ``arm_t, arm_wp``: joint waypoints (rad); ``dist``: disturbance
    (paper_plant.N_DIST), its wind slots overwritten by the wind model; ``log``: rows
    ``(n_steps // log_every + 1, log_width)`` or a ``(0, w)`` array for no log; ``metrics``:
    ``N_METRICS`` output; ``work``: scratch of length ``work_size(n_rot, len(x))``.

    Every plant and attitude law is compiled into this one; :func:`simulate_entry` gives the
    variant that holds only what a run uses (the same numbers, a shorter cold compile)."""
    _simulate(plant, SCOPE_ALL, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work,
              kbuf)


# The variants, one per (plant, scope): :func:`simulate` without its first argument. Written out
# because numba compiles a function once per signature, not per value, and a cached function
# cannot take another compiled function as an argument (sim/plants.py).
@entry
def simulate_paper(x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf) -> None:
    """:func:`simulate` on the paper plant, every law but backstepping-ff."""
    _simulate(PLANT_PAPER, SCOPE_COMMON, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
              work, kbuf)


@entry
def simulate_paper_fixed(x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf):
    """:func:`simulate` on the paper plant, pd, pd-ff and backstepping (the paper's runs)."""
    _simulate(PLANT_PAPER, SCOPE_FIXED, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
              work, kbuf)


@entry
def simulate_paper_ff(x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf):
    """:func:`simulate` on the paper plant, every law."""
    _simulate(PLANT_PAPER, SCOPE_ALL, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
              work, kbuf)


@entry
def simulate_full(x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf) -> None:
    """:func:`simulate` on the full multibody plant, every law but backstepping-ff."""
    _simulate(PLANT_FULL, SCOPE_COMMON, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
              work, kbuf)


@entry
def simulate_full_fixed(x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf):
    """:func:`simulate` on the full multibody plant, pd, pd-ff and backstepping."""
    _simulate(PLANT_FULL, SCOPE_FIXED, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
              work, kbuf)


@entry
def simulate_full_ff(x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics, work, kbuf) -> None:
    """:func:`simulate` on the full multibody plant, every law."""
    _simulate(PLANT_FULL, SCOPE_ALL, x, par, mpar, cpar, cst, sv, ref_t, ref_wp, arm_t, arm_wp, dist, log, metrics,
              work, kbuf)


SIMULATE_VARIANTS = {
    (PLANT_PAPER, SCOPE_FIXED): simulate_paper_fixed,
    (PLANT_PAPER, SCOPE_COMMON): simulate_paper,
    (PLANT_PAPER, SCOPE_ALL): simulate_paper_ff,
    (PLANT_FULL, SCOPE_FIXED): simulate_full_fixed,
    (PLANT_FULL, SCOPE_COMMON): simulate_full,
    (PLANT_FULL, SCOPE_ALL): simulate_full_ff,
}


def scope_for(kinds, *params, adaptive_apart: bool = True) -> int:
    """The scope (controller.py ``SCOPE_*``) that runs with controller kinds ``kinds``
    (``cpar[C_KIND]`` values) and parameter vectors ``params`` (``par`` and ``mpar``, one vector
    or one row per run each) need: ``SCOPE_ALL`` when one uses backstepping-ff or an arm is not
    planar about e_x (the paper's is); else ``SCOPE_FIXED`` when none uses backstepping-adaptive
    and ``adaptive_apart`` (a single run: the estimator is about a quarter of a cold compile),
    else ``SCOPE_COMMON`` (the batch engines: one variant for a campaign of any laws)."""
    kinds = np.ravel(kinds)
    if any(int(k) == KIND_BACKSTEPPING_FF for k in kinds):
        return SCOPE_ALL
    planar_axis = python_of(chain_planar_axis)  # a flag: no compile for it
    for p in params:
        if any(planar_axis(row[P_CHAIN : P_CHAIN + CHAIN_SIZE]) != 0 for row in np.atleast_2d(p)):
            return SCOPE_ALL
    if adaptive_apart and not any(int(k) == KIND_BACKSTEPPING_ADAPTIVE for k in kinds):
        return SCOPE_FIXED
    return SCOPE_COMMON


def simulate_entry(plant: int, kinds, *params):
    """The compiled :func:`simulate` variant for plant ``plant`` (sim/plants.py), the runs'
    controller kinds ``kinds`` and their ``par`` and ``mpar`` (:func:`scope_for`), called as
    :func:`simulate` without the plant: only that plant and that scope are compiled."""
    return SIMULATE_VARIANTS[(plant, scope_for(kinds, *params))]


# ---- the parts of each variant that a cold start compiles in parallel (aeromanip._parallel_compile) ----

_V = numba.types.float64[::1]  # a float vector (every slice the loop passes is contiguous)
_M = numba.types.float64[:, ::1]
_I, _F, _B = numba.types.int64, numba.types.float64, numba.types.boolean
_ARM_SIG = (_F, _V, _V, _M, _V, _V, _V, _V, _V)
_LOOP_ARGS = (_V, _V, _V, _V, _V, _V, _V, _M, _V, _M, _V, _M, _V, _V)  # x .. work, as simulate_* takes them
_CONTROL_PARTS = ("attitude", "arm", "position", "measure", "log_row", "release")


def _control_jobs(arm: Job) -> tuple[Job, ...]:
    """The parts of the controllers' tick (:func:`_tick_control`), the arm's being ``arm``. The
    weights are a cold compile's seconds of each (``bench/bench_coldstart.py --breakdown``, 2-core
    machine); they only order the work."""
    return (
        Job("attitude", 6.1, ((attitude_update_common, (_V,) * 7),)),
        arm,
        Job("position", 1.1, ((position_update, (_V,) * 5),)),
        Job("measure", 1.8, ((measure, (_V, _V, _V, _I, _I)),)),
        Job("log_row", 1.4, ((_write_log_row, (_V, _F, _V, _V, _V, _V, _V, _V, _F, _V, _V, _I, _I, _B, _B)),)),
        Job("release", 1.5, ((tick_release, (_I, _V, _V, _V, _V, _V, _V, _V)),)),
    )


# the per-run blocks every loop calls (compiled beside the parts rather than inside the loop's
# job, which is the cold start's serial tail: one core waits while it compiles)
RUN_BLOCKS = Job("run_blocks", 0.8, ((start, (_V,) * 5), (tick_after, (_I, _V, _V, _V, _V))))


def _loop_jobs(loop, plant_step, arm: Job) -> tuple[Job, ...]:
    """A ``simulate_*`` variant's jobs: its controllers' parts (:func:`_control_jobs`), its
    plant's RK4 step and the per-run blocks, then the loop itself once they are cached (the tick
    inlined into it)."""
    return (
        *_control_jobs(arm),
        Job("plant", 7.1, ((plant_step, (_V, _V, _V, _V, _V, _F, _M)),)),
        RUN_BLOCKS,
        Job("loop", 5.3, ((loop, (*_LOOP_ARGS, _M)),), after=(*_CONTROL_PARTS, "plant", "run_blocks")),
    )


_ARM_FIXED = Job("arm", 3.3, ((arm_update_fixed, _ARM_SIG),))
# the adaptive estimator first, in the same helper: arm_update_common then loads it from the cache
_ARM_COMMON = Job("arm", 15.3, ((adaptive_arm_torque, _ARM_SIG), (arm_update_common, _ARM_SIG)))
COMPILE_PLANS = {
    simulate_paper_fixed: _loop_jobs(simulate_paper_fixed, rk4_step_paper_planar, _ARM_FIXED),
    simulate_paper: _loop_jobs(simulate_paper, rk4_step_paper_planar, _ARM_COMMON),
    simulate_full_fixed: _loop_jobs(simulate_full_fixed, rk4_step_full, _ARM_FIXED),
    simulate_full: _loop_jobs(simulate_full, rk4_step_full, _ARM_COMMON),
}
# the lane engine's controllers: the parts it calls (tick_controllers_common is inlined into its group function)
CONTROL_PLAN_COMMON = _control_jobs(_ARM_COMMON)


def compile_plan(entry) -> tuple[Job, ...]:
    """The jobs that :func:`aeromanip._parallel_compile.precompile` spreads over the cores on a
    cold start of ``entry`` (a ``simulate_*`` variant); empty for a variant without a plan (the
    variants with every law: rare)."""
    return COMPILE_PLANS.get(entry, ())
