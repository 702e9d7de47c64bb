"""Benchmark: a Monte Carlo campaign of the 20 s grab (backstepping, 1 kHz RK4, sensor noise on,
metrics only), end to end through the campaign machinery (spec, draws, per-run setup, compiled
batch, chunk files written atomically), as issue 6 asks:

* the local executor on 1 thread and on all threads (the 1 -> N core scaling);
* Dask LocalCluster with one single-threaded worker process per core, with and without its
  start-up (the overhead against local);
* env-steps/s against the 5e4 env-steps/s that the issue quotes for RotorPy's batched torch
  simulator (a bare quadrotor; we did not rerun RotorPy here);
* a campaign with the example's 11 uncertain fields, where every run builds its own plant and
  controller (the per-run setup cost).

    python bench/bench_campaign.py [--runs 1000] [--repeats 3] [--chunk 100] [--no-dask]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numba

from aeromanip.campaign.executors import execute
from aeromanip.campaign.spec import load_spec, spec_from_document
from aeromanip.campaign.store import create

ROTORPY_STEPS_PER_S = 5e4
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "campaigns" / "grab-robustness.toml"


def seeds_only(runs: int, chunk: int):
    doc = {"name": "bench", "scenario": "grab", "controllers": ["backstepping"], "runs": runs, "seed": 1,
           "chunk_size": chunk, "output": {"format": "csv"}}
    return spec_from_document(doc)


def timed(spec, executor: str, workers: int | None = None, scheduler: str | None = None) -> float:
    with tempfile.TemporaryDirectory() as d:
        camp = create(Path(d) / "c", spec)
        t = time.perf_counter()
        execute(camp, executor, scheduler, workers)
        wall = time.perf_counter() - t
        assert camp.complete
    return wall


def report(label: str, walls: list[float], runs: int, steps_per_run: int) -> float:
    med = statistics.median(walls)
    rate = runs * steps_per_run / med
    print(f"{label}: median {med:.2f} s (min {min(walls):.2f}, n={len(walls)}), {rate / 1e6:.2f} M env-steps/s, "
          f"{rate / ROTORPY_STEPS_PER_S:.0f}x RotorPy's 5e4")
    return med


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    steps = 20_000
    spec = seeds_only(args.runs, args.chunk)
    timed(seeds_only(4, 2), "local")  # compile / load the cache
    cores = numba.config.NUMBA_NUM_THREADS
    print(f"{args.runs} grab runs x 20 s at 1 kHz ({args.runs * steps:.1e} env-steps), chunks of {args.chunk}, "
          f"metrics only, {cores} cores")
    meds = {}
    for threads in sorted({1, cores}):
        numba.set_num_threads(threads)
        meds[threads] = report(f"  local, {threads} thread(s)", [timed(spec, "local") for _ in range(args.repeats)],
                               args.runs, steps)
    numba.set_num_threads(cores)
    if cores > 1:
        print(f"  scaling 1 -> {cores} threads: {meds[1] / meds[cores]:.2f}x")
    if not args.no_dask:
        from distributed import Client, LocalCluster

        t = time.perf_counter()
        cluster = LocalCluster(n_workers=cores, threads_per_worker=1, processes=True, dashboard_address=None)
        Client(cluster).close()
        startup = time.perf_counter() - t
        cluster.close()
        walls = [timed(spec, "dask", workers=cores, scheduler="local") for _ in range(args.repeats)]
        med = report(f"  dask LocalCluster, {cores} workers (start-up included)", walls, args.runs, steps)
        print(f"  dask cluster start-up alone: {startup:.2f} s; dask / local: {med / meds[cores]:.2f}x")
    ex = load_spec(EXAMPLE)
    import dataclasses

    ex = dataclasses.replace(ex, runs=min(args.runs, ex.runs), controllers=("backstepping",), chunk_size=args.chunk)
    walls = [timed(ex, "local") for _ in range(args.repeats)]
    report(f"  example campaign ({len(ex.varies)} uncertain fields, {ex.runs} runs, local)", walls, ex.runs, steps)


if __name__ == "__main__":
    main()
