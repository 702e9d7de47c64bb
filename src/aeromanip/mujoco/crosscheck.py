"""Cross-validation of our plants against MuJoCo: sampled states, open-loop runs, error measures.

Used by ``tests/test_mujoco_crosscheck.py`` and ``bench/bench_mujoco.py``; the functions return
numbers, the tests decide what is acceptable.

* :func:`random_state` draws a state covering the whole state space the plants accept (any
  attitude, fast rates, any joint angles, thrusts within bounds).
* :func:`open_loop_run` integrates MuJoCo's RK4 (:class:`MujocoPlant.step`) and our RK4
  (``rk4_step``) side by side from the same initial state with the same inputs, held over each
  step (zero-order hold on a fixed grid, so that runs at different ``dt`` integrate the same ODE).
* :func:`state_difference` measures the gap between two states per quantity (the attitude as the
  rotation angle between the quaternions).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from aeromanip.model import layout as L
from aeromanip.model.chain import CHAIN_HEAD, CHAIN_STRIDE, CJ_TAU
from aeromanip.model.paper_plant import N_DIST
from aeromanip.model.params import arm_mass_of, chain_of, euler_to_quat
from aeromanip.quat import quat_conj, quat_mul
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step

# the cross-check runs the paper's two-joint arm (its MJCF model): state offsets for two joints
_NJ = 2
_X_THD = L.x_thd(_NJ)
_X_F = L.x_rotor(_NJ)


def _torque_limits(par: np.ndarray) -> np.ndarray:
    """|tau_k| bounds of the two joints (N m), from the packed chain in ``par``."""
    chain = chain_of(par)
    return np.array([chain[CHAIN_HEAD + k * CHAIN_STRIDE + CJ_TAU] for k in range(_NJ)])

Inputs = Callable[[float], tuple[np.ndarray, np.ndarray]]

QUANTITIES = ("p", "v", "att", "w", "th", "thd", "f")


def random_state(rng: np.random.Generator, par: np.ndarray) -> np.ndarray:
    """A state drawn over the plants' domain: position within 5 m, velocity up to ~5 m/s, a
    uniformly random attitude, body rates up to ~4 rad/s, joint angles anywhere, joint rates up
    to ~10 rad/s, rotor thrusts uniform within the bounds."""
    n = int(par[L.P_N_ROT])
    x = np.zeros(L.state_size(n, _NJ))
    x[L.X_P : L.X_P + 3] = rng.uniform(-5.0, 5.0, 3)
    x[L.X_V : L.X_V + 3] = rng.normal(0.0, 2.0, 3)
    q = rng.normal(size=4)
    x[L.X_Q : L.X_Q + 4] = q / np.linalg.norm(q)
    x[L.X_W : L.X_W + 3] = rng.normal(0.0, 2.0, 3)
    x[L.X_TH : L.X_TH + 2] = rng.uniform(-np.pi, np.pi, 2)
    x[_X_THD : _X_THD + 2] = rng.normal(0.0, 5.0, 2)
    x[_X_F : _X_F + n] = rng.uniform(par[L.P_F_MIN], par[L.P_F_MAX], n)
    return x


def random_inputs(rng: np.random.Generator, par: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thrust commands (within and beyond the bounds), joint torques (within and beyond the
    limits: saturation is part of the plant) and a disturbance (force, torque, wind)."""
    n = int(par[L.P_N_ROT])
    f = rng.uniform(par[L.P_F_MIN] - 1.0, par[L.P_F_MAX] + 1.0, n)
    lim = _torque_limits(par)
    tau = rng.uniform(-1.2, 1.2, 2) * lim
    dist = np.concatenate([rng.normal(0.0, 1.0, 3), rng.normal(0.0, 0.2, 3), rng.normal(0.0, 2.0, 3)])
    return f, tau, dist


def block_errors(dx_a: np.ndarray, dx_b: np.ndarray) -> dict[str, float]:
    """Largest difference of two state derivatives per block, relative to the block's size
    (``max |a - b| / max(|b|, 1)``; the floor of 1 in SI units keeps a near-zero block from
    turning round-off into a large ratio)."""
    blocks = {
        "v_dot": slice(L.X_V, L.X_V + 3),
        "omega_dot": slice(L.X_W, L.X_W + 3),
        "theta_ddot": slice(_X_THD, _X_THD + 2),
        "f_dot": slice(_X_F, dx_b.size),
    }
    out = {}
    for name, s in blocks.items():
        scale = max(float(np.max(np.abs(dx_b[s]))) if dx_b[s].size else 0.0, 1.0)
        out[name] = float(np.max(np.abs(dx_a[s] - dx_b[s]), initial=0.0)) / scale
    return out


