"""The configuration schema: frozen dataclasses with units and constraints in field metadata.

The loader (:mod:`aeromanip.config.loader`) walks these classes to validate a TOML document, so
the schema is the single place that says which keys exist, their types, units and bounds.
A field with a ``None`` default is optional and gets a documented physical default when built.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from aeromanip._types import Mat3, Vec3


def spec(
    unit: str, doc: str, check: str | None = None, length: int | None = None, choices: tuple[str, ...] = (),
    max: float | None = None, why: str = "",
) -> Any:
    """Field metadata: ``unit``, a one-line ``doc``, a scalar ``check`` applied to every
    element (``"positive"``, ``"nonnegative"``, ``"sign"``), a required list ``length``,
    for strings the allowed ``choices``, and an upper bound ``max`` with the reason ``why``.
    ``"extended"`` admits -inf and +inf (not NaN). Every number is also bounded by
    ``config.loader.MAX_ABS_FLOAT`` (floats) or ``MAX_INT`` (integers)."""
    return {"unit": unit, "doc": doc, "check": check, "length": length, "choices": choices, "max": max, "why": why}


def _f(
    unit: str, doc: str, check: str | None = None, length: int | None = None, choices: tuple[str, ...] = (),
    max: float | None = None, why: str = "",
) -> Any:
    """A required field: its value comes from the TOML document (``paper.toml`` holds them all)."""
    return field(metadata=spec(unit, doc, check, length, choices, max, why))


def _opt(
    unit: str, doc: str, check: str | None = None, length: int | None = None, choices: tuple[str, ...] = (),
    max: float | None = None, why: str = "",
) -> Any:
    """An optional field: ``None`` means the documented default in its doc."""
    return field(default=None, metadata=spec(unit, doc, check, length, choices, max, why))


def _section(doc: str) -> Any:
    return field(metadata=spec("", doc))


@dataclass(frozen=True)
class Environment:
    gravity: float = _f("m/s^2", "gravitational acceleration (world -z)", "nonnegative")


@dataclass(frozen=True)
class Body:
    mass: float = _f("kg", "multirotor body mass m_h", "positive")
    inertia: Mat3 = _f(
        "kg m^2", "body inertia about O_h in body axes, symmetric positive definite", length=3
    )


@dataclass(frozen=True)
class Rotors:
    radius: float = _f("m", "distance d from O_h to each rotor axis", "positive")
    angles_deg: tuple[float, ...] = _f("deg", "rotor azimuths from +x_b (Eq. 7)")
    spin: tuple[int, ...] = _f("-", "sign of each rotor's yaw reaction torque (Eq. 7)", "sign")
    yaw_moment_coefficient: float = _f(
        "m", "c = gamma_d / gamma_t, yaw torque per newton of thrust", "nonnegative"
    )
    thrust_min: float = _f("N", "lower thrust bound per rotor", "nonnegative")
    thrust_max: float = _f("N", "upper thrust bound per rotor", "positive")
    time_constant: float = _f("s", "first-order rotor lag (0: none)", "nonnegative")
    positions: tuple[Vec3, ...] | None = _opt(
        "m", "rotor hub positions [x, y, z] in body axes, one per rotor; replace radius and angles_deg "
        "(default: the circle)"
    )
    directions: tuple[Vec3, ...] | None = _opt(
        "-", "unit thrust direction [x, y, z] in body axes, one per rotor (default +z_b for all)"
    )


@dataclass(frozen=True)
class Link:
    mass: float = _f("kg", "link mass m_i", "positive")
    length: float = _f("m", "link length l_i", "positive")
    com: float | None = _opt("m", "joint to link centre of mass l_ci (default l_i / 2)", "nonnegative")
    inertia: Vec3 | None = _opt(
        "kg m^2",
        "principal inertia about the link CoM in link axes [joint axis, along link, normal] "
        "(default slender rod [m l^2/12, 0, m l^2/12])",
        "nonnegative",
        length=3,
    )


@dataclass(frozen=True)
class ArmJoint:
    """One revolute joint of a general chain (``[[arm.joints]]``) and the link it turns.

    Frames as URDF (:mod:`aeromanip.vehicle.spec`): the joint frame is the parent link's frame
    (the pivot frame for the first joint) moved by ``origin_xyz`` and turned by ``origin_rpy_deg``."""

    name: str = _f("-", "joint name")
    axis: Vec3 = _f("-", "unit rotation axis in the joint frame", length=3)
    mass: float = _f("kg", "mass of the link this joint turns", "nonnegative")
    inertia: Mat3 = _f("kg m^2", "link inertia about its CoM in link axes, symmetric positive semidefinite", length=3)
    link: str | None = _opt("-", "name of the link this joint turns (default: joint name + '_link')")
    origin_xyz: Vec3 | None = _opt("m", "joint frame origin in the parent link's frame (default 0)", length=3)
    origin_rpy_deg: Vec3 | None = _opt(
        "deg", "joint frame roll, pitch, yaw about the parent's fixed x, y, z (default 0)", length=3
    )
    lower_deg: float | None = _opt("deg", "lower position limit (default -inf: none)", "extended")
    upper_deg: float | None = _opt("deg", "upper position limit (default +inf: none)", "extended")
    torque_limit: float | None = _opt("N m", "|tau| bound (default: from arm.torque_limit)", "positive")
    com: Vec3 | None = _opt("m", "link centre of mass in the link frame (default 0)", length=3)


@dataclass(frozen=True)
class Arm:
    pivot: Vec3 = _f("m", "joint 1 position in body axes (Eq. 10: 0)", length=3)
    link1: Link = _section("first link of the paper arm (at the pivot)")
    link2: Link = _section("second link of the paper arm (carries the gripper)")
    torque_limit: tuple[float, ...] | None = _opt(
        "N m",
        "joint torque limits, one per joint (the paper arm: 2); for [[arm.joints]] or a URDF arm the "
        "default is each joint's own torque_limit / URDF effort",
        "positive",
    )
    enabled: bool | None = _opt("-", "whether the vehicle carries an arm (default true; false: bare multirotor)")
    joints: tuple[ArmJoint, ...] | None = _opt(
        "-", "a general serial chain as [[arm.joints]] tables, root first; replaces link1 / link2"
    )
    urdf: str | None = _opt(
        "-", "URDF file of the arm (relative to the file that names it); replaces link1 / link2 and joints"
    )
    tip_link: str | None = _opt(
        "-", "link carrying the end effector (URDF: default the only leaf; joints: default the last)"
    )
    tip_offset: Vec3 | None = _opt(
        "m", "end effector in the tip link's frame, for [[arm.joints]] (default 0; URDF: its origin)", length=3
    )


@dataclass(frozen=True)
class Load:
    mass: float = _f("kg", "point mass of the object, held at the end effector plus offset once grasped",
                     "nonnegative")
    offset: Vec3 = _f("m", "the object's CoM relative to the end effector while held, in the tip link's frame",
                      length=3)
    attached: bool = _f("-", "whether the load is carried from the start")


@dataclass(frozen=True)
class Drag:
    linear: float = _f("N s/m", "translational drag F = -c (v - v_wind)", "nonnegative")
    angular: float = _f("N m s", "rotational drag tau = -c omega", "nonnegative")


@dataclass(frozen=True)
class Simulation:
    dt: float = _f("s", "physics step (RK4)", "positive")
    duration: float = _f("s", "simulated time (a scenario sets its own)", "positive")
    log_rate: float = _f("Hz", "rate of the logged time series", "positive")
    seed: int = _f("-", "seed of sensor noise and gusts (--seed overrides)", "nonnegative", max=2**53 - 1,
                   why="the loop keeps the seed in a double: larger seeds would collide")
    tilt_limit_deg: float = _f("deg", "divergence: tilt beyond this stops the run", "positive", max=180.0,
                               why="a tilt is at most 180 deg")
    box: float = _f("m", "divergence: |p_x|, |p_y| or |p_z| beyond this stops the run", "positive")
    plant: str | None = _opt("-", "plant a run uses when --plant is not given (default paper); results record it",
                             choices=("paper", "full", "mujoco"))


@dataclass(frozen=True)
class Sensors:
    position: float = _f("m", "position noise, 1 sigma per axis", "nonnegative")
    velocity: float = _f("m/s", "velocity noise, 1 sigma per axis", "nonnegative")
    attitude_deg: float = _f("deg", "attitude noise, 1 sigma rotation per axis", "nonnegative", max=90.0,
                             why="a 1-sigma attitude error beyond a right angle leaves no attitude to control")
    gyro: float = _f("rad/s", "body rate noise, 1 sigma per axis", "nonnegative")
    encoder_deg: float = _f("deg", "joint angle noise, 1 sigma", "nonnegative", max=180.0,
                            why="beyond half a turn the encoder says nothing")
    encoder_rate_deg: float = _f("deg/s", "joint rate noise, 1 sigma", "nonnegative")


@dataclass(frozen=True)
class Wind:
    mean: Vec3 = _f("m/s", "constant wind, world axes", length=3)
    gust_sigma: float = _f("m/s", "gust (Gauss-Markov turbulence) 1 sigma per axis", "nonnegative")
    gust_time_constant: float = _f("s", "gust correlation time", "positive")


@dataclass(frozen=True)
class Initial:
    position: Vec3 = _f("m", "O_h in world axes", length=3)
    velocity: Vec3 = _f("m/s", "velocity of O_h, world axes", length=3)
    attitude_deg: Vec3 = _f("deg", "roll, pitch, yaw (Z-Y-X)", length=3)
    rate: Vec3 = _f("rad/s", "body rate, body axes", length=3)
    theta_deg: tuple[float, ...] = _f("deg", "joint angles, one per joint of the arm")
    theta_rate_deg: tuple[float, ...] = _f("deg/s", "joint rates, one per joint of the arm")


@dataclass(frozen=True)
class PositionGains:
    kp: Vec3 = _f("1/s^2", "proportional gains, world x, y, z (Eq. 13)", "nonnegative", length=3)
    kd: Vec3 = _f("1/s", "derivative gains on the velocity error", "nonnegative", length=3)
    ki: Vec3 = _f("1/s^3", "integral gains", "nonnegative", length=3)
    integral_limit: Vec3 = _f("m/s^2", "anti-windup: largest |ki * integral| per axis", "nonnegative", length=3)
    tilt_max_deg: float = _f("deg", "tilt limit of the desired thrust direction", "positive")
    min_vertical_accel: float = _f("m/s^2", "lowest vertical desired acceleration (thrust kept upward)", "positive")


@dataclass(frozen=True)
class AttitudeGains:
    k1: Vec3 = _f("1/s", "backstepping K1 (diagonal, Eq. 26)", "positive", length=3)
    k2: Vec3 = _f("N m s", "backstepping K2 (diagonal, Eq. 36)", "positive", length=3)
    rate_filter_wn: float = _f("rad/s", "Eq. 38 command filter natural frequency", "positive")
    rate_filter_xi: float = _f("-", "Eq. 38 command filter damping ratio", "positive")
    quat_filter_wn: float = _f("rad/s", "Eq. 39 quaternion filter natural frequency", "positive")
    quat_filter_xi: float = _f("-", "Eq. 39 quaternion filter damping ratio", "positive")
    use_jdot: bool = _f("-", "keep the J_dot terms of Eq. 31/36 (false: ablation)")
    use_tau_arm_ff: bool = _f("-", "keep the -tau_arm feed-forward of Eq. 36 (false: ablation)")
    use_rate_filter: bool = _f(
        "-", "omega_c, omega_c_dot from the Eq. 38 filter (false: omega_c_dot computed analytically)"
    )
    use_quat_filter: bool = _f("-", "q_d, omega_d from the Eq. 39 filter (false: q_d = q_d^o, omega_d = 0)")


@dataclass(frozen=True)
class ArmGains:
    kp: float = _f("1/s^2", "computed-torque proportional gain", "positive")
    kd: float = _f("1/s", "computed-torque derivative gain", "positive")


@dataclass(frozen=True)
class AdaptiveGains:
    """``backstepping-adaptive``'s adaptation law (control/adaptive.py, Eq. A4) and projection bounds."""

    gamma_load: float = _f("kg^2 s^2", "adaptation gain of the carried load's mass, per unit of the arm's inertia "
                           "at the start pose (Gamma = this / m_ref)", "positive")
    gamma_link: float = _f("kg^2 m^2 s^2", "adaptation gain of each link's first-moment error, per unit of the "
                           "arm's inertia at the start pose (Gamma = this / m_ref)", "positive")
    gamma_load_moment: float = _f("kg^2 m^2 s^2", "adaptation gain of the carried load's first moment about the "
                                  "end effector (mass times CoM offset), per unit of the arm's inertia at the "
                                  "start pose (Gamma = this / m_ref)", "positive")
    load_mass_max: float = _f("kg", "projection: the load mass estimate stays in [0, this]", "positive", max=100.0,
                              why="a multirotor's payload")
    load_offset_max: float = _f("m", "projection: the load's CoM offset estimate stays within this distance of "
                                "the end effector", "nonnegative", max=1.0, why="an object held in a gripper")
    thrust_rate: float = _f("1/s", "rate at which the vertical force balance corrects the mass estimates (the body "
                            "while the gripper is open, the load while closed; Eq. A8); 0: off", "nonnegative",
                            max=100.0, why="far above the filter's bandwidth the force balance is noise")
    thrust_filter: float = _f("s", "time constant of each of the two stages of the force balance's low-pass "
                              "filter H (Eq. A7)", "positive")
    body_mass_error_max: float = _f("kg", "projection: |the body mass error estimate| <= this", "nonnegative")
    link_moment_max: float = _f("kg m", "projection: |each link's first-moment error estimate| <= this",
                                "nonnegative", max=100.0, why="an arm link's first moment")


