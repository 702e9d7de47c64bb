"""The planar-chain fast paths of model/chain.py (all joint axes +-e_x, identity origin rotations:
the paper arm, quad-hook, hexa-tilted) against the general path on the same chain, on random
planar chains with n = 1..5, mixed axis signs, out-of-plane joint origins and CoMs, full link
inertias, pivot and tip offsets, a load on any link:

* chain_plant_terms (the paper plant's pass): J_arm, m_arm zeta, J_dot omega, M, b = C thd + G;
* chain_planar_inertia (the attitude law's model): J_arm, m_arm zeta, J_dot;
* the controller's rotational_model and arm_update (computed torque) with and without the flags.

Tolerance 1e-12 relative to each quantity's scale (test_chain.close): the fast path computes link
frames from the cumulative angle (one sin/cos of phi_k) where the general path multiplies rotation
matrices, and it sums J_dot per link rather than per joint, so the two agree to round-off only; a
wrong term is off by far more. Chains about e_y / e_z take the general path (checked too).
"""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import chain as C
from aeromanip.vehicle.spec import ArmSpec, JointSpec
from test_chain import close, fk, random_paper


def random_planar_chain(rng: np.random.Generator, n: int, axis: int) -> ArmSpec:
    joints = []
    for k in range(n):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        a, b, c = rng.uniform(1e-3, 0.02, 3)
        inertia = Q @ np.diag([b + c, a + c, a + b]) @ Q.T  # full: products of inertia in every entry
        ax = np.zeros(3)
        ax[axis] = rng.choice([-1.0, 1.0])
        joints.append(
            JointSpec(
                name=f"j{k}", origin_xyz=tuple(rng.uniform(-0.15, 0.15, 3)), origin_rpy=(0.0, 0.0, 0.0),
                axis=tuple(ax), lower=-np.inf, upper=np.inf, torque_limit=10.0, link_name=f"l{k}",
                mass=rng.uniform(0.1, 1.0), com=tuple(rng.uniform(-0.1, 0.1, 3)),
                inertia=tuple(tuple(row) for row in inertia),
            )
        )
    return ArmSpec(pivot=tuple(rng.uniform(-0.1, 0.1, 3)), joints=tuple(joints), tip_link=int(rng.integers(0, n)),
                   tip_offset=tuple(rng.uniform(-0.1, 0.1, 3)))


def general_packing(ch: np.ndarray) -> np.ndarray:
    """The same chain with its coordinate-axis flags cleared: chain_fk / chain_paper_terms then take
    the general Rodrigues arithmetic (origin_rot_k, origin_rot_k2 are packed for every joint)."""
    g = ch.copy()
    g[C.CHAIN_HEAD + C.CJ_AXIS_IDX :: C.CHAIN_STRIDE] = -1.0
    return g


