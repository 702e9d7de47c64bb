"""URDF arms: the chain from the root link to the tip, fixed joints lumped exactly, inertial
origins applied, limits, and a one-line VehicleError for every kind of bad file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromanip.errors import ConfigError, VehicleError
from aeromanip.vehicle.catalog import vehicles_folder
from aeromanip.vehicle.spec import MAX_JOINTS
from aeromanip.vehicle.urdf import matrix_rpy, read_urdf, read_urdf_chain, rpy_matrix

LIMIT = '<limit lower="-1" upper="1" effort="5" velocity="1"/>'


def _link(name: str, mass: float = 1.0, xyz: str = "0 0 0", rpy: str = "0 0 0", inertia: str = "") -> str:
    inertia = inertia or 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'
    return (
        f'<link name="{name}"><inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
        f"<inertia {inertia}/></inertial></link>"
    )


def _joint(
    name: str,
    parent: str,
    child: str,
    jtype: str = "revolute",
    xyz: str = "0 0 0",
    rpy: str = "0 0 0",
    axis: str = "1 0 0",
    limit: str = LIMIT,
) -> str:
    return (
        f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>'
    )


def _write(tmp_path, body: str, name: str = "arm.urdf"):
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?>\n<robot name="t">{body}</robot>\n', encoding="utf-8")
    return path


def _two_link(tmp_path, extra: str = "", j2: str = "") -> object:
    body = (
        _link("base", 0.0)
        + _link("l1")
        + _link("l2")
        + _joint("j1", "base", "l1")
        + (j2 or _joint("j2", "l1", "l2", xyz="0 0.3 0"))
        + extra
    )
    return _write(tmp_path, body)


# ---------------------------------------------------------------- reading


def test_rpy_matrix_is_urdf_convention_and_inverts() -> None:
    r, p, y = 0.3, -0.4, 1.2
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(rpy_matrix((r, p, y)), Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_allclose(matrix_rpy(rpy_matrix((r, p, y))), (r, p, y), atol=1e-12)


def test_simple_chain(tmp_path) -> None:
    arm = read_urdf(_two_link(tmp_path), "l2", (0.0, 0.0, -0.1))
    assert arm.n_joints == 2
    assert [j.name for j in arm.joints] == ["j1", "j2"]
    assert arm.joints[1].origin_xyz == (0.0, 0.3, 0.0)
    assert arm.joints[0].lower == -1.0 and arm.joints[0].upper == 1.0
    assert arm.joints[0].torque_limit == 5.0
    assert arm.pivot == (0.0, 0.0, -0.1)
    assert arm.tip_link == 1 and arm.tip_offset == (0.0, 0.0, 0.0)
    assert arm.source == str(tmp_path / "arm.urdf")
    # default tip: the only leaf
    assert read_urdf(_two_link(tmp_path)) == read_urdf(_two_link(tmp_path), "l2")


def test_fixed_joint_lumping_equals_hand_computation(tmp_path) -> None:
    """Link A (1 kg, CoM 0.1 x, diag(0.01, 0.02, 0.03)) with link B fixed to it at 0.2 x, turned
    90 deg about z; B: 2 kg, CoM 0.3 y in B, diag(0.04, 0.05, 0.06). In A: B's CoM at -0.1 x and
    its inertia diag(0.05, 0.04, 0.06); lumped CoM -1/30 x; parallel-axis adds
    1 (0.1 + 1/30)^2 + 2 (0.1 - 1/30)^2 = 2/75 to yy and zz."""
    body = (
        _link("base", 0.0)
        + _link("A", 1.0, "0.1 0 0", inertia='ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"')
        + _link("B", 2.0, "0 0.3 0", inertia='ixx="0.04" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.06"')
        + _link("C", 0.5)
        + _link("tip", 0.0)
        + _joint("j1", "base", "A")
        + _joint("fix", "A", "B", "fixed", xyz="0.2 0 0", rpy=f"0 0 {math.pi / 2}", limit="")
        + _joint("j2", "B", "C", xyz="0.1 0 0", axis="0 0 1")
        + _joint("fix_tip", "C", "tip", "fixed", xyz="0 0 0.25", limit="")
    )
    arm = read_urdf(_write(tmp_path, body), "tip")
    j1, j2 = arm.joints
    assert j1.mass == pytest.approx(3.0)
    np.testing.assert_allclose(j1.com, (-1 / 30, 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(j1.inertia, np.diag([0.06, 0.02 + 0.04 + 2 / 75, 0.03 + 0.06 + 2 / 75]), atol=1e-15)
    # j2's frame in A: the fixed transform composed with j2's origin
    np.testing.assert_allclose(j2.origin_xyz, (0.2, 0.1, 0.0), atol=1e-15)
    np.testing.assert_allclose(j2.origin_rpy, (0.0, 0.0, math.pi / 2), atol=1e-15)
    assert j2.axis == (0.0, 0.0, 1.0)
    assert j2.link_name == "C"
    # the tip link fixed to C: the end effector at its origin
    assert arm.tip_link == 1
    assert arm.tip_offset == (0.0, 0.0, 0.25)


def test_inertial_rpy_rotates_the_inertia(tmp_path) -> None:
    body = (
        _link("base", 0.0)
        + _link("l1", 2.0, "0 0.1 0", f"0 0 {math.pi / 2}", 'ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"')
        + _joint("j1", "base", "l1")
    )
    j = read_urdf(_write(tmp_path, body)).joints[0]
    np.testing.assert_allclose(j.inertia, np.diag([2.0, 1.0, 3.0]), atol=1e-15)
    assert j.com == (0.0, 0.1, 0.0)


def test_continuous_joint_is_unlimited(tmp_path) -> None:
    j2 = _joint("j2", "l1", "l2", "continuous", limit='<limit effort="2.5" velocity="1"/>')
    j = read_urdf(_two_link(tmp_path, j2=j2)).joints[1]
    assert j.lower == -math.inf and j.upper == math.inf
    assert j.torque_limit == 2.5


def test_root_link_mass_is_returned_for_the_body(tmp_path) -> None:
    body = _link("base", 0.5, "0 0 -0.02") + _link("mount", 0.25) + _link("l1")
    body += _joint("m", "base", "mount", "fixed", xyz="0 0 -0.1", limit="") + _joint("j1", "mount", "l1")
    chain = read_urdf_chain(_write(tmp_path, body))
    assert chain.root_link == "base"
    assert chain.root_mass == pytest.approx(0.75)
    np.testing.assert_allclose(chain.root_com, (0.0, 0.0, (0.5 * -0.02 + 0.25 * -0.1) / 0.75), atol=1e-15)
    assert chain.arm.joints[0].origin_xyz == (0.0, 0.0, -0.1)


def test_shipped_octo_arm() -> None:
    arm = read_urdf(vehicles_folder() / "octo-6dof.urdf", "tcp", (0.0, 0.0, -0.15))
    assert [j.name for j in arm.joints] == [
        "shoulder_yaw",
        "shoulder_pitch",
        "elbow_pitch",
        "wrist_roll",
        "wrist_pitch",
        "tool_roll",
    ]
    assert [j.torque_limit for j in arm.joints] == [10.0, 10.0, 8.0, 3.0, 3.0, 2.0]
    assert arm.joints[3].lower == -math.inf  # continuous wrist roll
    assert arm.tip_offset == pytest.approx((0.13, 0.0, 0.0))  # gripper 0.03 + tcp 0.1
    assert arm.joints[5].mass == pytest.approx(0.35)  # flange 0.1 + gripper 0.25
    assert arm.joints[5].com == pytest.approx(((0.1 * 0.01 + 0.25 * 0.07) / 0.35, 0.0, 0.0))
    assert sum(j.mass for j in arm.joints) == pytest.approx(1.95)


# ---------------------------------------------------------------- bad input


def _msg(path, exc) -> str:
    return str(exc.value).replace(f"urdf '{path}': ", "")


def test_missing_file(tmp_path) -> None:
    with pytest.raises(VehicleError) as info:
        read_urdf(tmp_path / "none.urdf")
    assert str(info.value) == f"urdf '{tmp_path / 'none.urdf'}': not found"
    assert issubclass(VehicleError, ConfigError)


def test_not_xml(tmp_path) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text("<robot><link name='a'></robot>", encoding="utf-8")
    with pytest.raises(VehicleError) as info:
        read_urdf(path)
    assert _msg(path, info).startswith("not valid XML: mismatched tag: line 1")
    assert "\n" not in str(info.value)


def test_no_robot(tmp_path) -> None:
    path = tmp_path / "x.urdf"
    path.write_text("<model/>", encoding="utf-8")
    with pytest.raises(VehicleError) as info:
        read_urdf(path)
    assert _msg(path, info) == "no <robot> element (the document's root is <model>)"


BAD = [
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "l1"),
        "nope",
        "<robot>: tip link 'nope' not found (links: base, l1)",
        id="missing-tip",
    ),
    pytest.param(
        lambda: _link("a", 0) + _link("b", 0) + _link("c") + _joint("j1", "a", "c") + _joint("j2", "b", "c"),
        "c",
        "<link name='c'>: has two parents (joints 'j1' and 'j2'): closed loops are not supported",
        id="two-parents",
    ),
    pytest.param(
        lambda: _link("a", 0) + _link("b", 0) + _link("c") + _joint("j1", "a", "c"),
        "c",
        "<robot>: no unique root link (candidates: a, b)",
        id="two-roots",
    ),
    pytest.param(
        lambda: _link("a") + _link("b") + _joint("j1", "a", "b") + _joint("j2", "b", "a"),
        "b",
        "<robot>: no unique root link (candidates: none: every link has a parent)",
        id="cycle",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "l1", "prismatic"),
        "l1",
        "<joint name='j1' type='prismatic'>: unsupported on the arm's path "
        "(only revolute, continuous and fixed joints)",
        id="prismatic",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "l1", "floating", limit=""),
        "l1",
        "<joint name='j1' type='floating'>: unsupported on the arm's path (only revolute, continuous and fixed joints)",
        id="floating",
    ),
    pytest.param(
        lambda: (
            _link("base", 0) + _link("l1") + _link("side") + _joint("j1", "base", "l1") + _joint("js", "base", "side")
        ),
        "l1",
        "<joint name='js' type='revolute'>: movable joint off the path from 'base' to 'l1' "
        "(branches are not supported)",
        id="branch",
    ),
    pytest.param(
        lambda: (
            "".join(_link(f"l{k}") for k in range(MAX_JOINTS + 2))
            + "".join(_joint(f"j{k}", f"l{k}", f"l{k + 1}") for k in range(MAX_JOINTS + 1))
        ),
        f"l{MAX_JOINTS + 1}",
        f"<robot>: {MAX_JOINTS + 1} movable joints on the path, more than MAX_JOINTS = {MAX_JOINTS}",
        id="too-many",
    ),
    pytest.param(
        lambda: (
            _link("base", 0)
            + _link("l1", 0)
            + _link("l2", 0)
            + _joint("j1", "base", "l1")
            + _joint("f", "l1", "l2", "fixed", limit="")
        ),
        "l2",
        "<joint name='j1' type='revolute'>: no mass beyond it (the arm's mass matrix would be singular)",
        id="zero-mass",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "l1", axis="0 0 2"),
        "l1",
        "<joint name='j1' type='revolute'> <axis>: not a unit vector (norm 2)",
        id="axis-not-unit",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "l1", axis="0 0 0"),
        "l1",
        "<joint name='j1' type='revolute'> <axis>: zero axis",
        id="axis-zero",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1", -1.0) + _joint("j1", "base", "l1"),
        "l1",
        "<link name='l1'> <mass value='-1.0'>: negative mass",
        id="negative-mass",
    ),
    pytest.param(
        lambda: (
            _link("base", 0)
            + _link("l1", inertia='ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"')
            + _joint("j1", "base", "l1")
        ),
        "l1",
        "<link name='l1'> <inertia>: not positive semidefinite (smallest eigenvalue -1 kg m^2)",
        id="inertia-not-psd",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "l1", limit='<limit effort="0"/>'),
        "l1",
        "<joint name='j1' type='revolute'> <limit effort='0'>: effort must be > 0 N m",
        id="effort-zero",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "l1", "continuous", limit=""),
        "l1",
        "<joint name='j1' type='continuous'>: missing <limit effort=...> (the joint's torque limit)",
        id="limit-missing",
    ),
    pytest.param(
        lambda: _link("base", 0) + _link("l1") + _joint("j1", "base", "ghost"),
        "l1",
        "<joint name='j1' type='revolute'>: refers to link 'ghost', which is not defined",
        id="unknown-link",
    ),
]


@pytest.mark.parametrize(("make", "tip", "expected"), BAD)
def test_bad_urdf(tmp_path, make, tip: str, expected: str) -> None:
    path = _write(tmp_path, make())
    with pytest.raises(VehicleError) as info:
        read_urdf(path, tip)
    assert str(info.value) == f"urdf '{path}': {expected}"
    assert "\n" not in str(info.value)
