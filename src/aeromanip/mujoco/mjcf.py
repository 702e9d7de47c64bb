"""The paper's vehicle as a hand-written MJCF model (a test oracle), and the configuration helpers
of the MuJoCo plant.

The MuJoCo plant (:class:`~aeromanip.mujoco.plant.MujocoPlant`) builds every vehicle, the paper's
included, with ``MjSpec`` (:mod:`aeromanip.mujoco.vehicle_model`). The XML written here by hand
for the paper's layout only is kept as an independent description of the same bodies, written
from the configuration's ``arm.link1`` / ``arm.link2`` without the general chain: the tests
check that the ``MjSpec`` model reproduces it (mass matrix, bias and accelerations to
round-off). :func:`mjcf_from_config` refuses any other layout (:func:`require_paper_layout`).

The model, from the same numbers as our parameter vector (:func:`build_params`):

* ``body``: a free joint at O_h; mass ``m_h`` and the full 3x3 inertia ``J_hexa`` about O_h
  (``fullinertia``, centre of mass at O_h). The free joint's qpos is ``[p, q]`` with the same
  scalar-first body-to-world quaternion as ours; its qvel is ``[v (world axes), omega (body
  axes)]``, so its qacc is directly our ``[v_dot, omega_dot]``.
* ``link1``: a hinge about the body x axis at the pivot; ``link2``: a hinge about x at ``l1``
  along link 1. Each link frame has x along the joint axis and y along the link, so theta = 0
  is the arm along +y_b and the hinge rotation is our ``R_x(a)`` (``u(a) = [0, cos a, sin a]``).
  Each link's CoM is at ``lc`` along its y axis with the principal inertia ``Jc = [jx, jy, jz]``
  in link axes (``diaginertia``).
* ``gripper``: a site at the end effector (``l2`` along link 2); ``load_point``: a site at the
  gripper plus ``load.offset``, where a held load's CoM rides. With ``load_attached`` the load is
  a joint-less child body of link 2 there, a point mass (zero inertia; MuJoCo accepts that for a
  body without degrees of freedom, it only adds to link 2's composite inertia).
* ``rotor<i>``: a site at each rotor position; a ``general`` actuator per rotor with site
  transmission and gear ``[0, 0, 1, 0, 0, s_i c]`` applies the thrust along the site (= body) z
  axis at the rotor and the yaw reaction ``s_i c f_i``. With a rotor lag the actuator has filter
  dynamics ``act_dot = (clip(ctrl) - act) / T``, exactly our rotor state; without, the force is
  the clipped control. ``joint1``/``joint2`` are motors with ``ctrlrange`` = the torque limits.
* ``object`` (only when the load is not attached and has mass): a free body of mass ``m_load``
  (tiny isotropic inertia) floating under gravity compensation until the grasp (its CoM
  ``load.offset`` from ``object_pos``, world axes), and a site weld ``grasp`` between
  ``load_point`` and the object's CoM, inactive by default. The weld holds the CoM, not the
  grasp point: a tiny inertia makes MuJoCo's rotational weld soft (its regularisation scales
  with 1 / inertia), so the weld must not need to carry a torque about the object's CoM.

Gravity from the config, RK4 at ``simulation.dt``, contacts disabled (all geoms are visual, with
``contype = conaffinity = 0``), no joint damping or armature on the arm.

MuJoCo requires strictly positive principal inertia for a body that moves, but the default
slender-rod links have ``jy = 0``: :func:`mujoco_config` replaces every component below
:data:`INERTIA_EPS` by it, and both MuJoCo and our plant are then given that same configuration,
so the comparison is exact (a 1e-9 kg m^2 change about the link's own axis changes the vehicle's
inertia by about 1e-8 relative). For any other arm the same lift is applied to the vehicle
description (:func:`~aeromanip.mujoco.vehicle_model.mujoco_ready`).
"""

from __future__ import annotations

import dataclasses
from xml.sax.saxutils import quoteattr

import numpy as np

from aeromanip.config.schema import Config
from aeromanip.errors import ConfigError
from aeromanip.model.params import euler_to_quat, rotor_positions
from aeromanip.mujoco.vehicle_model import GRASP_SOLIMP, GRASP_SOLREF, INERTIA_EPS, OBJECT_INERTIA

__all__ = [
    "INERTIA_EPS",
    "end_effector_world",
    "inertia_overrides",
    "mjcf_from_config",
    "mujoco_config",
    "require_paper_layout",
]


