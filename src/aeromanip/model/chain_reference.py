"""Reference-velocity RNEA: ``M(q) qdd_r + C(q, qd) qd_r + G(q)`` with the Christoffel ``C``.

The Slotine-Li adaptive law (control/adaptive.py) needs the inverse dynamics evaluated with two
velocity sets: the measured joint rates ``qd`` and a reference ``qd_r``. This is the modified
Newton-Euler pass on the fixed-base arm (body held still), in the ground-aligned spatial notation of
model/chain.py (every spatial vector in body axes at O_h; joint ``j``'s motion ``s_j = (a_j, t_j)``;
a link's inertia ``I_k = (m, h, J)`` at O_h acts as ``I (w, v) = (J w + h x v, m v - h x w)``).

Forward, ``k = 0 .. n-1`` (``V_-1 = Vr_-1 = 0``, ``A_-1 = (0, -g_body)``: gravity as a base
acceleration)::

    V_k  = V_{k-1}  + s_k qd_k                     link velocity
    Vr_k = Vr_{k-1} + s_k qdr_k                    reference "velocity" (J_k qd_r)
    Ar_k = Ar_{k-1} + s_k qddr_k + (V_k x s_k) qdr_k          (J_k qdd_r + J_dot_k qd_r)    (R1)
    f_k  = I_k Ar_k + B(I_k, V_k) Vr_k                                                       (R2)
    B(I, V) Vr = 1/2 [V x* (I Vr) - I (V x Vr) + Vr x* (I V)]                                (R3)

then ``F_k = sum_{i >= k} f_i`` and ``tau_j = s_j . F_j``. With ``J_k`` the link's spatial
Jacobian (columns ``s_j``, ``j <= k``), ``M = sum J_k^T I_k J_k`` and, because ``I_dot = V x* I -
I V x``, ``M_dot = sum (J_dot^T I J + J^T I J_dot + J^T (V x* I - I V x) J)``. (R1-R3) compute
``C qd_r`` with ``C = sum J_k^T (I_k J_dot_k + B(I_k, V_k) J_k)``, so

    M_dot - 2 C = sum [(J_dot^T I J - J^T I J_dot) - J^T ((I V) xbar*) J]                    (R4)

where ``(f xbar*) u = u x* f``: both terms are skew (``u . (w x* f) = (u x w) . f``), so
``M_dot - 2 C`` is skew, and this ``C`` is the one of the Christoffel symbols of ``M``
(Echeandia and Wensing, "Numerical methods to compute the Coriolis matrix and Christoffel symbols
for rigid-body systems", JCND 2021; Niemeyer and Slotine 1991 for the two-velocity pass). With
``qd_r = qd``, (R3) is ``V x* I V`` and the pass is the ordinary RNEA bias ``C qd + G`` of
:func:`aeromanip.model.chain.chain_bias`. Every force is linear in the link inertia
``(m, h, J)``, so the regressor column of a change ``(dm, dh, dJ)`` of link ``k``'s inertia is
``Y_j = s_j . (dI Ar_k + B(dI, V_k) Vr_k)`` for ``j <= k`` (zero beyond): exact, one forward pass.

Reads the kinematics scratch ``kin`` that :func:`aeromanip.model.chain.chain_fk` fills (the load
on the tip link included); allocation-free. SI units, joint rates in rad/s.
"""

from __future__ import annotations

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.model.chain import K_N, KIN_HEAD, KIN_STRIDE, KL_A, KL_H, KL_J, KL_M, KL_T
from aeromanip.model.linalg import Mat3, Vec3, add, cross, dot, mat_from_array, matvec, scale, sub

Motion = tuple[Vec3, Vec3]


@kernel
def _inertia_times(m: float, h: Vec3, J: Mat3, w: Vec3, v: Vec3) -> tuple[Vec3, Vec3]:
    """``I (w, v) = (J w + h x v, m v - h x w)``: the spatial momentum (N m s, N s per unit)."""
    return add(matvec(J, w), cross(h, v)), sub(scale(v, m), cross(h, w))


@kernel
def _cross_force(w: Vec3, v: Vec3, n: Vec3, f: Vec3) -> tuple[Vec3, Vec3]:
    """``(w, v) x* (n, f) = (w x n + v x f, w x f)``."""
    return add(cross(w, n), cross(v, f)), cross(w, f)


@kernel
def reference_force(m: float, h: Vec3, J: Mat3, Vw: Vec3, Vv: Vec3, Rw: Vec3, Rv: Vec3, Aw: Vec3,
                    Av: Vec3) -> tuple[Vec3, Vec3]:
    """(R2)-(R3): ``I A_r + B(I, V) V_r`` for one body (moment N m, force N at O_h), linear in the
    inertia ``(m, h, J)``. ``V = (Vw, Vv)``, ``V_r = (Rw, Rv)``, ``A_r = (Aw, Av)``."""
    an, af = _inertia_times(m, h, J, Aw, Av)
    rn, rf = _inertia_times(m, h, J, Rw, Rv)  # I V_r
    vn, vf = _inertia_times(m, h, J, Vw, Vv)  # I V
    # V x V_r (motion cross motion)
    xw = cross(Vw, Rw)
    xv = add(cross(Vw, Rv), cross(Vv, Rw))
    xn, xf = _inertia_times(m, h, J, xw, xv)
    n1, f1 = _cross_force(Vw, Vv, rn, rf)
    n2, f2 = _cross_force(Rw, Rv, vn, vf)
    bn = scale(sub(add(n1, n2), xn), 0.5)
    bf = scale(sub(add(f1, f2), xf), 0.5)
    return add(an, bn), add(af, bf)


