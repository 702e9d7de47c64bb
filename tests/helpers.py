"""Shared helpers for the tests: configs, state construction, and *independent* numpy
reference computations (written from the physics, not from the code under test)."""

from __future__ import annotations

from functools import cache

import numpy as np

from aeromanip.config.loader import load_config
from aeromanip.model import chain as CH
from aeromanip.model import layout as L
from aeromanip.model.paper_plant import N_DIST, WS_PAPER, paper_derivative
from aeromanip.model.params import build_params, chain_of
from aeromanip.quat import rotmat
from aeromanip.sim.integrator import make_rk4_buffer, rollout_constant
from aeromanip.sim.plants import PLANT_PAPER as PLANT

# Named vehicle variants used across the files.
QUAD = ("rotors.angles_deg=[45,135,225,315]", "rotors.spin=[1,-1,1,-1]")
OCTO = ("rotors.angles_deg=[0,45,90,135,180,225,270,315]", "rotors.spin=[1,-1,1,-1,1,-1,1,-1]")
NO_DRAG = ("drag.linear=0", "drag.angular=0")


@cache
def cfg_of(*overrides: str):
    """``load_config`` with overrides, cached (configs are frozen)."""
    return load_config(overrides=list(overrides))


def par_of(*overrides: str, load: bool | None = None) -> np.ndarray:
    """A fresh parameter vector of the paper config with ``overrides``."""
    return build_params(cfg_of(*overrides), load_attached=load)


def opar_of(*overrides: str, load: bool | None = None) -> np.ndarray:
    """The same vehicle's parameters for the 2-link closed-form oracle (model/arm.py)."""
    from aeromanip.model.arm import oracle_params

    return oracle_params(cfg_of(*overrides), load_attached=load)


# ---------------------------------------------------------------- geometry (independent)


def skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def u(a: float) -> np.ndarray:
    """Direction of a link at absolute angle ``a`` in the body y-z plane."""
    return np.array([0.0, np.cos(a), np.sin(a)])


def du(a: float) -> np.ndarray:
    return np.array([0.0, -np.sin(a), np.cos(a)])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def point_inertia(m: float, r) -> np.ndarray:
    """Parallel-axis term of a point mass: m (|r|^2 I - r r^T) (positive semidefinite)."""
    r = np.asarray(r, dtype=float)
    return m * (r @ r * np.eye(3) - np.outer(r, r))


def ref_points(cfg, theta, load_attached: bool):
    """Masses and positions (body axes, about O_h) of link 1 CoM, link 2 CoM and the load,
    straight from the planar 2R kinematics (model-notes Eq. 10 corrected)."""
    a1, a2 = cfg.arm.link1, cfg.arm.link2
    t1, t12 = theta[0], theta[0] + theta[1]
    r0 = np.array(cfg.arm.pivot, dtype=float)
    p1 = r0 + a1.com * u(t1)
    p2 = r0 + a1.length * u(t1) + a2.com * u(t12)
    pl = r0 + a1.length * u(t1) + a2.length * u(t12)
    ml = cfg.load.mass if load_attached else 0.0
    return np.array([a1.mass, a2.mass, ml]), np.array([p1, p2, pl])


def ref_jacobians(cfg, theta) -> np.ndarray:
    """d(point)/d(theta) for the three points, shape (3 points, 3, 2)."""
    a1, a2 = cfg.arm.link1, cfg.arm.link2
    t1, t12 = theta[0], theta[0] + theta[1]
    z = np.zeros(3)
    J1 = np.column_stack([a1.com * du(t1), z])
    J2 = np.column_stack([a1.length * du(t1) + a2.com * du(t12), a2.com * du(t12)])
    JL = np.column_stack([a1.length * du(t1) + a2.length * du(t12), a2.length * du(t12)])
    return np.array([J1, J2, JL])


def ref_inertia(cfg, theta, load_attached: bool) -> np.ndarray:
    """J_tot about O_h: J_hexa + sum_i [R_x(a_i) diag(Jc_i) R_x(a_i)^T + m_i (|rho|^2 I - rho rho^T)]
    + load point mass (model-notes Eq. 11-12 corrected)."""
    m, p = ref_points(cfg, theta, load_attached)
    J = np.array(cfg.body.inertia, dtype=float)
    angles = (theta[0], theta[0] + theta[1])
    for link, a in zip((cfg.arm.link1, cfg.arm.link2), angles, strict=True):
        J = J + rot_x(a) @ np.diag(link.inertia) @ rot_x(a).T
    for mi, pi in zip(m, p, strict=True):
        J = J + point_inertia(mi, pi)
    return J


