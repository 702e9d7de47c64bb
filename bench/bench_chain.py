"""The general chain (model/chain.py) against today's 2-link closed forms (model/arm.py).

Prints the median (over repeated runs) of ns per evaluation of what ``paper_derivative`` evaluates
of the arm (positions, partials, J_tot, J_dot omega, tau_arm, M, bias), for the closed forms and
for the general functions on the same arm; the paper derivative itself with the closed forms and
with the general functions; the floating-base assemble + solve; and the same for a 6-joint arm.
Each timed function loops inside compiled code (the angles change every call, so nothing is
hoisted) and returns a checksum.

Run: ``.venv/bin/python bench/bench_chain.py``
"""

from __future__ import annotations

import math
import time

import numpy as np

from aeromanip._jit import entry
from aeromanip.config.schema import Arm, Link
from aeromanip.model import arm as A
from aeromanip.model import chain as C
from aeromanip.model import layout as L
from aeromanip.model.full_plant import WS_FULL, full_derivative
from aeromanip.model.linalg import cross, mat_add, mat_from_array, matvec, solve3, vec3
from aeromanip.model.paper_plant import D_FORCE, D_TORQUE, D_WIND, N_DIST, paper_derivative
from aeromanip.model.rotors import acting_wrench
from aeromanip.quat import quat, quat_derivative, rotmat
from aeromanip.vehicle.paper_arm import paper_arm_spec
from aeromanip.vehicle.spec import ArmSpec, JointSpec

REPS = 20_000
RUNS = 7


@entry
def closed_arm_terms(par, th0, thd, w, q, reps):
    s = 0.0
    R = rotmat(q)
    g = par[L.P_G]
    for i in range(reps):
        th = (th0[0] + 1e-7 * i, th0[1])
        trig = A.arm_trig(th)
        rho = A.arm_positions(trig, par)
        drho = A.arm_position_partials(trig, par)
        m_t = A.arm_mass(par)
        J = A.inertia_total(trig, par, rho)
        tau_arm = A.arm_gravity_torque(R, A.arm_com(par, rho), m_t, g)
        jdw = A.inertia_rate_times(trig, par, rho, drho, thd, w)
        m11, m12, m22 = A.arm_mass_matrix(trig, par)
        b0, b1 = A.arm_bias(trig, thd, A.gravity_in_body(R, g), par, drho)
        s += J[1][2] + tau_arm[0] + jdw[1] + m12 + b0 + b1 + m11 + m22
    return s


@entry
def general_arm_terms(chain, par, th0, thd, w, q, kin, fs, M, b, reps):
    s = 0.0
    R = rotmat(q)
    g = par[L.P_G]
    gb = (-g * R[2][0], -g * R[2][1], -g * R[2][2])
    th = th0
    base = th[0]
    for i in range(reps):
        th[0] = base + 1e-7 * i
        C.chain_fk(chain, th, par[L.P_M_LOAD], kin)
        J = C.chain_inertia(kin)
        tau_arm = C.chain_gravity_torque(kin, gb)
        jdw = C.chain_inertia_rate_times(kin, thd, w)
        C.chain_mass_matrix(kin, M)
        C.chain_bias(kin, thd, gb, fs, b)
        s += J[1][2] + tau_arm[0] + jdw[1] + M[1] + b[0] + b[1 % b.size] + M[0] + M[M.size - 1]
    th[0] = base
    return s


