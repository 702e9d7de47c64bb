"""Run one closed-loop simulation from Python (the numpy edge of :mod:`aeromanip.sim.loop`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aeromanip._jit import announce_compile, python_of
from aeromanip._parallel_compile import precompile
from aeromanip.config.schema import Config
from aeromanip.control.controller import make_controller_state
from aeromanip.control.gains import build_cpar
from aeromanip.control.layout import C_KIND, CONTROLLER_STATE
from aeromanip.model.layout import DISTURBANCE, P_N_ROT, n_joints
from aeromanip.model.params import build_params, initial_state
from aeromanip.sim import loop as S
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import LOG_ROW, METRICS, SENSOR_NOISE, SETTINGS
from aeromanip.sim.plants import PLANTS


@dataclass
class Trajectory:
    """A logged run: ``columns`` maps channel names to slices of ``log`` (rows are samples)."""

    log: np.ndarray
    columns: dict[str, slice]
    metrics: np.ndarray  # loop.M_* entries
    dt: float

    @property
    def status(self) -> int:
        return int(self.metrics[S.M_STATUS])

    @property
    def step(self) -> int:
        return int(self.metrics[S.M_STATUS_STEP])

    @property
    def diverged(self) -> bool:
        return self.status != S.STATUS_OK

    @property
    def reason(self) -> str:
        return S.STATUS_TEXT[self.status]

    def __getitem__(self, name: str) -> np.ndarray:
        s = self.columns[name]
        out = self.log[:, s]
        return out[:, 0] if s.stop - s.start == 1 else out

    @property
    def n_rotors(self) -> int:
        s = self.columns["f_cmd"]
        return s.stop - s.start

    @property
    def n_joints(self) -> int:
        s = self.columns["tau_j"]
        return s.stop - s.start

    def view(self, name: str):
        """Named fields of a structured channel: ``view("x").q`` (attitude), ``view("ref").yaw``."""
        inner = LOG_ROW[name].layout
        if inner is None:
            raise KeyError(f"log channel '{name}' has no fields of its own")
        sizes = {"n_rotors": self.n_rotors, "n_joints": self.n_joints}
        return inner.view(self.log[:, self.columns[name]], **{k: sizes[k] for k in inner.runtime_sizes})


@dataclass
class ClosedLoop:
    """Everything one run needs; built from a Config by :func:`closed_loop`."""

    cfg: Config
    par: np.ndarray
    mpar: np.ndarray
    cpar: np.ndarray
    cst: np.ndarray
    x0: np.ndarray
    dist: np.ndarray = field(default_factory=DISTURBANCE.zeros)


def closed_loop(cfg: Config, controller: str | None = None) -> ClosedLoop:
    """Plant and controller arrays for ``cfg``, any vehicle (the controller's model equals the plant's)."""
    par = build_params(cfg)
    cpar = build_cpar(cfg, controller)
    return ClosedLoop(cfg, par, par.copy(), cpar, make_controller_state(), initial_state(cfg, par))


def hold_attitude(setup: ClosedLoop, q_d: np.ndarray, f_tot: float) -> None:
    """Preset the desired attitude and collective thrust for ``mode="attitude"`` runs."""
    cst = CONTROLLER_STATE.view(setup.cst)
    cst.qd_raw = q_d
    cst.f_tot = f_tot


def settings_vector(
    cfg: Config,
    duration: float,
    mode: str = "position",
    log_every: int | None = None,
    with_noise: bool = False,
    with_wind: bool = False,
    seed: int | None = None,
    tilt_limit: float | None = None,
    box: float | None = None,
    obj: np.ndarray | None = None,
    grasp_tolerance: float = 0.03,
    reach_end: float = np.inf,
    grasp_window: float = 1.0,
    belief: Config | None = None,
    place_target: np.ndarray | None = None,
    place_tolerance: float = 0.0,
    release_time: float = np.inf,
) -> np.ndarray:
    """The loop's run settings (loop.SV_*) from ``cfg`` and the run's choices; ``belief`` is the
    controller's config where it differs from the plant's (load mass, ``control.knows_load``);
    ``place_target`` (world, m), ``place_tolerance`` (m) and ``release_time`` (s): a pick and
    place (the gripper opens at the first step at or after ``release_time``)."""
    belief = cfg if belief is None else belief
    s = cfg.simulation
    sv = SETTINGS.zeros()
    v = SETTINGS.view(sv)
    v.dt = s.dt
    v.n_steps = int(round(duration / s.dt))
    v.log_every = log_every if log_every is not None else max(1, round(1.0 / (s.log_rate * s.dt)))
    v.mode = S.MODE_POSITION if mode == "position" else S.MODE_ATTITUDE
    v.tilt_limit = np.radians(s.tilt_limit_deg) if tilt_limit is None else tilt_limit
    v.cos_tilt_limit = np.cos(min(sv[S.SV_TILT_LIMIT], np.pi)) if sv[S.SV_TILT_LIMIT] < np.pi else -2.0
    v.box = s.box if box is None else box
    if obj is not None:
        v.object = obj
        v.object_on = 1.0
    v.grasp_tol = grasp_tolerance
    v.reach_end = min(reach_end, 1e12)
    v.grasp_window = grasp_window
    v.m_load = cfg.load.mass
    v.m_load_belief = belief.load.mass
    v.knows_load = belief.control.knows_load
    if with_noise:
        n = cfg.sensors
        noise = SENSOR_NOISE.view(v.noise)
        noise.position = n.position
        noise.velocity = n.velocity
        noise.attitude = np.radians(n.attitude_deg)
        noise.gyro = n.gyro
        noise.encoder = np.radians(n.encoder_deg)
        noise.encoder_rate = np.radians(n.encoder_rate_deg)
    if with_wind:
        v.wind = cfg.wind.mean
        v.gust_sigma = cfg.wind.gust_sigma
    v.gust_tau = cfg.wind.gust_time_constant
    v.seed = s.seed if seed is None else seed
    a = np.exp(-s.dt / cfg.wind.gust_time_constant)
    v.gust_a = a
    v.gust_b = sv[S.SV_GUST_SIGMA] * np.sqrt(1.0 - a * a)
    v.reach_step = np.ceil(sv[S.SV_REACH_END] / s.dt - 1e-9)
    v.grasp_last_step = np.floor((sv[S.SV_REACH_END] + grasp_window) / s.dt + 1e-9)
    if place_target is not None and np.isfinite(release_time):
        v.place_on = 1.0
        v.place_target = place_target
        v.place_tol = place_tolerance
        v.release_step = np.ceil(release_time / s.dt - 1e-9)
    return sv


def simulate_settings(
    setup: ClosedLoop,
    sv: np.ndarray,
    ref_t: np.ndarray,
    ref_wp: np.ndarray,
    arm_t: np.ndarray,
    arm_wp: np.ndarray,
    with_log: bool = True,
    plant: str = "paper",
) -> Trajectory:
    """Run with explicit settings on ``plant`` (``paper``, ``full`` or ``mujoco``); ``setup`` is
    left untouched (its arrays are copied)."""
    x = setup.x0.copy()
    n = int(setup.par[P_N_ROT])
    nj = int(python_of(n_joints)(setup.par))  # interpreted: no compile of its own on a cold start
    n_steps = int(sv[S.SV_N_STEPS])
    log_every = int(sv[S.SV_LOG_EVERY])
    rows = n_steps // log_every + 1 if with_log else 0
    log = np.full((rows, S.log_width(x.size, n, nj)), np.nan)
    metrics = METRICS.zeros()
    if plant == "mujoco":
        from aeromanip.sim.mujoco_loop import simulate_mujoco

        simulate_mujoco(
            setup,
            sv,
            np.ascontiguousarray(ref_t, dtype=float),
            np.ascontiguousarray(ref_wp, dtype=float),
            np.ascontiguousarray(arm_t, dtype=float),
            np.ascontiguousarray(arm_wp, dtype=float),
            log,
            metrics,
        )
        return _trajectory(log, metrics, sv, n_steps, log_every, with_log, x.size, n)
    entry = S.simulate_entry(PLANTS[plant], setup.cpar[C_KIND], setup.par, setup.mpar)
    plan = S.compile_plan(entry)
    if announce_compile(entry, parallel=bool(plan)):
        precompile(plan)  # a cold cache: its parts on every core first
    entry(
        x,
        setup.par.copy(),
        setup.mpar.copy(),
        setup.cpar,
        setup.cst.copy(),
        sv,
        np.ascontiguousarray(ref_t, dtype=float),
        np.ascontiguousarray(ref_wp, dtype=float),
        np.ascontiguousarray(arm_t, dtype=float),
        np.ascontiguousarray(arm_wp, dtype=float),
        setup.dist.copy(),
        log,
        metrics,
        np.zeros(S.work_size(n, x.size)),
        make_rk4_buffer(x.size),
    )
    return _trajectory(log, metrics, sv, n_steps, log_every, with_log, x.size, n)


def _trajectory(log, metrics, sv, n_steps, log_every, with_log, nx, n) -> Trajectory:
    # rows are written for the steps the run reached: all of them, or those before the divergence
    reached = n_steps if metrics[S.M_STATUS] == S.STATUS_OK else int(metrics[S.M_STATUS_STEP]) - 1
    last = reached // log_every + 1 if with_log else 0
    return Trajectory(log[:last], S.log_layout(nx, n), metrics, float(sv[S.SV_DT]))


def run(
    setup: ClosedLoop,
    duration: float,
    ref_t: np.ndarray,
    ref_wp: np.ndarray,
    arm_t: np.ndarray,
    arm_wp: np.ndarray,
    mode: str = "position",
    log_every: int = 10,
    tilt_limit: float = np.pi,
    box: float = 1e3,
    with_noise: bool = False,
    with_wind: bool = False,
    plant: str = "paper",
) -> Trajectory:
    """Simulate ``duration`` seconds, noise- and wind-free unless asked (tests, studies)."""
    sv = settings_vector(
        setup.cfg, duration, mode, log_every, with_noise, with_wind, tilt_limit=tilt_limit, box=box
    )
    return simulate_settings(setup, sv, ref_t, ref_wp, arm_t, arm_wp, plant=plant)
