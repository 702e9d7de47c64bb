"""Benchmark: a batch of grab runs (20 s, 1 kHz, backstepping, noise on, metrics only) in one
compiled prange batch, on 1 thread and on all threads (issue 6's engine).

    python bench/bench_batch.py [--runs 1000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba

from aeromanip.sim.batch import run_batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    run_batch("grab", "backstepping", [0, 1])  # compile / load the cache
    steps = args.runs * 20_000
    for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
        numba.set_num_threads(threads)
        ts = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            run_batch("grab", "backstepping", list(range(args.runs)))
            ts.append(time.perf_counter() - t)
        med = statistics.median(ts)
        rate = steps / med / 1e6
        print(f"{args.runs} grab runs on {threads} thread(s): median {med:.2f} s, {rate:.2f} M env-steps/s")


if __name__ == "__main__":
    main()
