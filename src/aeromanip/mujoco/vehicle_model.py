"""Any vehicle (:class:`~aeromanip.vehicle.spec.VehicleSpec`) as a MuJoCo model, built with ``MjSpec``.

The independent multibody check of the general core: MuJoCo's own kinematics and dynamics of the
same bodies, built from the vehicle description alone (no number of our compiled model goes in).

* ``body``: a free joint at O_h; mass ``m_h`` and the full inertia ``J_h`` about O_h. Its qpos is
  ``[p, q]`` (scalar-first, body to world, as ours), its qvel ``[v (world axes), omega (body
  axes)]``.
* one body per arm link, nested as the chain: a ``root`` frame at the pivot (axes parallel to the
  body's), then for joint ``k`` a body at the joint's ``origin_xyz`` turned by ``origin_rpy``
  (``R = Rz(yaw) Ry(pitch) Rx(roll)``, URDF's convention) with a hinge about ``axis``; the link's
  mass, CoM and full inertia tensor (link-frame axes) as its inertial. ``theta = 0`` is MuJoCo's
  ``qpos0``, so its hinge angle is our ``theta_k``.
* ``gripper``: a site at the end effector; with ``load_mass > 0`` the load is a point-mass child
  body there (no degrees of freedom, so zero inertia is accepted).
* ``rotor<i>``: a site at each rotor with its z axis along the thrust direction; a ``general``
  actuator with gear ``[0, 0, 1, 0, 0, s_i c]`` in the site frame applies ``f_i d_i`` at the rotor
  and the reaction torque ``s_i c f_i d_i`` (general-core.md's wrench column), with the first-order
  lag as filter dynamics when the rotor has one. ``tau<k>``: a motor per joint, ``ctrlrange`` the
  torque limit.

RK4 at ``dt``, contacts off, no damping or armature. MuJoCo needs strictly positive principal
inertia for a moving body: :func:`mujoco_ready` raises every link's principal moments to at least
:data:`INERTIA_EPS` (kg m^2) about its own principal axes, and both sides of a comparison are given
that vehicle.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aeromanip.vehicle.spec import ArmSpec, JointSpec, VehicleSpec
from aeromanip.vehicle.urdf import rpy_matrix

INERTIA_EPS = 1e-9  # kg m^2, smallest principal link inertia handed to MuJoCo


def matrix_quat(R: np.ndarray) -> np.ndarray:
    """Scalar-first unit quaternion of a rotation matrix (Shepperd's method, any angle)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _frame_quat_z_to(d) -> np.ndarray:
    """A quaternion turning the site frame's z axis onto the unit vector ``d`` (body axes)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_quatZ2Vec(q, np.asarray(d, dtype=float))
    return q


def _bounded_inertia(inertia, eps: float) -> tuple:
    """``inertia`` with its principal moments raised to at least ``eps`` (same principal axes)."""
    I = np.array(inertia, dtype=float)
    w, V = np.linalg.eigh(0.5 * (I + I.T))
    if np.all(w >= eps):
        return tuple(tuple(float(v) for v in row) for row in I)
    out = V @ np.diag(np.maximum(w, eps)) @ V.T
    return tuple(tuple(float(v) for v in row) for row in out)


def mujoco_ready(vehicle: VehicleSpec, eps: float = INERTIA_EPS) -> VehicleSpec:
    """``vehicle`` with every link's principal inertia at least ``eps``: what :func:`build_model`
    compiles; hand the same vehicle to our model for a like-for-like comparison."""
    if vehicle.arm is None:
        return vehicle
    joints = tuple(dataclasses.replace(j, inertia=_bounded_inertia(j.inertia, eps)) for j in vehicle.arm.joints)
    return dataclasses.replace(vehicle, arm=dataclasses.replace(vehicle.arm, joints=joints))


def _full(I) -> list[float]:
    """MuJoCo's ``fullinertia`` order: ``Ixx, Iyy, Izz, Ixy, Ixz, Iyz``."""
    I = np.asarray(I, dtype=float)
    return [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]


def _add_link(parent, joint: JointSpec, k: int):
    import mujoco

    body = parent.add_body(
        name=f"link{k + 1}", pos=list(joint.origin_xyz), quat=list(matrix_quat(rpy_matrix(joint.origin_rpy)))
    )
    body.add_joint(name=f"joint{k + 1}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(joint.axis), pos=[0, 0, 0])
    body.explicitinertial = True
    body.mass = float(joint.mass)
    body.ipos = list(joint.com)
    body.fullinertia = _full(joint.inertia)
    return body


def _add_arm(body, arm: ArmSpec, load_mass: float) -> None:
    parent = body.add_body(name="arm_root", pos=list(arm.pivot))
    links = []
    for k, joint in enumerate(arm.joints):
        parent = _add_link(parent, joint, k)
        links.append(parent)
    tip = links[arm.tip_link]
    tip.add_site(name="gripper", pos=list(arm.tip_offset), size=[0.02, 0, 0])
    if load_mass > 0.0:
        load = tip.add_body(name="load", pos=list(arm.tip_offset))
        load.explicitinertial = True
        load.mass = float(load_mass)
        load.ipos = [0.0, 0.0, 0.0]
        load.inertia = [0.0, 0.0, 0.0]


def build_spec(vehicle: VehicleSpec, gravity: float, dt: float, load_mass: float = 0.0):
    """The ``mujoco.MjSpec`` of ``vehicle`` (module doc); ``load_mass`` (kg) rides at the gripper."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = vehicle.name or "aeromanip"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.option.timestep = float(dt)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -float(gravity)]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    body = spec.worldbody.add_body(name="body")
    body.add_freejoint(name="root")
    body.explicitinertial = True
    body.mass = float(vehicle.body_mass)
    body.ipos = [0.0, 0.0, 0.0]
    body.fullinertia = _full(vehicle.body_inertia)
    for i, rotor in enumerate(vehicle.rotors):
        body.add_site(name=f"rotor{i}", pos=list(rotor.position), quat=list(_frame_quat_z_to(rotor.direction)))
    if vehicle.arm is not None:
        _add_arm(body, vehicle.arm, load_mass)
    for i, rotor in enumerate(vehicle.rotors):
        act = spec.add_actuator(name=f"thrust{i}", target=f"rotor{i}", trntype=mujoco.mjtTrn.mjTRN_SITE)
        act.gear = [0.0, 0.0, 1.0, 0.0, 0.0, rotor.spin * rotor.yaw_moment_coefficient]
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = 1.0
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.ctrlrange = [rotor.thrust_min, rotor.thrust_max]
        act.ctrllimited = True
        if rotor.time_constant > 0.0:
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTER
            act.dynprm[0] = rotor.time_constant
    for k, joint in enumerate(vehicle.arm.joints if vehicle.arm is not None else ()):
        act = spec.add_actuator(name=f"tau{k + 1}", target=f"joint{k + 1}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gear = [1.0, 0, 0, 0, 0, 0]
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = 1.0
        act.ctrlrange = [-joint.torque_limit, joint.torque_limit]
        act.ctrllimited = True
    return spec


def build_model(vehicle: VehicleSpec, gravity: float, dt: float, load_mass: float = 0.0):
    """Compiled ``mujoco.MjModel`` of :func:`build_spec` for :func:`mujoco_ready` ``(vehicle)``."""
    return build_spec(mujoco_ready(vehicle), gravity, dt, load_mass).compile()
