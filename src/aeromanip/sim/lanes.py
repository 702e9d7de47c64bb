"""The lockstep lane engine: groups of ``LANES`` runs stepped together, the plant vectorised across them.

The batch engine (sim/batch.py) runs each run's whole loop alone: scalar code, no packed
instructions. Here a group of ``LANES`` runs advances step by step in lockstep:

* the **plant's RK4 step** (Eq. 5-6 of the paper plant, the hot part: 52-57 % of a step) runs
  on a structure-of-arrays state in one flat workspace per group, the lane index innermost
  (entry ``v`` of lane ``l`` at ``v * LANES + l``), every offset a compile-time constant, so the
  compiler emits packed (ymm, or zmm with AVX-512) instructions across the lanes. The sines and
  cosines of the arm's cumulative angles are model/trig.py's arithmetic, packed too;
* the **checks made every step** are packed too, on the workspace's state: the end effector's
  distance to the object, the largest actual thrust, the tilt, the position error, the gusts'
  decay and a pre-test for the divergence check (:func:`_lane_observe`,
  :func:`_lane_position_error`, :func:`_lane_after`); and
  so is the **sensor model** at the controllers' steps (:func:`_lane_measure`);
* the **controllers and the rare events** stay per lane and scalar: the scalar loop's own code
  (``loop.tick_controllers_common`` on the packed measurement, the grasp, the release, the log
  row, the exact divergence check ``loop.check_state``) on each run's own rows, brought up to date
  from the workspace where they read the state;
* lanes stay in step by masks, not branches: a lane whose run diverged, was refused or has run
  its ``n_steps`` is inactive (its controllers, events and log are skipped, its metrics written
  to its row and frozen) while the plant and the packed checks still run on all lanes, their
  results for it unread; per-lane choices inside the plant (rotor lag or
  none, the load on the tip link) are selects.

Compiled in parts, for the cold start: one stage's derivative (:func:`_lane_derivative`, called
four times per step), the controllers and the per-run blocks are compiled side by side by
:mod:`aeromanip._parallel_compile` (:data:`COMPILE_PLAN`), then the group function around them;
the driver (:func:`lanes_batch`) is a plain loop over groups that sim/batch.py runs on threads.
A first batch compiled in 97-110 s with all of it inlined into one function, 35-40 s so.

The arithmetic of :func:`lanes_rk4` is the scalar path's (integrator._rk4_step over
paper_plant._paper_derivative's planar branch and chain._planar_plant_terms), operation for
operation, and so is that of the packed checks and measurement (loop.tick_events,
tick_record, tick_after, measure), with no FMA contraction and no fast-math, so a run gives the
same numbers bit for bit as in the scalar engine (tests/test_sim_lanes.py). It holds the paper plant with a 2-joint arm
planar about ``e_x`` in the common controller scope (:func:`supports`); other runs take the
scalar engine.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from aeromanip._jit import block, kernel, python_of
from aeromanip._parallel_compile import Job
from aeromanip.control.layout import R_POSITION
from aeromanip.layout import Field, Layout
from aeromanip.model.chain import (
    C_LOAD_POINT,
    C_N,
    C_PIVOT,
    C_TIP,
    C_TIP_OFFSET,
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
from aeromanip.quat import quat_derivative, quat_mul, quat_normalized, rotate, rotmat, tilt_angle
from aeromanip.sim import loop as S
from aeromanip.sim.rng import uniform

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
        # the per-step checks on the true state, packed (loop.tick_events, tick_record, tick_after)
        Field("object", 3 * LANES, "m", "the object's position (settings object)"),
        Field("object_on", LANES, "1", "1 where the run has an object to grasp"),
        Field("pos_mode", LANES, "1", "1 where the run is in position mode (its position error is booked)"),
        Field("ref", 3 * LANES, "m", "the position reference the position loop last evaluated"),
        Field("wind", 3 * LANES, "m/s", "the mean wind (settings wind)"),
        Field("gust_a", LANES, "1", "the gusts' decay per step (settings gust_a)"),
        Field("cos_tilt_check", LANES, "1", "cos(tilt limit) + 1e-9: below it the exact tilt test runs"),
        Field("box", LANES, "m", "the position box (settings box)"),
        Field("ee_dist", LANES, "m", "the end effector's distance to the object at this step"),
        Field("c_tilt", LANES, "1", "cos(tilt) of the state at this step"),
        Field("check", LANES, "1", "nonzero where the exact divergence check must run after this step"),
        # the metrics booked every step, held here and written to the run's row when it ends
        Field("min_ee_dist", LANES, "m", "metrics min_ee_dist"),
        Field("max_thrust_act", LANES, "N", "metrics max_thrust_act"),
        Field("min_cos_tilt", LANES, "1", "the smallest cos(tilt) so far (work min_cos_tilt)"),
        Field("sum_sq_pos_err", LANES, "m^2", "metrics sum_sq_pos_err"),
        Field("n_pos_err", LANES, "1", "metrics n_pos_err"),
        Field("max_pos_err", LANES, "m", "metrics max_pos_err"),
        # the sensor model, packed (loop.measure)
        Field("seed", LANES, "1", "the run's seed (settings seed)"),
        Field("noise_sd", 6 * LANES, "mixed", "the sensor noise's deviations (settings noise): position, "
              "velocity, attitude, gyro, encoder, encoder rate"),
        Field("noise_on", LANES, "1", "1 where any of them is nonzero (else the measurement is the state)"),
        Field("noise", 16 * LANES, "1", "the first eight Box-Muller pairs of the step (loop.measure's n0 .. n15)"),
        Field("y", NX_MAX * LANES, "mixed", "the measurement: the state plus noise"),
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
OOBJ = LANE_WORKSPACE.offset("object")
OOBJ_ON = LANE_WORKSPACE.offset("object_on")
OPOS_MODE = LANE_WORKSPACE.offset("pos_mode")
OREF = LANE_WORKSPACE.offset("ref")
OWIND = LANE_WORKSPACE.offset("wind")
OGUST_A = LANE_WORKSPACE.offset("gust_a")
OCOS_CHECK = LANE_WORKSPACE.offset("cos_tilt_check")
OBOX = LANE_WORKSPACE.offset("box")
OEE_DIST = LANE_WORKSPACE.offset("ee_dist")
OC_TILT = LANE_WORKSPACE.offset("c_tilt")
OCHECK = LANE_WORKSPACE.offset("check")
OMIN_EE = LANE_WORKSPACE.offset("min_ee_dist")
OMAX_THR = LANE_WORKSPACE.offset("max_thrust_act")
OMIN_COS = LANE_WORKSPACE.offset("min_cos_tilt")
OSSE = LANE_WORKSPACE.offset("sum_sq_pos_err")
ONPE = LANE_WORKSPACE.offset("n_pos_err")
OMPE = LANE_WORKSPACE.offset("max_pos_err")
OSEED = LANE_WORKSPACE.offset("seed")
ONSD = LANE_WORKSPACE.offset("noise_sd")
ONOISE_ON = LANE_WORKSPACE.offset("noise_on")
ONOISE = LANE_WORKSPACE.offset("noise")
OY = LANE_WORKSPACE.offset("y")
WS_LANES = LANE_WORKSPACE.size()
# a group's integer scratch: each lane's mask (1 while its run goes on), then its position loop's
# and its attitude loop's periods in steps (loop.control_divisors)
A_N_POS = LANES
A_N_ATT = 2 * LANES
ACT_WIDTH = 3 * LANES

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
def _lane_observe(ws: np.ndarray, nr: int) -> None:
    """The checks on the true state at ``OX`` before the controllers, packed: loop.tick_events'
    end-effector distance to the object (``ee_dist``) and its smallest so far, tick_record's largest
    actual thrust, and cos(tilt) (``c_tilt``).

    The end effector is loop.end_effector_world's: chain.chain_planar_tip's operations, in its
    order, on :func:`_lane_trig`'s sines and cosines (sincos_inline's numbers), for a tip on link
    0 or 1 (the lanes hold two joints) chosen per lane, rotated by the attitude."""
    _lane_trig(ws, OX)
    for lane in range(LANES):
        b0 = _PC + CHAIN_HEAD * LANES + lane
        b1 = b0 + CHAIN_STRIDE * LANES
        c = 1.0
        s = 0.0
        x0 = ws[b0 + CJ_XYZ * LANES]
        x1 = ws[b0 + (CJ_XYZ + 1) * LANES]
        x2 = ws[b0 + (CJ_XYZ + 2) * LANES]
        o0 = ws[_PC + C_PIVOT * LANES + lane] + x0
        o1 = ws[_PC + (C_PIVOT + 1) * LANES + lane] + c * x1 - s * x2
        o2 = ws[_PC + (C_PIVOT + 2) * LANES + lane] + s * x1 + c * x2
        c0 = ws[OTRIG + lane]
        s0 = ws[OTRIG + LANES + lane]
        c1 = ws[OTRIG + 2 * LANES + lane]
        s1 = ws[OTRIG + 3 * LANES + lane]
        y0 = ws[b1 + CJ_XYZ * LANES]
        y1 = ws[b1 + (CJ_XYZ + 1) * LANES]
        y2 = ws[b1 + (CJ_XYZ + 2) * LANES]
        p0 = o0 + y0
        p1 = o1 + c0 * y1 - s0 * y2
        p2 = o2 + s0 * y1 + c0 * y2
        t0 = ws[_PC + C_TIP_OFFSET * LANES + lane]
        t1 = ws[_PC + (C_TIP_OFFSET + 1) * LANES + lane]
        t2 = ws[_PC + (C_TIP_OFFSET + 2) * LANES + lane]
        tip = ws[_PC + C_TIP * LANES + lane]
        on1 = tip == 1.0
        e0 = p0 + t0 if on1 else o0 + t0
        e1 = p1 + c1 * t1 - s1 * t2 if on1 else o1 + c0 * t1 - s0 * t2
        e2 = p2 + s1 * t1 + c1 * t2 if on1 else o2 + s0 * t1 + c0 * t2
        no_tip = tip < 0.0
        eb = (0.0 if no_tip else e0, 0.0 if no_tip else e1, 0.0 if no_tip else e2)
        q = (ws[OX + X_Q * LANES + lane], ws[OX + (X_Q + 1) * LANES + lane], ws[OX + (X_Q + 2) * LANES + lane],
             ws[OX + (X_Q + 3) * LANES + lane])
        r = rotate(q, eb)
        dx = (ws[OX + X_P * LANES + lane] + r[0]) - ws[OOBJ + lane]
        dy = (ws[OX + (X_P + 1) * LANES + lane] + r[1]) - ws[OOBJ + LANES + lane]
        dz = (ws[OX + (X_P + 2) * LANES + lane] + r[2]) - ws[OOBJ + 2 * LANES + lane]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        ws[OEE_DIST + lane] = d
        m = ws[OMIN_EE + lane]
        m_new = min(m, d)
        ws[OMIN_EE + lane] = m_new if ws[OOBJ_ON + lane] != 0.0 else m
        ws[OC_TILT + lane] = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
    for i in range(nr):
        for lane in range(LANES):
            ws[OMAX_THR + lane] = max(ws[OMAX_THR + lane], ws[OX + (X_ROT + i) * LANES + lane])


@block
def _lane_position_error(ws: np.ndarray) -> None:
    """loop.tick_record's position error against the reference, packed, booked where the run is
    in position mode."""
    for lane in range(LANES):
        e2 = (
            (ws[OX + X_P * LANES + lane] - ws[OREF + lane]) ** 2
            + (ws[OX + (X_P + 1) * LANES + lane] - ws[OREF + LANES + lane]) ** 2
            + (ws[OX + (X_P + 2) * LANES + lane] - ws[OREF + 2 * LANES + lane]) ** 2
        )
        on = ws[OPOS_MODE + lane] != 0.0
        sse = ws[OSSE + lane]
        npe = ws[ONPE + lane]
        mpe = ws[OMPE + lane]
        mpe_new = max(mpe, math.sqrt(e2))
        ws[OSSE + lane] = sse + e2 if on else sse
        ws[ONPE + lane] = npe + 1.0 if on else npe
        ws[OMPE + lane] = mpe_new if on else mpe


@block
def _lane_after(ws: np.ndarray, nx: int) -> None:
    """loop.tick_after, packed: the gusts' decay toward the mean wind (the innovation is drawn per
    lane, outside: libm), and ``check``, nonzero where loop.check_state must look at the state: a
    non-finite entry (``v - v`` is NaN just for those), cos(tilt) under its test's threshold, or a
    position outside the box (a superset of its stops, so it decides every stop itself)."""
    for i in range(3):
        for lane in range(LANES):
            wm = ws[OWIND + i * LANES + lane]
            j = ODIST + (D_WIND + i) * LANES + lane
            ws[j] = wm + ws[OGUST_A + lane] * (ws[j] - wm)
    for lane in range(LANES):
        ws[OCHECK + lane] = 0.0
    for i in range(nx):
        for lane in range(LANES):
            v = ws[OX + i * LANES + lane]
            ws[OCHECK + lane] += v - v
    for lane in range(LANES):
        q1 = ws[OX + (X_Q + 1) * LANES + lane]
        q2 = ws[OX + (X_Q + 2) * LANES + lane]
        c = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
        box = ws[OBOX + lane]
        near = ((c < ws[OCOS_CHECK + lane]) | (abs(ws[OX + X_P * LANES + lane]) > box)
                | (abs(ws[OX + (X_P + 1) * LANES + lane]) > box) | (abs(ws[OX + (X_P + 2) * LANES + lane]) > box))
        ws[OCHECK + lane] = 1.0 if near else ws[OCHECK + lane]


@block
def _lane_measure(ws: np.ndarray, k: int, nx: int) -> None:
    """loop.measure of step ``k`` for every lane, packed, into ``y``: the first eight Box-Muller
    pairs by rng.normal_pairs_into's operations (its logarithms libm, one lane after another),
    added to the state in loop.measure's order; a lane without noise measures its state. The
    lanes hold two joints, so a state has room for the eight pairs and no pair more is drawn."""
    for p in range(8):
        for lane in range(LANES):
            seed = int(ws[OSEED + lane])
            ws[ONOISE + 2 * p * LANES + lane] = uniform(seed, S.ST_NOISE + 2 * p, 2 * k)
            ws[ONOISE + (2 * p + 1) * LANES + lane] = uniform(seed, S.ST_NOISE + 2 * p, 2 * k + 1)
    for p in range(8):
        for lane in range(LANES):
            j = ONOISE + 2 * p * LANES + lane
            ws[j] = -2.0 * math.log(ws[j])
    for p in range(8):
        for lane in range(LANES):
            j = ONOISE + 2 * p * LANES + lane
            r = math.sqrt(ws[j])
            s, c = sincos_poly(2.0 * math.pi * ws[j + LANES])
            ws[j] = r * c
            ws[j + LANES] = r * s
    for j in range(nx * LANES):
        ws[OY + j] = ws[OX + j]
    for lane in range(LANES):
        on = ws[ONOISE_ON + lane] != 0.0
        sp = ws[ONSD + lane]
        sv_ = ws[ONSD + LANES + lane]
        sa = ws[ONSD + 2 * LANES + lane]
        sg = ws[ONSD + 3 * LANES + lane]
        se = ws[ONSD + 4 * LANES + lane]
        ser = ws[ONSD + 5 * LANES + lane]
        # (entry of y, deviation, pair entry) in loop.measure's order
        _lane_add_noise(ws, lane, on, X_P, sp, 0)
        _lane_add_noise(ws, lane, on, X_P + 1, sp, 1)
        _lane_add_noise(ws, lane, on, X_P + 2, sp, 2)
        _lane_add_noise(ws, lane, on, X_V, sv_, 3)
        _lane_add_noise(ws, lane, on, X_V + 1, sv_, 4)
        _lane_add_noise(ws, lane, on, X_V + 2, sv_, 5)
        _lane_add_noise(ws, lane, on, X_W, sg, 6)
        _lane_add_noise(ws, lane, on, X_W + 1, sg, 7)
        _lane_add_noise(ws, lane, on, X_W + 2, sg, 8)
        n9 = ws[ONOISE + 9 * LANES + lane]
        n10 = ws[ONOISE + 10 * LANES + lane]
        n11 = ws[ONOISE + 11 * LANES + lane]
        dq = quat_normalized((1.0, 0.5 * sa * n9, 0.5 * sa * n10, 0.5 * sa * n11))
        q = (ws[OX + X_Q * LANES + lane], ws[OX + (X_Q + 1) * LANES + lane], ws[OX + (X_Q + 2) * LANES + lane],
             ws[OX + (X_Q + 3) * LANES + lane])
        qn = quat_mul(q, dq)
        att = on & (sa > 0.0)
        for i in range(4):
            ws[OY + (X_Q + i) * LANES + lane] = qn[i] if att else q[i]
        _lane_add_noise(ws, lane, on, X_TH, se, 12)
        _lane_add_noise(ws, lane, on, X_THD, ser, 14)
        _lane_add_noise(ws, lane, on, X_TH + 1, se, 13)
        _lane_add_noise(ws, lane, on, X_THD + 1, ser, 15)


@kernel
def _lane_add_noise(ws: np.ndarray, lane: int, on: bool, i: int, sd: float, p: int) -> None:
    """``y_i += sd * n_p`` of lane ``lane`` where its noise is on (selected, not branched)."""
    j = OY + i * LANES + lane
    v = ws[j]
    w = v + sd * ws[ONOISE + p * LANES + lane]
    ws[j] = w if on else v


@kernel
def _lane_to_rows(ws: np.ndarray, lane: int, x: np.ndarray, dist: np.ndarray) -> None:
    """Lane ``lane``'s state and disturbance into its run's rows."""
    for i in range(x.shape[0]):
        x[i] = ws[OX + i * LANES + lane]
    for i in range(N_DIST):
        dist[i] = ws[ODIST + i * LANES + lane]


@kernel
def _lane_end(ws: np.ndarray, lane: int, n_steps: int, x: np.ndarray, dist: np.ndarray, metrics: np.ndarray,
              work: np.ndarray) -> None:
    """A lane's run ends: its state, disturbance and the metrics held in ``ws`` into its rows, and
    loop.finish."""
    _lane_to_rows(ws, lane, x, dist)
    metrics[S.M_MIN_EE_DIST] = ws[OMIN_EE + lane]
    metrics[S.M_MAX_THRUST_ACT] = ws[OMAX_THR + lane]
    metrics[S.M_SUM_SQ_POS_ERR] = ws[OSSE + lane]
    metrics[S.M_N_POS_ERR] = ws[ONPE + lane]
    metrics[S.M_MAX_POS_ERR] = ws[OMPE + lane]
    work[S.W_MIN_COS_TILT] = ws[OMIN_COS + lane]
    S.finish(metrics, n_steps)


@kernel
def _lane_start(ws: np.ndarray, lane: int, x, par, sv, cpar, dist, metrics, work, act) -> None:
    """A lane's run into the workspace after loop.start: its parameters, state, steps, inputs,
    settings and the metrics booked every step; the controllers' periods into ``act``."""
    for i in range(N_PAR):
        ws[OP + i * LANES + lane] = par[i]
    for i in range(x.shape[0]):
        ws[OX + i * LANES + lane] = x[i]
    dt = sv[S.SV_DT]
    ws[ODT + lane] = dt
    for i in range(NX_MAX):
        ws[ODTX + i * LANES + lane] = dt
        ws[OH6X + i * LANES + lane] = dt / 6.0
    for i in range(MAX_ROTORS):
        ws[OFC + i * LANES + lane] = 0.0
    for i in range(NJ):
        ws[OTJ + i * LANES + lane] = 0.0
    for i in range(N_DIST):
        ws[ODIST + i * LANES + lane] = dist[i]
    for i in range(3):
        ws[OOBJ + i * LANES + lane] = sv[S.SV_OBJECT + i]
        ws[OREF + i * LANES + lane] = work[S.W_REF + R_POSITION + i]
        ws[OWIND + i * LANES + lane] = sv[S.SV_WIND + i]
    ws[OOBJ_ON + lane] = 1.0 if sv[S.SV_OBJECT_ON] != 0.0 else 0.0
    ws[OPOS_MODE + lane] = 1.0 if int(sv[S.SV_MODE]) == S.MODE_POSITION else 0.0
    ws[OGUST_A + lane] = sv[S.SV_GUST_A]
    ws[OCOS_CHECK + lane] = sv[S.SV_COS_TILT_LIMIT] + 1e-9
    ws[OBOX + lane] = sv[S.SV_BOX]
    ws[OMIN_EE + lane] = metrics[S.M_MIN_EE_DIST]
    ws[OMAX_THR + lane] = metrics[S.M_MAX_THRUST_ACT]
    ws[OMIN_COS + lane] = work[S.W_MIN_COS_TILT]
    ws[OSSE + lane] = metrics[S.M_SUM_SQ_POS_ERR]
    ws[ONPE + lane] = metrics[S.M_N_POS_ERR]
    ws[OMPE + lane] = metrics[S.M_MAX_POS_ERR]
    ws[OSEED + lane] = sv[S.SV_SEED]
    on = False
    for i in range(6):
        ws[ONSD + i * LANES + lane] = sv[S.SV_NOISE + i]
        on |= sv[S.SV_NOISE + i] != 0.0
    ws[ONOISE_ON + lane] = 1.0 if on else 0.0
    n_pos, n_att = S.control_divisors(sv, cpar)
    act[A_N_POS + lane] = n_pos
    act[A_N_ATT + lane] = n_att


