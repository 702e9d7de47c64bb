"""The stepping API: one run of a scenario, stepped from Python, with any controller.

::

    from aeromanip import Simulator

    sim = Simulator("grab", "backstepping")          # a built-in law: the compiled loop
    sim.reset(seed=3)
    while not sim.done:
        sim.step()                                   # one attitude period (2 ms by default)
        ...                                          # sim.state.position, sim.t, sim.status
    print(sim.metrics["ee_error_m"], sim.results["position"].shape)

A controller of one's own is an object with ``update(t, measurement, reference)`` returning a
command (:mod:`aeromanip.control.protocol`: ``Thrusts``, ``Wrench``, ``Attitude``), or a
:class:`NumbaController` wrapping an ``@numba.njit`` law that runs inside the compiled loop
(signature in :mod:`aeromanip.sim.user_control`). Every run is built as ``aeromanip run`` builds
it (:func:`aeromanip.sim.assemble.assemble_run`: sensor noise and wind from the config), and a
built-in law stepped here gives ``run_scenario``'s run bit for bit.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aeromanip.analysis.derived import euler_series, inertia_series
from aeromanip.analysis.metrics import metrics_dict
from aeromanip.config.schema import Config
from aeromanip.control.layout import CONTROLLER_KINDS
from aeromanip.control.protocol import (
    Attitude,
    BuiltinAttitude,
    Controller,
    ControllerInfo,
    Measurement,
    Reference,
    StateView,
    Thrusts,
    Wrench,
)
from aeromanip.errors import ConfigError, SimulatorError
from aeromanip.model.chain import pack_chain
from aeromanip.model.layout import P_N_ROT, n_joints
from aeromanip.scenarios.schema import Scenario
from aeromanip.sim import loop as S
from aeromanip.sim import user_control as U
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import METRICS
from aeromanip.sim.plants import PLANT_NAMES, PLANTS
from aeromanip.sim.run import Trajectory
from aeromanip.sim.stepping import advance
from aeromanip.vehicle.build import vehicle_spec

__all__ = [
    "Attitude",
    "BuiltinAttitude",
    "Controller",
    "ControllerInfo",
    "Measurement",
    "NumbaController",
    "Reference",
    "Results",
    "Simulator",
    "Status",
    "Thrusts",
    "Wrench",
]


@dataclass(frozen=True)
class NumbaController:
    """A user's ``@numba.njit`` law run inside the compiled loop, at every attitude instant.

    ``law(t, y, ci, mpar, upar, ust, cmd) -> None`` (:mod:`aeromanip.sim.user_control`):
    ``params`` is its ``upar`` (float64, e.g. gains), ``state_size`` the length of its state
    ``ust`` (zeroed at every reset). The compiled loop is compiled once per law, in memory."""

    law: Callable
    params: Any = ()
    state_size: int = 0


@dataclass(frozen=True)
class Status:
    """How the run stands: ``diverged`` with ``reason`` (loop.STATUS_TEXT), ``step`` and ``time``
    (s) of the divergence (None while the run is fine)."""

    diverged: bool
    reason: str
    step: int | None
    time: float | None


class Results(Mapping):
    """A run's logged channels in memory, named as in timeseries.h5 (rows are log samples):
    ``results["position"]`` (m, shape (N, 3)), ``results.units[name]``,
    ``results.descriptions[name]``; ``results.time`` (s)."""

    def __init__(self, datasets: list[tuple[str, np.ndarray, str, str]]):
        self._data = {name: data for name, data, _, _ in datasets}
        self.units = {name: unit for name, _, unit, _ in datasets}
        self.descriptions = {name: desc for name, _, _, desc in datasets}

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._data[name]
        except KeyError:
            raise KeyError(f"no channel '{name}' (channels: {', '.join(self._data)})") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    @property
    def time(self) -> np.ndarray:
        return self._data["time"]


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise ConfigError(f"{name} = {value!r}: expected a positive integer")
    try:
        v = operator.index(value)
    except TypeError:
        raise ConfigError(f"{name} = {value!r}: expected a positive integer") from None
    if v < 1:
        raise ConfigError(f"{name} = {v}: expected a positive integer")
    return v


def _seed(value: Any) -> int:
    if isinstance(value, bool):
        raise ConfigError(f"seed = {value!r}: expected a non-negative integer")
    try:
        v = operator.index(value)
    except TypeError:
        raise ConfigError(f"seed = {value!r}: expected a non-negative integer") from None
    if v < 0:
        raise ConfigError(f"seed = {v}: expected a non-negative integer")
    return v


class Simulator:
    """One run of ``scenario`` with ``controller``, stepped from Python.

    ``scenario``: a shipped scenario's name (``grab``, ``hover``, ``arm-sweep``), a scenario
    file, or a :class:`Scenario`. ``controller``: a built-in law's name (``backstepping``,
    ``pd``, ``backstepping-ff``, ``backstepping-adaptive``; None: ``control.controller``) run in the compiled loop; an
    object with ``update(t, measurement, reference)`` (:class:`Controller`), called from Python
    at every attitude instant; or a :class:`NumbaController`. The built-in position loop and
    arm law run in every case (their gains, and the attitude law behind :class:`Attitude`
    commands, from the config). ``vehicle``: a shipped vehicle name or a vehicle file (None: the
    paper's); ``config``: a ``--config`` file merged over the vehicle, or a :class:`Config`;
    ``overrides``: ``"section.key=value"`` strings (as ``--set``); ``plant``: ``"paper"`` or
    ``"full"`` (MuJoCo is not stepped here: use ``run_scenario(..., plant="mujoco")``);
    ``seed``: the noise and gust seed (None: ``simulation.seed``); ``log``: keep the log (the
    :attr:`results`; False: metrics only, a little faster). Bad arguments raise ConfigError
    (one line, naming the argument)."""

    def __init__(
        self,
        scenario: str | Path | Scenario,
        controller: str | Controller | NumbaController | None = None,
        *,
        vehicle: str | Path | None = None,
        config: str | Path | Config | None = None,
        overrides: Sequence[str] = (),
        plant: str = "paper",
        seed: int | None = None,
        log: bool = True,
    ):
        if plant == "mujoco":
            raise ConfigError("plant 'mujoco': the Simulator steps the compiled plants (paper, full); "
                              "run MuJoCo with run_scenario(..., plant='mujoco')")
        if plant not in PLANTS:
            raise ConfigError(f"plant '{plant}': unknown (known: {', '.join(PLANTS)}; "
                              f"{', '.join(p for p in PLANT_NAMES if p not in PLANTS)} not stepped here)")
        if isinstance(overrides, str):
            raise ConfigError(f"overrides = {overrides!r}: expected a list of 'section.key=value' strings")
        self._kind = self._controller_kind(controller)
        self._sc, self._cfg, self._vehicle = resolve_run(scenario, vehicle, config, list(overrides))
        self._law = controller if self._kind == "builtin" and controller is not None else self._cfg.control.controller
        self._controller = controller
        self._plant_name = plant
        self._plant = PLANTS[plant]
        self._log_on = bool(log)
        self._seed = self._cfg.simulation.seed if seed is None else _seed(seed)
        self._memo: dict = {}
        spec = vehicle_spec(self._cfg)
        self._chain = pack_chain(spec.arm, self._cfg.load.offset)
        self._body_inertia = np.array(spec.body_inertia, dtype=float)
        if self._kind == "numba":
            c = controller
            if not callable(c.law):
                raise ConfigError("NumbaController.law: not callable (an @numba.njit function expected)")
            try:
                self._upar = np.ascontiguousarray(np.asarray(c.params, dtype=float).reshape(-1))
            except (TypeError, ValueError):
                raise ConfigError(f"NumbaController.params = {c.params!r}: expected numbers") from None
            if isinstance(c.state_size, bool) or not isinstance(c.state_size, int | np.integer) or c.state_size < 0:
                raise ConfigError(f"NumbaController.state_size = {c.state_size!r}: expected an integer >= 0")
        self.reset(self._seed)

    @staticmethod
    def _controller_kind(controller: Any) -> str:
        if controller is None:
            return "builtin"
        if isinstance(controller, str):
            if controller not in CONTROLLER_KINDS:
                raise ConfigError(f"controller '{controller}': unknown (known: {', '.join(CONTROLLER_KINDS)}; or an "
                                  "object with update(t, measurement, reference), or a NumbaController)")
            return "builtin"
        if isinstance(controller, NumbaController):
            return "numba"
        if callable(getattr(controller, "update", None)):
            return "python"
        raise ConfigError(f"controller: a {type(controller).__name__} has no update(t, measurement, reference) "
                          "method (see aeromanip.control.protocol.Controller)")

    # ---- a run ----

    def reset(self, seed: int | None = None) -> None:
        """Start the run again from the scenario's initial state; ``seed``: the noise and gust
        seed from now on (None: the one given before). The same seed gives the same run."""
        if seed is not None:
            self._seed = _seed(seed)
        ri = assemble_run(self._cfg, self._sc, self._law, seed=self._seed, memo=self._memo)
        s, p = ri.setup, ri.plan
        self._plan = p
        self._x = s.x0.copy()
        self._par = s.par.copy()
        self._mpar = s.mpar.copy()
        self._cpar = s.cpar.copy()
        self._cst = s.cst.copy()
        self._dist = s.dist.copy()
        self._sv = ri.sv
        self._n = int(self._par[P_N_ROT])
        self._nj = int(n_joints(self._par))
        self._n_total = int(self._sv[S.SV_N_STEPS])
        self._log_every = int(self._sv[S.SV_LOG_EVERY])
        rows = self._n_total // self._log_every + 1 if self._log_on else 0
        self._log = np.full((rows, S.log_width(self._x.size, self._n, self._nj)), np.nan)
        self._metrics = METRICS.zeros()
        self._work = np.zeros(S.work_size(self._n, self._x.size))
        self._kbuf = make_rk4_buffer(self._x.size)
        self._ci = np.zeros(U.N_CI)
        self._cmd = np.zeros(U.N_CMD)
        self._ybuf = np.zeros(self._x.size)
        self._period = U.control_period_steps(self._cpar, self._sv)
        self._k = 0
        S.start(self._x, self._sv, self._dist, self._metrics, self._work)
        refs = (p.ref_t, p.ref_wp, p.arm_t, p.arm_wp)
        self._args = (self._plant, self._x, self._par, self._mpar, self._cpar, self._cst, self._sv, *refs, self._dist,
                      self._log, self._metrics, self._work, self._kbuf)
        self._prep_args = (self._x, self._par, self._mpar, self._cpar, self._cst, self._sv, *refs, self._metrics,
                           self._work, self._ci)
        self._state = StateView(self._x, self._nj, self._n)
        if self._kind == "python":
            self._measurement = StateView(self._work[S.W_Y : S.W_Y + self._x.size], self._nj, self._n)
            self._reference = Reference(self._ci, self._nj)
            reset = getattr(self._controller, "reset", None)
            if callable(reset):
                reset(self.info)
        elif self._kind == "numba":
            self._ust = np.zeros(int(self._controller.state_size))

    @property
    def info(self) -> ControllerInfo:
        """What a controller is told at reset (:class:`ControllerInfo`)."""
        return ControllerInfo(self._cfg, self.dt, self._period * self.dt, self._n, self._nj, self._seed, self._mpar)

    def step(self, n_steps: int | None = None) -> None:
        """Advance one attitude period (None), or ``n_steps`` physics steps (``simulation.dt``
        each), running the controller at every attitude instant on the way; the run stops at
        its end or when it diverges (:attr:`done`). Raises SimulatorError once the run is done."""
        if self.done:
            raise SimulatorError("step: the run is over (done); call reset() to run again")
        n = self._period if n_steps is None else _positive_int("n_steps", n_steps)
        if self._kind == "builtin":
            self._k = advance(*self._args, self._k, n, 0, False)
        elif self._kind == "numba":
            a = self._args
            self._k = U.drive(self._controller.law, *a, self._ci, self._cmd, self._upar, self._ust, self._k, n,
                              self._period)
        else:
            self._step_python(n)

    def _step_python(self, n: int) -> None:
        period, args, prep = self._period, self._args, self._prep_args
        end = min(self._k + n, self._n_total + 1)
        dt = self.dt
        update = self._controller.update
        while self._k < end:
            k = self._k
            m = min((k // period + 1) * period, end) - k
            if k % period == 0:
                U.prepare(k, *prep)
                self._pack(update(k * dt, self._measurement, self._reference))
                self._k = U.conclude(self._cmd, *args, k, m)
            else:
                self._k = advance(*args, k, m, U.EXT_USER, False)

    def _field(self, what: str, value: Any, size: int, lo: int) -> None:
        a = np.asarray(value, dtype=float)
        if a.shape != (size,):
            raise SimulatorError(f"controller command {what}: shape {a.shape}, expected ({size},)")
        self._cmd[lo : lo + size] = a

    def _pack(self, c: Any) -> None:
        """The Python command ``c`` into the flat command (control/protocol.py COMMAND)."""
        cmd = self._cmd
        if isinstance(c, Wrench):
            cmd[U.CMD_LEVEL] = U.LEVEL_WRENCH
            self._field("Wrench.force", c.force, 3, U.CMD_FORCE)
            self._field("Wrench.torque", c.torque, 3, U.CMD_TORQUE)
        elif isinstance(c, Thrusts):
            cmd[U.CMD_LEVEL] = U.LEVEL_THRUSTS
            self._field("Thrusts.thrust", c.thrust, self._n, U.CMD_THRUST)
        elif isinstance(c, Attitude):
            cmd[U.CMD_LEVEL] = U.LEVEL_ATTITUDE
            self._field("Attitude.q_d", c.q_d, 4, U.CMD_Q_D)
            cmd[U.CMD_F_TOT] = c.f_tot
        else:
            raise SimulatorError(f"controller.update returned a {type(c).__name__}: "
                                 "expected Thrusts, Wrench or Attitude")
        q_track = getattr(c, "q_track", None)
        if q_track is None:
            cmd[U.CMD_Q_TRACK : U.CMD_Q_TRACK + 4] = 0.0
        else:
            self._field(f"{type(c).__name__}.q_track", q_track, 4, U.CMD_Q_TRACK)
        if c.joint_torque is None:
            cmd[U.CMD_ARM] = 0.0
        else:
            cmd[U.CMD_ARM] = 1.0
            self._field(f"{type(c).__name__}.joint_torque", c.joint_torque, self._nj, U.CMD_JOINT_TORQUE)

    def run(self) -> dict:
        """Run to the end (or the divergence); returns :attr:`metrics`."""
        if not self.done:
            self.step(self._n_total + 1 - self._k)
        return self.metrics

    # ---- where it stands ----

    @property
    def dt(self) -> float:
        """Physics step, s."""
        return float(self._sv[S.SV_DT])

    @property
    def period(self) -> float:
        """The controller's update period (attitude period), s."""
        return self._period * self.dt

    @property
    def n_steps(self) -> int:
        """Physics steps in the run (the last step's time is the scenario's duration)."""
        return self._n_total

    @property
    def done(self) -> bool:
        """True once the run has reached its end or diverged."""
        return self._k > self._n_total

    @property
    def k(self) -> int:
        """The step the state is at (its time is ``k * dt``); the controllers have not yet
        acted at this step."""
        if not self.done:
            return self._k
        return int(self._metrics[S.M_STATUS_STEP]) if self.status.diverged else self._n_total

    @property
    def t(self) -> float:
        """Time of the state, s."""
        return self.k * self.dt

    @property
    def status(self) -> Status:
        """:class:`Status`: diverged or not, with the cause, step and time."""
        code = int(self._metrics[S.M_STATUS])
        if code == S.STATUS_OK:
            return Status(False, S.STATUS_TEXT[code], None, None)
        step = int(self._metrics[S.M_STATUS_STEP])
        return Status(True, S.STATUS_TEXT[code], step, step * self.dt)

    @property
    def state(self) -> StateView:
        """The true state at :attr:`t`, named views with units (read-only): ``position`` (m),
        ``velocity`` (m/s), ``quaternion``, ``omega`` (rad/s), ``theta`` (rad), ``theta_dot``
        (rad/s), ``rotor_thrust`` (N); ``.units``."""
        return self._state

    @property
    def measurement(self) -> StateView:
        """What the sensors report at step :attr:`k` (the noise of that step; a copy)."""
        S.measure(self._x, self._ybuf, self._sv, self.k, self._nj)
        return StateView(self._ybuf.copy(), self._nj, self._n)

    @property
    def metrics(self) -> dict:
        """The run's metrics so far, named as metrics.json (analysis/metrics.py)."""
        return metrics_dict(self._metrics, self.dt)

    @property
    def results(self) -> Results:
        """The log so far as named channels with units, as timeseries.h5 holds them (copies)."""
        from aeromanip.io.results import logged_datasets

        if not self._log_on:
            raise SimulatorError("results: this Simulator was made with log=False")
        # the last step whose row is written (at a divergence, the step before it)
        last = self._k - 1 if not self.done else self.k - 1 if self.status.diverged else self._n_total
        rows = last // self._log_every + 1 if last >= 0 else 0
        tr = Trajectory(self._log[:rows].copy(), S.log_layout(self._x.size, self._n, self._nj), self._metrics.copy(),
                        self.dt)
        state = tr.view("x")
        J = inertia_series(np.ascontiguousarray(state.theta), self._chain, self._body_inertia)
        return Results([
            *logged_datasets(tr),
            ("euler", euler_series(np.ascontiguousarray(state.q)), "rad", "roll, pitch, yaw (Z-Y-X)"),
            ("J_tot", J, "kg m^2", "inertia about O_h, body axes, without the load (Eq. 11-12 corrected)"),
        ])

    @property
    def config(self) -> Config:
        """The resolved vehicle configuration of the run."""
        return self._cfg

    @property
    def scenario(self) -> Scenario:
        """The scenario as it runs on this vehicle."""
        return self._sc

    def __repr__(self) -> str:
        ctrl = self._law if self._kind == "builtin" else type(self._controller).__name__
        return (f"Simulator({self._sc.name!r}, {ctrl!r}, vehicle={self._vehicle.name!r}, plant={self._plant_name!r}, "
                f"seed={self._seed}, t={self.t:.3f} s)")
