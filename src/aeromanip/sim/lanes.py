"""The lockstep lane engine: groups of ``LANES`` runs stepped together, the plant vectorised across them.

The batch engine (sim/batch.py) runs each run's whole loop alone: scalar code, no packed
instructions. Here a group of ``LANES`` runs advances step by step in lockstep:

* the **plant's RK4 step** (Eq. 5-6 of the paper plant, the hot part: 52-57 % of a step) runs
  on a structure-of-arrays state in one flat workspace per group, the lane index innermost
  (entry ``v`` of lane ``l`` at ``v * LANES + l``), every offset a compile-time constant, so the
  compiler emits packed (ymm, or zmm with AVX-512) instructions across the lanes. The sines and
  cosines of the arm's cumulative angles are model/trig.py's arithmetic, packed too;
* the **controllers, events, metrics, log and divergence check** stay per lane and scalar: the
  scalar loop's own code (``loop.tick_control_common``, the common scope's tick that
  ``loop.simulate_paper`` inlines, ``loop.tick_after``, ``loop.finish``), on each run's own rows;
* lanes stay in step by masks, not branches: a lane whose run diverged, was refused or has run
  its ``n_steps`` is inactive (its controllers, record and checks are skipped, its metrics
  frozen) while the plant still steps all lanes; per-lane choices inside the plant (rotor lag or
  none, the load on the tip link) are selects.

Compiled in parts, for the cold start: one stage's derivative (:func:`_lane_derivative`, called
four times per step), the controllers' tick and the per-run blocks are compiled side by side by
:mod:`aeromanip._parallel_compile` (:data:`COMPILE_PLAN`), then the group function around them;
the driver (:func:`lanes_batch`) is a plain loop over groups that sim/batch.py runs on threads.
A first batch compiled in 97-110 s with all of it inlined into one function, 35-40 s so.

The arithmetic of :func:`lanes_rk4` is the scalar path's (integrator._rk4_step over
paper_plant._paper_derivative's planar branch and chain._planar_plant_terms), operation for
operation, with no FMA contraction and no fast-math, so a run gives the same numbers bit for
bit as in the scalar engine (tests/test_sim_lanes.py). It holds the paper plant with a 2-joint arm
planar about ``e_x`` in the common controller scope (:func:`supports`); other runs take the
scalar engine.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from aeromanip._jit import block, kernel, python_of
from aeromanip._parallel_compile import Job
from aeromanip.layout import Field, Layout
from aeromanip.model.chain import (
    C_LOAD_POINT,
    C_N,
    C_PIVOT,
    C_TIP,
    CHAIN_HEAD,
    CHAIN_SIZE,
    CHAIN_STRIDE,
    CJ_AXIS_SIGN,
    CJ_COM,
    CJ_INERTIA,
    CJ_MASS,
    CJ_TAU,
    CJ_XYZ,
    _sym_add,
    chain_planar_axis,
)
from aeromanip.model.layout import (
    D_FORCE,
    D_TORQUE,
    D_WIND,
    MAX_ROTORS,
    N_DIST,
    N_PAR,
    N_RIGID,
    P_ALLOC,
    P_CHAIN,
    P_DRAG_LIN,
    P_DRAG_ROT,
    P_F_MAX,
    P_F_MIN,
    P_G,
    P_J_HEXA,
    P_M_HEXA,
    P_M_LOAD,
    P_N_ROT,
    P_T_ROT,
    X_P,
    X_Q,
    X_TH,
    X_V,
    X_W,
)
from aeromanip.model.linalg import add, cross, dot, mat_add, matvec, point_inertia, scale, solve2, solve3
from aeromanip.model.trig import REDUCTION_LIMIT, sincos_poly
from aeromanip.quat import quat_derivative, rotmat
from aeromanip.sim import loop as S

LANES = 8  # runs per group: two 4-wide ymm vectors per operation on AVX2 (more independent work per cycle)
NJ = 2  # joints of the arm the lane plant holds (the paper's)
NX_MAX = N_RIGID + 2 * NJ + MAX_ROTORS  # room of one state in the workspace
X_THD = X_TH + NJ
X_ROT = X_TH + 2 * NJ

# the group's flat workspace: fields of (entries x LANES), lane index innermost (entry v of
# lane l at offset + v * LANES + l)
LANE_WORKSPACE = Layout(
    "lane_workspace",
    "One group's flat workspace in the lane engine (sim/lanes.py): every field holds its entries "
    "for all ``LANES`` lanes, entry ``v`` of lane ``l`` at ``v * LANES + l``.",
    [
        Field("x", NX_MAX * LANES, "mixed", "the state (model STATE), room for MAX_ROTORS rotors"),
        Field("xt", NX_MAX * LANES, "mixed", "the RK4 trial state: the state each stage's derivative is taken at"),
        Field("k1", NX_MAX * LANES, "mixed", "RK4 stage 1: the state derivative"),
        Field("k2", NX_MAX * LANES, "mixed", "RK4 stage 2"),
        Field("k3", NX_MAX * LANES, "mixed", "RK4 stage 3"),
        Field("k4", NX_MAX * LANES, "mixed", "RK4 stage 4, and where each stage's derivative is written"),
        Field("f_cmd", MAX_ROTORS * LANES, "N", "rotor commands held over the step"),
        Field("tau_j", NJ * LANES, "N m", "joint torque commands held over the step"),
        Field("dist", N_DIST * LANES, "mixed", "disturbance (model DISTURBANCE): force, torque, wind"),
        Field("dt", LANES, "s", "the physics step"),
        Field("dt_x", NX_MAX * LANES, "s", "the physics step, repeated for each state entry"),
        Field("h6_x", NX_MAX * LANES, "s", "the physics step / 6, repeated for each state entry"),
        Field("phi", NJ * LANES, "rad", "each cumulative joint angle of the stage"),
        Field("trig", 2 * NJ * LANES, "1", "cos, sin of each cumulative joint angle of the stage"),
        Field("wrench", 6 * LANES, "mixed", "the rotors' body wrench of the stage: F (N), tau (N m)"),
        Field("par", N_PAR * LANES, "mixed", "the plant's parameter vector (model PARAMS)"),
    ],
)
OX = LANE_WORKSPACE.offset("x")
OXT = LANE_WORKSPACE.offset("xt")
OK1 = LANE_WORKSPACE.offset("k1")
OK2 = LANE_WORKSPACE.offset("k2")
OK3 = LANE_WORKSPACE.offset("k3")
OK4 = LANE_WORKSPACE.offset("k4")
OFC = LANE_WORKSPACE.offset("f_cmd")
OTJ = LANE_WORKSPACE.offset("tau_j")
ODIST = LANE_WORKSPACE.offset("dist")
ODT = LANE_WORKSPACE.offset("dt")
ODTX = LANE_WORKSPACE.offset("dt_x")
OH6X = LANE_WORKSPACE.offset("h6_x")
OPHI = LANE_WORKSPACE.offset("phi")
OTRIG = LANE_WORKSPACE.offset("trig")
OWR = LANE_WORKSPACE.offset("wrench")
OP = LANE_WORKSPACE.offset("par")
WS_LANES = LANE_WORKSPACE.size()

_PC = OP + P_CHAIN * LANES  # the packed chain within the parameters


def supports(plant: int, scope: int, par: np.ndarray) -> bool:
    """Whether the lane engine holds runs of plant ``plant`` (sim/plants.py) in the controller
    scope ``scope`` with parameter rows ``par`` (one per run): the paper plant, the common scope
    (which also means planar arms about e_x for plant and controller), 2 joints, one rotor count."""
    from aeromanip.control.controller import SCOPE_COMMON
    from aeromanip.sim.plants import PLANT_PAPER

    par = np.atleast_2d(par)
    if plant != PLANT_PAPER or scope != SCOPE_COMMON or par.shape[0] == 0:
        return False
    planar_axis = python_of(chain_planar_axis)
    return bool(
        np.all(par[:, P_CHAIN + C_N] == NJ)
        and np.all(par[:, P_N_ROT] == par[0, P_N_ROT])
        and all(planar_axis(row[P_CHAIN : P_CHAIN + CHAIN_SIZE]) == 0 for row in par)
    )


@kernel
def _lane_trig(ws: np.ndarray, xo: int) -> None:
    """cos, sin of the cumulative joint angles ``phi_k = sum_{j<=k} sign_j theta_j`` of the state at
    ``xo`` (chain._planar_link's, in its order): model/trig.py's arithmetic, packed across the
    lanes."""
    for k in range(NJ):
        for lane in range(LANES):
            phi = 0.0
            for j in range(k + 1):
                phi += ws[_PC + (CHAIN_HEAD + j * CHAIN_STRIDE + CJ_AXIS_SIGN) * LANES + lane] * ws[
                    xo + (X_TH + j) * LANES + lane]
            s, c = sincos_poly(phi)
            ws[OPHI + k * LANES + lane] = phi
            ws[OTRIG + (2 * k) * LANES + lane] = c
            ws[OTRIG + (2 * k + 1) * LANES + lane] = s
    # trig.sincos's large-angle branch, outside the packed loop: a lane with |phi| beyond the
    # reduction's range (a run far off, about to be stopped) takes libm
    for j in range(NJ * LANES):
        phi = ws[OPHI + j]
        if abs(phi) > REDUCTION_LIMIT:
            k = j // LANES
            lane = j % LANES
            ws[OTRIG + (2 * k) * LANES + lane] = math.cos(phi)
            ws[OTRIG + (2 * k + 1) * LANES + lane] = math.sin(phi)


@kernel
def _lane_rotor_slot(ws: np.ndarray, xo: int, do: int, nr: int, lane: int, i: int, lag: bool, f_min: float,
                     f_max: float, t_rot: float) -> float:
    """Rotor slot ``i`` of lane ``lane`` (:func:`_lane_rotors`): its lag rate into ``do``, and its
    acting thrust (0 past the rotor count)."""
    clipped = min(f_max, max(f_min, ws[OFC + i * LANES + lane]))
    xf = ws[xo + (X_ROT + i) * LANES + lane]
    # divided in every lane and selected (a lane without lag divides by 0 and drops it): a
    # division under a condition would not be packed
    rate = (clipped - xf) / t_rot
    ws[do + (X_ROT + i) * LANES + lane] = rate if lag else 0.0
    fi = xf if lag else clipped
    return fi if i < nr else 0.0


@kernel
def _lane_rotors(ws: np.ndarray, xo: int, do: int, nr: int) -> None:
    """rotors.acting_wrench per lane: the acting thrust (lag state, or the saturated command without
    lag, chosen per lane) summed into ``B f`` in rotor order, and the lag rates into ``do``.

    The loop over the lanes is the only loop, its body straight-line code over the MAX_ROTORS (12)
    slots written out (a slot past the rotor count adds 0 to the sums, exactly: they start at
    +0): the compiler then packs the lanes. A loop over the rotors inside, or outside with the
    sums in memory, stayed scalar or peeled lanes off into masked code (vmaskmovpd)."""
    for lane in range(LANES):
        t_rot = ws[OP + P_T_ROT * LANES + lane]
        f_max = ws[OP + P_F_MAX * LANES + lane]
        f_min = ws[OP + P_F_MIN * LANES + lane]
        lag = t_rot > 0.0
        f0 = _lane_rotor_slot(ws, xo, do, nr, lane, 0, lag, f_min, f_max, t_rot)
        f1 = _lane_rotor_slot(ws, xo, do, nr, lane, 1, lag, f_min, f_max, t_rot)
        f2 = _lane_rotor_slot(ws, xo, do, nr, lane, 2, lag, f_min, f_max, t_rot)
        f3 = _lane_rotor_slot(ws, xo, do, nr, lane, 3, lag, f_min, f_max, t_rot)
        f4 = _lane_rotor_slot(ws, xo, do, nr, lane, 4, lag, f_min, f_max, t_rot)
        f5 = _lane_rotor_slot(ws, xo, do, nr, lane, 5, lag, f_min, f_max, t_rot)
        f6 = _lane_rotor_slot(ws, xo, do, nr, lane, 6, lag, f_min, f_max, t_rot)
        f7 = _lane_rotor_slot(ws, xo, do, nr, lane, 7, lag, f_min, f_max, t_rot)
        f8 = _lane_rotor_slot(ws, xo, do, nr, lane, 8, lag, f_min, f_max, t_rot)
        f9 = _lane_rotor_slot(ws, xo, do, nr, lane, 9, lag, f_min, f_max, t_rot)
        f10 = _lane_rotor_slot(ws, xo, do, nr, lane, 10, lag, f_min, f_max, t_rot)
        f11 = _lane_rotor_slot(ws, xo, do, nr, lane, 11, lag, f_min, f_max, t_rot)
        for r in range(6):
            pa = OP + (P_ALLOC + r * MAX_ROTORS) * LANES + lane
            w = 0.0 + ws[pa] * f0
            w += ws[pa + LANES] * f1
            w += ws[pa + 2 * LANES] * f2
            w += ws[pa + 3 * LANES] * f3
            w += ws[pa + 4 * LANES] * f4
            w += ws[pa + 5 * LANES] * f5
            w += ws[pa + 6 * LANES] * f6
            w += ws[pa + 7 * LANES] * f7
            w += ws[pa + 8 * LANES] * f8
            w += ws[pa + 9 * LANES] * f9
            w += ws[pa + 10 * LANES] * f10
            w += ws[pa + 11 * LANES] * f11
            ws[OWR + r * LANES + lane] = w


@kernel
def _lane_link(ws: np.ndarray, k: int, lane: int, o, cp: float, sp: float):
    """chain._planar_link for link ``k`` of lane ``lane``, its cos, sin from :func:`_lane_trig`:
    ``(sign, o_k, c, s, m_k, h_k, J_k)``."""
    bk = _PC + (CHAIN_HEAD + k * CHAIN_STRIDE) * LANES + lane
    sg = ws[bk + CJ_AXIS_SIGN * LANES]
    xyz = (ws[bk + CJ_XYZ * LANES], ws[bk + (CJ_XYZ + 1) * LANES], ws[bk + (CJ_XYZ + 2) * LANES])
    o = (o[0] + xyz[0], o[1] + cp * xyz[1] - sp * xyz[2], o[2] + sp * xyz[1] + cp * xyz[2])
    c = ws[OTRIG + (2 * k) * LANES + lane]
    s = ws[OTRIG + (2 * k + 1) * LANES + lane]
    cl = (ws[bk + CJ_COM * LANES], ws[bk + (CJ_COM + 1) * LANES], ws[bk + (CJ_COM + 2) * LANES])
    m = ws[bk + CJ_MASS * LANES]
    p = (o[0] + cl[0], o[1] + c * cl[1] - s * cl[2], o[2] + s * cl[1] + c * cl[2])
    ib = bk + CJ_INERTIA * LANES
    ixy = ws[ib + 1 * LANES]
    ixz = ws[ib + 2 * LANES]
    iyy = ws[ib + 4 * LANES]
    iyz = ws[ib + 5 * LANES]
    izz = ws[ib + 8 * LANES]
    cc = c * c
    ss = s * s
    cs = c * s
    rxy = c * ixy - s * ixz
    rxz = s * ixy + c * ixz
    ryz = cs * (iyy - izz) + (cc - ss) * iyz
    Jc = ((ws[ib], rxy, rxz), (rxy, cc * iyy - 2.0 * cs * iyz + ss * izz, ryz),
          (rxz, ryz, ss * iyy + 2.0 * cs * iyz + cc * izz))
    return sg, o, c, s, m, scale(p, m), _sym_add(Jc, point_inertia(m, p))


@kernel
def _lane_with_load(ws: np.ndarray, k: int, lane: int, o, c: float, s: float, m: float, h, J):
    """The load as a point mass at the tip link's ``load_point`` (chain._planar_plant_terms),
    selected per lane: the link's ``(m, h, J)`` unchanged unless ``k`` is the tip and a load is carried."""
    m_load = ws[OP + P_M_LOAD * LANES + lane]
    tip = ws[_PC + C_TIP * LANES + lane]
    tl = (ws[_PC + C_LOAD_POINT * LANES + lane], ws[_PC + (C_LOAD_POINT + 1) * LANES + lane],
          ws[_PC + (C_LOAD_POINT + 2) * LANES + lane])
    pl = (o[0] + tl[0], o[1] + c * tl[1] - s * tl[2], o[2] + s * tl[1] + c * tl[2])
    m2 = m + m_load
    h2 = add(h, scale(pl, m_load))
    J2 = _sym_add(J, point_inertia(m_load, pl))
    on = (tip == float(k)) & (m_load != 0.0)  # float compare, no branch: packed
    if on:
        return m2, h2, J2
    return m, h, J


@block
def _lane_derivative(ws: np.ndarray, nr: int) -> None:
    """:func:`_lane_derivative_at` of the trial state ``xt`` into ``k4``: one RK4 stage of every
    lane.

    Compiled once and called at each of the four stages, with the workspace regions fixed. Inlined
    at each stage, it made ``lanes_rk4`` four times its size to compile (51 s of a cold compile,
    numba's front end mostly). Called with each stage's offsets, numba compiled one copy per set of
    constant offsets; with run-time offsets, the stores could alias the loads, and the lane loop
    was not packed (the lane engine ran at 0.6x). So the stage's state is copied into ``xt`` and
    its derivative out of ``k4``. The copies are exact, so the numbers are the same, for about 5 %
    of the step's time."""
    _lane_derivative_at(ws, OXT, OK4, nr)


@kernel
def _lane_derivative_at(ws: np.ndarray, xo: int, do: int, nr: int) -> None:
    """paper_plant._paper_derivative (planar branch, 2 joints) for every lane: ``dx`` of the state
    at ``xo`` into ``do``, with the inputs and parameters of the workspace (constant offsets where
    inlined, so the compiler sees that the stores do not alias the loads and packs the lanes)."""
    _lane_trig(ws, xo)
    _lane_rotors(ws, xo, do, nr)
    for lane in range(LANES):
        q = (ws[xo + X_Q * LANES + lane], ws[xo + (X_Q + 1) * LANES + lane], ws[xo + (X_Q + 2) * LANES + lane],
             ws[xo + (X_Q + 3) * LANES + lane])
        w = (ws[xo + X_W * LANES + lane], ws[xo + (X_W + 1) * LANES + lane], ws[xo + (X_W + 2) * LANES + lane])
        g = ws[OP + P_G * LANES + lane]
        R = rotmat(q)
        gb = (-g * R[2][0], -g * R[2][1], -g * R[2][2])  # paper_plant.gravity_in_body
        # chain._planar_plant_terms, n = 2, the records held in registers
        o = (ws[_PC + C_PIVOT * LANES + lane], ws[_PC + (C_PIVOT + 1) * LANES + lane],
             ws[_PC + (C_PIVOT + 2) * LANES + lane])
        om = 0.0
        vy = 0.0
        vz = 0.0
        avy = -gb[1]
        avz = -gb[2]
        jx = 0.0
        jy = 0.0
        jz = 0.0
        # link 0
        sg0, o, c, s, m0, h0v, J0 = _lane_link(ws, 0, lane, o, 1.0, 0.0)
        m0, h0v, J0 = _lane_with_load(ws, 0, lane, o, c, s, m0, h0v, J0)
        ty0 = sg0 * o[2]
        tz0 = -sg0 * o[1]
        cp = c
        sp = s
        qd = ws[xo + X_THD * LANES + lane]
        om += sg0 * qd
        vy += ty0 * qd
        vz += tz0 * qd
        avy += (sg0 * vz - om * tz0) * qd
        avz += (om * ty0 - sg0 * vy) * qd
        f1 = m0 * vy - om * h0v[2]
        f2 = m0 * vz + om * h0v[1]
        Fn0 = h0v[1] * avz - h0v[2] * avy + vy * f2 - vz * f1
        Fy0 = m0 * avy - om * f2
        Fz0 = m0 * avz + om * f1
        Jw = matvec(J0, w)
        hv = 2.0 * (h0v[1] * vy + h0v[2] * vz)
        vw = vy * w[1] + vz * w[2]
        hw = dot(h0v, w)
        jx += -om * (J0[0][2] * w[1] - J0[0][1] * w[2]) + hv * w[0] - h0v[0] * vw
        jy += -om * Jw[2] - om * (J0[1][2] * w[1] - J0[1][1] * w[2]) + hv * w[1] - h0v[1] * vw - vy * hw
        jz += om * Jw[1] - om * (J0[2][2] * w[1] - J0[2][1] * w[2]) + hv * w[2] - h0v[2] * vw - vz * hw
        # link 1
        sg1, o, c, s, m1, h1v, J1 = _lane_link(ws, 1, lane, o, cp, sp)
        m1, h1v, J1 = _lane_with_load(ws, 1, lane, o, c, s, m1, h1v, J1)
        ty1 = sg1 * o[2]
        tz1 = -sg1 * o[1]
        qd = ws[xo + (X_THD + 1) * LANES + lane]
        om += sg1 * qd
        vy += ty1 * qd
        vz += tz1 * qd
        avy += (sg1 * vz - om * tz1) * qd
        avz += (om * ty1 - sg1 * vy) * qd
        f1 = m1 * vy - om * h1v[2]
        f2 = m1 * vz + om * h1v[1]
        Fn1 = h1v[1] * avz - h1v[2] * avy + vy * f2 - vz * f1
        Fy1 = m1 * avy - om * f2
        Fz1 = m1 * avz + om * f1
        Jw = matvec(J1, w)
        hv = 2.0 * (h1v[1] * vy + h1v[2] * vz)
        vw = vy * w[1] + vz * w[2]
        hw = dot(h1v, w)
        jx += -om * (J1[0][2] * w[1] - J1[0][1] * w[2]) + hv * w[0] - h1v[0] * vw
        jy += -om * Jw[2] - om * (J1[1][2] * w[1] - J1[1][1] * w[2]) + hv * w[1] - h1v[1] * vw - vy * hw
        jz += om * Jw[1] - om * (J1[2][2] * w[1] - J1[2][1] * w[2]) + hv * w[2] - h1v[2] * vw - vz * hw
        # backward pass, tip to root: subtree composites, b_j = s_j . F_j, CRBA column j
        mS = 0.0 + m1
        a0 = 0.0 + h1v[0]
        a1 = 0.0 + h1v[1]
        a2 = 0.0 + h1v[2]
        s00 = 0.0 + J1[0][0]
        s01 = 0.0 + J1[0][1]
        s02 = 0.0 + J1[0][2]
        s11 = 0.0 + J1[1][1]
        s12 = 0.0 + J1[1][2]
        s22 = 0.0 + J1[2][2]
        Fn = 0.0 + Fn1
        Fy = 0.0 + Fy1
        Fz = 0.0 + Fz1
        b1 = sg1 * Fn + (ty1 * Fy + tz1 * Fz)
        cn0 = sg1 * s00 + a1 * tz1 - a2 * ty1
        cf1 = mS * ty1 - sg1 * a2
        cf2 = mS * tz1 + sg1 * a1
        M11 = sg1 * cn0 + ty1 * cf1 + tz1 * cf2
        M01 = sg0 * cn0 + ty0 * cf1 + tz0 * cf2
        mS += m0
        a0 += h0v[0]
        a1 += h0v[1]
        a2 += h0v[2]
        s00 += J0[0][0]
        s01 += J0[0][1]
        s02 += J0[0][2]
        s11 += J0[1][1]
        s12 += J0[1][2]
        s22 += J0[2][2]
        Fn += Fn0
        Fy += Fy0
        Fz += Fz0
        b0 = sg0 * Fn + (ty0 * Fy + tz0 * Fz)
        cn0 = sg0 * s00 + a1 * tz0 - a2 * ty0
        cf1 = mS * ty0 - sg0 * a2
        cf2 = mS * tz0 + sg0 * a1
        M00 = sg0 * cn0 + ty0 * cf1 + tz0 * cf2
        J_arm = ((s00, s01, s02), (s01, s11, s12), (s02, s12, s22))
        h_arm = (a0, a1, a2)
        jdw = (jx, jy, jz)
        # paper_plant.arm_mass: links, then the load
        m_arm = 0.0
        for k in range(NJ):
            m_arm += ws[_PC + (CHAIN_HEAD + k * CHAIN_STRIDE + CJ_MASS) * LANES + lane]
        m_tot = ws[OP + P_M_HEXA * LANES + lane] + (m_arm + ws[OP + P_M_LOAD * LANES + lane])
        F = (ws[OWR + lane], ws[OWR + LANES + lane], ws[OWR + 2 * LANES + lane])
        tau = (ws[OWR + 3 * LANES + lane], ws[OWR + 4 * LANES + lane], ws[OWR + 5 * LANES + lane])
        # Eq. 5
        RF = matvec(R, F)
        cv = ws[OP + P_DRAG_LIN * LANES + lane]
        for k in range(3):
            ws[do + (X_P + k) * LANES + lane] = ws[xo + (X_V + k) * LANES + lane]
            ws[do + (X_V + k) * LANES + lane] = (
                RF[k] - cv * (ws[xo + (X_V + k) * LANES + lane] - ws[ODIST + (D_WIND + k) * LANES + lane])
                + ws[ODIST + (D_FORCE + k) * LANES + lane]
            ) / m_tot
        ws[do + (X_V + 2) * LANES + lane] -= g
        # Eq. 6
        qdot = quat_derivative(q, w)
        for k in range(4):
            ws[do + (X_Q + k) * LANES + lane] = qdot[k]
        pj = OP + P_J_HEXA * LANES + lane
        Jh = ((ws[pj], ws[pj + LANES], ws[pj + 2 * LANES]),
              (ws[pj + 3 * LANES], ws[pj + 4 * LANES], ws[pj + 5 * LANES]),
              (ws[pj + 6 * LANES], ws[pj + 7 * LANES], ws[pj + 8 * LANES]))
        J = mat_add(Jh, J_arm)
        tau_arm = cross(h_arm, gb)
        gyro = cross(w, matvec(J, w))
        cw = ws[OP + P_DRAG_ROT * LANES + lane]
        rhs = (
            tau[0] + tau_arm[0] - cw * w[0] + ws[ODIST + D_TORQUE * LANES + lane] - gyro[0] - jdw[0],
            tau[1] + tau_arm[1] - cw * w[1] + ws[ODIST + (D_TORQUE + 1) * LANES + lane] - gyro[1] - jdw[1],
            tau[2] + tau_arm[2] - cw * w[2] + ws[ODIST + (D_TORQUE + 2) * LANES + lane] - gyro[2] - jdw[2],
        )
        wdot = solve3(J, rhs)
        for k in range(3):
            ws[do + (X_W + k) * LANES + lane] = wdot[k]
        # the arm: M theta_dd = sat(tau) - (C thd + G), 2 x 2
        lim0 = ws[_PC + (CHAIN_HEAD + CJ_TAU) * LANES + lane]
        lim1 = ws[_PC + (CHAIN_HEAD + CHAIN_STRIDE + CJ_TAU) * LANES + lane]
        r0 = min(lim0, max(-lim0, ws[OTJ + lane])) - b0
        r1 = min(lim1, max(-lim1, ws[OTJ + LANES + lane])) - b1
        d0, d1 = solve2(M00, M01, M01, M11, r0, r1)
        ws[do + X_TH * LANES + lane] = ws[xo + X_THD * LANES + lane]
        ws[do + (X_TH + 1) * LANES + lane] = ws[xo + (X_THD + 1) * LANES + lane]
        ws[do + X_THD * LANES + lane] = d0
        ws[do + (X_THD + 1) * LANES + lane] = d1


@kernel
def lanes_rk4(ws: np.ndarray, nx: int, nr: int) -> None:
    """integrator._rk4_step of the paper plant for every lane of the workspace ``ws``: the state at
    ``OX`` advanced by one step of each lane's ``dt`` (inputs held), the quaternion renormalised and,
    for lanes without rotor lag, the thrust state set to the saturated command."""
    # the stage sums over all NX_MAX entries of all lanes as one flat loop (past the state's nx
    # the entries hold values no one reads), each lane's dt and dt / 6 repeated per entry: one
    # array, constant offsets and bounds, so the compiler packs it. With a loop over the lanes
    # inside one over the entries, it unrolled the lanes in scalar code.
    for j in range(NX_MAX * LANES):
        ws[OXT + j] = ws[OX + j]
    _lane_derivative(ws, nr)
    for j in range(NX_MAX * LANES):
        k = ws[OK4 + j]
        ws[OK1 + j] = k
        ws[OXT + j] = ws[OX + j] + 0.5 * ws[ODTX + j] * k
    _lane_derivative(ws, nr)
    for j in range(NX_MAX * LANES):
        k = ws[OK4 + j]
        ws[OK2 + j] = k
        ws[OXT + j] = ws[OX + j] + 0.5 * ws[ODTX + j] * k
    _lane_derivative(ws, nr)
    for j in range(NX_MAX * LANES):
        k = ws[OK4 + j]
        ws[OK3 + j] = k
        ws[OXT + j] = ws[OX + j] + ws[ODTX + j] * k
    _lane_derivative(ws, nr)
    for j in range(NX_MAX * LANES):
        ws[OX + j] += ws[OH6X + j] * (ws[OK1 + j] + 2.0 * (ws[OK2 + j] + ws[OK3 + j]) + ws[OK4 + j])
    for lane in range(LANES):
        q0 = OX + X_Q * LANES + lane
        n = math.sqrt(ws[q0] ** 2 + ws[q0 + LANES] ** 2 + ws[q0 + 2 * LANES] ** 2 + ws[q0 + 3 * LANES] ** 2)
        ws[q0] /= n
        ws[q0 + LANES] /= n
        ws[q0 + 2 * LANES] /= n
        ws[q0 + 3 * LANES] /= n
    for lane in range(LANES):
        no_lag = ws[OP + P_T_ROT * LANES + lane] <= 0.0
        f_max = ws[OP + P_F_MAX * LANES + lane]
        f_min = ws[OP + P_F_MIN * LANES + lane]
        for i in range(nr):
            clipped = min(f_max, max(f_min, ws[OFC + i * LANES + lane]))
            j = OX + (X_ROT + i) * LANES + lane
            ws[j] = clipped if no_lag else ws[j]


@block
def lanes_group(g, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK,
                 ws, active) -> None:
    """Runs ``g * LANES .. g * LANES + LANES - 1`` (rows of the batch arrays, as sim/batch.py's
    drivers take them; the row count a multiple of ``LANES``) in lockstep: loop._simulate's steps
    per lane, the plant's RK4 across the lanes in ``ws``; ``active``: a lane's mask (scratch)."""
    r0 = g * LANES
    nx = X.shape[1]
    nr = int(PAR[r0, P_N_ROT])
    k_end = 0
    for lane in range(LANES):
        r = r0 + lane
        S.start(X[r], SV[r], DIST[r], METRICS[r], WORK[r])
        active[lane] = 1
        if not S.in_common_scope(CPAR[r], PAR[r], MPAR[r]):
            METRICS[r, S.M_STATUS] = S.STATUS_SCOPE
            METRICS[r, S.M_STATUS_STEP] = 0
            active[lane] = 0
        k_end = max(k_end, int(SV[r, S.SV_N_STEPS]))
        for i in range(N_PAR):
            ws[OP + i * LANES + lane] = PAR[r, i]
        for i in range(nx):
            ws[OX + i * LANES + lane] = X[r, i]
        ws[ODT + lane] = SV[r, S.SV_DT]
        for i in range(NX_MAX):
            ws[ODTX + i * LANES + lane] = SV[r, S.SV_DT]
            ws[OH6X + i * LANES + lane] = SV[r, S.SV_DT] / 6.0
    for k in range(k_end + 1):
        n_active = 0
        for lane in range(LANES):
            if active[lane] == 0:
                continue
            r = r0 + lane
            S.tick_control_common(k, X[r], PAR[r], MPAR[r], CPAR[r], CST[r], SV[r], REF_T[r], REF_WP[r], ARM_T[r],
                                  ARM_WP[r], DIST[r], LOG[r], METRICS[r], WORK[r])
            n_steps = int(SV[r, S.SV_N_STEPS])
            if k == n_steps:
                S.finish(METRICS[r], n_steps)
                active[lane] = 0
                continue
            n_active += 1
            # the inputs held over this step (the grasp and release change the carried load)
            ws[OP + P_M_LOAD * LANES + lane] = PAR[r, P_M_LOAD]
            for i in range(nr):
                ws[OFC + i * LANES + lane] = WORK[r, S.W_F_CMD + i]
            for i in range(NJ):
                ws[OTJ + i * LANES + lane] = WORK[r, S.W_TAU_J + i]
            for i in range(N_DIST):
                ws[ODIST + i * LANES + lane] = DIST[r, i]
        if n_active == 0:
            break
        lanes_rk4(ws, nx, nr)
        for lane in range(LANES):
            if active[lane] == 0:
                continue
            r = r0 + lane
            for i in range(nx):
                X[r, i] = ws[OX + i * LANES + lane]
            if S.tick_after(k, X[r], SV[r], DIST[r], METRICS[r]) != S.STATUS_OK:
                S.finish(METRICS[r], int(SV[r, S.SV_N_STEPS]))
                active[lane] = 0


@njit(nogil=True, cache=True)
def lanes_batch(X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, WS, ACT,
                g0, g1):
    """The lane engine over the groups ``g0 .. g1 - 1`` of a batch (arrays as
    batch.simulate_batch takes them, the run count a multiple of ``LANES``; ``WS`` (groups,
    WS_LANES) and ``ACT`` (groups, LANES) scratch), on the calling thread without the GIL:
    sim/batch.py spreads the groups over threads.

    Not a ``prange`` loop: numba's parallel compile of the loop around the group function cost
    8-13 s of a cold start of its own, and a separate serial driver would be a second compile
    of the same loop (the Dask workers')."""
    for g in range(g0, g1):
        lanes_group(g, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, WS[g],
                    ACT[g])


_V = types.float64[::1]
# a cold start's parts compiled side by side (aeromanip._parallel_compile): the controllers' tick
# and its parts, the plant's stage and the per-run blocks lanes_group calls; then lanes_group
# itself compiles in the process that asked, loading them from the cache
COMPILE_PLAN = (
    *S.CONTROL_PLAN_COMMON,
    Job("lane_plant", 5.0, ((_lane_derivative, (_V, types.int64)),)),
    S.RUN_BLOCKS,
)
