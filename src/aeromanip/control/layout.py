"""Memory layout of the compiled controllers: gain vector ``cpar`` and state vector ``cst``.

Like the plant's parameter vector, the controller's gains are a flat float64 array so that a
batch of runs can carry one row per run. The controller's *model* of the vehicle (masses,
inertias, arm geometry, a grasped load it is told of) is a separate plant parameter vector
``mpar`` built by :func:`aeromanip.model.params.build_params`, which may differ from the
plant's own (model mismatch).

Both are declared once below (:class:`~aeromanip.layout.Layout`); the ``C_*`` and ``S_*``
constants derive from the declarations, the tables are in docs/layouts.md. How the gains are
filled: :mod:`aeromanip.control.gains`.
"""

from __future__ import annotations

from aeromanip.layout import Field, Layout
from aeromanip.model.layout import FIXED

# ---- controller kinds (C_KIND) ----
KIND_BACKSTEPPING = 0
KIND_PD = 1
KIND_BACKSTEPPING_FF = 2  # backstepping plus the feed-forward of the arm's reaction (full model)
KIND_PD_FF = 3  # the PD plus the -tau_arm gravity feed-forward of Eq. 36 (attribution)
KIND_BACKSTEPPING_ADAPTIVE = 4  # backstepping on a model that learns the load and the links' CoM (adaptive.py)
CONTROLLER_KINDS = {
    "backstepping": KIND_BACKSTEPPING,
    "pd": KIND_PD,
    "backstepping-ff": KIND_BACKSTEPPING_FF,
    "pd-ff": KIND_PD_FF,
    "backstepping-adaptive": KIND_BACKSTEPPING_ADAPTIVE,
}