def test_planar_axis_is_detected_exactly() -> None:
    rng = np.random.default_rng(91)
    for axis in range(3):
        arm = random_planar_chain(rng, 4, axis)
        ch = C.pack_chain(arm)
        assert C.chain_planar_axis(ch) == axis
        assert C.chain_planar_axis(general_packing(ch)) == -1
        tilted = ch.copy()  # one origin rotation not the identity: not planar
        tilted[C.CHAIN_HEAD + 2 * C.CHAIN_STRIDE + C.CJ_ROT_ID] = 0.0
        assert C.chain_planar_axis(tilted) == -1
        odd = random_planar_chain(rng, 1, (axis + 1) % 3).joints[0]  # one joint about another axis
        other = C.pack_chain(ArmSpec(arm.pivot, arm.joints[:3] + (odd,), arm.tip_link, arm.tip_offset))
        assert C.chain_planar_axis(other) == -1
    assert C.chain_planar_axis(C.pack_chain(None)) == -1
    assert C.chain_planar_axis(random_paper(rng)[2]) == 0


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_planar_paper_terms_equal_the_general_path(n: int) -> None:
    """chain_paper_terms (the general one-pass path, kin filled) on planar chains: with the packed
    coordinate-axis flags (chain_fk's two-column rotations) equal to without (Rodrigues) and to the
    separate calls."""
    rng = np.random.default_rng(100 + n)
    for trial in range(30):
        axis = trial % 3
        ch = C.pack_chain(random_planar_chain(rng, n, axis), random_load_offset(rng, trial)) if trial % 5 else \
            random_paper(rng)[2]
        n_ = int(ch[C.C_N])
        gen = general_packing(ch)
        assert C.chain_planar_axis(ch) >= 0 and C.chain_planar_axis(gen) == -1
        th, thd = rng.uniform(-np.pi, np.pi, n_), rng.normal(0.0, 2.0, n_)
        w, gb = tuple(rng.normal(size=3)), tuple(rng.normal(0.0, 5.0, 3))
        m_load = rng.choice([0.0, rng.uniform(0.0, 0.5)])
        out = []
        for chain in (ch, gen):
            kin, M, b, fs = np.full(C.KIN_SIZE, np.nan), np.full(n_ * n_, np.nan), np.full(n_, np.nan), np.zeros(6 * n_)
            J_arm, h_arm, jdw = C.chain_paper_terms(chain, th, thd, w, gb, m_load, kin, M, b, fs)
            out.append((kin[: C.kin_size(n_)], M, b, fs, np.array(jdw), np.array(J_arm), np.array(h_arm)))
        for a, ref in zip(out[0], out[1], strict=True):
            close(a, ref)
        # and against the separate calls on the general kinematics (chain_fk of the general packing)
        kin_ref = fk(gen, th, m_load)
        M_ref, b_ref, fs_ref = np.zeros(n_ * n_), np.zeros(n_), np.zeros(6 * n_)
        C.chain_mass_matrix(kin_ref, M_ref)
        C.chain_bias(kin_ref, thd, gb, fs_ref, b_ref)
        close(out[0][1], M_ref)
        close(out[0][2], b_ref)
        close(out[0][3], fs_ref)
        close(out[0][4], C.chain_inertia_rate_times(kin_ref, thd, w))
        close(out[0][0], kin_ref[: C.kin_size(n_)])


def random_load_offset(rng, trial: int):
    """Every other trial a load held off the end effector (tip frame, any direction, the joint
    axis included): the load point of the chain's header (model/chain.py ``C_LOAD_POINT``)."""
    return tuple(rng.normal(0.0, 0.05, 3)) if trial % 2 else (0.0, 0.0, 0.0)


