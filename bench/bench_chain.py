"""The general chain (model/chain.py) against the 2-link closed forms (model/arm.py, the test oracle).

Prints the median (over repeated runs) of ns per evaluation of what ``paper_derivative`` evaluates
of the arm (positions, partials, J_tot, J_dot omega, tau_arm, M, bias): the closed forms; the
general functions called one by one; ``chain_plant_terms`` (one pass; the paper arm is planar, so
its planar fast path); and ``chain_plant_terms`` on the same arm packed without the coordinate-axis
flags (the general path, ``chain_paper_terms``). Then the paper derivative with the closed forms
(``oracle_paper_derivative``, the same rotor wrench) and the compiled one (``paper_derivative``);
the floating-base assemble + solve; and the same for a 6-joint arm. Each timed function loops
inside compiled code (the angles change every call, so nothing is hoisted) and returns a checksum.
The paper vehicle's numbers come from the shipped config (``load_config()``) with a 0.2 kg load.

Run: ``.venv/bin/python bench/bench_chain.py``
"""

from __future__ import annotations

import math
import time

import numpy as np

from aeromanip._jit import entry
from aeromanip.config.loader import load_config
from aeromanip.model import arm as A
from aeromanip.model import chain as C
from aeromanip.model import layout as L
from aeromanip.model.full_plant import WS_FULL, full_derivative
from aeromanip.model.linalg import cross
from aeromanip.model.paper_plant import N_DIST, WS_PAPER, paper_derivative
from aeromanip.model.params import build_params
from aeromanip.model.rotors import acting_wrench
from aeromanip.quat import rotmat
from aeromanip.vehicle.spec import ArmSpec, JointSpec

REPS = 20_000
RUNS = 7


@entry
def closed_arm_terms(par_o, th0, thd, w, q, reps):
    s = 0.0
    R = rotmat(q)
    g = par_o[A.P_G]
    for i in range(reps):
        th = (th0[0] + 1e-7 * i, th0[1])
        trig = A.arm_trig(th)
        rho = A.arm_positions(trig, par_o)
        drho = A.arm_position_partials(trig, par_o)
        m_t = A.arm_mass(par_o)
        J = A.inertia_total(trig, par_o, rho)
        tau_arm = A.arm_gravity_torque(R, A.arm_com(par_o, rho), m_t, g)
        jdw = A.inertia_rate_times(trig, par_o, rho, drho, thd, w)
        m11, m12, m22 = A.arm_mass_matrix(trig, par_o)
        b0, b1 = A.arm_bias(trig, thd, A.gravity_in_body(R, g), par_o, drho)
        s += J[1][2] + tau_arm[0] + jdw[1] + m12 + b0 + b1 + m11 + m22
    return s


@entry
def general_arm_terms(chain, g, m_load, th0, thd, w, q, kin, fs, M, b, reps):
    s = 0.0
    R = rotmat(q)
    gb = (-g * R[2][0], -g * R[2][1], -g * R[2][2])
    th = th0
    base = th[0]
    for i in range(reps):
        th[0] = base + 1e-7 * i
        C.chain_fk(chain, th, m_load, kin)
        J = C.chain_inertia(kin)
        tau_arm = C.chain_gravity_torque(kin, gb)
        jdw = C.chain_inertia_rate_times(kin, thd, w)
        C.chain_mass_matrix(kin, M)
        C.chain_bias(kin, thd, gb, fs, b)
        s += J[1][2] + tau_arm[0] + jdw[1] + M[1] + b[0] + b[1 % b.size] + M[0] + M[M.size - 1]
    th[0] = base
    return s


@entry
def fused_arm_terms(chain, g, m_load, th0, thd, w, q, kin, fs, M, b, reps):
    s = 0.0
    R = rotmat(q)
    gb = (-g * R[2][0], -g * R[2][1], -g * R[2][2])
    th = th0
    base = th[0]
    for i in range(reps):
        th[0] = base + 1e-7 * i
        J, h, jdw = C.chain_plant_terms(chain, th, thd, w, gb, m_load, kin, M, b, fs)
        tau_arm = cross(h, gb)
        s += J[1][2] + tau_arm[0] + jdw[1] + M[1] + b[0] + b[1 % b.size] + M[0] + M[M.size - 1]
    th[0] = base
    return s


