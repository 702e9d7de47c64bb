"""The batch engine on a CUDA GPU (numba-cuda): one thread per run, the same loop.

The kernel calls :func:`aeromanip.sim.loop.simulate`, the function the CPU engine
(:mod:`aeromanip.sim.batch`) runs per run; numba-cuda compiles it and everything it calls
(plants, controllers, noise) as device functions from the same Python source, so there is no
second copy of the math. Thread ``i`` runs run ``i``.

Layout: every per-run array of the CPU engine, shape ``(n_runs, ...)``, is stored on the device
with the run axis *last* (``(..., n_runs)``, C order), and thread ``i`` takes the strided view
``A[..., i]``. When the threads of a warp read or write entry ``j`` of their state they touch
consecutive addresses (one coalesced transaction), where the CPU layout would put them one
row apart. The loop functions index 1-D and 2-D arrays of any stride, so they run unchanged.

Builds and tests without a GPU:

* :func:`compile_ptx` compiles the kernel, with the whole loop, to PTX for a chosen compute
  capability (libNVVM from the ``nvidia-nvvm`` wheel; no driver, no device);
  :func:`ptx_registers` assembles it with ``ptxas`` (``nvidia-cuda-nvcc`` wheel) for the register
  count and spills.
* Under the CUDA simulator (``NUMBA_ENABLE_CUDASIM=1`` set before numba is imported) the
  kernel runs as Python threads on the CPU; ``aeromanip._jit`` then hands out the loop
  functions as plain Python, so the simulator runs the very source the compilers compile.

Import this module only where numba-cuda is installed (the ``gpu`` extra).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numba
import numpy as np
from numba import cuda, types

from aeromanip import _fast_inline
from aeromanip.model.layout import P_N_ROT
from aeromanip.sim import loop as S
from aeromanip.sim.batch import BatchInputs
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import METRICS
from aeromanip.sim.plants import PLANTS

SIMULATOR = bool(numba.config.ENABLE_CUDASIM)
_fast_inline.apply_cuda()  # numba-cuda inlines with its own copy of numba's inliner
DEFAULT_CC = (9, 0)  # H100 / H200
THREADS_PER_BLOCK = 64  # 254 registers a thread: 64 threads a block fit a 64 K register file

# kernel argument order and the number of dimensions of each device array (run axis included)
_ARGS = (
    ("X", 2), ("PAR", 2), ("MPAR", 2), ("CPAR", 2), ("CST", 2), ("SV", 2), ("REF_T", 2), ("REF_WP", 3),
    ("ARM_T", 2), ("ARM_WP", 3), ("DIST", 2), ("LOG", 3), ("METRICS", 2), ("WORK", 2), ("KBUF", 3),
)


def _simulate_runs(
    plant, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF
):
    """Thread ``i``: run ``i`` of the batch, its arrays the views ``A[..., i]``."""
    i = cuda.grid(1)
    if i < X.shape[1]:
        S.simulate(
            plant, X[:, i], PAR[:, i], MPAR[:, i], CPAR[:, i], CST[:, i], SV[:, i], REF_T[:, i], REF_WP[:, :, i],
            ARM_T[:, i], ARM_WP[:, :, i], DIST[:, i], LOG[:, :, i], METRICS[:, i], WORK[:, i], KBUF[:, :, i],
        )


simulate_kernel = cuda.jit(_simulate_runs)


def signature() -> tuple:
    """The kernel's argument types: the plant number and C-contiguous float64 device arrays."""
    return (types.int64,) + tuple(types.Array(types.float64, nd, "C") for _, nd in _ARGS)


def to_device_layout(a: np.ndarray) -> np.ndarray:
    """``(n_runs, ...)`` -> ``(..., n_runs)`` in C order (the run index fastest)."""
    return np.ascontiguousarray(np.moveaxis(np.asarray(a, dtype=float), 0, -1))


def from_device_layout(a: np.ndarray) -> np.ndarray:
    """``(..., n_runs)`` -> ``(n_runs, ...)`` (the CPU engine's layout)."""
    return np.ascontiguousarray(np.moveaxis(a, -1, 0))


