"""Vehicles: the 6 x n allocation and its checks, vehicles from configuration (circle, positions,
tilted directions, [[arm.joints]], URDF, none), the shipped vehicles, and their one-line errors."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from aeromanip.cli.main import main
from aeromanip.config.loader import ConfigError, load_config, to_toml
from aeromanip.errors import AeromanipError, CampaignError, ResultsError, VehicleError
from aeromanip.model.rotors import allocation_matrix, hexacopter_positions
from aeromanip.vehicle import allocation as alloc
from aeromanip.vehicle.build import allocation, arm_mass, vehicle_spec
from aeromanip.vehicle.catalog import (
    load_vehicle_config,
    resolve_vehicle,
    shipped_vehicles,
    vehicle_summary,
    vehicles_folder,
)

SHIPPED = ["hexa-3dof", "hexa-tilted", "octo-6dof", "paper", "quad", "quad-hook"]
PAPER_ANGLES = "[-30.0, -90.0, -150.0, 150.0, 90.0, 30.0]"


# ---------------------------------------------------------------- errors


def test_error_hierarchy_and_one_line() -> None:
    assert issubclass(ConfigError, AeromanipError) and issubclass(AeromanipError, ValueError)
    assert issubclass(VehicleError, ConfigError)
    assert not issubclass(CampaignError, ConfigError) and issubclass(CampaignError, AeromanipError)
    assert issubclass(ResultsError, AeromanipError)
    assert str(ResultsError("a\nb\rc")) == "a\\nb\\rc"
    from aeromanip.config import loader

    assert loader.ConfigError is ConfigError


# ---------------------------------------------------------------- allocation


def test_paper_rows_equal_eq7_exactly() -> None:
    cfg = load_config()
    B = allocation(vehicle_spec(cfg))
    r = cfg.rotors
    eq7 = allocation_matrix(hexacopter_positions(r.radius, r.angles_deg), r.spin, r.yaw_moment_coefficient)
    assert B.shape == (6, 6)
    assert np.array_equal(B[2:6], eq7)
    assert np.array_equal(B[0:2], np.zeros((2, 6)))
    assert alloc.rank(B) == 4 and not alloc.fully_actuated(B)


def test_tilted_column_by_hand() -> None:
    d = np.array([0.6, 0.0, 0.8])
    B = alloc.wrench_matrix([[0.0, 0.5, 0.1]], [d], [-1], 0.02)
    # r x d = (0.5 * 0.8 - 0.1 * 0, 0.1 * 0.6 - 0, 0 - 0.5 * 0.6); drag -0.02 d
    np.testing.assert_allclose(B[:, 0], [0.6, 0.0, 0.8, 0.4 - 0.012, 0.06, -0.3 - 0.016], atol=1e-15)


def test_hexa_tilted_is_fully_actuated() -> None:
    cfg = load_vehicle_config("hexa-tilted")
    B = allocation(vehicle_spec(cfg))
    assert alloc.rank(B) == 6 and alloc.fully_actuated(B)
    np.testing.assert_allclose(alloc.mean_direction(B), [0.0, 0.0, 1.0], atol=1e-12)
    # it can push sideways with no torque while holding its weight: an 8 N lateral force
    w = np.array([8.0, 0.0, 38.259, 0.0, 0.0, 0.0])
    f, res = alloc.bounded_least_squares(B, w, 0.0, 12.1)
    assert res < 1e-8 and f.max() <= 12.1


def test_same_spin_refused_with_exact_message() -> None:
    with pytest.raises(VehicleError) as info:
        load_config(overrides=["rotors.spin=[1, 1, 1, 1, 1, 1]"])
    assert str(info.value) == (
        f"rotors.angles_deg = {PAPER_ANGLES}: layout (with rotors.spin and yaw_moment_coefficient) cannot "
        "produce independent thrust, roll, pitch and yaw (allocation rank 3 < 4: thrust and yaw are not independent)"
    )


def test_no_yaw_moment_refused() -> None:
    with pytest.raises(VehicleError) as info:
        load_config(overrides=["rotors.yaw_moment_coefficient=0"])
    assert str(info.value).endswith("(allocation rank 3 < 4: no yaw authority)")


def test_layout_problem_names_the_missing_axis() -> None:
    pos = [[0.5, 0, 0], [-0.5, 0, 0], [0.3, 0, 0], [-0.3, 0, 0]]
    B = alloc.wrench_matrix(pos, [[0, 0, 1]] * 4, [1, -1, -1, 1], 0.01)
    assert alloc.layout_problem(B) == "allocation rank 3 < 4: no roll authority"
    B = alloc.wrench_matrix(pos, [[0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 0, -1]], [1, -1, 1, -1], 0.01)
    assert alloc.layout_problem(B) == "the thrust directions cancel: no net thrust"


def test_hover_margin_of_the_paper() -> None:
    cfg = load_config()
    B = allocation(vehicle_spec(cfg))
    weight = 3.9 * 9.81
    assert alloc.hover_margin(B, weight, 0.0, 12.1) == pytest.approx(6 * 12.1 / weight, rel=1e-9)
    assert alloc.hover_reachable(B, 6 * 12.1 * 0.999, 0.0, 12.1)[0]
    assert not alloc.hover_reachable(B, 6 * 12.1 * 1.001, 0.0, 12.1)[0]


def test_asymmetric_hover_out_of_reach() -> None:
    """Rotors all ahead of the CoM but one: the sum of the bounds holds the weight, the torque
    balance does not."""
    doc = [
        "rotors.positions=[[0.6, 0.3, 0], [0.6, -0.3, 0], [0.5, 0.3, 0], [0.5, -0.3, 0], "
        "[-0.1, 0.2, 0], [-0.1, -0.2, 0]]",
    ]
    with pytest.raises(VehicleError) as info:
        load_config(overrides=doc)
    assert str(info.value) == (
        "rotors.thrust_max = 12.1: level hover at the vehicle's weight with its load (38.26 N, no torque) "
        "is out of reach within [0, 12.1] N per rotor"
    )


# ---------------------------------------------------------------- rotors from configuration


def test_positions_replace_the_circle() -> None:
    cfg = load_config(
        overrides=[
            "rotors.positions=[[0.3, 0.3, 0.05], [-0.3, 0.3, 0.05], [-0.3, -0.3, 0.05], [0.3, -0.3, 0.05]]",
            "rotors.spin=[1, -1, 1, -1]",
        ]
    )
    v = vehicle_spec(cfg)
    assert v.n_rotors == 4
    assert v.rotors[1].position == (-0.3, 0.3, 0.05)
    assert v.rotors[1].direction == (0.0, 0.0, 1.0)
    assert v.rotors[1].thrust_max == 12.1 and v.rotors[1].spin == -1


def test_direction_must_be_unit() -> None:
    with pytest.raises(VehicleError) as info:
        load_config(overrides=["rotors.directions=[[0,0,1],[0,0,1],[0,0,1.01],[0,0,1],[0,0,1],[0,0,1]]"])
    assert str(info.value) == "rotors.directions[2] = [0.0, 0.0, 1.01]: must be a unit vector within 1e-06 (norm 1.01)"
    with pytest.raises(VehicleError) as info:
        load_config(overrides=["rotors.directions=[[0,0,1]]"])
    assert str(info.value) == (
        "rotors.directions = [[0.0, 0.0, 1.0]]: needs one direction per rotor (6 in rotors.angles_deg)"
    )


# ---------------------------------------------------------------- shipped vehicles


def test_shipped_names() -> None:
    assert list(shipped_vehicles()) == SHIPPED
    assert load_vehicle_config("paper") == load_config()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_vehicle_validates_with_margin(name: str) -> None:
    cfg = load_vehicle_config(name)
    v = vehicle_spec(cfg)
    B = allocation(v)
    assert alloc.layout_problem(B) is None
    assert alloc.rank(B[3:6]) == 3  # torque about every axis
    weight = (v.body_mass + arm_mass(v) + cfg.load.mass) * cfg.environment.gravity
    assert alloc.hover_margin(B, weight, cfg.rotors.thrust_min, cfg.rotors.thrust_max) >= 1.5
    assert len(cfg.initial.theta_deg) == v.n_joints
    assert len(cfg.arm.torque_limit) == v.n_joints
    text = resolve_vehicle(name).read_text(encoding="utf-8")
    assert text.startswith("# ")


EXPECTED = {
    # name: (rotors, joints, rank, body kg, arm kg, hover N per rotor with the load)
    "paper": (6, 2, 4, 3.0, 0.7, 3.9 * 9.81 / 6),
    "quad": (4, 0, 4, 1.5, 0.0, 1.5 * 9.81 / 4),
    "quad-hook": (4, 1, 4, 1.5, 0.1, 1.7 * 9.81 / 4),
    "hexa-3dof": (6, 3, 4, 3.0, 0.75, 3.95 * 9.81 / 6),
    "hexa-tilted": (6, 2, 6, 3.0, 0.7, 3.9 * 9.81 / 6 / math.cos(math.radians(25))),
    "octo-6dof": (8, 6, 4, 8.3, 1.95, 10.75 * 9.81 / 8),
}


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_vehicle_numbers(name: str) -> None:
    n_rot, n_j, rk, m_body, m_arm, f_hover = EXPECTED[name]
    cfg = load_vehicle_config(name)
    v = vehicle_spec(cfg)
    B = allocation(v)
    assert (v.n_rotors, v.n_joints, alloc.rank(B)) == (n_rot, n_j, rk)
    assert v.body_mass == pytest.approx(m_body) and arm_mass(v) == pytest.approx(m_arm)
    ok, f = alloc.hover_reachable(B, (m_body + m_arm + cfg.load.mass) * 9.81, 0.0, cfg.rotors.thrust_max)
    assert ok
    np.testing.assert_allclose(f, f_hover, rtol=1e-6)


def test_octo_body_lumps_the_urdf_mount() -> None:
    v = vehicle_spec(load_vehicle_config("octo-6dof"))
    c = -0.15 - 0.02  # mount CoM in body axes
    np.testing.assert_allclose(np.diag(v.body_inertia), [0.45 + 6e-4 + 0.3 * c * c, 0.45 + 6e-4 + 0.3 * c * c, 0.851])
    assert v.extra["root_link"] == "arm_mount"
    assert v.arm.source == str(vehicles_folder() / "octo-6dof.urdf")
    assert v.arm.pivot == (0.0, 0.0, -0.15)


def test_hexa_3dof_joints() -> None:
    arm = vehicle_spec(load_vehicle_config("hexa-3dof")).arm
    assert [j.axis for j in arm.joints] == [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)]
    assert [j.torque_limit for j in arm.joints] == [2.0, 4.0, 2.0]
    assert arm.joints[1].origin_xyz == (0.0, 0.0, -0.06)
    assert arm.joints[1].lower == pytest.approx(math.radians(-30)) and arm.joints[1].link_name == "upper_arm"
    assert arm.tip_link == 2 and arm.tip_offset == (0.25, 0.0, 0.0) and arm.pivot == (0.0, 0.0, -0.05)


def test_resolve_vehicle(tmp_path) -> None:
    assert resolve_vehicle("quad") == vehicles_folder() / "quad.toml"
    with pytest.raises(VehicleError) as info:
        resolve_vehicle("blimp")
    assert str(info.value) == f"vehicle 'blimp': unknown (shipped: {', '.join(SHIPPED)}; or give a .toml file)"
    with pytest.raises(VehicleError) as info:
        resolve_vehicle(tmp_path / "none.toml")
    assert str(info.value) == f"vehicle '{tmp_path / 'none.toml'}': no such file"


def test_layer_order(tmp_path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text("[body]\nmass = 1.6\n[rotors]\nthrust_max = 9.0\n", encoding="utf-8")
    cfg = load_vehicle_config("quad", path, ["body.mass=1.7"])
    assert cfg.body.mass == 1.7  # --set over --config
    assert cfg.rotors.thrust_max == 9.0  # --config over the vehicle
    assert cfg.rotors.radius == 0.225  # the vehicle over paper.toml
    assert cfg.control.attitude.k1 == (10.0, 10.0, 6.0)  # paper.toml


def test_urdf_path_relative_to_the_file_naming_it(tmp_path) -> None:
    sub = tmp_path / "robots"
    sub.mkdir()
    shutil.copy(vehicles_folder() / "octo-6dof.urdf", sub / "my-arm.urdf")
    cfg_file = sub / "mine.toml"
    cfg_file.write_text('[arm]\nurdf = "my-arm.urdf"\n', encoding="utf-8")
    cfg = load_vehicle_config("octo-6dof", cfg_file)
    assert cfg.arm.urdf == str((sub / "my-arm.urdf").resolve())
    assert cfg.arm.torque_limit == (10.0, 10.0, 8.0, 3.0, 3.0, 2.0)


def test_urdf_replaces_the_paper_arm(tmp_path) -> None:
    """A layer naming a URDF drops the paper's two torque limits; the initial pose must follow."""
    cfg_file = tmp_path / "mine.toml"
    cfg_file.write_text(f'[arm]\nurdf = "{vehicles_folder() / "octo-6dof.urdf"}"\ntip_link = "tcp"\n', encoding="utf-8")
    with pytest.raises(VehicleError) as info:
        load_config(cfg_file)
    assert str(info.value) == "initial.theta_deg = [-80.0, 164.0]: expected a list of 6 values, got 2 (one per joint)"
    cfg = load_config(cfg_file, ["initial.theta_deg=[0,0,0,0,0,0]", "initial.theta_rate_deg=[0,0,0,0,0,0]"])
    assert cfg.arm.torque_limit == (10.0, 10.0, 8.0, 3.0, 3.0, 2.0)
    cfg = load_config(
        cfg_file,
        [
            "initial.theta_deg=[0,0,0,0,0,0]",
            "initial.theta_rate_deg=[0,0,0,0,0,0]",
            "arm.torque_limit=[9, 9, 7, 2, 2, 1]",
        ],
    )
    assert [j.torque_limit for j in vehicle_spec(cfg).arm.joints] == [9.0, 9.0, 7.0, 2.0, 2.0, 1.0]


