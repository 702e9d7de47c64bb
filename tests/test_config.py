"""Configuration: the packaged paper.toml, defaults, frozen dataclasses, overrides, user files,
round trip through TOML, and one-line errors for every kind of bad input."""

from __future__ import annotations

import dataclasses

import pytest

from aeromanip.config.loader import (
    ConfigError,
    config_from_document,
    default_document,
    load_config,
    to_toml,
)
from aeromanip.config.schema import Config


@pytest.fixture(scope="module")
def cfg() -> Config:
    return load_config()


# ---------------------------------------------------------------- the packaged configuration


def test_paper_values(cfg: Config) -> None:
    assert cfg.body.mass == 3.0
    assert cfg.rotors.radius == 0.6
    for link in (cfg.arm.link1, cfg.arm.link2):
        assert link.mass == 0.35
        assert link.length == 0.3
    assert cfg.initial.theta_deg == (-80.0, 164.0)
    assert cfg.initial.position == (0.0, 0.0, 0.25)
    assert cfg.environment.gravity == 9.81


def test_paper_rotor_layout(cfg: Config) -> None:
    assert cfg.rotors.angles_deg == (-30.0, -90.0, -150.0, 150.0, 90.0, 30.0)
    assert cfg.rotors.spin == (-1, 1, -1, 1, -1, 1)
    assert all(isinstance(s, int) for s in cfg.rotors.spin)


def test_documented_defaults(cfg: Config) -> None:
    for link in (cfg.arm.link1, cfg.arm.link2):
        assert link.com == pytest.approx(link.length / 2)
        rod = link.mass * link.length**2 / 12.0
        assert link.inertia == pytest.approx((rod, 0.0, rod))
    assert cfg.body.inertia == ((0.166, 0.0, 0.0), (0.0, 0.166, 0.0), (0.0, 0.0, 0.330))
    assert cfg.rotors.thrust_min == 0.0
    assert cfg.rotors.thrust_max == 12.1
    assert cfg.rotors.time_constant == 0.02
    assert cfg.load.attached is False


def test_values_are_tuples_and_floats(cfg: Config) -> None:
    assert isinstance(cfg.body.inertia, tuple)
    assert all(isinstance(row, tuple) for row in cfg.body.inertia)
    assert isinstance(cfg.arm.pivot, tuple)
    # an integer in TOML becomes a float for a float field
    c = load_config(overrides=["body.mass=3"])
    assert isinstance(c.body.mass, float)
    assert c.body.mass == 3.0


def test_config_is_frozen(cfg: Config) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.body.mass = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.body = cfg.body  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.arm.link1.length = 1.0  # type: ignore[misc]
    hash(cfg)  # frozen and built of tuples: hashable


def test_loading_twice_gives_equal_configs(cfg: Config) -> None:
    assert load_config() == cfg


def test_missing_required_key_is_reported() -> None:
    doc = default_document()
    del doc["body"]["mass"]
    with pytest.raises(ConfigError, match=r"body\.mass.*missing"):
        config_from_document(doc)
    doc = default_document()
    del doc["drag"]
    with pytest.raises(ConfigError, match=r"drag.*missing"):
        config_from_document(doc)


# ---------------------------------------------------------------- overrides


def test_override_nested_key(cfg: Config) -> None:
    c = load_config(overrides=["arm.link1.mass=0.4"])
    assert c.arm.link1.mass == 0.4
    assert c.arm.link2 == cfg.arm.link2
    # the default inertia follows the overridden mass
    assert c.arm.link1.inertia == pytest.approx((0.4 * 0.09 / 12, 0.0, 0.4 * 0.09 / 12))


def test_override_scalar_and_whitespace() -> None:
    c = load_config(overrides=["body.mass = 3.5", "environment.gravity=9.8"])
    assert c.body.mass == 3.5
    assert c.environment.gravity == 9.8


