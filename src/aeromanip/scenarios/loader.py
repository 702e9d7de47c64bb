"""Scenarios as data: the shipped TOML files, user files, per-vehicle tables, validation, the plan.

A scenario file may hold ``[vehicles.NAME]`` tables (``NAME``: a shipped vehicle, or a vehicle
file's stem) merged over the rest of the file when the scenario runs on that vehicle, so one
``grab`` gives each vehicle a stowed pose and an object its arm can reach. The joint waypoints
``arm.theta_deg`` have one angle per joint of the vehicle; without them the arm holds the
vehicle's ``initial.theta_deg``. :func:`plan` resolves a scenario against a vehicle: waypoint
arrays for the compiled loop and, with a reach, the reach pose by numerical inverse kinematics
(:func:`aeromanip.model.ik.reach_pose`) for any arm.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from aeromanip._jit import python_of
from aeromanip.config.loader import ConfigError, build, check_run_length, merge, read_toml
from aeromanip.config.schema import Config
from aeromanip.control.references import position_reference
from aeromanip.model import chain as C
from aeromanip.model import ik
from aeromanip.model.chain import pack_chain
from aeromanip.safeio import parse_toml, path_stat, safe_name
from aeromanip.scenarios.schema import Scenario
from aeromanip.vehicle.build import vehicle_spec

VEHICLES_KEY = "vehicles"  # the per-vehicle tables of a scenario file


def builtin_scenarios() -> dict[str, str]:
    """Name -> description of the scenarios shipped with the package."""
    out = {}
    for f in sorted(resources.files("aeromanip.data.scenarios").iterdir(), key=lambda p: p.name):
        if f.name.endswith(".toml"):
            sc = _from_document(_parse_text(f.read_text(encoding="utf-8"), f.name), None)
            out[sc.name] = sc.description
    return out


def _parse_text(text: str, origin: str) -> dict[str, Any]:
    return parse_toml(text, f"scenario file '{origin}'")


def scenario_document(name_or_path: str | Path) -> dict[str, Any]:
    """The raw TOML document of a shipped scenario (by name) or a scenario file, per-vehicle
    tables included."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or path_stat(p, "scenario") is not None:
        return read_toml(p, "scenario file")
    text = str(name_or_path)
    res = resources.files("aeromanip.data.scenarios").joinpath(f"{text}.toml")
    # a shipped scenario is a plain name: '../x' must not reach outside the package
    if not _is_plain(text) or not res.is_file():
        known = ", ".join(builtin_scenarios())
        raise ConfigError(f"scenario '{name_or_path}': unknown (known: {known}; or give a .toml file)")
    return _parse_text(res.read_text(encoding="utf-8"), f"{name_or_path}.toml")


def _is_plain(text: str) -> bool:
    try:
        safe_name(text, "scenario")
    except ConfigError:
        return False
    return True


def for_vehicle(doc: Mapping[str, Any], vehicle: str | None) -> dict[str, Any]:
    """The scenario document for ``vehicle``: its ``[vehicles.NAME]`` table (if any) merged over
    the rest (tables merge, values and lists replace); the per-vehicle tables themselves dropped."""
    tables = doc.get(VEHICLES_KEY, {})
    if not isinstance(tables, Mapping) or not all(isinstance(t, Mapping) for t in tables.values()):
        raise ConfigError(f"scenario.{VEHICLES_KEY}: expected tables [vehicles.NAME] (one per vehicle)")
    base = {k: v for k, v in doc.items() if k != VEHICLES_KEY}
    if vehicle is not None and vehicle in tables:
        base = merge(base, tables[vehicle])
    return base


def _from_document(doc: Mapping[str, Any], vehicle: str | None) -> Scenario:
    tables = doc.get(VEHICLES_KEY, {})
    if isinstance(tables, Mapping):
        for name in tables:  # every variant must be a valid scenario, whichever vehicle runs now
            if name != vehicle:
                _build(for_vehicle(doc, name), f"scenario.{VEHICLES_KEY}.{name}")
    return _build(for_vehicle(doc, vehicle), "scenario")


def _build(doc: Mapping[str, Any], prefix: str) -> Scenario:
    sc = build(Scenario, doc, "scenario")
    try:
        validate_scenario(sc)
    except ConfigError as exc:
        if prefix == "scenario":
            raise
        raise ConfigError(f"{prefix}: {exc}") from None
    return sc


