"""The compiled general serial-chain arm: kinematics, the paper model's quantities, and dynamics.

Any serial chain of at most ``MAX_JOINTS`` revolute joints (:class:`aeromanip.vehicle.spec.ArmSpec`)
is packed once into a flat float64 block (:func:`pack_chain`, layout ``CHAIN_HEADER`` /
``CHAIN_JOINT`` below). Every compiled function is allocation-free: the caller passes scratch.

One evaluation at a state:

1. :func:`chain_fk` (theta, carried load mass) fills the kinematics scratch ``kin`` (layout
   ``KIN_HEADER`` / ``KIN_LINK``): per link the rotation ``R_k`` (link frame -> body axes), the
   joint origin ``o_k`` and axis ``a_k`` (body axes, relative to O_h), ``t_k = o_k x a_k``, the
   CoM ``p_k``, the link's spatial inertia about O_h in body axes ``(m, h = m c, J)`` (the load,
   a point mass at the packed ``load_point`` of the tip link: the end effector plus ``load.offset``,
   belongs to the tip link), and the same for the subtree
   ``S_k`` = links ``k .. n-1``; the end effector ``p_ee``. One sin/cos per joint.
2. The others read ``kin``: the paper model's ``m_arm``, ``zeta``, ``J_tot - J_h``, ``tau_arm``
   (Eq. 8-12, corrected), ``dJ_tot/dtheta_j`` and ``J_dot omega`` (general-core.md's subtree
   formula), the end-effector Jacobian, the fixed-base ``M(theta)`` (CRBA) and bias
   ``C thd + G`` (RNEA at zero joint acceleration), and the exact floating-base mass matrix and
   right-hand side in :mod:`aeromanip.model.full_plant`'s convention.
3. :func:`chain_paper_terms` does 1-2 in one pass; the paper plant calls :func:`chain_plant_terms`,
   which for a planar chain about ``e_x`` (every axis exactly ``+-e_x``, every origin rotation exactly
   the identity, :func:`chain_planar_axis` from the packed per-joint flags: the paper arm) takes a
   scalar planar recursion with the same results that keeps only what it reads (no ``kin``), and the
   attitude law's model has :func:`chain_planar_inertia` (``J_arm``, ``h_arm``, ``J_dot``, one pass).

All in body axes about O_h, SI. Joint ``j``'s motion, as a spatial motion vector at O_h, is
``s_j = (a_j, t_j)``: a point ``r`` of the subtree moves with ``a_j x r + t_j`` per rad. A body's
spatial inertia at O_h maps ``(omega, v0)`` to ``(J omega + h x v0, m v0 - h x omega)``
(Featherstone, "Rigid Body Dynamics Algorithms", ch. 2, 5-6, in ground-aligned coordinates).

The carried load mass (kg) is an argument of :func:`chain_fk`, not part of the packed block: a
simulation sets it at the grasp. ``n_joints = 0`` (no arm): every quantity is zero / empty and
the floating base is the rigid body.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.model.linalg import (
    Mat3,
    Vec3,
    add,
    cholesky_solve,
    cross,
    dot,
    mat_add,
    mat_from_array,
    matvec,
    point_inertia,
    scale,
    sub,
    vec3,
)
from aeromanip.model.trig import sincos_inline
from aeromanip.vehicle.spec import MAX_JOINTS, ArmSpec
from aeromanip.vehicle.urdf import rpy_matrix

# ------------------------------------------------------------------ layouts (declared once)
# (name, width, unit, meaning); offsets below are computed from these, never typed by hand.

CHAIN_HEADER = (
    ("n_joints", 1, "-", "number of joints n (stored as float); 0: no arm"),
    ("pivot", 3, "m", "root frame origin in body axes (axes parallel to the body's)"),
    ("tip_link", 1, "-", "index of the link carrying the end effector (-1: no arm)"),
    ("tip_offset", 3, "m", "end effector in the tip link's frame"),
    ("load_point", 3, "m", "the carried load's point mass in the tip link's frame (tip_offset + load.offset)"),
)
CHAIN_JOINT = (  # repeated MAX_JOINTS times with stride CHAIN_STRIDE, joint k at CHAIN_HEAD + k * CHAIN_STRIDE
    ("origin_xyz", 3, "m", "joint frame origin in the parent frame"),
    ("origin_rot", 9, "-", "joint frame -> parent frame rotation Ro, row-major (URDF rpy: Rz Ry Rx)"),
    ("origin_rot_k", 9, "-", "Ro [axis x], row-major (Rodrigues, precomputed)"),
    ("origin_rot_k2", 9, "-", "Ro [axis x]^2, row-major (Rodrigues, precomputed)"),
    ("axis", 3, "-", "unit rotation axis in the joint frame"),
    ("axis_parent", 3, "-", "Ro axis: the axis in the parent frame"),
    ("mass", 1, "kg", "link mass"),
    ("com", 3, "m", "link CoM in the link frame"),
    ("inertia", 9, "kg m^2", "link inertia about its CoM, link axes, row-major"),
    ("lower", 1, "rad", "position limit (may be -inf)"),
    ("upper", 1, "rad", "position limit (may be +inf)"),
    ("torque_limit", 1, "N m", "|tau_k| bound"),
    # structure flags, found exactly at packing: they select cheaper but equal arithmetic in chain_fk
    ("axis_index", 1, "-", "i when the axis is exactly +-e_i (the rotation then mixes two columns), else -1"),
    ("axis_sign", 1, "-", "+-1: the axis is axis_sign e_i (1 when axis_index is -1)"),
    ("origin_rot_identity", 1, "-", "1 when origin_rot is exactly the identity (its product is skipped), else 0"),
    ("inertia_diagonal", 1, "-", "1 when inertia has exactly zero products (R I R^T from R's columns), else 0"),
)
KIN_HEADER = (
    ("n_joints", 1, "-", "n (stored as float)"),
    ("tip_link", 1, "-", "tip link index (-1: none)"),
    ("p_ee", 3, "m", "end effector, body axes, from O_h (0 without an arm)"),
    ("m_arm", 1, "kg", "mass of links and carried load"),
    ("h_arm", 3, "kg m", "m_arm zeta: first mass moment of links and load about O_h"),
    ("J_arm", 9, "kg m^2", "inertia of links and load about O_h, body axes (J_tot = J_h + J_arm)"),
)
KIN_LINK = (  # repeated per link with stride KIN_STRIDE
    ("R", 9, "-", "link frame -> body axes, row-major"),
    ("o", 3, "m", "joint origin, body axes, from O_h"),
    ("a", 3, "-", "joint axis, body axes"),
    ("t", 3, "m", "o x a: linear part of the joint's motion vector at O_h"),
    ("p", 3, "m", "link CoM, body axes, from O_h"),
    ("m", 1, "kg", "link mass (+ load on the tip link)"),
    ("h", 3, "kg m", "first mass moment about O_h (+ load)"),
    ("J", 9, "kg m^2", "inertia about O_h, body axes (+ load)"),
    ("mS", 1, "kg", "subtree (links k..n-1, load) mass"),
    ("hS", 3, "kg m", "subtree first mass moment about O_h"),
    ("JS", 9, "kg m^2", "subtree inertia about O_h, body axes"),
)


def layout_offsets(decl) -> tuple[dict[str, int], int]:
    """``({name: offset}, total width)`` of a layout declaration."""
    off, i = {}, 0
    for name, width, _unit, _meaning in decl:
        off[name] = i
        i += width
    return off, i


_CH, CHAIN_HEAD = layout_offsets(CHAIN_HEADER)
_CJ, CHAIN_STRIDE = layout_offsets(CHAIN_JOINT)
_KH, KIN_HEAD = layout_offsets(KIN_HEADER)
_KL, KIN_STRIDE = layout_offsets(KIN_LINK)
CHAIN_SIZE = CHAIN_HEAD + MAX_JOINTS * CHAIN_STRIDE  # packed block length (fixed, so batches stack)
KIN_SIZE = KIN_HEAD + MAX_JOINTS * KIN_STRIDE  # kinematics scratch for any chain

# module-level integers: numba folds them as compile-time constants
C_N = _CH["n_joints"]
C_PIVOT = _CH["pivot"]
C_TIP = _CH["tip_link"]
C_TIP_OFFSET = _CH["tip_offset"]
C_LOAD_POINT = _CH["load_point"]
CJ_XYZ = _CJ["origin_xyz"]
CJ_ROT = _CJ["origin_rot"]
CJ_AXIS = _CJ["axis"]
CJ_AXIS_P = _CJ["axis_parent"]
CJ_ROT_K = _CJ["origin_rot_k"]
CJ_ROT_K2 = _CJ["origin_rot_k2"]
CJ_MASS = _CJ["mass"]
CJ_COM = _CJ["com"]
CJ_INERTIA = _CJ["inertia"]
CJ_LOWER = _CJ["lower"]
CJ_UPPER = _CJ["upper"]
CJ_TAU = _CJ["torque_limit"]
CJ_AXIS_IDX = _CJ["axis_index"]
CJ_AXIS_SIGN = _CJ["axis_sign"]
CJ_ROT_ID = _CJ["origin_rot_identity"]
CJ_DIAG = _CJ["inertia_diagonal"]
K_N = _KH["n_joints"]
K_TIP = _KH["tip_link"]
K_PEE = _KH["p_ee"]
K_MARM = _KH["m_arm"]
K_HARM = _KH["h_arm"]
K_JARM = _KH["J_arm"]
KL_R = _KL["R"]
KL_O = _KL["o"]
KL_A = _KL["a"]
KL_T = _KL["t"]
KL_P = _KL["p"]
KL_M = _KL["m"]
KL_H = _KL["h"]
KL_J = _KL["J"]
KL_MS = _KL["mS"]
KL_HS = _KL["hS"]
KL_JS = _KL["JS"]


def kin_size(n: int) -> int:
    """Length of the kinematics scratch for ``n`` joints (``KIN_SIZE`` fits any chain)."""
    return KIN_HEAD + n * KIN_STRIDE


def force_scratch_size(n: int) -> int:
    """Length of the RNEA scratch ``fs`` (6 per joint) of :func:`chain_bias` / :func:`chain_floating_assemble`."""
    return 6 * n


def floating_size(n: int) -> tuple[int, int]:
    """``(len(M), len(r))`` of the floating-base system: ``(6 + n)^2`` and ``6 + n``."""
    return (6 + n) * (6 + n), 6 + n


# ------------------------------------------------------------------ packing (Python edge)


def pack_chain(arm: ArmSpec | None, load_offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The packed block (length ``CHAIN_SIZE``) of ``arm``; ``None``: no arm (``n_joints = 0``).
    ``load_offset`` (m, the tip link's frame): where the carried load's point mass sits relative to
    the end effector (``load.offset``)."""
    out = np.zeros(CHAIN_SIZE)
    if arm is None or arm.n_joints == 0:
        out[C_TIP] = -1.0
        return out
    n = arm.n_joints
    if n > MAX_JOINTS:
        raise ValueError(f"{n} joints: the compiled chain holds at most MAX_JOINTS = {MAX_JOINTS}")
    if not 0 <= arm.tip_link < n:
        raise ValueError(f"tip_link {arm.tip_link} is not a link index (0..{n - 1})")
    out[C_N] = n
    out[C_PIVOT : C_PIVOT + 3] = arm.pivot
    out[C_TIP] = arm.tip_link
    out[C_TIP_OFFSET : C_TIP_OFFSET + 3] = arm.tip_offset
    # added in float64 here, so a zero offset packs the end effector itself bit for bit
    tip_offset = np.asarray(arm.tip_offset, dtype=float)
    out[C_LOAD_POINT : C_LOAD_POINT + 3] = tip_offset + np.asarray(load_offset, dtype=float)
    for k, j in enumerate(arm.joints):
        b = CHAIN_HEAD + k * CHAIN_STRIDE
        ax = np.asarray(j.axis, dtype=float)
        na = np.linalg.norm(ax)
        if not na > 0.0:
            raise ValueError(f"joint {j.name}: zero axis")
        out[b + CJ_XYZ : b + CJ_XYZ + 3] = j.origin_xyz
        Ro = rpy_matrix(j.origin_rpy)
        ax = ax / na
        K = np.array([[0.0, -ax[2], ax[1]], [ax[2], 0.0, -ax[0]], [-ax[1], ax[0], 0.0]])
        out[b + CJ_ROT : b + CJ_ROT + 9] = Ro.ravel()
        out[b + CJ_ROT_K : b + CJ_ROT_K + 9] = (Ro @ K).ravel()
        out[b + CJ_ROT_K2 : b + CJ_ROT_K2 + 9] = (Ro @ K @ K).ravel()
        out[b + CJ_AXIS : b + CJ_AXIS + 3] = ax
        out[b + CJ_AXIS_P : b + CJ_AXIS_P + 3] = Ro @ ax
        out[b + CJ_MASS] = j.mass
        out[b + CJ_COM : b + CJ_COM + 3] = j.com
        out[b + CJ_INERTIA : b + CJ_INERTIA + 9] = np.asarray(j.inertia, dtype=float).ravel()
        out[b + CJ_LOWER] = j.lower
        out[b + CJ_UPPER] = j.upper
        out[b + CJ_TAU] = j.torque_limit
        zeros = np.flatnonzero(ax == 0.0)
        if zeros.size == 2:  # exactly +-e_i: na = |a_i|, so ax[i] is exactly +-1
            i = int(np.flatnonzero(ax != 0.0)[0])
            out[b + CJ_AXIS_IDX] = i
            out[b + CJ_AXIS_SIGN] = ax[i]
        else:
            out[b + CJ_AXIS_IDX] = -1.0
            out[b + CJ_AXIS_SIGN] = 1.0
        out[b + CJ_ROT_ID] = 1.0 if np.array_equal(Ro, np.eye(3)) else 0.0
        I = out[b + CJ_INERTIA : b + CJ_INERTIA + 9].reshape(3, 3)
        out[b + CJ_DIAG] = 1.0 if np.array_equal(I, np.diag(np.diag(I))) else 0.0
    return out


