"""Controllers of one's own: a built-in law wrapped as a Python controller, passed through at the
attitude level, re-allocated at the rotor level, or written as a numba law gives the compiled run
bit for bit (alone and in the batch engine); the geometric SE(3) example grasps."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from aeromanip import Simulator, run_scenario
from aeromanip.control.controller import attitude_torque
from aeromanip.control.layout import C_USE_QUAT_FILTER, N_CPAR, N_CST, S_FTOT, S_QD, S_QD_RAW, S_THDD_REF
from aeromanip.model.full_plant import WS_FULL
from aeromanip.model.layout import MAX_JOINTS
from aeromanip.model.rotors import allocate
from aeromanip.sim import loop as S
from aeromanip.sim import user_control as U
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.batch import run_batch as run_builtin_batch
from aeromanip.sim.batch import stack
from aeromanip.simulator import Attitude, BuiltinAttitude, NumbaController, Thrusts

ROOT = Path(__file__).resolve().parent.parent


def _same(a, b) -> bool:
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def _assert_same_run(sim: Simulator, rs) -> None:
    assert sim.metrics == rs.metrics
    assert _same(sim._metrics, rs.trajectory.metrics)  # every accumulator, not only the named ones
    assert _same(sim._log, rs.trajectory.log)  # every column of every row


@pytest.mark.parametrize("vehicle,law", [(None, "backstepping"), (None, "pd"), ("quad-hook", "backstepping-ff")])
def test_builtin_law_wrapped_in_python_reproduces_the_compiled_run(vehicle, law):
    rs = run_scenario("grab", law, vehicle=vehicle, seed=4)
    sim = Simulator("grab", BuiltinAttitude(law), vehicle=vehicle, seed=4,
                    overrides=[f"control.controller={law}"])  # the log's q_d filter flag of that law
    sim.run()
    assert rs.metrics["grasped"] == (law != "pd")
    _assert_same_run(sim, rs)


class _PassThrough:
    """The position loop's q_d^o and f_tot handed back at the attitude level."""

    def update(self, t, measurement, reference):
        return Attitude(reference.q_d, reference.f_tot)


class _Reallocated:
    """The wrapped law's wrench allocated here (the compiled allocation called from Python) and
    sent as rotor thrusts."""

    def __init__(self):
        self.inner = BuiltinAttitude("backstepping")

    def reset(self, info):
        self.inner.reset(info)
        self.mpar = info.model
        self.f = np.zeros(info.n_rotors)
        self.tmp = np.zeros(2 * info.n_rotors)

    def update(self, t, measurement, reference):
        w = self.inner.update(t, measurement, reference)
        allocate(np.concatenate([w.force, w.torque]), self.mpar, self.f, self.tmp)
        return Thrusts(self.f.copy(), q_track=w.q_track)


@pytest.mark.parametrize("controller", [_PassThrough, _Reallocated])
def test_attitude_and_rotor_level_commands_reproduce_the_compiled_run(controller):
    rs = run_scenario("grab", "backstepping", seed=1)
    assert rs.metrics["saturated_fraction"] == 0.0  # rotor level books no allocation flags
    sim = Simulator("grab", controller())
    sim.reset(seed=1)
    sim.run()
    _assert_same_run(sim, rs)


def test_joint_torques_of_ones_own_replace_the_arm_law():
    class LimpArm(_PassThrough):
        def update(self, t, measurement, reference):
            return Attitude(reference.q_d, reference.f_tot, joint_torque=np.zeros(2))

    sim = Simulator("grab", LimpArm())
    sim.run()
    assert not sim.metrics["grasped"]  # the arm never reaches: gravity folds it
    assert np.all(sim.results["joint_torque"][1:] == 0.0)


# ---- a numba law: the backstepping law, as a user would write it against the flat arrays ----

CI_Q_D = U.CI_Q_D
CI_F_TOT = U.CI_F_TOT
CI_THDD = U.CI_THETA_DDOT


@numba.njit
def builtin_law(t, y, ci, mpar, upar, ust, cmd):
    """upar: the law's gains (cpar); ust: its controller state (N_CST), then scratch (WS_FULL)."""
    cst = ust[:N_CST]
    for i in range(4):
        cst[S_QD_RAW + i] = ci[CI_Q_D + i]
    cst[S_FTOT] = ci[CI_F_TOT]
    for j in range(MAX_JOINTS):
        cst[S_THDD_REF + j] = ci[CI_THDD + j]
    tau = attitude_torque(y, mpar, upar, cst, ust[N_CST:])
    cmd[U.CMD_LEVEL] = U.LEVEL_WRENCH
    cmd[U.CMD_FORCE] = 0.0
    cmd[U.CMD_FORCE + 1] = 0.0
    cmd[U.CMD_FORCE + 2] = ci[CI_F_TOT]
    for i in range(3):
        cmd[U.CMD_TORQUE + i] = tau[i]
    if upar[C_USE_QUAT_FILTER] != 0.0:
        for i in range(4):
            cmd[U.CMD_Q_TRACK + i] = cst[S_QD + i]


def _numba_controller(law_name="backstepping"):
    sc, cfg, _ = resolve_run("grab", None)
    cpar = assemble_run(cfg, sc, law_name).setup.cpar
    assert cpar.size == N_CPAR
    return NumbaController(builtin_law, cpar, N_CST + WS_FULL)


def test_numba_law_reproduces_the_compiled_run():
    rs = run_scenario("grab", "backstepping", seed=3)
    sim = Simulator("grab", _numba_controller(), seed=3)
    while not sim.done:
        sim.step(601)  # chunks that end between control instants
    _assert_same_run(sim, rs)


def test_numba_law_in_the_batch_engine_equals_the_compiled_batch():
    seeds = [0, 1, 2, 7]
    ref = run_builtin_batch("grab", "backstepping", seeds)
    sc, cfg, _ = resolve_run("grab", None)
    memo: dict = {}
    inputs = stack([assemble_run(cfg, sc, "backstepping", seed=s, memo=memo).batch_row() for s in seeds])
    c = _numba_controller()
    metrics, _ = U.run_batch(inputs, c.law, c.params, c.state_size)
    assert ref[:, S.M_GRASPED].sum() == len(seeds)
    assert _same(metrics, ref)


def test_geometric_example_grasps():
    """The example as a new user runs it (seed 0). Bound: the example's end-effector error over
    seeds 0-5 measured 0.03-0.17 cm (0.05 cm at seed 0); 0.5 cm is 3x the largest, and 6x below
    the 3 cm grasp tolerance."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "geometric_controller.py")], capture_output=True,
                         text=True, env=env, cwd=ROOT, timeout=900, check=True)
    metrics = json.loads(out.stdout.strip().splitlines()[-1])
    assert metrics["grasped"] and not metrics["diverged"]
    assert metrics["ee_error_m"] < 0.005
