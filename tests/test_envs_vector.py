"""The vector env: one compiled prange call equals N single envs step for step, autoreset included."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.vector import AutoresetMode, VectorEnv  # noqa: E402

import aeromanip.envs  # noqa: E402, F401  (registers the ids)
from aeromanip.envs import AeromanipEnv, AeromanipVectorEnv, EnvError  # noqa: E402


def _actions(n_steps: int, n_envs: int, dim: int) -> np.ndarray:
    """Small random actions; env 0 gets a flipping one from step 5 on (it terminates, autoresets)."""
    rng = np.random.default_rng(11)
    a = rng.uniform(-0.1, 0.1, size=(n_steps, n_envs, dim)).astype(np.float32)
    a[5:, 0] = np.array([1.0, -1.0, -1.0, 1.0], dtype=np.float32)[:dim]
    return a


@pytest.mark.parametrize("task,kwargs", [("hover", {"vehicle": "quad", "action": "rotor"}),
                                         ("grab", {"vehicle": "quad-hook", "action": "rotor"}),
                                         # a small box: the thrust of env 0 (2 W) takes it out, it terminates
                                         ("hover", {"action": "attitude", "overrides": ("simulation.box=0.6",)})])
def test_vector_env_equals_single_envs(task, kwargs):
    n, n_steps = 3, 80
    venv = AeromanipVectorEnv(n, task, **kwargs)
    singles = [AeromanipEnv(task, **kwargs) for _ in range(n)]
    acts = _actions(n_steps, n, venv.single_action_space.shape[0])
    obs_v, _ = venv.reset(seed=100)
    obs_s = np.array([e.reset(seed=100 + i)[0] for i, e in enumerate(singles)])
    assert np.array_equal(obs_v, obs_s)
    done = np.zeros(n, dtype=bool)
    n_done = 0
    for t in range(n_steps):
        ov, rv, tv, uv, _ = venv.step(acts[t])
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step resets env i, reward 0, no flags
                o, r, te, tr = e.reset()[0], 0.0, False, False
            else:
                o, r, te, tr, _ = e.step(acts[t, i])
            assert np.array_equal(ov[i], o), (t, i)
            assert rv[i] == r and tv[i] == te and uv[i] == tr, (t, i)
        done = tv | uv
        n_done += int(done.sum())
    assert n_done >= 1  # the autoreset was exercised


def test_same_step_autoreset_equals_single_envs():
    n, n_steps = 2, 60
    venv = AeromanipVectorEnv(n, "hover", vehicle="quad", action="rotor", autoreset_mode=AutoresetMode.SAME_STEP)
    singles = [AeromanipEnv("hover", vehicle="quad", action="rotor") for _ in range(n)]
    acts = _actions(n_steps, n, 4)
    venv.reset(seed=[3, 9])
    for i, e in enumerate(singles):
        e.reset(seed=[3, 9][i])
    n_done = 0
    for t in range(n_steps):
        ov, rv, tv, uv, info = venv.step(acts[t])
        for i, e in enumerate(singles):
            o, r, te, tr, _ = e.step(acts[t, i])
            assert rv[i] == r and tv[i] == te and uv[i] == tr, (t, i)
            if te or tr:  # the last observation in the infos, the new episode's first returned
                n_done += 1
                assert info["_final_obs"][i] and np.array_equal(info["final_obs"][i], o)
                o = e.reset()[0]
            assert np.array_equal(ov[i], o), (t, i)
    assert n_done >= 1


def test_make_vec_gives_the_compiled_vector_env():
    venv = gym.make_vec("aeromanip/Hover-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(venv, VectorEnv) and isinstance(venv.unwrapped, AeromanipVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=[5, 6, 7, 8])
    assert obs.shape == (4, 17) and venv.action_space.shape == (4, 4)
    single = AeromanipEnv("hover")
    assert np.array_equal(obs[2], single.reset(seed=7)[0])  # per-env seeds
    obs2, r, te, tr, info = venv.step(np.zeros((4, 4), dtype=np.float32))
    assert obs2.shape == (4, 17) and r.shape == (4,) and not te.any() and not tr.any()
    assert np.allclose(info["time"], 0.01)


def test_vector_env_bad_input():
    with pytest.raises(EnvError):
        AeromanipVectorEnv(0)
    venv = AeromanipVectorEnv(2)
    with pytest.raises(EnvError, match="reset"):
        venv.step(np.zeros((2, 4)))
    venv.reset(seed=0)
    with pytest.raises(EnvError, match="shape"):
        venv.step(np.zeros(4))
    with pytest.raises(EnvError, match="seeds"):
        venv.reset(seed=[1, 2, 3])
