"""Memory layout of the compiled controllers: gain vector ``cpar`` and state vector ``cst``.

Like the plant's parameter vector, the controller's gains are a flat float64 array so that a
batch of runs can carry one row per run. The controller's *model* of the vehicle (masses,
inertias, arm geometry, a grasped load it is told of) is a separate plant parameter vector
``mpar`` built by :func:`aeromanip.model.params.build_params`, which may differ from the
plant's own (model mismatch).

Gains ``cpar`` (see :mod:`aeromanip.control.gains` for how they are filled):
"""

from __future__ import annotations

# ---- controller kinds (C_KIND) ----
KIND_BACKSTEPPING = 0
KIND_PD = 1
KIND_BACKSTEPPING_FF = 2  # backstepping plus the feed-forward of the arm's reaction (full model)
CONTROLLER_KINDS = {"backstepping": KIND_BACKSTEPPING, "pd": KIND_PD, "backstepping-ff": KIND_BACKSTEPPING_FF}

# ---- gains ----
C_KIND = 0  # which attitude law
C_KP_POS = 1  # 3, position loop proportional gains, 1/s^2 (world x, y, z)
C_KD_POS = 4  # 3, derivative gains, 1/s
C_KI_POS = 7  # 3, integral gains, 1/s^3
C_I_LIM = 10  # 3, anti-windup: |Ki * integral| <= limit, m/s^2
C_TILT_MAX = 13  # tilt limit of the desired thrust direction, rad
C_AZ_MIN = 14  # lowest vertical desired acceleration a_d.e3, m/s^2 (keeps thrust upward)
C_K1 = 15  # 3, backstepping K1 (diagonal), 1/s
C_K2 = 18  # 3, backstepping K2 (diagonal), N m s
C_KP_ATT = 21  # 9, PD proportional gain matrix (row-major), N m
C_KD_ATT = 30  # 9, PD derivative gain matrix (row-major), N m s
C_WN_RATE = 39  # Eq. 38 command filter natural frequency, rad/s
C_XI_RATE = 40  # Eq. 38 damping ratio
C_PHI_RATE = 41  # 4, Eq. 38 exact one-step transition matrix over C_DT_ATT (row-major 2x2)
C_WN_QUAT = 45  # Eq. 39 quaternion filter natural frequency, rad/s
C_XI_QUAT = 46  # Eq. 39 damping ratio
C_KP_ARM = 47  # computed-torque proportional gain, 1/s^2
C_KD_ARM = 48  # computed-torque derivative gain, 1/s
C_USE_JDOT = 49  # 1: keep the J_dot terms of Eq. 31/36; 0: drop them (ablation)
C_USE_TAU_ARM_FF = 50  # 1: keep the -tau_arm feed-forward of Eq. 36; 0: drop it
C_USE_RATE_FILTER = 51  # 1: omega_c, omega_c_dot from the Eq. 38 filter; 0: omega_c = omega_c^o, analytic omega_c_dot
C_USE_QUAT_FILTER = 52  # 1: q_d, omega_d, omega_d_dot from the Eq. 39 filter; 0: q_d = q_d^o, omega_d = 0
C_DT_ATT = 53  # attitude (and arm) update period, s
C_DT_POS = 54  # position update period, s
N_CPAR = 55

# ---- controller state ----
S_INT = 0  # 3, position error integral, m s
S_WC = 3  # 3, Eq. 38 filter x1 = omega_c, rad/s
S_WC_DOT = 6  # 3, Eq. 38 filter x2 = omega_c_dot, rad/s^2
S_QD = 9  # 4, Eq. 39 filter quaternion q_d
S_WD = 13  # 3, Eq. 39 filter omega_d, rad/s
S_WD_DOT = 16  # 3, omega_d_dot at the last update, rad/s^2
S_QD_RAW = 19  # 4, unfiltered desired attitude q_d^o from the position loop (zero-order hold)
S_FTOT = 23  # collective thrust command from the position loop, N (zero-order hold)
S_INIT = 24  # 0 until the first update has initialised the filters at their inputs
S_THDD_REF = 25  # 2, the arm's reference joint acceleration at the last arm update, rad/s^2
N_CST = 27
