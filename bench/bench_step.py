"""Benchmark: the paper vehicle's RK4 step and 20 s grab, this tree against another (e.g. 5be66cf).

Each measurement runs in a child process with ``PYTHONPATH=TREE/src`` (two versions of the
package cannot share a process), the trees' rounds interleaved so both see the same machine
load. Two kinds of numbers:

* wall clock: median over ``--rounds`` rounds (each the median of ``--repeats`` runs in one child)
  of the paper plant's and the full plant's RK4 step (20,000 steps, constant inputs, the arm
  accelerating under constant joint torques, a slow tumble, rotor lag on: as bench_plant.py) and
  of the 20 s grab's compiled loop (backstepping, 1 kHz, 100 Hz log, noise and wind on: as
  bench_sim.py), with ``uptime``'s load before and after;
* ``--callgrind``: instructions per RK4 step and per grab under valgrind's callgrind, the
  difference of two children that do the same imports and warm-up and then a different number of
  steps (or grabs), divided by that number. Load-independent and repeatable.

    python bench/bench_step.py [--tree NAME=PATH ...] [--rounds 5] [--repeats 5] [--only KIND] [--callgrind]
        [--annotate N]

``--only octo``: the octo-6dof vehicle's RK4 step (the general chain pass), for trees that have the
vehicle catalogue. Under callgrind the children are compiled for the CPU that valgrind presents
(:func:`valgrind_cpu`), so that the cache compiled outside is the one loaded inside.

The base tree needs its numba cache warm (run this once) or the first round includes compiling.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

# one source for both trees: only APIs that 5be66cf already had (rollout_constant, closed_loop,
# settings_vector, simulate_settings; the paper state's omega at 10:13 and rotors at 17:)
CHILD = r"""
import statistics, sys, time
import numpy as np
what, n, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
if what in ("paper", "full", "octo"):
    from aeromanip.config.loader import load_config
    from aeromanip.model.paper_plant import N_DIST
    from aeromanip.model.params import build_params, initial_state
    from aeromanip.sim.integrator import make_rk4_buffer, rollout_constant
    from aeromanip.sim.plants import PLANTS
    cfg = load_config()
    if what == "octo":  # the 6-DoF arm from its URDF, on the paper plant (trees with vehicles only)
        from aeromanip.vehicle.catalog import load_vehicle_config
        cfg = load_vehicle_config("octo-6dof")
    par = build_params(cfg)
    x0 = initial_state(cfg, par)
    x0[10:13] = [0.05, -0.03, 0.02]
    f_cmd = x0[17:].copy() * 1.01
    tau_j = np.array([0.3, -0.2])
    if what == "octo":
        from aeromanip.model.layout import n_joints, x_rotor
        f_cmd = x0[x_rotor(n_joints(par)):].copy() * 1.01
        tau_j = np.zeros(n_joints(par))  # the arm swinging under gravity (constant torques spin it up to NaN)
    dist = np.zeros(N_DIST)
    kbuf = make_rk4_buffer(x0.size)
    plant = PLANTS[what if what != "octo" else "paper"]
    rollout_constant(plant, x0.copy(), f_cmd, tau_j, dist, par, 1e-3, 100, kbuf)
    def once():
        x = x0.copy()
        rollout_constant(plant, x, f_cmd, tau_j, dist, par, 1e-3, n, kbuf)
        assert np.all(np.isfinite(x))
else:
    from aeromanip.runner import resolve
    from aeromanip.scenarios.loader import plan
    from aeromanip.sim.run import closed_loop, settings_vector, simulate_settings
    sc, cfg = resolve("grab")
    pl = plan(sc, cfg)
    setup = closed_loop(cfg, "backstepping")
    sv = settings_vector(cfg, sc.duration, with_noise=True, with_wind=True, obj=pl.object_position,
                         grasp_tolerance=sc.object.grasp_tolerance, reach_end=pl.reach_end,
                         grasp_window=sc.object.grasp_window)
    def once():
        for _ in range(n):
            simulate_settings(setup, sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)
    # warm-up: a 0.1 s grab, so the compiled loop is loaded but little of it counted
    sv_warm = settings_vector(cfg, 0.1, with_noise=True, with_wind=True, obj=pl.object_position,
                              grasp_tolerance=sc.object.grasp_tolerance, reach_end=pl.reach_end,
                              grasp_window=sc.object.grasp_window)
    simulate_settings(setup, sv_warm, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp)
