"""The Gymnasium environments: Gymnasium's checker, the action mappings' physics, seeding,
termination and truncation, bad input, rendering (the vector env: test_envs_vector.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import aeromanip.envs  # noqa: E402, F401  (registers the ids)
from aeromanip.envs import AeromanipEnv, EnvError, kernels  # noqa: E402
from aeromanip.errors import ConfigError  # noqa: E402


@pytest.mark.parametrize(
    "env_id,kwargs",
    [("aeromanip/Hover-v0", {}), ("aeromanip/Grab-v0", {"action": "rotor", "vehicle": "quad-hook"})],
)
def test_check_env_passes(env_id, kwargs):
    env = gym.make(env_id, render_mode="rgb_array", **kwargs)
    check_env(env.unwrapped)
    env.close()


def test_spaces_follow_the_vehicle():
    paper = AeromanipEnv("hover")
    assert paper.observation_space.shape == (17,) and paper.action_space.shape == (4,)  # 2 joints
    hook = AeromanipEnv("grab", vehicle="quad-hook", action="rotor")
    assert hook.observation_space.shape == (13 + 2 + 5,) and hook.action_space.shape == (4,)
    quad = AeromanipEnv("hover", vehicle="quad")
    assert quad.observation_space.shape == (13,)


def _pitch(q):
    w, x, y, z = q
    return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))


def test_attitude_action_thrust_and_tilt():
    """a = 0 holds the weight: the vehicle stays near its start; f = 0.1 accelerates it up at
    about 0.1 g; pitch = 0.5 is tracked to 15 deg (half of tilt_max)."""
    env = AeromanipEnv("hover")
    env.reset(seed=0)
    for _ in range(50):  # 0.5 s
        env.step(np.zeros(4))
    x = env.state
    assert abs(x[2] - 0.25) < 0.01 and abs(x[5]) < 0.05
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.array([0.1, 0.0, 0.0, 0.0]))
    x = env.state
    # z = z0 + a t^2 / 2 with a = 0.1 g less drag and the rotors' lag: within 10 %
    assert 0.9 * 0.5 * 0.981 * 0.25 < x[2] - 0.25 < 1.05 * 0.5 * 0.981 * 0.25
    env.reset(seed=0)
    for _ in range(100):
        env.step(np.array([0.0, 0.0, 0.5, 0.0]))
    assert abs(math.degrees(_pitch(env.state[6:10])) - 15.0) < 0.5


def test_rotor_action_hover_thrusts_hold_the_vehicle():
    env = AeromanipEnv("hover", vehicle="quad", action="rotor")
    env.reset(seed=0)
    a_hover = env.unwrapped._a["est"][kernels.E_A_HOVER : kernels.E_A_HOVER + 4].copy()
    assert np.all(np.abs(a_hover) < 1.0)
    for _ in range(50):
        obs, r, *_ = env.step(a_hover)
    x = env.state
    assert abs(x[5]) < 0.02 and abs(x[2] - 0.25) < 0.01
    # the effort term is 0 at the hover action, so the reward is 1 - 0.5 |e| - 0.5 tilt
    assert 0.0 < r <= 1.0


def _tilt(q):
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2))))


def test_reward_is_its_formula_and_saturates():
    """The reward is 1 - 0.5 min(e, 1) - 0.5 min(tilt, 0.5) - 0.05 u on the true state at the end
    of the step (e against the reference there); full thrust (2 W, u = 1) climbs the vehicle more
    than 1 m past the reference, where the position term saturates and the step still earns > 0."""
    env = AeromanipEnv("hover")
    env.reset(seed=0)
    up = np.array([1.0, 0.0, 0.0, 0.0])
    seen_saturated = False
    for _ in range(150):  # 1.5 s
        _, r, terminated, _, _ = env.step(up)
        assert not terminated
        x = env.state
        ref = env._a["est"][kernels.E_REF : kernels.E_REF + 3]
        e = float(np.linalg.norm(x[0:3] - ref))
        expected = 1.0 - 0.5 * min(e, 1.0) - 0.5 * min(_tilt(x[6:10]), 0.5) - 0.05 * (1.0 / 4.0)
        assert r == pytest.approx(expected, abs=1e-12)
        assert r > 0.0
        seen_saturated |= e > 1.0
    assert seen_saturated


def test_seeding_reproduces_and_differs():
    env = AeromanipEnv("grab")
    rng = np.random.default_rng(7)
    acts = rng.uniform(-0.05, 0.05, size=(30, 4))

    def rollout(seed):
        out = [env.reset(seed=seed)[0]]
        out += [env.step(a)[0] for a in acts]
        return np.array(out)

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)  # another noise seed: other measurements
    # a reset without a seed continues the generator: a new noise seed
    env.reset(seed=3)
    first = env.reset()[0]
    assert not np.array_equal(first, a[0])


def test_divergence_terminates_with_the_crash_reward():
    env = AeromanipEnv("hover", vehicle="quad", action="rotor")
    env.reset(seed=0)
    roll = np.array([1.0, -1.0, -1.0, 1.0])  # thrust on one side only: the vehicle flips
    n = 0
    while n < 200:
        obs, r, terminated, truncated, info = env.step(roll)
        n += 1
        if terminated:
            break
    assert terminated and not truncated and n < 100
    assert r == kernels.CRASH and "tilt" in info["status"]
    assert np.all(np.isfinite(obs))
    with pytest.raises(EnvError, match="reset"):
        env.step(roll)


def test_truncates_at_the_scenario_end():
    env = AeromanipEnv("hover")
    env.reset(seed=0)
    n = 0
    while True:
        _, r, terminated, truncated, info = env.step(np.zeros(4))
        n += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and n == env.setup.max_steps == 1000
    assert info["time"] == pytest.approx(10.0)


def test_bad_input_is_one_line():
    with pytest.raises(ConfigError):
        AeromanipEnv("hover", vehicle="no-such-vehicle")
    for kw in ({"task": "land"}, {"action": "wrench"}, {"control_rate": 333.0}, {"plant": "mujoco"}):
        with pytest.raises(EnvError):
            AeromanipEnv(**({"task": "hover"} | kw))
    with pytest.raises(ConfigError):  # the quadrotor has no arm: the scenario refuses it
        AeromanipEnv("grab", vehicle="quad")
    env = AeromanipEnv("hover")
    env.reset(seed=0)
    for bad in (np.zeros(3), np.zeros((1, 4)), [0.0, np.nan, 0.0, 0.0], "up"):
        with pytest.raises(EnvError) as e:
            env.step(bad)
        assert "\n" not in str(e.value)


def test_render_draws_a_frame():
    env = AeromanipEnv("grab", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 1.0  # something drawn, not a blank canvas
    assert AeromanipEnv("hover").render() is None
