"""Any vehicle (:class:`~aeromanip.vehicle.spec.VehicleSpec`) as a MuJoCo model, built with ``MjSpec``.

The independent multibody check of the general core, and the model the MuJoCo plant
(:class:`~aeromanip.mujoco.plant.MujocoPlant`) steps: MuJoCo's own kinematics and dynamics of the
same bodies, built from the vehicle description alone (no number of our compiled model goes in).

* ``body``: a free joint at O_h; mass ``m_h`` and the full inertia ``J_h`` about O_h. Its qpos is
  ``[p, q]`` (scalar-first, body to world, as ours), its qvel ``[v (world axes), omega (body
  axes)]``.
* one body per arm link, nested as the chain: a ``root`` frame at the pivot (axes parallel to the
  body's), then for joint ``k`` a body at the joint's ``origin_xyz`` turned by ``origin_rpy``
  (``R = Rz(yaw) Ry(pitch) Rx(roll)``, URDF's convention) with a hinge about ``axis``; the link's
  mass, CoM and full inertia tensor (link-frame axes) as its inertial. ``theta = 0`` is MuJoCo's
  ``qpos0``, so its hinge angle is our ``theta_k``. No position limits (our plant has none: the
  joint limits are the controller's and the inverse kinematics').
* ``gripper``: a site at the end effector; ``load_point``: a site at the end effector plus
  ``load_offset`` (tip link's frame), where a held load's CoM rides; with ``load_mass > 0`` the
  load is a point-mass child body of the tip link there (no degrees of freedom, so zero inertia
  is accepted).
* ``rotor<i>``: a site at each rotor with its z axis along the thrust direction; a ``general``
  actuator with gear ``[0, 0, |d_i|, 0, 0, s_i c |d_i|]`` in the site frame applies ``f_i d_i`` at the rotor
  and the reaction torque ``s_i c f_i d_i`` (general-core.md's wrench column), ``ctrlrange`` the
  rotor's thrust bounds (our clip), with the first-order lag ``act_dot = (clip(ctrl) - act) / T``
  as filter dynamics when the rotor has one (integrated by MuJoCo's RK4 with the rest of the
  state, as our rotor state is). ``tau<k>``: a motor per joint, ``ctrlrange`` the torque limit.
* ``object`` (only with ``object_mass > 0``): a free body of that mass (tiny isotropic inertia
  :data:`OBJECT_INERTIA`) floating under gravity compensation at ``object_pos`` until the grasp,
  its CoM ``load_offset`` from ``object_pos`` (world axes), and a site weld ``grasp`` between
  ``load_point`` and the object's CoM, inactive until the plant activates it
  (:meth:`aeromanip.mujoco.plant.MujocoPlant.grasp`). The weld holds the CoM rather than the
  grasp point because MuJoCo's regularisation makes a rotational weld on a tiny inertia soft
  (it scales with 1 / inertia): at the CoM, a point mass needs no torque from it (measured: a
  weld at the grasp point, 3 cm from the CoM, moved the body's acceleration by 0.2 m/s^2).
* ``visual``: massless, collision-free geoms for rendering only (body box, rotor arms and discs
  along the thrust directions, link capsules from joint to joint, load and object spheres); with
  ``inertiafromgeom`` off they change no mass property.

RK4 at ``dt``, contacts off, no damping or armature (the plant sets the drag as damping of the
free joint's degrees of freedom after compilation). MuJoCo needs strictly positive principal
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
OBJECT_INERTIA = 1e-9  # kg m^2, isotropic inertia of the free object (a point mass for the model)
GRASP_SOLREF = (0.005, 1.0)  # weld time constant (s) and damping ratio
GRASP_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)  # impedance near 1: an almost rigid weld
_VIS_GROUP = 1  # geom group of the visual geoms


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


def _vis(body, **kw) -> None:
    """A visual geom: no mass, no collisions, group :data:`_VIS_GROUP`."""
    body.add_geom(contype=0, conaffinity=0, group=_VIS_GROUP, mass=0.0, **kw)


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


def _add_arm(body, arm: ArmSpec, load_mass: float, visual: bool, load_offset=(0.0, 0.0, 0.0)) -> None:
    import mujoco

    parent = body.add_body(name="arm_root", pos=list(arm.pivot))
    links = []
    for k, joint in enumerate(arm.joints):
        parent = _add_link(parent, joint, k)
        links.append(parent)
    tip = links[arm.tip_link]
    tip.add_site(name="gripper", pos=list(arm.tip_offset), size=[0.02, 0, 0])
    point = [float(a) + float(b) for a, b in zip(arm.tip_offset, load_offset, strict=True)]
    tip.add_site(name="load_point", pos=point, size=[0.01, 0, 0])
    if visual:
        for k, link in enumerate(links):
            # a capsule from the joint to the next joint (or the end effector); a short link is a ball
            if k + 1 < len(links):
                end = arm.joints[k + 1].origin_xyz
            else:
                end = arm.tip_offset if k == arm.tip_link else None
            if end is not None and float(np.linalg.norm(end)) > 1e-3:
                _vis(link, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, *map(float, end)],
                     size=[0.012, 0, 0], rgba=[0.75, 0.75, 0.8, 1])
            else:
                _vis(link, type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=list(arm.joints[k].com), size=[0.02, 0, 0],
                     rgba=[0.75, 0.75, 0.8, 1])
    if load_mass > 0.0:
        load = tip.add_body(name="load", pos=point)
        load.explicitinertial = True
        load.mass = float(load_mass)
        load.ipos = [0.0, 0.0, 0.0]
        load.inertia = [0.0, 0.0, 0.0]
        if visual:
            _vis(load, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.03, 0, 0], rgba=[0.9, 0.5, 0.1, 1])


def _add_object(spec, mass: float, pos, visual: bool, load_offset=(0.0, 0.0, 0.0)) -> None:
    """The free object to grasp (module doc) and the inactive weld ``grasp`` to the tip link's
    ``load_point``: its grasp point at ``pos``, its CoM (the body's origin, site ``object_site``)
    ``load_offset`` from it, world axes until grasped."""
    import mujoco

    obj = spec.worldbody.add_body(name="object", pos=[float(p) + float(o) for p, o in zip(pos, load_offset,
                                                                                          strict=True)])
    obj.gravcomp = 1.0
    obj.add_freejoint(name="object_free")
    obj.explicitinertial = True
    obj.mass = float(mass)
    obj.ipos = [0.0, 0.0, 0.0]
    obj.inertia = [OBJECT_INERTIA] * 3
    obj.add_site(name="object_site", size=[0.02, 0, 0])
    if visual:
        _vis(obj, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.03, 0, 0], rgba=[0.9, 0.5, 0.1, 1])
    spec.add_equality(
        name="grasp", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_SITE, name1="load_point",
        name2="object_site", active=False, solref=list(GRASP_SOLREF), solimp=list(GRASP_SOLIMP),
    )


def _add_visual_body(body, vehicle: VehicleSpec) -> None:
    """Body box, rotor arms and discs (each disc normal to its rotor's thrust direction)."""
    import mujoco

    pos = np.array([r.position for r in vehicle.rotors], dtype=float).reshape(-1, 3)
    reach = float(np.max(np.linalg.norm(pos[:, :2], axis=1))) if pos.size else 0.3
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(pos) for b in pos[i + 1 :]]
    prop = min(0.15, 0.45 * min(gaps)) if gaps else 0.15
    half = max(0.05, 0.2 * reach)
    _vis(body, type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, half, 0.04], rgba=[0.3, 0.3, 0.35, 1])
    for r, p in zip(vehicle.rotors, pos, strict=True):
        _vis(body, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, *p], size=[0.012, 0, 0],
             rgba=[0.2, 0.2, 0.2, 1])
        _vis(body, type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=list(p), quat=list(_frame_quat_z_to(r.direction)),
             size=[prop, 0.004, 0], rgba=[0.6, 0.6, 0.9, 0.4])