def kin_views(kin: np.ndarray) -> dict[str, np.ndarray]:
    """Named copies of a filled kinematics scratch (Python edge, tests, logging): header entries
    by name; per-link entries stacked, shape ``(n, 3)`` or ``(n, 3, 3)``."""
    n = int(kin[K_N])
    out: dict[str, np.ndarray] = {}
    for name, width, _u, _m in KIN_HEADER:
        v = kin[_KH[name] : _KH[name] + width].copy()
        out[name] = v.reshape(3, 3) if width == 9 else v
    for name, width, _u, _m in KIN_LINK:
        rows = [kin[KIN_HEAD + k * KIN_STRIDE + _KL[name] :][:width] for k in range(n)]
        v = np.array(rows).reshape(n, width)
        out[name] = v.reshape(n, 3, 3) if width == 9 else (v[:, 0] if width == 1 else v)
    return out


# ------------------------------------------------------------------ small tuple helpers


@kernel
def _matmul(A: Mat3, B: Mat3) -> Mat3:
    return (
        (
            A[0][0] * B[0][0] + A[0][1] * B[1][0] + A[0][2] * B[2][0],
            A[0][0] * B[0][1] + A[0][1] * B[1][1] + A[0][2] * B[2][1],
            A[0][0] * B[0][2] + A[0][1] * B[1][2] + A[0][2] * B[2][2],
        ),
        (
            A[1][0] * B[0][0] + A[1][1] * B[1][0] + A[1][2] * B[2][0],
            A[1][0] * B[0][1] + A[1][1] * B[1][1] + A[1][2] * B[2][1],
            A[1][0] * B[0][2] + A[1][1] * B[1][2] + A[1][2] * B[2][2],
        ),
        (
            A[2][0] * B[0][0] + A[2][1] * B[1][0] + A[2][2] * B[2][0],
            A[2][0] * B[0][1] + A[2][1] * B[1][1] + A[2][2] * B[2][1],
            A[2][0] * B[0][2] + A[2][1] * B[1][2] + A[2][2] * B[2][2],
        ),
    )