GAINS = Layout(
    "gains",
    "Controller gain vector ``cpar``.",
    [
        Field("kind", 1, "1", "which attitude law (KIND_*)"),
        Field("kp_pos", 3, "1/s^2", "position loop proportional gains (world x, y, z)"),
        Field("kd_pos", 3, "1/s", "position loop derivative gains"),
        Field("ki_pos", 3, "1/s^3", "position loop integral gains"),
        Field("i_lim", 3, "m/s^2", "anti-windup: |Ki * integral| <= limit"),
        Field("tilt_max", 1, "rad", "tilt limit of the desired thrust direction"),
        Field("az_min", 1, "m/s^2", "lowest vertical desired acceleration a_d.e3 (keeps thrust upward)"),
        Field("k1", 3, "1/s", "backstepping K1 (diagonal)"),
        Field("k2", 3, "N m s", "backstepping K2 (diagonal)"),
        Field("kp_att", 9, "N m", "PD proportional gain matrix (row-major)"),
        Field("kd_att", 9, "N m s", "PD derivative gain matrix (row-major)"),
        Field("wn_rate", 1, "rad/s", "Eq. 38 command filter natural frequency"),
        Field("xi_rate", 1, "1", "Eq. 38 damping ratio"),
        Field("phi_rate", 4, "mixed", "Eq. 38 exact one-step transition matrix over dt_att (row-major 2x2)"),
        Field("wn_quat", 1, "rad/s", "Eq. 39 quaternion filter natural frequency"),
        Field("xi_quat", 1, "1", "Eq. 39 damping ratio"),
        # one gain for all joints: a general chain may keep them shared or make them "n_joints" wide
        Field("kp_arm", 1, "1/s^2", "computed-torque proportional gain"),
        Field("kd_arm", 1, "1/s", "computed-torque derivative gain"),
        Field("use_jdot", 1, "1", "1: keep the J_dot terms of Eq. 31/36; 0: drop them (ablation)"),
        Field("use_tau_arm_ff", 1, "1", "1: keep the -tau_arm feed-forward of Eq. 36; 0: drop it"),
        Field("use_rate_filter", 1, "1",
              "1: omega_c, omega_c_dot from the Eq. 38 filter; 0: omega_c = omega_c^o, analytic omega_c_dot"),
        Field("use_quat_filter", 1, "1",
              "1: q_d, omega_d, omega_d_dot from the Eq. 39 filter; 0: q_d = q_d^o, omega_d = 0"),
        Field("dt_att", 1, "s", "attitude (and arm) update period"),
        Field("dt_pos", 1, "s", "position update period"),
        # backstepping-adaptive (control/adaptive.py); zero for the other kinds
        Field("adapt_lambda", 1, "1/s",
              "s = e_dot + lambda e, thd_r = thd_d - lambda e: slower root of s^2 + kd s + kp (adaptive.py Eq. A1)"),
        Field("gamma_load", 1, "kg s^2/m^2",
              "adaptation gain of the carried load's mass (Eq. A4): control.adaptive.gamma_load / m_ref"),
        Field("gamma_link", 1, "kg s^2",
              "adaptation gain of each link's first-moment error (Eq. A4): control.adaptive.gamma_link / m_ref"),
        Field("load_mass_max", 1, "kg", "projection bound: 0 <= load mass estimate <= this"),
        Field("link_moment_max", 1, "kg m", "projection bound: |link first-moment error estimate| <= this"),
        Field("com_nominal", "3*MAX_JOINTS", "m",
              "each link's CoM in its frame as the controller's config gives it (first 3 n_joints used)"),
        # issue 12's load offset, composite thrust channel and body mass: appended, the older offsets kept
        Field("gamma_load_moment", 1, "kg s^2",
              "adaptation gain of the carried load's first moment about the end effector (Eq. A4): "
              "control.adaptive.gamma_load_moment / m_ref"),
        Field("load_offset_max", 1, "m", "projection bound: |load CoM offset estimate| <= this"),
        Field("load_offset_nominal", 3, "m",
              "the load's CoM offset from the end effector (tip link's frame) as the controller's config gives it"),
        Field("thrust_gain", 1, "s^3/m^2",
              "weight of the vertical-force prediction error in the mass laws (Eq. A8): "
              "control.adaptive.thrust_rate / g^2"),
        Field("thrust_filter", 1, "s", "time constant of each of the two first-order stages of Eq. A7's filter H"),
        Field("body_mass_error_max", 1, "kg", "projection bound: |body mass error estimate| <= this"),
        Field("body_mass_nominal", 1, "kg", "the body's mass as the controller's config gives it"),
    ],
    FIXED,
)
C_KIND = GAINS.offset("kind")
C_KP_POS = GAINS.offset("kp_pos")
C_KD_POS = GAINS.offset("kd_pos")
C_KI_POS = GAINS.offset("ki_pos")
C_I_LIM = GAINS.offset("i_lim")
C_TILT_MAX = GAINS.offset("tilt_max")
C_AZ_MIN = GAINS.offset("az_min")
C_K1 = GAINS.offset("k1")
C_K2 = GAINS.offset("k2")
C_KP_ATT = GAINS.offset("kp_att")
C_KD_ATT = GAINS.offset("kd_att")
C_WN_RATE = GAINS.offset("wn_rate")
C_XI_RATE = GAINS.offset("xi_rate")
C_PHI_RATE = GAINS.offset("phi_rate")
C_WN_QUAT = GAINS.offset("wn_quat")
C_XI_QUAT = GAINS.offset("xi_quat")
C_KP_ARM = GAINS.offset("kp_arm")
C_KD_ARM = GAINS.offset("kd_arm")
C_USE_JDOT = GAINS.offset("use_jdot")
C_USE_TAU_ARM_FF = GAINS.offset("use_tau_arm_ff")
C_USE_RATE_FILTER = GAINS.offset("use_rate_filter")
C_USE_QUAT_FILTER = GAINS.offset("use_quat_filter")
C_DT_ATT = GAINS.offset("dt_att")
C_DT_POS = GAINS.offset("dt_pos")
C_ADAPT_LAMBDA = GAINS.offset("adapt_lambda")
C_GAMMA_LOAD = GAINS.offset("gamma_load")
C_GAMMA_LINK = GAINS.offset("gamma_link")
C_LOAD_MASS_MAX = GAINS.offset("load_mass_max")
C_GAMMA_LOAD_MOMENT = GAINS.offset("gamma_load_moment")
C_LOAD_OFFSET_MAX = GAINS.offset("load_offset_max")
C_LOAD_OFFSET_NOM = GAINS.offset("load_offset_nominal")
C_THRUST_GAIN = GAINS.offset("thrust_gain")
C_THRUST_FILTER = GAINS.offset("thrust_filter")
C_BODY_MASS_ERR_MAX = GAINS.offset("body_mass_error_max")
C_BODY_MASS_NOM = GAINS.offset("body_mass_nominal")
C_LINK_MOMENT_MAX = GAINS.offset("link_moment_max")
C_COM_NOM = GAINS.offset("com_nominal")
N_CPAR = GAINS.size()

