"""The paper's grab-like manoeuvre (Section V, Figs. 5-7), qualitatively: hovering at (0, 0, 1),
the arm leaves the stowed pose (-80, 164) deg at 9 s and reaches out to (-30, 60) deg in 3 s.
The arm's gravity torque about x_b changes by ~1.5 N m on the way. Backstepping compensates it
(feed-forward -tau_arm with J(theta), J_dot): the vehicle stays level and in place. The fair PD
does not: it rolls until Kp eps~ balances the torque, its thrust tilts, and it drifts sideways
along y until the position integrator re-levels it (the paper: ~1 cm vs ~18 cm end-effector error).

Measured with the default configuration (drag, rotor lag, both command filters, no noise):
backstepping max |y| 1.9 mm, max |roll| 0.023 deg; PD max |y| 14.4 cm, max |roll| 0.55 deg. The
bounds below (1 cm, 0.5 deg; > 5 cm) leave a factor of about 5 to 20 on either side."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.model.layout import X_Q
from aeromanip.sim.run import run
from control_helpers import STOWED_DEG, assert_thrust_bounds, roll_deg, setup_of

ARM_T = np.array([0.0, 9.0, 12.0])
ARM_WP = np.radians([STOWED_DEG, STOWED_DEG, (-30.0, 60.0)])
CLIMB_T = np.array([0.0, 4.0])
CLIMB_WP = np.array([[0.0, 0.0, 0.25, 0.0], [0.0, 0.0, 1.0, 0.0]])


def _grab(law):
    s = setup_of(law)
    tr = run(s, 20.0, CLIMB_T, CLIMB_WP, ARM_T, ARM_WP, log_every=1)
    assert tr.status == 0
    assert_thrust_bounds(tr, s.par)
    return tr


@pytest.fixture(scope="module")
def runs():
    return {law: _grab(law) for law in ("backstepping", "pd")}


def test_arm_reaches_out(runs):
    for tr in runs.values():
        assert np.abs(tr["x"][-1, 13:15] - ARM_WP[-1]).max() < np.radians(0.1)


def test_backstepping_holds_position_and_attitude(runs):
    tr = runs["backstepping"]
    x = tr["x"]
    assert np.abs(x[:, 1]).max() < 0.01
    assert np.abs(roll_deg(x[:, X_Q : X_Q + 4])).max() < 0.5
    assert np.linalg.norm(x[-1, 0:3] - [0.0, 0.0, 1.0]) < 0.01


def test_pd_drifts_sideways(runs):
    tr = runs["pd"]
    t, x = tr["t"], tr["x"]
    moving = t >= 9.0
    assert np.abs(x[moving, 1]).max() > 0.05
    # the drift is the arm's doing: before the arm moves the PD is near (0, 0, 1) too (measured
    # 7.4 mm left from the climb, where the stowed arm's smaller torque already tilts it)
    before = np.abs(x[(t > 7.0) & (t < 9.0), 1]).max()
    assert before < 0.02
    assert np.abs(x[moving, 1]).max() > 5 * before


def test_backstepping_beats_pd_by_a_wide_margin(runs):
    y = {k: np.abs(tr["x"][tr["t"] >= 9.0, 1]).max() for k, tr in runs.items()}
    roll = {k: np.abs(roll_deg(tr["x"][tr["t"] >= 9.0, X_Q : X_Q + 4])).max() for k, tr in runs.items()}
    assert y["pd"] > 10 * y["backstepping"]
    assert roll["pd"] > 5 * roll["backstepping"]