@kernel
def _mat_axpy(A: Mat3, s: float, B: Mat3, k: float, Cm: Mat3) -> Mat3:
    """``A + s B + k C``."""
    return (
        add(add(A[0], scale(B[0], s)), scale(Cm[0], k)),
        add(add(A[1], scale(B[1], s)), scale(Cm[1], k)),
        add(add(A[2], scale(B[2], s)), scale(Cm[2], k)),
    )


@kernel
def _congruence(R: Mat3, I: Mat3) -> Mat3:
    """``R I R^T`` for a symmetric ``I``, exactly symmetric (6 of the 9 entries computed)."""
    r0 = matvec(I, R[0])
    r1 = matvec(I, R[1])
    r2 = matvec(I, R[2])
    x00 = dot(R[0], r0)
    x01 = dot(R[0], r1)
    x02 = dot(R[0], r2)
    x11 = dot(R[1], r1)
    x12 = dot(R[1], r2)
    x22 = dot(R[2], r2)
    return ((x00, x01, x02), (x01, x11, x12), (x02, x12, x22))


@kernel
def _sym_add(A: Mat3, B: Mat3) -> Mat3:
    """``A + B`` for symmetric matrices, read from the upper triangles (the result is exactly symmetric)."""
    x01 = A[0][1] + B[0][1]
    x02 = A[0][2] + B[0][2]
    x12 = A[1][2] + B[1][2]
    return ((A[0][0] + B[0][0], x01, x02), (x01, A[1][1] + B[1][1], x12), (x02, x12, A[2][2] + B[2][2]))


@kernel
def _store3(a, i0: int, v: Vec3) -> None:
    a[i0] = v[0]
    a[i0 + 1] = v[1]
    a[i0 + 2] = v[2]


@kernel
def _store9(a, i0: int, A: Mat3) -> None:
    _store3(a, i0, A[0])
    _store3(a, i0 + 3, A[1])
    _store3(a, i0 + 6, A[2])


# ------------------------------------------------------------------ forward kinematics


@kernel
def _congruence_diag(R: Mat3, d0: float, d1: float, d2: float) -> Mat3:
    """``R diag(d) R^T`` (6 of the 9 entries computed, exactly symmetric): 27 products, not 45."""
    g0 = (R[0][0] * d0, R[0][1] * d1, R[0][2] * d2)  # rows of R diag(d)
    g1 = (R[1][0] * d0, R[1][1] * d1, R[1][2] * d2)
    g2 = (R[2][0] * d0, R[2][1] * d1, R[2][2] * d2)
    x00 = dot(g0, R[0])
    x01 = dot(g0, R[1])
    x02 = dot(g0, R[2])
    x11 = dot(g1, R[1])
    x12 = dot(g1, R[2])
    x22 = dot(g2, R[2])
    return ((x00, x01, x02), (x01, x11, x12), (x02, x12, x22))


@kernel
def _rotate_columns(G: Mat3, i: int, c: float, s: float) -> Mat3:
    """``G Rot(e_i, theta)`` with ``c, s = cos, sin theta``: the rotation about a coordinate axis
    mixes only the two other columns of ``G`` (12 products, not 27)."""
    if i == 0:  # Rx = [[1, 0, 0], [0, c, -s], [0, s, c]]
        return (
            (G[0][0], c * G[0][1] + s * G[0][2], c * G[0][2] - s * G[0][1]),
            (G[1][0], c * G[1][1] + s * G[1][2], c * G[1][2] - s * G[1][1]),
            (G[2][0], c * G[2][1] + s * G[2][2], c * G[2][2] - s * G[2][1]),
        )
    if i == 1:  # Ry = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
        return (
            (c * G[0][0] - s * G[0][2], G[0][1], s * G[0][0] + c * G[0][2]),
            (c * G[1][0] - s * G[1][2], G[1][1], s * G[1][0] + c * G[1][2]),
            (c * G[2][0] - s * G[2][2], G[2][1], s * G[2][0] + c * G[2][2]),
        )
    # Rz = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    return (
        (c * G[0][0] + s * G[0][1], c * G[0][1] - s * G[0][0], G[0][2]),
        (c * G[1][0] + s * G[1][1], c * G[1][1] - s * G[1][0], G[1][2]),
        (c * G[2][0] + s * G[2][1], c * G[2][1] - s * G[2][0], G[2][2]),
    )


@kernel
def _fk_link(chain: np.ndarray, k: int, Rp: Mat3, op: Vec3, th_k: float) -> tuple[Mat3, Vec3, Vec3]:
    """Link ``k``'s rotation ``R_k`` (link -> body axes), joint origin ``o_k`` and axis ``a_k`` (body
    axes) from its parent's ``R_{k-1}, o_{k-1}`` (``k = 0``: the root frame, body axes at the pivot
    ``op``): ``R_k = R_{k-1} Ro_k Rot(axis_k, theta_k)``, ``o_k = o_{k-1} + R_{k-1} xyz_k``.

    The packed flags pick cheaper arithmetic for the same quantities: an axis ``+-e_i`` turns two
    columns of ``R_{k-1} Ro_k`` (Rodrigues reduced to ``c, s``; ``a_k`` is then column ``i``,
    which the rotation keeps), and an identity ``Ro_k`` skips its product."""
    b = CHAIN_HEAD + k * CHAIN_STRIDE
    c = math.cos(th_k)
    s = math.sin(th_k)
    xyz = vec3(chain, b + CJ_XYZ)
    idx = int(chain[b + CJ_AXIS_IDX])
    if k == 0:
        o = add(op, xyz)
    else:
        o = add(op, matvec(Rp, xyz))
    if idx >= 0:
        sg = chain[b + CJ_AXIS_SIGN]
        if chain[b + CJ_ROT_ID] != 0.0:
            G = Rp
        elif k == 0:
            G = mat_from_array(chain, b + CJ_ROT)
        else:
            G = _matmul(Rp, mat_from_array(chain, b + CJ_ROT))
        R = _rotate_columns(G, idx, c, sg * s)  # Rot(sg e_i, theta) = Rot(e_i, sg theta)
        a = scale((R[0][idx], R[1][idx], R[2][idx]), sg)
    else:
        # Ro Rot(axis, theta) = Ro + s Ro[ax x] + (1 - c) Ro[ax x]^2 (Rodrigues)
        Rl = _mat_axpy(mat_from_array(chain, b + CJ_ROT), s, mat_from_array(chain, b + CJ_ROT_K),
                       1.0 - c, mat_from_array(chain, b + CJ_ROT_K2))
        if k == 0:  # the root frame has the body's axes
            R = Rl
            a = vec3(chain, b + CJ_AXIS_P)
        else:
            R = _matmul(Rp, Rl)
            a = matvec(Rp, vec3(chain, b + CJ_AXIS_P))
    return R, o, a


@kernel
def _link_inertia(chain: np.ndarray, k: int, R: Mat3, o: Vec3) -> tuple[Vec3, float, Vec3, Mat3]:
    """Link ``k``'s CoM ``p`` (body axes, from O_h), mass ``m``, first moment ``h = m p`` and
    inertia about O_h ``J = R I R^T + m (|p|^2 I - p p^T)``, without the load."""
    b = CHAIN_HEAD + k * CHAIN_STRIDE
    m = chain[b + CJ_MASS]
    p = add(o, matvec(R, vec3(chain, b + CJ_COM)))
    if chain[b + CJ_DIAG] != 0.0:
        Jc = _congruence_diag(R, chain[b + CJ_INERTIA], chain[b + CJ_INERTIA + 4], chain[b + CJ_INERTIA + 8])
    else:
        Jc = _congruence(R, mat_from_array(chain, b + CJ_INERTIA))
    return p, m, scale(p, m), _sym_add(Jc, point_inertia(m, p))


@kernel
def _store_link(kin: np.ndarray, k: int, R: Mat3, o: Vec3, a: Vec3, t: Vec3, p: Vec3, m: float, h: Vec3,
                J: Mat3) -> None:
    kb = KIN_HEAD + k * KIN_STRIDE
    _store9(kin, kb + KL_R, R)
    _store3(kin, kb + KL_O, o)
    _store3(kin, kb + KL_A, a)
    _store3(kin, kb + KL_T, t)
    _store3(kin, kb + KL_P, p)
    kin[kb + KL_M] = m
    _store3(kin, kb + KL_H, h)
    _store9(kin, kb + KL_J, J)


