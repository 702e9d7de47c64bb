"""Fixed-step RK4 over the whole state, compiled (Section III model, any plant).

The plant is selected by number (``aeromanip.sim.plants``: ``PLANT_PAPER``, ...), so the same
integrator drives every plant. Inputs are held constant over a step (zero-order hold); after each step
the quaternion is renormalised and, for rotors without lag, the thrust state is set to the
saturated command so that logs show what acted.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import entry, kernel
from aeromanip.model.chain import chain_planar_axis_at
from aeromanip.model.layout import P_CHAIN, P_N_ROT, P_T_ROT, X_Q, n_joints, x_rotor
from aeromanip.model.paper_plant import paper_derivative_body
from aeromanip.model.rotors import clip_thrust
from aeromanip.quat import normalize_inplace
from aeromanip.sim.plants import PLANT_FULL, PLANT_PAPER, PLANT_PAPER_PLANAR, PLANT_SCRATCH, plant_derivative


def make_rk4_buffer(nx: int) -> np.ndarray:
    """Scratch for :func:`rk4_step`: four stages, a trial state and the plant's scratch."""
    return np.zeros((6, max(nx, PLANT_SCRATCH)))


@kernel
def _rk4_finish(x, f_cmd, par, dt, kbuf) -> None:
    """The RK4 sum ``x += dt/6 (k1 + 2 (k2 + k3) + k4)`` from ``kbuf``'s rows 0-3, then the
    quaternion renormalised and, without rotor lag, the thrust state set to the saturated command."""
    nx = x.shape[0]
    h6 = dt / 6.0
    for i in range(nx):
        x[i] += h6 * (kbuf[0, i] + 2.0 * (kbuf[1, i] + kbuf[2, i]) + kbuf[3, i])
    normalize_inplace(x, X_Q)
    if par[P_T_ROT] <= 0.0:
        xf = x_rotor(n_joints(par))
        for i in range(int(par[P_N_ROT])):
            x[xf + i] = clip_thrust(f_cmd[i], par)


@kernel
def _rk4_step(plant, x, f_cmd, tau_j, dist, par, dt, kbuf) -> None:
    """:func:`rk4_step`'s body: inlined where ``plant`` is a constant, only that plant is compiled.

    The paper plant's derivative (:func:`~aeromanip.model.paper_plant.paper_derivative_body`) is
    inlined into the step, once, in a loop over the four stages: a call to the compiled
    ``paper_derivative`` passes its seven arrays as 49 scalars and costs about 100 instructions of
    the roughly 2,000 of an evaluation. The stage arithmetic is the classical RK4's, operation for
    operation (``x + (dt/2) k1``, ``x + (dt/2) k2``, ``x + dt k3``): the same numbers bit for bit.
    Other plants are called through :func:`~aeromanip.sim.plants.plant_derivative`."""
    nx = x.shape[0]
    ws = kbuf[5]
    if plant == PLANT_PAPER or plant == PLANT_PAPER_PLANAR:
        general = 1 if plant == PLANT_PAPER else 0
        planar = chain_planar_axis_at(par, P_CHAIN) == 0  # par's alone: once per step
        xt = kbuf[4]
        for st in range(4):
            xs = x if st == 0 else xt  # stage 1 at x, the others at the trial state
            paper_derivative_body(general, planar, xs, f_cmd, tau_j, dist, par, kbuf[st], ws)
            if st < 3:
                a = dt if st == 2 else 0.5 * dt
                for i in range(nx):
                    xt[i] = x[i] + a * kbuf[st, i]
        _rk4_finish(x, f_cmd, par, dt, kbuf)
        return
    k1 = kbuf[0, :nx]
    k2 = kbuf[1, :nx]
    k3 = kbuf[2, :nx]
    k4 = kbuf[3, :nx]
    xt = kbuf[4, :nx]
    plant_derivative(plant, x, f_cmd, tau_j, dist, par, k1, ws)
    for i in range(nx):
        xt[i] = x[i] + 0.5 * dt * k1[i]
    plant_derivative(plant, xt, f_cmd, tau_j, dist, par, k2, ws)
    for i in range(nx):
        xt[i] = x[i] + 0.5 * dt * k2[i]
    plant_derivative(plant, xt, f_cmd, tau_j, dist, par, k3, ws)
    for i in range(nx):
        xt[i] = x[i] + dt * k3[i]
    plant_derivative(plant, xt, f_cmd, tau_j, dist, par, k4, ws)
    _rk4_finish(x, f_cmd, par, dt, kbuf)


@entry
def rk4_step(plant, x, f_cmd, tau_j, dist, par, dt, kbuf) -> None:
    """Advance ``x`` in place by one classical RK4 step of ``dt`` seconds of plant ``plant``
    (any plant, chosen at run time: every plant is compiled into it)."""
    _rk4_step(plant, x, f_cmd, tau_j, dist, par, dt, kbuf)


@entry
def rk4_step_paper(x, f_cmd, tau_j, dist, par, dt, kbuf) -> None:
    """:func:`rk4_step` of the paper plant only (what a closed loop on it compiles)."""
    _rk4_step(PLANT_PAPER, x, f_cmd, tau_j, dist, par, dt, kbuf)


@entry
def rk4_step_paper_planar(x, f_cmd, tau_j, dist, par, dt, kbuf) -> None:
    """:func:`rk4_step_paper` for an arm planar about ``e_x`` only (plants.py ``PLANT_PAPER_PLANAR``)."""
    _rk4_step(PLANT_PAPER_PLANAR, x, f_cmd, tau_j, dist, par, dt, kbuf)


@entry
def rk4_step_full(x, f_cmd, tau_j, dist, par, dt, kbuf) -> None:
    """:func:`rk4_step` of the full multibody plant only."""
    _rk4_step(PLANT_FULL, x, f_cmd, tau_j, dist, par, dt, kbuf)


@entry
def rollout_constant(plant, x, f_cmd, tau_j, dist, par, dt, n_steps, kbuf) -> None:
    """``n_steps`` RK4 steps with constant inputs, in place; no Python per step."""
    for _ in range(n_steps):
        rk4_step(plant, x, f_cmd, tau_j, dist, par, dt, kbuf)


@entry
def rollout_open_loop(plant, x, f_cmds, tau_js, dist, par, dt, kbuf, traj) -> None:
    """Open-loop run: step k uses ``f_cmds[k]`` and ``tau_js[k]``; ``traj[k]`` is the state
    before step k and ``traj[-1]`` the final state (``traj`` has ``len(f_cmds) + 1`` rows)."""
    n_steps = f_cmds.shape[0]
    nx = x.shape[0]
    for k in range(n_steps):
        for i in range(nx):
            traj[k, i] = x[i]
        rk4_step(plant, x, f_cmds[k], tau_js[k], dist, par, dt, kbuf)
    for i in range(nx):
        traj[n_steps, i] = x[i]