def test_override_lists_to_quadrotor() -> None:
    c = load_config(overrides=["rotors.angles_deg=[45, 135, -135, -45]", "rotors.spin=[1, -1, 1, -1]"])
    assert c.rotors.angles_deg == (45.0, 135.0, -135.0, -45.0)
    assert c.rotors.spin == (1, -1, 1, -1)


def test_override_matrix() -> None:
    c = load_config(overrides=["body.inertia=[[0.2, 0.01, 0], [0.01, 0.2, 0], [0, 0, 0.35]]"])
    assert c.body.inertia == ((0.2, 0.01, 0.0), (0.01, 0.2, 0.0), (0.0, 0.0, 0.35))


@pytest.mark.parametrize(("text", "expected"), [("true", True), ("false", False)])
def test_override_boolean(text: str, expected: bool) -> None:
    assert load_config(overrides=[f"load.attached={text}"]).load.attached is expected


def test_override_optional_fields() -> None:
    c = load_config(overrides=["arm.link2.com=0.2", "arm.link2.inertia=[0.003, 0.0001, 0.003]"])
    assert c.arm.link2.com == 0.2
    assert c.arm.link2.inertia == (0.003, 0.0001, 0.003)


def test_override_string_choice() -> None:
    assert load_config().control.controller == "backstepping"
    assert load_config(overrides=['control.controller="pd"']).control.controller == "pd"
    assert load_config(overrides=["control.controller=pd"]).control.controller == "pd"  # bare word


def test_later_override_wins() -> None:
    assert load_config(overrides=["body.mass=3.5", "body.mass=3.2"]).body.mass == 3.2


# ---------------------------------------------------------------- user files


def test_user_file_merged_over_defaults(tmp_path, cfg: Config) -> None:
    path = tmp_path / "mine.toml"
    path.write_text("[body]\nmass = 3.2\n\n[arm.link1]\nlength = 0.35\n", encoding="utf-8")
    c = load_config(path)
    assert c.body.mass == 3.2
    assert c.body.inertia == cfg.body.inertia  # untouched key of a touched section
    assert c.arm.link1.length == 0.35
    assert c.arm.link1.mass == 0.35
    assert c.arm.link1.com == pytest.approx(0.175)  # default follows the new length
    rod = 0.35 * 0.35**2 / 12
    assert c.arm.link1.inertia == pytest.approx((rod, 0.0, rod))
    # everything else is the packaged configuration
    link1 = dataclasses.replace(cfg.arm.link1, length=0.35, com=c.arm.link1.com, inertia=c.arm.link1.inertia)
    expected = dataclasses.replace(
        cfg,
        body=dataclasses.replace(cfg.body, mass=3.2),
        arm=dataclasses.replace(cfg.arm, link1=link1),
    )
    assert c == expected


def test_user_file_accepts_str_path_and_empty_file(tmp_path, cfg: Config) -> None:
    path = tmp_path / "empty.toml"
    path.write_text("# nothing changed\n", encoding="utf-8")
    assert load_config(str(path)) == cfg