def mujoco_config(cfg: Config, eps: float = INERTIA_EPS) -> Config:
    """``cfg`` with every paper-arm link principal inertia component raised to at least ``eps``
    (any other arm: ``cfg`` unchanged, its vehicle is lifted by ``mujoco_ready``).

    The returned configuration is what :func:`mjcf_from_config` writes and the MuJoCo plant
    simulates; give the same one to our plants (``build_params``) for a like-for-like comparison.
    The equivalent command-line override is ``arm.link1.inertia=[jx, eps, jz]`` (see
    :func:`inertia_overrides`)."""
    from aeromanip.vehicle.build import arm_kind

    if arm_kind(cfg.arm) != "paper":
        return cfg
    arm = cfg.arm
    links = {}
    for name in ("link1", "link2"):
        link = getattr(arm, name)
        assert link.inertia is not None, "load the config through load_config (defaults resolved)"
        links[name] = dataclasses.replace(link, inertia=tuple(max(float(j), eps) for j in link.inertia))
    return dataclasses.replace(cfg, arm=dataclasses.replace(arm, **links))


def inertia_overrides(cfg: Config, eps: float = INERTIA_EPS) -> list[str]:
    """The ``load_config`` overrides that make ``cfg``'s link inertias MuJoCo-compatible: for the
    paper arm the two links' inertias; for any other arm none (``[]``) when every principal link
    inertia already is at least ``eps``, else ConfigError naming the joint (a chain's inertia has
    no command-line override: raise it in the vehicle file)."""
    from aeromanip.vehicle.build import arm_kind, vehicle_spec

    if arm_kind(cfg.arm) != "paper":
        arm = vehicle_spec(cfg).arm
        for k, j in enumerate(arm.joints if arm is not None else ()):
            low = float(np.linalg.eigvalsh(np.array(j.inertia, dtype=float)).min())
            if low < eps:
                raise ConfigError(
                    f"arm joint {k} ('{j.name}') inertia: smallest principal moment {low:.3g} kg m^2 is below "
                    f"MuJoCo's {eps:g}; raise it in the vehicle file to compare MuJoCo with our plants exactly"
                )
        return []
    out = []
    for name, link in (("link1", mujoco_config(cfg, eps).arm.link1), ("link2", mujoco_config(cfg, eps).arm.link2)):
        assert link.inertia is not None
        out.append(f"arm.{name}.inertia=[{', '.join(repr(float(j)) for j in link.inertia)}]")
    return out


def _v(a) -> str:
    """Numbers as an MJCF attribute value, at full double precision."""
    return " ".join(repr(float(x)) for x in np.ravel(a))


def end_effector_world(cfg: Config) -> np.ndarray:
    """World position of the end effector at ``cfg.initial`` (where the object is placed)."""
    from aeromanip.model.chain import pack_chain
    from aeromanip.model.ik import tip_position
    from aeromanip.quat import rotate
    from aeromanip.vehicle.build import vehicle_spec

    th = np.radians(cfg.initial.theta_deg)
    rho_l = tip_position(pack_chain(vehicle_spec(cfg).arm), th)  # Eq. 10c (corrected) for the paper arm
    q = euler_to_quat(*np.radians(cfg.initial.attitude_deg))
    return np.array(cfg.initial.position) + np.array(rotate(q, rho_l))


def require_paper_layout(cfg: Config) -> None:
    """The hand-written MJCF knows the paper's layout only (the 2-link arm of ``arm.link1`` /
    ``link2``, rotors on the circle along +z_b); any other vehicle is refused in one line rather
    than written as the paper's (the MuJoCo plant builds every vehicle with ``MjSpec``)."""
    from aeromanip.vehicle.build import arm_kind

    r = cfg.rotors
    if arm_kind(cfg.arm) != "paper" or r.positions is not None or r.directions is not None:
        raise ConfigError(
            "mjcf_from_config: the hand-written MJCF describes only the paper's vehicle layout (2-link arm, "
            "coplanar rotors on a circle); build any vehicle with aeromanip.mujoco.vehicle_model.build_spec"
        )


