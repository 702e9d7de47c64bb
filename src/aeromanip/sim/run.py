"""Run one closed-loop simulation from Python (the numpy edge of :mod:`aeromanip.sim.loop`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aeromanip.config.schema import Config
from aeromanip.control.controller import make_controller_state
from aeromanip.control.gains import build_cpar
from aeromanip.control.layout import S_FTOT, S_QD_RAW
from aeromanip.model.layout import P_N_ROT
from aeromanip.model.paper_plant import N_DIST, paper_derivative
from aeromanip.model.params import build_params, initial_state
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.loop import MODE_ATTITUDE, MODE_POSITION, STATUS_TEXT, log_layout, log_width, simulate


@dataclass
class Trajectory:
    """A logged run: ``columns`` maps channel names to slices of ``log`` (rows are samples)."""

    log: np.ndarray
    columns: dict[str, slice]
    status: int
    step: int
    dt: float

    @property
    def diverged(self) -> bool:
        return self.status != 0

    @property
    def reason(self) -> str:
        return STATUS_TEXT[self.status]

    def __getitem__(self, name: str) -> np.ndarray:
        s = self.columns[name]
        out = self.log[:, s]
        return out[:, 0] if s.stop - s.start == 1 else out


@dataclass
class ClosedLoop:
    """Everything one run needs; built from a Config by :func:`closed_loop`."""

    cfg: Config
    par: np.ndarray
    mpar: np.ndarray
    cpar: np.ndarray
    cst: np.ndarray
    x0: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(N_DIST))


def closed_loop(cfg: Config, controller: str | None = None) -> ClosedLoop:
    par = build_params(cfg)
    return ClosedLoop(cfg, par, par.copy(), build_cpar(cfg, controller), make_controller_state(), initial_state(cfg, par))


def hold_attitude(setup: ClosedLoop, q_d: np.ndarray, f_tot: float) -> None:
    """Preset the desired attitude and collective thrust for ``mode="attitude"`` runs."""
    setup.cst[S_QD_RAW : S_QD_RAW + 4] = q_d
    setup.cst[S_FTOT] = f_tot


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
) -> Trajectory:
    """Simulate ``duration`` seconds; the state in ``setup`` is left untouched (copied)."""
    dt = setup.cfg.simulation.dt
    n_steps = int(round(duration / dt))
    x = setup.x0.copy()
    n = int(setup.par[P_N_ROT])
    log = np.full((n_steps // log_every + 1, log_width(x.size, n)), np.nan)
    work = np.zeros(16 + 2 * n)
    status, step = simulate(
        paper_derivative,
        x,
        setup.par,
        setup.mpar,
        setup.cpar,
        setup.cst,
        MODE_POSITION if mode == "position" else MODE_ATTITUDE,
        np.ascontiguousarray(ref_t, dtype=float),
        np.ascontiguousarray(ref_wp, dtype=float),
        np.ascontiguousarray(arm_t, dtype=float),
        np.ascontiguousarray(arm_wp, dtype=float),
        setup.dist,
        dt,
        n_steps,
        log_every,
        log,
        tilt_limit,
        box,
        work,
        make_rk4_buffer(x.size),
    )
    rows = min(log.shape[0], step // log_every + 1)
    return Trajectory(log[:rows], log_layout(x.size, n), int(status), int(step), dt)
