"""Scenarios as data: the shipped TOML files, user files, validation and the resolved plan."""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from aeromanip.config.loader import ConfigError, build, read_toml
from aeromanip.config.schema import Config
from aeromanip.scenarios.schema import Scenario
from aeromanip.sim.references import position_reference


def builtin_scenarios() -> dict[str, str]:
    """Name -> description of the scenarios shipped with the package."""
    out = {}
    for f in sorted(resources.files("aeromanip.data.scenarios").iterdir(), key=lambda p: p.name):
        if f.name.endswith(".toml"):
            sc = _parse(f.read_text(encoding="utf-8"), f.name)
            out[sc.name] = sc.description
    return out


def _parse(text: str, origin: str) -> Scenario:
    import tomllib

    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario file '{origin}': invalid TOML: {exc}") from None
    sc = build(Scenario, doc, "scenario")
    validate_scenario(sc)
    return sc


def load_scenario(name_or_path: str) -> Scenario:
    """A shipped scenario by name (``grab``, ``arm-sweep``, ``hover``) or a user TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        doc = read_toml(p)
        sc = build(Scenario, doc, "scenario")
        validate_scenario(sc)
        return sc
    res = resources.files("aeromanip.data.scenarios").joinpath(f"{name_or_path}.toml")
    if not res.is_file():
        known = ", ".join(builtin_scenarios())
        raise ConfigError(f"scenario '{name_or_path}': unknown (known: {known}; or give a .toml file)")
    return _parse(res.read_text(encoding="utf-8"), f"{name_or_path}.toml")


def _increasing(path: str, times: tuple[float, ...]) -> None:
    if len(times) == 0:
        raise ConfigError(f"{path} = []: needs at least one waypoint")
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise ConfigError(f"{path} = {list(times)}: times must increase strictly")


def validate_scenario(sc: Scenario) -> None:
    """Checks within a scenario (lengths, ordering, reach timing); raises ConfigError."""
    r = sc.reference
    _increasing("scenario.reference.times", r.times)
    for name, seq in (("position", r.position), ("yaw_deg", r.yaw_deg)):
        if len(seq) != len(r.times):
            raise ConfigError(
                f"scenario.reference.{name}: {len(seq)} entries for {len(r.times)} times in scenario.reference.times"
            )
    a = sc.arm
    _increasing("scenario.arm.times", a.times)
    if len(a.theta_deg) != len(a.times):
        raise ConfigError(f"scenario.arm.theta_deg: {len(a.theta_deg)} entries for {len(a.times)} times")
    if a.reach_start is not None:
        if a.reach_duration is None:
            raise ConfigError("scenario.arm.reach_duration: missing (needed with scenario.arm.reach_start)")
        if not sc.object.enabled:
            raise ConfigError("scenario.arm.reach_start: a reach needs an object (scenario.object.enabled = true)")
        if a.reach_start < a.times[-1]:
            raise ConfigError(
                f"scenario.arm.reach_start = {a.reach_start}: must come after the last arm waypoint ({a.times[-1]} s)"
            )
        if a.reach_start + a.reach_duration > sc.duration:
            raise ConfigError(
                f"scenario.arm.reach_start = {a.reach_start}: the reach ends after scenario.duration = {sc.duration} s"
            )


@dataclass(frozen=True)
class Plan:
    """A scenario resolved against a vehicle: arrays for the compiled loop (SI, rad)."""

    ref_t: np.ndarray  # (K,)
    ref_wp: np.ndarray  # (K, 4): x, y, z, yaw
    arm_t: np.ndarray  # (M,)
    arm_wp: np.ndarray  # (M, 2)
    object_position: np.ndarray | None  # (3,) world, or None
    reach_end: float  # s (inf without a reach)
    reach_theta: np.ndarray | None  # (2,) rad, the reach pose from inverse kinematics


def reach_pose(cfg: Config, target_body: np.ndarray, elbow: str) -> np.ndarray:
    """Inverse kinematics of the planar 2R arm (Eq. 10 corrected): joint angles (rad) that put
    the end effector at ``target_body`` (body axes, relative to O_h); ``elbow`` picks the sign
    of theta2. Raises ConfigError if the target is out of the arm's plane or reach."""
    rel = np.asarray(target_body, dtype=float) - np.asarray(cfg.arm.pivot)
    l1, l2 = cfg.arm.link1.length, cfg.arm.link2.length
    if abs(rel[0]) > 1e-3:
        raise ConfigError(
            f"scenario.object.position: {rel[0]:+.4f} m off the arm's plane (x_b); the 2-DoF arm moves in y_b-z_b"
        )
    r2 = rel[1] ** 2 + rel[2] ** 2
    c2 = (r2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if not -1.0 <= c2 <= 1.0:
        raise ConfigError(
            f"scenario.object.position: {math.sqrt(r2):.3f} m from the pivot, outside the arm's reach "
            f"[{abs(l1 - l2):.3f}, {l1 + l2:.3f}] m"
        )
    t2 = math.acos(c2) * (1.0 if elbow == "positive" else -1.0)
    t1 = math.atan2(rel[2], rel[1]) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    return np.array([t1, t2])


def plan(sc: Scenario, cfg: Config) -> Plan:
    """Resolve a scenario for a vehicle: waypoint arrays and, with a reach, the reach pose that
    puts the end effector on the object from a level hover at the reference (yaw included)."""
    r = sc.reference
    ref_t = np.array(r.times, dtype=float)
    ref_wp = np.column_stack([np.array(r.position, dtype=float), np.radians(r.yaw_deg)])
    arm_t = list(sc.arm.times)
    arm_wp = [list(np.radians(t)) for t in sc.arm.theta_deg]
    obj = np.array(sc.object.position, dtype=float) if sc.object.enabled else None
    reach_end = math.inf
    theta_reach = None
    if sc.arm.reach_start is not None and obj is not None:
        reach_end = sc.arm.reach_start + sc.arm.reach_duration
        ref = np.zeros(10)
        position_reference(reach_end, ref_t, ref_wp, ref)  # where the reference is when the reach ends
        p_hover, yaw = ref[:3], ref[9]
        d = obj - p_hover
        c, s = math.cos(yaw), math.sin(yaw)
        target_body = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
        theta_reach = reach_pose(cfg, target_body, sc.arm.elbow or "positive")
        if sc.arm.reach_start > arm_t[-1]:
            arm_t.append(sc.arm.reach_start)
            arm_wp.append(arm_wp[-1])
        arm_t.append(reach_end)
        arm_wp.append(list(theta_reach))
    return Plan(ref_t, ref_wp, np.array(arm_t), np.array(arm_wp, dtype=float), obj, reach_end, theta_reach)
