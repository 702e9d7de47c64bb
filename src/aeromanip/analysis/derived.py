"""Signals derived from a logged state (for figures and files): Euler angles, J_tot(theta)."""

from __future__ import annotations

import numpy as np
from numba import njit

from aeromanip.model.arm import arm_positions, arm_trig, inertia_total
from aeromanip.quat import quat_to_euler


@njit(cache=True)
def euler_series(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of each quaternion row, shape (N, 3)."""
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        e = quat_to_euler(q[i])
        out[i, 0] = e[0]
        out[i, 1] = e[1]
        out[i, 2] = e[2]
    return out


@njit(cache=True)
def inertia_series(theta: np.ndarray, par: np.ndarray) -> np.ndarray:
    """J_tot (kg m^2, body axes, about O_h) at each joint-angle row, shape (N, 3, 3)."""
    out = np.empty((theta.shape[0], 3, 3))
    for i in range(theta.shape[0]):
        trig = arm_trig(theta[i])
        J = inertia_total(trig, par, arm_positions(trig, par))
        for r in range(3):
            for c in range(3):
                out[i, r, c] = J[r][c]
    return out
