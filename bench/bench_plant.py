"""Benchmark: RK4 steps of the compiled plants (paper plant: foundation issue; full plant: issue 5).

Prints the median wall time per RK4 step over repeated 20,000-step runs after warm-up (the plant
alone: constant inputs, arm moving under constant joint torques, rotor lag on), and the time of
the first call in a fresh process with an empty numba cache (compile) and with a warm cache.

    python bench/bench_plant.py [--repeats 15] [--steps 20000] [--vehicle NAME] [--no-compile]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

FIRST_CALL = """
import time
t0 = time.perf_counter()
import numpy as np
from aeromanip.config.loader import load_config
from aeromanip.model import layout as L
from aeromanip.model.params import build_params, initial_state
from aeromanip.model.paper_plant import N_DIST
from aeromanip.sim.plants import PLANT_PAPER
from aeromanip.sim.integrator import make_rk4_buffer, rollout_constant
cfg = load_config()
par = build_params(cfg)
x = initial_state(cfg, par)
f = x.size - int(par[L.P_N_ROT])  # the rotor thrusts close the state
rollout_constant(PLANT_PAPER, x, x[f:].copy(), np.zeros(2), np.zeros(N_DIST), par, 1e-3, 10,
                 make_rk4_buffer(x.size))
print(time.perf_counter() - t0)
"""


def first_call_seconds(cache_dir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--vehicle", default="paper", help="a shipped vehicle (default: the paper's)")
    ap.add_argument("--no-compile", action="store_true", help="skip the cold and warm first-call timings")
    args = ap.parse_args()

    if not args.no_compile:
        with tempfile.TemporaryDirectory() as cache:
            cold = first_call_seconds(cache)
            warm = statistics.median(first_call_seconds(cache) for _ in range(5))

    from aeromanip.model import layout as L
    from aeromanip.model.paper_plant import N_DIST
    from aeromanip.model.params import build_params, initial_state
    from aeromanip.sim.integrator import make_rk4_buffer, rollout_constant
    from aeromanip.vehicle.catalog import load_vehicle_config

    cfg = load_vehicle_config(args.vehicle)
    par = build_params(cfg)
    x0 = initial_state(cfg, par)
    nj, nr = L.n_joints(par), int(par[L.P_N_ROT])
    x0[L.X_W : L.X_W + 3] = [0.05, -0.03, 0.02]  # slow tumble so no branch is trivially constant
    f_cmd = x0[L.x_rotor(nj) : L.x_rotor(nj) + nr].copy() * 1.01
    # the paper arm accelerating under constant torques (J(theta) and J_dot change every step); a
    # longer chain swings freely under gravity instead (constant torques spin it up to overflow)
    tau_j = np.array([0.3, -0.2]) if nj == 2 else np.zeros(nj)
    dist = np.zeros(N_DIST)
    kbuf = make_rk4_buffer(x0.size)
    dt = 1e-3
    from aeromanip.sim.plants import PLANTS

    for name, plant in PLANTS.items():
        rollout_constant(plant, x0.copy(), f_cmd, tau_j, dist, par, dt, 100, kbuf)  # warm-up
        times = []
        for _ in range(args.repeats):
            x = x0.copy()
            t = time.perf_counter()
            rollout_constant(plant, x, f_cmd, tau_j, dist, par, dt, args.steps, kbuf)
            times.append(time.perf_counter() - t)
            assert np.all(np.isfinite(x))
        med = statistics.median(times)
        print(f"{name} plant RK4, vehicle {args.vehicle} ({nj} joints, {nr} rotors): "
              f"{args.steps} steps x {args.repeats} runs")
        print(f"  median {med / args.steps * 1e6:.3f} us/step  (min {min(times) / args.steps * 1e6:.3f}, "
              f"max {max(times) / args.steps * 1e6:.3f}); {med * 1e3:.2f} ms per {args.steps} steps")
    if not args.no_compile:
        print(f"  first call, empty cache (compile): {cold:.2f} s")
        print(f"  first call, warm cache (median of 5): {warm:.2f} s  (includes Python start-up and imports)")


if __name__ == "__main__":
    main()
