"""Controllers of one's own: the protocol, the commands, and what a controller sees.

A controller of one's own runs at the attitude rate (``control.attitude_rate``), at the steps
where the built-in attitude law would run, with the same sensors, wind, events and metrics as
the compiled loop. At each of those instants it gets

* the **measurement** (:class:`Measurement`): the state as the sensors report it (noise on),
  named fields with units: ``position`` (m, world), ``velocity`` (m/s, world), ``quaternion``
  (``[eta, eps]``, body to world), ``omega`` (rad/s, body), ``theta`` (rad), ``theta_dot``
  (rad/s), ``rotor_thrust`` (N, the rotors' actual thrusts);
* the **reference** (:class:`Reference`): the scenario's position reference at this instant
  (``position``, ``velocity``, ``acceleration``, ``yaw``), the built-in position loop's output
  (``q_d``: desired attitude q_d^o, ``f_tot``: collective thrust, N, Eq. 13-18), the arm's joint
  reference (``theta``, ``theta_dot``, ``theta_ddot``), and the controller's model of the
  vehicle at the measured pose: ``mass`` (kg), ``inertia`` J_tot (kg m^2, body axes, about O_h,
  Eq. 11-12), ``inertia_dot`` (kg m^2/s), ``arm_torque`` tau_arm (N m, the arm's gravity torque
  about O_h, Eq. 8); the load is in them once grasped if ``control.knows_load`` (with
  ``control.controller = "backstepping-adaptive"`` they hold its estimates instead); and the
  gripper's report ``gripper`` (True while it holds the load) with that law's
  ``load_mass_estimate`` (kg; NaN for the other laws);

and returns a **command**, one of

* :class:`Thrusts`: the rotor thrust commands (N, one per rotor; the plant clips them to the
  thrust bounds and lags them);
* :class:`Wrench`: a body wrench (force N and torque N m, body axes, about O_h) that the
  built-in bounded allocation (model/rotors.py ``allocate``) maps to rotor thrusts;
* :class:`Attitude`: a desired attitude and collective thrust, tracked by the built-in attitude
  law (``control.controller``) with its allocation;

each with ``joint_torque`` (N m, one per joint) or None: then the built-in computed-torque arm
law's torques are used (it runs in every case; given torques replace its output).

The same information and the same command exist as flat arrays for a numba-compiled
controller (layouts :data:`CONTROL_INPUT` and :data:`COMMAND`; ``aeromanip.simulator``'s
``NumbaController``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from aeromanip.config.schema import Config
from aeromanip.control.controller import attitude_torque, make_controller_state
from aeromanip.control.gains import build_cpar
from aeromanip.control.layout import C_USE_QUAT_FILTER, CONTROLLER_KINDS, CONTROLLER_STATE
from aeromanip.errors import ConfigError
from aeromanip.layout import Field, Layout
from aeromanip.model.full_plant import WS_FULL
from aeromanip.model.layout import FIXED, STATE

__all__ = [
    "COMMAND",
    "CONTROL_INPUT",
    "Attitude",
    "BuiltinAttitude",
    "Command",
    "Controller",
    "ControllerInfo",
    "Measurement",
    "Reference",
    "StateView",
    "Thrusts",
    "Wrench",
]

CONTROL_INPUT = Layout(
    "control_input",
    "What a controller of one's own gets besides the measurement, at each attitude instant.",
    [
        Field("position", 3, "m", "position reference of O_h, world axes"),
        Field("velocity", 3, "m/s", "its feed-forward velocity"),
        Field("acceleration", 3, "m/s^2", "its feed-forward acceleration"),
        Field("yaw", 1, "rad", "desired yaw"),
        Field("q_d", 4, "1", "desired attitude q_d^o of the built-in position loop (body to world)"),
        Field("f_tot", 1, "N", "collective thrust of the built-in position loop"),
        Field("mass", 1, "kg", "the controller's model: total mass (the load once grasped, if known)"),
        Field("inertia", 9, "kg m^2", "J_tot at the measured pose, body axes, about O_h, row-major (Eq. 11-12)"),
        Field("inertia_dot", 9, "kg m^2/s", "dJ_tot/dt at the measured joint rates, row-major"),
        Field("arm_torque", 3, "N m", "tau_arm: the arm's gravity torque about O_h at the measurement (Eq. 8)"),
        Field("theta", "MAX_JOINTS", "rad", "joint reference (first n_joints used)"),
        Field("theta_dot", "MAX_JOINTS", "rad/s", "joint rate reference"),
        Field("theta_ddot", "MAX_JOINTS", "rad/s^2", "joint acceleration reference"),
        # appended: the offsets above are unchanged
        Field("gripper", 1, "1", "1 while the gripper holds the load (closed and not yet released), else 0"),
        Field("load_mass_estimate", 1, "kg",
              "backstepping-adaptive's estimate of the carried load (0 while the gripper is open); NaN for other laws"),
    ],
    FIXED,
)

LEVEL_THRUSTS = 0
LEVEL_WRENCH = 1
LEVEL_ATTITUDE = 2

COMMAND = Layout(
    "command",
    "A controller's command (filled by a numba controller; held until its next update).",
    [
        Field("level", 1, "1", "0: rotor thrusts, 1: body wrench (built-in allocation), 2: attitude (built-in law)"),
        Field("thrust", "MAX_ROTORS", "N", "level 0: rotor thrust commands (first n_rotors used)"),
        Field("force", 3, "N", "level 1: body force, body axes"),
        Field("torque", 3, "N m", "level 1: body torque about O_h, body axes"),
        Field("q_d", 4, "1", "level 2: desired attitude (body to world)"),
        Field("f_tot", 1, "N", "level 2: collective thrust"),
        Field("arm", 1, "1", "1: joint_torque holds the joint torques; 0: the built-in arm law's"),
        Field("joint_torque", "MAX_JOINTS", "N m", "joint torques (first n_joints used) when arm = 1"),
        Field("q_track", 4, "1",
              "levels 0 and 1: the attitude the law tracks, for the log's desired_quaternion (zeros: q_d^o)"),
    ],
    FIXED,
)


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class StateView:
    """A state-layout vector (the state, or the measured state at a control instant): read-only
    views into the simulator's array (valid until it steps again), named as the HDF5 datasets: ``position`` (m, world),
    ``velocity`` (m/s, world), ``quaternion`` (body to world, ``[eta, eps]``), ``omega``
    (rad/s, body), ``theta`` (rad), ``theta_dot`` (rad/s), ``rotor_thrust`` (N); the layout's
    own names (``p``, ``v``, ``q``, ``rate``, ``theta_rate``) as well; ``vector``: the whole
    state-layout vector; ``units``: name -> unit."""

    def __init__(self, y: np.ndarray, n_joints: int, n_rotors: int):
        self.vector = _read_only(y)
        view = STATE.view(self.vector, n_joints=n_joints, n_rotors=n_rotors)
        units = {}
        for f in STATE:
            a = view[f.name]
            setattr(self, f.name, a)
            units[f.name] = f.unit
            if f.dataset:
                setattr(self, f.dataset, a)
                units[f.dataset] = f.unit
        self.units = units

    def as_dict(self) -> dict[str, np.ndarray]:
        """Copies of the fields, by their dataset names."""
        return {f.dataset: np.array(getattr(self, f.name)) for f in STATE if f.dataset}


Measurement = StateView  # what a controller gets: the state as the sensors report it


class Reference:
    """What a controller gets besides the measurement (layout :data:`CONTROL_INPUT`): read-only
    views into the simulator's buffer, valid during the call; ``yaw``, ``f_tot``, ``mass`` and
    ``load_mass_estimate`` are floats, ``gripper`` a bool, ``inertia`` and ``inertia_dot``
    3 x 3, the joint references ``n_joints`` long."""

    def __init__(self, ci: np.ndarray, n_joints: int):
        self.vector = _read_only(ci)
        view = CONTROL_INPUT.view(self.vector)
        self.position = view.position
        self.velocity = view.velocity
        self.acceleration = view.acceleration
        self.q_d = view.q_d
        self.inertia = view.inertia.reshape(3, 3)
        self.inertia_dot = view.inertia_dot.reshape(3, 3)
        self.arm_torque = view.arm_torque
        self.theta = view.theta[:n_joints]
        self.theta_dot = view.theta_dot[:n_joints]
        self.theta_ddot = view.theta_ddot[:n_joints]
        self._yaw = CONTROL_INPUT.offset("yaw")
        self._f_tot = CONTROL_INPUT.offset("f_tot")
        self._mass = CONTROL_INPUT.offset("mass")
        self._gripper = CONTROL_INPUT.offset("gripper")
        self._load = CONTROL_INPUT.offset("load_mass_estimate")
        self.units = {f.name: f.unit for f in CONTROL_INPUT}

    @property
    def yaw(self) -> float:
        """Desired yaw, rad."""
        return float(self.vector[self._yaw])

    @property
    def f_tot(self) -> float:
        """Collective thrust of the built-in position loop, N."""
        return float(self.vector[self._f_tot])

    @property
    def mass(self) -> float:
        """The controller's model of the total mass, kg."""
        return float(self.vector[self._mass])

    @property
    def gripper(self) -> bool:
        """True while the gripper holds the load (closed and not yet released)."""
        return bool(self.vector[self._gripper] != 0.0)

    @property
    def load_mass_estimate(self) -> float:
        """``backstepping-adaptive``'s estimate of the carried load, kg (NaN for the other laws)."""
        return float(self.vector[self._load])