@dataclass(frozen=True)
class Control:
    controller: str = _f(
        "-", "attitude law", choices=("backstepping", "pd", "backstepping-ff", "pd-ff", "backstepping-adaptive")
    )
    attitude_rate: float = _f("Hz", "attitude and arm update rate (zero-order hold)", "positive")
    position_rate: float = _f("Hz", "position loop update rate (zero-order hold)", "positive")
    knows_load: bool = _f("-", "whether the controller's model includes a grasped load")
    position: PositionGains = _section("position loop (PID)")
    attitude: AttitudeGains = _section("attitude loop (backstepping; the PD gains are derived from it)")
    arm: ArmGains = _section("arm computed-torque control")
    adaptive: AdaptiveGains = _section("backstepping-adaptive: online load and link-CoM estimation")


@dataclass(frozen=True)
class Config:
    """A vehicle (body, rotors, arm, load), its environment and the simulation settings."""

    environment: Environment = _section("environment")
    body: Body = _section("multirotor body")
    rotors: Rotors = _section("rotors")
    arm: Arm = _section("arm: the paper's 2-DoF arm, a [[arm.joints]] chain, a URDF file, or none")
    load: Load = _section("object to grasp")
    drag: Drag = _section("aerodynamic drag")
    simulation: Simulation = _section("simulation settings")
    initial: Initial = _section("initial state")
    control: Control = _section("controllers")
    sensors: Sensors = _section("sensor noise on what the controllers see")
    wind: Wind = _section("wind: constant plus gusts")
