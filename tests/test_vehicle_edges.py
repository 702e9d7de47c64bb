"""The Python edges for any vehicle: per-vehicle scenario tables, joint-waypoint validation, the
reach pose by inverse kinematics, ``--vehicle`` on the command line, inspect's mass properties
from the chain and the 6 x n allocation, and the package graph (no import cycles)."""

from __future__ import annotations

import ast
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from aeromanip.cli.main import main
from aeromanip.config.loader import ConfigError, load_config
from aeromanip.model import ik
from aeromanip.model.chain import pack_chain
from aeromanip.model.properties import mass_properties
from aeromanip.scenarios.loader import load_scenario, plan
from aeromanip.vehicle import allocation as alloc
from aeromanip.vehicle.build import vehicle_spec
from aeromanip.vehicle.catalog import choose_vehicle, load_vehicle_config, shipped_vehicles

ARMED = ("quad-hook", "hexa-3dof", "hexa-tilted", "octo-6dof")


# ---------------------------------------------------------------- scenarios per vehicle


def test_paper_scenarios_are_unchanged_by_the_vehicle_tables() -> None:
    # the paper's grab is the contract: its numbers, with or without naming the paper vehicle
    for name in ("grab", "hover", "arm-sweep"):
        assert load_scenario(name) == load_scenario(name, "paper")
    g = load_scenario("grab")
    assert g.arm.theta_deg == ((-80.0, 164.0),) and g.object.position == (0.0, 0.45, 0.74019237886)


@pytest.mark.parametrize("vehicle", ARMED)
def test_grab_object_is_at_the_end_effector_of_the_reach_pose(vehicle: str) -> None:
    """The planned reach pose puts the tip on the object from the level hover at (0, 0, 1) m
    (independent check: forward kinematics of the chain), and the stowed pose is the vehicle's."""
    sc = load_scenario("grab", vehicle)
    cfg = load_vehicle_config(vehicle, None, list(sc.config))
    pl = plan(sc, cfg, vehicle)
    chain = pack_chain(vehicle_spec(cfg).arm)
    assert pl.arm_wp.shape == (len(pl.arm_t), len(cfg.initial.theta_deg))
    assert np.allclose(np.degrees(pl.arm_wp[0]), cfg.initial.theta_deg, atol=1e-12)
    tip_world = np.array([0.0, 0.0, 1.0]) + ik.tip_position(chain, pl.reach_theta)
    assert np.allclose(tip_world, sc.object.position, atol=1e-9, rtol=0)
    assert np.allclose(pl.arm_wp[-1], pl.reach_theta)


def test_non_redundant_reach_poses_are_the_chosen_ones() -> None:
    # the TOML comments name the pose the object was placed for; for arms with at most 3 joints
    # the IK from the stowed pose returns exactly that pose
    for vehicle, pose in (("quad-hook", [45.0]), ("hexa-3dof", [25.0, 50.0, -40.0]), ("hexa-tilted", [-60.0, 60.0])):
        sc = load_scenario("grab", vehicle)
        pl = plan(sc, load_vehicle_config(vehicle, None, list(sc.config)), vehicle)
        assert np.allclose(np.degrees(pl.reach_theta), pose, atol=1e-9), vehicle


@pytest.mark.parametrize("vehicle", sorted(shipped_vehicles()))
def test_hover_plans_on_every_vehicle(vehicle: str) -> None:
    sc = load_scenario("hover", vehicle)
    cfg = load_vehicle_config(vehicle, None, list(sc.config))
    pl = plan(sc, cfg, vehicle)
    assert pl.arm_wp.shape == (1, len(cfg.initial.theta_deg))
    assert np.allclose(np.degrees(pl.arm_wp[0]), cfg.initial.theta_deg, atol=1e-12)


def test_wrong_joint_count_names_field_count_and_vehicle() -> None:
    sc = load_scenario("grab")  # the paper's two-joint waypoints
    cfg = load_vehicle_config("hexa-3dof")
    with pytest.raises(ConfigError) as info:
        plan(sc, cfg, "hexa-3dof")
    assert str(info.value) == (
        "scenario.arm.theta_deg[0] = [-80.0, 164.0]: expected 3 angles (one per joint of vehicle 'hexa-3dof'), got 2"
    )


SCENARIO = """
name = "s"
description = "d"
duration = 12.0
config = []
[reference]
times = [0.0]
position = [[0.0, 0.0, 1.0]]
yaw_deg = [0.0]
{arm}
[object]
enabled = true
position = [0.0, 0.45, 0.74019237886]
grasp_tolerance = 0.03
grasp_window = 1.0
{tables}
"""


def test_arm_waypoints_may_be_omitted_then_the_arm_holds_its_initial_pose(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(arm="[arm]\nreach_start = 5.0\nreach_duration = 3.0", tables=""))
    sc = load_scenario(p)
    cfg = load_config()
    pl = plan(sc, cfg)
    assert sc.arm.times is None and sc.arm.theta_deg is None
    assert list(pl.arm_t) == [0.0, 5.0, 8.0]
    assert np.allclose(np.degrees(pl.arm_wp[:2]), [cfg.initial.theta_deg] * 2, atol=1e-12)
    assert np.allclose(np.degrees(pl.reach_theta), [-60.0, 60.0], atol=1e-9)


