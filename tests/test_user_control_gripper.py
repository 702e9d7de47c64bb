"""A controller of one's own sees the gripper's report and backstepping-adaptive's load estimate
(control/protocol.py CONTROL_INPUT ``gripper``, ``load_mass_estimate``), and with the adaptive
arm law under it the run is the compiled backstepping-adaptive run bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip import Simulator, run_scenario
from aeromanip.simulator import BuiltinAttitude

HIDDEN = ["load.mass=0.3", "control.knows_load=false"]


class _Recorder(BuiltinAttitude):
    """The built-in attitude law, recording what the reference reports at each instant."""

    def reset(self, info):
        super().reset(info)
        self.seen: list[tuple[float, bool, float]] = []

    def update(self, t, measurement, reference):
        self.seen.append((t, reference.gripper, reference.load_mass_estimate))
        return super().update(t, measurement, reference)


@pytest.mark.parametrize("law", ["backstepping-adaptive", "backstepping"])
def test_a_python_controller_sees_the_gripper_and_the_load_estimate(law):
    over = HIDDEN + [f"control.controller={law}"]
    rec = _Recorder(law)
    sim = Simulator("grab", rec, overrides=over, seed=3)
    sim.run()
    t = np.array([s[0] for s in rec.seen])
    grip = np.array([s[1] for s in rec.seen])
    est = np.array([s[2] for s in rec.seen])
    assert sim.metrics["grasped"]
    tg = sim.metrics["grasp_time_s"]
    # closed from the first attitude instant at or after the grasp, never before, never reopened
    assert not grip[t < tg].any() and grip[t >= tg].all()
    assert t[grip][0] - tg < sim.period + 1e-12
    if law == "backstepping":
        assert np.all(np.isnan(est))
        return
    assert np.all(est[~grip] == 0.0)
    assert est[t >= tg + 3.0] == pytest.approx(0.3, rel=0.05)
    # the adaptive arm law ran under the Python attitude law: the same run as the compiled one
    rs = run_scenario("grab", law, overrides=over, seed=3)
    assert sim.metrics == rs.metrics
    np.testing.assert_array_equal(sim.results["load_mass_estimate"], rs.trajectory["load_mass_estimate"])
