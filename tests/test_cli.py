"""The command line, run as a user runs it: ``python -m aeromanip ...`` in a subprocess."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

G = 9.81
M_HEXA = 3.0
M_LINK = 0.35
L_LINK = 0.3
M_LOAD = 0.2
RADIUS = 0.6
ANGLES_DEG = (-30.0, -90.0, -150.0, 150.0, 90.0, 30.0)
THRUST_MAX = 12.1

JSON_KEYS = {"m_tot", "zeta", "J_tot", "tau_arm", "hover_thrust_per_rotor", "end_effector"}


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "aeromanip", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def inspect_json(*args: str, cwd: Path | None = None) -> dict:
    res = run_cli("inspect", "--json", *args, cwd=cwd)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    assert len(res.stdout.strip().splitlines()) == 1  # one JSON object on one line
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def level(tmp_path_factory) -> dict:
    """``inspect --theta 0 0 --json`` run from an unrelated directory (packaged data, not cwd)."""
    return inspect_json("--theta", "0", "0", cwd=tmp_path_factory.mktemp("elsewhere"))


def rotor_xy() -> list[tuple[float, float]]:
    return [(RADIUS * math.cos(math.radians(a)), RADIUS * math.sin(math.radians(a))) for a in ANGLES_DEG]


# ---------------------------------------------------------------- inspect: table


def test_inspect_table() -> None:
    res = run_cli("inspect", "--theta", "0", "0")
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    out = res.stdout
    assert re.search(r"m_tot\s+3\.7000 kg", out)
    for word in ("zeta", "J_tot", "tau_arm", "hover thrust", "thrust bounds", "margin", "end effector"):
        assert word in out
    assert "NOT FEASIBLE" not in out


def test_inspect_table_flags_infeasible_hover() -> None:
    # the weight can be held (6 x 6.5 N > 36.3 N) but not the arm torque at theta (0, 0)
    res = run_cli("inspect", "--theta", "0", "0", "--set", "rotors.thrust_max=6.5")
    assert res.returncode == 0, res.stderr
    assert "NOT FEASIBLE" in res.stdout


# ---------------------------------------------------------------- inspect: JSON at theta (0, 0)


def test_json_keys(level: dict) -> None:
    assert JSON_KEYS <= set(level)


def test_json_mass(level: dict) -> None:
    assert level["m_tot"] == pytest.approx(M_HEXA + 2 * M_LINK)
    assert level["m_tot"] == pytest.approx(3.7)


def test_json_inertia_symmetric(level: dict) -> None:
    J = level["J_tot"]
    assert len(J) == 3 and all(len(row) == 3 for row in J)
    for i in range(3):
        for j in range(3):
            assert J[i][j] == pytest.approx(J[j][i], abs=1e-12)


def test_json_inertia_parallel_axis(level: dict) -> None:
    """Arm along +y_b: slender rods at 0.15 m and 0.45 m from O_h add to Jxx and Jzz only."""
    rod = M_LINK * L_LINK**2 / 12
    added = 2 * rod + M_LINK * (0.15**2 + 0.45**2)
    J = level["J_tot"]
    assert J[0][0] == pytest.approx(0.166 + added)
    assert J[1][1] == pytest.approx(0.166)
    assert J[2][2] == pytest.approx(0.330 + added)
    assert J[0][1] == pytest.approx(0, abs=1e-12)


def test_json_end_effector_and_zeta(level: dict) -> None:
    assert level["end_effector"] == pytest.approx([0.0, 2 * L_LINK, 0.0], abs=1e-12)
    assert level["zeta"] == pytest.approx([0.0, L_LINK, 0.0], abs=1e-12)  # mean of 0.15 and 0.45


def test_json_tau_arm(level: dict) -> None:
    m_t = 2 * M_LINK
    assert level["tau_arm"] == pytest.approx([-m_t * G * L_LINK, 0.0, 0.0], abs=1e-12)


def test_json_hover_thrust_holds_weight(level: dict) -> None:
    f = level["hover_thrust_per_rotor"]
    assert len(f) == 6
    assert sum(f) == pytest.approx(level["m_tot"] * G)


def test_json_hover_thrust_cancels_arm_torque(level: dict) -> None:
    """Moment arms of Eq. 7: thrust f at (x, y) gives torque f [y, -x, 0] about O_h."""
    f = level["hover_thrust_per_rotor"]
    tau = level["tau_arm"]
    xy = rotor_xy()
    roll = sum(fi * y for fi, (_, y) in zip(f, xy, strict=True))
    pitch = sum(-fi * x for fi, (x, _) in zip(f, xy, strict=True))
    assert roll + tau[0] == pytest.approx(0.0, abs=1e-9)
    assert pitch + tau[1] == pytest.approx(0.0, abs=1e-9)


def test_json_thrust_margins(level: dict) -> None:
    f = level["hover_thrust_per_rotor"]
    assert all(0.0 <= fi <= THRUST_MAX for fi in f)
    assert level["thrust_margin_low"] == pytest.approx(min(f) - 0.0)
    assert level["thrust_margin_high"] == pytest.approx(THRUST_MAX - max(f))
    assert level["hover_feasible"] is True


def test_json_default_theta_is_initial_pose() -> None:
    data = inspect_json()
    assert data["theta_deg"] == pytest.approx([-80.0, 164.0])


# ---------------------------------------------------------------- --grasped, --set, --config


def test_grasped_adds_load(level: dict) -> None:
    data = inspect_json("--theta", "0", "0", "--grasped")
    assert data["m_tot"] == pytest.approx(level["m_tot"] + M_LOAD)
    assert data["load_attached"] is True
    assert sum(data["hover_thrust_per_rotor"]) == pytest.approx(data["m_tot"] * G)
    # the load hangs at the end effector: tau_x = -g (m_t 0.3 + m_load 0.6)
    assert data["tau_arm"][0] == pytest.approx(-G * (2 * M_LINK * L_LINK + M_LOAD * 2 * L_LINK))


def test_set_changes_output(level: dict) -> None:
    data = inspect_json("--theta", "0", "0", "--set", "body.mass=3.5", "--set", "arm.link2.length=0.4")
    assert data["m_tot"] == pytest.approx(3.5 + 2 * M_LINK)
    assert data["end_effector"] == pytest.approx([0.0, L_LINK + 0.4, 0.0], abs=1e-12)
    assert data["J_tot"] != level["J_tot"]


def test_set_in_table() -> None:
    res = run_cli("inspect", "--theta", "0", "0", "--set", "arm.link1.mass=0.5")
    assert res.returncode == 0, res.stderr
    assert re.search(r"m_tot\s+3\.8500 kg", res.stdout)


def test_set_quadrotor() -> None:
    data = inspect_json(
        "--theta", "0", "0", "--set", "rotors.angles_deg=[45, 135, -135, -45]", "--set", "rotors.spin=[1,-1,1,-1]"
    )
    assert len(data["hover_thrust_per_rotor"]) == 4
    assert sum(data["hover_thrust_per_rotor"]) == pytest.approx(data["m_tot"] * G)


def test_config_file_changes_output(tmp_path: Path) -> None:
    cfg = tmp_path / "vehicle.toml"
    cfg.write_text("[body]\nmass = 3.2\n\n[arm.link1]\nlength = 0.4\n", encoding="utf-8")
    data = inspect_json("--theta", "0", "0", "--config", str(cfg))
    assert data["m_tot"] == pytest.approx(3.2 + 2 * M_LINK)
    assert data["end_effector"] == pytest.approx([0.0, 0.4 + L_LINK, 0.0], abs=1e-12)


def test_set_overrides_config_file(tmp_path: Path) -> None:
    cfg = tmp_path / "vehicle.toml"
    cfg.write_text("[body]\nmass = 3.2\n", encoding="utf-8")
    data = inspect_json("--theta", "0", "0", "--config", str(cfg), "--set", "body.mass=4.0")
    assert data["m_tot"] == pytest.approx(4.0 + 2 * M_LINK)


def test_theta_in_degrees() -> None:
    """--theta -90 0: the arm hangs straight down below O_h, no gravity torque."""
    data = inspect_json("--theta", "-90", "0")
    assert data["end_effector"] == pytest.approx([0.0, 0.0, -2 * L_LINK], abs=1e-12)
    assert data["tau_arm"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


# ---------------------------------------------------------------- bad input


def _bad_toml(tmp: Path) -> list[str]:
    p = tmp / "broken.toml"
    p.write_text("[body\nmass = 3\n", encoding="utf-8")
    return ["--config", str(p)]


def _nan_toml(tmp: Path) -> list[str]:
    p = tmp / "nan.toml"
    p.write_text("[body]\nmass = nan\n", encoding="utf-8")
    return ["--config", str(p)]


def _unknown_in_file(tmp: Path) -> list[str]:
    p = tmp / "unknown.toml"
    p.write_text("[rotors]\ncount = 6\n", encoding="utf-8")
    return ["--config", str(p)]


BAD_CLI = [
    # (argv after "aeromanip", or a function of tmp_path giving the argv after "inspect"; must appear)
    pytest.param(["inspect", "--set", "body.mass=-1"], "body.mass", id="mass-negative"),
    pytest.param(["inspect", "--set", "arm.link2.length=0"], "arm.link2.length", id="length-zero"),
    pytest.param(["inspect", "--set", "body.inertia=[[1,0,0],[0,-1,0],[0,0,1]]"], "body.inertia", id="not-pd"),
    pytest.param(["inspect", "--set", "body.foo=1"], "body.foo", id="unknown-key"),
    pytest.param(["inspect", "--set", "motors.count=1"], "motors", id="unknown-section"),
    pytest.param(["inspect", "--set", "body.mass=heavy"], "body.mass", id="wrong-type"),
    pytest.param(["inspect", "--set", "body.mass=true"], "body.mass", id="bool-for-number"),
    pytest.param(["inspect", "--set", "arm.pivot=[0,0]"], "arm.pivot", id="list-length"),
    pytest.param(["inspect", "--set", "rotors.spin=[-1,1,-1,1,-1,2]"], "rotors.spin", id="spin-2"),
    pytest.param(["inspect", "--set", "rotors.thrust_max=5"], "rotors.thrust_max", id="cannot-hover"),
    pytest.param(["inspect", "--set", "rotors.thrust_min=7"], "rotors.thrust_min", id="cannot-descend"),
    pytest.param(["inspect", "--set", "rotors.spin=[1,1,1,1,1,1]"], "rotors", id="rank-deficient"),
    pytest.param(["inspect", "--set", "body.mass=nan"], "body.mass", id="nan"),
    pytest.param(["inspect", "--set", "body.mass"], "body.mass", id="override-no-equals"),
    pytest.param(["inspect", "--set", "body=3"], "body", id="override-section"),
    pytest.param(["inspect", "--set", "simulation.duration=0.0001"], "simulation.duration", id="duration"),
    pytest.param(["inspect", "--set", "arm.link1.com=0.5"], "arm.link1.com", id="com-beyond-link"),
    pytest.param(["inspect", "--set", "arm.link1.length=1e300"], "arm.link1.length", id="overflow"),
    pytest.param(["inspect", "--set", "bo\ndy.mass=1"], "bo\\ndy", id="line-break-in-key"),
    pytest.param(["inspect", "--config", "/nonexistent/vehicle.toml"], "vehicle.toml", id="missing-config"),
    pytest.param(_bad_toml, "broken.toml", id="invalid-toml"),
    pytest.param(_nan_toml, "body.mass", id="nan-in-file"),
    pytest.param(_unknown_in_file, "rotors.count", id="unknown-key-in-file"),
    pytest.param(["inspect", "--theta", "abc", "0"], "--theta", id="theta-not-a-number"),
    pytest.param(["inspect", "--theta", "0"], "--theta", id="theta-one-value"),
    pytest.param(["inspect", "--theta", "nan", "0"], "--theta", id="theta-nan"),
    pytest.param(["inspect", "--theta", "0", "inf"], "--theta", id="theta-inf"),
    pytest.param(["inspect", "--bogus"], "--bogus", id="unknown-option"),
    pytest.param(["frobnicate"], "frobnicate", id="unknown-subcommand"),
    pytest.param([], "COMMAND", id="no-subcommand"),
]


@pytest.mark.parametrize(("argv", "needle"), BAD_CLI)
def test_bad_input(tmp_path: Path, argv, needle: str) -> None:
    args = ["inspect", *argv(tmp_path)] if callable(argv) else argv
    res = run_cli(*args)
    assert res.returncode == 2
    assert res.stdout == ""
    assert "Traceback" not in res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].strip()
    assert "error" in lines[0]
    assert needle in lines[0]


def test_directory_as_config(tmp_path: Path) -> None:
    res = run_cli("inspect", "--config", str(tmp_path))
    assert res.returncode == 2
    assert res.stdout == ""
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and "directory" in lines[0] and str(tmp_path) in lines[0]
    assert "Traceback" not in res.stderr


def test_bad_input_message_format() -> None:
    res = run_cli("inspect", "--set", "body.mass=-1")
    assert res.stderr == "aeromanip inspect: error: body.mass = -1.0: must be > 0 kg\n"


# ---------------------------------------------------------------- --version, --help


def test_version() -> None:
    res = run_cli("--version")
    assert res.returncode == 0
    assert res.stdout.strip() == f"aeromanip {version('aeromanip')}"
    assert res.stderr == ""


def test_inspect_help() -> None:
    res = run_cli("inspect", "--help")
    assert res.returncode == 0
    assert res.stderr == ""
    out = res.stdout
    for opt in ("--theta", "--grasped", "--json", "--config", "--set"):
        assert opt in out
    assert "example" in out
    assert "aeromanip inspect --theta 0 0" in out
    assert "degrees" in out


def test_top_level_help_lists_inspect() -> None:
    res = run_cli("--help")
    assert res.returncode == 0
    assert "inspect" in res.stdout


def test_console_script() -> None:
    script = Path(sys.executable).with_name("aeromanip")
    if not script.exists():
        pytest.skip("console script not installed next to the interpreter")
    res = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0
    assert res.stdout.startswith("aeromanip ")