@contextlib.contextmanager
def _target_cc(cc: tuple[int, int]):
    """Compile device functions for ``cc`` without asking a driver.

    numba-cuda 0.30 compiles a non-inlined callee (our ``block`` and ``entry`` functions) in
    ``CUDADispatcher.compile_device``, which takes the compute capability from
    ``get_current_device()`` and so needs a driver and a GPU even inside ``compile_ptx(...,
    cc=...)``. For the time of one compilation this answers it with the requested ``cc``."""
    from numba.cuda import dispatcher

    if not hasattr(dispatcher, "get_current_device"):  # a numba-cuda that no longer asks
        yield
        return

    class _Target:
        compute_capability = cc

    saved = dispatcher.get_current_device
    dispatcher.get_current_device = lambda: _Target
    try:
        yield
    finally:
        dispatcher.get_current_device = saved


def compile_ptx(cc: tuple[int, int] = DEFAULT_CC) -> str:
    """PTX of the kernel with the whole loop for compute capability ``cc``; needs libNVVM and
    NVRTC (the ``gpu`` extra), no driver and no GPU."""
    if SIMULATOR:
        raise RuntimeError("compile_ptx: not available under the CUDA simulator (NUMBA_ENABLE_CUDASIM=1)")
    with _target_cc(cc):
        ptx, _ = cuda.compile_ptx(_simulate_runs, signature(), cc=cc)
    return ptx


def _ptxas() -> str | None:
    """ptxas of the nvidia-cuda-nvcc wheel first: it matches the wheel's libNVVM, whose PTX
    version an older system ptxas refuses; else one on PATH."""
    for root in map(Path, sys.path):
        for cand in sorted(root.glob("nvidia/cu*/bin/ptxas")):
            if os.access(cand, os.X_OK):
                return str(cand)
    return shutil.which("ptxas")


def ptx_registers(ptx: str, cc: tuple[int, int] = DEFAULT_CC) -> dict[str, int] | None:
    """Registers per thread and spill bytes of the kernel, from ``ptxas -v`` (None without
    ptxas). Keys: ``registers`` and ``stack`` (bytes) of the kernel entry, ``spill_stores`` and
    ``spill_loads`` (bytes) summed over the entry and the functions it calls."""
    exe = _ptxas()
    if exe is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "kernel.ptx"
        src.write_text(ptx)
        proc = subprocess.run(
            [exe, f"-arch=sm_{cc[0]}{cc[1]}", "-v", str(src), "-o", str(Path(tmp) / "kernel.cubin")],
            capture_output=True, text=True,
        )
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise RuntimeError(f"ptxas ({exe}) failed on the kernel's PTX: {last}")
    return _parse_ptxas(proc.stdout + proc.stderr)


def _parse_ptxas(text: str) -> dict[str, int]:
    """The kernel entry's registers and stack and the spills of all its functions, from the
    ``ptxas -v`` report (one "Function properties for NAME" section per function)."""
    import re

    sections = re.split(r"Function properties for ", text)[1:]
    if not sections:
        raise RuntimeError(f"ptxas: no function properties in its report: {text[-500:]}")
    out = {"registers": -1, "stack": 0, "spill_stores": 0, "spill_loads": 0}
    for sec in sections:
        stores = re.search(r"(\d+) bytes spill stores", sec)
        loads = re.search(r"(\d+) bytes spill loads", sec)
        out["spill_stores"] += int(stores.group(1)) if stores else 0
        out["spill_loads"] += int(loads.group(1)) if loads else 0
        regs = re.search(r"Used (\d+) registers", sec)  # reported for the entry only
        if regs:
            out["registers"] = int(regs.group(1))
            stack = re.search(r"(\d+) bytes cumulative stack size", sec)
            out["stack"] = int(stack.group(1)) if stack else 0
    if out["registers"] < 0:
        raise RuntimeError(f"ptxas: no register count in its report: {text[-500:]}")
    return out


def available() -> bool:
    """True where kernels can run: a CUDA GPU with a driver, or the simulator."""
    return SIMULATOR or cuda.is_available()


