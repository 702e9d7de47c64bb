"""The general core against MuJoCo for any vehicle: a model built with ``MjSpec`` from the vehicle
description alone (mujoco/vehicle_model.py), against the compiled chain (model/chain.py).

* the MjSpec builder reproduces today's hand-written MJCF of the paper vehicle (mass matrix and
  bias to round-off), so the two MuJoCo models are the same physics;
* fixed-base ``M(theta)`` and ``C thd + G`` of random 7-joint arms (skew axes, origin rotations,
  full inertias) equal MuJoCo's joint block of ``qM`` and ``qfrc_bias`` at zero base velocity;
* the floating-base forward dynamics of body + arm + load with tilted rotors equal MuJoCo's
  ``qacc`` to 1e-10 at random states (any attitude, fast rates), and the end effector equals the
  ``gripper`` site.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from aeromanip.model import chain as C  # noqa: E402
from aeromanip.model import ik  # noqa: E402
from aeromanip.mujoco.vehicle_model import build_model, mujoco_ready  # noqa: E402
from aeromanip.quat import rotate, rotate_inv, rotmat  # noqa: E402
from aeromanip.vehicle.spec import RotorSpec, VehicleSpec  # noqa: E402
from helpers import random_unit_quats  # noqa: E402
from test_chain import random_chain  # noqa: E402

TOL = 1e-10


def random_rotors(rng: np.random.Generator, n: int, tilt: float) -> tuple[RotorSpec, ...]:
    """``n`` rotors on a circle, each tilted by up to ``tilt`` rad in a random direction, no lag."""
    out = []
    for i in range(n):
        a = 2 * np.pi * i / n
        tx, ty = rng.uniform(-tilt, tilt, 2)
        d = np.array([np.sin(ty), -np.sin(tx) * np.cos(ty), np.cos(tx) * np.cos(ty)])
        out.append(
            RotorSpec(position=(0.4 * np.cos(a), 0.4 * np.sin(a), rng.uniform(-0.05, 0.05)),
                      direction=tuple(d / np.linalg.norm(d)), spin=1 if i % 2 else -1, thrust_min=0.0,
                      thrust_max=20.0, yaw_moment_coefficient=0.016, time_constant=0.0)
        )
    return tuple(out)


def random_vehicle(rng: np.random.Generator, n_joints: int, tilt: float = 0.4) -> VehicleSpec:
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    a, b, c = rng.uniform(0.02, 0.2, 3)
    Jh = Q @ np.diag([b + c, a + c, a + b]) @ Q.T  # a real body's principal moments, rotated
    arm = random_chain(rng, n_joints) if n_joints else None
    return mujoco_ready(
        VehicleSpec(name="random", body_mass=rng.uniform(1.0, 5.0), body_inertia=tuple(map(tuple, Jh)),
                    rotors=random_rotors(rng, 6, tilt), arm=arm)
    )


def rotor_wrench(vehicle: VehicleSpec, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """general-core.md's wrench columns ``[d ; r x d + s c d]`` times the thrusts, body axes."""
    F = np.zeros(3)
    T = np.zeros(3)
    for fi, r in zip(f, vehicle.rotors, strict=True):
        d = np.array(r.direction)
        F += fi * d
        T += fi * (np.cross(r.position, d) + r.spin * r.yaw_moment_coefficient * d)
    return F, T


def mujoco_forward(model, p, q, v, w, th, thd, f, tau):
    d = mujoco.MjData(model)
    n = th.size
    d.qpos[:7] = np.concatenate([p, q])
    d.qpos[7 : 7 + n] = th
    d.qvel[:6] = np.concatenate([v, w])
    d.qvel[6 : 6 + n] = thd
    d.ctrl[: f.size] = f
    d.ctrl[f.size :] = tau
    if model.na:  # rotors with a lag: the thrust acting is the filter's state (the rotors come first)
        d.act[: f.size] = f
    mujoco.mj_forward(model, d)
    return d


def our_qacc(veh: VehicleSpec, ch, m_load, g, p, q, v, w, th, thd, f, tau) -> np.ndarray:
    """``[v_dot (world), omega_dot, theta_dd]`` of the compiled floating base (model/chain.py)
    with the rotor wrench at O_h: what MuJoCo's ``qacc`` holds."""
    n = th.size
    kin = np.zeros(C.KIN_SIZE)
    C.chain_fk(ch, th, m_load, kin)
    N = 6 + n
    M, r, fs = np.zeros(N * N), np.zeros(N), np.zeros(max(1, 6 * n))
    F, T = rotor_wrench(veh, f)
    u = np.array(rotate_inv(q, v))
    gb = np.array(rotate_inv(q, (0.0, 0.0, -g)))
    C.chain_floating_assemble(kin, veh.body_mass, veh.body_inertia, tuple(u), tuple(w), thd, tuple(gb),
                              tuple(F), tuple(T), tau, fs, M, r)
    C.solve_spd(M, r, N)
    return np.concatenate([np.array(rotate(q, r[:3] + np.cross(w, u))), r[3:6], r[6:]])


