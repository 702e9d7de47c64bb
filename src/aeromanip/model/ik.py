"""Inverse kinematics of any serial arm: the joint angles that put the end effector on a point.

Damped least squares (Levenberg-Marquardt) on the compiled chain (:mod:`aeromanip.model.chain`):
``dtheta = J^T (J J^T + mu I)^-1 e`` with the end-effector position error ``e`` (body axes) and
its Jacobian ``J`` (3 x n), the step clipped to the joint limits, ``mu`` shrunk after a step that
lowers the error and grown after one that does not. Near the solution ``mu -> 0`` and the
iteration is Gauss-Newton, so it converges to round-off (a test checks the paper arm against its
closed form to 1e-11 rad). A redundant arm (n > 3) converges to the solution nearest its seed.

For a planar arm (all joint axes parallel) the reachable set is known in closed form, so a target
off the arm's plane or outside its reach annulus is refused with that reason before iterating.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import python_of
from aeromanip.errors import ConfigError
from aeromanip.model import chain as C

# the compiled chain functions as plain Python: a plan calls them tens of times, where compiling
# them cost about 4 s of a cold start (aeromanip._jit.python_of)
_chain_fk = python_of(C.chain_fk)
_chain_ee_jacobian = python_of(C.chain_ee_jacobian)

TOL = 1e-13  # m, converged end-effector error
MAX_ITER = 500
PLANE_TOL = 1e-3  # m, how far off a planar arm's plane a target may be


def tip_position(chain: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """End effector in body axes relative to O_h (m) at joint angles ``theta`` (rad)."""
    kin = np.zeros(C.KIN_SIZE)
    _chain_fk(chain, np.ascontiguousarray(theta, dtype=float), 0.0, kin)
    return kin[C.K_PEE : C.K_PEE + 3].copy()


def _fk_and_jacobian(chain: np.ndarray, theta: np.ndarray, kin: np.ndarray, jac: np.ndarray):
    _chain_fk(chain, theta, 0.0, kin)
    _chain_ee_jacobian(kin, jac)
    n = theta.size
    return kin[C.K_PEE : C.K_PEE + 3].copy(), jac[: 3 * n].reshape(3, n).copy()


def _limits(chain: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    b = C.CHAIN_HEAD + np.arange(n) * C.CHAIN_STRIDE
    return chain[b + C.CJ_LOWER].copy(), chain[b + C.CJ_UPPER].copy()


def _planar_check(chain: np.ndarray, target: np.ndarray, what: str) -> None:
    """For an arm whose joint axes are all parallel: refuse a target off its plane or reach."""
    n = int(chain[C.C_N])
    kin = np.zeros(C.KIN_SIZE)
    _chain_fk(chain, np.zeros(n), 0.0, kin)
    views = C.kin_views(kin)
    axes = views["a"]
    if not np.allclose(np.abs(axes @ axes[0]), 1.0, atol=1e-12, rtol=0.0):
        return
    a = axes[0]
    points = np.vstack([views["o"], views["p_ee"]])
    off = float(a @ (target - points[0])) - float(a @ (points[-1] - points[0]))
    if abs(off) > PLANE_TOL:
        axis = ", ".join(f"{v:g}" for v in np.round(a, 6))
        raise ConfigError(f"{what}: {off:+.4f} m off the arm's plane (normal [{axis}]); the planar arm moves in it")

    def in_plane(v: np.ndarray) -> np.ndarray:
        return v - (a @ v) * a

    seg = np.linalg.norm([in_plane(points[k + 1] - points[k]) for k in range(n)], axis=1)
    hi = float(seg.sum())
    lo = max(0.0, 2.0 * float(seg.max()) - hi)
    d = float(np.linalg.norm(in_plane(target - points[0])))
    if not lo - 1e-12 <= d <= hi + 1e-12:
        raise ConfigError(f"{what}: {d:.3f} m from the pivot, outside the arm's reach [{lo:.3f}, {hi:.3f}] m")


def _solve(chain, target, theta, lower, upper) -> tuple[np.ndarray, float]:
    kin = np.zeros(C.KIN_SIZE)
    jac = np.zeros(3 * C.MAX_JOINTS)
    p, J = _fk_and_jacobian(chain, theta, kin, jac)
    err = float(np.linalg.norm(target - p))
    mu = 1e-3
    for _ in range(MAX_ITER):
        if err <= TOL:
            break
        e = target - p
        step = J.T @ np.linalg.solve(J @ J.T + mu * np.eye(3), e)
        trial = np.clip(theta + step, lower, upper)
        p_t, J_t = _fk_and_jacobian(chain, trial, kin, jac)
        err_t = float(np.linalg.norm(target - p_t))
        if err_t < err:
            theta, p, J, err = trial, p_t, J_t, err_t
            mu = max(mu / 10.0, 1e-15)
        else:
            mu *= 10.0
            if mu > 1e6:
                break
    return theta, err


def _restarts(seed: np.ndarray, lower: np.ndarray, upper: np.ndarray, count: int = 24):
    """Further starting poses, deterministic: the seed with its first joint turned by quarter
    turns, then uniform draws within the limits (unlimited joints: within a turn of the seed)."""
    for k in (1, 2, 3):
        s = seed.copy()
        s[0] += k * math.pi / 2
        yield np.clip(s, lower, upper)
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(lower), lower, seed - math.pi)
    hi = np.where(np.isfinite(upper), upper, seed + math.pi)
    for _ in range(count):
        yield rng.uniform(lo, hi)


def reach_pose(
    chain: np.ndarray, target: np.ndarray, seed: np.ndarray, elbow: str | None = None, what: str = "target"
) -> np.ndarray:
    """Joint angles (rad) that put the end effector at ``target`` (body axes, relative to O_h, m),
    starting from ``seed`` (rad) and within the joint limits. ``elbow`` ("positive",
    "negative"): the sign of the second joint's angle in the solution (modulo a turn) (arms with two or more
    joints; the mirrored seed is tried when the first solution has the other sign). ``what``
    names the target in errors. Raises ConfigError if the arm cannot reach it."""
    n = int(chain[C.C_N])
    target = np.asarray(target, dtype=float)
    if n == 0:
        raise ConfigError(f"{what}: the vehicle has no arm to reach it with")
    _planar_check(chain, target, what)
    lower, upper = _limits(chain, n)
    seed = np.asarray(seed, dtype=float).copy()
    if elbow is not None and n >= 2:
        # keep the second joint in the half turn of the requested elbow (the seed mirrored into
        # it if need be): the two elbow solutions of a planar pair lie on either side of 0 mod pi
        r = math.remainder(seed[1], 2.0 * math.pi)
        base = seed[1] - r
        if elbow == "positive":
            lo2, hi2, r = base, base + math.pi, abs(r)
        else:
            lo2, hi2, r = base - math.pi, base, -abs(r)
        seed[1] = base + r
        lower[1], upper[1] = max(lower[1], lo2), min(upper[1], hi2)
    theta, err = _solve(chain, target, np.clip(seed, lower, upper), lower, upper)
    for start in _restarts(seed, lower, upper):  # a projected step can stall on a limit: restart
        if err <= 1e-9:
            break
        t, e = _solve(chain, target, start, lower, upper)
        if e < err:
            theta, err = t, e
    if not err <= 1e-9:
        raise ConfigError(
            f"{what}: the arm cannot reach it within its joint limits (closest {err:.4f} m away)"
        )
    return theta
