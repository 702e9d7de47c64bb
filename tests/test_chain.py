"""The compiled general chain (model/chain.py) against independent truths: today's 2-link closed
forms and pre-chain exact floating-base system (model/arm.py, the oracle) to 1e-12, finite
differences and a kinetic energy from finite-difference velocities for a random 7-joint arm with
skew axes, origin rotations and full inertias, and energy / momentum conservation under RK4."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.config.schema import Arm, Link
from aeromanip.model import arm as A
from aeromanip.model import chain as C
from aeromanip.model.paper_plant import D_FORCE, D_TORQUE, D_WIND, N_DIST
from aeromanip.quat import quat_derivative, rotate_inv, rotmat
from aeromanip.vehicle.paper_arm import paper_arm_spec
from aeromanip.vehicle.spec import ArmSpec, JointSpec
from helpers import random_unit_quats, rodrigues, skew

TOL = 1e-12  # against the closed forms, relative to each quantity's scale (or absolute below 1)


def close(a, b, tol=TOL) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.abs(b).max()) if b.size else 1.0)
    err = float(np.abs(a - b).max()) if b.size else 0.0
    assert err <= tol * scale, f"error {err:.3e} > {tol:.1e} * {scale:.3g}"


# ------------------------------------------------------------------ the paper arm, random


def random_paper(rng: np.random.Generator):
    """A random paper arm (link masses, lengths, CoMs, principal inertias, pivot, limits) as the
    config section ``Arm``, the closed forms' parameter vector (the layout of model/arm.py's
    ``oracle_params``, ``A.P_*``) filled by hand from the same numbers, and the chain packed from
    :func:`paper_arm_spec`."""
    par = np.zeros(A.N_OPAR)
    links = []
    for P_M, P_L, P_LC, P_JC in ((A.P_M1, A.P_L1, A.P_LC1, A.P_JC1), (A.P_M2, A.P_L2, A.P_LC2, A.P_JC2)):
        length = rng.uniform(0.1, 0.6)
        a, b, c = rng.uniform(1e-4, 0.02, 3)
        link = Link(mass=rng.uniform(0.05, 1.0), length=length, com=rng.uniform(0.0, length),
                    inertia=(b + c, a + c, a + b))
        par[P_M], par[P_L], par[P_LC] = link.mass, link.length, link.com
        par[P_JC : P_JC + 3] = link.inertia
        links.append(link)
    arm = Arm(pivot=tuple(rng.uniform(-0.1, 0.1, 3)), link1=links[0], link2=links[1],
              torque_limit=tuple(rng.uniform(1.0, 5.0, 2)))
    par[A.P_PIVOT : A.P_PIVOT + 3] = arm.pivot
    par[A.P_TAU_J_MAX : A.P_TAU_J_MAX + 2] = arm.torque_limit
    B = rng.normal(size=(3, 3))
    par[A.P_J_HEXA : A.P_J_HEXA + 9] = (0.05 * B @ B.T + 0.1 * np.eye(3)).ravel()
    par[A.P_M_HEXA] = rng.uniform(1.0, 4.0)
    par[A.P_G] = 9.81
    par[A.P_M_LOAD] = rng.choice([0.0, rng.uniform(0.05, 0.5)])
    par[A.P_DRAG_LIN] = rng.uniform(0.0, 0.5)
    par[A.P_DRAG_ROT] = rng.uniform(0.0, 0.05)
    return arm, par, C.pack_chain(paper_arm_spec(arm))


def test_paper_arm_spec_packs_the_config() -> None:
    arm, par, ch = random_paper(np.random.default_rng(1))
    spec = paper_arm_spec(arm)
    assert spec.n_joints == 2 and spec.tip_link == 1
    assert spec.joints[1].origin_xyz == (0.0, arm.link1.length, 0.0)
    assert spec.tip_offset == (0.0, arm.link2.length, 0.0)
    assert spec.joints[0].com == (0.0, arm.link1.com, 0.0)
    assert spec.joints[1].inertia[1][1] == arm.link2.inertia[1]
    assert ch.shape == (C.CHAIN_SIZE,)
    assert ch[C.C_N] == 2.0
    assert np.all(np.isinf(ch[C.CHAIN_HEAD + C.CJ_UPPER :: C.CHAIN_STRIDE][:2]))
    assert C.chain_torque_sat(ch, 1, 1e3) == arm.torque_limit[1]
    assert C.chain_torque_sat(ch, 0, -1e3) == -arm.torque_limit[0]


def test_layout_offsets_are_contiguous() -> None:
    for decl in (C.CHAIN_HEADER, C.CHAIN_JOINT, C.KIN_HEADER, C.KIN_LINK):
        off, size = C.layout_offsets(decl)
        assert size == sum(w for _, w, _, _ in decl)
        ends = sorted((off[name], off[name] + w) for name, w, _, _ in decl)
        assert all(e0 == s1 for (_, e0), (s1, _) in zip(ends, ends[1:], strict=False))


def test_paper_arm_equals_closed_forms() -> None:
    """positions, m_t, zeta, J_tot, dJ/dtheta_1,2, J_dot omega, tau_arm, EE Jacobian, M and bias."""
    rng = np.random.default_rng(11)
    kin = np.zeros(C.KIN_SIZE)
    fs = np.zeros(6 * 8)
    M = np.zeros(4)
    b = np.zeros(2)
    Jee = np.zeros(6)
    worst = 0.0
    for q in random_unit_quats(rng, 60):
        _, par, ch = random_paper(rng)
        th = rng.uniform(-np.pi, np.pi, 2)
        thd = rng.normal(0.0, 2.0, 2)
        w = tuple(rng.normal(0.0, 1.0, 3))
        R = rotmat(q)
        gb = A.gravity_in_body(R, par[A.P_G])
        C.chain_fk(ch, th, par[A.P_M_LOAD], kin)
        trig = A.arm_trig(th)
        rho = A.arm_positions(trig, par)
        drho = A.arm_position_partials(trig, par)
        kv = C.kin_views(kin)
        close(kv["p"], rho[:2])
        close(kv["p_ee"], rho[2])
        m_t = A.arm_mass(par)
        close(C.chain_mass(kin), m_t)
        close(C.chain_com(kin), A.arm_com(par, rho))
        Jh = par[A.P_J_HEXA : A.P_J_HEXA + 9].reshape(3, 3)
        close(Jh + np.array(C.chain_inertia(kin)), A.inertia_total(trig, par, rho))
        D = A.inertia_partials(trig, par, rho, drho)
        for j in range(2):
            close(C.chain_inertia_partial(kin, j), D[j])
        close(C.chain_inertia_rate_times(kin, thd, w), A.inertia_rate_times(trig, par, rho, drho, thd, w))
        close(C.chain_gravity_torque(kin, gb), A.arm_gravity_torque(R, A.arm_com(par, rho), m_t, par[A.P_G]))
        C.chain_ee_jacobian(kin, Jee)
        close(Jee.reshape(3, 2), np.column_stack([drho[0][2], drho[1][2]]))
        C.chain_mass_matrix(kin, M)
        m11, m12, m22 = A.arm_mass_matrix(trig, par)
        close(M, [m11, m12, m12, m22])
        C.chain_bias(kin, thd, gb, fs, b)
        ref = A.arm_bias(trig, thd, gb, par, drho)
        close(b, ref)
        worst = max(worst, float(np.abs(b - ref).max()) / max(1.0, float(np.abs(ref).max())))
    assert worst < TOL


def test_paper_floating_base_equals_full_plant() -> None:
    """(6 + n) x (6 + n) mass matrix and r = Q - h against the pre-chain exact 2-link closed forms
    (model/arm.py ``oracle_full_assemble``) at random states."""
    rng = np.random.default_rng(12)
    kin = np.zeros(C.KIN_SIZE)
    fs = np.zeros(6 * 8)
    M = np.zeros(A.N_GEN * A.N_GEN)
    r = np.zeros(A.N_GEN)
    Mref = np.zeros(A.N_GEN * A.N_GEN)
    rref = np.zeros(A.N_GEN)
    for q in random_unit_quats(rng, 60):
        _, par, ch = random_paper(rng)
        x = np.zeros(A.N_X)
        x[A.X_V : A.X_V + 3] = rng.normal(0.0, 2.0, 3)
        x[A.X_Q : A.X_Q + 4] = q
        x[A.X_W : A.X_W + 3] = rng.normal(0.0, 1.5, 3)
        x[A.X_TH : A.X_TH + 2] = rng.uniform(-np.pi, np.pi, 2)
        x[A.X_THD : A.X_THD + 2] = rng.normal(0.0, 2.0, 2)
        f_tot = rng.uniform(0.0, 60.0)
        tau_rot = rng.normal(0.0, 1.0, 3)
        tau_j = rng.normal(0.0, 4.0, 2)
        dist = rng.normal(0.0, 1.0, N_DIST)
        A.oracle_full_assemble(x, f_tot, tau_rot, tau_j, dist, par, Mref, rref)
        # the loads on the body at O_h, as assemble forms them
        v = x[A.X_V : A.X_V + 3]
        w = x[A.X_W : A.X_W + 3]
        fw = -par[A.P_DRAG_LIN] * (v - dist[D_WIND : D_WIND + 3]) + dist[D_FORCE : D_FORCE + 3]
        f_body = np.array(rotate_inv(q, fw)) + np.array([0.0, 0.0, f_tot])
        tau_body = tau_rot - par[A.P_DRAG_ROT] * w + dist[D_TORQUE : D_TORQUE + 3]
        tj = np.array([C.chain_torque_sat(ch, k, tau_j[k]) for k in range(2)])
        u = rotate_inv(q, v)
        gb = rotate_inv(q, (0.0, 0.0, -par[A.P_G]))
        C.chain_fk(ch, x[A.X_TH : A.X_TH + 2], par[A.P_M_LOAD], kin)
        Jh = tuple(tuple(row) for row in par[A.P_J_HEXA : A.P_J_HEXA + 9].reshape(3, 3))
        C.chain_floating_assemble(kin, par[A.P_M_HEXA], Jh, u, tuple(w), x[A.X_THD : A.X_THD + 2], gb,
                                  tuple(f_body), tuple(tau_body), tj, fs, M, r)
        close(M, Mref)
        close(r, rref)


# ------------------------------------------------------------------ a random 7-joint arm


def random_chain(rng: np.random.Generator, n: int = 7, tip: int | None = None) -> ArmSpec:
    joints = []
    for k in range(n):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        a, b, c = rng.uniform(1e-3, 0.02, 3)
        inertia = Q @ np.diag([b + c, a + c, a + b]) @ Q.T  # a real body's moments, rotated: full
        axis = rng.normal(size=3)
        joints.append(
            JointSpec(
                name=f"j{k}", origin_xyz=tuple(rng.uniform(-0.15, 0.15, 3)),
                origin_rpy=tuple(rng.uniform(-np.pi, np.pi, 3)),
                axis=tuple(axis / np.linalg.norm(axis)), lower=-np.inf, upper=np.inf, torque_limit=10.0,
                link_name=f"l{k}", mass=rng.uniform(0.1, 1.0), com=tuple(rng.uniform(-0.1, 0.1, 3)),
                inertia=tuple(tuple(row) for row in inertia),
            )
        )
    return ArmSpec(pivot=tuple(rng.uniform(-0.1, 0.1, 3)), joints=tuple(joints), tip_link=n - 1 if tip is None else tip,
                   tip_offset=tuple(rng.uniform(-0.1, 0.1, 3)))


def fk(ch, th, m_load=0.0):
    kin = np.zeros(C.KIN_SIZE)
    C.chain_fk(ch, np.asarray(th, dtype=float), m_load, kin)
    return kin


def vee(S) -> np.ndarray:
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2.0


def test_fk_frames_follow_the_urdf_convention() -> None:
    """One joint with origin rpy (0, 0, pi/2) and axis x: in the body the axis is +y and the link
    turns about it; the CoM and tip follow Rz(pi/2) Rx(theta) (closed form)."""
    j = JointSpec("j", (0.1, 0.2, 0.3), (0.0, 0.0, np.pi / 2), (1.0, 0.0, 0.0), -1.0, 1.0, 1.0, "l", 0.5,
                  (0.0, 0.2, 0.0), ((1e-3, 0.0, 0.0), (0.0, 2e-3, 0.0), (0.0, 0.0, 3e-3)))
    arm = ArmSpec((0.01, 0.0, -0.05), (j,), 0, (0.0, 0.4, 0.0))
    th = 0.7
    kv = C.kin_views(fk(C.pack_chain(arm), [th]))
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    Rk = Rz @ rodrigues((1.0, 0.0, 0.0), th)
    o = np.array([0.01, 0.0, -0.05]) + np.array([0.1, 0.2, 0.3])
    close(kv["a"][0], [0.0, 1.0, 0.0], 1e-15)
    close(kv["R"][0], Rk, 1e-15)
    close(kv["p"][0], o + Rk @ [0.0, 0.2, 0.0], 1e-15)
    close(kv["p_ee"], o + Rk @ [0.0, 0.4, 0.0], 1e-15)
    # -x direction of the link (0.2 along the link's y) becomes (-0.2 cos th, 0, 0.2 sin th)... check numerically
    close(kv["p"][0] - o, [-0.2 * np.cos(th), 0.0, 0.2 * np.sin(th)], 1e-15)


H = 1e-5  # central differences: truncation h^2/6 |f'''| ~ 2e-11, roundoff eps |f| / h ~ 2e-11


@pytest.mark.parametrize("tip", [6, 4])
def test_partials_and_ee_jacobian_against_finite_differences(tip: int) -> None:
    rng = np.random.default_rng(21 + tip)
    ch = C.pack_chain(random_chain(rng, 7, tip))
    Jee = np.zeros(3 * 7)
    for _ in range(5):
        th = rng.uniform(-np.pi, np.pi, 7)
        m_load = rng.uniform(0.0, 0.5)
        kin = fk(ch, th, m_load)
        C.chain_ee_jacobian(kin, Jee)
        thd = rng.normal(size=7)
        w = rng.normal(size=3)
        jdw = np.zeros(3)
        for j in range(7):
            e = np.zeros(7)
            e[j] = H
            kp, km = fk(ch, th + e, m_load), fk(ch, th - e, m_load)
            dJ = (np.array(C.chain_inertia(kp)) - np.array(C.chain_inertia(km))) / (2 * H)
            close(C.chain_inertia_partial(kin, j), dJ, 1e-9)
            dp = (C.kin_views(kp)["p_ee"] - C.kin_views(km)["p_ee"]) / (2 * H)
            close(Jee.reshape(3, 7)[:, j], dp, 1e-9)
            jdw += thd[j] * dJ @ w
        assert np.all(Jee.reshape(3, 7)[:, tip + 1 :] == 0.0)
        close(C.chain_inertia_rate_times(kin, thd, tuple(w)), jdw, 1e-9)


def kinetic_energy_fd(arm: ArmSpec, ch, th, m_load, m_h, Jh, u, w, thd) -> float:
    """Kinetic energy of body + links + load from finite-difference velocities of the FK poses
    (no CRBA): link CoM velocity u + w x p + dp/ds, angular w + vee(dR/ds R^T), s along thd."""
    kin = fk(ch, th, m_load)
    kp, km = fk(ch, th + H * thd, m_load), fk(ch, th - H * thd, m_load)
    v0, vp, vm = C.kin_views(kin), C.kin_views(kp), C.kin_views(km)
    T = 0.5 * m_h * u @ u + 0.5 * w @ Jh @ w
    for k, j in enumerate(arm.joints):
        R = v0["R"][k]
        vel = u + np.cross(w, v0["p"][k]) + (vp["p"][k] - vm["p"][k]) / (2 * H)
        Om = w + vee((vp["R"][k] - vm["R"][k]) / (2 * H) @ R.T)
        T += 0.5 * j.mass * vel @ vel + 0.5 * Om @ R @ np.array(j.inertia) @ R.T @ Om
    vel = u + np.cross(w, v0["p_ee"]) + (vp["p_ee"] - vm["p_ee"]) / (2 * H)
    return T + 0.5 * m_load * vel @ vel


def floating(ch, kin, m_h, Jh, u, w, thd, gb, n, f=(0.0,) * 3, tau=(0.0,) * 3, tj=None):
    N = 6 + n
    M, r, fs = np.zeros(N * N), np.zeros(N), np.zeros(6 * max(n, 1))
    C.chain_floating_assemble(kin, m_h, tuple(tuple(row) for row in Jh), tuple(u), tuple(w), np.asarray(thd, float),
                              tuple(gb), tuple(f), tuple(tau), np.zeros(n) if tj is None else tj, fs, M, r)
    return M.reshape(N, N), r


def test_mass_matrices_against_fd_kinetic_energy_and_blocks() -> None:
    rng = np.random.default_rng(31)
    arm = random_chain(rng, 7, 6)
    ch = C.pack_chain(arm)
    n = 7
    m_h = 2.5
    B = rng.normal(size=(3, 3))
    Jh = 0.05 * B @ B.T + 0.1 * np.eye(3)
    Mf = np.zeros(n * n)
    for _ in range(4):
        th = rng.uniform(-np.pi, np.pi, n)
        m_load = rng.uniform(0.0, 0.5)
        kin = fk(ch, th, m_load)
        M, _ = floating(ch, kin, m_h, Jh, np.zeros(3), np.zeros(3), np.zeros(n), np.zeros(3), n)
        close(M, M.T, 1e-15)
        assert np.linalg.eigvalsh(M).min() > 0.0
        for _ in range(5):
            nu = rng.normal(size=6 + n)
            T = kinetic_energy_fd(arm, ch, th, m_load, m_h, Jh, nu[:3], nu[3:6], nu[6:])
            close(0.5 * nu @ M @ nu, T, 1e-9)
        # blocks: m_tot I, J_tot, -m_arm [zeta x], the fixed-base M
        m_arm = C.chain_mass(kin)
        assert m_arm == pytest.approx(sum(j.mass for j in arm.joints) + m_load, rel=1e-15)
        close(M[:3, :3], (m_h + m_arm) * np.eye(3))
        close(M[3:6, 3:6], Jh + np.array(C.chain_inertia(kin)))
        close(M[:3, 3:6], -m_arm * skew(C.chain_com(kin)))
        C.chain_mass_matrix(kin, Mf)
        close(M[6:, 6:], Mf.reshape(n, n))
        assert np.linalg.eigvalsh(Mf.reshape(n, n)).min() > 0.0
        # u rows of the joint columns: d(m_arm zeta)/d theta_j
        for j in range(n):
            e = np.zeros(n)
            e[j] = H
            dh = (np.array(C.chain_first_moment(fk(ch, th + e, m_load)))
                  - np.array(C.chain_first_moment(fk(ch, th - e, m_load)))) / (2 * H)
            close(M[:3, 6 + j], dh, 1e-9)


def test_fixed_base_bias_is_lagrangian() -> None:
    """``b_i = sum_jk (dM_ij/dth_k - 1/2 dM_jk/dth_i) thd_j thd_k + dV/dth_i`` with
    ``V = -g_body . (m_arm zeta)``, derivatives by central differences of the CRBA M and of FK."""
    rng = np.random.default_rng(41)
    n = 6
    ch = C.pack_chain(random_chain(rng, n))
    Mk = np.zeros(n * n)
    fs = np.zeros(6 * n)
    b = np.zeros(n)

    def Mof(th, ml):
        C.chain_mass_matrix(fk(ch, th, ml), Mk)
        return Mk.reshape(n, n).copy()

    for _ in range(4):
        th = rng.uniform(-np.pi, np.pi, n)
        thd = rng.normal(0.0, 2.0, n)
        gb = rng.normal(0.0, 5.0, 3)
        ml = rng.uniform(0.0, 0.5)
        dM = np.zeros((n, n, n))  # dM[k] = dM/dth_k
        G = np.zeros(n)
        for k in range(n):
            e = np.zeros(n)
            e[k] = H
            dM[k] = (Mof(th + e, ml) - Mof(th - e, ml)) / (2 * H)
            hp = np.array(C.chain_first_moment(fk(ch, th + e, ml)))
            hm = np.array(C.chain_first_moment(fk(ch, th - e, ml)))
            G[k] = -gb @ (hp - hm) / (2 * H)
        c = np.einsum("kij,j,k->i", dM, thd, thd) - 0.5 * np.einsum("ijk,j,k->i", dM, thd, thd)
        C.chain_bias(fk(ch, th, ml), thd, tuple(gb), fs, b)
        close(b, c + G, 1e-8)


def test_bare_chain_is_the_rigid_body() -> None:
    rng = np.random.default_rng(51)
    ch = C.pack_chain(None)
    assert ch[C.C_N] == 0.0
    kin = fk(ch, np.zeros(0), 0.3)
    assert C.chain_mass(kin) == 0.0
    assert C.chain_com(kin) == (0.0, 0.0, 0.0)
    assert np.all(np.array(C.chain_inertia(kin)) == 0.0)
    m_h = 3.0
    B = rng.normal(size=(3, 3))
    Jh = 0.05 * B @ B.T + 0.1 * np.eye(3)
    u, w, gb, f, tau = (rng.normal(size=3) for _ in range(5))
    M, r = floating(ch, kin, m_h, Jh, u, w, np.zeros(0), gb, 0, f, tau)
    close(M, np.block([[m_h * np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), Jh]]), 1e-15)
    close(r, np.concatenate([f + m_h * gb - m_h * np.cross(w, u), tau - np.cross(w, Jh @ w)]), 1e-14)


# ------------------------------------------------------------------ fast paths and the fused paper terms


def coordinate_axis_chain(rng: np.random.Generator, n: int = 7) -> ArmSpec:
    """Axes exactly +-e_x, +-e_y, +-e_z (the packed flags' fast rotation), origin rotations that
    are the identity on every other joint, inertias diagonal on every third."""
    base = random_chain(rng, n)
    joints = []
    for k, j in enumerate(base.joints):
        axis = np.zeros(3)
        axis[k % 3] = 1.0 if k % 2 == 0 else -1.0
        rpy = (0.0, 0.0, 0.0) if k % 2 == 0 else j.origin_rpy
        diag = tuple(tuple(float(v) for v in row) for row in np.diag(np.diag(j.inertia)))
        inertia = diag if k % 3 == 0 else j.inertia
        joints.append(JointSpec(j.name, j.origin_xyz, rpy, tuple(axis), j.lower, j.upper, j.torque_limit, j.link_name,
                                j.mass, j.com, inertia))
    return ArmSpec(base.pivot, tuple(joints), base.tip_link, base.tip_offset)


def fk_reference(arm: ArmSpec, th, m_load: float):
    """Plain numpy FK of the URDF convention: ``R_k = R_{k-1} Rz Ry Rx(rpy_k) Rot(axis_k, th_k)``,
    ``o_k = o_{k-1} + R_{k-1} xyz_k``; per link R, o, a, p and J about O_h (load on the tip)."""
    R, o = np.eye(3), np.array(arm.pivot, dtype=float)
    out = []
    for k, j in enumerate(arm.joints):
        Ro = C.rpy_matrix(j.origin_rpy)
        o = o + R @ np.array(j.origin_xyz)
        a = R @ Ro @ np.array(j.axis)
        R = R @ Ro @ rodrigues(j.axis, th[k])
        p = o + R @ np.array(j.com)
        J = R @ np.array(j.inertia) @ R.T + j.mass * (p @ p * np.eye(3) - np.outer(p, p))
        if k == arm.tip_link:
            pe = o + R @ np.array(arm.tip_offset)
            J = J + m_load * (pe @ pe * np.eye(3) - np.outer(pe, pe))
        out.append((R, o, a, p, J))
    return out


def test_packed_flags_and_fast_rotations_equal_the_reference_fk() -> None:
    rng = np.random.default_rng(71)
    arm = coordinate_axis_chain(rng)
    ch = C.pack_chain(arm)
    for k in range(7):
        b = C.CHAIN_HEAD + k * C.CHAIN_STRIDE
        assert ch[b + C.CJ_AXIS_IDX] == k % 3 and ch[b + C.CJ_AXIS_SIGN] == (1.0 if k % 2 == 0 else -1.0)
        assert ch[b + C.CJ_ROT_ID] == (1.0 if k % 2 == 0 else 0.0)
        assert ch[b + C.CJ_DIAG] == (1.0 if k % 3 == 0 else 0.0)
    generic = C.pack_chain(random_chain(rng))
    assert np.all(generic[C.CHAIN_HEAD + C.CJ_AXIS_IDX :: C.CHAIN_STRIDE][:7] == -1.0)
    for spec, chn in ((arm, ch), (random_chain(np.random.default_rng(72)), None)):
        chn = C.pack_chain(spec) if chn is None else chn
        for _ in range(5):
            th = rng.uniform(-np.pi, np.pi, 7)
            m_load = rng.uniform(0.0, 0.5)
            kv = C.kin_views(fk(chn, th, m_load))
            for k, (R, o, a, p, J) in enumerate(fk_reference(spec, th, m_load)):
                close(kv["R"][k], R)
                close(kv["o"][k], o)
                close(kv["a"][k], a)
                close(kv["p"][k], p)
                close(kv["J"][k], J)


@pytest.mark.parametrize("which", ["paper", "coordinate", "random", "bare"])
def test_fused_paper_terms_equal_the_separate_calls(which: str) -> None:
    """chain_paper_terms = chain_fk + chain_mass_matrix + chain_bias + chain_inertia_rate_times
    (each pinned to the closed forms / finite differences above), to round-off, kin included."""
    rng = np.random.default_rng(81)
    for _ in range(20):
        if which == "paper":
            ch = random_paper(rng)[2]
        elif which == "bare":
            ch = C.pack_chain(None)
        else:
            ch = C.pack_chain(coordinate_axis_chain(rng) if which == "coordinate" else random_chain(rng))
        n = int(ch[C.C_N])
        th, thd = rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 2.0, n)
        w, gb = tuple(rng.normal(size=3)), tuple(rng.normal(0.0, 5.0, 3))
        m_load = rng.uniform(0.0, 0.5)
        kin_ref = fk(ch, th, m_load)
        M_ref, b_ref, fs_ref = np.zeros(n * n), np.zeros(n), np.zeros(6 * n)
        C.chain_mass_matrix(kin_ref, M_ref)
        C.chain_bias(kin_ref, thd, gb, fs_ref, b_ref)
        jdw_ref = C.chain_inertia_rate_times(kin_ref, thd, w)
        kin, M, b, fs = np.full(C.KIN_SIZE, np.nan), np.full(n * n, np.nan), np.full(n, np.nan), np.zeros(6 * n)
        J_arm, h_arm, jdw = C.chain_paper_terms(ch, th, thd, w, gb, m_load, kin, M, b, fs)
        used = C.kin_size(n)
        close(kin[:used], kin_ref[:used])
        close(M, M_ref)
        close(b, b_ref)
        close(fs, fs_ref)
        close(jdw, jdw_ref)
        close(J_arm, C.chain_inertia(kin_ref))
        close(h_arm, C.chain_first_moment(kin_ref))


# ------------------------------------------------------------------ conservation under RK4


def simulate(arm, ch, m_h, Jh, m_load, y0, g, dt, steps):
    """RK4 of y = [p (world), q, u, omega, theta, thd] with zero inputs; returns the final state."""
    n = arm.n_joints
    N = 6 + n
    M, r, fs, kin = np.zeros(N * N), np.zeros(N), np.zeros(6 * n), np.zeros(C.KIN_SIZE)
    Jt = tuple(tuple(row) for row in Jh)
    z3 = (0.0, 0.0, 0.0)
    tj = np.zeros(n)

    def deriv(y):
        q = y[3:7]
        u, w = y[7:10], y[10:13]
        C.chain_fk(ch, y[13 : 13 + n], m_load, kin)
        gb = rotate_inv(q, (0.0, 0.0, -g))
        C.chain_floating_assemble(kin, m_h, Jt, tuple(u), tuple(w), y[13 + n :], gb, z3, z3, tj, fs, M, r)
        C.solve_spd(M, r, N)
        return np.concatenate([np.array(rotmat(q)) @ u, quat_derivative(q, w), r[:6], y[13 + n :], r[6:]])

    y = y0.copy()
    for _ in range(steps):
        k1 = deriv(y)
        k2 = deriv(y + 0.5 * dt * k1)
        k3 = deriv(y + 0.5 * dt * k2)
        k4 = deriv(y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def invariants(arm, ch, m_h, Jh, m_load, y, g):
    """Energy (kinetic + potential), world linear momentum, world angular momentum about the CoM."""
    n = arm.n_joints
    q = y[3:7]
    R = np.array(rotmat(q / np.linalg.norm(q)))
    kin = fk(ch, y[13 : 13 + n], m_load)
    M, _ = floating(ch, kin, m_h, Jh, y[7:10], y[10:13], y[13 + n :], np.zeros(3), n)
    nu = y[7:]
    nu = np.concatenate([y[7:13], y[13 + n :]])
    p_body = M @ nu  # [linear momentum, angular momentum about O_h, ...] in body axes
    m_tot = m_h + C.chain_mass(kin)
    com = y[:3] + R @ np.array(C.chain_first_moment(kin)) / m_tot
    P = R @ p_body[:3]
    H_c = R @ p_body[3:6] + np.cross(y[:3] - com, P)
    E = 0.5 * nu @ M @ nu + m_tot * g * com[2]
    return E, P, H_c


def test_floating_base_conserves_energy_and_momentum_at_fourth_order() -> None:
    rng = np.random.default_rng(61)
    n = 6
    arm = random_chain(rng, n)
    ch = C.pack_chain(arm)
    m_h, m_load = 2.0, 0.3
    B = rng.normal(size=(3, 3))
    Jh = 0.05 * B @ B.T + 0.1 * np.eye(3)
    y0 = np.concatenate([rng.normal(size=3), random_unit_quats(rng, 1)[0], rng.normal(0.0, 0.5, 3),
                         rng.normal(0.0, 1.0, 3), rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 1.5, n)])
    t_end = 0.4
    for g in (0.0, 9.81):
        E0, P0, H0 = invariants(arm, ch, m_h, Jh, m_load, y0, g)
        errs = []
        for steps in (40, 80):
            y = simulate(arm, ch, m_h, Jh, m_load, y0, g, t_end / steps, steps)
            E, P, Hc = invariants(arm, ch, m_h, Jh, m_load, y, g)
            errs.append((abs(E - E0) / abs(E0), np.abs(P - P0).max() / np.abs(P0).max(),
                         np.abs(Hc - H0).max() / np.abs(H0).max()))
        e1, e2 = np.array(errs[0]), np.array(errs[1])
        assert e1[0] < 1e-5 and 10.0 < e1[0] / e2[0] < 24.0, (g, e1, e2)  # 4th order: ratio 16
        if g == 0.0:  # free flight: momenta conserved too
            assert np.all(e1[1:] < 1e-5) and np.all(10.0 < e1[1:] / e2[1:]), (e1, e2)