# ---------------------------------------------------------------- one-line errors


def test_theta_length_mismatch() -> None:
    with pytest.raises(VehicleError) as info:
        load_vehicle_config("hexa-3dof", overrides=["initial.theta_deg=[0, 10]"])
    assert str(info.value) == "initial.theta_deg = [0.0, 10.0]: expected a list of 3 values, got 2 (one per joint)"
    with pytest.raises(VehicleError) as info:
        load_vehicle_config("quad", overrides=["initial.theta_rate_deg=[0]"])
    assert str(info.value) == "initial.theta_rate_deg = [0.0]: expected a list of 0 values, got 1 (one per joint)"


def test_torque_limit_one_per_joint() -> None:
    with pytest.raises(VehicleError) as info:
        load_vehicle_config("hexa-3dof", overrides=["arm.torque_limit=[1, 2]"])
    assert str(info.value) == "arm.torque_limit = [1.0, 2.0]: expected a list of 3 values, got 2 (one per joint)"
    with pytest.raises(VehicleError) as info:
        load_config(overrides=["arm.torque_limit=[4]"])
    assert str(info.value) == "arm.torque_limit = [4.0]: expected a list of 2 values, got 1 (one per joint)"


def test_disabling_the_arm_drops_its_limits() -> None:
    cfg = load_config(overrides=["arm.enabled=false", "initial.theta_deg=[]", "initial.theta_rate_deg=[]"])
    assert cfg.arm.torque_limit == () and vehicle_spec(cfg).arm is None