if len(sys.argv) > 5:  # a map of the compiled functions' addresses, for the annotation (--annotate)
    import numba.core.registry
    with open(sys.argv[5], "w") as fmap:
        for mod in [m for k, m in list(sys.modules.items()) if k.startswith("aeromanip")]:
            for name, d in list(vars(mod).items()):
                if isinstance(d, numba.core.registry.CPUDispatcher):
                    for cres in d.overloads.values():
                        try:
                            addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
                        except Exception:
                            continue
                        if addr:
                            fmap.write(f"{addr:x} {d.py_func.__module__}.{name}\n")
if len(sys.argv) > 4:  # under callgrind: count only the timed calls (cgctl.so, see instructions())
    import ctypes
    cg = ctypes.CDLL(sys.argv[4])
    if what != "grab":  # a first part with 0 steps: the call's own cost, subtracted
        n_keep, n = n, 0
        cg.cg_start()
        once()
        cg.cg_dump()
        n = n_keep
    cg.cg_start()
    once()
    cg.cg_stop()
    sys.exit(0)
times = []
for _ in range(repeats):
    t = time.perf_counter()
    once()
    times.append(time.perf_counter() - t)
print(statistics.median(times))
"""

# valgrind's client requests as C functions for ctypes (compiled at run time with cc)
CGCTL = r"""
#include <valgrind/callgrind.h>
void cg_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; }
void cg_dump(void) { CALLGRIND_DUMP_STATS; }
void cg_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS; }
"""

# work per timed call: steps, or grabs; octo: the octo-6dof vehicle on the paper plant (2 s: finite)
KINDS = {"paper": 20_000, "full": 20_000, "grab": 1, "octo": 2_000}


def child(tree: Path, what: str, n: int, repeats: int, prefix: list[str] | None = None,
          extra: list[str] | None = None, cpu: dict[str, str] | None = None) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), **(cpu or {}))
    cmd = (prefix or []) + [sys.executable, "-c", CHILD, what, str(n), str(repeats)] + (extra or [])
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1]) if not extra else 0.0


def _total(path: str) -> int:
    m = re.search(r"^totals:\s+(\d+)", Path(path).read_text(), re.M)
    if m is None:
        raise RuntimeError(f"no instruction total in {path}")
    return int(m.group(1))


_CPU: dict[str, str] = {}


def valgrind_cpu() -> dict[str, str]:
    """``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES`` of the CPU that valgrind presents (it emulates a
    smaller one than the host: here haswell without AVX-512 on a znver3 host). numba keys its cache
    on the CPU, so a child under valgrind would miss the cache compiled outside and compile inside
    valgrind (15 min on a loaded machine); compiling outside for valgrind's CPU makes it a cache hit
    and gives the same code that valgrind's compile would."""
    if not _CPU:
        probe = ("import llvmlite.binding as ll; print(ll.get_host_cpu_name()); "
                 "print(ll.get_host_cpu_features().flatten())")
        out = subprocess.run(["valgrind", "--tool=none", "-q", sys.executable, "-c", probe], capture_output=True,
                             text=True, check=True).stdout.split()
        _CPU.update(NUMBA_CPU_NAME=out[-2], NUMBA_CPU_FEATURES=out[-1])
    return _CPU


