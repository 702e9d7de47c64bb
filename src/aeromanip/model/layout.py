"""Memory layout of the compiled core: the state, parameter and disturbance vectors.

The compiled functions take plain float64 arrays so that one trajectory, a ``prange`` batch of
thousands, and a Monte Carlo campaign with per-run parameters all use the same code. Each array
is declared once below as a :class:`~aeromanip.layout.Layout`; the index constants (``X_*``,
``P_*``, ``D_*``) are derived from it as module globals, which numba folds into the machine
code as constants. The tables are in docs/layouts.md (generated from these declarations).

``P_M_LOAD`` is the mass *currently carried* at the end effector: 0 before a grasp, the load
mass after it. A simulation copies the parameter vector once per run and sets it at the grasp
event.
"""

from __future__ import annotations

from aeromanip.layout import Field, Layout

MAX_ROTORS = 12
# The paper's arm has two revolute joints. The joint fields are declared with the width
# "n_joints" and this value given as a *fixed* size, so their offsets stay compile-time
# constants. A general chain would drop "n_joints" from FIXED (a run-time size, like n_rotors)
# and move the joint fields behind the fixed ones (compiled code then offsets them by n_joints).
N_JOINTS = 2
FIXED = {"MAX_ROTORS": MAX_ROTORS, "n_joints": N_JOINTS}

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
X_THD = STATE.offset("theta_dot")
X_F = STATE.offset("rotor_thrust")
N_RIGID = STATE.fixed_size()  # state entries before the rotor thrusts


def state_size(n_rotors: int) -> int:
    """Length of the state vector for a vehicle with ``n_rotors`` rotors."""
    return STATE.size(n_rotors=n_rotors)


PARAMS = Layout(
    "params",
    "Plant parameter vector ``par`` (and the controller's model of it, ``mpar``). The rotor "
    "fields have room for MAX_ROTORS rotors; the first ``n_rot`` are used.",
    [
        Field("g", 1, "m/s^2", "gravity"),
        Field("m_hexa", 1, "kg", "body mass"),
        Field("J_hexa", 9, "kg m^2", "body inertia about O_h, body axes, row-major"),
        # per-link fields: a general chain would declare them per joint ("n_joints" wide)
        Field("m1", 1, "kg", "link 1 mass"),
        Field("m2", 1, "kg", "link 2 mass"),
        Field("l1", 1, "m", "link 1 length (joint 1 to joint 2)"),
        Field("l2", 1, "m", "link 2 length (joint 2 to end effector)"),
        Field("lc1", 1, "m", "joint 1 to link 1 centre of mass"),
        Field("lc2", 1, "m", "joint 2 to link 2 centre of mass"),
        Field("Jc1", 3, "kg m^2", "link 1 principal inertia about its CoM in link axes (x joint axis, y along link)"),
        Field("Jc2", 3, "kg m^2", "link 2 principal inertia, as above"),
        Field("pivot", 3, "m", "joint 1 position in body axes (Eq. 10 has 0)"),
        Field("m_load", 1, "kg", "mass currently carried at the end effector"),
        Field("tau_j_max", "n_joints", "N m", "joint torque limits"),
        Field("drag_lin", 1, "N s/m", "linear drag coefficient (world-frame force -c (v - v_wind))"),
        Field("drag_rot", 1, "N m s", "rotational drag coefficient (body torque -c omega)"),
        Field("n_rot", 1, "1", "number of rotors (stored as float)"),
        Field("f_min", 1, "N", "rotor thrust lower bound"),
        Field("f_max", 1, "N", "rotor thrust upper bound"),
        Field("t_rot", 1, "s", "rotor first-order time constant (0: no lag)"),
        Field("c_yaw", 1, "m", "yaw moment per unit thrust c = gamma_d / gamma_t"),
        Field("rot_pos", "3*MAX_ROTORS", "m", "rotor positions in body axes, row-major MAX_ROTORS x 3"),
        Field("rot_spin", "MAX_ROTORS", "1", "sign of each rotor's yaw reaction"),
        Field("alloc", "4*MAX_ROTORS", "mixed", "allocation matrix B (Eq. 7), row-major 4 x MAX_ROTORS"),
        Field("alloc_pinv", "4*MAX_ROTORS", "mixed", "pseudo-inverse of B, row-major MAX_ROTORS x 4"),
    ],
    FIXED,
)
P_G = PARAMS.offset("g")
P_M_HEXA = PARAMS.offset("m_hexa")
P_J_HEXA = PARAMS.offset("J_hexa")
P_M1 = PARAMS.offset("m1")
P_M2 = PARAMS.offset("m2")
P_L1 = PARAMS.offset("l1")
P_L2 = PARAMS.offset("l2")
P_LC1 = PARAMS.offset("lc1")
P_LC2 = PARAMS.offset("lc2")
P_JC1 = PARAMS.offset("Jc1")
P_JC2 = PARAMS.offset("Jc2")
P_PIVOT = PARAMS.offset("pivot")
P_M_LOAD = PARAMS.offset("m_load")
P_TAU_J_MAX = PARAMS.offset("tau_j_max")
P_DRAG_LIN = PARAMS.offset("drag_lin")
P_DRAG_ROT = PARAMS.offset("drag_rot")
P_N_ROT = PARAMS.offset("n_rot")
P_F_MIN = PARAMS.offset("f_min")
P_F_MAX = PARAMS.offset("f_max")
P_T_ROT = PARAMS.offset("t_rot")
P_C_YAW = PARAMS.offset("c_yaw")
P_ROT_POS = PARAMS.offset("rot_pos")
P_ROT_SPIN = PARAMS.offset("rot_spin")
P_ALLOC = PARAMS.offset("alloc")
P_ALLOC_PINV = PARAMS.offset("alloc_pinv")
N_PAR = PARAMS.size()

DISTURBANCE = Layout(
    "disturbance",
    "Disturbance input ``dist`` of the plants; the loop's wind model overwrites ``wind``.",
    [
        Field("force", 3, "N", "external force on O_h, world axes"),
        Field("torque", 3, "N m", "external torque, body axes"),
        Field("wind", 3, "m/s", "air velocity, world axes"),
    ],
)
# model/paper_plant.py still types its own D_* (not this module's file); tests/test_layouts.py
# checks that they equal these.
D_FORCE = DISTURBANCE.offset("force")
D_TORQUE = DISTURBANCE.offset("torque")
D_WIND = DISTURBANCE.offset("wind")
N_DIST = DISTURBANCE.size()
