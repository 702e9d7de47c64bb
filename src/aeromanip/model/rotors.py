"""Rotors: allocation (Eq. 7), thrust bounds, first-order lag, inverse allocation with saturation.

Every rotor pushes along +z_b with thrust ``f_i`` at position ``r_i`` (body axes) and reacts on
the body with a yaw moment ``s_i c f_i`` (``s_i = +-1``, ``c = gamma_d / gamma_t`` in m). The wrench
about O_h is ``[f_tot, tau] = B f`` with the columns ``B[:, i] = [1, y_i, -x_i, s_i c]``: the
torque of a thrust ``f e3`` at ``r`` is ``r x f e3 = f [y, -x, 0]``. For the paper's hexacopter
(motors at -30, -90, -150, 150, 90, 30 deg, radius d, ``s = -1, +1, ...``) this is Eq. 7 exactly;
any other layout (quadrotor, octorotor) follows from its positions and spin signs.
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


def allocation_matrix(positions: np.ndarray, spins: np.ndarray, c_yaw: float) -> np.ndarray:
    """Eq. 7 from geometry: the 4 x n matrix mapping rotor thrusts (N) to ``[f_tot, tau]``."""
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


@kernel
def rotor_wrench(f, par: np.ndarray, i0: int = 0) -> tuple[float, tuple[float, float, float]]:
    """Eq. 7: ``[f_tot, tau] = B f`` for the thrusts ``f[i0:i0 + n]``: ``(f_tot (N), tau (N m))``."""
    n = int(par[P_N_ROT])
    f_tot = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for i in range(n):
        fi = f[i0 + i]
        f_tot += fi
        tx += par[P_ALLOC + MAX_ROTORS + i] * fi
        ty += par[P_ALLOC + 2 * MAX_ROTORS + i] * fi
        tz += par[P_ALLOC + 3 * MAX_ROTORS + i] * fi
    return f_tot, (tx, ty, tz)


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
def acting_wrench(x, f_cmd, par: np.ndarray, i0: int, dx) -> tuple[float, tuple[float, float, float]]:
    """The rotor wrench acting on the body and the rotor-state rates, for any plant.

    With lag (``T > 0``) the thrust acting is the lag state ``x[i0:i0 + n]`` and
    ``dx[i0:i0 + n]`` gets the lag rates; without lag it is the saturated command and the rates
    are 0. Returns ``(f_tot, tau)`` (N, N m, body axes)."""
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
    """Inverse of Eq. 7 with thrust bounds: rotor thrusts ``f`` (N) for ``[f_tot, tau]``.

    Strategy (prioritised, direction-preserving, closed form; never exceeds the bounds):

    1. collective thrust first: ``f_tot`` is clipped to ``[n f_min, n f_max]`` and distributed by
       the pseudo-inverse ``B^+ = B^T (B B^T)^-1`` (uniform for a symmetric layout);
    2. if the minimum-norm solution ``B^+ [f_tot, tau]`` is within bounds it is returned (the
       wrench is met exactly, flags 0);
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
    ft = wrench[0]
    if ft < n * lo:
        ft = n * lo
        flags |= 1
    elif ft > n * hi:
        ft = n * hi
        flags |= 1
    d_rp = tmp[0:n]
    d_y = tmp[n : 2 * n]
    feasible = True
    for i in range(n):
        row = P_ALLOC_PINV + 4 * i
        f[i] = par[row] * ft
        d_rp[i] = par[row + 1] * wrench[1] + par[row + 2] * wrench[2]
        d_y[i] = par[row + 3] * wrench[3]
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