def load_scenario(name_or_path: str | Path, vehicle: str | None = None) -> Scenario:
    """A shipped scenario by name (``grab``, ``arm-sweep``, ``hover``, ``pick-and-place``) or a user TOML file, as it
    runs on ``vehicle`` (a shipped vehicle name or a vehicle file's stem; None: the scenario
    without per-vehicle tables, the paper vehicle's)."""
    return _from_document(scenario_document(name_or_path), vehicle)


def _increasing(path: str, times: tuple[float, ...]) -> None:
    if len(times) == 0:
        raise ConfigError(f"{path} = []: needs at least one waypoint")
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise ConfigError(f"{path} = {list(times)}: times must increase strictly")


def validate_scenario(sc: Scenario) -> None:
    """Checks within a scenario (a name that can be a file name, lengths, ordering, reach
    timing); raises ConfigError."""
    safe_name(sc.name, "scenario.name")  # plot and animate name files after it
    r = sc.reference
    _increasing("scenario.reference.times", r.times)
    for name, seq in (("position", r.position), ("yaw_deg", r.yaw_deg)):
        if len(seq) != len(r.times):
            raise ConfigError(
                f"scenario.reference.{name}: {len(seq)} entries for {len(r.times)} times in scenario.reference.times"
            )
    a = sc.arm
    if (a.times is None) != (a.theta_deg is None):
        given, missing = ("times", "theta_deg") if a.theta_deg is None else ("theta_deg", "times")
        raise ConfigError(f"scenario.arm.{missing}: missing (needed with scenario.arm.{given})")
    if a.times is not None and a.theta_deg is not None:  # both or neither (checked above)
        _increasing("scenario.arm.times", a.times)
        if len(a.theta_deg) != len(a.times):
            raise ConfigError(f"scenario.arm.theta_deg: {len(a.theta_deg)} entries for {len(a.times)} times")
        widths = {len(row) for row in a.theta_deg}
        if len(widths) > 1:
            raise ConfigError(
                f"scenario.arm.theta_deg: rows of {sorted(widths)} angles; every row needs one angle per joint"
            )
    if a.reach_start is not None:
        if a.reach_duration is None:
            raise ConfigError("scenario.arm.reach_duration: missing (needed with scenario.arm.reach_start)")
        if not sc.object.enabled:
            raise ConfigError("scenario.arm.reach_start: a reach needs an object (scenario.object.enabled = true)")
        if a.times is not None and a.reach_start < a.times[-1]:
            raise ConfigError(
                f"scenario.arm.reach_start = {a.reach_start}: must come after the last arm waypoint ({a.times[-1]} s)"
            )
        if a.reach_start + a.reach_duration > sc.duration:
            raise ConfigError(
                f"scenario.arm.reach_start = {a.reach_start}: the reach ends after scenario.duration = {sc.duration} s"
            )
    if sc.place is not None:
        _validate_place(sc)


def _validate_place(sc: Scenario) -> None:
    """A place needs a grasp before it: a reach to an enabled object; the motion to the place
    pose starts once the grasp window has closed and ends no later than the release, which comes
    before the end of the run."""
    p, a = sc.place, sc.arm
    assert p is not None
    if a.reach_start is None or a.reach_duration is None:
        raise ConfigError("scenario.place: a place needs a grasp before it (scenario.arm.reach_start)")
    window_end = a.reach_start + a.reach_duration + sc.object.grasp_window
    if p.start < window_end:
        raise ConfigError(
            f"scenario.place.start = {p.start}: must come after the grasp window closes "
            f"(reach end + object.grasp_window = {window_end:g} s)"
        )
    if p.release_time < p.start + p.duration:
        raise ConfigError(
            f"scenario.place.release_time = {p.release_time}: must come after the place motion ends "
            f"(place.start + place.duration = {p.start + p.duration:g} s)"
        )
    if p.release_time > sc.duration:
        raise ConfigError(
            f"scenario.place.release_time = {p.release_time}: after scenario.duration = {sc.duration} s"
        )


