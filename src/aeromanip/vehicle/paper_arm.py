"""The paper's 2-link arm (Eq. 9-12) as a general serial chain (:class:`ArmSpec`).

Both joints turn about the body x axis; ``theta = (0, 0)`` is the arm stretched out along +y_b,
so a link's frame at the zero pose has the body's axes: x the joint axis, y along the link. The
link inertia ``(jx, jy, jz)`` of the configuration is principal in those axes, the CoM sits at
``lc_i`` along y and the end effector at ``l2`` along link 2's y (frames: :mod:`.spec`).

Joint position limits are ``-inf`` / ``+inf``: the paper's arm has none (limits are optional
physics in the chain model; a JSON/TOML writer must map non-finite limits to "absent").
"""

from __future__ import annotations

import math

from aeromanip.config.schema import Arm, Link
from aeromanip.vehicle.spec import ArmSpec, JointSpec

_X = (1.0, 0.0, 0.0)
_ZERO = (0.0, 0.0, 0.0)


def _link_inertia(link: Link) -> tuple[tuple[float, float, float], ...]:
    if link.inertia is None:
        raise ValueError("link inertia unresolved: load the config with the loader (it fills the defaults)")
    jx, jy, jz = (float(v) for v in link.inertia)
    return ((jx, 0.0, 0.0), (0.0, jy, 0.0), (0.0, 0.0, jz))


def _com(link: Link) -> tuple[float, float, float]:
    if link.com is None:
        raise ValueError("link CoM unresolved: load the config with the loader (it fills the defaults)")
    return (0.0, float(link.com), 0.0)


def paper_arm_spec(arm: Arm) -> ArmSpec:
    """The configuration's ``[arm]`` section (resolved: link CoM and inertia filled) as a chain.

    Joint 1 at the pivot (body axes), axis x; joint 2 at ``(0, l1, 0)`` in link 1's frame, axis x;
    end effector ``(0, l2, 0)`` in link 2's frame. Torque limits from ``arm.torque_limit`` (N m)."""
    l1, l2 = arm.link1, arm.link2
    j1 = JointSpec(
        name="joint1",
        origin_xyz=_ZERO,
        origin_rpy=_ZERO,
        axis=_X,
        lower=-math.inf,
        upper=math.inf,
        torque_limit=float(arm.torque_limit[0]),
        link_name="link1",
        mass=float(l1.mass),
        com=_com(l1),
        inertia=_link_inertia(l1),
    )
    j2 = JointSpec(
        name="joint2",
        origin_xyz=(0.0, float(l1.length), 0.0),
        origin_rpy=_ZERO,
        axis=_X,
        lower=-math.inf,
        upper=math.inf,
        torque_limit=float(arm.torque_limit[1]),
        link_name="link2",
        mass=float(l2.mass),
        com=_com(l2),
        inertia=_link_inertia(l2),
    )
    pivot = tuple(float(v) for v in arm.pivot)
    return ArmSpec(pivot=pivot, joints=(j1, j2), tip_link=1, tip_offset=(0.0, float(l2.length), 0.0), source="config")