@pytest.mark.parametrize("n_joints", [0, 1, 3, 7])
def test_floating_base_forward_dynamics_equal_mujoco(n_joints: int) -> None:
    rng = np.random.default_rng(40 + n_joints)
    g = 9.81
    worst = 0.0
    for q in random_unit_quats(rng, 20):
        veh = random_vehicle(rng, n_joints)
        m_load = float(rng.choice([0.0, rng.uniform(0.05, 0.5)])) if n_joints else 0.0
        model = build_model(veh, g, 1e-3, m_load)
        ch = C.pack_chain(veh.arm)
        p = rng.uniform(-3, 3, 3)
        v = rng.normal(0.0, 2.0, 3)
        w = rng.normal(0.0, 2.0, 3)
        th = rng.uniform(-np.pi, np.pi, n_joints)
        thd = rng.normal(0.0, 3.0, n_joints)
        f = rng.uniform(0.0, 20.0, 6)
        tau = rng.uniform(-5.0, 5.0, n_joints)
        d = mujoco_forward(model, p, q, v, w, th, thd, f, tau)
        ours = our_qacc(veh, ch, m_load, g, p, q, v, w, th, thd, f, tau)
        theirs = d.qacc[: 6 + n_joints]
        scale = max(1.0, float(np.abs(theirs).max()))
        err = float(np.abs(ours - theirs).max()) / scale
        worst = max(worst, err)
        assert err < TOL, f"qacc differs by {err:.2e} (relative)"
        if n_joints:
            ee = p + np.array(rotmat(q)) @ ik.tip_position(ch, th)
            np.testing.assert_allclose(ee, d.site("gripper").xpos, rtol=0, atol=1e-12)
    assert worst > 0.0  # a comparison took place


def test_fixed_base_mass_matrix_and_bias_equal_mujoco() -> None:
    rng = np.random.default_rng(7)
    n = 7
    for q in random_unit_quats(rng, 10):
        veh = random_vehicle(rng, n)
        m_load = float(rng.uniform(0.0, 0.5))
        model = build_model(veh, 9.81, 1e-3, m_load)
        ch = C.pack_chain(veh.arm)
        th = rng.uniform(-np.pi, np.pi, n)
        thd = rng.normal(0.0, 3.0, n)
        d = mujoco_forward(model, np.zeros(3), q, np.zeros(3), np.zeros(3), th, thd, np.zeros(6), np.zeros(n))
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, d, full)
        kin = np.zeros(C.KIN_SIZE)
        C.chain_fk(ch, th, m_load, kin)
        M = np.zeros(n * n)
        C.chain_mass_matrix(kin, M)
        np.testing.assert_allclose(M.reshape(n, n), full[6:, 6:], rtol=0, atol=1e-12 * np.abs(full).max())
        b = np.zeros(n)
        fs = np.zeros(6 * n)
        gb = rotate_inv(q, (0.0, 0.0, -9.81))
        C.chain_bias(kin, thd, gb, fs, b)
        ref = d.qfrc_bias[6:]
        np.testing.assert_allclose(b, ref, rtol=0, atol=1e-11 * max(1.0, np.abs(ref).max()))


@pytest.mark.parametrize("name", ["paper", "quad", "quad-hook", "hexa-3dof", "hexa-tilted", "octo-6dof"])
def test_shipped_vehicles_forward_dynamics_equal_mujoco(name: str) -> None:
    """Every shipped vehicle, as its file describes it (URDF arm included), at random states
    with the load attached and not: our floating base equals MuJoCo's qacc to 1e-10."""
    from aeromanip.vehicle.build import vehicle_spec
    from aeromanip.vehicle.catalog import load_vehicle_config

    cfg = load_vehicle_config(name)
    veh = mujoco_ready(vehicle_spec(cfg))
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    n = veh.n_joints
    g = cfg.environment.gravity
    for attached in (False, True):
        m_load = cfg.load.mass if attached and n else 0.0
        model = build_model(veh, g, cfg.simulation.dt, m_load)
        ch = C.pack_chain(veh.arm)
        for q in random_unit_quats(rng, 8):
            p, v, w = rng.uniform(-3, 3, 3), rng.normal(0.0, 2.0, 3), rng.normal(0.0, 2.0, 3)
            th, thd = rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 3.0, n)
            f = np.array([rng.uniform(r.thrust_min, r.thrust_max) for r in veh.rotors])
            tau = np.array([rng.uniform(-1.0, 1.0) * j.torque_limit for j in veh.arm.joints]) if n else np.zeros(0)
            d = mujoco_forward(model, p, q, v, w, th, thd, f, tau)
            ours = our_qacc(veh, ch, m_load, g, p, q, v, w, th, thd, f, tau)
            theirs = d.qacc[: 6 + n]
            scale = max(1.0, float(np.abs(theirs).max()))
            assert float(np.abs(ours - theirs).max()) / scale < TOL, (name, attached)


