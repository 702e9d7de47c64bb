"""Smooth references through waypoints for the position loop (world frame) and yaw.

Waypoints ``(t_k, x_k, y_k, z_k, yaw_k)``; between consecutive waypoints each coordinate follows
the rest-to-rest quintic of :func:`aeromanip.control.arm_control.quintic_blend`, so position,
velocity and acceleration references are continuous and the feed-forward terms are exact.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import kernel
from aeromanip.control.arm_control import quintic_blend
from aeromanip.control.layout import R_ACCELERATION, R_POSITION, R_VELOCITY, R_YAW


@kernel
def position_reference(t: float, wp_t: np.ndarray, wp: np.ndarray, ref: np.ndarray) -> None:
    """Fill ``ref = [p (3), v (3), a (3), yaw]`` (m, m/s, m/s^2, rad) at time ``t`` (s).

    ``wp_t``: increasing times, shape (K,); ``wp``: ``[x, y, z, yaw]`` rows, shape (K, 4)."""
    n = wp_t.shape[0]
    if t <= wp_t[0] or t >= wp_t[n - 1]:
        i = 0 if t <= wp_t[0] else n - 1
        for k in range(3):
            ref[R_POSITION + k] = wp[i, k]
            ref[R_VELOCITY + k] = 0.0
            ref[R_ACCELERATION + k] = 0.0
        ref[R_YAW] = wp[i, 3]
        return
    i = 0
    while t >= wp_t[i + 1]:
        i += 1
    T = wp_t[i + 1] - wp_t[i]
    s, ds, dds = quintic_blend((t - wp_t[i]) / T)
    for k in range(3):
        d = wp[i + 1, k] - wp[i, k]
        ref[R_POSITION + k] = wp[i, k] + d * s
        ref[R_VELOCITY + k] = d * ds / T
        ref[R_ACCELERATION + k] = d * dds / (T * T)
    ref[R_YAW] = wp[i, 3] + (wp[i + 1, 3] - wp[i, 3]) * s
