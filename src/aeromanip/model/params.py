"""From a validated Config to the compiled core's arrays (the numpy edge of the model)."""

from __future__ import annotations

import numpy as np

from aeromanip.config.schema import Config
from aeromanip.model import layout as L
from aeromanip.model.rotors import allocation_matrix, hexacopter_positions


def rotor_positions(cfg: Config) -> np.ndarray:
    """Rotor positions in body axes, shape (n, 3), m."""
    return hexacopter_positions(cfg.rotors.radius, np.array(cfg.rotors.angles_deg))


def build_params(cfg: Config, load_attached: bool | None = None) -> np.ndarray:
    """The parameter vector (layout.py) of ``cfg``; ``load_attached`` overrides ``load.attached``."""
    r = cfg.rotors
    attached = cfg.load.attached if load_attached is None else load_attached
    n = len(r.angles_deg)
    par = np.zeros(L.N_PAR)
    par[L.P_G] = cfg.environment.gravity
    par[L.P_M_HEXA] = cfg.body.mass
    par[L.P_J_HEXA : L.P_J_HEXA + 9] = np.array(cfg.body.inertia).ravel()
    l1, l2 = cfg.arm.link1, cfg.arm.link2
    par[L.P_M1], par[L.P_M2] = l1.mass, l2.mass
    par[L.P_L1], par[L.P_L2] = l1.length, l2.length
    par[L.P_LC1], par[L.P_LC2] = l1.com, l2.com
    par[L.P_JC1 : L.P_JC1 + 3] = l1.inertia
    par[L.P_JC2 : L.P_JC2 + 3] = l2.inertia
    par[L.P_PIVOT : L.P_PIVOT + 3] = cfg.arm.pivot
    par[L.P_M_LOAD] = cfg.load.mass if attached else 0.0
    par[L.P_TAU_J_MAX : L.P_TAU_J_MAX + 2] = cfg.arm.torque_limit
    par[L.P_DRAG_LIN] = cfg.drag.linear
    par[L.P_DRAG_ROT] = cfg.drag.angular
    par[L.P_N_ROT] = n
    par[L.P_F_MIN] = r.thrust_min
    par[L.P_F_MAX] = r.thrust_max
    par[L.P_T_ROT] = r.time_constant
    par[L.P_C_YAW] = r.yaw_moment_coefficient
    pos = rotor_positions(cfg)
    par[L.P_ROT_POS : L.P_ROT_POS + 3 * n] = pos.ravel()
    par[L.P_ROT_SPIN : L.P_ROT_SPIN + n] = r.spin
    B = allocation_matrix(pos, r.spin, r.yaw_moment_coefficient)
    Bfull = np.zeros((4, L.MAX_ROTORS))
    Bfull[:, :n] = B
    par[L.P_ALLOC : L.P_ALLOC + 4 * L.MAX_ROTORS] = Bfull.ravel()
    pinv = np.zeros((L.MAX_ROTORS, 4))
    pinv[:n] = B.T @ np.linalg.inv(B @ B.T)
    par[L.P_ALLOC_PINV : L.P_ALLOC_PINV + 4 * L.MAX_ROTORS] = pinv.ravel()
    return par


def allocation_of(par: np.ndarray) -> np.ndarray:
    """The 4 x n allocation matrix stored in a parameter vector."""
    n = int(par[L.P_N_ROT])
    return par[L.P_ALLOC : L.P_ALLOC + 4 * L.MAX_ROTORS].reshape(4, L.MAX_ROTORS)[:, :n].copy()


def euler_to_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion of Z-Y-X (yaw, pitch, roll) Euler angles in rad, scalar first."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def initial_state(cfg: Config, par: np.ndarray) -> np.ndarray:
    """The state vector of ``cfg.initial``; rotors start at the hover trim (:func:`hover_trim`)."""
    ini = cfg.initial
    n = int(par[L.P_N_ROT])
    x = np.zeros(L.state_size(n))
    x[L.X_P : L.X_P + 3] = ini.position
    x[L.X_V : L.X_V + 3] = ini.velocity
    x[L.X_Q : L.X_Q + 4] = euler_to_quat(*np.radians(ini.attitude_deg))
    x[L.X_W : L.X_W + 3] = ini.rate
    x[L.X_TH : L.X_TH + 2] = np.radians(ini.theta_deg)
    x[L.X_THD : L.X_THD + 2] = np.radians(ini.theta_rate_deg)
    x[L.X_F : L.X_F + n] = hover_trim(x, par)
    return x


def hover_trim(x: np.ndarray, par: np.ndarray) -> np.ndarray:
    """Rotor thrusts (N) that hold the weight and cancel the arm's gravity torque at the state's
    arm pose and attitude (bounded allocation), so a run starts without a rotor-lag transient."""
    from aeromanip.model.arm import arm_com, arm_gravity_torque, arm_mass, arm_positions, arm_trig
    from aeromanip.model.rotors import allocate
    from aeromanip.quat import rotmat

    n = int(par[L.P_N_ROT])
    rho = arm_positions(arm_trig(x[L.X_TH : L.X_TH + 2]), par)
    m_t = arm_mass(par)
    g = par[L.P_G]
    R = rotmat(x[L.X_Q : L.X_Q + 4])
    tau_arm = arm_gravity_torque(R, arm_com(par, rho), m_t, g)
    wrench = np.array([(par[L.P_M_HEXA] + m_t) * g, -tau_arm[0], -tau_arm[1], -tau_arm[2]])
    f = np.zeros(n)
    allocate(wrench, par, f, np.zeros(2 * n))
    return f