def test_times_without_angles_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(arm="[arm]\ntimes = [0.0]", tables=""))
    with pytest.raises(ConfigError, match=r"^scenario.arm.theta_deg: missing \(needed with scenario.arm.times\)$"):
        load_scenario(p)


def test_vehicle_table_merges_over_the_scenario_and_is_validated(tmp_path: Path) -> None:
    tables = ("[vehicles.quad-hook.arm]\ntimes = [0.0]\ntheta_deg = [[10.0]]\n"
              "[vehicles.quad-hook.object]\nenabled = false")
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(arm="[arm]\ntimes = [0.0]\ntheta_deg = [[-80.0, 164.0]]", tables=tables))
    base, hook = load_scenario(p), load_scenario(p, "quad-hook")
    assert base.arm.theta_deg == ((-80.0, 164.0),) and base.object.enabled
    assert hook.arm.theta_deg == ((10.0,),) and not hook.object.enabled
    assert hook.object.position == base.object.position  # the rest of the table is kept
    bad = tables.replace("theta_deg = [[10.0]]", "theta_deg = [[10.0], [20.0]]")
    p.write_text(SCENARIO.format(arm="[arm]\ntimes = [0.0]\ntheta_deg = [[-80.0, 164.0]]", tables=bad))
    with pytest.raises(ConfigError, match=r"^scenario.vehicles.quad-hook: scenario.arm.theta_deg: 2 entries for 1"):
        load_scenario(p)


# ---------------------------------------------------------------- inspect



# `aeromanip inspect --theta 30 -70 --grasped --json` at the commit before the general core (3f91296,
# the 2-link closed forms of model/arm.py and the 4 x n allocation): the paper's numbers must not move
PAPER_INSPECT_30_M70 = {
    "theta_deg": [29.999999999999996, -70.0],
    "load_attached": True,
    "m_tot": 3.9,
    "zeta": [0.0, 0.30504502797111155, 0.04048488212251591],
    "com_total": [0.0, 0.07039500645487189, 0.009342665105195979],
    "J_tot": [[0.27758635967448264, 0.0, 0.0],
              [0.0, 0.17108143164132553, -0.0060866256368502895],
              [0.0, -0.006086625636850291, 0.4365049280331571]],
    "tau_arm": [-2.6932425519569434, 0.0, 0.0],
    "hover_thrust_per_rotor": [5.628377068900849, 4.880254137801698, 5.628377068900849,
                               7.124622931099151, 7.872745862198302, 7.124622931099151],
    "hover_feasible": True,
    "thrust_margin_low": 4.880254137801698,
    "thrust_margin_high": 4.2272541378016975,
    "end_effector": [0.0, 0.489620954071025, -0.04283628290596181]
}


