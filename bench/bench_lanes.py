"""Benchmark: the lane engine's plant step (sim/lanes.py ``lanes_rk4``) and its parts, per lane.

One group of ``LANES`` paper-vehicle runs (the grab's initial state and parameters, hover thrust
held, 1 ms steps) in its flat workspace; compiled loops of ``--steps`` calls of

* ``lanes_rk4``: the whole RK4 step of all lanes,
* ``_lane_derivative``: one of its four derivatives (trig, rotors and the plant terms),
* ``_lane_trig`` and ``_lane_rotors``: those two parts of a derivative alone,

rounds interleaved, medians in ns per lane, and the 1-minute load average before and after. In
this tree only (the workspace's fields differ between versions); bench_batch.py compares whole
batches across engines.

    python bench/bench_lanes.py [--steps 20000] [--rounds 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from numba import njit

from aeromanip.sim import lanes as L
from aeromanip.sim.assemble import assemble_run, resolve_run

_OPTS = {"error_model": "numpy", "_nrt": False}  # as the engine's own blocks (aeromanip._jit)


@njit(**_OPTS)
def _rk4(ws, nx, nr, n):
    for _ in range(n):
        L.lanes_rk4(ws, nx, nr)


@njit(**_OPTS)
def _derivative(ws, nx, nr, n):
    for _ in range(n):
        L._lane_derivative(ws, nr)


@njit(**_OPTS)
def _trig(ws, nx, nr, n):
    for _ in range(n):
        L._lane_trig(ws, L.OXT)


@njit(**_OPTS)
def _rotors(ws, nx, nr, n):
    for _ in range(n):
        L._lane_rotors(ws, L.OXT, L.OK2, nr)


def workspace() -> tuple[np.ndarray, int, int]:
    sc, cfg, _ = resolve_run("grab", None, None, ())
    row = assemble_run(cfg, sc, "backstepping", seed=0).batch_row()
    x, par, dt = row["x"], row["par"], float(row["sv"][L.S.SV_DT])
    nx, nr = x.shape[0], int(par[L.P_N_ROT])
    ws = np.zeros(L.WS_LANES)
    hover = x[L.X_ROT : L.X_ROT + nr]
    for lane in range(L.LANES):
        ws[L.OP + np.arange(L.N_PAR) * L.LANES + lane] = par
        for o in (L.OX, L.OXT):
            ws[o + np.arange(nx) * L.LANES + lane] = x
        ws[L.OFC + np.arange(nr) * L.LANES + lane] = hover
        ws[L.ODT + lane] = dt
        ws[L.ODTX + np.arange(L.NX_MAX) * L.LANES + lane] = dt
        ws[L.OH6X + np.arange(L.NX_MAX) * L.LANES + lane] = dt / 6.0
    return ws, nx, nr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    ws, nx, nr = workspace()
    parts = {"lanes_rk4 (RK4 step)": _rk4, "_lane_derivative (one of 4)": _derivative,
             "_lane_trig": _trig, "_lane_rotors": _rotors}
    for f in parts.values():
        f(ws.copy(), nx, nr, 10)
    print(f"load average before: {os.getloadavg()[0]:.2f}; {L.LANES} lanes, {nr} rotors")
    ts: dict[str, list[float]] = {k: [] for k in parts}
    for _ in range(args.rounds):
        for name, f in parts.items():
            w = ws.copy()
            t = time.perf_counter()
            f(w, nx, nr, args.steps)
            ts[name].append((time.perf_counter() - t) / args.steps / L.LANES * 1e9)
    for name, v in ts.items():
        print(f"{name:30s} median {statistics.median(v):7.1f} ns per lane (of {args.rounds} rounds)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