@dataclass(frozen=True)
class Thrusts:
    """Rotor thrust commands ``thrust`` (N, one per rotor, the vehicle's rotor order), and
    ``joint_torque`` (N m, one per joint; None: the built-in arm law's). ``q_track``: the
    attitude the law tracks, for the log (None: the position loop's q_d^o)."""

    thrust: Any
    joint_torque: Any = None
    q_track: Any = None


@dataclass(frozen=True)
class Wrench:
    """A body wrench for the built-in bounded allocation: ``force`` (N, body axes; only a fully
    actuated vehicle produces a lateral part) and ``torque`` (N m, body axes, about O_h);
    ``joint_torque`` and ``q_track`` as :class:`Thrusts`."""

    force: Any
    torque: Any
    joint_torque: Any = None
    q_track: Any = None


@dataclass(frozen=True)
class Attitude:
    """A desired attitude ``q_d`` (``[eta, eps]``, body to world) and collective thrust
    ``f_tot`` (N), tracked by the built-in attitude law and allocation; ``joint_torque`` as
    :class:`Thrusts`."""

    q_d: Any
    f_tot: float
    joint_torque: Any = None


Command = Thrusts | Wrench | Attitude


@dataclass(frozen=True)
class ControllerInfo:
    """What a controller's optional ``reset(info)`` is told at each :meth:`Simulator.reset`.

    ``cfg``: the vehicle configuration (the controller's, gains included); ``dt``: physics step,
    s; ``period``: the controller's update period, s; ``n_rotors``, ``n_joints``; ``seed``: the
    run's seed; ``model``: the controller's parameter vector (model/layout.py PARAMS; the live
    array, which gets the load at the grasp if the controller knows of it)."""

    cfg: Config
    dt: float
    period: float
    n_rotors: int
    n_joints: int
    seed: int
    model: np.ndarray