@block
def lanes_group(g, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK,
                 ws, act) -> None:
    """Runs ``g * LANES .. g * LANES + LANES - 1`` (rows of the batch arrays, as sim/batch.py's
    drivers take them; the row count a multiple of ``LANES``) in lockstep: loop._simulate's steps
    per lane, the plant's RK4 and the checks made every step across the lanes in ``ws``, the
    controllers, the events and the log per lane; ``act`` (ACT_WIDTH): each lane's mask and its
    controllers' periods (scratch).

    The state lives in ``ws``: a run's row of ``X`` (and ``DIST``) is brought up to date where
    something per run reads it (the release, the log row, the exact divergence check) and when
    the run ends (the controllers read the packed measurement, copied into ``WORK``'s y); the
    metrics booked every step are held in ``ws`` until then (:func:`_lane_end`)."""
    r0 = g * LANES
    nx = X.shape[1]
    nr = int(PAR[r0, P_N_ROT])
    log_on = LOG.shape[1] > 0
    k_end = 0
    for lane in range(LANES):
        r = r0 + lane
        S.start(X[r], SV[r], DIST[r], METRICS[r], WORK[r])
        act[lane] = 1
        if not S.in_common_scope(CPAR[r], PAR[r], MPAR[r]):
            METRICS[r, S.M_STATUS] = S.STATUS_SCOPE
            METRICS[r, S.M_STATUS_STEP] = 0
            act[lane] = 0
        k_end = max(k_end, int(SV[r, S.SV_N_STEPS]))
        _lane_start(ws, lane, X[r], PAR[r], SV[r], CPAR[r], DIST[r], METRICS[r], WORK[r], act)
    for k in range(k_end + 1):
        _lane_observe(ws, nr)
        measured = False  # whether ``y`` holds this step's measurement
        for lane in range(LANES):
            if act[lane] == 0:
                continue
            r = r0 + lane
            fresh = False  # whether X[r] holds the lane's state of this step
            # loop.tick_events: the release, the distance at the reach step, the grasp
            if SV[r, S.SV_OBJECT_ON] != 0.0:
                if SV[r, S.SV_PLACE_ON] != 0.0 and k == int(SV[r, S.SV_RELEASE_STEP]):
                    _lane_to_rows(ws, lane, X[r], DIST[r])
                    fresh = True
                    S.tick_release(k, X[r], PAR[r], MPAR[r], CPAR[r], CST[r], SV[r], METRICS[r])
                    ws[OP + P_M_LOAD * LANES + lane] = PAR[r, P_M_LOAD]
                d = ws[OEE_DIST + lane]
                reach_end_step = int(SV[r, S.SV_REACH_STEP])
                if k == reach_end_step:
                    METRICS[r, S.M_EE_ERROR] = d
                if (METRICS[r, S.M_GRASPED] == 0.0 and reach_end_step <= k <= int(SV[r, S.SV_GRASP_LAST_STEP])
                        and d <= SV[r, S.SV_GRASP_TOL]):
                    S.grasp(k, PAR[r], MPAR[r], SV[r], METRICS[r])
                    ws[OP + P_M_LOAD * LANES + lane] = PAR[r, P_M_LOAD]
            # loop.tick_controllers at their rates
            n_pos = act[A_N_POS + lane]
            n_att = act[A_N_ATT + lane]
            pos_due = n_pos > 0 and k % n_pos == 0
            att_due = k % n_att == 0
            if pos_due or att_due:
                if not measured:
                    _lane_measure(ws, k, nx)
                    measured = True
                for i in range(nx):
                    WORK[r, S.W_Y + i] = ws[OY + i * LANES + lane]
                S.tick_controllers_common(k, X[r], MPAR[r], CPAR[r], CST[r], SV[r], REF_T[r], REF_WP[r], ARM_T[r],
                                          ARM_WP[r], METRICS[r], WORK[r], nr, NJ)
                for i in range(3):
                    ws[OREF + i * LANES + lane] = WORK[r, S.W_REF + R_POSITION + i]
                for i in range(nr):
                    ws[OFC + i * LANES + lane] = WORK[r, S.W_F_CMD + i]
                for i in range(NJ):
                    ws[OTJ + i * LANES + lane] = WORK[r, S.W_TAU_J + i]
            # loop.tick_record: the tilt's new extreme (the arccosine), the log row
            c_tilt = ws[OC_TILT + lane]
            if c_tilt < ws[OMIN_COS + lane]:
                ws[OMIN_COS + lane] = c_tilt
                q = (ws[OX + X_Q * LANES + lane], ws[OX + (X_Q + 1) * LANES + lane],
                     ws[OX + (X_Q + 2) * LANES + lane], ws[OX + (X_Q + 3) * LANES + lane])
                METRICS[r, S.M_MAX_TILT] = max(METRICS[r, S.M_MAX_TILT], tilt_angle(q))
            if log_on and k % int(SV[r, S.SV_LOG_EVERY]) == 0:
                if not fresh:
                    _lane_to_rows(ws, lane, X[r], DIST[r])
                S.record_log(k, X[r], PAR[r], CPAR[r], CST[r], SV[r], DIST[r], LOG[r], METRICS[r], WORK[r], nr, NJ)
        _lane_position_error(ws)
        n_active = 0
        for lane in range(LANES):
            if act[lane] == 0:
                continue
            r = r0 + lane
            n_steps = int(SV[r, S.SV_N_STEPS])
            if k == n_steps:
                _lane_end(ws, lane, n_steps, X[r], DIST[r], METRICS[r], WORK[r])
                act[lane] = 0
            else:
                n_active += 1
        if n_active == 0:
            break
        lanes_rk4(ws, nx, nr)
        _lane_after(ws, nx)
        for lane in range(LANES):
            if act[lane] == 0:
                continue
            r = r0 + lane
            b_g = SV[r, S.SV_GUST_B]
            if b_g != 0.0:
                seed = int(SV[r, S.SV_SEED])
                for i in range(3):
                    ws[ODIST + (D_WIND + i) * LANES + lane] += b_g * S.gust_draw(seed, i, k)
            if ws[OCHECK + lane] != 0.0:
                _lane_to_rows(ws, lane, X[r], DIST[r])
                if S.check_state(k, X[r], SV[r], METRICS[r]) != S.STATUS_OK:
                    _lane_end(ws, lane, int(SV[r, S.SV_N_STEPS]), X[r], DIST[r], METRICS[r], WORK[r])
                    act[lane] = 0