def _random_case(rng, n, axis, trial):
    ch = C.pack_chain(random_planar_chain(rng, n, axis), random_load_offset(rng, trial)) if trial % 5 else \
        random_paper(rng)[2]
    n_ = int(ch[C.C_N])
    th, thd = rng.uniform(-np.pi, np.pi, n_), rng.normal(0.0, 2.0, n_)
    w, gb = tuple(rng.normal(size=3)), tuple(rng.normal(0.0, 5.0, 3))
    m_load = rng.choice([0.0, rng.uniform(0.0, 0.5)])
    return ch, n_, th, thd, w, gb, m_load


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_plant_terms_fast_path_equals_the_general_path(n: int) -> None:
    rng = np.random.default_rng(200 + n)
    for trial in range(30):
        axis = 0 if trial % 3 else int(rng.integers(1, 3))  # mostly e_x (the fast path), some e_y / e_z
        ch, n_, th, thd, w, gb, m_load = _random_case(rng, n, axis, trial)
        if trial % 5 == 0:
            axis = 0  # the paper arm
        gen = general_packing(ch)
        assert (C.chain_planar_axis(ch) == 0) == (axis == 0)
        out = []
        for chain in (ch, gen):
            kin, M, b, fs = np.zeros(C.KIN_SIZE), np.full(n_ * n_, np.nan), np.full(n_, np.nan), np.zeros(6 * n_)
            J_arm, h_arm, jdw = C.chain_plant_terms(chain, th, thd, w, gb, m_load, kin, M, b, fs)
            out.append((np.array(J_arm), np.array(h_arm), np.array(jdw), M, b))
        for a, ref in zip(out[0], out[1], strict=True):
            close(a, ref)
        # and the general path against the separate calls (each pinned to the closed forms in test_chain)
        kin_ref = fk(gen, th, m_load)
        M_ref, b_ref, fs_ref = np.zeros(n_ * n_), np.zeros(n_), np.zeros(6 * n_)
        C.chain_mass_matrix(kin_ref, M_ref)
        C.chain_bias(kin_ref, thd, gb, fs_ref, b_ref)
        close(out[1][3], M_ref)
        close(out[1][4], b_ref)
        close(out[1][2], C.chain_inertia_rate_times(kin_ref, thd, w))
        close(out[1][0], C.chain_inertia(kin_ref))
        close(out[1][1], C.chain_first_moment(kin_ref))


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_planar_inertia_equals_the_subtree_formula(n: int) -> None:
    rng = np.random.default_rng(300 + n)
    for trial in range(30):
        ch, n_, th, thd, _w, _gb, m_load = _random_case(rng, n, 0, trial)
        assert C.chain_planar_axis(ch) == 0
        J_arm, h_arm, Jdot = (np.array(v) for v in C.chain_planar_inertia(ch, th, thd, m_load))
        kin = fk(general_packing(ch), th, m_load)
        close(J_arm, C.chain_inertia(kin))
        close(h_arm, C.chain_first_moment(kin))
        Jdot_ref = sum(thd[j] * np.array(C.chain_inertia_partial(kin, j)) for j in range(n_))
        close(Jdot, Jdot_ref)
        assert np.array_equal(Jdot, Jdot.T)  # built symmetric


def test_controller_fast_paths_equal_the_general_path() -> None:
    """rotational_model (J_tot, J_dot, tau_arm) and arm_update's computed torque on the paper vehicle's
    controller model, with the chain's flags (fast path) and without (general path), random states."""
    from aeromanip.config.loader import load_config
    from aeromanip.control.controller import N_CONTROL_WS, arm_update, make_controller_state, rotational_model
    from aeromanip.control.gains import build_cpar
    from aeromanip.model import layout as L
    from aeromanip.model.params import build_params
    from helpers import random_unit_quats

    cfg = load_config()
    rng = np.random.default_rng(7)
    mpar = build_params(cfg)
    cpar = build_cpar(cfg)
    mgen = mpar.copy()
    mgen[L.P_CHAIN : L.P_CHAIN + C.CHAIN_SIZE] = general_packing(mpar[L.P_CHAIN : L.P_CHAIN + C.CHAIN_SIZE])
    assert C.chain_planar_axis(mpar[L.P_CHAIN :]) == 0 and C.chain_planar_axis(mgen[L.P_CHAIN :]) == -1
    nj = L.n_joints(mpar)
    wp_t = np.array([0.0, 1.0, 2.0])
    for q in random_unit_quats(rng, 20):
        y = np.zeros(L.state_size(int(mpar[L.P_N_ROT]), nj))
        y[L.X_Q : L.X_Q + 4] = q
        y[L.X_W : L.X_W + 3] = rng.normal(size=3)
        y[L.X_TH : L.X_TH + 2 * nj] = rng.uniform(-2.0, 2.0, 2 * nj)
        wp = rng.uniform(-1.5, 1.5, (3, nj))
        m_load = rng.choice([0.0, 0.3])
        t = rng.uniform(0.0, 2.0)
        res = []
        for mp in (mpar, mgen):
            mp[L.P_M_LOAD] = m_load
            J, Jdot, tau_arm = rotational_model(y, mp, np.zeros(N_CONTROL_WS))
            tau_j = np.zeros(nj)
            cst = make_controller_state()
            arm_update(t, y, wp_t, wp, mp, cpar, cst, tau_j, np.zeros(N_CONTROL_WS))
            res.append((np.array(J), np.array(Jdot), np.array(tau_arm), tau_j, cst))
        for a, ref in zip(res[0], res[1], strict=True):
            close(a, ref)
