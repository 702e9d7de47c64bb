"""aeromanip.Simulator: stepping a run from Python gives run_scenario's run bit for bit (metrics and
every channel of timeseries.h5), reset(seed) reproduces, divergence is a status, bad arguments
are one-line errors naming the argument."""

from __future__ import annotations

import numpy as np
import pytest

import aeromanip
from aeromanip import Simulator, run_scenario
from aeromanip.errors import ConfigError, SimulatorError
from aeromanip.io.results import load_timeseries, write_run
from aeromanip.model.layout import STATE
from aeromanip.sim import loop as S
from aeromanip.simulator import Thrusts


def _same(a, b) -> bool:
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


@pytest.mark.parametrize("vehicle,plant", [(None, "paper"), ("quad-hook", "paper"), (None, "full")])
def test_stepping_reproduces_run_scenario_and_its_files(vehicle, plant, tmp_path):
    rs = run_scenario("grab", "backstepping", vehicle=vehicle, plant=plant, seed=2)
    sim = Simulator("grab", "backstepping", vehicle=vehicle, plant=plant, seed=2)
    sizes = [None, 7, 1, 333]  # one period, odd chunks that end between control instants
    i = 0
    while not sim.done:
        sim.step(sizes[i % len(sizes)])
        i += 1
    assert sim.metrics["grasped"]  # a run worth comparing
    assert sim.metrics == rs.metrics
    files = load_timeseries(write_run(rs, tmp_path / "run"))
    files.pop("attrs")
    res = sim.results
    assert set(res) == set(files)  # the same channels, the same names as timeseries.h5
    for name, data in files.items():
        assert _same(res[name], data), name
    assert res.units["position"] == "m" and res.units["rotor_command"] == "N"
    assert sim.t == pytest.approx(rs.scenario.duration) and not sim.status.diverged


def test_run_equals_step_and_results_grow_with_the_run():
    sim = Simulator("hover", "pd", seed=1)
    sim.step(250)  # 0.25 s: rows at steps 0, 10, ..., 240
    assert sim.k == 250 and sim.t == pytest.approx(0.25)
    assert sim.results["time"].shape == (25,)
    m = sim.run()
    rs = run_scenario("hover", "pd", seed=1)
    assert m == rs.metrics
    assert _same(sim.results["rotor_command"], rs.trajectory["f_cmd"])


def test_named_state_views_follow_the_layout():
    sim = Simulator("grab", "backstepping", vehicle="quad-hook")
    sim.step(500)
    x = sim._x  # the simulator's own state vector
    sl = STATE.slices(n_joints=1, n_rotors=4)
    st = sim.state
    assert _same(st.position, x[sl["p"]]) and _same(st.velocity, x[sl["v"]])
    assert _same(st.quaternion, x[sl["q"]]) and _same(st.omega, x[sl["omega"]])
    assert _same(st.theta, x[sl["theta"]]) and _same(st.theta_dot, x[sl["theta_dot"]])
    assert _same(st.rotor_thrust, x[sl["rotor_thrust"]]) and st.rotor_thrust.shape == (4,)
    assert st.units["position"] == "m" and st.units["omega"] == "rad/s" and st.units["rotor_thrust"] == "N"
    with pytest.raises(ValueError):
        st.position[0] = 1.0  # read-only: the run's state is not the user's to change
    y = sim.measurement
    assert 0 < np.linalg.norm(y.position - st.position) < 0.05  # noise on, centimetre-sized


def test_reset_with_a_seed_reproduces_the_run():
    sim = Simulator("grab", "backstepping")
    sim.reset(seed=5)
    m5 = sim.run()
    log5 = sim.results["position"]
    sim.reset(seed=6)
    m6 = sim.run()
    sim.reset(seed=5)
    assert sim.k == 0 and not sim.done
    assert sim.run() == m5 and _same(sim.results["position"], log5)
    assert m6 != m5  # the seed reaches the noise
    assert m5 == run_scenario("grab", "backstepping", seed=5).metrics


def test_divergence_is_a_status_with_its_step_and_cause():
    rs = run_scenario("hover", "backstepping", overrides=["simulation.box=0.5"])
    sim = Simulator("hover", "backstepping", overrides=["simulation.box=0.5"])
    sim.run()
    st = sim.status
    assert st.diverged and st.reason == S.STATUS_TEXT[S.STATUS_BOX]
    assert st.time == pytest.approx(rs.metrics["diverged_at_s"]) and st.step == round(st.time / sim.dt)
    assert sim.done and sim.k == st.step and sim.metrics == rs.metrics
    assert _same(sim.results["position"], rs.trajectory.view("x").p)
    with pytest.raises(SimulatorError, match="reset"):
        sim.step()


class _Flip:
    """Full thrust on one side: the vehicle flips (tilt beyond the limit)."""

    def update(self, t, measurement, reference):
        return Thrusts(np.array([8.0, 8.0, 8.0, 0.0, 0.0, 0.0]))


def test_a_python_controller_that_flips_the_vehicle_diverges_on_tilt():
    sim = Simulator("hover", _Flip())
    sim.run()
    st = sim.status
    assert st.diverged and st.reason == S.STATUS_TEXT[S.STATUS_TILT]
    assert 0 < st.time < 1.0 and sim.metrics["diverged_reason"] == st.reason


def _one_line(exc) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"controller": "lqr"}, "controller 'lqr'"),
        ({"controller": object()}, "controller: a object has no update"),
        ({"plant": "mujoco"}, "plant 'mujoco'"),
        ({"plant": "rk45"}, "plant 'rk45'"),
        ({"seed": -1}, "seed = -1"),
        ({"seed": "3"}, "seed = '3'"),
        ({"vehicle": "zeppelin"}, "zeppelin"),
        ({"overrides": "wind.gust_sigma=1"}, "overrides"),
        ({"overrides": ["rotors.thrust_max=2"]}, "rotors.thrust_max"),
    ],
)
def test_bad_arguments_are_one_line_errors_naming_the_argument(kwargs, needle):
    with pytest.raises(ConfigError) as exc:
        Simulator(kwargs.pop("scenario", "hover"), **kwargs)
    assert needle in _one_line(exc)


def test_bad_step_counts_and_commands_are_one_line_errors():
    sim = Simulator("hover", "backstepping")
    for bad in (0, -2, 1.5, True, "3"):
        with pytest.raises(ConfigError) as exc:
            sim.step(bad)
        assert "n_steps" in _one_line(exc)
    assert sim.k == 0  # nothing ran

    class Short:
        def update(self, t, measurement, reference):
            return Thrusts([1.0, 2.0])

    class Wrong:
        def update(self, t, measurement, reference):
            return [1.0] * 6

    with pytest.raises(SimulatorError) as exc:
        Simulator("hover", Short()).step()
    assert "Thrusts.thrust: shape (2,), expected (6,)" in _one_line(exc)
    with pytest.raises(SimulatorError) as exc:
        Simulator("hover", Wrong()).step()
    assert "returned a list" in _one_line(exc)


def test_simulator_is_exported_and_run_scenario_takes_a_config():
    assert aeromanip.Simulator is Simulator
    cfg = aeromanip.load_config()
    assert run_scenario("hover", "pd", config=cfg).metrics == run_scenario("hover", "pd").metrics
    assert Simulator("hover", "pd", config=cfg).run() == run_scenario("hover", "pd").metrics
