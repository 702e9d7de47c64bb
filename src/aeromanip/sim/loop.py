"""The compiled closed-loop simulation: plant at the physics rate, controllers at their rates.

One call runs a whole trajectory inside numba: the plant is integrated by RK4 every ``dt``; the
position loop runs every ``n_pos`` steps and the attitude loop, allocation and arm control every
``n_att`` steps, their outputs held in between (zero-order hold); the state is logged every
``log_every`` steps into a preallocated array. A run that diverges (non-finite state, tilt
beyond a limit, or O_h leaving a box) stops and reports the cause and the step.

Log channels per row (``log_layout``): time, the state, rotor commands, joint torques, the
desired attitude the attitude law used, the position reference, the allocation flags.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import entry
from aeromanip.control.controller import arm_update, attitude_update, position_update
from aeromanip.control.layout import C_DT_ATT, C_DT_POS, C_USE_QUAT_FILTER, S_QD, S_QD_RAW
from aeromanip.model.layout import P_N_ROT, X_P, X_Q
from aeromanip.quat import tilt_angle
from aeromanip.sim.integrator import rk4_step
from aeromanip.sim.references import position_reference

MODE_POSITION = 0  # position loop computes thrust and q_d^o
MODE_ATTITUDE = 1  # q_d^o and collective thrust held as preset in the controller state

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_TILT = 2
STATUS_BOX = 3
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "state became non-finite",
    STATUS_TILT: "tilt exceeded the limit",
    STATUS_BOX: "left the bounding box",
}


def log_layout(nx: int, n_rot: int) -> dict[str, slice]:
    """Column slices of a log row for a state of length ``nx`` and ``n_rot`` rotors."""
    o = {"t": slice(0, 1), "x": slice(1, 1 + nx)}
    c = 1 + nx
    for name, width in (("f_cmd", n_rot), ("tau_j", 2), ("q_d", 4), ("ref", 10), ("alloc_flags", 1)):
        o[name] = slice(c, c + width)
        c += width
    o["width"] = slice(c, c)
    return o


def log_width(nx: int, n_rot: int) -> int:
    return 1 + nx + n_rot + 2 + 4 + 10 + 1


@entry
def simulate(
    deriv,
    x: np.ndarray,
    par: np.ndarray,
    mpar: np.ndarray,
    cpar: np.ndarray,
    cst: np.ndarray,
    mode: int,
    ref_t: np.ndarray,
    ref_wp: np.ndarray,
    arm_t: np.ndarray,
    arm_wp: np.ndarray,
    dist: np.ndarray,
    dt: float,
    n_steps: int,
    log_every: int,
    log: np.ndarray,
    tilt_limit: float,
    box: float,
    work: np.ndarray,
    kbuf: np.ndarray,
) -> tuple[int, int]:
    """Run ``n_steps`` closed-loop steps from ``x`` (advanced in place); returns
    ``(status, step)``: ``STATUS_OK`` and ``n_steps``, or the divergence cause and its step.

    ``par``: the plant's parameters; ``mpar``: the controller's model of them; ``mode``:
    ``MODE_POSITION`` or ``MODE_ATTITUDE``; ``ref_t, ref_wp``: position/yaw waypoints
    (references.py); ``arm_t, arm_wp``: joint waypoints (rad); ``dist``: constant disturbance
    (paper_plant.N_DIST); ``log``: ``(n_steps // log_every + 1, log_width)`` array, rows written
    up to the end of the run; ``work``: scratch of length ``>= 16 + 2 n_rot``."""
    n = int(par[P_N_ROT])
    nx = x.shape[0]
    n_att = max(1, int(round(cpar[C_DT_ATT] / dt)))
    n_pos = max(1, int(round(cpar[C_DT_POS] / dt)))
    ref = work[0:10]
    wrench = work[10:14]
    tau_j = work[14:16]
    f_cmd = work[16 : 16 + n]
    tmp = work[16 + n : 16 + 2 * n]
    flags = 0
    c_fc = 1 + nx
    for k in range(n_steps + 1):
        t = k * dt
        if mode == MODE_POSITION and k % n_pos == 0:
            position_reference(t, ref_t, ref_wp, ref)
            position_update(x, ref, mpar, cpar, cst)
        if k % n_att == 0:
            flags = attitude_update(x, mpar, cpar, cst, wrench, f_cmd, tmp)
            a, b = arm_update(t, x, arm_t, arm_wp, mpar, cpar)
            tau_j[0] = a
            tau_j[1] = b
        if k % log_every == 0:
            row = log[k // log_every]
            row[0] = t
            for i in range(nx):
                row[1 + i] = x[i]
            for i in range(n):
                row[c_fc + i] = f_cmd[i]
            row[c_fc + n] = tau_j[0]
            row[c_fc + n + 1] = tau_j[1]
            src = S_QD if cpar[C_USE_QUAT_FILTER] != 0.0 else S_QD_RAW
            for i in range(4):
                row[c_fc + n + 2 + i] = cst[src + i]
            for i in range(10):
                row[c_fc + n + 6 + i] = ref[i]
            row[c_fc + n + 16] = flags
        if k == n_steps:
            break
        rk4_step(deriv, x, f_cmd, tau_j, dist, par, dt, kbuf)
        for i in range(nx):
            if not math.isfinite(x[i]):
                return 1, k + 1
        if tilt_angle((x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3])) > tilt_limit:
            return 2, k + 1
        if abs(x[X_P]) > box or abs(x[X_P + 1]) > box or abs(x[X_P + 2]) > box:
            return 3, k + 1
    return 0, n_steps
