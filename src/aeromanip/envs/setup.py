"""An environment's arrays, built once from the task, the vehicle and the action kind.

The run is the scenario as ``aeromanip run`` builds it (:func:`aeromanip.sim.assemble.resolve_run`
and :func:`~aeromanip.sim.assemble.assemble_run`: sensor noise and wind on, the scenario's
reference and arm waypoints); the env adds its ``est`` vector (:mod:`aeromanip.envs.kernels`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeromanip.control.layout import C_TILT_MAX
from aeromanip.errors import AeromanipError, ConfigError
from aeromanip.model.chain import CHAIN_SIZE
from aeromanip.model.layout import (
    P_ALLOC_PINV,
    P_CHAIN,
    P_F_MAX,
    P_F_MIN,
    P_G,
    P_M_HEXA,
    P_N_ROT,
    P_ROT_POS,
    n_joints,
)
from aeromanip.model.paper_plant import arm_mass
from aeromanip.sim import loop as S
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.plants import PLANTS

from . import kernels as K

TASKS = {"hover": K.TASK_HOVER, "grab": K.TASK_GRAB}
ACTIONS = {"attitude": K.ACTION_ATTITUDE, "rotor": K.ACTION_ROTOR}
# plants the compiled step can drive (MuJoCo runs outside numba)
ENV_PLANTS = ("paper", "full")


class EnvError(AeromanipError):
    """A bad environment argument or action (one line)."""


@dataclass(frozen=True)
class EnvSetup:
    """One env's initial arrays (``rows``: the batch keys of sim/assemble.py and ``est``) and sizes."""

    rows: dict[str, np.ndarray]
    task: str
    action: str
    vehicle: str
    plant: int
    nx: int
    n_rot: int
    n_joints: int
    dt: float  # s, physics step
    period: int  # physics steps per env step
    duration: float  # s, the scenario's
    obs_dim: int
    act_dim: int
    chain: np.ndarray  # the packed arm (rendering)
    rotor_pos: np.ndarray  # (n_rot, 3) body axes, m (rendering)
    object_position: np.ndarray | None  # world, m (grab)

    @property
    def control_period(self) -> float:
        return self.period * self.dt

    @property
    def max_steps(self) -> int:
        """Env steps of a full episode (the last one truncates)."""
        return -(-int(self.rows["sv"][S.SV_N_STEPS]) // self.period)


def make_setup(
    task: str,
    vehicle: str | Path | None = None,
    action: str = "attitude",
    controller: str | None = None,
    control_rate: float = 100.0,
    plant: str = "paper",
    overrides: Sequence[str] = (),
) -> EnvSetup:
    """The arrays of an env of ``task`` ("hover" or "grab") on ``vehicle`` with ``action``
    ("attitude" or "rotor"); ``controller``: the built-in attitude law that tracks an attitude
    action (default the config's); ``control_rate``: env steps per second (Hz, a whole number of
    physics steps); ``overrides``: ``--set`` style ``key=value`` strings. Raises EnvError or
    ConfigError (one line)."""
    if task not in TASKS:
        raise EnvError(f"task = {task!r}: expected one of {sorted(TASKS)}")
    if action not in ACTIONS:
        raise EnvError(f"action = {action!r}: expected one of {sorted(ACTIONS)}")
    if plant not in ENV_PLANTS:
        raise EnvError(f"plant = {plant!r}: the environments run on {list(ENV_PLANTS)}")
    sc, cfg, choice = resolve_run(task, vehicle, None, tuple(overrides))
    ri = assemble_run(cfg, sc, controller)
    dt = float(ri.sv[S.SV_DT])
    if not (isinstance(control_rate, int | float) and control_rate > 0 and np.isfinite(control_rate)):
        raise EnvError(f"control_rate = {control_rate!r}: expected a positive number of Hz")
    period = round(1.0 / (control_rate * dt))
    if period < 1 or abs(period * dt * control_rate - 1.0) > 1e-9:
        raise EnvError(f"control_rate = {control_rate} Hz: must divide the physics rate {1 / dt:g} Hz")
    if task == "grab" and not sc.object.enabled:
        raise ConfigError(f"task = 'grab' on {choice.name}: the scenario has no object")
    rows = {k: np.array(v, dtype=float, copy=True) for k, v in ri.batch_row().items()}
    par, mpar = rows["par"], rows["mpar"]
    n_rot, nj, nx = int(par[P_N_ROT]), int(n_joints(par)), rows["x"].size
    est = np.zeros(K.est_size(nx))
    est[K.E_PERIOD] = period
    est[K.E_TASK] = TASKS[task]
    est[K.E_ACTION] = ACTIONS[action]
    weight = (mpar[P_M_HEXA] + arm_mass(mpar)) * mpar[P_G]
    est[K.E_WEIGHT] = weight
    est[K.E_TILT_MAX] = rows["cpar"][C_TILT_MAX]
    est[K.E_DURATION] = sc.duration
    if action == "rotor":
        # the thrusts that hold the weight: the allocation's pseudo-inverse applied to [0, 0, W, 0, 0, 0]
        pinv = mpar[P_ALLOC_PINV : P_ALLOC_PINV + 6 * n_rot].reshape(n_rot, 6)
        f_h = pinv[:, 2] * weight
        lo, hi = mpar[P_F_MIN], mpar[P_F_MAX]
        est[K.E_A_HOVER : K.E_A_HOVER + n_rot] = 2.0 * (f_h - lo) / (hi - lo) - 1.0
    rows["est"] = est
    return EnvSetup(
        rows=rows, task=task, action=action, vehicle=choice.name, plant=PLANTS[plant], nx=nx, n_rot=n_rot,
        n_joints=nj, dt=dt, period=period, duration=float(sc.duration),
        obs_dim=K.obs_size(TASKS[task], nj), act_dim=K.action_size(ACTIONS[action], n_rot),
        chain=par[P_CHAIN : P_CHAIN + CHAIN_SIZE].copy(),
        rotor_pos=par[P_ROT_POS : P_ROT_POS + 3 * n_rot].reshape(n_rot, 3).copy(),
        object_position=np.array(sc.object.position, dtype=float) if sc.object.enabled else None,
    )