@entry
def loop_oracle_paper(x, f_cmd, tau_j, dist, par, par_o, dx, reps):
    """The closed-form paper derivative with the compiled plant's rotor wrench (rotors along +z_b)."""
    s = 0.0
    base = x[L.X_TH]
    xr = L.x_rotor(2)
    for i in range(reps):
        x[L.X_TH] = base + 1e-7 * i
        F, tau = acting_wrench(x, f_cmd, par, xr, dx)
        A.oracle_paper_derivative(x, F[2], tau, tau_j, dist, par_o, dx)
        s += dx[L.X_W] + dx[L.x_thd(2)]
    x[L.X_TH] = base
    return s


@entry
def loop_paper(x, f_cmd, tau_j, dist, par, dx, ws, reps):
    s = 0.0
    base = x[L.X_TH]
    for i in range(reps):
        x[L.X_TH] = base + 1e-7 * i
        paper_derivative(x, f_cmd, tau_j, dist, par, dx, ws)
        s += dx[L.X_W] + dx[L.x_thd(2)]
    x[L.X_TH] = base
    return s


@entry
def loop_full(x, f_cmd, tau_j, dist, par, dx, ws, reps):
    s = 0.0
    base = x[L.X_TH]
    for i in range(reps):
        x[L.X_TH] = base + 1e-7 * i
        full_derivative(x, f_cmd, tau_j, dist, par, dx, ws)
        s += dx[L.X_W] + dx[L.x_thd(2)]
    x[L.X_TH] = base
    return s


@entry
def loop_floating(chain, th, thd, m_load, m_h, Jh, u, w, gb, tj, kin, fs, M, r, reps):
    s = 0.0
    n = int(chain[C.C_N])
    base = th[0]
    z = (0.0, 0.0, 0.0)
    for i in range(reps):
        th[0] = base + 1e-7 * i
        C.chain_fk(chain, th, m_load, kin)
        C.chain_floating_assemble(kin, m_h, Jh, u, w, thd, gb, z, z, tj, fs, M, r)
        C.solve_spd(M, r, 6 + n)
        s += r[3] + r[6]
    th[0] = base
    return s


def median_ns(fn, *args) -> float:
    fn(*args[:-1], 10)  # compile / warm
    times = []
    for _ in range(RUNS):
        t0 = time.perf_counter_ns()
        fn(*args)
        times.append((time.perf_counter_ns() - t0) / args[-1])
    return float(np.median(times))


def six_joint_arm() -> ArmSpec:
    rng = np.random.default_rng(3)
    joints = []
    for k in range(6):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        a = rng.normal(size=3)
        joints.append(JointSpec(f"j{k}", tuple(rng.uniform(-0.1, 0.1, 3)), tuple(rng.uniform(-1, 1, 3)),
                                tuple(a / np.linalg.norm(a)), -math.inf, math.inf, 10.0, f"l{k}", 0.3,
                                tuple(rng.uniform(-0.05, 0.05, 3)),
                                tuple(tuple(row) for row in Q @ np.diag([2e-3, 3e-3, 4e-3]) @ Q.T)))
    return ArmSpec((0.0, 0.0, -0.05), tuple(joints), 5, (0.0, 0.1, 0.0))


