"""Cross-validation of our plants against MuJoCo: sampled states, open-loop runs, error measures.

Used by ``tests/test_mujoco_crosscheck.py`` and ``bench/bench_mujoco.py``; the functions return
numbers, the tests decide what is acceptable.

Any vehicle: the joint count is read from the parameter vector (``n_joints_of(par)``) where a
function has one, and given as ``nj`` where it compares bare state vectors.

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
from aeromanip.model.params import arm_mass_of, chain_of, euler_to_quat, n_joints_of
from aeromanip.quat import quat_conj, quat_mul
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step

# the open-loop start's joint angles (rad) and rates (rad/s), joint k taking entry k: the first
# two are the paper arm's (link 1 hanging 69 deg below horizontal, link 2 bent back), the others
# a spread of poses and rates of the same size
TUMBLE_THETA = (-1.2, 0.5, 0.8, -0.6, 0.4, -0.3, 0.2, -0.1)
TUMBLE_THETA_RATE = (2.0, -3.0, 1.5, -1.0, 2.0, -2.0, 1.0, -1.0)
# the paper arm's open-loop torques: fraction of the limit, frequency (Hz), phase (rad) per joint
PAPER_ARM_FORCING = ((0.95, 6.0, 0.0), (0.3, 6.5, 0.4))
ARM_ACCEL = 50.0  # rad/s^2, any other arm: each joint's forcing amplitude over its inertia


def torque_limits(par: np.ndarray) -> np.ndarray:
    """|tau_k| bounds of the arm's joints (N m), from the packed chain in ``par``."""
    chain = chain_of(par)
    return np.array([chain[CHAIN_HEAD + k * CHAIN_STRIDE + CJ_TAU] for k in range(n_joints_of(par))])


def _offsets(nj: int) -> tuple[int, int]:
    return L.x_thd(nj), L.x_rotor(nj)

Inputs = Callable[[float], tuple[np.ndarray, np.ndarray]]

QUANTITIES = ("p", "v", "att", "w", "th", "thd", "f")


def random_state(rng: np.random.Generator, par: np.ndarray) -> np.ndarray:
    """A state drawn over the plants' domain: position within 5 m, velocity up to ~5 m/s, a
    uniformly random attitude, body rates up to ~4 rad/s, joint angles anywhere, joint rates up
    to ~10 rad/s, rotor thrusts uniform within the bounds."""
    n = int(par[L.P_N_ROT])
    nj = n_joints_of(par)
    x_thd, x_f = _offsets(nj)
    x = np.zeros(L.state_size(n, nj))
    x[L.X_P : L.X_P + 3] = rng.uniform(-5.0, 5.0, 3)
    x[L.X_V : L.X_V + 3] = rng.normal(0.0, 2.0, 3)
    q = rng.normal(size=4)
    x[L.X_Q : L.X_Q + 4] = q / np.linalg.norm(q)
    x[L.X_W : L.X_W + 3] = rng.normal(0.0, 2.0, 3)
    x[L.X_TH : L.X_TH + nj] = rng.uniform(-np.pi, np.pi, nj)
    x[x_thd : x_thd + nj] = rng.normal(0.0, 5.0, nj)
    x[x_f : x_f + n] = rng.uniform(par[L.P_F_MIN], par[L.P_F_MAX], n)
    return x


