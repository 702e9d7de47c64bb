"""The MuJoCo plant wrapper (its MjSpec model of the paper vehicle) and the hand-written MJCF
oracle: conventions, geometry, mass properties, the inertia epsilon, and the grasp weld. (The
MjSpec model equals the MJCF: tests/test_mujoco_vehicle.py; every other vehicle:
tests/test_mujoco_crosscheck.py (d).)"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from aeromanip.config.loader import load_config  # noqa: E402
from aeromanip.model import arm as A  # noqa: E402
from aeromanip.model import layout as L  # noqa: E402
from aeromanip.model.full_plant import WS_FULL, full_derivative  # noqa: E402
from aeromanip.model.params import build_params, initial_state, rotor_positions  # noqa: E402
from aeromanip.mujoco import INERTIA_EPS, inertia_overrides, mjcf_from_config, mujoco_config  # noqa: E402
from aeromanip.mujoco.crosscheck import random_state  # noqa: E402
from aeromanip.mujoco.plant import MujocoPlant  # noqa: E402
from aeromanip.quat import quat_from_axis_angle, quat_mul, rotmat  # noqa: E402
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step  # noqa: E402
from aeromanip.sim.plants import PLANT_FULL  # noqa: E402

RICH = (
    "arm.pivot=[0.02, -0.03, -0.08]",
    "body.inertia=[[0.166, 0.01, -0.005], [0.01, 0.17, 0.003], [-0.005, 0.003, 0.33]]",
    "arm.link1.com=0.12",
    "arm.link1.inertia=[0.003, 0.0004, 0.0028]",
    "arm.link2.com=0.17",
    "arm.link2.inertia=[0.0025, 0.0002, 0.0024]",
)


def u(a: float) -> np.ndarray:
    return np.array([0.0, np.cos(a), np.sin(a)])


def test_model_compiles_with_expected_structure():
    cfg = load_config()
    for attached, nq, nv, neq in ((False, 16, 14, 1), (True, 9, 8, 0)):
        m = mujoco.MjModel.from_xml_string(mjcf_from_config(cfg, load_attached=attached))
        assert (m.nq, m.nv, m.nu, m.na, m.neq) == (nq, nv, 8, 6, neq)
        assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        assert m.opt.timestep == cfg.simulation.dt
        np.testing.assert_array_equal(m.opt.gravity, [0.0, 0.0, -cfg.environment.gravity])
        assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
        assert np.all(m.dof_damping == 0) and np.all(m.dof_armature == 0)
    # no rotor lag: the actuators have no activation state
    m = mujoco.MjModel.from_xml_string(mjcf_from_config(load_config(overrides=["rotors.time_constant=0"])))
    assert m.na == 0


def test_inertia_epsilon_only_lifts_zero_components():
    """Slender rods have jy = 0, which MuJoCo rejects; the epsilon replaces only that, and the
    override strings reproduce the same configuration through the loader."""
    cfg = load_config()
    with pytest.raises(ValueError, match="mass and inertia"):
        xml = mjcf_from_config(cfg, load_attached=True).replace(f" {INERTIA_EPS!r} ", " 0.0 ")
        mujoco.MjModel.from_xml_string(xml)
    mc = mujoco_config(cfg)
    assert mc.arm.link1.inertia == (cfg.arm.link1.inertia[0], INERTIA_EPS, cfg.arm.link1.inertia[2])
    assert mujoco_config(mc) == mc
    assert load_config(overrides=inertia_overrides(cfg)) == mc
    rich = load_config(overrides=list(RICH))
    assert mujoco_config(rich) == rich  # nothing to change
    assert dataclasses.replace(mc, arm=cfg.arm) == cfg


def test_free_joint_velocity_conventions():
    """MuJoCo's free-joint qvel is [linear velocity of the body origin in world axes, angular
    velocity in body axes]: integrating qpos by qvel for a short time moves the origin by v dt
    (world) and turns the attitude by q (x) exp(omega dt) (body rate)."""
    pl = MujocoPlant(load_config(overrides=["rotors.time_constant=0"]), load_attached=True)
    m = pl.model
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = random_state(rng, pl.par)
        pl.set_state(x)
        qpos = pl.data.qpos.copy()
        h = 1e-7
        mujoco.mj_integratePos(m, qpos, pl.data.qvel, h)
        np.testing.assert_allclose((qpos[0:3] - x[0:3]) / h, x[L.X_V : L.X_V + 3], rtol=0, atol=1e-7)
        w = x[L.X_W : L.X_W + 3]
        q_body = quat_mul(x[L.X_Q : L.X_Q + 4], quat_from_axis_angle(w, h * np.linalg.norm(w)))
        np.testing.assert_allclose(qpos[3:7], q_body, rtol=0, atol=1e-15)
        # and the body velocity MuJoCo reports, in body axes: [omega, R^T v]
        mujoco.mj_forward(m, pl.data)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, pl.data, mujoco.mjtObj.mjOBJ_XBODY, m.body("body").id, vel, 1)
        R = np.array(rotmat(x[L.X_Q : L.X_Q + 4]))
        np.testing.assert_allclose(vel[:3], w, atol=1e-12)
        np.testing.assert_allclose(vel[3:], R.T @ x[L.X_V : L.X_V + 3], atol=1e-12)


@pytest.mark.parametrize("overrides", [(), RICH])
def test_geometry_matches_our_kinematics(overrides):
    """Link CoMs, the gripper and the rotors where Eq. 10 (corrected) and rotor_positions put
    them, at random attitudes and joint angles; theta = 0 is the arm along +y_b, (-90, 0) deg
    hangs straight down."""
    cfg = load_config(overrides=list(overrides))
    pl = MujocoPlant(cfg, load_attached=True)
    m, d = pl.model, pl.data
    par = pl.par
    rng = np.random.default_rng(1)
    states = [random_state(rng, par) for _ in range(10)]
    for k, th in ((0, (0.0, 0.0)), (1, (-np.pi / 2, 0.0))):
        states[k][L.X_TH : L.X_TH + 2] = th
    for x in states:
        pl.set_state(x)
        mujoco.mj_forward(m, d)
        R = np.array(rotmat(x[L.X_Q : L.X_Q + 4]))
        p = x[L.X_P : L.X_P + 3]
        rho = A.arm_positions(A.arm_trig(x[L.X_TH : L.X_TH + 2]), A.oracle_params(pl.cfg, pl.load_attached))
        np.testing.assert_allclose(d.xipos[m.body("body").id], p, atol=1e-14)
        np.testing.assert_allclose(d.xipos[m.body("link1").id], p + R @ rho[0], atol=1e-14)
        np.testing.assert_allclose(d.xipos[m.body("link2").id], p + R @ rho[1], atol=1e-14)
        np.testing.assert_allclose(d.site_xpos[m.site("gripper").id], p + R @ rho[2], atol=1e-14)
        np.testing.assert_allclose(d.xipos[m.body("load").id], p + R @ rho[2], atol=1e-14)
        for i, r in enumerate(rotor_positions(cfg)):
            np.testing.assert_allclose(d.site_xpos[m.site(f"rotor{i}").id], p + R @ r, atol=1e-14)
            np.testing.assert_allclose(d.site_xmat[m.site(f"rotor{i}").id].reshape(3, 3), R, atol=1e-14)
    # the two reference poses, explicitly
    l1, l2 = cfg.arm.link1.length, cfg.arm.link2.length
    piv = np.array(cfg.arm.pivot)
    for th, direction in (((0.0, 0.0), u(0.0)), ((-np.pi / 2, 0.0), np.array([0.0, 0.0, -1.0]))):
        x = initial_state(pl.cfg, par)
        x[L.X_P : L.X_P + 3] = 0.0
        x[L.X_Q : L.X_Q + 4] = (1.0, 0.0, 0.0, 0.0)
        x[L.X_TH : L.X_TH + 2] = th
        pl.set_state(x)
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.site_xpos[m.site("gripper").id], piv + (l1 + l2) * direction, atol=1e-15)


@pytest.mark.parametrize("overrides", [(), RICH])
def test_mass_properties(overrides):
    """Masses, link inertias in link axes, the body's full inertia, and J_tot(theta) (Eq. 11-12
    corrected) as MuJoCo's composite inertia about O_h."""
    cfg = load_config(overrides=list(overrides))
    for attached in (False, True):
        pl = MujocoPlant(cfg, load_attached=attached)
        m, d, par = pl.model, pl.data, pl.par
        opar = A.oracle_params(pl.cfg, attached)  # the 2-link closed forms' own parameters
        vehicle = [m.body(n).id for n in ("body", "link1", "link2")] + ([m.body("load").id] if attached else [])
        assert m.body_subtreemass[m.body("body").id] == pytest.approx(sum(m.body_mass[vehicle]), abs=1e-15)
        assert m.body_subtreemass[m.body("body").id] == pytest.approx(opar[A.P_M_HEXA] + A.arm_mass(opar), abs=1e-14)
        rng = np.random.default_rng(2)
        for _ in range(5):
            x = random_state(rng, par)
            x[L.X_Q : L.X_Q + 4] = (1.0, 0.0, 0.0, 0.0)  # body axes = world axes
            pl.set_state(x)
            mujoco.mj_forward(m, d)
            M = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, M)
            trig = A.arm_trig(x[L.X_TH : L.X_TH + 2])
            J = np.array(A.inertia_total(trig, opar, A.arm_positions(trig, opar)))
            np.testing.assert_allclose(M[3:6, 3:6], J, rtol=0, atol=1e-14)
            M11, M12, M22 = A.arm_mass_matrix(trig, opar)
            np.testing.assert_allclose(M[6:8, 6:8], [[M11, M12], [M12, M22]], rtol=0, atol=1e-14)