@block
def chain_fk(chain: np.ndarray, th, m_load: float, kin: np.ndarray) -> None:
    """Fill ``kin`` (length ``>= kin_size(n)``) at joint angles ``th`` (rad, length ``>= n``) with
    ``m_load`` (kg) carried at the tip link's ``load_point``. See the module doc and ``KIN_LINK``."""
    n = int(chain[C_N])
    tip = int(chain[C_TIP])
    kin[K_N] = n
    kin[K_TIP] = tip
    R = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    o = vec3(chain, C_PIVOT)
    pee = (0.0, 0.0, 0.0)
    for k in range(n):
        R, o, a = _fk_link(chain, k, R, o, th[k])
        p, m, h, J = _link_inertia(chain, k, R, o)
        if k == tip:
            pee = add(o, matvec(R, vec3(chain, C_TIP_OFFSET)))
            pl = add(o, matvec(R, vec3(chain, C_LOAD_POINT)))
            m += m_load
            h = add(h, scale(pl, m_load))
            J = _sym_add(J, point_inertia(m_load, pl))
        _store_link(kin, k, R, o, a, cross(o, a), p, m, h, J)
    _store3(kin, K_PEE, pee)
    # subtree composites, tip to root
    mS = 0.0
    hS = (0.0, 0.0, 0.0)
    JS = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(n - 1, -1, -1):
        kb = KIN_HEAD + k * KIN_STRIDE
        mS += kin[kb + KL_M]
        hS = add(hS, vec3(kin, kb + KL_H))
        JS = mat_add(JS, mat_from_array(kin, kb + KL_J))
        kin[kb + KL_MS] = mS
        _store3(kin, kb + KL_HS, hS)
        _store9(kin, kb + KL_JS, JS)
    kin[K_MARM] = mS
    _store3(kin, K_HARM, hS)
    _store9(kin, K_JARM, JS)


# ------------------------------------------------------------------ the paper model's quantities


@kernel
def chain_mass(kin: np.ndarray) -> float:
    """``m_arm``: links plus carried load, kg (``m_tot = m_h + m_arm``)."""
    return kin[K_MARM]


@kernel
def chain_com(kin: np.ndarray) -> Vec3:
    """Eq. 9 for any arm: ``zeta``, the CoM of links and load relative to O_h, body axes, m
    (zero without mass)."""
    m = kin[K_MARM]
    if m > 0.0:
        return scale(vec3(kin, K_HARM), 1.0 / m)
    return (0.0, 0.0, 0.0)


@kernel
def chain_first_moment(kin: np.ndarray) -> Vec3:
    """``m_arm zeta``, kg m (well defined for a massless arm too)."""
    return vec3(kin, K_HARM)


@kernel
def chain_inertia(kin: np.ndarray) -> Mat3:
    """The arm's part of Eq. 11-12 (corrected): ``sum_k R_k I_k R_k^T + m_k (|p_k|^2 I - p_k p_k^T)``
    plus the load's point term, about O_h, body axes, kg m^2. ``J_tot = J_h +`` this."""
    return mat_from_array(kin, K_JARM)


@kernel
def chain_gravity_torque(kin: np.ndarray, g_body: Vec3) -> Vec3:
    """Eq. 8 (corrected) for any arm: ``tau_arm = m_arm zeta x g_body = m_arm g (R^T e3) x zeta``
    with ``g_body = R^T (-g e3)`` (m/s^2), N m."""
    return cross(vec3(kin, K_HARM), g_body)


@kernel
def chain_inertia_partial(kin: np.ndarray, j: int) -> Mat3:
    """``dJ_tot/dtheta_j`` (kg m^2/rad) by general-core.md's subtree formula:
    ``[a x] J_S - J_S [a x] + 2 (h_S . t) I - h_S t^T - t h_S^T`` (``h_S = m_S c_S``)."""
    kb = KIN_HEAD + j * KIN_STRIDE
    a = vec3(kin, kb + KL_A)
    t = vec3(kin, kb + KL_T)
    h = vec3(kin, kb + KL_HS)
    J = mat_from_array(kin, kb + KL_JS)
    # ([a x] J)_ik = (a x J[:, k])_i ; (J [a x])_ik = -(a x J[i, :])_k by symmetry of J: (J[a x]) = -([a x] J)^T
    c0 = cross(a, (J[0][0], J[1][0], J[2][0]))
    c1 = cross(a, (J[0][1], J[1][1], J[2][1]))
    c2 = cross(a, (J[0][2], J[1][2], J[2][2]))
    aJ = ((c0[0], c1[0], c2[0]), (c0[1], c1[1], c2[1]), (c0[2], c1[2], c2[2]))
    d = 2.0 * dot(h, t)
    return (
        (aJ[0][0] + aJ[0][0] + d - 2.0 * h[0] * t[0], aJ[0][1] + aJ[1][0] - h[0] * t[1] - t[0] * h[1],
         aJ[0][2] + aJ[2][0] - h[0] * t[2] - t[0] * h[2]),
        (aJ[1][0] + aJ[0][1] - h[1] * t[0] - t[1] * h[0], aJ[1][1] + aJ[1][1] + d - 2.0 * h[1] * t[1],
         aJ[1][2] + aJ[2][1] - h[1] * t[2] - t[1] * h[2]),
        (aJ[2][0] + aJ[0][2] - h[2] * t[0] - t[2] * h[0], aJ[2][1] + aJ[1][2] - h[2] * t[1] - t[2] * h[1],
         aJ[2][2] + aJ[2][2] + d - 2.0 * h[2] * t[2]),
    )


@block
def chain_inertia_rate_times(kin: np.ndarray, thd, w: Vec3) -> Vec3:
    """``J_dot omega = sum_j thd_j (dJ/dtheta_j) omega`` without forming ``J_dot``, kg m^2/s^2:
    per joint ``a x (J_S w) - J_S (a x w) + 2 (h_S . t) w - h_S (t . w) - t (h_S . w)``."""
    n = int(kin[K_N])
    out = (0.0, 0.0, 0.0)
    for j in range(n):
        kb = KIN_HEAD + j * KIN_STRIDE
        a = vec3(kin, kb + KL_A)
        t = vec3(kin, kb + KL_T)
        h = vec3(kin, kb + KL_HS)
        J = mat_from_array(kin, kb + KL_JS)
        v = sub(cross(a, matvec(J, w)), matvec(J, cross(a, w)))
        v = add(v, sub(scale(w, 2.0 * dot(h, t)), add(scale(h, dot(t, w)), scale(t, dot(h, w)))))
        out = add(out, scale(v, thd[j]))
    return out


@block
def chain_ee_jacobian(kin: np.ndarray, Jee: np.ndarray) -> None:
    """End-effector position Jacobian ``d p_ee / d theta`` (m/rad), body axes, row-major 3 x n
    into ``Jee`` (length ``>= 3 n``): column ``j`` is ``a_j x p_ee + t_j`` for ``j <= tip_link``."""
    n = int(kin[K_N])
    tip = int(kin[K_TIP])
    pee = vec3(kin, K_PEE)
    for j in range(n):
        col = (0.0, 0.0, 0.0)
        if j <= tip:
            kb = KIN_HEAD + j * KIN_STRIDE
            col = add(cross(vec3(kin, kb + KL_A), pee), vec3(kin, kb + KL_T))
        Jee[j] = col[0]
        Jee[n + j] = col[1]
        Jee[2 * n + j] = col[2]


@kernel
def chain_torque_sat(chain: np.ndarray, k: int, tau: float) -> float:
    """Joint ``k``'s torque limit ``|tau| <= tau_max_k`` (N m)."""
    lim = chain[CHAIN_HEAD + k * CHAIN_STRIDE + CJ_TAU]
    return min(lim, max(-lim, tau))


# ------------------------------------------------------------------ dynamics: CRBA and RNEA


