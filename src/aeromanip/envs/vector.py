"""N environments stepped together by one compiled, parallel call (``vector_entry_point``).

Row ``i`` of every stacked array is env ``i``, an :class:`~aeromanip.envs.env.AeromanipEnv` in
all but the Python object: the same compiled :func:`~aeromanip.envs.kernels.env_step` runs it,
its noise seed is drawn from its own ``np_random`` the way the single env draws it, so N vector
envs and N single envs seeded alike give the same observations, rewards and flags bit for bit.

Autoreset (``autoreset_mode``): ``AutoresetMode.NEXT_STEP`` (default, Gymnasium 1.x's default):
the step that ends env ``i`` returns its last observation; the next :meth:`step` resets env ``i``
instead of stepping it (its action is ignored) and returns the first observation of the new
episode with reward 0 and both flags False. ``AutoresetMode.SAME_STEP``: the step that ends env
``i`` resets it at once and returns the new episode's first observation, the last one in
``infos["final_obs"]`` (mask ``infos["_final_obs"]``), as Stable-Baselines3 expects.
Seeds: ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (as ``SyncVectorEnv``),
``reset(seed=[s_0, ...])`` with ``s_i``; an autoreset draws from the env's generator unseeded.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from aeromanip.sim import loop as S
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import METRICS

from . import kernels as K
from .env import SEED_HIGH, check_action, spaces_of
from .setup import EnvError, make_setup


class AeromanipVectorEnv(VectorEnv):
    """``num_envs`` copies of ``aeromanip/Hover-v0`` or ``aeromanip/Grab-v0`` (same arguments as
    :class:`~aeromanip.envs.env.AeromanipEnv`), stepped in one ``prange`` call."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        task: str = "hover",
        vehicle: str | Path | None = None,
        action: str = "attitude",
        controller: str | None = None,
        control_rate: float = 100.0,
        plant: str = "paper",
        overrides: Sequence[str] = (),
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    ) -> None:
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise EnvError(f"autoreset_mode = {autoreset_mode!r}: expected NextStep or SameStep") from None
        if mode == AutoresetMode.DISABLED:
            raise EnvError("autoreset_mode = Disabled: not supported (NextStep or SameStep)")
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        if not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise EnvError(f"num_envs = {num_envs!r}: expected a positive integer")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        self.setup = make_setup(task, vehicle, action, controller, control_rate, plant, overrides)
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.single_observation_space, self.single_action_space = spaces_of(self.setup)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n, s = self.num_envs, self.setup
        self._init = {k: np.ascontiguousarray(np.broadcast_to(v, (n,) + v.shape)) for k, v in s.rows.items()}
        self._a = {k: v.copy() for k, v in self._init.items()}
        self._metrics = METRICS.zeros(n)
        self._work = np.zeros((n, S.work_size(s.n_rot, s.nx)))
        kb = make_rk4_buffer(s.nx)
        self._kbuf = np.zeros((n,) + kb.shape)
        self._log = np.zeros((0, 1))
        self._obs = np.zeros((n, s.obs_dim))
        self._out = np.zeros((n, K.N_OUT))
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._needs_reset = np.ones(n, dtype=bool)
        self._active = np.zeros(n, dtype=bool)  # preallocated: the mask of envs the kernel steps
        self._all = np.ones(n, dtype=bool)  # the infos' "_key" masks: every env has every key
        self._all.flags.writeable = False
        self._begun = False
        self._renderer = None

    # ---- one env's reset ----
    def _reset_env(self, i: int, seed: int | None) -> None:
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        noise_seed = int(self._rngs[i].integers(0, SEED_HIGH))
        a = self._a
        for k, v in self._init.items():
            a[k][i] = v[i]
        a["sv"][i, S.SV_SEED] = noise_seed
        K.env_reset(a["x"][i], a["mpar"][i], a["sv"][i], a["ref_t"][i], a["ref_wp"][i], a["dist"][i], self._metrics[i],
                    self._work[i], a["est"][i], self._obs[i])

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every env; ``seed``: None, an int (env ``i`` gets ``seed + i``) or one per env."""
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise EnvError(f"reset: {len(seeds)} seeds for {n} envs")
        for i in range(n):
            self._reset_env(i, seeds[i])
        self._needs_reset[:] = False
        self._begun = True
        return self._obs.copy(), self._infos()

    def step(self, actions: Any):
        """Step every env one control period (the envs that ended last step are reset instead)."""
        if not self._begun:
            raise EnvError("step: call reset() first")
        A = check_action(actions, self.action_space.shape)
        done = np.flatnonzero(self._needs_reset)
        for i in done:
            self._reset_env(int(i), None)
        np.logical_not(self._needs_reset, out=self._active)
        a = self._a
        K.env_step_batch(
            self.setup.plant, A, self._active, a["x"], a["par"], a["mpar"], a["cpar"], a["cst"], a["sv"], a["ref_t"],
            a["ref_wp"], a["arm_t"], a["arm_wp"], a["dist"], self._log, self._metrics, self._work, self._kbuf, a["est"],
            self._obs, self._out,
        )
        self._out[done] = 0.0
        terminated = self._out[:, K.OUT_TERMINATED] != 0.0
        truncated = self._out[:, K.OUT_TRUNCATED] != 0.0
        ended = terminated | truncated
        rewards = self._out[:, K.OUT_REWARD].copy()
        infos = self._infos()
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            infos["final_obs"] = self._obs.copy()
            infos["_final_obs"] = ended
            infos["final_info"] = self._infos()
            infos["_final_info"] = ended
            for i in np.flatnonzero(ended):
                self._reset_env(int(i), None)
        else:
            self._needs_reset = ended
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _infos(self) -> dict[str, Any]:
        ones = self._all
        return {"time": self._a["est"][:, K.E_K] * self.setup.dt, "_time": ones,
                "grasped": self._metrics[:, S.M_GRASPED] != 0.0, "_grasped": ones,
                "status": self._metrics[:, S.M_STATUS].astype(np.int64), "_status": ones}

    @property
    def states(self) -> np.ndarray:
        """The true plant states, shape (num_envs, nx) (sim state layout, SI)."""
        return self._a["x"].copy()

    def render(self) -> np.ndarray | None:
        """A frame of env 0 (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        from .render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.setup)
        ref = self._a["est"][0, K.E_REF : K.E_REF + 3]
        return self._renderer.frame(self._a["x"][0], ref, bool(self._metrics[0, S.M_GRASPED]))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
