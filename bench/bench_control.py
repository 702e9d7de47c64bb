"""Benchmark: one full control update (position loop + attitude law + arm + allocation).

Prints the median time per update over many calls inside a compiled loop (backstepping and PD),
and counts the floating-point operations of the command-filtered backstepping law (Eq. 38 filter
supplies omega_c_dot) against the same law with omega_c_dot computed analytically, by counting
the floating-point instructions in the optimised LLVM IR of both (straight-line code, so the
static count is the dynamic count).

    python bench/bench_control.py [--calls 200000] [--repeats 9]
"""

from __future__ import annotations

import argparse
import re
import statistics
import time

import numpy as np
from numba import njit

from aeromanip.config.loader import load_config
from aeromanip.control.attitude import backstepping_torque, virtual_rate, virtual_rate_derivative
from aeromanip.control.controller import N_CONTROL_WS, full_update, make_controller_state
from aeromanip.control.filters import rate_filter_step
from aeromanip.control.gains import build_cpar
from aeromanip.model.params import build_params, initial_state


@njit(cache=True)
def _loop(n, t0, y, ref, wp_t, wp_th, mpar, cpar, cst, wrench, f_cmd, tmp, tau_j):
    acc = 0
    for i in range(n):
        y[0] = 1e-9 * i  # the measurement changes every call
        acc += full_update(t0 + 1e-5 * i, y, ref, wp_t, wp_th, mpar, cpar, cst, wrench, f_cmd, tmp, tau_j)
    return acc


@njit(_nrt=False)
def law_filtered(qe, w, wd, k1, x1, x2, phi, J, Jdot, tau_arm, k2, out):
    """Command-filtered: omega_c, omega_c_dot are the filter's states; advance the filter."""
    wco = virtual_rate(qe, wd, k1)
    for k in range(3):
        a, b = rate_filter_step(x1[k], x2[k], wco[k], phi)
        x1[k] = a
        x2[k] = b
    tau = backstepping_torque(qe, w, (x1[0], x1[1], x1[2]), (x2[0], x2[1], x2[2]), J, Jdot, tau_arm, k2, True, True)
    out[0] = tau[0]
    out[1] = tau[1]
    out[2] = tau[2]


@njit(_nrt=False)
def law_analytic(qe, w, wd, wd_dot, k1, J, Jdot, tau_arm, k2, out):
    """Analytic: omega_c from Eq. 26 and its exact time derivative."""
    wc = virtual_rate(qe, wd, k1)
    wc_dot = virtual_rate_derivative(qe, w, wd, wd_dot, k1)
    tau = backstepping_torque(qe, w, wc, wc_dot, J, Jdot, tau_arm, k2, True, True)
    out[0] = tau[0]
    out[1] = tau[1]
    out[2] = tau[2]


_OPS = ("fadd", "fsub", "fmul", "fdiv", "fneg")


def fp_ops(dispatcher) -> dict[str, int]:
    """Floating-point operations of the compiled function, counting each call to another compiled
    function of the module by that function's own count (numba does not always inline a callee:
    ``virtual_rate_derivative`` stays a call, and counting the caller alone would miss it)."""
    ir = next(iter(dispatcher.inspect_llvm().values()))
    bodies = {}
    for chunk in ir.split("define ")[1:]:
        name = re.search(r"@(\S+?)\(", chunk).group(1)
        bodies[name] = chunk
    memo: dict[str, dict[str, int]] = {}

    def count(name: str) -> dict[str, int]:
        if name in memo:
            return memo[name]
        body = bodies[name]
        c = {op: len(re.findall(rf"= {op} (?:\w+ )*double", body)) for op in _OPS}
        c["calls (sqrt, trig)"] = len(re.findall(r"call double @llvm\.\w+\.f64|call double @(?:sin|cos|sqrt)", body))
        for callee in re.findall(r"call [^@\n]*@(\S+?)\(", body):
            if callee in bodies and callee != name and not callee.startswith("cpython."):
                for k, v in count(callee).items():
                    c[k] += v
        memo[name] = c
        return c

    entry = next(n for n in bodies if not n.startswith(("cpython.", "cfunc.")))  # the function, not a wrapper
    counts = dict(count(entry))
    counts["total"] = sum(v for k, v in counts.items() if k != "calls (sqrt, trig)")
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    cfg = load_config()
    mpar = build_params(cfg)
    y = initial_state(cfg, mpar)
    y[10:13] = [0.02, -0.01, 0.03]
    y[15:17] = [0.5, -0.4]
    ref = np.array([0.1, -0.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
    wp_t = np.array([0.0, 9.0, 12.0])
    wp_th = np.radians([[-80.0, 164.0], [-80.0, 164.0], [-30.0, 60.0]])
    n = 6
    for name in ("backstepping", "pd", "backstepping-ff"):
        cpar = build_cpar(cfg, name)
        cst = make_controller_state()
        bufs = (np.zeros(6), np.zeros(n), np.zeros(N_CONTROL_WS), np.zeros(2))
        _loop(100, 10.0, y, ref, wp_t, wp_th, mpar, cpar, cst, *bufs)
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            _loop(args.calls, 10.0, y, ref, wp_t, wp_th, mpar, cpar, cst, *bufs)
            times.append((time.perf_counter() - t) / args.calls)
        print(f"full control update, {name:12s}: median {statistics.median(times) * 1e9:.0f} ns "
              f"(min {min(times) * 1e9:.0f}, max {max(times) * 1e9:.0f}) over {args.repeats} x {args.calls} calls")

    qe = (0.99, 0.05, -0.08, 0.1)
    qe = tuple(np.array(qe) / np.linalg.norm(qe))
    w = (0.1, -0.2, 0.3)
    wd = (0.05, 0.02, -0.01)
    wd_dot = (0.3, -0.1, 0.2)
    k1 = (10.0, 10.0, 6.0)
    k2 = (4.0, 4.0, 4.0)
    J = ((0.25, 0.0, 0.0), (0.0, 0.17, 0.01), (0.0, 0.01, 0.41))
    Jdot = ((0.01, 0.0, 0.0), (0.0, 0.02, 0.003), (0.0, 0.003, -0.02))
    tau_arm = (-1.0, 0.0, 0.0)
    out = np.zeros(3)
    phi = (0.99, 0.0018, -4.5, 0.81)
    law_filtered(qe, w, wd, k1, np.zeros(3), np.zeros(3), phi, J, Jdot, tau_arm, k2, out)
    law_analytic(qe, w, wd, wd_dot, k1, J, Jdot, tau_arm, k2, out)
    print("floating-point operations of the backstepping torque (optimised LLVM IR):")
    for name, fn in (("command-filtered (Eq. 38)", law_filtered), ("analytic omega_c_dot", law_analytic)):
        c = fp_ops(fn)
        print(f"  {name:26s} " + ", ".join(f"{k} {v}" for k, v in c.items()))


if __name__ == "__main__":
    main()
