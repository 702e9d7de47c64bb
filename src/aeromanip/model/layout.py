"""Memory layout of the compiled core: the state, parameter and disturbance vectors.

The compiled functions take plain float64 arrays so that one trajectory, a ``prange`` batch of
thousands, and a Monte Carlo campaign with per-run parameters all use the same code. Each array
is declared once below as a :class:`~aeromanip.layout.Layout`; the index constants (``X_*``,
``P_*``, ``D_*``) are derived from it as module globals, which numba folds into the machine
code as constants. The tables are in docs/layouts.md (generated from these declarations).

Two sizes are run-time: ``n_rotors`` (``par[P_N_ROT]``) and ``n_joints`` (the packed chain's
``par[P_CHAIN + chain.C_N]``, :func:`n_joints`). The state's fields after ``theta`` therefore
sit at run-time offsets, given by the kernels :func:`x_thd` and :func:`x_rotor`.

``P_M_LOAD`` is the mass *currently carried* at the end effector: 0 before a grasp, the load
mass after it. A simulation copies the parameter vector once per run and sets it at the grasp
event.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import kernel
from aeromanip.layout import Field, Layout
from aeromanip.model.chain import C_N, CHAIN_SIZE
from aeromanip.vehicle.spec import MAX_JOINTS, MAX_ROTORS

# n_joints (0..MAX_JOINTS) is a run-time size like n_rotors; the capacities are fixed.
FIXED = {"MAX_ROTORS": MAX_ROTORS, "MAX_JOINTS": MAX_JOINTS, "CHAIN_SIZE": CHAIN_SIZE}

STATE = Layout(
    "state",
    "State vector ``x``, all SI. The paper, full and MuJoCo plants share it.",
    [
        Field("p", 3, "m", "O_h, world axes", dataset="position"),
        Field("v", 3, "m/s", "O_h, world axes", dataset="velocity"),
        Field("q", 4, "1", "attitude [eta, eps], body to world", dataset="quaternion"),
        Field("omega", 3, "rad/s", "body rate, body axes", dataset="rate"),
        Field("theta", "n_joints", "rad", "joint angles", dataset="theta"),
        Field("theta_dot", "n_joints", "rad/s", "joint rates", dataset="theta_rate"),
        Field("rotor_thrust", "n_rotors", "N", "actual rotor thrusts (after lag)", dataset="rotor_thrust"),
    ],
    FIXED,
)
X_P = STATE.offset("p")
X_V = STATE.offset("v")
X_Q = STATE.offset("q")
X_W = STATE.offset("omega")
X_TH = STATE.offset("theta")
N_RIGID = STATE.fixed_size()  # state entries before the joints: the rigid body (13)


@kernel
def x_thd(nj: int) -> int:
    """Index of ``theta_dot`` in the state of a vehicle with ``nj`` joints."""
    return X_TH + nj


@kernel
def x_rotor(nj: int) -> int:
    """Index of ``rotor_thrust`` in the state of a vehicle with ``nj`` joints."""
    return X_TH + 2 * nj


def state_size(n_rotors: int, n_joints: int) -> int:
    """Length of the state vector for a vehicle with ``n_rotors`` rotors and ``n_joints`` joints."""
    return STATE.size(n_rotors=n_rotors, n_joints=n_joints)


PARAMS = Layout(
    "params",
    "Plant parameter vector ``par`` (and the controller's model of it, ``mpar``). The rotor "
    "fields have room for MAX_ROTORS rotors; the first ``n_rot`` are used. The arm is the packed "
    "chain (model/chain.py: ``pack_chain``); its joint count is ``par[P_CHAIN + chain.C_N]``.",
    [
        Field("g", 1, "m/s^2", "gravity"),
        Field("m_hexa", 1, "kg", "body mass m_h (a URDF root link lumped in)"),
        Field("J_hexa", 9, "kg m^2", "body inertia J_h about O_h, body axes, row-major"),
        Field("m_load", 1, "kg", "mass currently carried at the end effector"),
        Field("drag_lin", 1, "N s/m", "linear drag coefficient (world-frame force -c (v - v_wind))"),
        Field("drag_rot", 1, "N m s", "rotational drag coefficient (body torque -c omega)"),
        Field("n_rot", 1, "1", "number of rotors (stored as float)"),
        Field("f_min", 1, "N", "rotor thrust lower bound"),
        Field("f_max", 1, "N", "rotor thrust upper bound"),
        Field("t_rot", 1, "s", "rotor first-order time constant (0: no lag)"),
        Field("c_yaw", 1, "m", "yaw moment per unit thrust c = gamma_d / gamma_t"),
        Field("rot_pos", "3*MAX_ROTORS", "m", "rotor positions r_i in body axes, row-major MAX_ROTORS x 3"),
        Field("rot_dir", "3*MAX_ROTORS", "1", "unit thrust directions d_i in body axes, row-major MAX_ROTORS x 3"),
        Field("rot_spin", "MAX_ROTORS", "1", "sign s_i of each rotor's reaction torque"),
        Field("alloc", "6*MAX_ROTORS", "mixed",
              "wrench matrix B, columns [d_i; r_i x d_i + s_i c d_i], row-major 6 x MAX_ROTORS"),
        Field("alloc_pinv", "6*MAX_ROTORS", "mixed",
              "pseudo-inverse of B over its controllable rows, row-major MAX_ROTORS x 6 (zero columns "
              "for wrench rows the layout cannot produce)"),
        Field("chain", "CHAIN_SIZE", "mixed", "the arm, packed by model/chain.py pack_chain"),
    ],
    FIXED,
)
P_G = PARAMS.offset("g")
P_M_HEXA = PARAMS.offset("m_hexa")
P_J_HEXA = PARAMS.offset("J_hexa")
P_M_LOAD = PARAMS.offset("m_load")
P_DRAG_LIN = PARAMS.offset("drag_lin")
P_DRAG_ROT = PARAMS.offset("drag_rot")
P_N_ROT = PARAMS.offset("n_rot")
P_F_MIN = PARAMS.offset("f_min")
P_F_MAX = PARAMS.offset("f_max")
P_T_ROT = PARAMS.offset("t_rot")
P_C_YAW = PARAMS.offset("c_yaw")
P_ROT_POS = PARAMS.offset("rot_pos")
P_ROT_DIR = PARAMS.offset("rot_dir")
P_ROT_SPIN = PARAMS.offset("rot_spin")
P_ALLOC = PARAMS.offset("alloc")
P_ALLOC_PINV = PARAMS.offset("alloc_pinv")
P_CHAIN = PARAMS.offset("chain")
N_PAR = PARAMS.size()


@kernel
def n_joints(par: np.ndarray) -> int:
    """The arm's joint count (0: no arm), from the packed chain in ``par``."""
    return int(par[P_CHAIN + C_N])


DISTURBANCE = Layout(
    "disturbance",
    "Disturbance input ``dist`` of the plants; the loop's wind model overwrites ``wind``.",
    [
        Field("force", 3, "N", "external force on O_h, world axes"),
        Field("torque", 3, "N m", "external torque, body axes"),
        Field("wind", 3, "m/s", "air velocity, world axes"),
    ],
)
D_FORCE = DISTURBANCE.offset("force")
D_TORQUE = DISTURBANCE.offset("torque")
D_WIND = DISTURBANCE.offset("wind")
N_DIST = DISTURBANCE.size()