def attitude_angle(qa, qb) -> float:
    """Rotation angle (rad) between two unit quaternions."""
    dq = quat_mul(quat_conj(np.asarray(qa)), np.asarray(qb))
    return 2.0 * float(np.arcsin(min(1.0, float(np.linalg.norm(dq[1:])))))


def state_difference(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Per-quantity gap between two states: position (m), velocity (m/s), attitude (rad),
    body rate (rad/s), joint angles (rad), joint rates (rad/s), thrusts (N); norms."""
    return {
        "p": float(np.linalg.norm(a[L.X_P : L.X_P + 3] - b[L.X_P : L.X_P + 3])),
        "v": float(np.linalg.norm(a[L.X_V : L.X_V + 3] - b[L.X_V : L.X_V + 3])),
        "att": attitude_angle(a[L.X_Q : L.X_Q + 4], b[L.X_Q : L.X_Q + 4]),
        "w": float(np.linalg.norm(a[L.X_W : L.X_W + 3] - b[L.X_W : L.X_W + 3])),
        "th": float(np.max(np.abs(a[L.X_TH : L.X_TH + 2] - b[L.X_TH : L.X_TH + 2]))),
        "thd": float(np.max(np.abs(a[_X_THD : _X_THD + 2] - b[_X_THD : _X_THD + 2]))),
        "f": float(np.max(np.abs(a[_X_F :] - b[_X_F :]), initial=0.0)),
    }


def tumbling_initial_state(par: np.ndarray) -> np.ndarray:
    """The open-loop runs' start: 1 m up, moving, tilted (roll 20, pitch -15, yaw 30 deg),
    rotating, the arm swinging; thrusts at the collective hover value."""
    n = int(par[L.P_N_ROT])
    x = np.zeros(L.state_size(n, _NJ))
    x[L.X_P : L.X_P + 3] = (0.0, 0.0, 1.0)
    x[L.X_V : L.X_V + 3] = (0.5, -0.3, 0.2)
    x[L.X_Q : L.X_Q + 4] = euler_to_quat(np.radians(20.0), np.radians(-15.0), np.radians(30.0))
    x[L.X_W : L.X_W + 3] = (0.5, -0.8, 0.3)
    x[L.X_TH : L.X_TH + 2] = (-1.2, 0.5)
    x[_X_THD : _X_THD + 2] = (2.0, -3.0)
    x[_X_F : _X_F + n] = hover_collective(par)
    return x


def hover_collective(par: np.ndarray) -> float:
    """Per-rotor thrust that holds the whole vehicle's weight, N."""
    m_tot = par[L.P_M_HEXA] + arm_mass_of(par)  # links plus the carried load
    return m_tot * par[L.P_G] / par[L.P_N_ROT]


def fast_arm_inputs(par: np.ndarray, hold: float = 0.004) -> Inputs:
    """Open-loop inputs of the trajectory checks, sampled on a ``hold`` grid (zero-order hold):

    * joint 1: ``0.95 tau_max sin(2 pi 6 t)`` (joint accelerations ~50 rad/s^2, the relative-
      momentum torque on the body ~4 N m), joint 2: ``0.3 tau_max sin(2 pi 6.5 t + 0.4)``. With
      the body falling and tumbling, link 1 swings over ~120 deg and the light link 2 turns over
      at up to ~45 rad/s within 3 s: fast, chaotic, yet RK4 at 1-2 ms is in its asymptotic range.
      Larger joint-2 torques or forcing near the arm's pendulum frequencies (~1-3 Hz) whip link 2
      past 100 rad/s, where 2 ms steps no longer are;
    * rotors: the collective hover thrust +-5 % at 0.9 Hz plus +-0.3 N per rotor at 1.3 Hz with
      rotor-dependent phases (roll, pitch and yaw torques that vary)."""
    n = int(par[L.P_N_ROT])
    f_h = hover_collective(par)
    lim = _torque_limits(par).copy()
    phase = np.arange(n, dtype=float)

    def inputs(t: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.floor(t / hold + 1e-9) * hold
        f = f_h * (1.0 + 0.05 * np.sin(2 * np.pi * 0.9 * t)) + 0.3 * np.sin(2 * np.pi * 1.3 * t + phase)
        tau = np.array([0.95 * lim[0] * np.sin(2 * np.pi * 6.0 * t), 0.3 * lim[1] * np.sin(2 * np.pi * 6.5 * t + 0.4)])
        return f, tau

    return inputs


def constant_dist() -> np.ndarray:
    """The open-loop runs' disturbance: a small force and torque and a steady wind."""
    d = np.zeros(N_DIST)
    d[:] = (0.3, -0.2, 0.1, 0.05, -0.02, 0.01, 1.0, 0.5, 0.0)
    return d


def open_loop_run(
    mj_plant,
    plant_id: int | None,
    x0: np.ndarray,
    inputs: Inputs,
    dist: np.ndarray,
    duration: float,
    every: int = 1,
) -> tuple[np.ndarray, np.ndarray | None]:
    """MuJoCo (``mj_plant``, stepped at its model's ``dt``) and our RK4 of ``plant_id`` (or
    ``None`` to skip it) from ``x0`` under the same inputs; returns the two state trajectories
    sampled every ``every`` steps (rows: time), the final state last."""
    dt = mj_plant.dt
    n_steps = int(round(duration / dt))
    par = mj_plant.par
    mj_plant.set_state(x0)
    x = x0.copy()
    kbuf = make_rk4_buffer(x.size)
    rows = list(range(0, n_steps, every)) + [n_steps]
    traj_mj = np.empty((len(rows), x0.size))
    traj_us = np.empty((len(rows), x0.size)) if plant_id is not None else None
    r = 0
    for k in range(n_steps + 1):
        if r < len(rows) and rows[r] == k:
            mj_plant.get_state(traj_mj[r])
            if traj_us is not None:
                traj_us[r] = x
            r += 1
        if k == n_steps:
            break
        f, tau = inputs(k * dt)
        mj_plant.step(f, tau, dist)
        if plant_id is not None:
            rk4_step(plant_id, x, f, tau, dist, par, dt, kbuf)
    return traj_mj, traj_us


def our_run(plant_id: int, par: np.ndarray, x0: np.ndarray, inputs: Inputs, dist, dt: float, duration: float, every=1):
    """Our RK4 of ``plant_id`` alone (as :func:`open_loop_run`), for references and comparisons."""
    n_steps = int(round(duration / dt))
    x = x0.copy()
    kbuf = make_rk4_buffer(x.size)
    rows = list(range(0, n_steps, every)) + [n_steps]
    traj = np.empty((len(rows), x0.size))
    r = 0
    for k in range(n_steps + 1):
        if r < len(rows) and rows[r] == k:
            traj[r] = x
            r += 1
        if k == n_steps:
            break
        f, tau = inputs(k * dt)
        rk4_step(plant_id, x, f, tau, dist, par, dt, kbuf)
    return traj


def max_difference(ta: np.ndarray, tb: np.ndarray) -> dict[str, float]:
    """Largest :func:`state_difference` over two trajectories sampled at the same times."""
    out = dict.fromkeys(QUANTITIES, 0.0)
    for a, b in zip(ta, tb, strict=True):
        for k, v in state_difference(a, b).items():
            out[k] = max(out[k], v)
    return out


def rk4_step_python(deriv: Callable[[np.ndarray], np.ndarray], x: np.ndarray, dt: float) -> None:
    """Classical RK4 on the state vector in place (as ``sim/integrator.rk4_step``: quaternion
    renormalised after the step) with any derivative function ``deriv(x) -> dx``. With the same
    scheme around MuJoCo's and our derivative, a difference along a trajectory is a difference
    of the models alone."""
    k1 = deriv(x)
    k2 = deriv(x + 0.5 * dt * k1)
    k3 = deriv(x + 0.5 * dt * k2)
    k4 = deriv(x + dt * k3)
    x += dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
    x[L.X_Q : L.X_Q + 4] /= np.linalg.norm(x[L.X_Q : L.X_Q + 4])


def normalized_derivative(derivative, x, f, tau, dist, par) -> np.ndarray:
    """``derivative`` (a compiled plant derivative with scratch, e.g. ``full_derivative``) at ``x``
    with its quaternion normalised, and ``q_dot = 1/2 Q(q) omega`` of the quaternion as given.

    MuJoCo normalises the free joint's quaternion before its kinematics; our plants use the
    quaternion as stored, which differs off the unit sphere (inside an RK4 step). This wrapper
    gives our plant MuJoCo's reading, so that the two derivatives agree at every RK4 stage."""
    from aeromanip.model.full_plant import WS_FULL
    from aeromanip.quat import quat_derivative

    xn = x.copy()
    xn[L.X_Q : L.X_Q + 4] /= np.linalg.norm(x[L.X_Q : L.X_Q + 4])
    dx = np.zeros_like(x)
    derivative(xn, f, tau, dist, par, dx, np.zeros(WS_FULL))
    dx[L.X_Q : L.X_Q + 4] = quat_derivative(x[L.X_Q : L.X_Q + 4], x[L.X_W : L.X_W + 3])
    return dx