@runtime_checkable
class Controller(Protocol):
    """A controller of one's own: ``update(t, measurement, reference) -> Command``.

    ``t``: time, s; ``measurement``: :class:`Measurement`; ``reference``: :class:`Reference`;
    returns :class:`Thrusts`, :class:`Wrench` or :class:`Attitude`, held until the next update
    (one attitude period later). Optionally ``reset(info: ControllerInfo) -> None``, called by
    every ``Simulator.reset`` before the first update (clear filter states there)."""

    def update(self, t: float, measurement: Measurement, reference: Reference) -> Command: ...


class BuiltinAttitude:
    """A built-in attitude law (``backstepping``, ``pd``, ``backstepping-ff``) as a Python
    controller: the compiled law (control/controller.py ``attitude_torque``) called from Python
    on the measurement and the position loop's q_d^o and f_tot, returning the :class:`Wrench`
    ``[0, 0, f_tot, tau]`` that the built-in allocation maps, and its filtered q_d for the log.
    It reproduces the compiled run bit for bit (tests/test_simulator_controllers.py); it is a
    template for a law of one's own that needs the vehicle model."""

    def __init__(self, law: str = "backstepping"):
        if law not in CONTROLLER_KINDS:
            raise ConfigError(f"BuiltinAttitude law '{law}': unknown (known: {', '.join(CONTROLLER_KINDS)})")
        self.law = law

    def reset(self, info: ControllerInfo) -> None:
        self._cpar = build_cpar(info.cfg, self.law)
        self._cst = make_controller_state()
        self._mpar = info.model
        self._ws = np.zeros(WS_FULL)  # the law's scratch (chain kinematics, the full model's rows)
        self._view = CONTROLLER_STATE.view(self._cst)

    def update(self, t: float, measurement: Measurement, reference: Reference) -> Wrench:
        v = self._view
        v.qd_raw = reference.q_d  # the position loop's output, as the compiled law reads it from cst
        v.f_tot = reference.f_tot
        v.thdd_ref[: reference.theta_ddot.size] = reference.theta_ddot  # backstepping-ff's arm feed-forward
        tau = attitude_torque(measurement.vector, self._mpar, self._cpar, self._cst, self._ws)
        # the log shows the attitude the law tracks: its Eq. 39 filter's q_d when that is on
        q_track = v.qd.copy() if self._cpar[C_USE_QUAT_FILTER] != 0.0 else None
        return Wrench((0.0, 0.0, reference.f_tot), tau, None, q_track)

