"""The RK4 step with the paper derivative inlined (sim/integrator.py) and the planar pass read in place
(model/chain.py ``planar_plant_terms_at``, with a constant joint count for the paper arm) are the
same arithmetic as before, so they must give the same numbers bit for bit:

* every RK4 entry (``rk4_step`` for the paper plant, ``rk4_step_paper``, ``rk4_step_paper_planar``)
  equals the classical scheme written out operation for operation in numpy over the separately
  compiled ``paper_derivative`` (``x + (dt/2) k1``, ``x + (dt/2) k2``, ``x + dt k3``,
  ``x + dt/6 (k1 + 2 (k2 + k3) + k4)``, renormalised quaternion, clipped thrust without lag), on
  vehicles that take the 2-joint planar pass (paper), the n-joint planar pass (quad-hook) and the
  general chain pass (octo-6dof, hexa-3dof), with and without rotor lag and a carried load;
* the paper plant's ``M`` (left in the scratch) equals the planar pass with a run-time joint count.
"""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import chain as C
from aeromanip.model import layout as L
from aeromanip.model.paper_plant import PW_M, WS_PAPER, paper_derivative, paper_derivative_planar
from aeromanip.model.params import build_params, initial_state
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step, rk4_step_paper, rk4_step_paper_planar
from aeromanip.sim.plants import PLANT_PAPER
from aeromanip.vehicle.catalog import load_vehicle_config


def _setup(vehicle: str, lag: bool, load: float, seed: int):
    overrides = [] if lag else ["rotors.time_constant=0.0"]
    cfg = load_vehicle_config(vehicle, overrides=overrides)
    par = build_params(cfg)
    par[L.P_M_LOAD] = load
    rng = np.random.default_rng(seed)
    x = initial_state(cfg, par)
    nj = L.n_joints(par)
    x[L.X_V : L.X_V + 3] = rng.normal(size=3)
    q = rng.normal(size=4)
    x[L.X_Q : L.X_Q + 4] = q / np.linalg.norm(q)
    x[L.X_W : L.X_W + 3] = rng.normal(size=3)
    x[L.X_TH : L.X_TH + nj] += rng.uniform(-1.0, 1.0, nj)
    x[L.X_TH + nj : L.X_TH + 2 * nj] = rng.normal(size=nj)
    n_rot = int(par[L.P_N_ROT])
    f_cmd = x[L.x_rotor(nj) :] * rng.uniform(0.8, 1.2, n_rot)
    tau_j = rng.normal(scale=0.5, size=nj)
    dist = rng.normal(scale=0.3, size=L.N_DIST)
    return par, x, f_cmd, tau_j, dist


def _classical(deriv, x0, f_cmd, tau_j, dist, par, dt):
    ws = np.zeros(WS_PAPER)

    def f(x):
        dx = np.zeros_like(x)
        deriv(x, f_cmd, tau_j, dist, par, dx, ws)
        return dx

    k1 = f(x0)
    k2 = f(x0 + 0.5 * dt * k1)
    k3 = f(x0 + 0.5 * dt * k2)
    k4 = f(x0 + dt * k3)
    x = x0 + dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
    q = x[L.X_Q : L.X_Q + 4]
    x[L.X_Q : L.X_Q + 4] = q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    if par[L.P_T_ROT] <= 0.0:
        xf = L.x_rotor(L.n_joints(par))
        x[xf:] = np.minimum(par[L.P_F_MAX], np.maximum(par[L.P_F_MIN], f_cmd))
    return x


@pytest.mark.parametrize("vehicle", ["paper", "quad-hook", "hexa-3dof", "octo-6dof"])
@pytest.mark.parametrize("lag", [True, False])
def test_rk4_entries_equal_the_classical_scheme_bit_for_bit(vehicle: str, lag: bool) -> None:
    planar = vehicle in ("paper", "quad-hook")
    for seed in range(6):
        par, x0, f_cmd, tau_j, dist = _setup(vehicle, lag, 0.2 if seed % 2 else 0.0, seed)
        assert (C.chain_planar_axis(par[L.P_CHAIN : L.P_CHAIN + C.CHAIN_SIZE]) == 0) == planar
        dt = 1e-3 * (1 + seed)
        ref = _classical(paper_derivative, x0, f_cmd, tau_j, dist, par, dt)
        assert np.all(np.isfinite(ref)) and not np.array_equal(ref, x0)
        kbuf = make_rk4_buffer(x0.size)
        names = ["rk4_step", "rk4_step_paper"] + (["rk4_step_paper_planar"] if planar else [])
        if planar:
            np.testing.assert_array_equal(_classical(paper_derivative_planar, x0, f_cmd, tau_j, dist, par, dt), ref)
        for name in names:
            x = x0.copy()
            if name == "rk4_step":
                rk4_step(PLANT_PAPER, x, f_cmd, tau_j, dist, par, dt, kbuf)
            elif name == "rk4_step_paper":
                rk4_step_paper(x, f_cmd, tau_j, dist, par, dt, kbuf)
            else:
                rk4_step_paper_planar(x, f_cmd, tau_j, dist, par, dt, kbuf)
            np.testing.assert_array_equal(x, ref, err_msg=name)


def test_planar_only_step_gives_nan_for_another_arm() -> None:
    """The planar-only step handed a general arm leaves a non-finite state (a divergence), never a
    wrong law's numbers."""
    par, x, f_cmd, tau_j, dist = _setup("hexa-3dof", True, 0.0, 0)
    rk4_step_paper_planar(x, f_cmd, tau_j, dist, par, 1e-3, make_rk4_buffer(x.size))
    assert not np.all(np.isfinite(x))


@pytest.mark.parametrize("load", [0.0, 0.3])
def test_paper_mass_matrix_equals_the_run_time_joint_count_pass(load: float) -> None:
    """The paper plant's 2-joint pass (a constant joint count) leaves ``M`` in the scratch bit for bit
    as the planar pass with the joint count read at run time (``chain_plant_terms``)."""
    par, x, f_cmd, tau_j, dist = _setup("paper", True, load, 3)
    ch = par[L.P_CHAIN : L.P_CHAIN + C.CHAIN_SIZE]
    rng = np.random.default_rng(11)
    for _ in range(20):
        x[L.X_TH : L.X_TH + 4] = rng.uniform(-3.0, 3.0, 4)
        ws = np.zeros(WS_PAPER)
        paper_derivative(x, f_cmd, tau_j, dist, par, np.zeros_like(x), ws)
        M = np.zeros(4)
        b = np.zeros(2)
        gb = (0.3, -0.2, -9.7)
        C.chain_plant_terms(ch, x[L.X_TH : L.X_TH + 2], x[L.X_TH + 2 : L.X_TH + 4], (0.1, 0.2, 0.3), gb, load,
                            np.zeros(C.PLANAR_REC_SIZE), M, b, np.zeros(12))
        np.testing.assert_array_equal(ws[PW_M : PW_M + 4], M)
