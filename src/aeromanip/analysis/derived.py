"""Signals derived from a logged state (for figures and files): Euler angles, J_tot(theta) and
the arm's drawn points (pivot, joint origins, end effector) for any arm."""

from __future__ import annotations

import numpy as np
from numba import njit

from aeromanip._jit import compiled_or_python
from aeromanip.model import chain as C
from aeromanip.quat import quat_to_euler

# rows below which a cold process interprets euler_series rather than compile it (0.35 s): the
# interpreter takes about 2.5 us a row, so this many cost about as much as the compile
_EULER_INTERPRETED_ROWS = 100_000


def euler_series(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of each quaternion row, shape (N, 3): compiled, or interpreted
    where a compile would cost more than it saves (the same numbers)."""
    if q.shape[0] < _EULER_INTERPRETED_ROWS:
        return compiled_or_python(_euler_series)(q)
    return _euler_series(q)


@njit(cache=True)
def _euler_series(q: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        e = quat_to_euler(q[i])
        out[i, 0] = e[0]
        out[i, 1] = e[1]
        out[i, 2] = e[2]
    return out


def inertia_series(theta: np.ndarray, chain: np.ndarray, body_inertia: np.ndarray) -> np.ndarray:
    """J_tot = J_h + the arm's part (Eq. 11-12 corrected, any arm, without the load), kg m^2,
    body axes, about O_h, at each joint-angle row ``theta`` (rad, shape (N, n_joints)); ``chain``
    from :func:`aeromanip.model.chain.pack_chain`. Shape (N, 3, 3)."""
    theta = np.ascontiguousarray(theta, dtype=float).reshape(len(theta), -1)
    out = np.empty((theta.shape[0], 3, 3))
    kin = np.zeros(C.KIN_SIZE)
    J_h = np.asarray(body_inertia, dtype=float)
    fk, inertia = compiled_or_python(C.chain_fk), compiled_or_python(C.chain_inertia)  # no compile on a cold start
    for i in range(theta.shape[0]):
        fk(chain, theta[i], 0.0, kin)
        out[i] = J_h + np.array(inertia(kin))
    return out


def arm_points(theta: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """The arm as a polyline, body axes relative to O_h (m): the pivot, each joint origin, then
    the end effector, at each joint-angle row (rad); shape (N, n_joints + 2, 3) (no arm: (N, 0, 3))."""
    theta = np.ascontiguousarray(theta, dtype=float).reshape(len(theta), -1)
    n = int(chain[C.C_N])
    if n == 0:
        return np.zeros((theta.shape[0], 0, 3))
    out = np.empty((theta.shape[0], n + 2, 3))
    kin = np.zeros(C.KIN_SIZE)
    out[:, 0] = chain[C.C_PIVOT : C.C_PIVOT + 3]
    fk = compiled_or_python(C.chain_fk)
    for i in range(theta.shape[0]):
        fk(chain, theta[i], 0.0, kin)
        v = C.kin_views(kin)
        out[i, 1 : n + 1] = v["o"]
        out[i, n + 1] = v["p_ee"]
    return out
