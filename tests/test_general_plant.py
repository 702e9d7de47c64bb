"""The general core's plants against independent truths: today's 2-link closed-form plants
(model/arm.py oracles) for the paper vehicle, and energy conservation for a 6-joint arm."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.config.loader import load_config
from aeromanip.model import arm as A
from aeromanip.model import layout as L
from aeromanip.model.full_plant import FW_M, FW_R, WS_FULL, assemble
from aeromanip.model.paper_plant import WS_PAPER, paper_derivative
from aeromanip.model.params import allocation_of, build_params
from aeromanip.model.rotors import allocation_matrix, hexacopter_positions
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step
from aeromanip.sim.plants import PLANT_FULL
from aeromanip.vehicle.catalog import load_vehicle_config


def _random_state(rng, n_rot: int, nj: int) -> np.ndarray:
    x = np.zeros(L.state_size(n_rot, nj))
    x[L.X_P : L.X_P + 3] = rng.normal(size=3)
    x[L.X_V : L.X_V + 3] = rng.normal(size=3)
    q = rng.normal(size=4)
    x[L.X_Q : L.X_Q + 4] = q / np.linalg.norm(q)
    x[L.X_W : L.X_W + 3] = rng.normal(size=3)
    x[L.X_TH : L.X_TH + nj] = rng.uniform(-np.pi, np.pi, nj)
    x[L.X_TH + nj : L.X_TH + 2 * nj] = rng.normal(size=nj) * 2.0
    x[L.X_TH + 2 * nj :] = rng.uniform(1.0, 10.0, n_rot)
    return x


def _oracle_wrench(cfg, f) -> tuple[float, np.ndarray]:
    """Eq. 7 (independent of the stored 6 x n matrix): collective thrust and torque."""
    B = allocation_matrix(hexacopter_positions(cfg.rotors.radius, cfg.rotors.angles_deg), cfg.rotors.spin,
                          cfg.rotors.yaw_moment_coefficient)
    w = B @ f
    return float(w[0]), w[1:4]


@pytest.mark.parametrize("load", [False, True])
@pytest.mark.parametrize("overrides", [(), ("arm.pivot=[0.02,-0.01,-0.08]", "rotors.time_constant=0")])
def test_the_general_paper_plant_equals_todays_closed_form_plant(load, overrides):
    cfg = load_config(overrides=list(overrides))
    par = build_params(cfg, load_attached=load)
    opar = A.oracle_params(cfg, load_attached=load)
    rng = np.random.default_rng(3)
    ws = np.zeros(WS_PAPER)
    for _ in range(40):
        x = _random_state(rng, 6, 2)
        f_cmd = rng.uniform(-2.0, 14.0, 6)
        tau_j = rng.normal(size=2) * 5.0
        dist = rng.normal(size=L.N_DIST)
        dx = np.full(x.size, np.nan)
        paper_derivative(x, f_cmd, tau_j, dist, par, dx, ws)
        f_act = x[17:] if cfg.rotors.time_constant > 0 else np.clip(f_cmd, cfg.rotors.thrust_min, cfg.rotors.thrust_max)
        f_tot, tau = _oracle_wrench(cfg, f_act)
        ref = np.full(A.N_X, np.nan)
        A.oracle_paper_derivative(x[: A.N_X].copy(), f_tot, tuple(tau), tau_j, dist, opar, ref)
        scale = np.maximum(np.abs(ref), 1.0)
        assert np.all(np.abs(dx[: A.N_X] - ref) <= 1e-13 * scale), np.max(np.abs(dx[: A.N_X] - ref) / scale)
        if cfg.rotors.time_constant > 0:
            lag = (np.clip(f_cmd, cfg.rotors.thrust_min, cfg.rotors.thrust_max) - x[17:]) / cfg.rotors.time_constant
            np.testing.assert_allclose(dx[17:], lag, rtol=1e-14, atol=1e-12)
        else:
            assert np.all(dx[17:] == 0.0)


@pytest.mark.parametrize("load", [False, True])
def test_the_general_full_plant_equals_todays_8x8_system(load):
    cfg = load_config()
    par = build_params(cfg, load_attached=load)
    opar = A.oracle_params(cfg, load_attached=load)
    rng = np.random.default_rng(5)
    ws = np.zeros(WS_FULL)
    for _ in range(20):
        x = _random_state(rng, 6, 2)
        f_tot = rng.uniform(0.0, 60.0)
        tau_rot = rng.normal(size=3)
        tau_j = rng.normal(size=2) * 3.0
        dist = rng.normal(size=L.N_DIST)
        assemble(x, (0.0, 0.0, f_tot), tuple(tau_rot), tau_j, dist, par, ws)
        M = ws[FW_M : FW_M + 64].reshape(8, 8)
        r = ws[FW_R : FW_R + 8]
        Mref, rref = np.zeros(64), np.zeros(8)
        A.oracle_full_assemble(x[: A.N_X].copy(), f_tot, tuple(tau_rot), tau_j, dist, opar, Mref, rref)
        np.testing.assert_allclose(M, Mref.reshape(8, 8), rtol=0, atol=1e-12)
        np.testing.assert_allclose(r, rref, rtol=1e-12, atol=1e-11)


def test_the_stored_wrench_matrix_has_eq7_as_its_rows_3_to_6():
    cfg = load_config()
    B6 = allocation_of(build_params(cfg))
    B4 = allocation_matrix(hexacopter_positions(cfg.rotors.radius, cfg.rotors.angles_deg), cfg.rotors.spin,
                           cfg.rotors.yaw_moment_coefficient)
    assert np.array_equal(B6[2:6], B4) and np.all(B6[0:2] == 0.0)


def _energy_full(x, par) -> float:
    """Kinetic energy 1/2 nu^T M nu of the exact system (its mass matrix from assemble)."""
    nj = L.n_joints(par)
    ws = np.zeros(WS_FULL)
    N = 6 + nj
    assemble(x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.zeros(nj), np.zeros(L.N_DIST), par, ws)
    M = ws[FW_M : FW_M + N * N].reshape(N, N)
    q = x[L.X_Q : L.X_Q + 4]
    from aeromanip.quat import rotmat

    u = np.array(rotmat(q)).T @ x[L.X_V : L.X_V + 3]
    nu = np.concatenate([u, x[L.X_W : L.X_W + 3], x[L.X_TH + nj : L.X_TH + 2 * nj]])
    return 0.5 * nu @ M @ nu


def test_a_6_joint_arm_on_the_full_plant_conserves_energy_at_4th_order():
    cfg = load_vehicle_config("octo-6dof", None, ["environment.gravity=0", "drag.linear=0", "drag.angular=0",
                                                  "rotors.time_constant=0", "rotors.thrust_min=0"])
    par = build_params(cfg, load_attached=True)
    nj = L.n_joints(par)
    n_rot = int(par[L.P_N_ROT])
    assert nj == 6
    rng = np.random.default_rng(11)
    x0 = _random_state(rng, n_rot, nj)
    x0[L.X_TH + 2 * nj :] = 0.0
    E0 = _energy_full(x0, par)
    errs = []
    for dt in (4e-3, 2e-3):
        x = x0.copy()
        kbuf = make_rk4_buffer(x.size)
        for _ in range(int(round(0.4 / dt))):
            rk4_step(PLANT_FULL, x, np.zeros(n_rot), np.zeros(nj), np.zeros(L.N_DIST), par, dt, kbuf)
        errs.append(abs(_energy_full(x, par) - E0) / E0)
    assert errs[1] < 1e-6, errs
    order = np.log2(errs[0] / errs[1])
    assert order > 3.5, (errs, order)
