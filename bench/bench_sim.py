"""Benchmark: the 20 s grab scenario (backstepping, 1 kHz RK4, 100 Hz log) and reproduce.

Prints the median simulation wall time of repeated warm runs (the compiled loop only, and
run_scenario end to end), and the time of ``aeromanip reproduce`` in a fresh process with an
empty numba cache (cold start: compile included) and with a warm cache.

    python bench/bench_sim.py [--repeats 15] [--no-reproduce]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time


def timed_reproduce(cache_dir: str, out: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, MPLBACKEND="Agg")
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "aeromanip", "reproduce", "--out", out], env=env, check=True,
                   capture_output=True)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--no-reproduce", action="store_true")
    args = ap.parse_args()

    from aeromanip.runner import resolve, run_scenario
    from aeromanip.scenarios.loader import plan
    from aeromanip.sim.run import closed_loop, settings_vector, simulate_settings

    run_scenario("grab", "backstepping")  # compile / load cache
    sc, cfg = resolve("grab")
    pl = plan(sc, cfg)
    setup = closed_loop(cfg, "backstepping")
    sv = settings_vector(cfg, sc.duration, with_noise=True, with_wind=True, obj=pl.object_position,
                         grasp_tolerance=sc.object.grasp_tolerance, reach_end=pl.reach_end,
                         grasp_window=sc.object.grasp_window)
    loop_times, e2e_times = [], []
    for _ in range(args.repeats):
        t = time.perf_counter()
        simulate_settings(setup, sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)
        loop_times.append(time.perf_counter() - t)
        t = time.perf_counter()
        run_scenario("grab", "backstepping")
        e2e_times.append(time.perf_counter() - t)
    n_steps = int(sc.duration / cfg.simulation.dt)
    med = statistics.median(loop_times)
    print(f"grab, backstepping, {sc.duration:g} s at 1 kHz ({n_steps} RK4 steps), 100 Hz log, noise on:")
    print(f"  compiled loop: median {med * 1e3:.2f} ms (min {min(loop_times) * 1e3:.2f}), "
          f"{sc.duration / med:.0f}x real time, {n_steps / med / 1e6:.2f} M steps/s")
    print(f"  run_scenario end to end (config, plan, run, metrics): median {statistics.median(e2e_times) * 1e3:.2f} ms")
    if not args.no_reproduce:
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
            cold = timed_reproduce(cache, os.path.join(out, "cold"))
            warm = statistics.median(timed_reproduce(cache, os.path.join(out, f"warm{i}")) for i in range(3))
        print(f"  aeromanip reproduce: cold (empty numba cache) {cold:.1f} s, warm (median of 3) {warm:.1f} s")


if __name__ == "__main__":
    main()