@entry
def general_paper_derivative(x, f_cmd, tau_j, dist, par, chain, kin, fs, M, b, dx):
    """``paper_derivative`` (model/paper_plant.py) with the general chain in place of the closed forms."""
    q = quat(x, L.X_Q)
    w = vec3(x, L.X_W)
    g = par[L.P_G]
    R = rotmat(q)
    gb = (-g * R[2][0], -g * R[2][1], -g * R[2][2])
    C.chain_fk(chain, x[L.X_TH : L.X_TH + 2], par[L.P_M_LOAD], kin)
    thd = x[L.X_THD : L.X_THD + 2]
    m_tot = par[L.P_M_HEXA] + C.chain_mass(kin)
    f_tot, tau = acting_wrench(x, f_cmd, par, L.X_F, dx)
    cv = par[L.P_DRAG_LIN]
    for k in range(3):
        dx[L.X_P + k] = x[L.X_V + k]
        dx[L.X_V + k] = (R[k][2] * f_tot - cv * (x[L.X_V + k] - dist[D_WIND + k]) + dist[D_FORCE + k]) / m_tot
    dx[L.X_V + 2] -= g
    qd = quat_derivative(q, w)
    for k in range(4):
        dx[L.X_Q + k] = qd[k]
    J = mat_add(mat_from_array(par, L.P_J_HEXA), C.chain_inertia(kin))
    tau_arm = C.chain_gravity_torque(kin, gb)
    gyro = cross(w, matvec(J, w))
    jdw = C.chain_inertia_rate_times(kin, thd, w)
    cw = par[L.P_DRAG_ROT]
    rhs = (
        tau[0] + tau_arm[0] - cw * w[0] + dist[D_TORQUE] - gyro[0] - jdw[0],
        tau[1] + tau_arm[1] - cw * w[1] + dist[D_TORQUE + 1] - gyro[1] - jdw[1],
        tau[2] + tau_arm[2] - cw * w[2] + dist[D_TORQUE + 2] - gyro[2] - jdw[2],
    )
    wd = solve3(J, rhs)
    for k in range(3):
        dx[L.X_W + k] = wd[k]
    C.chain_mass_matrix(kin, M)
    C.chain_bias(kin, thd, gb, fs, b)
    for k in range(2):
        b[k] = C.chain_torque_sat(chain, k, tau_j[k]) - b[k]
    C.solve_spd(M, b, 2)
    for k in range(2):
        dx[L.X_TH + k] = thd[k]
        dx[L.X_THD + k] = b[k]


@entry
def loop_paper(x, f_cmd, tau_j, dist, par, dx, reps):
    s = 0.0
    base = x[L.X_TH]
    for i in range(reps):
        x[L.X_TH] = base + 1e-7 * i
        paper_derivative(x, f_cmd, tau_j, dist, par, dx)
        s += dx[L.X_W] + dx[L.X_THD]
    x[L.X_TH] = base
    return s


@entry
def loop_general_paper(x, f_cmd, tau_j, dist, par, chain, kin, fs, M, b, dx, reps):
    s = 0.0
    base = x[L.X_TH]
    for i in range(reps):
        x[L.X_TH] = base + 1e-7 * i
        general_paper_derivative(x, f_cmd, tau_j, dist, par, chain, kin, fs, M, b, dx)
        s += dx[L.X_W] + dx[L.X_THD]
    x[L.X_TH] = base
    return s


