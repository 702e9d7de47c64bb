"""Benchmark: the cold start, a command's first run in a fresh numba cache (compile included).

Each round runs the command in a fresh process with an empty cache folder (``NUMBA_CACHE_DIR``)
for every source tree given, interleaved (tree A, tree B, A, B, ...), so load drifts hit both
alike; then once more warm (same cache) for the first tree. Prints per tree the median wall
time, the median CPU time of the child (user + system: less sensitive to a loaded machine than
wall) and, where ``perf`` can count them, the median user-space instructions (independent of
load), plus the 1-minute load average at start and end.

    python bench/bench_coldstart.py [--rounds 3] [--cmd "run grab"] [--src A/src --src B/src] [--jobs 1 --jobs 2]
    python bench/bench_coldstart.py --breakdown [--top 25] [--src A/src]

``--breakdown``: one cold run per tree instead, printing where its compile time goes, per
compiled function (numba's ``numba:compile`` events): CPU seconds of its own ("self": type
inference, lowering, and LLVM's optimisation and code generation of its module, which holds
the callees it links in again) and with its callees compiled during it ("incl"), and whether
the first compile of it was asked from Python (a top-level compile, "top").

``--jobs N`` (repeatable) runs every tree once per value of ``AEROMANIP_COMPILE_JOBS`` (the
compile's processes, aeromanip._parallel_compile; 1: serial), interleaved with the rest.

``--src`` defaults to this checkout's ``src``; give a second one (e.g. an exported copy of
main's sources) for a before/after comparison. The run's metrics.json of every tree and round
are compared byte for byte (``metrics identical: True``) for the ``run`` command.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import resource
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

BREAKDOWN = r"""
import json, sys, tempfile, time
from numba.core import event as ev
stack, rows = [], {}
class L(ev.Listener):
    def on_start(self, e):
        f = e.data["dispatcher"].py_func
        stack.append([f"{f.__module__}.{f.__qualname__}", time.process_time(), 0.0, not stack])
    def on_end(self, e):
        name, t0, child, top = stack.pop()
        d = time.process_time() - t0
        r = rows.setdefault(name, [0.0, 0.0, 0, top])
        r[0] += d - child
        r[1] += d
        r[2] += 1
        if stack:
            stack[-1][2] += d
ev.register("numba:compile", L())
from aeromanip.cli.main import main
t = time.process_time()
main([*sys.argv[2:], "--out", sys.argv[1]])
print(json.dumps({"cpu": time.process_time() - t, "rows": rows}))
"""


def breakdown(src: str, cmd: list[str], top: int) -> None:
    """One cold run of ``aeromanip cmd`` with the compile events recorded; prints the table."""
    import json

    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "cache"), PYTHONPATH=src, MPLBACKEND="Agg")
        r = subprocess.run([sys.executable, "-c", BREAKDOWN, os.path.join(tmp, "out"), *cmd], env=env, check=True,
                           capture_output=True, text=True)
    res = json.loads(r.stdout.strip().splitlines()[-1])
    rows = sorted(res["rows"].items(), key=lambda kv: -kv[1][0])
    print(f"{src}: {res['cpu']:.1f} s CPU in the command (imports excluded), "
          f"{sum(v[0] for v in res['rows'].values()):.1f} s of it compiling; load {os.getloadavg()[0]:.2f}")
    for name, (self_s, incl, n, is_top) in rows[:top]:
        print(f"  {self_s:6.2f} self {incl:6.2f} incl  x{n}{'  top' if is_top else ''}  {name}")


def _perf_available() -> bool:
    if shutil.which("perf") is None:
        return False
    r = subprocess.run(["perf", "stat", "-x,", "-e", "instructions:u", "true"], capture_output=True, text=True)
    return r.returncode == 0 and "instructions" in r.stderr and "not supported" not in r.stderr


def one_run(src: str, cmd: list[str], cache: str, out: str, perf: bool,
            jobs: int | None = None) -> tuple[float, float, float | None]:
    """(wall s, child CPU s, user instructions or None) of one run of ``aeromanip cmd``; CPU
    includes the compile's helper processes. ``jobs``: ``AEROMANIP_COMPILE_JOBS`` for it."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=src, MPLBACKEND="Agg")
    if jobs is not None:
        env["AEROMANIP_COMPILE_JOBS"] = str(jobs)
    argv = [sys.executable, "-m", "aeromanip", *cmd, "--out", out]
    stat = os.path.join(cache, "perf.txt")
    if perf:
        argv = ["perf", "stat", "-x,", "-e", "instructions:u", "-o", stat, *argv]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(argv, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    instr = None
    if perf:
        for line in Path(stat).read_text().splitlines():
            parts = line.split(",")
            if len(parts) > 2 and parts[2].startswith("instructions"):
                instr = float(parts[0])
    return wall, cpu, instr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cmd", default="run grab", help="aeromanip command and arguments (without --out)")
    ap.add_argument("--src", action="append", help="a source tree (PYTHONPATH) to time; repeatable")
    ap.add_argument("--breakdown", action="store_true", help="where the compile time goes, per function")
    ap.add_argument("--top", type=int, default=25, help="rows of --breakdown")
    ap.add_argument("--jobs", type=int, action="append",
                    help="AEROMANIP_COMPILE_JOBS for each tree (repeatable: every tree runs once per value, "
                         "interleaved; unset by default: every CPU)")
    args = ap.parse_args()
    srcs = args.src or [str(ROOT / "src")]
    variants = [(src, jobs) for src in srcs for jobs in (args.jobs or [None])]

    def label(v: tuple[str, int | None]) -> str:
        return v[0] if v[1] is None else f"{v[0]} [jobs={v[1]}]"

    cmd = shlex.split(args.cmd)
    if args.breakdown:
        for src in srcs:
            breakdown(src, cmd, args.top)
        return
    perf = _perf_available()
    print(f"load at start: {os.getloadavg()[0]:.2f}; command: aeromanip {args.cmd}; perf counting: {perf}")
    results: dict[str, list[tuple[float, float, float | None]]] = {label(v): [] for v in variants}
    outs: list[Path] = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for i, (src, jobs) in enumerate(variants):
                cache = tempfile.mkdtemp(dir=tmp)
                out = os.path.join(tmp, f"out-{i}-{r}")
                res = one_run(src, cmd, cache, out, perf, jobs)
                results[label((src, jobs))].append(res)
                outs.append(Path(out))
                ins = f", {res[2] / 1e9:.1f} G instructions" if res[2] else ""
                print(f"round {r} {label((src, jobs))}: cold {res[0]:.1f} s wall, {res[1]:.1f} s CPU{ins}", flush=True)
                if r == 0 and i == 0:
                    warm = one_run(src, cmd, cache, out + "-warm", False, jobs)
                    print(f"round {r} {label((src, jobs))}: warm {warm[0]:.1f} s wall, {warm[1]:.1f} s CPU",
                          flush=True)
        if cmd[0] == "run":
            same = all(filecmp.cmp(outs[0] / "metrics.json", o / "metrics.json", shallow=False) for o in outs)
            print(f"metrics identical: {same}")
    print(f"load at end: {os.getloadavg()[0]:.2f}")
    for src, rs in results.items():
        ins = [x[2] for x in rs if x[2]]
        tail = f", {statistics.median(ins) / 1e9:.1f} G instructions" if ins else ""
        print(f"median of {len(rs)} {src}: cold {statistics.median(x[0] for x in rs):.1f} s wall, "
              f"{statistics.median(x[1] for x in rs):.1f} s CPU{tail}")


if __name__ == "__main__":
    main()
