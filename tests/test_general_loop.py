"""The compiled closed loop on vehicles other than the paper's: a quadrotor without an arm, a
fully actuated tilted hexacopter (rank-6 allocation), and an octorotor with a 6-joint URDF arm."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model import layout as L
from aeromanip.model.params import allocation_of
from aeromanip.sim.run import closed_loop, run
from aeromanip.vehicle.catalog import load_vehicle_config
from control_helpers import tilt_deg


def _hover_run(vehicle: str, plant: str = "paper", arm_move: bool = False):
    cfg = load_vehicle_config(vehicle, None, [])
    setup = closed_loop(cfg, "backstepping")
    nj = L.n_joints(setup.par)
    p0 = setup.x0[L.X_P : L.X_P + 3]
    ref_t = np.array([0.0, 3.0])
    ref_wp = np.array([[p0[0], p0[1], p0[2], 0.0], [0.0, 0.0, 1.0, 0.0]])
    th0 = setup.x0[L.X_TH : L.X_TH + nj]
    if arm_move:
        arm_t = np.array([0.0, 4.0, 6.0])
        arm_wp = np.vstack([th0, th0, th0 + 0.3 * np.cos(np.arange(nj))])
    else:
        arm_t, arm_wp = np.array([0.0]), th0.reshape(1, nj)
    tr = run(setup, 9.0, ref_t, ref_wp, arm_t, arm_wp, plant=plant, log_every=10)
    return setup, tr, nj, arm_wp


@pytest.mark.parametrize("vehicle", ["quad", "hexa-tilted"])
def test_a_vehicle_without_a_paper_arm_climbs_and_holds_its_hover_point(vehicle):
    setup, tr, nj, _ = _hover_run(vehicle)
    assert tr.status == 0, tr.reason
    assert tr["tau_j"].shape == (tr.log.shape[0], nj) if nj else tr.columns["tau_j"].stop == tr.columns["tau_j"].start
    t = tr["t"]
    p = tr["x"][:, L.X_P : L.X_P + 3]
    late = t >= 7.0
    # the quintic climb ends at 3 s; 4 s later the PID has settled (its slowest pole ~ -1.5/s for z)
    err = np.linalg.norm(p[late] - [0.0, 0.0, 1.0], axis=1)
    assert err.max() < 5e-3, err.max()
    # level hover: the laws command no lateral force, so even the rank-6 layout hovers level
    assert tilt_deg(tr["x"][late, L.X_Q : L.X_Q + 4]).max() < 0.1


def test_the_tilted_layout_is_fully_actuated_and_its_rotors_cancel_their_lateral_force():
    setup, tr, nj, _ = _hover_run("hexa-tilted")
    B = allocation_of(setup.par)
    assert np.linalg.matrix_rank(B) == 6
    xf = L.x_rotor(nj)
    n = B.shape[1]
    f = tr["x"][-1, xf : xf + n]
    F = B[0:3] @ f
    assert abs(F[0]) < 1e-6 and abs(F[1]) < 1e-6 and F[2] > 10.0
    assert np.ptp(f) > 0.0 or np.allclose(B[0:2], 0.0)


@pytest.mark.parametrize("plant", ["paper", "full"])
def test_a_6_joint_arm_moves_while_the_octorotor_holds_position(plant):
    setup, tr, nj, arm_wp = _hover_run("octo-6dof", plant=plant, arm_move=True)
    assert nj == 6
    assert tr.status == 0, tr.reason
    t = tr["t"]
    th = tr["x"][:, L.X_TH : L.X_TH + nj]
    late = t >= 8.0
    # computed torque on the controller's model (= the paper plant's arm): the joints reach the goal
    np.testing.assert_allclose(th[late], np.broadcast_to(arm_wp[-1], th[late].shape), atol=2e-3)
    p = tr["x"][:, L.X_P : L.X_P + 3]
    assert np.linalg.norm(p[late] - [0.0, 0.0, 1.0], axis=1).max() < 0.05
