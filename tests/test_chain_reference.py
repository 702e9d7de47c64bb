"""The reference-velocity RNEA (model/chain_reference.py) against independent numbers: the
ordinary RNEA bias, the CRBA mass matrix, M_dot - 2C skew with M_dot by finite differences, the
Christoffel symbols of M, and linearity in the inertia parameters, on every shipped arm."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import chain as C
from aeromanip.model.chain_reference import chain_reference_column, chain_reference_torque
from aeromanip.model.layout import P_CHAIN
from aeromanip.model.params import build_params
from aeromanip.vehicle.catalog import load_vehicle_config, shipped_vehicles


def arm_chains():
    out = []
    for name in shipped_vehicles():
        chain = build_params(load_vehicle_config(name))[P_CHAIN : P_CHAIN + C.CHAIN_SIZE].copy()
        if int(chain[C.C_N]) > 0:
            out.append((name, chain))
    return out


CHAINS = arm_chains()
G_BODY = (0.3, -0.4, -9.81)  # a tilted body: gravity not along an axis


def kin_at(chain, q, m_load=0.3):
    kin = np.zeros(C.KIN_SIZE)
    C.chain_fk(chain, q, m_load, kin)
    return kin


def mass_matrix(chain, q, m_load=0.3):
    n = len(q)
    M = np.zeros(n * n)
    C.chain_mass_matrix(kin_at(chain, q, m_load), M)
    return M.reshape(n, n)


def ref_torque(chain, q, qd, qdr, qddr, g=G_BODY, m_load=0.3):
    n = len(q)
    tau = np.zeros(n)
    chain_reference_torque(kin_at(chain, q, m_load), qd, qdr, qddr, g, np.zeros(6 * n), tau)
    return tau


def coriolis(chain, q, qd, m_load=0.3):
    """``C(q, qd)`` column by column: ``C e_j`` is the pass with ``qd_r = e_j``, no gravity, no qdd_r."""
    n = len(q)
    z = np.zeros(n)
    cols = [ref_torque(chain, q, qd, np.eye(n)[j], z, (0.0, 0.0, 0.0), m_load) for j in range(n)]
    return np.array(cols).T


def random_state(rng, n):
    return rng.uniform(-1.5, 1.5, n), rng.uniform(-2.0, 2.0, n)


@pytest.mark.parametrize("name, chain", CHAINS, ids=[c[0] for c in CHAINS])
def test_with_qd_r_equal_to_qd_it_is_the_ordinary_rnea_and_mass_matrix(name, chain):
    rng = np.random.default_rng(1)
    n = int(chain[C.C_N])
    for _ in range(5):
        q, qd = random_state(rng, n)
        qdd = rng.uniform(-3.0, 3.0, n)
        b = np.zeros(n)
        C.chain_bias(kin_at(chain, q), qd, G_BODY, np.zeros(6 * n), b)
        np.testing.assert_allclose(ref_torque(chain, q, qd, qd, np.zeros(n)), b, rtol=0, atol=1e-12)
        # M qdd + C qd + G against CRBA + RNEA
        expect = mass_matrix(chain, q) @ qdd + b
        np.testing.assert_allclose(ref_torque(chain, q, qd, qd, qdd), expect, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name, chain", CHAINS, ids=[c[0] for c in CHAINS])
def test_m_dot_minus_two_c_is_skew_and_c_is_the_christoffel_matrix(name, chain):
    rng = np.random.default_rng(2)
    n = int(chain[C.C_N])
    h = 1e-5
    for _ in range(5):
        q, qd = random_state(rng, n)
        Cm = coriolis(chain, q, qd)
        # M_dot along the motion q(t) = q + t qd, central differences (O(h^2) error)
        M_dot = (mass_matrix(chain, q + h * qd) - mass_matrix(chain, q - h * qd)) / (2 * h)
        N = M_dot - 2.0 * Cm
        # round-off floor: |M| |qd| (a one-joint arm has a constant M and C = 0)
        scale = max(np.abs(M_dot).max(), np.abs(Cm).max(), np.abs(mass_matrix(chain, q)).max() * np.abs(qd).max())
        assert np.abs(N + N.T).max() < 1e-7 * scale, np.abs(N + N.T).max()
        # and C is the Christoffel C: C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k
        dM = np.array([(mass_matrix(chain, q + h * e) - mass_matrix(chain, q - h * e)) / (2 * h)
                       for e in np.eye(n)])  # dM[k] = dM/dq_k
        Cc = 0.5 * (np.einsum("kij,k->ij", dM, qd) + np.einsum("jik,k->ij", dM, qd)
                    - np.einsum("ijk,k->ij", dM, qd))
        assert np.abs(Cm - Cc).max() < 1e-7 * scale, np.abs(Cm - Cc).max()
        if n >= 2:  # M depends on q: N is not zero, so the skew test is not vacuous
            assert np.abs(N).max() > 1e-3 * scale


@pytest.mark.parametrize("name, chain", CHAINS, ids=[c[0] for c in CHAINS])
def test_linear_in_the_reference_and_in_the_inertia_parameters(name, chain):
    rng = np.random.default_rng(3)
    n = int(chain[C.C_N])
    tip = int(chain[C.C_TIP])
    q, qd = random_state(rng, n)
    qdr, qddr = rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
    qdr2, qddr2 = rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
    # linear in (qd_r, qdd_r, g) for a fixed qd
    lhs = ref_torque(chain, q, qd, qdr + 2 * qdr2, qddr + 2 * qddr2, (0.0, 0.0, -19.62))
    rhs = (ref_torque(chain, q, qd, qdr, qddr, (0.0, 0.0, -9.81))
           + 2 * ref_torque(chain, q, qd, qdr2, qddr2, (0.0, 0.0, -4.905)))
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-11)
    # the load (a point mass at the end effector) enters linearly: tau(m) - tau(0) = m Y_L exactly,
    # Y_L from the column of a unit point mass at p_ee on the tip link
    pee = tuple(kin_at(chain, q, 0.0)[C.K_PEE : C.K_PEE + 3])
    rr = np.dot(pee, pee)
    dJ = tuple(tuple(float(v) for v in row) for row in (rr * np.eye(3) - np.outer(pee, pee)))
    col = np.zeros(n)
    chain_reference_column(kin_at(chain, q, 0.0), qd, qdr, qddr, G_BODY, tip, 1.0, pee, dJ, col)
    for m in (0.25, 0.7, 1.3):
        diff = ref_torque(chain, q, qd, qdr, qddr, m_load=m) - ref_torque(chain, q, qd, qdr, qddr, m_load=0.0)
        np.testing.assert_allclose(diff, m * col, rtol=1e-10, atol=1e-12)
    # a link's column for a change of its mass (the CoM fixed): the whole link inertia scales
    for k in range(n):
        b = C.CHAIN_HEAD + k * C.CHAIN_STRIDE
        m_k = chain[b + C.CJ_MASS]
        if m_k <= 0.0:
            continue
        kin = kin_at(chain, q, 0.0)
        kb = C.KIN_HEAD + k * C.KIN_STRIDE
        h_k = tuple(kin[kb + C.KL_H : kb + C.KL_H + 3] / m_k)
        J_k = kin[kb + C.KL_J : kb + C.KL_J + 9].reshape(3, 3) / m_k
        col = np.zeros(n)
        chain_reference_column(kin, qd, qdr, qddr, G_BODY, k, 1.0, h_k,
                               tuple(tuple(float(v) for v in row) for row in J_k), col)
        heavier = chain.copy()
        heavier[b + C.CJ_MASS] = 1.5 * m_k
        heavier[b + C.CJ_INERTIA : b + C.CJ_INERTIA + 9] *= 1.5
        t1 = ref_torque(heavier, q, qd, qdr, qddr, m_load=0.0)
        t0 = ref_torque(chain, q, qd, qdr, qddr, m_load=0.0)
        np.testing.assert_allclose(t1 - t0, 0.5 * m_k * col, rtol=1e-10, atol=1e-12)
        assert np.all(col[k + 1 :] == 0.0)
