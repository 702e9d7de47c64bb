"""Benchmark: a batch of grab runs (20 s, 1 kHz, backstepping, noise on, metrics only) in one
compiled batch, on the scalar engine (one run per core at a time) and on the lane engine (groups of
``sim.lanes.LANES`` runs in lockstep, the plant's RK4 vectorised across them), side by side:
rounds interleaved (scalar, lanes, scalar, ...), on 1 thread and on all threads; medians, the load
average before and after, and whether both engines gave the same metrics bit for bit.

    python bench/bench_batch.py [--runs 1000] [--repeats 3] [--seconds 20]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numba
import numpy as np

from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.batch import run_inputs, stack
from aeromanip.sim.loop import SV_DT, SV_N_STEPS


def grab_inputs(n_runs: int, seconds: float):
    sc, cfg, _ = resolve_run("grab", None, None, ())
    memo: dict = {}
    rows = [assemble_run(cfg, sc, "backstepping", seed=s, memo=memo).batch_row() for s in range(n_runs)]
    inp = stack(rows)
    if seconds != sc.duration:
        inp.SV[:, SV_N_STEPS] = int(round(seconds / inp.SV[0, SV_DT]))
    return inp


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0, help="flight time per run (the grab is 20 s)")
    args = ap.parse_args()
    warm = grab_inputs(8, 0.1)
    for engine in ("scalar", "lanes"):  # compile / load the cache
        run_inputs(warm, engine=engine)
    inp = grab_inputs(args.runs, args.seconds)
    steps = args.runs * int(inp.SV[0, SV_N_STEPS])
    print(f"load average before: {os.getloadavg()}")
    for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
        numba.set_num_threads(threads)
        ts: dict[str, list[float]] = {"scalar": [], "lanes": []}
        out = {}
        for _ in range(args.repeats):
            for engine in ts:
                t = time.perf_counter()
                out[engine], _ = run_inputs(inp, engine=engine)
                ts[engine].append(time.perf_counter() - t)
        same = np.array_equal(out["scalar"], out["lanes"], equal_nan=True)
        rates = {e: steps / statistics.median(v) / 1e6 for e, v in ts.items()}
        for e, v in ts.items():
            print(f"{args.runs} x {args.seconds:g} s grab, {e:6s} engine, {threads} thread(s): median "
                  f"{statistics.median(v):.2f} s of {[round(x, 2) for x in v]}, {rates[e]:.2f} M env-steps/s")
        print(f"  lanes / scalar: {rates['lanes'] / rates['scalar']:.2f}x; metrics bit-identical: {same}; "
              f"load average now {os.getloadavg()}")


if __name__ == "__main__":
    main()