@dataclass(frozen=True)
class Plan:
    """A scenario resolved against a vehicle: arrays for the compiled loop (SI, rad)."""

    ref_t: np.ndarray  # (K,)
    ref_wp: np.ndarray  # (K, 4): x, y, z, yaw
    arm_t: np.ndarray  # (M,)
    arm_wp: np.ndarray  # (M, n_joints)
    object_position: np.ndarray | None  # (3,) world, or None
    reach_end: float  # s (inf without a reach)
    reach_theta: np.ndarray | None  # (n_joints,) rad, the reach pose from inverse kinematics
    place_theta: np.ndarray | None = None  # (n_joints,) rad, the place pose (scenario [place])


def _vehicle_words(vehicle: str | None) -> str:
    return f"vehicle '{vehicle}'" if vehicle else "the vehicle"


def check_for_vehicle(sc: Scenario, cfg: Config, vehicle: str | None = None) -> None:
    """Checks of a scenario against the vehicle it runs on (one angle per joint in every joint
    waypoint, a run length the step cap and the log's memory budget allow); raises ConfigError
    naming the field, the expected count and the vehicle."""
    check_run_length(cfg, sc.duration, "scenario.duration")
    n = len(cfg.initial.theta_deg)
    for i, row in enumerate(sc.arm.theta_deg or ()):
        if len(row) != n:
            raise ConfigError(
                f"scenario.arm.theta_deg[{i}] = {list(row)}: expected {n} angle{'s' if n != 1 else ''} "
                f"(one per joint of {_vehicle_words(vehicle)}), got {len(row)}"
            )


def reach_pose(
    cfg: Config, target_body: np.ndarray, elbow: str | None, seed: np.ndarray | None = None,
    what: str = "scenario.object.position",
) -> np.ndarray:
    """Joint angles (rad) that put the end effector at ``target_body`` (body axes, relative to
    O_h, m): :func:`aeromanip.model.ik.reach_pose` on the vehicle's arm, seeded at ``seed`` (rad;
    default ``initial.theta_deg``). ``elbow`` picks the sign of the second joint. For the paper's
    planar 2R arm this is Eq. 10 (corrected) inverted. Raises ConfigError if the target is off a
    planar arm's plane, out of its reach or beyond its joint limits."""
    chain = pack_chain(vehicle_spec(cfg).arm)
    seed = np.radians(cfg.initial.theta_deg) if seed is None else np.asarray(seed, dtype=float)
    return ik.reach_pose(chain, np.asarray(target_body, dtype=float), seed, elbow, what=what)


def holding_torque(cfg: Config, theta: np.ndarray, m_load: float) -> np.ndarray:
    """Joint torques (N m) that hold the arm still at ``theta`` (rad) in level hover, carrying
    ``m_load`` kg at the end effector plus ``load.offset``: the gravity term G of ``M theta_dd + b = tau``."""
    arm = vehicle_spec(cfg).arm
    chain = pack_chain(arm, cfg.load.offset)
    n = len(cfg.initial.theta_deg)
    kin = np.zeros(C.KIN_SIZE)
    python_of(C.chain_fk)(chain, np.ascontiguousarray(theta, dtype=float), float(m_load), kin)
    b = np.zeros(max(n, 1))
    python_of(C.chain_bias)(kin, np.zeros(max(n, 1)), (0.0, 0.0, -cfg.environment.gravity), np.zeros(6 * max(n, 1)), b)
    return b[:n]


def _check_holding_torque(cfg: Config, arm_wp: list, theta_reach: np.ndarray | None, vehicle: str | None,
                          theta_place: np.ndarray | None = None) -> None:
    """Refuse a task whose arm poses need more torque than the joints have just to hold still:
    the arm would sag off its waypoints (or drop the load after the grasp) and the task fail
    for a reason no controller can fix. The poses: every joint waypoint (with the load when it
    is carried from the start) and the reach pose with the load."""
    n = len(cfg.initial.theta_deg)
    if n == 0:
        return
    chain = pack_chain(vehicle_spec(cfg).arm)
    limits = chain[C.CHAIN_HEAD + np.arange(n) * C.CHAIN_STRIDE + C.CJ_TAU]
    poses = [(np.asarray(w, dtype=float), cfg.load.mass if cfg.load.attached else 0.0, "arm waypoint")
             for w in arm_wp]
    if theta_reach is not None:
        poses.append((theta_reach, cfg.load.mass, "reach pose with the load"))
    if theta_place is not None:
        poses.append((theta_place, cfg.load.mass, "place pose with the load"))
    for theta, m_load, what in poses:
        tau = holding_torque(cfg, theta, m_load)
        over = np.flatnonzero(np.abs(tau) > limits * (1 + 1e-9))
        if over.size:
            k = int(over[0])
            raise ConfigError(
                f"arm.torque_limit: joint {k + 1} of {_vehicle_words(vehicle)} needs {abs(tau[k]):.3g} N m to hold "
                f"the {what} theta = {np.round(np.degrees(theta), 2).tolist()} deg against gravity, more than its "
                f"limit {limits[k]:.3g} N m (load.mass = {cfg.load.mass:g} kg): the arm would sag")