@pytest.mark.parametrize("name", ["quad", "hexa-tilted", "octo-6dof"])
def test_hand_written_mjcf_refuses_a_layout_it_does_not_describe(name: str) -> None:
    """The hand-written MJCF (the paper vehicle's oracle) must refuse another vehicle rather
    than describe it as the paper's; the MuJoCo plant builds it (MjSpec) instead."""
    from aeromanip.errors import ConfigError
    from aeromanip.mujoco.mjcf import mjcf_from_config
    from aeromanip.mujoco.plant import MujocoPlant
    from aeromanip.vehicle.catalog import load_vehicle_config

    cfg = load_vehicle_config(name)
    with pytest.raises(ConfigError, match=r"^mjcf_from_config: the hand-written MJCF describes only the paper's"):
        mjcf_from_config(cfg)
    pl = MujocoPlant(cfg)
    assert (pl.n_rotors, pl.n_joints) == (len(cfg.rotors.spin), pl.vehicle.n_joints)


@pytest.mark.parametrize(("attached", "with_object"), [(False, False), (False, True), (True, True)])
def test_mjspec_plant_reproduces_the_hand_written_mjcf_of_the_paper_vehicle(attached: bool, with_object: bool) -> None:
    """The MuJoCo plant's model of the paper vehicle (MjSpec, from the general chain) and the
    hand-written MJCF (from arm.link1 / link2): same structure, and at random states (object
    welded or floating) the same mass matrix, bias forces and accelerations to 1e-12 relative:
    moving the plant to MjSpec changes its physics by round-off only."""
    from aeromanip.config.loader import load_config
    from aeromanip.mujoco.crosscheck import random_inputs, random_state
    from aeromanip.mujoco.mjcf import mjcf_from_config
    from aeromanip.mujoco.plant import MujocoPlant

    cfg = load_config(overrides=[] if with_object else ["load.mass=0"])
    pl = MujocoPlant(cfg, load_attached=attached)
    ref = mujoco.MjModel.from_xml_string(mjcf_from_config(cfg, load_attached=attached, visual=False))
    m = pl.model
    assert (m.nq, m.nv, m.nu, m.na, m.neq) == (ref.nq, ref.nv, ref.nu, ref.na, ref.neq)
    np.testing.assert_array_equal(m.actuator_ctrlrange, ref.actuator_ctrlrange)
    np.testing.assert_allclose(m.body_subtreemass[1], ref.body_subtreemass[1], rtol=1e-15)
    rd = mujoco.MjData(ref)
    ref.dof_damping[:] = m.dof_damping  # the plant's drag as damping, on both
    rng = np.random.default_rng(17)
    worst = 0.0
    for k in range(30):
        x = random_state(rng, pl.par)
        f, tau, dist = random_inputs(rng, pl.par)
        if with_object and not attached and k == 15:
            pl.grasp()  # the second half with the object welded
            rd.eq_active[:] = 1
            ref.body_gravcomp[:] = 0.0
        pl.set_state(x)
        pl._apply_inputs(f, tau, dist)
        mujoco.mj_forward(m, pl.data)
        rd.qpos[:] = pl.data.qpos
        rd.qvel[:] = pl.data.qvel
        rd.act[:] = pl.data.act
        rd.ctrl[:] = pl.data.ctrl
        rd.qfrc_applied[:] = pl.data.qfrc_applied
        mujoco.mj_forward(ref, rd)
        M1, M2 = np.zeros((m.nv, m.nv)), np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, pl.data, M1)
        mujoco.mj_fullM(ref, rd, M2)
        d = pl.data
        for a, b in ((M1, M2), (d.qfrc_bias, rd.qfrc_bias), (d.qacc, rd.qacc), (d.act_dot, rd.act_dot)):
            err = float(np.abs(a - b).max()) / max(1.0, float(np.abs(b).max()))
            worst = max(worst, err)
            assert err < 1e-12
    print(f"\nMjSpec vs hand-written MJCF (attached {attached}, object {with_object}): max relative {worst:.1e}")