def _inspect(capsys, *args: str) -> dict:
    assert main(["inspect", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_inspect_paper_equals_the_closed_forms(capsys) -> None:
    """Paper arm hanging down, load attached: closed forms of Eq. 8-12 (pivot at O_h)."""
    d = _inspect(capsys, "--theta", "-90", "0", "--grasped")
    m1 = m2 = 0.35
    ml = 0.2
    assert d["m_tot"] == pytest.approx(3.0 + m1 + m2 + ml, abs=1e-12)
    z = -(m1 * 0.15 + m2 * 0.45 + ml * 0.6) / (m1 + m2 + ml)
    assert np.allclose(d["zeta"], [0.0, 0.0, z], atol=1e-12)
    assert np.allclose(d["end_effector"], [0.0, 0.0, -0.6], atol=1e-12)
    # rods of length 0.3 hanging along -z: Jxx = Jyy = J_h + sum m (l^2/12 + c^2) + ml 0.6^2
    add = m1 * (0.09 / 12 + 0.15**2) + m2 * (0.09 / 12 + 0.45**2) + ml * 0.36
    J = np.array(d["J_tot"])
    assert J[0, 0] == pytest.approx(0.166 + add, abs=1e-12) and J[1, 1] == pytest.approx(0.166 + add, abs=1e-12)
    assert np.allclose(d["tau_arm"], 0.0, atol=1e-12)  # CoM straight below O_h
    assert np.allclose(d["hover_thrust_per_rotor"], 3.9 * 9.81 / 6, atol=1e-12)


def test_inspect_paper_json_equals_todays(capsys) -> None:
    d = _inspect(capsys, "--theta", "30", "-70", "--grasped")
    assert d.keys() == PAPER_INSPECT_30_M70.keys()
    for k, v in PAPER_INSPECT_30_M70.items():
        assert np.allclose(np.array(d[k], dtype=float), np.array(v, dtype=float), atol=1e-12, rtol=0), k


def test_inspect_octo_holds_its_weight_with_the_allocation(capsys) -> None:
    cfg = load_vehicle_config("octo-6dof")
    theta = [0.0, 80.0, -140.0, 0.0, 60.0, 0.0]
    d = _inspect(capsys, "--vehicle", "octo-6dof", "--theta", *map(str, theta), "--grasped")
    v = vehicle_spec(cfg)
    masses = v.body_mass + sum(j.mass for j in v.arm.joints) + cfg.load.mass
    assert d["m_tot"] == pytest.approx(masses, abs=1e-12)
    f = np.array(d["hover_thrust_per_rotor"])
    wrench = alloc.allocation_of(v.rotors) @ f
    g = cfg.environment.gravity
    assert wrench[2] == pytest.approx(masses * g, rel=1e-9)  # the thrust holds the weight
    assert np.allclose(wrench[3:], -np.array(d["tau_arm"]), atol=1e-9)  # and cancels the arm's torque
    assert d["hover_feasible"] and len(f) == 8


def test_inspect_tilted_rotors_push_no_net_side_force(capsys) -> None:
    d = _inspect(capsys, "--vehicle", "hexa-tilted", "--theta", "0", "0")
    v = vehicle_spec(load_vehicle_config("hexa-tilted"))
    w = alloc.allocation_of(v.rotors) @ np.array(d["hover_thrust_per_rotor"])
    assert np.allclose(w[:2], 0.0, atol=1e-9) and w[2] == pytest.approx(d["m_tot"] * 9.81, rel=1e-9)
    assert np.allclose(w[3:], -np.array(d["tau_arm"]), atol=1e-9)


def test_inspect_wrong_angle_count_is_one_line(capsys) -> None:
    assert main(["inspect", "--vehicle", "hexa-3dof", "--theta", "0", "0"]) == 2
    err = capsys.readouterr().err
    assert err == ("aeromanip inspect: error: --theta: 2 angles given, vehicle 'hexa-3dof' has 3 joints "
                   "(one angle in degrees per joint)\n")


def test_inspect_mass_properties_api_refuses_a_wrong_count() -> None:
    with pytest.raises(ValueError, match="3 angles for 2 joints"):
        mass_properties(load_config(), np.zeros(3))


# ---------------------------------------------------------------- --vehicle


@pytest.mark.parametrize("cmd", [["run", "hover"], ["reproduce", "--no-animation"], ["inspect"]])
def test_bad_vehicle_is_one_line_exit_2_and_no_output(cmd, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    extra = ["--out", str(out)] if cmd[0] != "inspect" else []
    assert main([*cmd, "--vehicle", "no-such-vehicle", *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vehicle 'no-such-vehicle': unknown (shipped: " in err
    assert not out.exists()
    assert main([*cmd, "--vehicle", str(tmp_path / "missing.toml"), *extra]) == 2
    assert "no such file" in capsys.readouterr().err and not out.exists()


def test_vehicle_choice_records_name_and_hash(tmp_path: Path) -> None:
    import hashlib

    c = choose_vehicle("quad")
    assert c.name == "quad" and c.sha256 == hashlib.sha256(Path(c.file).read_bytes()).hexdigest()
    own = tmp_path / "my-quad.toml"
    own.write_bytes(Path(c.file).read_bytes())
    mine = choose_vehicle(str(own))
    assert mine.name == "my-quad" and mine.sha256 == c.sha256
    assert choose_vehicle(None).as_json() == {"name": "paper", "file": None, "sha256": None}


# ---------------------------------------------------------------- package graph


def _module_level_edges(root: Path) -> dict[str, dict[str, set[str]]]:
    edges: dict[str, dict[str, set[str]]] = {}
    for f in root.rglob("*.py"):
        rel = f.relative_to(root)
        node = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        for st in ast.parse(f.read_text(encoding="utf-8")).body:  # module level only
            mods = []
            if isinstance(st, ast.Import):
                mods = [a.name for a in st.names]
            elif isinstance(st, ast.ImportFrom) and st.module and st.level == 0:
                mods = [st.module] + [f"{st.module}.{a.name}" for a in st.names]
            for m in mods:
                p = m.split(".")
                if p[0] == "aeromanip" and len(p) > 1 and p[1] != node:
                    if (root / p[1]).is_dir() or (root / f"{p[1]}.py").exists():
                        edges.setdefault(node, {}).setdefault(p[1], set()).add(str(rel))
    return edges


def _cycles() -> list[str]:
    import aeromanip

    edges = _module_level_edges(Path(aeromanip.__file__).parent)
    return [f"{a} <-> {b}" for a, b in itertools.combinations(sorted(edges), 2)
            if b in edges.get(a, {}) and a in edges.get(b, {})]


def test_runner_scenarios_and_sim_import_no_cycle() -> None:
    cycles = _cycles()
    assert not [c for c in cycles if "runner" in c or "scenarios" in c], cycles


def test_no_two_subpackages_import_each_other() -> None:
    """At module level (a function-level import to break a cycle would only hide it, so the
    remaining lazy ones are listed in the README's layout notes)."""
    assert _cycles() == []