@kernel
def _step(kin: np.ndarray, k: int, Vw: Vec3, Vv: Vec3, Rw: Vec3, Rv: Vec3, Aw: Vec3, Av: Vec3, qd: float,
          qdr: float, qddr: float):
    """(R1) across joint ``k``."""
    kb = KIN_HEAD + k * KIN_STRIDE
    a = (kin[kb + KL_A], kin[kb + KL_A + 1], kin[kb + KL_A + 2])
    t = (kin[kb + KL_T], kin[kb + KL_T + 1], kin[kb + KL_T + 2])
    Vw = add(Vw, scale(a, qd))
    Vv = add(Vv, scale(t, qd))
    Rw = add(Rw, scale(a, qdr))
    Rv = add(Rv, scale(t, qdr))
    # V_k x s_k = (w x a, w x t + v x a)
    Aw = add(Aw, add(scale(a, qddr), scale(cross(Vw, a), qdr)))
    Av = add(Av, add(scale(t, qddr), scale(add(cross(Vw, t), cross(Vv, a)), qdr)))
    return Vw, Vv, Rw, Rv, Aw, Av


@block
def chain_reference_torque(kin: np.ndarray, qd, qd_r, qdd_r, g_body: Vec3, fs: np.ndarray, tau: np.ndarray) -> None:
    """``tau = M(q) qdd_r + C(q, qd) qd_r + G(q)`` (N m, length n) on a body held still, gravity
    ``g_body`` (body axes, m/s^2), ``C`` the Christoffel factorisation (module docstring, R1-R4).
    ``kin`` from ``chain_fk`` at ``q``; ``fs``: scratch ``>= 6 n``."""
    n = int(kin[K_N])
    z = (0.0, 0.0, 0.0)
    Vw, Vv, Rw, Rv, Aw = z, z, z, z, z
    Av = (-g_body[0], -g_body[1], -g_body[2])
    for k in range(n):
        Vw, Vv, Rw, Rv, Aw, Av = _step(kin, k, Vw, Vv, Rw, Rv, Aw, Av, qd[k], qd_r[k], qdd_r[k])
        kb = KIN_HEAD + k * KIN_STRIDE
        fn, ff = reference_force(kin[kb + KL_M], (kin[kb + KL_H], kin[kb + KL_H + 1], kin[kb + KL_H + 2]),
                                 mat_from_array(kin, kb + KL_J), Vw, Vv, Rw, Rv, Aw, Av)
        for i in range(3):
            fs[6 * k + i] = fn[i]
            fs[6 * k + 3 + i] = ff[i]
    Fn, Ff = z, z
    for k in range(n - 1, -1, -1):
        Fn = add(Fn, (fs[6 * k], fs[6 * k + 1], fs[6 * k + 2]))
        Ff = add(Ff, (fs[6 * k + 3], fs[6 * k + 4], fs[6 * k + 5]))
        kb = KIN_HEAD + k * KIN_STRIDE
        tau[k] = (dot((kin[kb + KL_A], kin[kb + KL_A + 1], kin[kb + KL_A + 2]), Fn)
                  + dot((kin[kb + KL_T], kin[kb + KL_T + 1], kin[kb + KL_T + 2]), Ff))


@block
def chain_reference_column(kin: np.ndarray, qd, qd_r, qdd_r, g_body: Vec3, link: int, dm: float, dh: Vec3,
                           dJ: Mat3, out: np.ndarray) -> None:
    """The regressor column (N m per unit of the parameter, length n) of a change
    ``(dm, dh, dJ)`` (kg, kg m, kg m^2 at O_h, body axes, per unit) of link ``link``'s inertia:
    ``d tau / d p`` of :func:`chain_reference_torque`, exact because the forces are linear in the
    inertia (module docstring). Joints after ``link`` get 0."""
    n = int(kin[K_N])
    z = (0.0, 0.0, 0.0)
    Vw, Vv, Rw, Rv, Aw = z, z, z, z, z
    Av = (-g_body[0], -g_body[1], -g_body[2])
    for k in range(link + 1):
        Vw, Vv, Rw, Rv, Aw, Av = _step(kin, k, Vw, Vv, Rw, Rv, Aw, Av, qd[k], qd_r[k], qdd_r[k])
    fn, ff = reference_force(dm, dh, dJ, Vw, Vv, Rw, Rv, Aw, Av)
    for j in range(n):
        if j > link:
            out[j] = 0.0
            continue
        kb = KIN_HEAD + j * KIN_STRIDE
        out[j] = (dot((kin[kb + KL_A], kin[kb + KL_A + 1], kin[kb + KL_A + 2]), fn)
                  + dot((kin[kb + KL_T], kin[kb + KL_T + 1], kin[kb + KL_T + 2]), ff))
