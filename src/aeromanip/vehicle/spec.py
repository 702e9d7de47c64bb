"""A vehicle as data: rotors as a list, the arm as a serial chain of revolute joints.

These frozen dataclasses are the one description every part of the general core reads: the
compiled model packs them into flat arrays (:mod:`aeromanip.model.chain`), the TOML and URDF
readers build them (:mod:`aeromanip.vehicle`), and the MuJoCo model is made from them. All SI,
body axes unless said otherwise (shared/design/general-core.md).

Frames of the arm. The chain's root frame is the body frame moved to ``ArmSpec.pivot`` (axes
parallel). Joint ``k``'s frame is its parent's frame (the root for ``k = 0``, link ``k - 1``'s
frame otherwise) moved by the fixed ``origin_xyz`` and turned by ``origin_rpy`` (roll, pitch,
yaw about the parent's fixed x, y, z axes, as URDF: ``R = Rz(yaw) Ry(pitch) Rx(roll)``), then
turned by ``theta_k`` about the unit ``axis`` (given in the joint frame). Link ``k``'s frame is
that turned joint frame. ``theta = 0`` is the zero pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from aeromanip._types import Mat3, Vec3

MAX_JOINTS = 8  # the compiled chain's fixed capacity (at least 7-DoF arms, general-core.md)
MAX_ROTORS = 12  # the compiled rotor arrays' fixed capacity


@dataclass(frozen=True)
class RotorSpec:
    """One rotor: it pushes along ``direction`` with thrust ``f`` in [thrust_min, thrust_max]."""

    position: Vec3  # m, rotor hub in body axes
    direction: Vec3  # unit thrust direction in body axes
    spin: int  # +1 / -1: sign of the reaction torque s c f along ``direction``
    thrust_min: float  # N
    thrust_max: float  # N
    yaw_moment_coefficient: float  # m, c = gamma_d / gamma_t
    time_constant: float  # s, first-order lag (0: none)


@dataclass(frozen=True)
class JointSpec:
    """Revolute joint ``k`` and the link it turns (see the module doc for the frames)."""

    name: str
    origin_xyz: Vec3  # m, joint frame origin in the parent frame
    origin_rpy: Vec3  # rad, joint frame orientation in the parent frame (URDF convention)
    axis: Vec3  # unit rotation axis in the joint frame
    lower: float  # rad, position limit
    upper: float  # rad, position limit
    torque_limit: float  # N m, |tau_k| bound
    link_name: str
    mass: float  # kg, of the link this joint turns
    com: Vec3  # m, the link's centre of mass in the link frame
    inertia: Mat3  # kg m^2, about the CoM, in link-frame axes (URDF inertial rpy already applied)


@dataclass(frozen=True)
class ArmSpec:
    """A serial chain of revolute joints from the pivot to the end effector.

    The end effector (where a grasped load sits as a point mass) is the point ``tip_offset`` in
    the frame of link ``tip_link`` (an index into ``joints``, normally the last)."""

    pivot: Vec3  # m, root frame origin in body axes (axes parallel to the body's)
    joints: tuple[JointSpec, ...]
    tip_link: int
    tip_offset: Vec3  # m, in the tip link's frame
    source: str = ""  # where it came from: "config", or a URDF file's path

    @property
    def n_joints(self) -> int:
        return len(self.joints)


@dataclass(frozen=True)
class VehicleSpec:
    """Body, rotors and arm (``arm=None``: a bare multirotor)."""

    name: str
    body_mass: float  # kg, m_h
    body_inertia: Mat3  # kg m^2 about O_h, body axes
    rotors: tuple[RotorSpec, ...]
    arm: ArmSpec | None
    description: str = ""
    extra: dict = field(default_factory=dict, compare=False)  # free-form notes (source files)

    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def n_joints(self) -> int:
        return 0 if self.arm is None else self.arm.n_joints