def mjcf_from_config(cfg: Config, load_attached: bool = False, object_pos=None, visual: bool = True) -> str:
    """The MJCF XML of the vehicle in ``cfg`` (module doc).

    ``load_attached``: the load rides rigidly at the gripper from the start (no object body).
    ``object_pos``: world position of the object to grasp (default: the end effector at
    ``cfg.initial``). ``visual``: add massless, collision-free geoms for rendering. Raises
    ConfigError for a vehicle other than the paper's layout (see :func:`require_paper_layout`)."""
    require_paper_layout(cfg)
    cfg = mujoco_config(cfg)
    a, r, b = cfg.arm, cfg.rotors, cfg.body
    l1, l2 = a.link1, a.link2
    assert l1.com is not None and l2.com is not None and l1.inertia is not None and l2.inertia is not None
    J = np.array(b.inertia, dtype=float)
    full = [J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]]
    pos = rotor_positions(cfg)
    n = pos.shape[0]
    lag = r.time_constant > 0.0
    m_load = cfg.load.mass
    with_object = (not load_attached) and m_load > 0.0
    q0 = euler_to_quat(*np.radians(cfg.initial.attitude_deg))

    vis = ' contype="0" conaffinity="0" group="1"'
    lines = [
        '<mujoco model="aeromanip">',
        '  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
        f'  <option timestep="{_v(cfg.simulation.dt)}" integrator="RK4" gravity="0 0 {_v(-cfg.environment.gravity)}">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <default>",
        '    <joint damping="0" armature="0" frictionloss="0"/>',
        '    <geom contype="0" conaffinity="0" mass="0"/>',
        "  </default>",
        "  <worldbody>",
        f'    <body name="body" pos="{_v(cfg.initial.position)}" quat="{_v(q0)}">',
        '      <freejoint name="root"/>',
        f'      <inertial pos="0 0 0" mass="{_v(b.mass)}" fullinertia="{_v(full)}"/>',
    ]
    if visual:
        lines.append(f'      <geom type="box" size="0.12 0.12 0.04" rgba="0.3 0.3 0.35 1"{vis}/>')
    for i in range(n):
        lines.append(f'      <site name="rotor{i}" pos="{_v(pos[i])}" size="0.02"/>')
        if visual:
            lines.append(
                f'      <geom type="capsule" fromto="0 0 0 {_v(pos[i])}" size="0.012" rgba="0.2 0.2 0.2 1"{vis}/>'
            )
            lines.append(
                f'      <geom type="cylinder" pos="{_v(pos[i])}" size="0.15 0.004" rgba="0.6 0.6 0.9 0.4"{vis}/>'
            )
    lines += [
        f'      <body name="link1" pos="{_v(a.pivot)}">',
        '        <joint name="joint1" type="hinge" axis="1 0 0" pos="0 0 0"/>',
        f'        <inertial pos="0 {_v(l1.com)} 0" mass="{_v(l1.mass)}" diaginertia="{_v(l1.inertia)}"/>',
    ]
    if visual:
        lines.append(f'        <geom type="capsule" fromto="0 0 0 0 {_v(l1.length)} 0" size="0.015"{vis}/>')
    lines += [
        f'        <body name="link2" pos="0 {_v(l1.length)} 0">',
        '          <joint name="joint2" type="hinge" axis="1 0 0" pos="0 0 0"/>',
        f'          <inertial pos="0 {_v(l2.com)} 0" mass="{_v(l2.mass)}" diaginertia="{_v(l2.inertia)}"/>',
        f'          <site name="gripper" pos="0 {_v(l2.length)} 0" size="0.02"/>',
        f'          <site name="load_point" pos="{_v(np.add([0.0, l2.length, 0.0], cfg.load.offset))}" size="0.01"/>',
    ]
    if visual:
        lines.append(f'          <geom type="capsule" fromto="0 0 0 0 {_v(l2.length)} 0" size="0.012"{vis}/>')
    if load_attached and m_load > 0.0:
        lines += [
            f'          <body name="load" pos="{_v(np.add([0.0, l2.length, 0.0], cfg.load.offset))}">',
            f'            <inertial pos="0 0 0" mass="{_v(m_load)}" diaginertia="0 0 0"/>',
        ]
        if visual:
            lines.append(f'            <geom type="sphere" size="0.03" rgba="0.9 0.5 0.1 1"{vis}/>')
        lines.append("          </body>")
    lines += ["        </body>", "      </body>", "    </body>"]
    if with_object:
        p_obj = end_effector_world(cfg) if object_pos is None else np.asarray(object_pos, dtype=float)
        lines += [
            f'    <body name="object" pos="{_v(np.add(p_obj, cfg.load.offset))}" gravcomp="1">',
            '      <freejoint name="object_free"/>',
            f'      <inertial pos="0 0 0" mass="{_v(m_load)}" diaginertia="{_v([OBJECT_INERTIA] * 3)}"/>',
            '      <site name="object_site" pos="0 0 0" size="0.02"/>',
        ]
        if visual:
            lines.append(f'      <geom type="sphere" size="0.03" rgba="0.9 0.5 0.1 1"{vis}/>')
        lines.append("    </body>")
    lines.append("  </worldbody>")
    if with_object:
        lines += [
            "  <equality>",
            f'    <weld name="grasp" site1="load_point" site2="object_site" active="false" '
            f'solref="{_v(GRASP_SOLREF)}" solimp="{_v(GRASP_SOLIMP)}"/>',
            "  </equality>",
        ]
    lines.append("  <actuator>")
    for i in range(n):
        yaw = r.spin[i] * r.yaw_moment_coefficient
        dyn = f'dyntype="filter" dynprm="{_v(r.time_constant)}"' if lag else 'dyntype="none"'
        lines.append(
            f'    <general name="thrust{i}" site="rotor{i}" gear="0 0 1 0 0 {_v(yaw)}" {dyn} gaintype="fixed" '
            f'gainprm="1" biastype="none" ctrlrange="{_v([r.thrust_min, r.thrust_max])}"/>'
        )
    for k in (0, 1):
        lim = a.torque_limit[k]
        lines.append(
            f'    <motor name={quoteattr(f"tau{k + 1}")} joint="joint{k + 1}" gear="1" ctrlrange="{_v([-lim, lim])}"/>'
        )
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)
