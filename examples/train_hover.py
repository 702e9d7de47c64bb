"""Train a PPO hover policy on ``aeromanip/Hover-v0`` with Stable-Baselines3 (not run in CI).

Needs the ``train`` extra (``pip install 'aeromanip[train]'``: stable-baselines3 and torch; the
CPU build of torch is enough). The agent flies the paper's hexacopter with the attitude-level
action (collective thrust and desired roll, pitch, yaw, tracked by the built-in backstepping law;
the arm holds its stowed pose) through the take-off ramp and the hold at (0, 0, 1) m.

The compiled vector env steps all envs in one call; its ``SAME_STEP`` autoreset is what SB3
expects, so the adapter below only reshapes the infos (and adds SB3's ``episode`` entries, so
``ep_rew_mean`` is logged). Training: observations and rewards normalised by ``VecNormalize``,
``simulation.box`` = 2 m (``--box``: flying away ends the episode at once with the crash reward,
which the env's saturating penalties make worse than any alive step), 256 envs at 50 Hz, PPO
with 64-step rollouts, 4096-sample minibatches, 10 epochs, and a wall-clock budget
(``--max-minutes``). At the end it evaluates the deterministic policy on a fresh seed in the
default env (box 100 m) and prints the hover error over the hold (5-10 s) next to the action
that only holds the weight level (a = 0), as JSON on the last line.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python examples/train_hover.py [--seed 0] [--max-minutes 3]

Measured (2026-12-22, the project's 2-core machine with the test suite running on its other
core, load about 2; torch 2.14.1 CPU, SB3 2.9.2, one thread each for torch and numba): in 3 min
of training PPO got 2.68-2.80 M timesteps (14.9-15.6 k env-steps/s) and **learns to hover**. On a
fresh seed the deterministic policy holds (0, 0, 1) m with an RMS position error over 5-10 s of
3.7 / 6.0 / 8.6 mm for training seeds 0 / 1 / 2 (max 7.4 / 9.7 / 11.3 mm, tilt under 1.3 deg,
return 496), against 0.750 m for the zero action (which holds the weight level at the start
height, 0.75 m below the hover point; return 359). Seed 0's mean episode return passed 450 at
0.85 M timesteps and 480 at 1.77 M (500 is the most an episode can earn). The env's kernel
compiles once before the clock starts (about 2.5 min in a fresh cache). Earlier runs did not
learn: the 2026-12-18 one with these settings was starved of CPU (86,528 timesteps in 17 min at
``nice -n 15`` on a machine at load 8-12); the 2026-12-15 one, 1 M timesteps in 23 min with
unbounded reward penalties, no normalisation and a 100 m box, drifted away.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from aeromanip.envs import AeromanipEnv, AeromanipVectorEnv


class SB3VecEnv(VecEnv):
    """Stable-Baselines3's VecEnv interface over :class:`AeromanipVectorEnv` (SAME_STEP autoreset)."""

    def __init__(self, venv: AeromanipVectorEnv, seed: int = 0) -> None:
        self.venv = venv
        self._seed = seed
        self._actions: np.ndarray | None = None
        self._ret = np.zeros(venv.num_envs)  # the running episodes' returns and lengths
        self._len = np.zeros(venv.num_envs, dtype=np.int64)
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self) -> np.ndarray:
        obs, _ = self.venv.reset(seed=self._seed)
        self._ret[:], self._len[:] = 0.0, 0
        self._seed += self.num_envs  # the next reset() draws other episodes
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.clip(actions, -1.0, 1.0)

    def step_wait(self):
        obs, rew, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        self._ret += rew
        self._len += 1
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            infos[i]["episode"] = {"r": float(self._ret[i]), "l": int(self._len[i])}  # SB3's ep_rew_mean
            self._ret[i], self._len[i] = 0.0, 0
        return obs, rew.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.venv, attr_name)] * self.num_envs

    def set_attr(self, attr_name, value, indices=None):
        raise NotImplementedError

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise NotImplementedError

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs

    def seed(self, seed=None):
        self._seed = 0 if seed is None else seed
        return [self._seed + i for i in range(self.num_envs)]


class WallClockLimit(BaseCallback):
    """Stop training after ``seconds`` of wall time (the machine is shared: a fixed budget)."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = seconds
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        return time.perf_counter() - self.t0 < self.seconds


def hover_error(policy, seed: int, control_rate: float) -> dict:
    """RMS and max position error (m) over the hold, 5 s to the end, of one episode of the default
    env (``simulation.box`` 100 m, so drifting away shows as error rather than an early end); tilt
    in deg."""
    env = AeromanipEnv("hover", control_rate=control_rate)
    obs, _ = env.reset(seed=seed)
    errs, tilts, t, ret = [], [], 0.0, 0.0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        ret += r
        t = info["time"]
        x = env.state
        if t >= 5.0:
            errs.append(np.linalg.norm(x[0:3] - np.array([0.0, 0.0, 1.0])))
            tilts.append(np.degrees(2 * np.arcsin(min(1.0, np.hypot(x[7], x[8])))))
        if term or trunc:
            break
    e = np.array(errs) if errs else np.array([np.inf])
    return {"terminated": bool(term), "time": t, "return": ret, "rms_error_m": float(np.sqrt(np.mean(e**2))),
            "max_error_m": float(e.max()), "max_tilt_deg": float(max(tilts) if tilts else np.nan)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=5_000_000, help="upper bound (see --max-minutes)")
    ap.add_argument("--max-minutes", type=float, default=3.0, help="training wall-time budget")
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--control-rate", type=float, default=50.0, help="Hz (50: 500 steps per 10 s episode)")
    ap.add_argument("--box", type=float, default=2.0,
                    help="m: simulation.box while training (|p| per axis; beyond it the episode ends)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default=None, help="where to save the policy (zip; VecNormalize's stats beside it)")
    args = ap.parse_args()

    venv = AeromanipVectorEnv(args.num_envs, "hover", control_rate=args.control_rate,
                              overrides=(f"simulation.box={args.box}",), autoreset_mode=AutoresetMode.SAME_STEP)
    # compile (or load) the env's kernel before the wall-clock budget starts; learn() resets anyway
    venv.reset(seed=args.seed)
    venv.step(np.zeros((args.num_envs, *venv.single_action_space.shape), dtype=np.float32))
    # observations span metres, radians and rad/s and returns are ~0.05-1 per step: normalise both
    env = VecNormalize(SB3VecEnv(venv, args.seed), norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=0.99)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=4096, n_epochs=10, gamma=0.99, gae_lambda=0.95,
                learning_rate=3e-4, ent_coef=0.0, clip_range=0.2, max_grad_norm=0.5,
                policy_kwargs={"net_arch": [64, 64], "log_std_init": -0.5}, seed=args.seed, verbose=1)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps, callback=WallClockLimit(60.0 * args.max_minutes))
    wall = time.perf_counter() - t0
    if args.save:
        model.save(args.save)
        env.save(args.save + ".vecnormalize.pkl")
    env.training = False  # evaluation: frozen statistics

    def learned_policy(o: np.ndarray) -> np.ndarray:
        return model.predict(env.normalize_obs(o[None, :]), deterministic=True)[0][0]

    learned = hover_error(learned_policy, 12345, args.control_rate)
    level = hover_error(lambda o: np.zeros(4, dtype=np.float32), 12345, args.control_rate)
    print(json.dumps({"timesteps": int(model.num_timesteps), "num_envs": args.num_envs,
                      "train_wall_s": round(wall, 1), "env_steps_per_s": round(model.num_timesteps / wall),
                      "learned": learned, "zero_action": level}))


if __name__ == "__main__":
    main()