@block
def _crba_joints(kin: np.ndarray, M: np.ndarray, ld: int, off: int, base: bool) -> None:
    """Write the joint columns of the mass matrix (row-major, leading dimension ``ld``, joints at
    rows/columns ``off + j``): ``f = I_Sj s_j = (J_S a + h_S x t, m_S t - h_S x a)``,
    ``M_ij = s_i . f`` for ``i <= j``; with ``base`` also the u rows (0-2, ``f`` linear) and the
    omega rows (3-5, ``f`` angular) of the floating base."""
    n = int(kin[K_N])
    for j in range(n):
        kb = KIN_HEAD + j * KIN_STRIDE
        a = vec3(kin, kb + KL_A)
        t = vec3(kin, kb + KL_T)
        mS = kin[kb + KL_MS]
        h = vec3(kin, kb + KL_HS)
        fn = add(matvec(mat_from_array(kin, kb + KL_JS), a), cross(h, t))
        ff = sub(scale(t, mS), cross(h, a))
        cj = off + j
        if base:
            for i in range(3):
                M[i * ld + cj] = ff[i]
                M[cj * ld + i] = ff[i]
                M[(3 + i) * ld + cj] = fn[i]
                M[cj * ld + 3 + i] = fn[i]
        for i in range(j + 1):
            ib = KIN_HEAD + i * KIN_STRIDE
            v = dot(vec3(kin, ib + KL_A), fn) + dot(vec3(kin, ib + KL_T), ff)
            M[(off + i) * ld + cj] = v
            M[cj * ld + off + i] = v


@block
def chain_mass_matrix(kin: np.ndarray, M: np.ndarray) -> None:
    """The arm's fixed-base joint-space mass matrix ``M(theta)`` (CRBA), kg m^2, row-major n x n
    into ``M`` (length ``>= n^2``), the load included."""
    n = int(kin[K_N])
    _crba_joints(kin, M, n, 0, False)


@block
def _rnea(kin: np.ndarray, w: Vec3, u: Vec3, thd, gb: Vec3, fs: np.ndarray) -> tuple[Vec3, Vec3]:
    """RNEA at zero acceleration of base and joints, base moving with ``(omega, u)``, gravity
    ``gb`` (body axes) on every link: ``fs[6 j : 6 j + 6]`` gets the subtree force ``F_j``
    ``(n, f)`` at O_h (N m, N); returns the chain's total ``F_0`` (zeros without an arm).

    ``V_k = V_{k-1} + s_k thd_k``, ``A_k = A_{k-1} + (V_k x s_k) thd_k`` with ``V_-1 = (omega, u)``
    and ``A_-1 = (0, -gb)``; ``f_k = I_k A_k + V_k x* I_k V_k``."""
    n = int(kin[K_N])
    Vw = w
    Vv = u
    Aw = (0.0, 0.0, 0.0)
    Av = (-gb[0], -gb[1], -gb[2])
    for k in range(n):
        kb = KIN_HEAD + k * KIN_STRIDE
        a = vec3(kin, kb + KL_A)
        t = vec3(kin, kb + KL_T)
        qd = thd[k]
        Vw = add(Vw, scale(a, qd))
        Vv = add(Vv, scale(t, qd))
        Aw = add(Aw, scale(cross(Vw, a), qd))
        Av = add(Av, scale(add(cross(Vw, t), cross(Vv, a)), qd))
        m = kin[kb + KL_M]
        h = vec3(kin, kb + KL_H)
        J = mat_from_array(kin, kb + KL_J)
        IVn = add(matvec(J, Vw), cross(h, Vv))
        IVf = sub(scale(Vv, m), cross(h, Vw))
        fn = add(add(matvec(J, Aw), cross(h, Av)), add(cross(Vw, IVn), cross(Vv, IVf)))
        ff = add(sub(scale(Av, m), cross(h, Aw)), cross(Vw, IVf))
        _store3(fs, 6 * k, fn)
        _store3(fs, 6 * k + 3, ff)
    Fn = (0.0, 0.0, 0.0)
    Ff = (0.0, 0.0, 0.0)
    for k in range(n - 1, -1, -1):
        Fn = add(Fn, vec3(fs, 6 * k))
        Ff = add(Ff, vec3(fs, 6 * k + 3))
        _store3(fs, 6 * k, Fn)
        _store3(fs, 6 * k + 3, Ff)
    return Fn, Ff


@block
def chain_bias(kin: np.ndarray, thd, g_body: Vec3, fs: np.ndarray, b: np.ndarray) -> None:
    """The arm on a body held still: ``b = C(theta, thd) thd + G`` (N m, length n) with gravity
    ``g_body`` (body axes, m/s^2), so ``M theta_dd + b = tau``; ``fs``: scratch ``>= 6 n``."""
    n = int(kin[K_N])
    z = (0.0, 0.0, 0.0)
    _rnea(kin, z, z, thd, g_body, fs)
    for j in range(n):
        kb = KIN_HEAD + j * KIN_STRIDE
        b[j] = dot(vec3(kin, kb + KL_A), vec3(fs, 6 * j)) + dot(vec3(kin, kb + KL_T), vec3(fs, 6 * j + 3))


@kernel
def chain_planar_axis(chain: np.ndarray) -> int:
    """``i`` when every joint axis is exactly ``+-e_i`` and every origin rotation exactly the identity
    (the packed per-joint flags, found at packing): then ``R_k = Rot(e_i, phi_k)`` with the cumulative
    angle ``phi_k = sum_{j<=k} sign_j theta_j``; else -1 (also without an arm). The planar fast paths
    (:func:`chain_plant_terms`, :func:`chain_planar_inertia`) take ``i = 0`` (axes ``+-e_x``: the paper
    arm, quad-hook, hexa-tilted); other chains take the general path."""
    return chain_planar_axis_at(chain, 0)


@kernel
def chain_planar_axis_at(a: np.ndarray, c0: int) -> int:
    """:func:`chain_planar_axis` of the packed chain stored at ``a[c0 : c0 + CHAIN_SIZE]`` (the
    parameter vector at ``P_CHAIN``), read in place: a slice would build a new array struct per call."""
    n = int(a[c0 + C_N])
    if n == 0:
        return -1
    i = a[c0 + CHAIN_HEAD + CJ_AXIS_IDX]
    if i < 0.0:
        return -1
    for k in range(n):
        b = c0 + CHAIN_HEAD + k * CHAIN_STRIDE
        if a[b + CJ_AXIS_IDX] != i or a[b + CJ_ROT_ID] == 0.0:
            return -1
    return int(i)


@kernel
def _planar_link(chain: np.ndarray, c0: int, k: int, o: Vec3, cp: float, sp: float, phi: float, th_k: float):
    """Link ``k`` of a planar chain about ``e_x`` (:func:`chain_planar_axis` ``= 0``) from the parent's
    joint origin ``o`` and ``cos, sin`` of its angle ``phi`` (the root: ``o`` the pivot, angle 0):
    ``(sign, o_k, phi_k, c, s, p_k, m_k, h_k, J_k)``, the link's joint origin, cumulative angle and its
    cos/sin, CoM, mass, first moment and inertia about O_h (body axes), without the load.

    ``R_k = Rot(e_x, phi_k)`` keeps ``I_xx``, turns ``(I_xy, I_xz)`` by ``phi`` and the y-z block by
    the 2-D congruence: one sin/cos per joint; out-of-plane offsets and products of inertia are kept.
    The packed chain is read at ``chain[c0:]`` (0, or ``P_CHAIN`` in the parameter vector)."""
    bk = c0 + CHAIN_HEAD + k * CHAIN_STRIDE
    sg = chain[bk + CJ_AXIS_SIGN]
    xyz = vec3(chain, bk + CJ_XYZ)
    o = (o[0] + xyz[0], o[1] + cp * xyz[1] - sp * xyz[2], o[2] + sp * xyz[1] + cp * xyz[2])
    phi += sg * th_k
    s, c = sincos_inline(phi)
    cl = vec3(chain, bk + CJ_COM)
    m = chain[bk + CJ_MASS]
    p = (o[0] + cl[0], o[1] + c * cl[1] - s * cl[2], o[2] + s * cl[1] + c * cl[2])
    ib = bk + CJ_INERTIA
    ixy = chain[ib + 1]
    ixz = chain[ib + 2]
    iyy = chain[ib + 4]
    iyz = chain[ib + 5]
    izz = chain[ib + 8]
    cc = c * c
    ss = s * s
    cs = c * s
    rxy = c * ixy - s * ixz
    rxz = s * ixy + c * ixz
    ryz = cs * (iyy - izz) + (cc - ss) * iyz
    Jc = ((chain[ib], rxy, rxz), (rxy, cc * iyy - 2.0 * cs * iyz + ss * izz, ryz),
          (rxz, ryz, ss * iyy + 2.0 * cs * iyz + cc * izz))
    return sg, o, phi, c, s, p, m, scale(p, m), _sym_add(Jc, point_inertia(m, p))