CONTROLLER_STATE = Layout(
    "controller_state",
    "Controller state vector ``cst``: filter states and the zero-order holds between updates.",
    [
        Field("integral", 3, "m s", "position error integral"),
        Field("wc", 3, "rad/s", "Eq. 38 filter x1 = omega_c"),
        Field("wc_dot", 3, "rad/s^2", "Eq. 38 filter x2 = omega_c_dot"),
        Field("qd", 4, "1", "Eq. 39 filter quaternion q_d"),
        Field("wd", 3, "rad/s", "Eq. 39 filter omega_d"),
        Field("wd_dot", 3, "rad/s^2", "omega_d_dot at the last update"),
        Field("qd_raw", 4, "1", "unfiltered desired attitude q_d^o from the position loop (zero-order hold)"),
        Field("f_tot", 1, "N", "collective thrust command from the position loop (zero-order hold)"),
        Field("init", 1, "1", "0 until the first update has initialised the filters at their inputs"),
        Field("thdd_ref", "MAX_JOINTS", "rad/s^2",
              "the arm's reference joint acceleration at the last arm update (first n_joints used)"),
        # backstepping-adaptive (control/adaptive.py)
        Field("gripper", 1, "1", "1 while the gripper reports closed (the simulation loop sets it)"),
        Field("gripper_seen", 1, "1", "the gripper state at the last arm update (edges reset the load estimate)"),
        Field("est_init", 1, "1", "0 until the first arm update has started the estimates"),
        Field("load_mass_est", 1, "kg", "estimate of the carried load's mass (0 with the gripper open)"),
        Field("link_moment_est", "MAX_JOINTS", "kg m",
              "estimate of each link's first-moment error along its nominal CoM direction (first n_joints used)"),
        # appended (issue 12's load offset, thrust channel, anti-windup): the older offsets kept
        Field("load_moment_est", 3, "kg m",
              "estimate of the carried load's first moment about the end effector, tip link's frame "
              "(mass times CoM offset; 0 with the gripper open)"),
        Field("body_mass_est", 1, "kg", "estimate of the body's mass error (learned from the thrust while open)"),
        Field("arm_saturated", 1, "1", "1 if the last arm update's torque reached a joint limit (anti-windup)"),
        Field("thrust_filter_state", 16, "mixed",
              "Eq. A7's filter H: two stages each of v_z (m/s), the vertical force (N), gravity (m/s^2), the "
              "links' vertical first moment (kg m), the load's regressors (R p_ee)_z (m) and (R R_tip)_z (3, 1); "
              "restarted at every gripper edge"),
    ],
    FIXED,
)
S_INT = CONTROLLER_STATE.offset("integral")
S_WC = CONTROLLER_STATE.offset("wc")
S_WC_DOT = CONTROLLER_STATE.offset("wc_dot")
S_QD = CONTROLLER_STATE.offset("qd")
S_WD = CONTROLLER_STATE.offset("wd")
S_WD_DOT = CONTROLLER_STATE.offset("wd_dot")
S_QD_RAW = CONTROLLER_STATE.offset("qd_raw")
S_FTOT = CONTROLLER_STATE.offset("f_tot")
S_INIT = CONTROLLER_STATE.offset("init")
S_THDD_REF = CONTROLLER_STATE.offset("thdd_ref")
S_GRIPPER = CONTROLLER_STATE.offset("gripper")
S_GRIPPER_SEEN = CONTROLLER_STATE.offset("gripper_seen")
S_EST_INIT = CONTROLLER_STATE.offset("est_init")
S_LOAD_EST = CONTROLLER_STATE.offset("load_mass_est")
S_LOAD_MOMENT_EST = CONTROLLER_STATE.offset("load_moment_est")
S_BODY_MASS_EST = CONTROLLER_STATE.offset("body_mass_est")
S_ARM_SAT = CONTROLLER_STATE.offset("arm_saturated")
S_THRUST_FILT = CONTROLLER_STATE.offset("thrust_filter_state")
S_LINK_EST = CONTROLLER_STATE.offset("link_moment_est")
N_CST = CONTROLLER_STATE.size()

REFERENCE = Layout(
    "reference",
    "Position loop reference ``ref`` (sim.references.position_reference fills it).",
    [
        Field("position", 3, "m", "reference for O_h, world axes", dataset="position_reference"),
        Field("velocity", 3, "m/s", "feed-forward velocity", dataset="velocity_reference"),
        Field("acceleration", 3, "m/s^2", "feed-forward acceleration", dataset="acceleration_reference"),
        Field("yaw", 1, "rad", "desired yaw", dataset="yaw_reference"),
    ],
)

# the position loop reads the reference with these; sim/references.py fills it with them
R_POSITION = REFERENCE.offset("position")
R_VELOCITY = REFERENCE.offset("velocity")
R_ACCELERATION = REFERENCE.offset("acceleration")
R_YAW = REFERENCE.offset("yaw")
N_REF = REFERENCE.size()
