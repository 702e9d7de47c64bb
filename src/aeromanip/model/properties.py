"""Mass properties and hover trim of a vehicle at an arm pose (the numpy edge for users)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeromanip.config.schema import Config
from aeromanip.model import layout as L
from aeromanip.model.arm import arm_com, arm_gravity_torque, arm_mass, arm_positions, arm_trig, inertia_total
from aeromanip.model.params import build_params
from aeromanip.model.rotors import allocate
from aeromanip.quat import rotmat


@dataclass(frozen=True)
class MassProperties:
    """What a user sizing a vehicle needs at one arm pose, level hover (SI units, body axes)."""

    theta: np.ndarray  # joint angles, rad, shape (2,)
    load_attached: bool
    m_tot: float  # total mass, kg
    zeta: np.ndarray  # CoM of arm (and load) relative to O_h, m, shape (3,) (Eq. 9)
    com_total: np.ndarray  # CoM of the whole vehicle relative to O_h, m, shape (3,)
    J_tot: np.ndarray  # inertia about O_h, kg m^2, shape (3, 3) (Eq. 11-12 corrected)
    tau_arm: np.ndarray  # arm gravity torque in level hover, N m, shape (3,) (Eq. 8 corrected)
    hover_thrust_per_rotor: np.ndarray  # N, shape (n,): holds weight and cancels tau_arm
    hover_feasible: bool  # the hover wrench is met within the thrust bounds
    thrust_margin_low: float  # N, smallest hover thrust minus thrust_min
    thrust_margin_high: float  # N, thrust_max minus largest hover thrust
    end_effector: np.ndarray  # m, shape (3,) (Eq. 10c corrected)

    def as_json(self) -> dict:
        """Plain JSON types, keys as documented for ``aeromanip inspect --json``."""
        return {
            "theta_deg": np.degrees(self.theta).tolist(),
            "load_attached": self.load_attached,
            "m_tot": self.m_tot,
            "zeta": self.zeta.tolist(),
            "com_total": self.com_total.tolist(),
            "J_tot": self.J_tot.tolist(),
            "tau_arm": self.tau_arm.tolist(),
            "hover_thrust_per_rotor": self.hover_thrust_per_rotor.tolist(),
            "hover_feasible": self.hover_feasible,
            "thrust_margin_low": self.thrust_margin_low,
            "thrust_margin_high": self.thrust_margin_high,
            "end_effector": self.end_effector.tolist(),
        }


def mass_properties(cfg: Config, theta: np.ndarray, load_attached: bool | None = None) -> MassProperties:
    """Mass properties at joint angles ``theta`` (rad) in level hover.

    ``hover_thrust_per_rotor`` solves Eq. 7 for ``[m_tot g, -tau_arm]`` with the bounded
    allocation of :func:`aeromanip.model.rotors.allocate`.
    """
    par = build_params(cfg, load_attached)
    th = np.asarray(theta, dtype=float)
    trig = arm_trig(th)
    rho = arm_positions(trig, par)
    zeta = np.array(arm_com(par, rho))
    m_t = arm_mass(par)
    m_tot = par[L.P_M_HEXA] + m_t
    g = par[L.P_G]
    R = rotmat((1.0, 0.0, 0.0, 0.0))
    tau_arm = np.array(arm_gravity_torque(R, tuple(zeta), m_t, g))
    n = int(par[L.P_N_ROT])
    f = np.zeros(n)
    flags = allocate(np.array([m_tot * g, -tau_arm[0], -tau_arm[1], -tau_arm[2]]), par, f, np.zeros(2 * n))
    return MassProperties(
        theta=th,
        load_attached=bool(par[L.P_M_LOAD] > 0),
        m_tot=float(m_tot),
        zeta=zeta,
        com_total=zeta * m_t / m_tot,
        J_tot=np.array(inertia_total(trig, par, rho)),
        tau_arm=tau_arm,
        hover_thrust_per_rotor=f,
        hover_feasible=flags == 0,
        thrust_margin_low=float(f.min() - par[L.P_F_MIN]),
        thrust_margin_high=float(par[L.P_F_MAX] - f.max()),
        end_effector=np.array(rho[2]),
    )
