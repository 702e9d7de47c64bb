"""From a validated Config to the compiled core's arrays (the numpy edge of the model)."""

from __future__ import annotations

import numpy as np

from aeromanip._jit import python_of
from aeromanip.config.schema import Config
from aeromanip.model import layout as L
from aeromanip.model.chain import CHAIN_SIZE, chain_fk, chain_gravity_torque, kin_size, pack_chain
from aeromanip.model.rotors import wrench_pinv
from aeromanip.vehicle.allocation import allocation_of as _wrench_matrix_of
from aeromanip.vehicle.build import vehicle_spec
from aeromanip.vehicle.spec import VehicleSpec


def rotor_positions(cfg: Config) -> np.ndarray:
    """Rotor positions in body axes, shape (n, 3), m."""
    from aeromanip.vehicle.build import rotor_positions as positions

    return positions(cfg)


def params_of_spec(v: VehicleSpec, cfg: Config, load_attached: bool | None = None) -> np.ndarray:
    """The parameter vector (layout.py) of the vehicle ``v``; environment, drag and load from ``cfg``."""
    r = cfg.rotors
    attached = cfg.load.attached if load_attached is None else load_attached
    n = v.n_rotors
    par = np.zeros(L.N_PAR)
    par[L.P_G] = cfg.environment.gravity
    par[L.P_M_HEXA] = v.body_mass
    par[L.P_J_HEXA : L.P_J_HEXA + 9] = np.array(v.body_inertia, dtype=float).ravel()
    par[L.P_M_LOAD] = cfg.load.mass if attached else 0.0
    par[L.P_DRAG_LIN] = cfg.drag.linear
    par[L.P_DRAG_ROT] = cfg.drag.angular
    par[L.P_N_ROT] = n
    par[L.P_F_MIN] = r.thrust_min
    par[L.P_F_MAX] = r.thrust_max
    par[L.P_T_ROT] = r.time_constant
    par[L.P_C_YAW] = r.yaw_moment_coefficient
    pos = np.array([rot.position for rot in v.rotors], dtype=float).reshape(n, 3)
    dirs = np.array([rot.direction for rot in v.rotors], dtype=float).reshape(n, 3)
    par[L.P_ROT_POS : L.P_ROT_POS + 3 * n] = pos.ravel()
    par[L.P_ROT_DIR : L.P_ROT_DIR + 3 * n] = dirs.ravel()
    par[L.P_ROT_SPIN : L.P_ROT_SPIN + n] = [rot.spin for rot in v.rotors]
    B = _wrench_matrix_of(v.rotors)
    Bfull = np.zeros((6, L.MAX_ROTORS))
    Bfull[:, :n] = B
    par[L.P_ALLOC : L.P_ALLOC + 6 * L.MAX_ROTORS] = Bfull.ravel()
    pinv = np.zeros((L.MAX_ROTORS, 6))
    pinv[:n] = wrench_pinv(B)
    par[L.P_ALLOC_PINV : L.P_ALLOC_PINV + 6 * L.MAX_ROTORS] = pinv.ravel()
    par[L.P_CHAIN : L.P_CHAIN + CHAIN_SIZE] = pack_chain(v.arm, cfg.load.offset)
    return par


def build_params(cfg: Config, load_attached: bool | None = None) -> np.ndarray:
    """The parameter vector (layout.py) of ``cfg``'s vehicle (:func:`aeromanip.vehicle.build.vehicle_spec`:
    body mass and inertia with a URDF root link lumped in, rotors, the arm as a packed chain);
    ``load_attached`` overrides ``load.attached``."""
    return params_of_spec(vehicle_spec(cfg), cfg, load_attached)


def allocation_of(par: np.ndarray) -> np.ndarray:
    """The 6 x n wrench matrix ``B`` stored in a parameter vector."""
    n = int(par[L.P_N_ROT])
    return par[L.P_ALLOC : L.P_ALLOC + 6 * L.MAX_ROTORS].reshape(6, L.MAX_ROTORS)[:, :n].copy()


def pinv_of(par: np.ndarray) -> np.ndarray:
    """The stored pseudo-inverse ``B^+`` (n x 6)."""
    n = int(par[L.P_N_ROT])
    return par[L.P_ALLOC_PINV : L.P_ALLOC_PINV + 6 * L.MAX_ROTORS].reshape(L.MAX_ROTORS, 6)[:n].copy()


def chain_of(par: np.ndarray) -> np.ndarray:
    """The packed chain block of a parameter vector (a view)."""
    return par[L.P_CHAIN : L.P_CHAIN + CHAIN_SIZE]


def n_joints_of(par: np.ndarray) -> int:
    """The arm's joint count stored in ``par``."""
    return int(python_of(L.n_joints)(par))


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
    """The state vector of ``cfg.initial`` (one angle and rate per joint); rotors start at the
    hover trim (:func:`hover_trim`)."""
    ini = cfg.initial
    n = int(par[L.P_N_ROT])
    nj = n_joints_of(par)
    th = np.radians(np.asarray(ini.theta_deg, dtype=float))
    thd = np.radians(np.asarray(ini.theta_rate_deg, dtype=float))
    if th.size != nj or thd.size != nj:
        raise ValueError(f"initial.theta_deg / theta_rate_deg: {th.size} / {thd.size} values for {nj} joints")
    x = np.zeros(L.state_size(n, nj))
    x[L.X_P : L.X_P + 3] = ini.position
    x[L.X_V : L.X_V + 3] = ini.velocity
    x[L.X_Q : L.X_Q + 4] = euler_to_quat(*np.radians(ini.attitude_deg))
    x[L.X_W : L.X_W + 3] = ini.rate
    x[L.X_TH : L.X_TH + nj] = th
    x[L.X_TH + nj : L.X_TH + 2 * nj] = thd
    x[L.X_TH + 2 * nj : L.X_TH + 2 * nj + n] = hover_trim(x, par)
    return x


def hover_trim(x: np.ndarray, par: np.ndarray) -> np.ndarray:
    """Rotor thrusts (N) that hold the weight and cancel the arm's gravity torque at the state's
    arm pose and attitude (bounded allocation of ``[0, 0, m_tot g, -tau_arm]``), so a run starts
    without a rotor-lag transient."""
    from aeromanip.model.rotors import allocate
    from aeromanip.quat import rotmat

    n = int(par[L.P_N_ROT])
    nj = n_joints_of(par)
    kin = np.zeros(kin_size(nj) + 1)
    # once per run: the compiled functions' own code interpreted, not compiled (aeromanip._jit.python_of)
    python_of(chain_fk)(chain_of(par), x[L.X_TH : L.X_TH + nj].copy(), float(par[L.P_M_LOAD]), kin)
    g = par[L.P_G]
    R = np.array(python_of(rotmat)(x[L.X_Q : L.X_Q + 4]))
    tau_arm = np.array(python_of(chain_gravity_torque)(kin, tuple(R.T @ np.array([0.0, 0.0, -g]))))
    m_tot = par[L.P_M_HEXA] + arm_mass_of(par)
    wrench = np.array([0.0, 0.0, m_tot * g, -tau_arm[0], -tau_arm[1], -tau_arm[2]])
    f = np.zeros(n)
    python_of(allocate)(wrench, par, f, np.zeros(2 * n))
    return f


def arm_mass_of(par: np.ndarray) -> float:
    """Links plus the carried load, kg (the compiled ``paper_plant.arm_mass``)."""
    from aeromanip.model.paper_plant import arm_mass

    return float(python_of(arm_mass)(par))