def instructions(tree: Path, what: str, n: int, annotate: int = 0) -> float:
    """Instructions of ``n`` RK4 steps (less those of a 0-step call) or of ``n`` grabs, counted by
    callgrind only between the child's client requests (``--instr-atstart=no``: the imports run
    uninstrumented, so a count takes seconds, not many minutes). ``annotate > 0``: also print the
    ``annotate`` costliest functions of the counted part (``callgrind_annotate``, exclusive counts)."""
    cpu = valgrind_cpu()
    child(tree, what, 1, 1, cpu=cpu)  # compile (or load the cache) outside valgrind, for valgrind's CPU
    with tempfile.TemporaryDirectory() as tmp:
        lib = os.path.join(tmp, "cgctl.so")
        Path(tmp, "cgctl.c").write_text(CGCTL)
        subprocess.run(["cc", "-O1", "-shared", "-fPIC", "-o", lib, os.path.join(tmp, "cgctl.c")], check=True)
        f = os.path.join(tmp, "cg.out")
        fmap = os.path.join(tmp, "addresses.txt")
        child(tree, what, n, 1, ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={f}"],
              [lib, fmap] if annotate else [lib], cpu=cpu)
        parts = sorted((p for p in Path(tmp).glob("cg.out*")), key=lambda p: int(p.name.split(".")[-1])
                       if p.name.split(".")[-1].isdigit() else 0)
        totals = [_total(str(p)) for p in parts if p.name != "cg.out"]
        if annotate:
            last = [p for p in parts if p.name != "cg.out"][-1]
            rep = subprocess.run(["callgrind_annotate", "--inclusive=no", str(last)], capture_output=True,
                                 text=True, check=True).stdout
            rows = [ln for ln in rep.splitlines() if re.match(r"^\s*[\d,]+ \(", ln) and "PROGRAM TOTALS" not in ln]
            names = {}
            if Path(fmap).exists():
                for ln in Path(fmap).read_text().splitlines():
                    a, nm = ln.split()
                    names[int(a, 16)] = nm
            scale = 1.0 / n if what != "grab" else 1.0
            print(f"  {tree.name} {what}: costliest functions (exclusive instructions"
                  f"{' per RK4 step' if what != 'grab' else ' of the grab'})")
            for ln in rows[:annotate]:
                m = re.match(r"^\s*([\d,]+) \([^)]*\)\s+(.*)$", ln)
                cnt, where = int(m.group(1).replace(",", "")), m.group(2)
                ma = re.search(r"0x([0-9a-f]+)", where)
                if ma and int(ma.group(1), 16) in names:
                    where = names[int(ma.group(1), 16)]
                print(f"    {cnt * scale:>14,.0f}  {where[:120]}")
    if what == "grab":
        return float(totals[-1])
    return float(totals[-1] - totals[0])


def load() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip().split("load average:")[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tree", action="append", metavar="NAME=PATH",
                    help="a tree to compare (repeatable; the first is the reference of the ratios; "
                         "default: base=/work/wt/base5be and this=this tree)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", choices=sorted(KINDS), action="append", help="measure only these (repeatable)")
    ap.add_argument("--callgrind", action="store_true", help="count instructions instead of timing")
    ap.add_argument("--annotate", type=int, default=0, metavar="N",
                    help="with --callgrind: print each count's N costliest functions (callgrind_annotate)")
    args = ap.parse_args()
    kinds = args.only or [k for k in KINDS if k != "octo"]  # octo needs the vehicle catalogue (not 5be66cf)
    trees = {"base": Path("/work/wt/base5be"), "this": HERE}
    if args.tree:
        trees = {t.split("=", 1)[0]: Path(t.split("=", 1)[1]).resolve() for t in args.tree}
    ref = next(iter(trees))
    for name, tree in trees.items():
        sha = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--untracked-files=no", "src"],
                               capture_output=True, text=True).stdout.strip()
        print(f"{name}: {tree} at {sha}{' (modified)' if dirty else ''}")
    if args.callgrind:
        for what in kinds:
            per = KINDS[what]
            unit = "RK4 step" if what != "grab" else "20 s grab"
            scale = 1 / per if what != "grab" else 1.0
            row = {}
            for name, tree in trees.items():
                row[name] = instructions(tree, what, per, args.annotate) * scale
            print(f"{what}: instructions per {unit}: "
                  + ", ".join(f"{n} {v:,.0f} ({v / row[ref]:.3f}x)" for n, v in row.items()), flush=True)
        return
    print(f"load before: {load()}")
    res: dict[str, dict[str, list[float]]] = {w: {n: [] for n in trees} for w in kinds}
    for r in range(args.rounds):
        order = list(trees.items()) if r % 2 == 0 else list(trees.items())[::-1]
        for what in kinds:
            for name, tree in order:
                res[what][name].append(child(tree, what, KINDS[what], args.repeats))
    print(f"load after: {load()}")
    for what in kinds:
        med = {n: statistics.median(v) for n, v in res[what].items()}
        if what == "grab":
            head, fmt = "20 s grab, compiled loop", (lambda v: f"{v * 1e3:.2f} ms")
        else:
            head, fmt = f"{what} plant RK4 step", (lambda v, s=KINDS[what]: f"{v / s * 1e6:.3f} us")
        print(f"{head}: " + ", ".join(f"{n} {fmt(v)} ({v / med[ref]:.3f}x)" for n, v in med.items()))


if __name__ == "__main__":
    main()