@njit(nogil=True, cache=True)
def lanes_batch(X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, WS, ACT,
                g0, g1):
    """The lane engine over the groups ``g0 .. g1 - 1`` of a batch (arrays as
    batch.simulate_batch takes them, the run count a multiple of ``LANES``; ``WS`` (groups,
    WS_LANES) and ``ACT`` (groups, ACT_WIDTH) scratch), on the calling thread without the GIL:
    sim/batch.py spreads the groups over threads.

    Not a ``prange`` loop: numba's parallel compile of the loop around the group function cost
    8-13 s of a cold start of its own, and a separate serial driver would be a second compile
    of the same loop (the Dask workers')."""
    for g in range(g0, g1):
        lanes_group(g, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, WS[g],
                    ACT[g])


_V = types.float64[::1]
# a cold start's parts compiled side by side (aeromanip._parallel_compile): the controllers'
# parts, the plant's stage, the packed checks and the per-run block lanes_group calls; then
# lanes_group itself (the controllers' tick inlined) compiles in the process that asked, loading
# them from the cache
COMPILE_PLAN = (
    *S.CONTROL_PLAN_COMMON,
    Job("lane_plant", 5.0, ((_lane_derivative, (_V, types.int64)),)),
    Job("lane_checks", 2.0, ((_lane_observe, (_V, types.int64)), (_lane_position_error, (_V,)),
                             (_lane_after, (_V, types.int64)), (_lane_measure, (_V, types.int64, types.int64)),
                             (S.start, (_V,) * 5))),
)
