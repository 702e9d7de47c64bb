"""Helpers for the tests/test_sim_*.py files: cached runs, independent reference formulas
(tilt, end-effector kinematics, J_tot about O_h) written from the physics, and the CLI runner."""

from __future__ import annotations

import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np

from aeromanip.model import layout as L
from aeromanip.model.paper_plant import D_WIND, N_DIST
from aeromanip.model.params import build_params
from aeromanip.runner import resolve, run_scenario
from aeromanip.scenarios.loader import plan
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step
from aeromanip.sim.plants import PLANT_PAPER
from aeromanip.sim.run import closed_loop, settings_vector, simulate_settings

G = 9.81
LOG_1KHZ = "simulation.log_rate=1000"  # log every physics step (dt = 1 ms)


# ---------------------------------------------------------------- cached runs


@cache
def run_cached(scenario, controller: str, overrides: tuple[str, ...] = (), seed: int | None = None):
    """``run_scenario`` memoised (a Scenario dataclass is frozen and hashable). Do not mutate."""
    return run_scenario(scenario, controller, overrides=list(overrides), seed=seed)


def run_settings(
    scenario: str,
    overrides: tuple[str, ...] = (),
    duration: float | None = None,
    controller: str = "backstepping",
    with_noise: bool = False,
    with_wind: bool = True,
    seed: int = 0,
    log_every: int | None = None,
):
    """A scenario's references run through ``settings_vector`` / ``simulate_settings`` directly,
    so noise and wind can be switched separately (``run_scenario`` always has both)."""
    sc, cfg = resolve(scenario, None, list(overrides))
    pl = plan(sc, cfg)
    setup = closed_loop(cfg, controller)
    sv = settings_vector(
        cfg,
        sc.duration if duration is None else duration,
        log_every=log_every,
        with_noise=with_noise,
        with_wind=with_wind,
        seed=seed,
    )
    return simulate_settings(setup, sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp), cfg


def replay_step(cfg, row_x, f_cmd, tau_j, wind, grasped: bool) -> np.ndarray:
    """One RK4 step of the paper plant from a logged state with the logged inputs held."""
    par = build_params(cfg, load_attached=False)
    if grasped:
        par[L.P_M_LOAD] = cfg.load.mass
    dist = np.zeros(N_DIST)
    dist[D_WIND : D_WIND + 3] = wind
    x = np.array(row_x, dtype=float)
    rk4_step(
        PLANT_PAPER,
        x,
        np.array(f_cmd, dtype=float),
        np.array(tau_j, dtype=float),
        dist,
        par,
        cfg.simulation.dt,
        make_rk4_buffer(x.size),
    )
    return x


# ---------------------------------------------------------------- independent physics


def tilt_deg(q: np.ndarray) -> np.ndarray:
    """Angle between body z and world z of quaternion rows [eta, eps] (R33 = 1 - 2 (e1^2 + e2^2))."""
    q = np.atleast_2d(q)
    c = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def rotmat_rows(q: np.ndarray) -> np.ndarray:
    """R(q) (body to world) of each quaternion row, shape (N, 3, 3)."""
    q = np.atleast_2d(q)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def u(a: float) -> np.ndarray:
    """Link direction at absolute angle ``a`` in the body y-z plane."""
    return np.array([0.0, np.cos(a), np.sin(a)])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def end_effector_body(cfg, theta) -> np.ndarray:
    """Planar 2R forward kinematics (Eq. 10c corrected): EE in body axes, relative to O_h."""
    l1, l2 = cfg.arm.link1.length, cfg.arm.link2.length
    return np.asarray(cfg.arm.pivot, dtype=float) + l1 * u(theta[0]) + l2 * u(theta[0] + theta[1])


def point_inertia(m: float, r) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    return m * (r @ r * np.eye(3) - np.outer(r, r))


def J_tot_about_oh(cfg, theta) -> np.ndarray:
    """J_tot (kg m^2, body axes, about O_h, no load): body + each link's rotated principal
    inertia (link axes [joint axis x_b, along the link, normal]) + its parallel-axis term."""
    a1, a2 = cfg.arm.link1, cfg.arm.link2
    t1, t12 = theta[0], theta[0] + theta[1]
    r0 = np.asarray(cfg.arm.pivot, dtype=float)
    c1 = r0 + a1.com * u(t1)
    c2 = r0 + a1.length * u(t1) + a2.com * u(t12)
    J = np.array(cfg.body.inertia, dtype=float)
    for link, a, c in ((a1, t1, c1), (a2, t12, c2)):
        R = rot_x(a)
        J = J + R @ np.diag(link.inertia) @ R.T + point_inertia(link.mass, c)
    return J


# ---------------------------------------------------------------- command line


def cli(*args: str, cwd: Path | None = None, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    """``python -m aeromanip ARGS`` as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "aeromanip", *args], capture_output=True, text=True, timeout=timeout, cwd=cwd
    )


def temp_leftovers(parent: Path) -> list[str]:
    """Names of the atomic writer's temporary folders (``.NAME.tmp-*``, ``.NAME.old-*``) in ``parent``."""
    if not parent.is_dir():
        return []
    names = (p.name for p in parent.iterdir())
    return sorted(n for n in names if n.startswith(".") and (".tmp-" in n or ".old-" in n))
