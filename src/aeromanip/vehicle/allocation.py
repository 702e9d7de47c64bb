"""General rotor allocation: the 6 x n wrench matrix, its rank, layout and hover checks (numpy).

Rotor ``i`` at ``r_i`` (body axes, m) pushes along the unit ``d_i`` with thrust ``f_i`` (N) and
reacts on the body with the drag torque ``s_i c f_i d_i`` (``s_i = +-1``, ``c`` in m). The wrench
about O_h, ``[F; tau] = B f``, has the columns ``B[:, i] = [d_i ; r_i x d_i + s_i c d_i]``
(shared/design/general-core.md). For coplanar rotors with ``d_i = e3`` rows 3-6 (``B[2:6]``) are
the paper's Eq. 7, :func:`aeromanip.model.rotors.allocation_matrix`, exactly.

A layout is valid only if the thrust along the mean direction and the three torques are
independent (the 4 x n matrix of those rows has rank 4); it is fully actuated iff ``rank B = 6``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from aeromanip.vehicle.spec import RotorSpec

RANK_TOL = 1e-9  # absolute singular-value tolerance (as the Eq. 7 check of the loader)
_ROWS = ("thrust", "roll", "pitch", "yaw")


def wrench_matrix(positions, directions, spins, c_yaw: float) -> np.ndarray:
    """The 6 x n allocation ``B``: columns ``[d_i ; r_i x d_i + s_i c d_i]`` (N, N m per N)."""
    r = np.atleast_2d(np.asarray(positions, dtype=float))
    d = np.atleast_2d(np.asarray(directions, dtype=float))
    s = np.asarray(spins, dtype=float)
    B = np.empty((6, r.shape[0]))
    B[0:3] = d.T
    B[3:6] = np.cross(r, d).T + (s * c_yaw)[None, :] * d.T
    return B


def allocation_of(rotors: Sequence[RotorSpec]) -> np.ndarray:
    """``B`` (6 x n) of a list of :class:`RotorSpec` (one yaw coefficient per rotor)."""
    B = np.empty((6, len(rotors)))
    for i, rot in enumerate(rotors):
        B[:, i] = wrench_matrix([rot.position], [rot.direction], [rot.spin], rot.yaw_moment_coefficient)[:, 0]
    return B


def rank(B: np.ndarray, tol: float = RANK_TOL) -> int:
    """Numerical rank of ``B`` (singular values above ``tol``)."""
    return int(np.linalg.matrix_rank(np.asarray(B, dtype=float), tol=tol))


def fully_actuated(B: np.ndarray) -> bool:
    """Whether the rotors command all six wrench components independently (rank 6)."""
    return rank(B) == 6


def mean_direction(B: np.ndarray) -> np.ndarray:
    """Unit mean thrust direction of the rotors (zero vector if they cancel)."""
    d = np.asarray(B, dtype=float)[0:3].mean(axis=1)
    nrm = float(np.linalg.norm(d))
    return d / nrm if nrm > 1e-12 else np.zeros(3)


def control_rows(B: np.ndarray) -> np.ndarray:
    """The 4 x n matrix of thrust along the mean direction and the three torques."""
    B = np.asarray(B, dtype=float)
    return np.vstack([mean_direction(B) @ B[0:3], B[3:6]])


def layout_problem(B: np.ndarray, tol: float = RANK_TOL) -> str | None:
    """``None`` if thrust, roll, pitch and yaw are independent; otherwise the reason, e.g.
    ``"allocation rank 3 < 4: thrust and yaw are not independent"``."""
    B = np.asarray(B, dtype=float)
    if not np.any(mean_direction(B)):
        return "the thrust directions cancel: no net thrust"
    A = control_rows(B)
    U, sv, _ = np.linalg.svd(A, full_matrices=True)
    sv = np.concatenate([sv, np.zeros(4 - sv.size)])
    r = int(np.sum(sv > tol))
    if r == 4:
        return None
    parts = []
    for k in range(r, 4):
        u = U[:, k]
        u = u / np.max(np.abs(u))
        names = [_ROWS[j] for j in range(4) if abs(u[j]) > 1e-6]
        if len(names) == 1:
            parts.append(f"no {names[0]} authority")
        else:
            parts.append(f"{', '.join(names[:-1])} and {names[-1]} are not independent")
    return f"allocation rank {r} < 4: {'; '.join(parts)}"


def bounded_least_squares(
    B: np.ndarray, w: np.ndarray, lo: float, hi: float, tol: float = 1e-10, max_iter: int = 20000
) -> tuple[np.ndarray, float]:
    """Thrusts ``f`` in ``[lo, hi]`` minimising ``|B f - w|`` and that residual (N, N m).

    Fast path: the minimum-norm solution ``B^+ w`` if it lies within the bounds; otherwise an
    accelerated projected gradient (FISTA) on the box, stopped when the residual is below ``tol``
    times ``max(1, |w|)``."""
    B = np.asarray(B, dtype=float)
    w = np.asarray(w, dtype=float)
    f0 = np.linalg.lstsq(B, w, rcond=None)[0]
    res0 = float(np.linalg.norm(B @ f0 - w))
    scale = max(1.0, float(np.linalg.norm(w)))
    if res0 <= tol * scale and np.all(f0 >= lo - 1e-12) and np.all(f0 <= hi + 1e-12):
        return np.clip(f0, lo, hi), res0
    L = float(np.linalg.norm(B, 2)) ** 2
    x = np.clip(f0, lo, hi)
    y = x.copy()
    t = 1.0
    res = float(np.linalg.norm(B @ x - w))
    for _ in range(max_iter):
        x_new = np.clip(y - (B.T @ (B @ y - w)) / L, lo, hi)
        t_new = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
        y = x_new + ((t - 1.0) / t_new) * (x_new - x)
        x, t = x_new, t_new
        res = float(np.linalg.norm(B @ x - w))
        if res <= tol * scale:
            break
    return x, res


def hover_wrench(weight: float) -> np.ndarray:
    """The wrench of level hover in body axes: force ``weight`` (N) up along z_b, no torque."""
    return np.array([0.0, 0.0, weight, 0.0, 0.0, 0.0])


def hover_reachable(B: np.ndarray, weight: float, lo: float, hi: float, rtol: float = 1e-6) -> tuple[bool, np.ndarray]:
    """Whether level hover at ``weight`` (N) is reachable within ``[lo, hi]``, and the thrusts."""
    f, res = bounded_least_squares(B, hover_wrench(weight), lo, hi)
    return res <= rtol * max(1.0, weight), f


def hover_margin(B: np.ndarray, weight: float, lo: float, hi: float) -> float:
    """The largest factor ``s >= 1`` for which level hover at ``s * weight`` (N) is reachable within
    ``[lo, hi]`` (1.5: 50 % thrust reserve); 0 when hover at ``weight`` itself is out of reach."""
    B = np.asarray(B, dtype=float)
    if weight <= 0:
        return float("inf")
    if not hover_reachable(B, weight, lo, hi)[0]:
        return 0.0
    # upper limit: the most thrust the rotors can give along z_b
    s_hi = float(np.sum(np.clip(B[2], 0.0, None)) * hi + np.sum(np.clip(B[2], None, 0.0)) * lo) / weight
    a, b = 1.0, max(1.0, s_hi)
    if hover_reachable(B, weight * b, lo, hi)[0]:
        return b
    for _ in range(40):
        m = 0.5 * (a + b)
        if hover_reachable(B, weight * m, lo, hi)[0]:
            a = m
        else:
            b = m
    return a