def _reference_at(t: float, ref_t: np.ndarray, ref_wp: np.ndarray) -> np.ndarray:
    ref = np.zeros(10)
    python_of(position_reference)(t, ref_t, ref_wp, ref)  # a few calls a plan: not worth a compile
    return ref


def _body_target(point: np.ndarray, t: float, ref_t: np.ndarray, ref_wp: np.ndarray) -> np.ndarray:
    """``point`` (world, m) in body axes from O_h for a level hover at the reference at ``t``."""
    ref = _reference_at(t, ref_t, ref_wp)
    d = point - ref[:3]
    c, s = math.cos(ref[9]), math.sin(ref[9])
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def plan(sc: Scenario, cfg: Config, vehicle: str | None = None) -> Plan:
    """Resolve a scenario for a vehicle: waypoint arrays and, with a reach, the reach pose that
    puts the end effector on the object from a level hover at the reference (yaw included).
    Without joint waypoints the arm holds ``initial.theta_deg``; ``vehicle`` names the vehicle
    in errors."""
    check_for_vehicle(sc, cfg, vehicle)
    r = sc.reference
    ref_t = np.array(r.times, dtype=float)
    ref_wp = np.column_stack([np.array(r.position, dtype=float), np.radians(r.yaw_deg)])
    n = len(cfg.initial.theta_deg)
    if sc.arm.times is None or sc.arm.theta_deg is None:  # both or neither (validate_scenario)
        arm_t = [0.0]
        arm_wp = [list(np.radians(cfg.initial.theta_deg))]
    else:
        arm_t = list(sc.arm.times)
        arm_wp = [list(np.radians(t)) for t in sc.arm.theta_deg]
    obj = np.array(sc.object.position, dtype=float) if sc.object.enabled else None
    reach_end = math.inf
    theta_reach = None
    if sc.arm.reach_start is not None and sc.arm.reach_duration is not None and obj is not None:
        # (validate_scenario refuses a reach_start without a reach_duration)
        reach_end = sc.arm.reach_start + sc.arm.reach_duration
        target_body = _body_target(obj, reach_end, ref_t, ref_wp)  # from the reference when the reach ends
        # seeded at the pose the reach starts from, so a redundant arm takes the nearest solution
        theta_reach = reach_pose(cfg, target_body, sc.arm.elbow or "positive", seed=np.array(arm_wp[-1]))
        if sc.arm.reach_start > arm_t[-1]:
            arm_t.append(sc.arm.reach_start)
            arm_wp.append(arm_wp[-1])
        arm_t.append(reach_end)
        arm_wp.append(list(theta_reach))
    theta_place = None
    if sc.place is not None and theta_reach is not None:  # (validate_scenario: a place needs a reach)
        p = sc.place
        place_end = p.start + p.duration
        target_body = _body_target(np.array(p.position, dtype=float), place_end, ref_t, ref_wp)
        theta_place = reach_pose(cfg, target_body, p.elbow or sc.arm.elbow or "positive", seed=theta_reach,
                                 what="scenario.place.position")
        if p.start > arm_t[-1]:
            arm_t.append(p.start)
            arm_wp.append(arm_wp[-1])
        arm_t.append(place_end)
        arm_wp.append(list(theta_place))
    _check_holding_torque(cfg, arm_wp, theta_reach, vehicle, theta_place)
    wp = np.array(arm_wp, dtype=float).reshape(len(arm_t), n)
    return Plan(ref_t, ref_wp, np.array(arm_t), wp, obj, reach_end, theta_reach, theta_place)