def build_spec(
    vehicle: VehicleSpec,
    gravity: float,
    dt: float,
    load_mass: float = 0.0,
    object_mass: float = 0.0,
    object_pos=None,
    pose=None,
    visual: bool = False,
    load_offset=(0.0, 0.0, 0.0),
):
    """The ``mujoco.MjSpec`` of ``vehicle`` (module doc).

    ``load_mass`` (kg): a load riding at the gripper; ``object_mass`` (kg) with ``object_pos``
    (world, m): a free object to grasp (its CoM there); ``pose``: ``(p, q)`` of the body at ``qpos0``
    (default the origin, level); ``visual``: add the rendering geoms; ``load_offset`` (m, the tip
    link's frame): the load's CoM relative to the end effector (``load.offset``)."""
    import mujoco

    if (load_mass > 0.0 or object_mass > 0.0) and vehicle.arm is None:
        raise ValueError("a load or an object to grasp needs an arm (the vehicle has none)")
    if object_mass > 0.0 and object_pos is None:
        raise ValueError("object_pos: needed with object_mass > 0")
    spec = mujoco.MjSpec()
    spec.modelname = vehicle.name or "aeromanip"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.option.timestep = float(dt)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -float(gravity)]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    p0, q0 = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)) if pose is None else pose
    body = spec.worldbody.add_body(name="body", pos=[float(v) for v in p0], quat=[float(v) for v in q0])
    body.add_freejoint(name="root")
    body.explicitinertial = True
    body.mass = float(vehicle.body_mass)
    body.ipos = [0.0, 0.0, 0.0]
    body.fullinertia = _full(vehicle.body_inertia)
    for i, rotor in enumerate(vehicle.rotors):
        body.add_site(name=f"rotor{i}", pos=list(rotor.position), quat=list(_frame_quat_z_to(rotor.direction)))
    if visual:
        _add_visual_body(body, vehicle)
    if vehicle.arm is not None:
        _add_arm(body, vehicle.arm, load_mass, visual, load_offset)
    if object_mass > 0.0:
        _add_object(spec, object_mass, object_pos, visual, load_offset)
    for i, rotor in enumerate(vehicle.rotors):
        act = spec.add_actuator(name=f"thrust{i}", target=f"rotor{i}", trntype=mujoco.mjtTrn.mjTRN_SITE)
        # the site's z axis is d / |d|; the gear's |d| makes the force f d exactly as our wrench
        # column reads d (a vehicle file's direction is unit only to its printed digits, ~1e-12)
        norm = float(np.linalg.norm(rotor.direction))
        act.gear = [0.0, 0.0, norm, 0.0, 0.0, rotor.spin * rotor.yaw_moment_coefficient * norm]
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