def main() -> None:
    cfg = load_config()  # the paper vehicle
    par = build_params(cfg)
    par_o = A.oracle_params(cfg)
    par[L.P_M_LOAD] = par_o[A.P_M_LOAD] = 0.2
    g, m_load = par[L.P_G], 0.2
    ch = par[L.P_CHAIN : L.P_CHAIN + C.CHAIN_SIZE].copy()
    ch_gen = ch.copy()  # the same arm without the coordinate-axis flags: the general path
    ch_gen[C.CHAIN_HEAD + C.CJ_AXIS_IDX :: C.CHAIN_STRIDE] = -1.0
    assert C.chain_planar_axis(ch) == 0 and C.chain_planar_axis(ch_gen) == -1
    kin, fs, M, b = np.zeros(C.KIN_SIZE), np.zeros(48), np.zeros(64), np.zeros(8)
    th, thd = np.array([-1.2, 2.5]), np.array([0.5, -0.7])
    w = (0.1, -0.2, 0.3)
    q = np.array([0.99, 0.05, -0.08, 0.02])
    q /= np.linalg.norm(q)

    print(f"ns per evaluation, median of {RUNS} runs of {REPS}")
    t_c = median_ns(closed_arm_terms, par_o, th, thd, w, q, REPS)
    t_g = median_ns(general_arm_terms, ch, g, m_load, th, thd, w, q, kin, fs, M[:4], b[:2], REPS)
    t_fg = median_ns(fused_arm_terms, ch_gen, g, m_load, th, thd, w, q, kin, fs, M[:4], b[:2], REPS)
    t_fu = median_ns(fused_arm_terms, ch, g, m_load, th, thd, w, q, kin, fs, M[:4], b[:2], REPS)
    print(f"paper arm terms   closed forms {t_c:8.1f}   separate calls {t_g:8.1f} ({t_g / t_c:.2f}x)   "
          f"chain_plant_terms general {t_fg:8.1f} ({t_fg / t_c:.2f}x)   planar {t_fu:8.1f} ({t_fu / t_c:.2f}x)")

    n_rot = int(par[L.P_N_ROT])
    x = np.zeros(L.state_size(n_rot, 2))
    x[L.X_Q : L.X_Q + 4] = q
    x[L.X_W : L.X_W + 3] = w
    x[L.X_TH : L.X_TH + 2] = th
    x[L.x_thd(2) : L.x_thd(2) + 2] = thd
    x[L.x_rotor(2) : L.x_rotor(2) + n_rot] = 6.0
    f_cmd = np.full(n_rot, 6.0)
    tau_j, dist, dx = np.array([0.5, -0.2]), np.zeros(N_DIST), np.zeros_like(x)
    ws = np.zeros(max(WS_PAPER, WS_FULL))
    t_p = median_ns(loop_oracle_paper, x, f_cmd, tau_j, dist, par, par_o, dx, REPS)
    t_gp = median_ns(loop_paper, x, f_cmd, tau_j, dist, par, dx, ws, REPS)
    print(f"paper derivative  closed forms {t_p:8.1f}   paper_derivative (planar chain) {t_gp:8.1f}   "
          f"ratio {t_gp / t_p:.2f}")
    t_f = median_ns(loop_full, x, f_cmd, tau_j, dist, par, dx, ws, REPS)
    Jh = ((0.166, 0.0, 0.0), (0.0, 0.166, 0.0), (0.0, 0.0, 0.33))
    u, gb = (0.1, 0.2, -0.1), (0.5, -0.3, -9.79)
    t_fl = median_ns(loop_floating, ch, th, thd, 0.2, 3.0, Jh, u, w, gb, tau_j, kin, fs, M, b, REPS)
    print(f"floating base     full_derivative {t_f:8.1f}   chain fk+assemble+solve (8x8) {t_fl:8.1f}")

    ch6 = C.pack_chain(six_joint_arm())
    th6, thd6, tj6 = np.linspace(-1.0, 1.0, 6), np.linspace(0.5, -0.5, 6), np.zeros(6)
    M6, r6 = np.zeros(144), np.zeros(12)
    t_g6 = median_ns(general_arm_terms, ch6, g, m_load, th6, thd6, w, q, kin, fs, M6[:36], r6[:6], REPS)
    t_fl6 = median_ns(loop_floating, ch6, th6, thd6, 0.2, 3.0, Jh, u, w, gb, tj6, kin, fs, M6, r6, REPS)
    print(f"6-joint arm       general terms {t_g6:8.1f}   fk+floating assemble+solve (12x12) {t_fl6:8.1f}")


if __name__ == "__main__":
    main()