@kernel
def chain_planar_tip(chain: np.ndarray, th) -> Vec3:
    """End effector (the tip link's offset point) in body axes from O_h, m, of a planar chain about
    ``e_x`` (:func:`chain_planar_axis` ``= 0``) with a tip link: the joint origins and cumulative
    angles of :func:`_planar_link` from the root to the tip link only, one sin/cos per joint, the
    point placed as the planar plant pass places the load (the same numbers bit for bit)."""
    tip = int(chain[C_TIP])
    o = vec3(chain, C_PIVOT)
    phi = 0.0
    c = 1.0
    s = 0.0
    for k in range(tip + 1):
        bk = CHAIN_HEAD + k * CHAIN_STRIDE
        xyz = vec3(chain, bk + CJ_XYZ)
        o = (o[0] + xyz[0], o[1] + c * xyz[1] - s * xyz[2], o[2] + s * xyz[1] + c * xyz[2])
        phi += chain[bk + CJ_AXIS_SIGN] * th[k]
        s, c = sincos_inline(phi)
    tl = vec3(chain, C_TIP_OFFSET)
    return (o[0] + tl[0], o[1] + c * tl[1] - s * tl[2], o[2] + s * tl[1] + c * tl[2])


# per-link record of the planar plant pass (scratch ``rec``): what its backward pass reads
PR_M = 0  # link mass (+ load on the tip link)
PR_H = 1  # first moment about O_h (3)
PR_J = 4  # inertia about O_h, upper triangle (6): xx, xy, xz, yy, yz, zz
PR_SG = 10  # axis sign
PR_T = 11  # (t_y, t_z) of t = o x a (t_x = 0)
PR_F = 13  # the link force's components that meet the joint axes: n_x, f_y, f_z
PR_STRIDE = 16
PLANAR_REC_SIZE = MAX_JOINTS * PR_STRIDE


@kernel
def planar_plant_terms_at(
    chain: np.ndarray, c0: int, n: int, th, ith: int, thd, ithd: int, w: Vec3, g_body: Vec3, m_load: float,
    rec: np.ndarray, ir: int, M: np.ndarray, iM: int, b: np.ndarray, ib: int, with_rate: bool = True
) -> tuple[Mat3, Vec3, Vec3]:
    """:func:`chain_paper_terms`' ``(J_arm, h_arm, J_dot omega)``, ``M`` and ``b`` for a planar chain
    about ``e_x`` (:func:`chain_planar_axis` ``= 0``), without filling ``kin`` or the subtree forces:
    ``rec`` (``>= PLANAR_REC_SIZE``) keeps per link only what the backward pass reads.

    Link ``k`` turns about x by ``phi_k`` (:func:`_planar_link`), so ``a_k = (sign_k, 0, 0)``,
    ``t_k = o_k x a_k = sign_k (0, o_z, -o_y)``. The base-at-rest RNEA has ``Vw = (omega, 0, 0)``,
    ``Vv = (0, v_y, v_z)`` and ``Aw = Vw x a = 0`` exactly; ``Av = -g_body + (0, Av_y, Av_z)``: the
    in-plane recursion is scalar. Only ``n_x``, ``f_y``, ``f_z`` of a link force meet the joint
    motions ``s_j = (a_j, t_j)``, so ``b_j = s_j . F_j`` needs those three. ``J_dot omega`` is summed per
    link as in :func:`chain_paper_terms`; the CRBA column uses ``s_i . f`` with the zeros of ``s_i``
    dropped. The arithmetic is the general path's with its exact zeros removed (a test checks the
    outputs against it on random planar chains).

    ``with_rate=False`` (a literal at the call, so the compiler drops the code) skips ``J_dot omega``
    (returned as zeros) for a caller that needs only ``M`` and ``b``.

    Every array is read in place at an offset: the packed chain at ``chain[c0:]``, ``theta`` at
    ``th[ith:]``, ``theta_dot`` at ``thd[ithd:]``, the records at ``rec[ir:]``, ``M`` at ``M[iM:]`` and
    ``b`` at ``b[ib:]`` (the paper plant passes its state, parameter vector and one scratch with
    their offsets): a numba slice per argument would build an array struct per evaluation. ``n`` is
    the joint count ``chain[c0 + C_N]``, passed so that a caller can give a constant (the paper
    plant's 2) and the compiler unroll the passes over the joints."""
    tip = int(chain[c0 + C_TIP])
    o = vec3(chain, c0 + C_PIVOT)
    phi = 0.0
    cp = 1.0  # cos, sin of the parent's angle phi_{k-1} (the root frame: body axes)
    sp = 0.0
    om = 0.0  # Vw = (om, 0, 0)
    vy = 0.0  # Vv = (0, vy, vz)
    vz = 0.0
    # Av = (-g_x, avy, avz), Aw = 0: gravity's x component enters only n_y, n_z and f_x, which no
    # joint motion meets
    avy = -g_body[1]
    avz = -g_body[2]
    jx = 0.0
    jy = 0.0
    jz = 0.0
    for k in range(n):
        sg, o, phi, c, s, p, m, h, J = _planar_link(chain, c0, k, o, cp, sp, phi, th[ith + k])
        if k == tip and m_load != 0.0:  # the load: a point mass at its point of the tip link
            tl = vec3(chain, c0 + C_LOAD_POINT)
            pl = (o[0] + tl[0], o[1] + c * tl[1] - s * tl[2], o[2] + s * tl[1] + c * tl[2])
            m += m_load
            h = add(h, scale(pl, m_load))
            J = _sym_add(J, point_inertia(m_load, pl))
        ty = sg * o[2]
        tz = -sg * o[1]
        cp = c
        sp = s
        # RNEA forward, base at rest: V += s_k qd, A += (V x s_k) qd
        qd = thd[ithd + k]
        om += sg * qd
        vy += ty * qd
        vz += tz * qd
        avy += (sg * vz - om * tz) * qd
        avz += (om * ty - sg * vy) * qd
        # f = (h x Av + Vw x IVn + Vv x IVf, m Av + Vw x IVf) with IVf = m Vv - h x Vw; n_x, f_y, f_z
        f1 = m * vy - om * h[2]
        f2 = m * vz + om * h[1]
        r = ir + k * PR_STRIDE
        rec[r + PR_M] = m
        _store3(rec, r + PR_H, h)
        rec[r + PR_J] = J[0][0]
        rec[r + PR_J + 1] = J[0][1]
        rec[r + PR_J + 2] = J[0][2]
        rec[r + PR_J + 3] = J[1][1]
        rec[r + PR_J + 4] = J[1][2]
        rec[r + PR_J + 5] = J[2][2]
        rec[r + PR_SG] = sg
        rec[r + PR_T] = ty
        rec[r + PR_T + 1] = tz
        rec[r + PR_F] = h[1] * avz - h[2] * avy + vy * f2 - vz * f1
        rec[r + PR_F + 1] = m * avy - om * f2
        rec[r + PR_F + 2] = m * avz + om * f1
        if with_rate:
            # dJ_k/dt w = Vw x (J w) - J (Vw x w) + 2 (h . Vv) w - h (Vv . w) - Vv (h . w)
            Jw = matvec(J, w)
            hv = 2.0 * (h[1] * vy + h[2] * vz)
            vw = vy * w[1] + vz * w[2]
            hw = dot(h, w)
            jx += -om * (J[0][2] * w[1] - J[0][1] * w[2]) + hv * w[0] - h[0] * vw
            jy += -om * Jw[2] - om * (J[1][2] * w[1] - J[1][1] * w[2]) + hv * w[1] - h[1] * vw - vy * hw
            jz += om * Jw[1] - om * (J[2][2] * w[1] - J[2][1] * w[2]) + hv * w[2] - h[2] * vw - vz * hw
    mS = 0.0
    h0 = 0.0
    h1 = 0.0
    h2 = 0.0
    s00 = 0.0
    s01 = 0.0
    s02 = 0.0
    s11 = 0.0
    s12 = 0.0
    s22 = 0.0
    Fn = 0.0
    Fy = 0.0
    Fz = 0.0
    for j in range(n - 1, -1, -1):  # subtree composites and forces, tip to root
        r = ir + j * PR_STRIDE
        mS += rec[r + PR_M]
        h0 += rec[r + PR_H]
        h1 += rec[r + PR_H + 1]
        h2 += rec[r + PR_H + 2]
        s00 += rec[r + PR_J]
        s01 += rec[r + PR_J + 1]
        s02 += rec[r + PR_J + 2]
        s11 += rec[r + PR_J + 3]
        s12 += rec[r + PR_J + 4]
        s22 += rec[r + PR_J + 5]
        sg = rec[r + PR_SG]
        ty = rec[r + PR_T]
        tz = rec[r + PR_T + 1]
        Fn += rec[r + PR_F]
        Fy += rec[r + PR_F + 1]
        Fz += rec[r + PR_F + 2]
        b[ib + j] = sg * Fn + (ty * Fy + tz * Fz)
        # CRBA column j: f = I_Sj s_j; only f_n,x and f_f,(y, z) meet s_i
        cn0 = sg * s00 + h1 * tz - h2 * ty
        cf1 = mS * ty - sg * h2
        cf2 = mS * tz + sg * h1
        M[iM + j * n + j] = sg * cn0 + ty * cf1 + tz * cf2
        for q in range(j):
            rq = ir + q * PR_STRIDE
            v = rec[rq + PR_SG] * cn0 + rec[rq + PR_T] * cf1 + rec[rq + PR_T + 1] * cf2
            M[iM + q * n + j] = v
            M[iM + j * n + q] = v
    return ((s00, s01, s02), (s01, s11, s12), (s02, s12, s22)), (h0, h1, h2), (jx, jy, jz)


