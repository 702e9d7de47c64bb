"""Benchmark: physics steps per second of ``Simulator.step`` (one attitude period per call, the
20 s grab at 1 kHz, noise on, log on) with

* the built-in backstepping law (the compiled loop, stepped from Python period by period);
* the same law wrapped as a Python controller (``BuiltinAttitude``: the compiled law called
  from Python at 500 Hz);
* Lee's geometric SE(3) law of examples/geometric_controller.py (numpy at 500 Hz);
* the backstepping law as a user's numba law (``NumbaController``), stepped period by period
  and in one ``run()`` call;

and ``run_scenario`` (one compiled call) for reference. Medians of ``--repeats`` runs after a
warm-up run (compilation excluded).

    PYTHONPATH=src python bench/bench_stepping.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from pathlib import Path

import numba

from aeromanip import Simulator, run_scenario
from aeromanip.control.controller import attitude_torque
from aeromanip.control.layout import C_USE_QUAT_FILTER, N_CST, S_FTOT, S_QD, S_QD_RAW, S_THDD_REF
from aeromanip.model.full_plant import WS_FULL
from aeromanip.model.layout import MAX_JOINTS
from aeromanip.sim import user_control as U
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.simulator import BuiltinAttitude, NumbaController

ROOT = Path(__file__).resolve().parent.parent


def _example():
    spec = importlib.util.spec_from_file_location("geometric_controller", ROOT / "examples" / "geometric_controller.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


@numba.njit
def backstepping_law(t, y, ci, mpar, upar, ust, cmd):
    cst = ust[:N_CST]
    for i in range(4):
        cst[S_QD_RAW + i] = ci[U.CI_Q_D + i]
    cst[S_FTOT] = ci[U.CI_F_TOT]
    for j in range(MAX_JOINTS):
        cst[S_THDD_REF + j] = ci[U.CI_THETA_DDOT + j]
    tau = attitude_torque(y, mpar, upar, cst, ust[N_CST:])
    cmd[U.CMD_LEVEL] = U.LEVEL_WRENCH
    cmd[U.CMD_FORCE + 2] = ci[U.CI_F_TOT]
    for i in range(3):
        cmd[U.CMD_TORQUE + i] = tau[i]
    if upar[C_USE_QUAT_FILTER] != 0.0:
        for i in range(4):
            cmd[U.CMD_Q_TRACK + i] = cst[S_QD + i]


def timed(make, how: str, repeats: int) -> tuple[float, int]:
    """Median wall time of a whole run and its physics steps (a warm-up run first)."""
    sim = make()
    ts = []
    for r in range(repeats + 1):
        sim.reset(seed=r)
        t0 = time.perf_counter()
        if how == "step":
            while not sim.done:
                sim.step()
        else:
            sim.run()
        if r:
            ts.append(time.perf_counter() - t0)
    return statistics.median(ts), sim.n_steps + 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    sc, cfg, _ = resolve_run("grab", None)
    cpar = assemble_run(cfg, sc, "backstepping").setup.cpar
    geo = _example()
    cases = [
        ("built-in backstepping, step()", lambda: Simulator("grab", "backstepping"), "step"),
        ("Python: BuiltinAttitude('backstepping'), step()", lambda: Simulator("grab", BuiltinAttitude()), "step"),
        ("Python: geometric SE(3) example, step()", lambda: Simulator("grab", geo.GeometricAttitude()), "step"),
        ("numba law (backstepping), step()",
         lambda: Simulator("grab", NumbaController(backstepping_law, cpar, N_CST + WS_FULL)), "step"),
        ("numba law (backstepping), run()",
         lambda: Simulator("grab", NumbaController(backstepping_law, cpar, N_CST + WS_FULL)), "run"),
        ("built-in backstepping, run()", lambda: Simulator("grab", "backstepping"), "run"),
    ]
    print(f"grab, 20 s at 1 kHz, attitude period 2 ms; medians of {args.repeats} runs")
    print("| loop | median run [s] | physics steps/s | controller calls/s |")
    print("|---|---|---|---|")
    for name, make, how in cases:
        med, steps = timed(make, how, args.repeats)
        print(f"| {name} | {med:.3f} | {steps / med / 1e3:.0f} k | {steps / 2 / med / 1e3:.1f} k |")
    run_scenario("grab", "backstepping")
    ts = []
    for r in range(args.repeats):
        t0 = time.perf_counter()
        run_scenario("grab", "backstepping", seed=r)
        ts.append(time.perf_counter() - t0)
    med = statistics.median(ts)
    print(f"| run_scenario (one compiled call, with setup) | {med:.3f} | {20001 / med / 1e3:.0f} k | - |")


if __name__ == "__main__":
    main()
