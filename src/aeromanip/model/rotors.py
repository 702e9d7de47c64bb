"""Rotors: the wrench matrix (Eq. 7 generalised), thrust bounds, first-order lag, allocation.

Rotor ``i`` at ``r_i`` (body axes) pushes along the unit ``d_i`` with thrust ``f_i`` and reacts on
the body with ``s_i c f_i d_i`` (``s_i = +-1``, ``c = gamma_d / gamma_t`` in m). The wrench about
O_h in body axes is ``[F_body; tau] = B f`` with the 6 x n columns ``B[:, i] = [d_i ; r_i x d_i +
s_i c d_i]`` (shared/design/general-core.md). For coplanar rotors with ``d_i = e3`` rows 3-6 are
Eq. 7 exactly (``[1, y_i, -x_i, s_i c]``, :func:`allocation_matrix`) and rows 1-2 are zero; a
tilted layout can reach rank 6 (a lateral force acts: ``R F_body`` in Eq. 5).

The parameter vector stores ``B`` and ``B^+``, the minimum-norm inverse over the *controllable
rows* (:func:`controllable_rows`: thrust along z_b, the three torques, then the lateral forces
where the layout can produce them); the other rows' columns of ``B^+`` are zero.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.model.layout import (
    MAX_ROTORS,
    P_ALLOC,
    P_ALLOC_PINV,
    P_F_MAX,
    P_F_MIN,
    P_N_ROT,
    P_T_ROT,
)

RANK_TOL = 1e-9  # singular-value tolerance of the row selection (as vehicle/allocation.py)
# wrench rows in the order they are given authority: F_z, tau_x, tau_y, tau_z, then F_x, F_y
ROW_PRIORITY = (2, 3, 4, 5, 0, 1)


def allocation_matrix(positions: np.ndarray, spins: np.ndarray, c_yaw: float) -> np.ndarray:
    """Eq. 7 from geometry: the 4 x n matrix mapping rotor thrusts (N) to ``[f_tot, tau]`` for
    rotors pushing along +z_b (rows 3-6 of the wrench matrix)."""
    positions = np.asarray(positions, dtype=float)
    n = positions.shape[0]
    B = np.empty((4, n))
    B[0] = 1.0
    B[1] = positions[:, 1]
    B[2] = -positions[:, 0]
    B[3] = np.asarray(spins, dtype=float) * c_yaw
    return B


def hexacopter_positions(radius: float, angles_deg: np.ndarray) -> np.ndarray:
    """Rotor positions (n x 3, m) on a circle of ``radius`` at ``angles_deg`` from +x_b."""
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)])


def controllable_rows(B: np.ndarray, tol: float = RANK_TOL) -> tuple[int, ...]:
    """The wrench rows (0-5: F_x, F_y, F_z, tau_x, tau_y, tau_z) the allocation inverts, sorted:
    taken in ``ROW_PRIORITY`` order, each kept if it raises the rank of the rows kept so far.
    Coplanar rotors: ``(2, 3, 4, 5)``; a fully actuated layout: all six."""
    B = np.asarray(B, dtype=float)
    rows: list[int] = []
    for r in ROW_PRIORITY:
        trial = rows + [r]
        if np.linalg.matrix_rank(B[trial], tol=tol) == len(trial):
            rows = trial
    return tuple(sorted(rows))


def wrench_pinv(B: np.ndarray) -> np.ndarray:
    """``B^+`` (n x 6): ``Bs^T (Bs Bs^T)^-1`` on the controllable rows ``Bs`` of ``B`` (the
    minimum-norm thrusts for those rows), zero columns for the others. For the paper hexacopter
    ``Bs`` is Eq. 7's matrix bit for bit, so this is today's pseudo-inverse bit for bit."""
    B = np.asarray(B, dtype=float)
    rows = list(controllable_rows(B))
    Bs = B[rows]
    out = np.zeros((B.shape[1], 6))
    out[:, rows] = Bs.T @ np.linalg.inv(Bs @ Bs.T)
    return out


@kernel
def rotor_wrench(f, par: np.ndarray, i0: int = 0) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """``[F_body, tau] = B f`` for the thrusts ``f[i0:i0 + n]``: ``(F_body (N), tau (N m))``, body axes."""
    n = int(par[P_N_ROT])
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for i in range(n):
        fi = f[i0 + i]
        fx += par[P_ALLOC + i] * fi
        fy += par[P_ALLOC + MAX_ROTORS + i] * fi
        fz += par[P_ALLOC + 2 * MAX_ROTORS + i] * fi
        tx += par[P_ALLOC + 3 * MAX_ROTORS + i] * fi
        ty += par[P_ALLOC + 4 * MAX_ROTORS + i] * fi
        tz += par[P_ALLOC + 5 * MAX_ROTORS + i] * fi
    return (fx, fy, fz), (tx, ty, tz)


@kernel
def clip_thrust(f: float, par: np.ndarray) -> float:
    """Rotor thrust bound ``f_min <= f <= f_max`` (N)."""
    return min(par[P_F_MAX], max(par[P_F_MIN], f))


@kernel
def rotor_lag_rate(f: float, f_cmd: float, par: np.ndarray) -> float:
    """First-order rotor lag ``f_dot = (clip(f_cmd) - f) / T`` (N/s); 0 when ``T = 0``."""
    tau = par[P_T_ROT]
    if tau <= 0.0:
        return 0.0
    return (clip_thrust(f_cmd, par) - f) / tau


@kernel
def acting_wrench(x, f_cmd, par: np.ndarray, i0: int, dx):
    """The rotor wrench acting on the body and the rotor-state rates, for any plant.

    With lag (``T > 0``) the thrust acting is the lag state ``x[i0:i0 + n]`` and
    ``dx[i0:i0 + n]`` gets the lag rates; without lag it is the saturated command and the rates
    are 0. Returns ``(F_body, tau)`` (N, N m, body axes)."""
    n = int(par[P_N_ROT])
    if par[P_T_ROT] > 0.0:
        for i in range(n):
            dx[i0 + i] = rotor_lag_rate(x[i0 + i], f_cmd[i], par)
        return rotor_wrench(x, par, i0)
    for i in range(n):
        dx[i0 + i] = clip_thrust(f_cmd[i], par)  # the output slots as scratch for the wrench
    wrench = rotor_wrench(dx, par, i0)
    for i in range(n):
        dx[i0 + i] = 0.0
    return wrench


@kernel
def _largest_feasible_step(f: np.ndarray, d: np.ndarray, n: int, lo: float, hi: float, s_max: float) -> float:
    """Largest ``s`` in [0, s_max] with ``lo <= f + s d <= hi`` elementwise (``f`` feasible)."""
    s = s_max
    for i in range(n):
        if d[i] > 1e-15:
            s = min(s, (hi - f[i]) / d[i])
        elif d[i] < -1e-15:
            s = min(s, (lo - f[i]) / d[i])
    return max(0.0, s)


@block
def allocate(wrench: np.ndarray, par: np.ndarray, f: np.ndarray, tmp: np.ndarray) -> int:
    """Inverse of the wrench matrix with thrust bounds: rotor thrusts ``f`` (N) for the body
    wrench ``[F_body (3), tau (3)]`` (N, N m); the under-actuated laws command ``F_body = (0, 0,
    f_tot)``.

    Strategy (prioritised, direction-preserving, closed form; never exceeds the bounds):

    1. collective thrust first: ``F_z`` is clipped to ``[n f_min, n f_max]`` and distributed,
       with the lateral force (zero columns of ``B^+`` unless the layout produces it), by the
       stored pseudo-inverse ``B^+`` (uniform for a symmetric coplanar layout);
    2. if the minimum-norm solution ``B^+ w`` is within bounds it is returned (the wrench is met
       exactly on the controllable rows, flags 0);
    3. otherwise roll/pitch torque, then yaw torque, are added as far as the bounds allow, each
       scaled by the largest factor in [0, 1] that keeps every rotor within bounds (direction
       kept); this alternates a few times, so room that the yaw change frees is given back to
       roll/pitch before yaw takes more;
    4. a final clip guards against layouts whose collective distribution is already out of bounds.

    So under saturation the vehicle keeps collective thrust, then roll/pitch direction, and gives
    up roll/pitch magnitude and yaw as needed, yaw first. ``tmp`` is scratch of length
    ``>= 2 n_rotors``. Returns a bit mask of what was given up: 1 collective clipped, 2 roll/pitch
    scaled, 4 yaw scaled, 8 final clip applied (0 when the wrench was met exactly).
    """
    n = int(par[P_N_ROT])
    lo = par[P_F_MIN]
    hi = par[P_F_MAX]
    flags = 0
    ft = wrench[2]
    if ft < n * lo:
        ft = n * lo
        flags |= 1
    elif ft > n * hi:
        ft = n * hi
        flags |= 1
    fx = wrench[0]
    fy = wrench[1]
    d_rp = tmp[0:n]
    d_y = tmp[n : 2 * n]
    feasible = True
    for i in range(n):
        row = P_ALLOC_PINV + 6 * i
        f[i] = par[row + 2] * ft
        if fx != 0.0 or fy != 0.0:  # only a fully actuated layout has nonzero lateral columns
            f[i] += par[row] * fx + par[row + 1] * fy
        d_rp[i] = par[row + 3] * wrench[3] + par[row + 4] * wrench[4]
        d_y[i] = par[row + 5] * wrench[5]
        fi = f[i] + d_rp[i] + d_y[i]
        if fi < lo or fi > hi:
            feasible = False
    if feasible:
        for i in range(n):
            f[i] += d_rp[i] + d_y[i]
        return flags
    s_rp = 0.0  # fraction of the roll/pitch change applied so far
    s_y = 0.0
    for _ in range(4):
        s = _largest_feasible_step(f, d_rp, n, lo, hi, 1.0 - s_rp)
        for i in range(n):
            f[i] += s * d_rp[i]
        s_rp += s
        s = _largest_feasible_step(f, d_y, n, lo, hi, 1.0 - s_y)
        for i in range(n):
            f[i] += s * d_y[i]
        s_y += s
    if s_rp < 1.0 - 1e-12:
        flags |= 2
    if s_y < 1.0 - 1e-12:
        flags |= 4
    for i in range(n):
        fc = min(hi, max(lo, f[i]))
        if math.fabs(fc - f[i]) > 1e-12:
            flags |= 8
        f[i] = fc
    return flags