@kernel
def _planar_plant_terms(
    chain: np.ndarray, th, thd, w: Vec3, g_body: Vec3, m_load: float, rec: np.ndarray, M: np.ndarray,
    b: np.ndarray, with_rate: bool = True
) -> tuple[Mat3, Vec3, Vec3]:
    """:func:`planar_plant_terms_at` with every array from its start (the same arithmetic)."""
    return planar_plant_terms_at(chain, 0, int(chain[C_N]), th, 0, thd, 0, w, g_body, m_load, rec, 0, M, 0, b, 0,
                                 with_rate)


@kernel
def chain_planar_inertia(chain: np.ndarray, th, thd, m_load: float) -> tuple[Mat3, Vec3, Mat3]:
    """``(J_arm, h_arm, J_dot)`` of a planar chain about ``e_x`` (:func:`chain_planar_axis` ``= 0``):
    ``J_tot - J_h`` (kg m^2), ``m_arm zeta`` (kg m) and ``J_dot = sum_j thd_j dJ_tot/dtheta_j``
    (kg m^2/s), in one forward pass with no scratch: what the attitude law's model needs.

    ``J_dot`` is summed per link: link ``k`` moves with ``V_k = (Vw, Vv) = sum_{j<=k} s_j thd_j``, so
    ``dJ_k/dt = [Vw x] J_k - J_k [Vw x] + 2 (h_k . Vv) I - h_k Vv^T - Vv h_k^T`` (general-core.md's
    subtree formula with the joint's ``(a, t)`` replaced by ``V_k``; the same sum over joints and
    links, reordered). With ``Vw = (omega, 0, 0)`` and ``Vv = (0, v_y, v_z)`` most entries vanish."""
    n = int(chain[C_N])
    tip = int(chain[C_TIP])
    o = vec3(chain, C_PIVOT)
    phi = 0.0
    cp = 1.0
    sp = 0.0
    om = 0.0
    vy = 0.0
    vz = 0.0
    z3 = (0.0, 0.0, 0.0)
    JA = (z3, z3, z3)
    hA = z3
    d00 = 0.0
    d01 = 0.0
    d02 = 0.0
    d11 = 0.0
    d12 = 0.0
    d22 = 0.0
    for k in range(n):
        sg, o, phi, c, s, p, m, h, J = _planar_link(chain, 0, k, o, cp, sp, phi, th[k])
        if k == tip and m_load != 0.0:
            tl = vec3(chain, C_LOAD_POINT)
            pl = (o[0] + tl[0], o[1] + c * tl[1] - s * tl[2], o[2] + s * tl[1] + c * tl[2])
            h = add(h, scale(pl, m_load))
            J = _sym_add(J, point_inertia(m_load, pl))
        cp = c
        sp = s
        qd = thd[k]
        om += sg * qd
        vy += sg * o[2] * qd
        vz += -sg * o[1] * qd
        JA = _sym_add(JA, J)
        hA = add(hA, h)
        hv = 2.0 * (h[1] * vy + h[2] * vz)
        d00 += hv
        d01 += -om * J[0][2] - h[0] * vy
        d02 += om * J[0][1] - h[0] * vz
        d11 += -2.0 * om * J[1][2] + hv - 2.0 * h[1] * vy
        d12 += om * (J[1][1] - J[2][2]) - (h[1] * vz + vy * h[2])
        d22 += 2.0 * om * J[1][2] + hv - 2.0 * h[2] * vz
    return JA, hA, ((d00, d01, d02), (d01, d11, d12), (d02, d12, d22))


@kernel
def chain_plant_terms(
    chain: np.ndarray, th, thd, w: Vec3, g_body: Vec3, m_load: float, kin: np.ndarray, M: np.ndarray,
    b: np.ndarray, fs: np.ndarray, with_rate: bool = True
) -> tuple[Mat3, Vec3, Vec3]:
    """What the paper plant needs of the arm: ``(J_arm, h_arm, J_dot omega)``, ``M`` and ``b = C thd + G``
    as :func:`chain_paper_terms`. A planar chain about ``e_x`` takes :func:`_planar_plant_terms` (inlined,
    ``kin`` its record scratch, ``fs`` unused; ``kin`` is then not the kinematics), any other chain
    :func:`chain_paper_terms`. ``with_rate=False``: the planar path skips ``J_dot omega`` (zeros; the
    general path computes it anyway)."""
    if chain_planar_axis(chain) == 0:
        return _planar_plant_terms(chain, th, thd, w, g_body, m_load, kin, M, b, with_rate)
    return chain_paper_terms(chain, th, thd, w, g_body, m_load, kin, M, b, fs)


@kernel
def chain_plant_terms_planar(
    chain: np.ndarray, th, thd, w: Vec3, g_body: Vec3, m_load: float, kin: np.ndarray, M: np.ndarray,
    b: np.ndarray, fs: np.ndarray, with_rate: bool = True
) -> tuple[Mat3, Vec3, Vec3]:
    """:func:`chain_plant_terms` of a planar chain about ``e_x`` only (NaN for any other): what a
    plant compiled for such arms needs, without compiling :func:`chain_paper_terms`."""
    if chain_planar_axis(chain) == 0:
        return _planar_plant_terms(chain, th, thd, w, g_body, m_load, kin, M, b, with_rate)
    nan3 = (np.nan, np.nan, np.nan)
    return (nan3, nan3, nan3), nan3, nan3


