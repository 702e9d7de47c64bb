"""The single Gymnasium environment over the compiled env step (spaces and reward: envs/__init__.py)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from aeromanip.sim import loop as S
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import METRICS

from . import kernels as K
from .setup import EnvError, EnvSetup, make_setup

# seeds of the loop's counter-based noise streams are drawn from the env's np_random in [0, 2^31)
SEED_HIGH = 2**31 - 1


def spaces_of(setup: EnvSetup) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """(observation space, action space) of one env."""
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(setup.obs_dim,), dtype=np.float64)
    act = gym.spaces.Box(-1.0, 1.0, shape=(setup.act_dim,), dtype=np.float32)
    return obs, act


def check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The action as a contiguous float64 array of ``shape``, or EnvError (one line)."""
    try:
        a = np.ascontiguousarray(action, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise EnvError(f"action: not an array of numbers ({e})") from None
    if a.shape != shape:
        raise EnvError(f"action: shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise EnvError("action: non-finite entries (NaN or inf)")
    return a


class AeromanipEnv(gym.Env):
    """``aeromanip/Hover-v0`` and ``aeromanip/Grab-v0``: one closed loop stepped one control period
    per :meth:`step` (see :mod:`aeromanip.envs` for the spaces, the reward and the seeding).

    Arguments: ``task`` ("hover" or "grab"), ``vehicle`` (a shipped vehicle's name or a vehicle
    file; default the paper's hexacopter), ``action`` ("attitude": [f_tot, roll, pitch, yaw]; or
    "rotor": one thrust per rotor, both normalised to [-1, 1]), ``controller`` (the built-in
    attitude law that tracks an attitude action), ``control_rate`` (Hz, env steps per simulated
    second), ``plant`` ("paper" or "full"), ``overrides`` (``key=value`` config strings),
    ``render_mode`` (None or "rgb_array")."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        task: str = "hover",
        vehicle: str | Path | None = None,
        action: str = "attitude",
        controller: str | None = None,
        control_rate: float = 100.0,
        plant: str = "paper",
        overrides: Sequence[str] = (),
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        self.setup = make_setup(task, vehicle, action, controller, control_rate, plant, overrides)
        self.observation_space, self.action_space = spaces_of(self.setup)
        self.render_mode = render_mode
        self._a = {k: v.copy() for k, v in self.setup.rows.items()}
        self._metrics = METRICS.zeros()
        self._work = np.zeros(S.work_size(self.setup.n_rot, self.setup.nx))
        self._kbuf = make_rk4_buffer(self.setup.nx)
        self._log = np.zeros((0, 1))
        self._obs = np.zeros(self.setup.obs_dim)
        self._out = np.zeros(K.N_OUT)
        self._live = False
        self._renderer = None

    # ---- the episode ----
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode at the scenario's initial state; the loop's noise seed is drawn from
        ``np_random`` (seeded by ``seed``), so ``reset(seed=s)`` gives the same episode."""
        super().reset(seed=seed)
        noise_seed = int(self.np_random.integers(0, SEED_HIGH))
        a = self._a
        for k, v in self.setup.rows.items():
            a[k][...] = v
        a["sv"][S.SV_SEED] = noise_seed
        K.env_reset(a["x"], a["mpar"], a["sv"], a["ref_t"], a["ref_wp"], a["dist"], self._metrics, self._work,
                    a["est"], self._obs)
        self._live = True
        return self._obs.copy(), self._info()

    def step(self, action: Any):
        """Hold ``action`` for one control period; returns (obs, reward, terminated, truncated, info)."""
        if not self._live:
            raise EnvError("step: the episode has ended or not begun; call reset() first")
        act = check_action(action, self.action_space.shape)
        a = self._a
        K.env_step(
            self.setup.plant, act, a["x"], a["par"], a["mpar"], a["cpar"], a["cst"], a["sv"], a["ref_t"], a["ref_wp"],
            a["arm_t"], a["arm_wp"], a["dist"], self._log, self._metrics, self._work, self._kbuf, a["est"], self._obs,
            self._out,
        )
        terminated = bool(self._out[K.OUT_TERMINATED])
        truncated = bool(self._out[K.OUT_TRUNCATED])
        self._live = not (terminated or truncated)
        return self._obs.copy(), float(self._out[K.OUT_REWARD]), terminated, truncated, self._info()

    def _info(self) -> dict[str, Any]:
        status = int(self._metrics[S.M_STATUS])
        return {"time": float(self._a["est"][K.E_K]) * self.setup.dt, "grasped": bool(self._metrics[S.M_GRASPED]),
                "status": S.STATUS_TEXT[status]}

    # ---- views ----
    @property
    def state(self) -> np.ndarray:
        """The true plant state (sim layout: p, v, q, omega, theta, theta_dot, rotor thrusts; SI)."""
        return self._a["x"].copy()

    def render(self) -> np.ndarray | None:
        """An RGB frame (H, W, 3) uint8 of the vehicle, the arm and the object ("rgb_array")."""
        if self.render_mode is None:
            return None
        from .render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.setup)
        ref = self._a["est"][K.E_REF : K.E_REF + 3]
        return self._renderer.frame(self._a["x"], ref, bool(self._metrics[S.M_GRASPED]))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
