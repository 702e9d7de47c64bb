"""Gymnasium environments of aeromanip (``pip install 'aeromanip[gym]'``): importing this module
registers ``aeromanip/Hover-v0`` and ``aeromanip/Grab-v0``.

::

    import gymnasium as gym
    import aeromanip.envs  # noqa: F401  (registers the ids)

    env = gym.make("aeromanip/Grab-v0", vehicle="quad-hook", action="rotor")
    venv = gym.make_vec("aeromanip/Hover-v0", num_envs=1024, vectorization_mode="vector_entry_point")

**Episode.** The scenario ``hover`` (take off from 0.25 m to (0, 0, 1) m over 5 s, hold, 10 s) or
``grab`` (the same, the arm reaches for the object from 9 s to 12 s, the gripper closes when the
end effector is within 3 cm of it from 12 s to 13 s, the load joins the plant, 20 s), as
``aeromanip run`` builds it on the chosen vehicle: sensor noise on, the paper's plant (1 kHz RK4,
rotor lag, thrust bounds). One :meth:`step` holds the action for one control period
(``control_rate``, default 100 Hz: 10 physics steps); an episode is 1000 (hover) or 2000 (grab)
steps. **Truncated** at the scenario's end; **terminated** when the loop reports divergence
(non-finite state, tilt beyond ``simulation.tilt_limit_deg`` = 80 deg, position beyond
``simulation.box``).

**Actions** (Box [-1, 1], float32). The arm always tracks the scenario's joint waypoints with the
built-in computed-torque law (so the grab's reach is the scenario's).

- ``action="attitude"`` (default), shape (4,): ``[f, roll, pitch, yaw]``; collective thrust
  ``f_tot = W (1 + f)`` N (W: the vehicle's weight with its arm, so 0 hovers and the range is
  0 to 2 W), desired attitude ``q_d^o`` from Z-Y-X angles roll = ``roll * tilt_max``, pitch =
  ``pitch * tilt_max`` (``control.position.tilt_max_deg``, 30 deg), yaw = ``yaw * pi`` rad,
  tracked by the built-in attitude law (``controller``, default backstepping, at 500 Hz with its
  command filters) and the allocation.
- ``action="rotor"``, shape (n_rotors,): rotor thrust commands ``f_i = f_min + (a_i + 1) / 2
  (f_max - f_min)`` N, straight to the rotors (first-order lag in the plant).

**Observation** (Box, float64), from the *measurement* (sensor noise as the built-in loops see
it), at the instant after the step: ``p - p_ref`` (3, m, world), ``v - v_ref`` (3, m/s),
``q = [eta, eps]`` (4, body to world), ``omega`` (3, rad/s, body), ``theta`` (n_joints, rad),
``theta_dot`` (n_joints, rad/s): 13 + 2 n_joints entries (17 on the paper's hexacopter). Grab
adds ``ee - object`` (3, m, world, from the measured pose), ``grasped`` (0 or 1) and
``t / duration``. ``p_ref, v_ref`` is the scenario's reference (the take-off ramp, then the hold).

**Reward** per step, on the true state at the end of the step (``kernels.py`` constants):
``1 - 0.5 min(e, 1 m) - 0.5 min(tilt, 0.5 rad) - 0.05 u``, with ``e`` the position error
|p - p_ref| in m (hover) or the end-effector distance to the object in m (grab), ``tilt`` the tilt
angle in rad, ``u`` the mean squared offset of the (clipped) action from the action that holds
hover (0 for the attitude action; the allocation's hover thrusts for the rotor action; at most
4); grab adds +10 once, at the step the gripper closes. The step that diverges gets -10 instead
(and ends the episode). The penalties saturate, so a step that stays alive earns between 0.05
and 1: ending an episode early never pays (with unbounded penalties an agent far from the
reference earns more by crashing at once, one cause of the first PPO runs flying away).

**Seeding.** ``reset(seed=s)`` seeds the env's ``np_random``; each reset draws the loop's noise
seed from it (``integers(0, 2**31 - 1)``), which keys the loop's counter-based noise streams,
so equal seeds give equal episodes bit for bit; ``reset()`` without a seed gives the next draw.

**Other arguments:** ``vehicle`` (a shipped vehicle's name or a vehicle file), ``controller``,
``control_rate`` (Hz, dividing 1 kHz), ``plant`` ("paper" or "full"), ``overrides``
(``key=value`` config strings as ``--set``), ``render_mode="rgb_array"`` (a matplotlib frame of
the vehicle, arm, object and reference). Bad arguments and actions raise one-line errors
(:class:`EnvError`, ``ConfigError``).

**Vector env** (:class:`AeromanipVectorEnv`, ``vectorization_mode="vector_entry_point"``): all
envs step in one compiled ``prange`` call; autoreset ``AutoresetMode.NEXT_STEP``; equal step for
step to N single envs seeded ``seed + i``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .env import AeromanipEnv
from .setup import EnvError
from .vector import AeromanipVectorEnv

__all__ = ["AeromanipEnv", "AeromanipVectorEnv", "EnvError", "ENV_IDS"]

ENV_IDS = {"aeromanip/Hover-v0": "hover", "aeromanip/Grab-v0": "grab"}

for _id, _task in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="aeromanip.envs.env:AeromanipEnv",
            vector_entry_point="aeromanip.envs.vector:AeromanipVectorEnv",
            kwargs={"task": _task},
        )
