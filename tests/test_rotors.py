"""Rotor allocation (Eq. 7), and the bounded inverse allocation with its priorities."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import layout as L
from aeromanip.model.params import allocation_of, rotor_positions
from aeromanip.model.rotors import allocate, rotor_wrench
from helpers import OCTO, QUAD, cfg_of, par_of

LAYOUTS = {"hexa": (), "quad": QUAD, "octo": OCTO}
# Wrench rounding: B has entries <= 0.6 and thrusts <= 12.1 N, so B f is exact to ~1e-14;
# 1e-12 N (N m) leaves margin and is still 10 orders below any physical effect.
TOL = 1e-12


def run_allocate(wrench, par):
    """Allocate ``[f_tot, tau]`` as the body wrench ``[0, 0, f_tot, tau]`` the laws command."""
    n = int(par[L.P_N_ROT])
    f = np.full(n, np.nan)
    w = np.concatenate([[0.0, 0.0], np.asarray(wrench, dtype=float)])
    flags = allocate(w, par, f, np.zeros(2 * n))
    return f, flags


def wrench_of(f, par):
    """``[F_z, tau]`` of the thrusts ``f`` (the lateral force of these coplanar layouts is 0)."""
    F, tau = rotor_wrench(np.asarray(f, dtype=float), par)
    assert F[0] == 0.0 and F[1] == 0.0
    return np.array([F[2], *tau])


def eq7_of(par):
    """Rows 3-6 of the stored 6 x n wrench matrix (Eq. 7 for rotors along +z_b); rows 1-2 are 0."""
    B = allocation_of(par)
    assert np.all(B[0:2] == 0.0)
    return B[2:6]


def test_hexacopter_allocation_is_eq7_as_printed():
    par = par_of()
    d, c = 0.6, 0.016
    h = np.sqrt(3) / 2 * d
    eq7 = np.array(
        [
            [1, 1, 1, 1, 1, 1],
            [-d / 2, -d, -d / 2, d / 2, d, d / 2],
            [-h, 0, h, h, 0, -h],
            [-c, c, -c, c, -c, c],
        ]
    )
    # degrees -> radians -> cos/sin leaves ~1e-16 (cos 90 deg = 6e-17), hence 1e-15, not 0
    np.testing.assert_allclose(eq7_of(par), eq7, rtol=0, atol=1e-15)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_allocation_matches_physical_wrench(layout):
    """B f = [sum f, sum r_i x (f_i e3) (x, y), sum s_i c f_i] from the rotor geometry, computed
    with np.cross: independent of the column formula [1, y, -x, s c]."""
    cfg = cfg_of(*LAYOUTS[layout])
    par = par_of(*LAYOUTS[layout])
    pos = rotor_positions(cfg)
    n = len(cfg.rotors.angles_deg)
    assert pos.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(pos[:, :2], axis=1), cfg.rotors.radius, rtol=1e-15)
    rng = np.random.default_rng(30)
    for _ in range(20):
        f = rng.uniform(0.0, 12.1, size=n)
        tau = sum(np.cross(pos[i], [0.0, 0.0, f[i]]) for i in range(n))
        yaw = cfg.rotors.yaw_moment_coefficient * np.dot(cfg.rotors.spin, f)
        expected = np.array([f.sum(), tau[0], tau[1], yaw])
        assert tau[2] == 0.0
        np.testing.assert_allclose(wrench_of(f, par), expected, rtol=0, atol=TOL)
        np.testing.assert_allclose(eq7_of(par) @ f, expected, rtol=0, atol=TOL)


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("load", [False, True])
def test_allocate_inverts_feasible_wrenches_exactly(layout, load):
    """Random thrusts around hover give feasible wrenches; allocate must meet them exactly with
    the minimum-norm solution B^+ w and report flag 0. The spread delta keeps B^+ B f (and each
    prioritised partial sum, the rows of B being orthogonal here) inside the bounds: a projection
    moves no entry by more than sqrt(n) delta."""
    cfg = cfg_of(*LAYOUTS[layout])
    par = par_of(*LAYOUTS[layout], load=load)
    n = int(par[L.P_N_ROT])
    B = eq7_of(par)
    np.testing.assert_allclose(B @ B.T, np.diag(np.diag(B @ B.T)), atol=1e-14)  # orthogonal rows
    m = cfg.body.mass + cfg.arm.link1.mass + cfg.arm.link2.mass + (cfg.load.mass if load else 0.0)
    hover = m * cfg.environment.gravity / n
    lo, hi = cfg.rotors.thrust_min, cfg.rotors.thrust_max
    delta = 0.9 * min(hover - lo, hi - hover) / np.sqrt(n)
    rng = np.random.default_rng(31)
    for _ in range(100):
        w = B @ rng.uniform(hover - delta, hover + delta, size=n)
        f, flags = run_allocate(w, par)
        assert flags == 0
        np.testing.assert_allclose(wrench_of(f, par), w, rtol=0, atol=TOL)
        np.testing.assert_allclose(f, np.linalg.pinv(B) @ w, rtol=0, atol=TOL)
        assert np.all(f >= lo) and np.all(f <= hi)


def check_saturated(w, f, flags, par):
    """Properties every output of allocate must have when the collective is feasible:
    bounds, collective kept, roll/pitch achieved = s1 * requested and yaw = s2 * requested with
    s1, s2 in [0, 1], flags telling which was scaled. Returns (s1, s2)."""
    lo, hi = par[L.P_F_MIN], par[L.P_F_MAX]
    assert np.all(f >= lo) and np.all(f <= hi)
    a = wrench_of(f, par)
    assert a[0] == pytest.approx(w[0], abs=TOL)
    rp, rp_req = a[1:3], np.asarray(w[1:3])
    s1 = rp @ rp_req / (rp_req @ rp_req) if rp_req @ rp_req > 0 else 1.0
    np.testing.assert_allclose(rp, s1 * rp_req, rtol=0, atol=1e-10)  # same direction
    s2 = a[3] / w[3] if w[3] != 0 else 1.0
    assert -1e-10 <= s1 <= 1 + 1e-10
    assert -1e-10 <= s2 <= 1 + 1e-10
    assert bool(flags & 2) == (s1 < 1 - 1e-10)
    assert bool(flags & 4) == (s2 < 1 - 1e-10)
    assert flags & (1 | 8) == 0
    if flags & 4:
        # the last scaling (yaw) is the largest possible: some rotor sits on a bound
        assert on_a_bound(f, par)
    return s1, s2


def on_a_bound(f, par) -> bool:
    lo = np.isclose(f, par[L.P_F_MIN], rtol=0, atol=1e-9)
    hi = np.isclose(f, par[L.P_F_MAX], rtol=0, atol=1e-9)
    return bool(np.any(lo | hi))


def test_yaw_is_given_up_first():
    par = par_of()
    m_g = 3.7 * 9.81
    # yaw 5 N m needs ~52 N per rotor (c = 0.016 m): infeasible; roll/pitch 0.5 N m is easy
    w = np.array([m_g, 0.5, -0.3, 5.0])
    f, flags = run_allocate(w, par)
    assert flags == 4
    s1, s2 = check_saturated(w, f, flags, par)
    assert s1 == pytest.approx(1.0, abs=1e-12)  # roll/pitch met exactly
    assert 0.0 < s2 < 1.0  # yaw reduced, not reversed
    np.testing.assert_allclose(wrench_of(f, par)[:3], w[:3], rtol=0, atol=TOL)
    # it still uses what room is left: more than the ~0.6 N m of yaw the remaining margin allows
    assert wrench_of(f, par)[3] > 0.5


def test_roll_pitch_scaled_in_direction():
    par = par_of()
    m_g = 3.7 * 9.81
    w = np.array([m_g, 30.0, 20.0, 0.0])  # ~16 N of differential thrust: infeasible
    f, flags = run_allocate(w, par)
    assert flags == 2  # no yaw requested, so nothing to give up there
    s1, _ = check_saturated(w, f, flags, par)
    assert 0.1 < s1 < 1.0
    # with yaw too: roll/pitch saturates a rotor first, yaw gets what is left (here nothing)
    w = np.array([m_g, 30.0, 20.0, 0.3])
    f, flags = run_allocate(w, par)
    assert flags == 2 | 4
    check_saturated(w, f, flags, par)


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("overrides", [(), ("rotors.thrust_min=1.0",)], ids=["fmin0", "fmin1"])
def test_random_infeasible_wrenches_stay_in_bounds(layout, overrides):
    par = par_of(*LAYOUTS[layout], *overrides)
    n = int(par[L.P_N_ROT])
    lo, hi = par[L.P_F_MIN], par[L.P_F_MAX]
    rng = np.random.default_rng(32)
    seen = set()
    for _ in range(300):
        ft = rng.uniform(n * lo + 1.0, n * hi - 1.0)
        w = np.array([ft, *rng.normal(scale=[8.0, 8.0, 1.0])])
        f, flags = run_allocate(w, par)
        check_saturated(w, f, flags, par)
        seen.add(flags)
    assert {0, 2, 4, 6} <= seen  # the sample exercised every branch


# Feasible wrenches whose roll/pitch part alone would push a rotor out of bounds while the yaw
# part brings it back: quadrotor f = [2, 11, 12, 11] N (B square, so this is the only solution),
# and for the paper hexacopter a wrench whose minimum-norm solution B^+ w lies inside the bounds
# (~[2.2, 0.15, 2.2, 9.9, 11.95, 9.9] N) while B^+ [f_tot, tau_x, tau_y, 0] has 12.55 N and -0.45 N.
FEASIBLE_YAW_RELIEVED = {
    "quad": (QUAD, None),  # wrench = B @ [2, 11, 12, 11]
    "hexa": ((), [3.7 * 9.81, 11.7, 0.0, 0.0576]),
}


@pytest.mark.parametrize("layout", FEASIBLE_YAW_RELIEVED)
def test_feasible_wrench_met_when_yaw_relieves_the_limiting_rotor(layout):
    overrides, w = FEASIBLE_YAW_RELIEVED[layout]
    par = par_of(*overrides)
    B = eq7_of(par)
    w = B @ np.array([2.0, 11.0, 12.0, 11.0]) if w is None else np.array(w)
    f_exact = np.linalg.pinv(B) @ w
    assert np.all(f_exact >= par[L.P_F_MIN]) and np.all(f_exact <= par[L.P_F_MAX])  # feasible
    # the roll/pitch part alone would leave the bounds (this is what triggers the scaling)
    f_no_yaw = np.linalg.pinv(B) @ (w * [1, 1, 1, 0])
    assert f_no_yaw.max() > par[L.P_F_MAX] or f_no_yaw.min() < par[L.P_F_MIN]
    f, flags = run_allocate(w, par)
    np.testing.assert_allclose(wrench_of(f, par), w, rtol=0, atol=TOL)
    assert flags == 0


@pytest.mark.parametrize("layout", LAYOUTS)
def test_nothing_given_up_while_every_rotor_has_room(layout):
    """If the result leaves every rotor strictly inside its bounds, a slightly larger roll/pitch
    (or yaw) factor would still fit, so any scaling (flags 2 or 4) is then not the largest one."""
    par = par_of(*LAYOUTS[layout])
    n = int(par[L.P_N_ROT])
    rng = np.random.default_rng(33)
    bad = []
    for _ in range(300):
        w = np.array([rng.uniform(1.0, n * par[L.P_F_MAX] - 1.0), *rng.normal(scale=[8.0, 8.0, 1.0])])
        f, flags = run_allocate(w, par)
        if flags and not on_a_bound(f, par):
            bad.append((w.round(4).tolist(), flags))
    assert not bad, f"{len(bad)} of 300 wrenches scaled with room left, e.g. {bad[:3]}"


@pytest.mark.parametrize("layout", LAYOUTS)
def test_collective_out_of_range_is_clipped(layout):
    par = par_of(*LAYOUTS[layout])
    n = int(par[L.P_N_ROT])
    hi = par[L.P_F_MAX]
    f, flags = run_allocate([n * hi + 50.0, 0.0, 0.0, 0.0], par)
    assert flags == 1
    np.testing.assert_allclose(f, hi, rtol=0, atol=1e-12)
    f, flags = run_allocate([n * hi + 50.0, 1.0, -1.0, 0.2], par)
    assert flags == 1 | 2 | 4  # every rotor at the top: no room for any torque
    np.testing.assert_allclose(f, hi, rtol=0, atol=1e-12)
    f, flags = run_allocate([-5.0, 0.0, 0.0, 0.0], par)
    assert flags == 1
    np.testing.assert_allclose(f, 0.0, rtol=0, atol=1e-12)


def test_the_paper_allocation_is_bit_identical_to_todays_pinv_and_thrusts():
    """The stored B^+'s used columns are today's ``B^T (B B^T)^-1`` of Eq. 7 bit for bit, and the
    allocation gives today's thrusts bit for bit (today's algorithm, written out in numpy)."""
    from aeromanip.model.params import pinv_of
    from aeromanip.model.rotors import allocation_matrix, hexacopter_positions

    cfg = cfg_of()
    par = par_of()
    B4 = allocation_matrix(hexacopter_positions(cfg.rotors.radius, cfg.rotors.angles_deg), cfg.rotors.spin,
                           cfg.rotors.yaw_moment_coefficient)
    old = B4.T @ np.linalg.inv(B4 @ B4.T)
    P = pinv_of(par)
    assert np.array_equal(P[:, 2:6], old) and np.all(P[:, 0:2] == 0.0)
    rng = np.random.default_rng(8)
    for _ in range(200):
        w = np.array([rng.uniform(20.0, 70.0), *rng.normal(scale=2.0, size=2), rng.normal(scale=0.3)])
        f, _ = run_allocate(w, par)
        # today's closed form for the feasible case: collective, then roll/pitch, then yaw
        ref = old[:, 0] * w[0] + ((old[:, 1] * w[1] + old[:, 2] * w[2]) + old[:, 3] * w[3])
        if np.all((ref >= cfg.rotors.thrust_min) & (ref <= cfg.rotors.thrust_max)):
            assert np.array_equal(f, ref)


def test_a_fully_actuated_layout_meets_a_lateral_force():
    """hexa-tilted (rank 6): B^+ inverts all six rows, so B allocate(w) = w for a small wrench
    with lateral force; with F_x = F_y = 0 (what the laws command) no lateral force results."""
    from aeromanip.model.params import build_params
    from aeromanip.model.rotors import controllable_rows
    from aeromanip.vehicle.catalog import load_vehicle_config

    par = build_params(load_vehicle_config("hexa-tilted", None, []))
    B = allocation_of(par)
    assert controllable_rows(B) == (0, 1, 2, 3, 4, 5)
    n = int(par[L.P_N_ROT])
    m = float(par[L.P_M_HEXA]) + 1.0
    for w in ([1.0, -0.5, m * 9.81, 0.2, -0.1, 0.05], [0.0, 0.0, m * 9.81, 0.3, 0.2, -0.1]):
        f = np.full(n, np.nan)
        assert allocate(np.array(w), par, f, np.zeros(2 * n)) == 0
        np.testing.assert_allclose(B @ f, w, rtol=0, atol=1e-10)