def random_inputs(rng: np.random.Generator, par: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thrust commands (within and beyond the bounds), joint torques (within and beyond the
    limits: saturation is part of the plant) and a disturbance (force, torque, wind)."""
    n = int(par[L.P_N_ROT])
    f = rng.uniform(par[L.P_F_MIN] - 1.0, par[L.P_F_MAX] + 1.0, n)
    lim = torque_limits(par)
    tau = rng.uniform(-1.2, 1.2, lim.size) * lim
    dist = np.concatenate([rng.normal(0.0, 1.0, 3), rng.normal(0.0, 0.2, 3), rng.normal(0.0, 2.0, 3)])
    return f, tau, dist


def block_errors(dx_a: np.ndarray, dx_b: np.ndarray, nj: int) -> dict[str, float]:
    """Largest difference of two state derivatives of a vehicle with ``nj`` joints per block,
    relative to the block's size (``max |a - b| / max(|b|, 1)``; the floor of 1 in SI units keeps
    a near-zero block from turning round-off into a large ratio)."""
    x_thd, x_f = _offsets(nj)
    blocks = {
        "v_dot": slice(L.X_V, L.X_V + 3),
        "omega_dot": slice(L.X_W, L.X_W + 3),
        "theta_ddot": slice(x_thd, x_thd + nj),
        "f_dot": slice(x_f, dx_b.size),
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


def state_difference(a: np.ndarray, b: np.ndarray, nj: int) -> dict[str, float]:
    """Per-quantity gap between two states of a vehicle with ``nj`` joints: position (m),
    velocity (m/s), attitude (rad), body rate (rad/s), joint angles (rad), joint rates (rad/s),
    thrusts (N); norms, largest joint or rotor (0 for a vehicle without an arm)."""
    x_thd, x_f = _offsets(nj)
    return {
        "p": float(np.linalg.norm(a[L.X_P : L.X_P + 3] - b[L.X_P : L.X_P + 3])),
        "v": float(np.linalg.norm(a[L.X_V : L.X_V + 3] - b[L.X_V : L.X_V + 3])),
        "att": attitude_angle(a[L.X_Q : L.X_Q + 4], b[L.X_Q : L.X_Q + 4]),
        "w": float(np.linalg.norm(a[L.X_W : L.X_W + 3] - b[L.X_W : L.X_W + 3])),
        "th": float(np.max(np.abs(a[L.X_TH : L.X_TH + nj] - b[L.X_TH : L.X_TH + nj]), initial=0.0)),
        "thd": float(np.max(np.abs(a[x_thd : x_thd + nj] - b[x_thd : x_thd + nj]), initial=0.0)),
        "f": float(np.max(np.abs(a[x_f:] - b[x_f:]), initial=0.0)),
    }


def tumbling_initial_state(par: np.ndarray) -> np.ndarray:
    """The open-loop runs' start: 1 m up, moving, tilted (roll 20, pitch -15, yaw 30 deg),
    rotating, the arm swinging (joint k at ``TUMBLE_THETA[k]`` turning at
    ``TUMBLE_THETA_RATE[k]``); thrusts at the collective hover value."""
    n = int(par[L.P_N_ROT])
    nj = n_joints_of(par)
    x_thd, x_f = _offsets(nj)
    x = np.zeros(L.state_size(n, nj))
    x[L.X_P : L.X_P + 3] = (0.0, 0.0, 1.0)
    x[L.X_V : L.X_V + 3] = (0.5, -0.3, 0.2)
    x[L.X_Q : L.X_Q + 4] = euler_to_quat(np.radians(20.0), np.radians(-15.0), np.radians(30.0))
    x[L.X_W : L.X_W + 3] = (0.5, -0.8, 0.3)
    x[L.X_TH : L.X_TH + nj] = TUMBLE_THETA[:nj]
    x[x_thd : x_thd + nj] = TUMBLE_THETA_RATE[:nj]
    x[x_f : x_f + n] = hover_collective(par)
    return x


def hover_collective(par: np.ndarray) -> float:
    """Per-rotor thrust that holds the whole vehicle's weight, N."""
    m_tot = par[L.P_M_HEXA] + arm_mass_of(par)  # links plus the carried load
    return m_tot * par[L.P_G] / par[L.P_N_ROT]


