"""The planar-chain fast path of model/chain.py (all joint axes +-e_i, identity origin rotations:
the paper arm, quad-hook) against the general path on the same chain: chain_paper_terms' every
output (kin, M, b = C thd + G, the subtree forces, J_dot omega, J_arm, m_arm zeta) to 1e-12, on
random planar chains with n = 1..5, any of the three axes with mixed signs, out-of-plane joint
origins and CoMs, full link inertias, pivot and tip offsets, a load on any link."""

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
    rng = np.random.default_rng(100 + n)
    for trial in range(30):
        axis = trial % 3
        ch = C.pack_chain(random_planar_chain(rng, n, axis)) if trial % 5 else random_paper(rng)[2]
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