def run_inputs_gpu(
    inputs: BatchInputs, plant: str = "paper", log_rows: int = 0, threads_per_block: int = THREADS_PER_BLOCK
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`aeromanip.sim.batch.run_inputs` on the GPU (or the simulator): the same
    ``(metrics, log)``, in the CPU engine's layout."""
    if not available():
        raise RuntimeError("run_inputs_gpu: no CUDA GPU (driver) here; set NUMBA_ENABLE_CUDASIM=1 for the simulator")
    n_runs = inputs.n_runs
    nx = inputs.X.shape[1]
    n = int(inputs.PAR[0, P_N_ROT])
    kb = make_rk4_buffer(nx)
    host = {
        "X": inputs.X, "PAR": inputs.PAR, "MPAR": inputs.MPAR, "CPAR": inputs.CPAR, "CST": inputs.CST,
        "SV": inputs.SV, "REF_T": inputs.REF_T, "REF_WP": inputs.REF_WP, "ARM_T": inputs.ARM_T,
        "ARM_WP": inputs.ARM_WP, "DIST": inputs.DIST,
        "LOG": np.full((n_runs, log_rows, S.log_width(nx, n)), np.nan),
        "METRICS": METRICS.zeros(n_runs),
        "WORK": np.zeros((n_runs, S.work_size(n, nx))),
        "KBUF": np.zeros((n_runs,) + kb.shape),
    }
    dev = {name: cuda.to_device(to_device_layout(host[name])) for name, _ in _ARGS}
    blocks = (n_runs + threads_per_block - 1) // threads_per_block
    simulate_kernel[blocks, threads_per_block](PLANTS[plant], *(dev[name] for name, _ in _ARGS))
    cuda.synchronize()
    return from_device_layout(dev["METRICS"].copy_to_host()), from_device_layout(dev["LOG"].copy_to_host())


# ---- the agreement check (bench/bench_gpu.py --check and tests/test_gpu.py) ----

CHECK_RTOL = 1e-9  # on a GPU: libdevice's log/sin/cos and NVVM's FMA contraction differ from
# the CPU's libm and separate multiply-add in the last bits; a stable closed loop keeps such
# differences near 1e-13 over a second, so 1e-9 leaves room without hiding a wrong term (which
# moves metrics by 1e-3 and more). Counts and the status are compared exactly.


def check_inputs(n_runs: int = 3, duration: float = 1.0, scenario: str = "grab") -> BatchInputs:
    """``n_runs`` (>= 3) grab runs of ``duration`` seconds (seeds 0, 1, ...) with noise and wind,
    chosen so that the events run too: run 1 grasps at half time (its grasp window opens then,
    with a tolerance of 10 m) and run 2 stops on a tilt beyond 1e-4 rad."""
    from aeromanip.sim.assemble import assemble_run, resolve_run
    from aeromanip.sim.batch import stack

    if n_runs < 3:
        raise ValueError("check_inputs: n_runs must be at least 3 (a plain, a grasping and a diverging run)")
    sc, cfg, _ = resolve_run(scenario, None, None, ())
    memo: dict = {}
    rows = [assemble_run(cfg, sc, "backstepping", seed=seed, memo=memo).batch_row() for seed in range(n_runs)]
    inp = stack(rows)
    n_steps = int(round(duration / inp.SV[0, S.SV_DT]))
    inp.SV[:, S.SV_N_STEPS] = n_steps
    inp.SV[1, S.SV_REACH_STEP] = n_steps // 2
    inp.SV[1, S.SV_GRASP_LAST_STEP] = n_steps
    inp.SV[1, S.SV_GRASP_TOL] = 10.0
    inp.SV[2, S.SV_TILT_LIMIT] = 1e-4
    inp.SV[2, S.SV_COS_TILT_LIMIT] = np.cos(1e-4)
    return inp


def compare_metrics(cpu: np.ndarray, gpu: np.ndarray, rtol: float) -> list[str]:
    """The metrics that differ (``rtol`` relative, NaN equal to NaN; ``rtol=0``: bit for bit),
    as lines ``run i: name cpu gpu``; empty when they agree."""
    exact = {"status", "status_step", "grasped", "n_sat", "n_att", "n_pos_err"}
    bad = []
    for i in range(cpu.shape[0]):
        for f in METRICS:
            a, b = cpu[i, METRICS.offset(f.name)], gpu[i, METRICS.offset(f.name)]
            tol = 0.0 if f.name in exact else rtol * abs(a)
            same = (np.isnan(a) and np.isnan(b)) or a == b or abs(a - b) <= tol
            if not same:
                bad.append(f"run {i}: {f.name} cpu {float(a)!r} gpu {float(b)!r}")
    return bad