@entry
def loop_full(x, f_cmd, tau_j, dist, par, dx, ws, reps):
    s = 0.0
    base = x[L.X_TH]
    for i in range(reps):
        x[L.X_TH] = base + 1e-7 * i
        full_derivative(x, f_cmd, tau_j, dist, par, dx, ws)
        s += dx[L.X_W] + dx[L.X_THD]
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
    arm = Arm(pivot=(0.0, 0.0, -0.05), link1=Link(0.35, 0.3, 0.15, (2.625e-3, 0.0, 2.625e-3)),
              link2=Link(0.35, 0.3, 0.15, (2.625e-3, 0.0, 2.625e-3)), torque_limit=(4.0, 4.0))
    par = np.zeros(L.N_PAR)
    par[L.P_G], par[L.P_M_HEXA] = 9.81, 3.0
    par[L.P_J_HEXA : L.P_J_HEXA + 9] = np.diag([0.166, 0.166, 0.33]).ravel()
    par[L.P_M1], par[L.P_M2], par[L.P_L1], par[L.P_L2], par[L.P_LC1], par[L.P_LC2] = 0.35, 0.35, 0.3, 0.3, 0.15, 0.15
    par[L.P_JC1 : L.P_JC1 + 3] = par[L.P_JC2 : L.P_JC2 + 3] = arm.link1.inertia
    par[L.P_PIVOT : L.P_PIVOT + 3] = arm.pivot
    par[L.P_M_LOAD] = 0.2
    par[L.P_TAU_J_MAX : L.P_TAU_J_MAX + 2] = 4.0
    par[L.P_DRAG_LIN], par[L.P_DRAG_ROT] = 0.3, 0.01
    n_rot = 6
    par[L.P_N_ROT], par[L.P_F_MAX] = n_rot, 12.1
    ch = C.pack_chain(paper_arm_spec(arm))
    kin, fs, M, b = np.zeros(C.KIN_SIZE), np.zeros(48), np.zeros(64), np.zeros(8)
    th, thd = np.array([-1.2, 2.5]), np.array([0.5, -0.7])
    w = (0.1, -0.2, 0.3)
    q = np.array([0.99, 0.05, -0.08, 0.02])
    q /= np.linalg.norm(q)

    print(f"ns per evaluation, median of {RUNS} runs of {REPS}")
    t_c = median_ns(closed_arm_terms, par, th, thd, w, q, REPS)
    t_g = median_ns(general_arm_terms, ch, par, th, thd, w, q, kin, fs, M[:4], b[:2], REPS)
    print(f"paper arm terms   closed forms {t_c:8.1f}   general chain {t_g:8.1f}   ratio {t_g / t_c:.2f}")

    x = np.zeros(L.state_size(n_rot))
    x[L.X_Q : L.X_Q + 4] = q
    x[L.X_W : L.X_W + 3] = w
    x[L.X_TH : L.X_TH + 2] = th
    x[L.X_THD : L.X_THD + 2] = thd
    x[L.X_F : L.X_F + n_rot] = 6.0
    f_cmd = np.full(n_rot, 6.0)
    tau_j, dist, dx = np.array([0.5, -0.2]), np.zeros(N_DIST), np.zeros_like(x)
    t_p = median_ns(loop_paper, x, f_cmd, tau_j, dist, par, dx, REPS)
    t_gp = median_ns(loop_general_paper, x, f_cmd, tau_j, dist, par, ch, kin, fs, M[:4], b[:2], dx, REPS)
    print(f"paper derivative  closed forms {t_p:8.1f}   general chain {t_gp:8.1f}   "
          f"ratio {t_gp / t_p:.2f}")
    ws = np.zeros(WS_FULL)
    t_f = median_ns(loop_full, x, f_cmd, tau_j, dist, par, dx, ws, REPS)
    Jh = ((0.166, 0.0, 0.0), (0.0, 0.166, 0.0), (0.0, 0.0, 0.33))
    u, gb = (0.1, 0.2, -0.1), (0.5, -0.3, -9.79)
    t_fl = median_ns(loop_floating, ch, th, thd, 0.2, 3.0, Jh, u, w, gb, tau_j, kin, fs, M, b, REPS)
    print(f"floating base     full_derivative {t_f:8.1f}   chain fk+assemble+solve (8x8) {t_fl:8.1f}")

    ch6 = C.pack_chain(six_joint_arm())
    th6, thd6, tj6 = np.linspace(-1.0, 1.0, 6), np.linspace(0.5, -0.5, 6), np.zeros(6)
    M6, r6 = np.zeros(144), np.zeros(12)
    t_g6 = median_ns(general_arm_terms, ch6, par, th6, thd6, w, q, kin, fs, M6[:36], r6[:6], REPS)
    t_fl6 = median_ns(loop_floating, ch6, th6, thd6, 0.2, 3.0, Jh, u, w, gb, tj6, kin, fs, M6, r6, REPS)
    print(f"6-joint arm       general terms {t_g6:8.1f}   fk+floating assemble+solve (12x12) {t_fl6:8.1f}")


if __name__ == "__main__":
    main()