def test_override_applies_after_user_file(tmp_path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text("[body]\nmass = 3.2\n", encoding="utf-8")
    assert load_config(path, ["body.mass=3.5"]).body.mass == 3.5


def test_user_file_list_replaces_whole_list(tmp_path) -> None:
    path = tmp_path / "quad.toml"
    path.write_text("[rotors]\nangles_deg = [45.0, 135.0, -135.0, -45.0]\nspin = [1, -1, 1, -1]\n", encoding="utf-8")
    c = load_config(path)
    assert len(c.rotors.angles_deg) == len(c.rotors.spin) == 4


# ---------------------------------------------------------------- TOML round trip


def _roundtrip(tmp_path, c: Config) -> Config:
    path = tmp_path / "roundtrip.toml"
    path.write_text(to_toml(c), encoding="utf-8")
    return load_config(path)


def test_to_toml_roundtrip_paper(tmp_path, cfg: Config) -> None:
    assert _roundtrip(tmp_path, cfg) == cfg


def test_to_toml_roundtrip_modified(tmp_path) -> None:
    c = load_config(
        overrides=[
            "rotors.angles_deg=[45, 135, -135, -45]",
            "rotors.spin=[1, -1, 1, -1]",
            "load.attached=true",
            "arm.link1.mass=0.1234567890123",
            "arm.link2.com=0.1",
            "body.inertia=[[0.2, 0.01, 0], [0.01, 0.2, 0], [0, 0, 0.35]]",
            "initial.theta_deg=[12.5, -33.3]",
            'control.controller="pd"',
        ]
    )
    back = _roundtrip(tmp_path, c)
    assert back == c
    assert back.load.attached is True


def test_to_toml_is_complete(cfg: Config) -> None:
    """The TOML alone (no merge with paper.toml) describes the whole configuration."""
    import tomllib

    assert config_from_document(tomllib.loads(to_toml(cfg))) == cfg


# ---------------------------------------------------------------- bad input


BAD_OVERRIDES = [
    # (overrides, field path that must appear, reason word that must appear)
    pytest.param(["body.mass=-1"], "body.mass", "> 0", id="mass-negative"),
    pytest.param(["body.mass=0"], "body.mass", "> 0", id="mass-zero"),
    pytest.param(["arm.link2.length=0"], "arm.link2.length", "> 0", id="length-zero"),
    pytest.param(["arm.link1.length=-0.3"], "arm.link1.length", "> 0", id="length-negative"),
    pytest.param(["rotors.radius=0"], "rotors.radius", "> 0", id="radius-zero"),
    pytest.param(["load.mass=-0.1"], "load.mass", ">= 0", id="load-negative"),
    pytest.param(["simulation.dt=0"], "simulation.dt", "> 0", id="dt-zero"),
    pytest.param(["rotors.time_constant=-0.01"], "rotors.time_constant", ">= 0", id="lag-negative"),
    pytest.param(["arm.torque_limit=[4, -1]"], "arm.torque_limit", "> 0", id="torque-limit-negative"),
    pytest.param(["body.inertia=[[1,0,0],[0,-1,0],[0,0,1]]"], "body.inertia", "positive definite", id="inertia-not-pd"),
    pytest.param(["body.inertia=[[0,0,0],[0,0,0],[0,0,0]]"], "body.inertia", "positive definite", id="inertia-zero"),
    pytest.param(["body.inertia=[[0.2,0.05,0],[0,0.2,0],[0,0,0.3]]"], "body.inertia", "symmetric", id="inertia-asym"),
    pytest.param(["body.inertia=[[0.1,0,0],[0,0.1,0],[0,0,0.5]]"], "body.inertia", "triangle", id="inertia-triangle"),
    pytest.param(["arm.link1.inertia=[0.001, 0.0, 0.01]"], "arm.link1.inertia", "triangle", id="link-triangle"),
    pytest.param(["arm.link1.inertia=[-0.001, 0, 0.001]"], "arm.link1.inertia", ">= 0", id="link-inertia-neg"),
    pytest.param(["body.foo=1"], "body.foo", "unknown key", id="unknown-key"),
    pytest.param(["arm.link1.colour=1"], "arm.link1.colour", "unknown key", id="unknown-nested-key"),
    pytest.param(["motors.count=6"], "motors", "unknown key", id="unknown-section"),
    pytest.param(['body.mass="heavy"'], "body.mass", "expected a number", id="mass-string"),
    pytest.param(["body.mass=heavy"], "body.mass", "expected a number", id="mass-bare-word"),
    pytest.param(["body.mass=true"], "body.mass", "expected a number", id="mass-bool"),
    pytest.param(["body.mass=[3]"], "body.mass", "expected a number", id="mass-list"),
    pytest.param(["load.attached=1"], "load.attached", "true or false", id="bool-int"),
    pytest.param(['load.attached="yes"'], "load.attached", "true or false", id="bool-string"),
    pytest.param(["arm.pivot=[0, 0]"], "arm.pivot", "3 values", id="pivot-short"),
    pytest.param(["arm.pivot=[0, 0, 0, 0]"], "arm.pivot", "3 values", id="pivot-long"),
    pytest.param(["arm.pivot=0"], "arm.pivot", "expected a list", id="pivot-scalar"),
    pytest.param(["body.inertia=[[1,0,0],[0,1,0]]"], "body.inertia", "3 values", id="inertia-2-rows"),
    pytest.param(["initial.theta_deg=[0, 0, 0]"], "initial.theta_deg", "2 values", id="theta-long"),
    pytest.param(["rotors.spin=[-1, 1, -1, 1, -1, 2]"], "rotors.spin", "+1 or -1", id="spin-2"),
    pytest.param(["rotors.spin=[-1, 1, -1, 1, -1, 0.5]"], "rotors.spin", "integer", id="spin-fraction"),
    pytest.param(["rotors.spin=[-1, 1, -1, 1]"], "rotors.spin", "one sign per rotor", id="spin-count"),
    pytest.param(["rotors.thrust_max=5"], "rotors.thrust_max", "weight", id="thrust-max-too-small"),
    pytest.param(["rotors.thrust_max=6.3", "load.attached=true"], "rotors.thrust_max", "weight", id="thrust-max-load"),
    pytest.param(["rotors.thrust_min=12.1"], "rotors.thrust_min", "exceed", id="thrust-min-eq-max"),
    pytest.param(["rotors.thrust_min=13"], "rotors.thrust_min", "exceed", id="thrust-min-gt-max"),
    pytest.param(["rotors.thrust_min=7"], "rotors.thrust_min", "cannot hover", id="thrust-min-too-large"),
    pytest.param(["rotors.thrust_min=-1"], "rotors.thrust_min", ">= 0", id="thrust-min-negative"),
    pytest.param(
        ["rotors.angles_deg=[0, 120, 240]", "rotors.spin=[1, -1, 1]"], "rotors.angles_deg", "4 to", id="3-rotors"
    ),
    pytest.param(
        ["rotors.angles_deg=[0, 0, 180, 180]", "rotors.spin=[1, -1, 1, -1]"],
        "rotors.angles_deg",
        "independent",
        id="collinear",
    ),
    pytest.param(["rotors.spin=[1, 1, 1, 1, 1, 1]"], "rotors.angles_deg", "independent", id="same-spin"),
    pytest.param(["rotors.yaw_moment_coefficient=0"], "rotors.angles_deg", "yaw", id="no-yaw-moment"),
    pytest.param(["body.mass=nan"], "body.mass", "finite", id="nan"),
    pytest.param(["body.mass=inf"], "body.mass", "finite", id="inf"),
    pytest.param(["initial.position=[0, 0, -inf]"], "initial.position", "finite", id="inf-in-list"),
    pytest.param(["body.mass"], "body.mass", "section.key=value", id="override-no-equals"),
    pytest.param(["=3"], "=3", "section.key=value", id="override-no-key"),
    pytest.param(["body..mass=3"], "body..mass", "section.key=value", id="override-empty-part"),
    pytest.param(["body=3"], "body", "is a section", id="override-section"),
    pytest.param(["arm.link1=3"], "arm.link1", "is a section", id="override-subsection"),
    pytest.param(["body.mass.kg=3"], "body.mass", "not a section", id="override-into-value"),
    pytest.param(["simulation.duration=0.0005"], "simulation.duration", "simulation.dt", id="duration-lt-dt"),
    pytest.param(["arm.link1.com=0.31"], "arm.link1.com", "length", id="com-beyond-link"),
    pytest.param(["arm.link1.com=-0.01"], "arm.link1.com", ">= 0", id="com-negative"),
    pytest.param(["arm.link1.length=1e300"], "arm.link1.length", "must lie within +-1e+12", id="length-overflow"),
    pytest.param(['control.controller="lqr"'], "control.controller", "one of", id="string-choice"),
    pytest.param(["control.controller=3"], "control.controller", "expected a string", id="string-type"),
]


@pytest.mark.parametrize(("overrides", "field", "reason"), BAD_OVERRIDES)
def test_bad_override(overrides: list[str], field: str, reason: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(overrides=overrides)
    msg = str(info.value)
    assert field in msg
    assert reason in msg
    assert "\n" not in msg


def test_error_names_the_value() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(overrides=["body.mass=-1.5"])
    assert str(info.value) == "body.mass = -1.5: must be > 0 kg"
    with pytest.raises(ConfigError) as info:
        load_config(overrides=["body.inertia=[[1,0,0],[0,-1,0],[0,0,1]]"])
    assert "[[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]" in str(info.value)


def test_error_is_one_line_even_with_line_break_in_key() -> None:
    with pytest.raises(ConfigError) as info:
        load_config(overrides=["bo\ndy.mass=1"])
    assert "\n" not in str(info.value)
    assert "unknown key" in str(info.value)


def test_config_error_is_a_value_error() -> None:
    assert issubclass(ConfigError, ValueError)


BAD_FILES = [
    # (file text, field or fragment that must appear, reason word)
    pytest.param("[body]\nmass = nan\n", "body.mass", "finite", id="nan-literal"),
    pytest.param("[rotors]\nthrust_max = inf\n", "rotors.thrust_max", "finite", id="inf-literal"),
    pytest.param("[body]\nmass = -3\n", "body.mass", "> 0", id="negative-mass"),
    pytest.param("[body]\nfoo = 1\n", "body.foo", "unknown key", id="unknown-key"),
    pytest.param("[motors]\ncount = 6\n", "motors", "unknown key", id="unknown-section"),
    pytest.param("body = 3\n", "body", "expected a table", id="section-as-value"),
    pytest.param("[arm]\nlink1 = 3\n", "arm.link1", "expected a table", id="subsection-as-value"),
    pytest.param('[body]\nmass = "3"\n', "body.mass", "expected a number", id="string-number"),
    pytest.param("[arm]\npivot = [0.0, 0.0]\n", "arm.pivot", "3 values", id="short-list"),
    pytest.param("[body\nmass = 3\n", "invalid TOML", "invalid TOML", id="invalid-toml"),
    pytest.param("[body]\nmass = 3\nmass = 4\n", "invalid TOML", "invalid TOML", id="duplicate-key"),
]


@pytest.mark.parametrize(("text", "field", "reason"), BAD_FILES)
def test_bad_file(tmp_path, text: str, field: str, reason: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert field in msg and reason in msg
    assert "\n" not in msg


def test_missing_file(tmp_path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match="not found") as info:
        load_config(path)
    assert "nope.toml" in str(info.value)


def test_directory_as_file(tmp_path) -> None:
    with pytest.raises(ConfigError, match="directory"):
        load_config(tmp_path)


def test_undecodable_file(tmp_path) -> None:
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="cannot read") as info:
        load_config(path)
    assert "\n" not in str(info.value)


def test_gravity_zero_is_accepted() -> None:
    """Weightless: the hover checks do not apply, the rest still validates."""
    assert load_config(overrides=["environment.gravity=0"]).environment.gravity == 0.0


def test_hover_bound_is_strict() -> None:
    """Six rotors at thrust_max must exceed the weight with the load; just above it is accepted."""
    weight = (3.0 + 0.7 + 0.2) * 9.81
    ok = load_config(overrides=[f"rotors.thrust_max={weight / 6 * 1.001}"])
    assert ok.rotors.thrust_max * 6 > weight
    with pytest.raises(ConfigError, match="weight"):
        load_config(overrides=[f"rotors.thrust_max={weight / 6 * 0.999}"])