@pytest.mark.parametrize("attached", [False, True])
@pytest.mark.parametrize("overrides", [(), RICH])
def test_mass_matrix_and_rhs_match_assemble(overrides, attached):
    """Term by term: MuJoCo's mass matrix (mj_fullM) and qfrc_smooth (applied + actuator +
    passive - bias), mapped to our generalised velocity [u = R^T v, omega, theta_dot], equal
    our assemble()'s M and r = Q - h at random states and inputs: the diagnostic that names the
    wrong term should the accelerations ever disagree."""
    from aeromanip.model import full_plant as FP
    from aeromanip.model.full_plant import assemble
    from aeromanip.model.rotors import rotor_wrench
    from aeromanip.mujoco.crosscheck import random_inputs

    pl = MujocoPlant(load_config(overrides=list(overrides)), load_attached=attached)
    par = pl.par
    rng = np.random.default_rng(7)
    worst_M = worst_r = 0.0
    for _ in range(50):
        x = random_state(rng, par)
        f, tau, dist = random_inputs(rng, par)
        M_mj, r_mj = pl.generalized(x, f, tau, dist)
        ws = np.zeros(FP.WS_FULL)  # assemble writes M (row-major 8 x 8) and r into its workspace
        f_body, tau_rot = rotor_wrench(x, par, L.x_rotor(2))  # rotors lag: the state's thrusts act
        assemble(x, np.array(f_body), np.array(tau_rot), tau, dist, par, ws)
        M = ws[FP.FW_M : FP.FW_M + 64]
        r = ws[FP.FW_R : FP.FW_R + 8]
        worst_M = max(worst_M, np.max(np.abs(M.reshape(8, 8) - M_mj)) / np.max(np.abs(M_mj)))
        worst_r = max(worst_r, np.max(np.abs(r - r_mj)) / max(np.max(np.abs(r_mj)), 1.0))
    print(f"\nmass matrix max rel diff {worst_M:.2e}, rhs max rel diff {worst_r:.2e}")
    assert worst_M < 1e-13
    assert worst_r < 1e-12


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.015, 0.03, -0.02)])
def test_grasp_weld_carries_the_object_like_the_rigid_load(offset):
    """The object floats (gravity compensated) until grasp(); then it is moved onto the
    gripper, its CoM ``load.offset`` from the gripper in the gripper's axes, the weld activates
    and the vehicle carries it: accelerations and a 1 s run agree with our full plant carrying
    the load as a point mass at the chain's load point, to the weld's softness (impedance
    0.9999: ~1e-4 relative)."""
    cfg = load_config(overrides=["rotors.time_constant=0", f"load.offset={list(offset)}"])
    pl = MujocoPlant(cfg)

    def held_at() -> np.ndarray:  # where the weld holds the object's CoM
        g = pl.data.site_xmat[pl.model.site("gripper").id].reshape(3, 3)
        return pl.gripper_position() + g @ np.asarray(offset)

    x = initial_state(pl.cfg, pl.par)
    pl.set_state(x)
    mujoco.mj_forward(pl.model, pl.data)
    # waiting: its grasp point at the end effector, its CoM the offset from there (world axes)
    np.testing.assert_allclose(pl.object_position(), pl.gripper_position() + np.asarray(offset), atol=1e-12)
    p_obj = pl.object_position()
    f = x[L.x_rotor(2) :].copy()
    pl.step(f, np.array([0.5, 0.2]), None, 200)  # the arm moves away; the object stays
    np.testing.assert_allclose(pl.object_position(), p_obj, atol=1e-12)
    assert np.linalg.norm(pl.gripper_position() - p_obj) > 0.05
    assert pl.par[L.P_M_LOAD] == 0.0
    pl.grasp()
    assert pl.grasped and pl.par[L.P_M_LOAD] == cfg.load.mass
    np.testing.assert_allclose(pl.object_position(), held_at(), atol=1e-12)
    xs = pl.get_state()
    par = pl.par.copy()
    tau = np.array([1.5, -0.5])
    dx_mj = pl.accelerations(xs, f, tau)
    dx = np.zeros_like(dx_mj)
    full_derivative(xs, f, tau, np.zeros(9), par, dx, np.zeros(WS_FULL))
    assert np.max(np.abs(dx_mj - dx)) < 1e-4 * np.max(np.abs(dx))
    pl.set_state(xs)
    xo = xs.copy()
    kbuf = make_rk4_buffer(xo.size)
    for k in range(1000):
        t = k * pl.dt
        tj = np.array([2.0 * np.sin(2 * np.pi * 1.5 * t), 0.8 * np.sin(2 * np.pi * 2.0 * t)])
        pl.step(f, tj, None)
        rk4_step(PLANT_FULL, xo, f, tj, np.zeros(9), par, pl.dt, kbuf)
    xm = pl.get_state()
    assert np.linalg.norm(pl.object_position() - held_at()) < 1e-5
    assert np.linalg.norm(xm[:3] - xo[:3]) < 1e-4
    assert np.max(np.abs(xm[L.X_TH : L.X_TH + 2] - xo[L.X_TH : L.X_TH + 2])) < 1e-3
    pl.release()
    assert not pl.grasped and pl.par[L.P_M_LOAD] == 0.0


def test_state_round_trip_and_thrust_state():
    rng = np.random.default_rng(5)
    for tc in (0.0, 0.02):
        pl = MujocoPlant(load_config(overrides=[f"rotors.time_constant={tc}"]))
        x = random_state(rng, pl.par)
        pl.set_state(x)
        np.testing.assert_array_equal(pl.get_state(), x)
        f = np.full(pl.n_rotors, 20.0)  # beyond thrust_max: clipped
        pl.step(f, np.zeros(2), None)
        xs = pl.get_state()
        if tc == 0.0:
            np.testing.assert_array_equal(xs[L.x_rotor(2) :], pl.cfg.rotors.thrust_max)
        else:
            fr = L.x_rotor(2)
            assert np.all(xs[fr:] > x[fr:]) and np.all(xs[fr:] < pl.cfg.rotors.thrust_max)


def test_params_of_the_plant_are_those_of_its_config():
    cfg = load_config()
    pl = MujocoPlant(cfg, load_attached=True)
    np.testing.assert_array_equal(pl.par, build_params(mujoco_config(cfg), load_attached=True))
