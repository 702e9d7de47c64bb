"""Profile: where a batch's time goes, per compiled function, by ``perf`` sampling.

Runs a batch of grab runs (20 s, 1 kHz, backstepping, noise on, metrics only, as
bench_batch.py) on one engine under ``perf record -e cpu-clock`` (a software clock: it works
where the CPU's counters are not exposed, as in most VMs), then prints each compiled function's
share of the samples in compiled code and libm, and the ns per env-step that share is.

numba's functions have no symbols perf can read, and a function loaded from numba's cache has no
LLVM module to list them from. So this process keeps the object code of every library numba loads
from its cache, reads the symbol table of each (``nm``) and writes ``/tmp/perf-PID.map``, perf's
map for JIT code, from the address of each library's own entry point. A function's share is its
own code's ("self"): the blocks (aeromanip._jit) are functions of their own, the kernels are
inlined into their callers. Functions compiled in this process (a cold cache) are mapped from
their LLVM modules instead; the compile's own samples (helpers included) then fall outside the
compiled code and do not count in the shares.

    python bench/profile_batch.py [--engine lanes|scalar] [--runs 400] [--seconds 20] [--freq 4000]

Needs Linux, ``perf`` and ``nm`` (binutils).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

_CHILD = "AEROMANIP_PROFILE_CHILD"


def demangle(name: str) -> str:
    """numba's mangled name to its dotted path (``_ZN9aeromanip3sim4loop...`` ->
    ``aeromanip.sim.loop...``): the length-prefixed identifiers, up to the type suffix."""
    body = name[3:] if name.startswith("_ZN") else name
    out, i = [], 0
    while i < len(body) and body[i].isdigit():
        j = i
        while j < len(body) and body[j].isdigit():
            j += 1
        n = int(body[i:j])
        out.append(body[j : j + n])
        i = j + n
    return ".".join(out) or name


def _keep_libraries() -> list:
    """From now on, keep every library numba loads from its cache, with its object code, and
    every one it compiles (object code None: its LLVM module lists its functions)."""
    import numba.core.codegen as codegen

    kept: list = []
    load = codegen.CPUCodeLibrary._unserialize.__func__  # type: ignore[attr-defined]
    finalize = codegen.CPUCodeLibrary._finalize_final_module

    def unserialize(cls, cg, state):
        library = load(cls, cg, state)
        if state[1] == "object":
            kept.append((library, state[2][0]))
        return library

    def finalize_compiled(self):
        finalize(self)
        kept.append((self, None))

    codegen.CPUCodeLibrary._unserialize = classmethod(unserialize)  # type: ignore[assignment]
    codegen.CPUCodeLibrary._finalize_final_module = finalize_compiled  # type: ignore[method-assign]
    return kept


def _compiled_symbols(library) -> list[tuple[int, int, str]]:
    """(address, 0, name) of the functions defined in a library compiled in this process."""
    out = []
    for fn in library._final_module.functions:
        if not fn.is_declaration:
            addr = library.get_pointer_to_function(fn.name)
            if addr:
                out.append((addr, 0, fn.name))
    return out


def _write_perf_map(kept: list) -> tuple[int, int]:
    """/tmp/perf-PID.map from the kept libraries; returns the number of symbols mapped and of
    libraries left out. A compiled library's functions get the size up to the next symbol (its
    module gives no sizes)."""
    rows = set()
    unmapped = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k, (library, obj) in enumerate(kept):
            if obj is None:
                rows.update(_compiled_symbols(library))
                continue
            path = os.path.join(tmp, f"{k}.o")
            with open(path, "wb") as f:
                f.write(obj)
            out = subprocess.run(["nm", "-S", "--defined-only", path], capture_output=True, text=True).stdout
            syms = [(int(p[0], 16), int(p[1], 16), p[3]) for p in (line.split() for line in out.splitlines())
                    if len(p) == 4 and p[2] in "tTwW"]
            base = None
            for off, _, name in syms:  # the library's own function: its address is the engine's
                short = demangle(name)
                if short.rsplit(".", 1)[-1] == library.name and not short.startswith(("cpython.", "cfunc.")):
                    ptr = library.get_pointer_to_function(name)
                    if ptr:
                        base = ptr - off
                    break
            # numba's object code holds its functions in one section (.ltext today), so one base
            # places them all; a library whose entry point is not found is left out and counted
            if base is None:
                unmapped += 1
            else:
                rows.update((base + off, size, name) for off, size, name in syms)
    ordered = sorted(rows)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as f:
        for i, (addr, size, name) in enumerate(ordered):
            if size == 0:
                size = min(ordered[i + 1][0] - addr if i + 1 < len(ordered) else 1 << 16, 1 << 20)
            if size > 0:
                f.write(f"{addr:x} {size:x} {demangle(name)}\n")
    return len(ordered), unmapped


def _child(args) -> None:
    kept = _keep_libraries()
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import numba

    from aeromanip.sim.batch import run_inputs
    from aeromanip.sim.loop import SV_N_STEPS
    from bench_batch import grab_inputs

    numba.set_num_threads(1)
    run_inputs(grab_inputs(8, 0.1), engine=args.engine)  # load (or compile) before the batch
    inp = grab_inputs(args.runs, args.seconds)
    t = time.perf_counter()
    run_inputs(inp, engine=args.engine)
    wall = time.perf_counter() - t
    steps = args.runs * int(inp.SV[0, SV_N_STEPS])
    n, unmapped = _write_perf_map(kept)
    print(f"batch {wall:.2f} s, {steps} env-steps, {wall / steps * 1e9:.0f} ns per env-step; {n} symbols mapped"
          + (f", {unmapped} libraries left out" if unmapped else ""), file=sys.stderr)
    with open(os.environ[_CHILD], "w") as f:
        f.write(f"{wall} {steps} {os.getpid()}\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--engine", choices=("lanes", "scalar"), default="lanes")
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--freq", type=int, default=4000, help="samples per second")
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args()
    if os.environ.get(_CHILD):
        _child(args)
        return
    for tool in ("perf", "nm"):
        if shutil.which(tool) is None:
            raise SystemExit(f"profile_batch: `{tool}` is not installed")
    with tempfile.TemporaryDirectory() as tmp:
        data, timing = os.path.join(tmp, "perf.data"), os.path.join(tmp, "timing")
        env = dict(os.environ, **{_CHILD: timing})
        cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-F", str(args.freq), "-o", data, "--",
               sys.executable, os.path.abspath(__file__), "--engine", args.engine, "--runs", str(args.runs),
               "--seconds", str(args.seconds)]
        print(f"load average before: {os.getloadavg()[0]:.2f}")
        rc = subprocess.run(cmd, env=env).returncode
        print(f"load average after: {os.getloadavg()[0]:.2f}")
        if rc != 0 or not os.path.exists(timing):
            raise SystemExit(f"profile_batch: the profiled batch failed (perf record exit status {rc}; perf may "
                             "be refused by /proc/sys/kernel/perf_event_paranoid)")
        wall, steps, pid = (float(v) for v in open(timing).read().split())
        report = subprocess.run(["perf", "report", "-i", data, "--stdio", "--no-children", "--sort", "dso,sym"],
                                capture_output=True, text=True)
        with contextlib.suppress(OSError):
            os.remove(f"/tmp/perf-{int(pid)}.map")
        if report.returncode != 0:
            raise SystemExit(f"profile_batch: perf report failed: {report.stderr.strip()[:300]}")
    rows = []
    for line in report.stdout.splitlines():
        parts = line.split()
        if not parts or not parts[0].endswith("%") or "[.]" not in parts:
            continue
        dso = " ".join(parts[1 : parts.index("[.]")])
        name = " ".join(parts[parts.index("[.]") + 1 :])
        if dso.startswith("[JIT]") or re.fullmatch(r"perf-\d+\.map", dso) or "libm" in dso:  # older perf: the map
            rows.append((float(parts[0][:-1]), name))
    total = sum(p for p, _ in rows)
    if total == 0:
        raise SystemExit("profile_batch: no samples in compiled code (is perf allowed to sample? see "
                         "/proc/sys/kernel/perf_event_paranoid)")
    per_step = wall / steps * 1e9
    print(f"{args.engine} engine, {args.runs} x {args.seconds:g} s grab on 1 thread: {per_step:.0f} ns per env-step; "
          f"shares of the samples in compiled code and libm ({total:.1f} % of all samples):")
    for p, name in sorted(rows, reverse=True)[: args.top]:
        print(f"  {100 * p / total:5.1f} %  {p / total * per_step:6.0f} ns  {name}")


if __name__ == "__main__":
    main()