def ref_mass_matrix(cfg, theta, load_attached: bool) -> np.ndarray:
    """Lagrangian joint-space mass matrix of the arm on a fixed body: the kinetic energy is
    sum_i 1/2 m_i |Jv_i thd|^2 + 1/2 jx1 thd1^2 + 1/2 jx2 (thd1 + thd2)^2."""
    m, _ = ref_points(cfg, theta, load_attached)
    Jv = ref_jacobians(cfg, theta)
    M = sum(mi * Ji.T @ Ji for mi, Ji in zip(m, Jv, strict=True))
    jx1 = cfg.arm.link1.inertia[0]
    jx2 = cfg.arm.link2.inertia[0]
    return M + jx1 * np.array([[1.0, 0.0], [0.0, 0.0]]) + jx2 * np.ones((2, 2))


def rodrigues(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float)
    K = skew(k / np.linalg.norm(k))
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def random_unit_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# ---------------------------------------------------------------- plant helpers


def make_state(
    n_rotors: int = 6,
    p=(0.0, 0.0, 0.0),
    v=(0.0, 0.0, 0.0),
    q=(1.0, 0.0, 0.0, 0.0),
    w=(0.0, 0.0, 0.0),
    theta=(0.0, 0.0),
    thd=(0.0, 0.0),
    f=0.0,
) -> np.ndarray:
    nj = len(theta)
    x = np.zeros(L.state_size(n_rotors, nj))
    x[L.X_P : L.X_P + 3] = p
    x[L.X_V : L.X_V + 3] = v
    x[L.X_Q : L.X_Q + 4] = np.asarray(q, dtype=float) / np.linalg.norm(q)
    x[L.X_W : L.X_W + 3] = w
    x[L.X_TH : L.X_TH + nj] = theta
    x[L.x_thd(nj) : L.x_thd(nj) + nj] = thd
    x[L.x_rotor(nj) :] = f
    return x


def X_THD(par) -> int:
    """Index of theta_dot in a state of the vehicle of ``par``."""
    return L.x_thd(L.n_joints(par))


def X_F(par) -> int:
    """Index of the rotor thrusts in a state of the vehicle of ``par``."""
    return L.x_rotor(L.n_joints(par))


def deriv(x, f_cmd, tau_j, par, dist=None) -> np.ndarray:
    dx = np.full(x.size, np.nan)
    d = np.zeros(N_DIST) if dist is None else np.asarray(dist, dtype=float)
    paper_derivative(x, np.asarray(f_cmd, dtype=float), np.asarray(tau_j, dtype=float), d, par, dx, np.zeros(WS_PAPER))
    return dx


def simulate(x0, f_cmd, tau_j, par, dt: float, n_steps: int, record_every: int = 0, dist=None):
    """RK4 with constant inputs (compiled ``rollout_constant``). Returns the final state, or with
    ``record_every = k`` the states every k steps (including the initial one), shape (n/k + 1, nx)."""
    x = np.array(x0, dtype=float)
    f_cmd = np.asarray(f_cmd, dtype=float)
    tau_j = np.asarray(tau_j, dtype=float)
    d = np.zeros(N_DIST) if dist is None else np.asarray(dist, dtype=float)
    kbuf = make_rk4_buffer(x.size)
    if not record_every:
        rollout_constant(PLANT, x, f_cmd, tau_j, d, par, dt, n_steps, kbuf)
        return x
    assert n_steps % record_every == 0
    out = [x.copy()]
    for _ in range(n_steps // record_every):
        rollout_constant(PLANT, x, f_cmd, tau_j, d, par, dt, record_every, kbuf)
        out.append(x.copy())
    return np.array(out)


def J_of(x, par) -> np.ndarray:
    """J_tot (the compiled chain) at the arm pose of state ``x``."""
    nj = L.n_joints(par)
    kin = np.zeros(CH.KIN_SIZE)
    CH.chain_fk(chain_of(par), x[L.X_TH : L.X_TH + nj].copy(), float(par[L.P_M_LOAD]), kin)
    return par[L.P_J_HEXA : L.P_J_HEXA + 9].reshape(3, 3) + np.array(CH.chain_inertia(kin))


def world_momentum(x, par) -> np.ndarray:
    """R J_tot omega: the angular momentum of the paper model in world axes."""
    R = np.array(rotmat(x[L.X_Q : L.X_Q + 4]))
    return R @ J_of(x, par) @ x[L.X_W : L.X_W + 3]


def kinetic_energy(x, par) -> float:
    w = x[L.X_W : L.X_W + 3]
    return 0.5 * w @ J_of(x, par) @ w
