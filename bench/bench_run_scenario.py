"""Benchmark: one warm ``run_scenario`` (a 20 s grab by default), its Python setup and its loop.

Every source tree given runs in its own process (``PYTHONPATH``), with a numba cache folder of
its own that the first, untimed call fills (``--cache``: where those folders live; give the
same one again to keep the compiled cores between invocations). Processes of the trees are
interleaved, ``--procs`` of each, so load drifts hit both alike. In each process, after two
untimed calls, ``--repeats`` timed calls of

* once, first in the process, ``resolve_run`` and ``assemble_run`` (``first_setup``: before
  anything is kept; with it the loading of any compiled function they call),
* ``run_scenario`` (the whole call: configuration, plan, arrays, compiled loop, results),
* its parts one after the other: ``resolve_run`` (configuration), ``assemble_run`` (plan and
  arrays), the compiled loop alone (``simulate_settings``), ``metrics_dict`` (results);

prints the median of each per process, then per tree the median of the process medians, and
the 1-minute load average at start and end.

    python bench/bench_run_scenario.py [--scenario grab] [--repeats 30] [--procs 3]
                                       [--src A/src --src B/src] [--cache DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, statistics, sys, time
from aeromanip.analysis.metrics import metrics_dict
from aeromanip.runner import run_scenario
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.run import simulate_settings

scenario, repeats = sys.argv[1], int(sys.argv[2])
t0 = time.perf_counter()  # the process's first setup: nothing kept yet (compiled helpers loaded)
sc, cfg, _ = resolve_run(scenario)
assemble_run(cfg, sc, cfg.control.controller, seed=cfg.simulation.seed)
first_setup = time.perf_counter() - t0
run_scenario(scenario)  # compile or load the core, fill the caches
run_scenario(scenario)
parts = {k: [] for k in ("run_scenario", "resolve", "assemble", "loop", "results")}
for _ in range(repeats):
    t0 = time.perf_counter()
    run_scenario(scenario)
    t1 = time.perf_counter()
    sc, cfg, _ = resolve_run(scenario)
    t2 = time.perf_counter()
    ri = assemble_run(cfg, sc, cfg.control.controller, seed=cfg.simulation.seed)
    t3 = time.perf_counter()
    pl = ri.plan
    tr = simulate_settings(ri.setup, ri.sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)
    t4 = time.perf_counter()
    metrics_dict(tr.metrics, cfg.simulation.dt)
    t5 = time.perf_counter()
    for k, d in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
        parts[k].append(d)
print(json.dumps({**{k: statistics.median(v) for k, v in parts.items()}, "first_setup": first_setup}))
"""


def one_process(src: str, cache: str, scenario: str, repeats: int) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=cache, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-c", CHILD, scenario, str(repeats)], env=env, check=True,
                       capture_output=True, text=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def _fmt(m: dict[str, float]) -> str:
    return "  ".join(f"{k} {v * 1e3:.2f}" for k, v in m.items()) + " ms"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="grab")
    ap.add_argument("--repeats", type=int, default=30, help="timed calls per process")
    ap.add_argument("--procs", type=int, default=3, help="processes per tree")
    ap.add_argument("--src", action="append", help="a source tree (PYTHONPATH) to time; repeatable")
    ap.add_argument("--cache", help="folder for the trees' numba caches (default: a temporary one)")
    args = ap.parse_args()
    srcs = args.src or [str(ROOT / "src")]
    print(f"load at start: {os.getloadavg()[0]:.2f}; scenario {args.scenario}; {args.repeats} calls x "
          f"{args.procs} processes per tree", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.cache or tmp)
        res: dict[str, list[dict[str, float]]] = {s: [] for s in srcs}
        for p in range(args.procs):
            for i, src in enumerate(srcs):
                m = one_process(src, str(base / f"tree{i}"), args.scenario, args.repeats)
                res[src].append(m)
                print(f"process {p} {src}: {_fmt(m)}", flush=True)
    print(f"load at end: {os.getloadavg()[0]:.2f}")
    for src, ms in res.items():
        med = {k: statistics.median(m[k] for m in ms) for k in ms[0]}
        print(f"median of {len(ms)} processes {src}: {_fmt(med)}")


if __name__ == "__main__":
    main()
