"""Memory layout of the compiled core: the state vector and the parameter vector.

The compiled functions take plain float64 arrays so that one trajectory, a ``prange`` batch of
thousands, and a Monte Carlo campaign with per-run parameters all use the same code. The index
constants below are module globals, which numba folds into the machine code as constants.

State vector ``x`` (length ``state_size(n_rotors)``), all SI:

====================  ======  =====================================================
slice                 unit    meaning
====================  ======  =====================================================
``X_P:X_P+3``         m       position of the hexacopter centre O_h, world axes
``X_V:X_V+3``         m/s     velocity of O_h, world axes
``X_Q:X_Q+4``         -       attitude quaternion [eta, eps], body to world (Eq. 2-3)
``X_W:X_W+3``         rad/s   body rate omega, body axes
``X_TH:X_TH+2``       rad     joint angles theta1, theta2
``X_THD:X_THD+2``     rad/s   joint rates
``X_F:X_F+n``         N       actual rotor thrusts (first-order lag state)
====================  ======  =====================================================

Parameter vector ``par`` (length ``N_PAR``): see the ``P_*`` constants. ``P_M_LOAD`` is the
mass *currently carried* at the end effector: 0 before a grasp, the load mass after it. A
simulation copies the parameter vector once per run and sets it at the grasp event.
"""

from __future__ import annotations

MAX_ROTORS = 12

# ---- state ----
X_P = 0
X_V = 3
X_Q = 6
X_W = 10
X_TH = 13
X_THD = 15
X_F = 17
N_RIGID = 17  # state entries before the rotor thrusts


def state_size(n_rotors: int) -> int:
    """Length of the state vector for a vehicle with ``n_rotors`` rotors."""
    return N_RIGID + n_rotors


# ---- parameters ----
P_G = 0  # gravity, m/s^2
P_M_HEXA = 1  # body mass, kg
P_J_HEXA = 2  # 9 entries, body inertia about O_h, body axes, row-major, kg m^2
P_M1 = 11  # link 1 mass, kg
P_M2 = 12  # link 2 mass, kg
P_L1 = 13  # link 1 length (joint 1 to joint 2), m
P_L2 = 14  # link 2 length (joint 2 to end effector), m
P_LC1 = 15  # joint 1 to link 1 centre of mass, m
P_LC2 = 16  # joint 2 to link 2 centre of mass, m
P_JC1 = 17  # 3 entries, link 1 principal inertia about its CoM in link axes (x joint axis, y along link), kg m^2
P_JC2 = 20  # 3 entries, link 2, as above
P_PIVOT = 23  # 3 entries, joint 1 position in body axes, m (Eq. 10 has 0)
P_M_LOAD = 26  # mass currently carried at the end effector, kg
P_TAU_J_MAX = 27  # 2 entries, joint torque limits, N m
P_DRAG_LIN = 29  # linear drag coefficient, N s/m (world-frame force -c (v - v_wind))
P_DRAG_ROT = 30  # rotational drag coefficient, N m s (body torque -c omega)
P_N_ROT = 31  # number of rotors (stored as float)
P_F_MIN = 32  # rotor thrust lower bound, N
P_F_MAX = 33  # rotor thrust upper bound, N
P_T_ROT = 34  # rotor first-order time constant, s (0: no lag)
P_C_YAW = 35  # yaw moment per unit thrust c = gamma_d / gamma_t, m
P_ROT_POS = 36  # MAX_ROTORS * 3 entries, rotor positions in body axes, m
P_ROT_SPIN = P_ROT_POS + 3 * MAX_ROTORS  # MAX_ROTORS entries, sign of each rotor's yaw reaction
P_ALLOC = P_ROT_SPIN + MAX_ROTORS  # 4 * MAX_ROTORS, allocation matrix B (Eq. 7), row-major 4 x n_max
P_ALLOC_PINV = P_ALLOC + 4 * MAX_ROTORS  # MAX_ROTORS * 4, pseudo-inverse of B, row-major n_max x 4
N_PAR = P_ALLOC_PINV + 4 * MAX_ROTORS