def arm_forcing(par: np.ndarray, accel: float = ARM_ACCEL) -> tuple[tuple[float, float, float], ...]:
    """The open-loop joint torques of :func:`fast_arm_inputs` per joint: ``(fraction of the
    torque limit, frequency in Hz, phase in rad)``.

    A two-joint arm (the paper's) keeps ``PAPER_ARM_FORCING``. Any other arm: joint k (from 0)
    at ``6 + 0.5 k`` Hz with phase ``0.4 k``, above the arms' pendulum frequencies (~1-3 Hz),
    with amplitude ``accel * M_kk`` (``M`` the fixed-base mass matrix at the open-loop start, load
    included), at most 95 % of the limit: every joint is driven to about the same angular
    acceleration ``accel`` (rad/s^2) whatever its inertia. (A fraction of the torque limit instead
    whips the light wrist of ``octo-6dof``, whose servos are strong for their links, past
    500 rad/s, where no 2 ms step integrates anything.)"""
    from aeromanip.model.chain import KIN_SIZE, chain_fk, chain_mass_matrix

    nj = n_joints_of(par)
    if nj == 2:
        return PAPER_ARM_FORCING
    lim = torque_limits(par)
    kin = np.zeros(KIN_SIZE)
    chain_fk(chain_of(par), np.array(TUMBLE_THETA[:nj]), float(par[L.P_M_LOAD]), kin)
    M = np.zeros(max(1, nj * nj))
    chain_mass_matrix(kin, M)
    diag = M[: nj * nj].reshape(nj, nj).diagonal() if nj else np.zeros(0)
    return tuple(
        (min(accel * float(diag[k]) / float(lim[k]), 0.95), 6.0 + 0.5 * k, 0.4 * k) for k in range(nj)
    )


def fast_arm_inputs(par: np.ndarray, hold: float = 0.004, forcing=None) -> Inputs:
    """Open-loop inputs of the trajectory checks, sampled on a ``hold`` grid (zero-order hold):

    * joints: ``a_k tau_max,k sin(2 pi f_k t + phi_k)`` with ``(a_k, f_k, phi_k)`` from
      ``forcing`` (default :func:`arm_forcing`). For the paper arm, joint 1 at 95 % of its limit
      at 6 Hz (joint accelerations ~50 rad/s^2, the relative-momentum torque on the body ~4 N m),
      joint 2 at 30 % at 6.5 Hz: with the body falling and tumbling, link 1 swings over ~120 deg
      and the light link 2 turns over at up to ~45 rad/s within 3 s: fast, chaotic, yet RK4 at
      1-2 ms is in its asymptotic range. Larger joint-2 torques or forcing near the arm's
      pendulum frequencies (~1-3 Hz) whip link 2 past 100 rad/s, where 2 ms steps no longer are;
    * rotors: the collective hover thrust +-5 % at 0.9 Hz plus +-0.3 N per rotor at 1.3 Hz with
      rotor-dependent phases (roll, pitch and yaw torques that vary)."""
    n = int(par[L.P_N_ROT])
    f_h = hover_collective(par)
    lim = torque_limits(par).copy()
    frc = np.array(arm_forcing(par) if forcing is None else forcing, dtype=float).reshape(-1, 3)
    if frc.shape[0] != lim.size:
        raise ValueError(f"forcing: {frc.shape[0]} joints given, the arm has {lim.size}")
    amp = frc[:, 0] * lim
    omega = 2 * np.pi * frc[:, 1]
    phi = frc[:, 2]
    phase = np.arange(n, dtype=float)

    def inputs(t: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.floor(t / hold + 1e-9) * hold
        f = f_h * (1.0 + 0.05 * np.sin(2 * np.pi * 0.9 * t)) + 0.3 * np.sin(2 * np.pi * 1.3 * t + phase)
        return f, amp * np.sin(omega * t + phi)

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


def max_difference(ta: np.ndarray, tb: np.ndarray, nj: int) -> dict[str, float]:
    """Largest :func:`state_difference` over two trajectories (``nj`` joints) sampled at the same times."""
    out = dict.fromkeys(QUANTITIES, 0.0)
    for a, b in zip(ta, tb, strict=True):
        for k, v in state_difference(a, b, nj).items():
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
