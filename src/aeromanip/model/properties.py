"""Mass properties and hover trim of any vehicle at an arm pose (the numpy edge for users).

Computed from the vehicle description (:func:`aeromanip.vehicle.build.vehicle_spec`): the arm's
quantities from the compiled chain (:mod:`aeromanip.model.chain`: ``m_arm``, ``zeta``,
``J_tot``, ``tau_arm``, the end effector, Eq. 8-12 corrected, for any serial arm) and the hover
thrusts from the vehicle's 6 x n wrench matrix by bounded least squares
(:func:`aeromanip.vehicle.allocation.bounded_least_squares`), so tilted rotors are handled too.
It reads no compiled parameter vector, so it does not change when that layout does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeromanip._jit import python_of
from aeromanip.config.schema import Config
from aeromanip.model import chain as C
from aeromanip.vehicle import allocation as alloc
from aeromanip.vehicle.build import vehicle_spec

HOVER_RTOL = 1e-6  # relative wrench residual below which the hover is met within the bounds


@dataclass(frozen=True)
class MassProperties:
    """What a user sizing a vehicle needs at one arm pose, level hover (SI units, body axes)."""

    theta: np.ndarray  # joint angles, rad, shape (n_joints,)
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
    end_effector: np.ndarray  # m, shape (3,) (Eq. 10c corrected); zeros without an arm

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
    """Mass properties at joint angles ``theta`` (rad, one per joint) in level hover;
    ``load_attached`` overrides ``load.attached`` (the load sits at the end effector plus ``load.offset``).

    ``hover_thrust_per_rotor`` solves ``B f = [0, 0, m_tot g, -tau_arm]`` (body axes: force, then
    torque about O_h) within the thrust bounds. Raises ValueError for a wrong number of angles."""
    v = vehicle_spec(cfg)
    th = np.ascontiguousarray(theta, dtype=float).reshape(-1)
    if th.size != v.n_joints:
        raise ValueError(f"theta: {th.size} angles for {v.n_joints} joints")
    attached = cfg.load.attached if load_attached is None else load_attached
    m_load = cfg.load.mass if attached and v.arm is not None else 0.0
    chain = C.pack_chain(v.arm, cfg.load.offset)  # an attached load rides at its offset
    kin = np.zeros(C.KIN_SIZE)
    # once per call: the compiled functions' own code interpreted, not compiled (aeromanip._jit.python_of)
    python_of(C.chain_fk)(chain, th, m_load, kin)
    g = cfg.environment.gravity
    m_arm = python_of(C.chain_mass)(kin)
    m_tot = v.body_mass + m_arm
    zeta = np.array(python_of(C.chain_com)(kin)) if m_arm > 0 else np.zeros(3)
    J_tot = np.array(v.body_inertia, dtype=float) + np.array(python_of(C.chain_inertia)(kin))
    tau_arm = np.array(python_of(C.chain_gravity_torque)(kin, (0.0, 0.0, -g)))  # level hover: g_body = R^T (-g e3)
    B = alloc.allocation_of(v.rotors)
    lo, hi = cfg.rotors.thrust_min, cfg.rotors.thrust_max
    w = np.concatenate([[0.0, 0.0, m_tot * g], -tau_arm])
    f, res = alloc.bounded_least_squares(B, w, lo, hi)
    return MassProperties(
        theta=th,
        load_attached=bool(m_load > 0),
        m_tot=float(m_tot),
        zeta=zeta,
        com_total=zeta * m_arm / m_tot,
        J_tot=J_tot,
        tau_arm=tau_arm,
        hover_thrust_per_rotor=f,
        hover_feasible=bool(res <= HOVER_RTOL * max(1.0, float(np.linalg.norm(w)))),
        thrust_margin_low=float(f.min() - lo),
        thrust_margin_high=float(hi - f.max()),
        end_effector=kin[C.K_PEE : C.K_PEE + 3].copy(),
    )