JOINT = '{name = "j", axis = [1, 0, 0], mass = 0.2, inertia = [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]]'


@pytest.mark.parametrize(
    ("joint", "expected"),
    [
        (JOINT + ", torque_limit = 1}", None),
        (JOINT + "}", "arm.joints[0].torque_limit: missing (give it, or one per joint in arm.torque_limit)"),
        (
            JOINT.replace("[1, 0, 0]", "[0, 0.5, 0]") + ", torque_limit = 1}",
            "arm.joints[0].axis = [0.0, 0.5, 0.0]: must be a unit vector within 1e-06 (norm 0.5)",
        ),
        (
            JOINT.replace("mass = 0.2", "mass = 0") + ", torque_limit = 1}",
            "arm.joints[0].mass = 0.0: no mass beyond joint 'j' (the arm's mass matrix would be singular)",
        ),
        (
            JOINT.replace("[0, 1e-3, 0]", "[0, -1e-3, 0]") + ", torque_limit = 1}",
            "arm.joints[0].inertia = [[0.001, 0.0, 0.0], [0.0, -0.001, 0.0], [0.0, 0.0, 0.001]]: "
            "must be positive semidefinite (smallest eigenvalue -0.001)",
        ),
        (
            JOINT + ", torque_limit = 1, lower_deg = 10, upper_deg = -10}",
            "arm.joints[0].upper_deg = -10.0: must be >= lower_deg = 10 deg",
        ),
        (JOINT + ", torque_limit = -1}", "arm.joints[0].torque_limit = -1.0: must be > 0 N m"),
    ],
)
def test_toml_joint_errors(tmp_path, joint: str, expected: str | None) -> None:
    path = tmp_path / "v.toml"
    path.write_text(f"[arm]\njoints = [{joint}]\n[initial]\ntheta_deg = [0]\ntheta_rate_deg = [0]\n", encoding="utf-8")
    if expected is None:
        arm = vehicle_spec(load_config(path)).arm
        assert arm.n_joints == 1 and arm.joints[0].lower == -math.inf and arm.joints[0].link_name == "j_link"
        return
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value) == expected


# ---------------------------------------------------------------- round trip and list


@pytest.mark.parametrize("name", SHIPPED)
def test_to_toml_roundtrip(tmp_path, name: str) -> None:
    cfg = load_vehicle_config(name)
    path = tmp_path / "back.toml"
    path.write_text(to_toml(cfg), encoding="utf-8")
    back = load_config(path)
    assert back == cfg
    hash(back)


def test_list_shows_the_vehicles(capsys) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "vehicles:" in out
    for name in SHIPPED:
        assert f"  {name:14s} {vehicle_summary(load_vehicle_config(name))}: " in out
    assert "hexa-tilted    6 rotors, 2 joints, rank 6 (fully actuated): " in out
    assert "quad           4 rotors, no arm, rank 4 (under-actuated): Bare X quadrotor" in out