@block
def chain_paper_terms(
    chain: np.ndarray, th, thd, w: Vec3, g_body: Vec3, m_load: float, kin: np.ndarray, M: np.ndarray,
    b: np.ndarray, fs: np.ndarray
) -> tuple[Mat3, Vec3, Vec3]:
    """Everything the paper plant (Eq. 5-6, corrected) needs of the arm, in one pass: the same
    results as :func:`chain_fk` (``kin`` filled alike), then :func:`chain_mass_matrix` (``M``,
    kg m^2, n x n), :func:`chain_bias` (``b = C thd + G``, N m, length n; ``fs`` the subtree
    forces, ``>= 6 n``) and :func:`chain_inertia_rate_times`, to round-off.

    ``th``, ``thd``: joint angles (rad) and rates (rad/s); ``w``: body rate (rad/s, body axes);
    ``g_body``: gravity in body axes (m/s^2); ``m_load``: carried load (kg). Returns
    ``(J_arm, h_arm, J_dot omega)``: ``J_tot - J_h`` (kg m^2), ``m_arm zeta`` (kg m; ``tau_arm =
    h_arm x g_body``) and ``J_dot omega`` (kg m^2/s^2).

    Why it is cheaper than the separate calls: link ``k``'s record is used while in registers.
    The forward pass runs the RNEA velocities ``V_k = (Vw, Vv) = sum_{j<=k} s_j thd_j`` and
    accelerations, and ``J_dot omega`` per link rather than per subtree: ``dJ_k/dt`` of a body
    moving with ``V_k`` is the subtree formula with ``(a_j, t_j)`` replaced by ``(Vw, Vv)``, so
    ``J_dot omega = sum_k Vw x (J_k w) - J_k (Vw x w) + 2 (h_k . Vv) w - h_k (Vv . w) - Vv (h_k . w)``
    (the same sum over joints and links, reordered). One backward pass then forms the subtree
    composites, the subtree forces with ``b_j = s_j . F_j``, and the CRBA column ``j``.

    The plant calls :func:`chain_plant_terms`, which takes a planar chain's fast path instead."""
    n = int(chain[C_N])
    tip = int(chain[C_TIP])
    kin[K_N] = n
    kin[K_TIP] = tip
    R = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    o = vec3(chain, C_PIVOT)
    pee = (0.0, 0.0, 0.0)
    Vw = (0.0, 0.0, 0.0)
    Vv = (0.0, 0.0, 0.0)
    Aw = (0.0, 0.0, 0.0)
    Av = (-g_body[0], -g_body[1], -g_body[2])
    jdw = (0.0, 0.0, 0.0)
    for k in range(n):
        R, o, a = _fk_link(chain, k, R, o, th[k])
        p, m, h, J = _link_inertia(chain, k, R, o)
        if k == tip:
            pee = add(o, matvec(R, vec3(chain, C_TIP_OFFSET)))
            pl = add(o, matvec(R, vec3(chain, C_LOAD_POINT)))
            m += m_load
            h = add(h, scale(pl, m_load))
            J = _sym_add(J, point_inertia(m_load, pl))
        t = cross(o, a)
        _store_link(kin, k, R, o, a, t, p, m, h, J)
        # RNEA forward (as _rnea, base at rest): f_k = I_k A_k + V_k x* I_k V_k
        qd = thd[k]
        Vw = add(Vw, scale(a, qd))
        Vv = add(Vv, scale(t, qd))
        Aw = add(Aw, scale(cross(Vw, a), qd))
        Av = add(Av, scale(add(cross(Vw, t), cross(Vv, a)), qd))
        IVn = add(matvec(J, Vw), cross(h, Vv))
        IVf = sub(scale(Vv, m), cross(h, Vw))
        fn = add(add(matvec(J, Aw), cross(h, Av)), add(cross(Vw, IVn), cross(Vv, IVf)))
        ff = add(sub(scale(Av, m), cross(h, Aw)), cross(Vw, IVf))
        _store3(fs, 6 * k, fn)
        _store3(fs, 6 * k + 3, ff)
        # dJ_k/dt w, link k moving with V_k
        v = sub(cross(Vw, matvec(J, w)), matvec(J, cross(Vw, w)))
        v = add(v, sub(scale(w, 2.0 * dot(h, Vv)), add(scale(h, dot(Vv, w)), scale(Vv, dot(h, w)))))
        jdw = add(jdw, v)
    _store3(kin, K_PEE, pee)
    mS = 0.0
    hS = (0.0, 0.0, 0.0)
    JS = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    Fn = (0.0, 0.0, 0.0)
    Ff = (0.0, 0.0, 0.0)
    for j in range(n - 1, -1, -1):
        kb = KIN_HEAD + j * KIN_STRIDE
        mS += kin[kb + KL_M]
        hS = add(hS, vec3(kin, kb + KL_H))
        JS = mat_add(JS, mat_from_array(kin, kb + KL_J))
        kin[kb + KL_MS] = mS
        _store3(kin, kb + KL_HS, hS)
        _store9(kin, kb + KL_JS, JS)
        a = vec3(kin, kb + KL_A)
        t = vec3(kin, kb + KL_T)
        Fn = add(Fn, vec3(fs, 6 * j))
        Ff = add(Ff, vec3(fs, 6 * j + 3))
        _store3(fs, 6 * j, Fn)
        _store3(fs, 6 * j + 3, Ff)
        b[j] = dot(a, Fn) + dot(t, Ff)
        # CRBA column j: f = I_Sj s_j, M_ij = s_i . f (i <= j)
        cn = add(matvec(JS, a), cross(hS, t))
        cf = sub(scale(t, mS), cross(hS, a))
        M[j * n + j] = dot(a, cn) + dot(t, cf)
        for i in range(j):
            ib = KIN_HEAD + i * KIN_STRIDE
            v = dot(vec3(kin, ib + KL_A), cn) + dot(vec3(kin, ib + KL_T), cf)
            M[i * n + j] = v
            M[j * n + i] = v
    kin[K_MARM] = mS
    _store3(kin, K_HARM, hS)
    _store9(kin, K_JARM, JS)
    return JS, hS, jdw


@block
def chain_floating_assemble(
    kin: np.ndarray,
    m_h: float,
    J_h: Mat3,
    u: Vec3,
    w: Vec3,
    thd,
    g_body: Vec3,
    f_body: Vec3,
    tau_body: Vec3,
    tau_joint,
    fs: np.ndarray,
    M: np.ndarray,
    r: np.ndarray,
) -> None:
    """Exact floating-base dynamics of body + chain + load, ``M nu_dot = r``, in the convention of
    :func:`aeromanip.model.full_plant.assemble`: ``nu = [u, omega, theta_dot]`` (``u = R^T v``,
    m/s; rad/s), body axes, gravity ``g_body`` on every mass, body of mass ``m_h`` (kg) at O_h
    with inertia ``J_h`` (kg m^2, about O_h). Applied loads at O_h in body axes: ``f_body`` (N,
    thrust, drag, external), ``tau_body`` (N m) and joint torques ``tau_joint`` (N m, already
    limited). ``M`` row-major ``(6 + n)^2``, ``r = Q - h`` length ``6 + n``, ``fs`` ``>= 6 n``.
    Solve with :func:`solve_spd` ``(M, r, 6 + n)``."""
    n = int(kin[K_N])
    N = 6 + n
    for i in range(N * N):
        M[i] = 0.0
    mt = m_h + kin[K_MARM]
    h = vec3(kin, K_HARM)
    J = mat_add(J_h, mat_from_array(kin, K_JARM))
    for i in range(3):
        M[i * N + i] = mt
        for k in range(3):
            M[(3 + i) * N + 3 + k] = J[i][k]
    # M_u,omega = -[h x]; M_omega,u = [h x]
    M[0 * N + 4] = h[2]
    M[0 * N + 5] = -h[1]
    M[1 * N + 3] = -h[2]
    M[1 * N + 5] = h[0]
    M[2 * N + 3] = h[1]
    M[2 * N + 4] = -h[0]
    M[4 * N + 0] = h[2]
    M[5 * N + 0] = -h[1]
    M[3 * N + 1] = -h[2]
    M[5 * N + 1] = h[0]
    M[3 * N + 2] = h[1]
    M[4 * N + 2] = -h[0]
    _crba_joints(kin, M, N, 6, True)
    # bias: chain by RNEA, the body (h = 0) in closed form
    Fn, Ff = _rnea(kin, w, u, thd, g_body, fs)
    gyro = cross(w, matvec(J_h, w))
    wu = cross(w, u)
    for i in range(3):
        r[i] = f_body[i] - Ff[i] - m_h * (wu[i] - g_body[i])
        r[3 + i] = tau_body[i] - Fn[i] - gyro[i]
    for j in range(n):
        kb = KIN_HEAD + j * KIN_STRIDE
        r[6 + j] = tau_joint[j] - (
            dot(vec3(kin, kb + KL_A), vec3(fs, 6 * j)) + dot(vec3(kin, kb + KL_T), vec3(fs, 6 * j + 3))
        )


solve_spd = cholesky_solve  # ``solve_spd(M, r, N)``: M x = r in place (r becomes x), M overwritten
