"""Many independent runs in one compiled batch (the engine for Monte Carlo studies).

Each run has its own row of every array (state, plant and controller parameters, controller
state, settings with its seed, references, disturbance, log, metrics, scratch), so runs share
nothing and give the same numbers alone, in a batch or in any chunk: the loop body is
:func:`aeromanip.sim.loop.simulate`, and the noise comes from counter-based streams keyed by each
run's seed.

:func:`run_inputs` runs a batch with a driver of one simulation variant (one plant and one
controller scope: :func:`batch_driver`) over a range of runs, without the GIL, on a pool of Python
threads (the local executor) or on the calling thread (a Dask worker, which brings its own
processes). The lane engine (sim/lanes.py), where it holds the runs, has one such driver over a
range of its groups. :func:`simulate_batch` (``prange``) and :func:`simulate_batch_serial` run any
plant and every law, for a caller of its own; numba's default thread pool must not be entered
from several threads at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

from aeromanip._jit import announce_compile
from aeromanip._parallel_compile import available, precompile
from aeromanip.control.controller import SCOPE_ALL, SCOPE_COMMON
from aeromanip.control.layout import C_KIND
from aeromanip.model.layout import P_N_ROT
from aeromanip.sim import loop as S
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import METRICS
from aeromanip.sim.plants import PLANT_FULL, PLANT_PAPER, PLANTS


@njit(parallel=True, cache=True)
def simulate_batch(
    plant, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF
):
    """Run ``len(X)`` closed loops in parallel; row ``i`` of each array belongs to run ``i``
    (every plant and law compiled in; :func:`batch_driver` picks a variant with only those used)."""
    for i in prange(X.shape[0]):
        S.simulate(plant, X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i], ARM_WP[i],
                   DIST[i], LOG[i], METRICS[i], WORK[i], KBUF[i])


# The same body as simulate_batch on purpose: one Python function compiled twice with different
# options would share one numba cache entry.
@njit(nogil=True, cache=True)
def simulate_batch_serial(
    plant, X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF
):
    """:func:`simulate_batch` on the calling thread, without the GIL."""
    for i in range(X.shape[0]):
        S.simulate(plant, X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i], ARM_WP[i],
                   DIST[i], LOG[i], METRICS[i], WORK[i], KBUF[i])


# The drivers of loop.py's simulate variants (one plant and one controller scope each, so a batch
# compiles only what it runs), over the runs ``r0 .. r1 - 1`` without the GIL: run_inputs spreads
# the runs over Python threads (:func:`_on_threads`). Not ``prange`` loops: numba's parallel
# compile of the loop around the simulation cost 8-13 s of a cold start of its own, and a second,
# serial driver for the Dask workers would be another compile of the same loop. Written out for
# the reasons given at loop.py's variants.
@njit(nogil=True, cache=True)
def _batch_paper(X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF, r0, r1):
    for i in range(r0, r1):
        S.simulate_paper(X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i], ARM_WP[i],
                         DIST[i], LOG[i], METRICS[i], WORK[i], KBUF[i])


@njit(nogil=True, cache=True)
def _batch_paper_ff(X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF, r0,
                    r1):
    for i in range(r0, r1):
        S.simulate_paper_ff(X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i], ARM_WP[i],
                            DIST[i], LOG[i], METRICS[i], WORK[i], KBUF[i])


@njit(nogil=True, cache=True)
def _batch_full(X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF, r0, r1):
    for i in range(r0, r1):
        S.simulate_full(X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i], ARM_WP[i],
                        DIST[i], LOG[i], METRICS[i], WORK[i], KBUF[i])


@njit(nogil=True, cache=True)
def _batch_full_ff(X, PAR, MPAR, CPAR, CST, SV, REF_T, REF_WP, ARM_T, ARM_WP, DIST, LOG, METRICS, WORK, KBUF, r0,
                   r1):
    for i in range(r0, r1):
        S.simulate_full_ff(X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], REF_T[i], REF_WP[i], ARM_T[i], ARM_WP[i],
                           DIST[i], LOG[i], METRICS[i], WORK[i], KBUF[i])


_DRIVERS = {  # (plant, scope) -> driver
    (PLANT_PAPER, SCOPE_COMMON): _batch_paper,
    (PLANT_PAPER, SCOPE_ALL): _batch_paper_ff,
    (PLANT_FULL, SCOPE_COMMON): _batch_full,
    (PLANT_FULL, SCOPE_ALL): _batch_full_ff,
}


_DRIVER_LOOPS = {  # driver -> the loop variant it runs per run
    _batch_paper: S.simulate_paper,
    _batch_paper_ff: S.simulate_paper_ff,
    _batch_full: S.simulate_full,
    _batch_full_ff: S.simulate_full_ff,
}


def batch_driver(plant: int, kinds, *params):
    """The compiled batch driver for plant ``plant``, the controller kinds ``kinds`` of its runs
    (``CPAR[:, C_KIND]``) and their ``PAR`` and ``MPAR`` (loop.py ``scope_for``): a loop over a
    range of runs, without the plant, compiling only that plant and the scope the runs need."""
    return _DRIVERS[(plant, S.scope_for(kinds, *params, adaptive_apart=False))]


def _on_threads(driver, args: tuple, n: int, parallel: bool) -> None:
    """``driver(*args, i0, i1)`` over ``0 .. n - 1`` (runs, or the lane engine's groups): on the
    calling thread, or with ``parallel`` on ``numba.get_num_threads()`` Python threads (the
    drivers release the GIL), in chunks handed out as threads come free (runs that stop early
    make some chunks short). numba's compile lock makes a first call compile once while the
    others wait for it. Each item's rows are its own, so the numbers do not depend on the split."""
    threads = min(numba.get_num_threads(), n) if parallel else 1
    if threads <= 1:
        driver(*args, 0, n)
        return
    size = max(1, n // (8 * threads))
    pool = ThreadPoolExecutor(threads, thread_name_prefix="aeromanip-batch")
    try:
        # in the order they end: the first error stops the handing out at once
        for done in as_completed([pool.submit(driver, *args, i, min(i + size, n)) for i in range(0, n, size)]):
            done.result()
    finally:
        # on Ctrl-C (or any error) the chunks not started are dropped: only the running ones finish
        pool.shutdown(wait=True, cancel_futures=True)


@dataclass
class BatchInputs:
    """Stacked per-run arrays for the batch drivers (leading axis: run)."""

    X: np.ndarray
    PAR: np.ndarray
    MPAR: np.ndarray
    CPAR: np.ndarray
    CST: np.ndarray
    SV: np.ndarray
    REF_T: np.ndarray
    REF_WP: np.ndarray
    ARM_T: np.ndarray
    ARM_WP: np.ndarray
    DIST: np.ndarray

    @property
    def n_runs(self) -> int:
        return self.X.shape[0]


def stack(rows: Sequence[dict[str, np.ndarray]]) -> BatchInputs:
    """Stack per-run dicts (keys: the BatchInputs field names, lower case) into batch arrays;
    every run must have the same array shapes (same plant, rotor count and waypoint counts)."""
    names = ("x", "par", "mpar", "cpar", "cst", "sv", "ref_t", "ref_wp", "arm_t", "arm_wp", "dist")
    out = {}
    for name in names:
        shapes = {np.shape(r[name]) for r in rows}
        if len(shapes) != 1:
            raise ValueError(f"batch: runs differ in the shape of '{name}' ({sorted(shapes)}); run them apart")
        out[name.upper()] = np.ascontiguousarray(np.stack([r[name] for r in rows]), dtype=float)
    return BatchInputs(**out)


ENGINES = ("auto", "scalar", "lanes")


def uses_lanes(inputs: BatchInputs, plant: str = "paper", engine: str = "auto") -> bool:
    """Whether :func:`run_inputs` steps these runs on the lane engine (sim/lanes.py): ``engine``
    "auto" where the lane engine holds them (:func:`aeromanip.sim.lanes.supports`: the paper plant
    with a 2-joint planar arm in the common scope), "lanes" to insist (an error otherwise),
    "scalar" never. Both engines give the same numbers bit for bit (tests/test_sim_lanes.py)."""
    if engine not in ENGINES:
        raise ValueError(f"batch: engine '{engine}' is not one of {', '.join(ENGINES)}")
    if engine == "scalar" or inputs.n_runs == 0:
        return False
    from aeromanip.sim import lanes  # compiled only when used

    scope = S.scope_for(inputs.CPAR[:, C_KIND], inputs.PAR, inputs.MPAR, adaptive_apart=False)
    ok = lanes.supports(PLANTS[plant], scope, inputs.PAR)
    if engine == "lanes" and not ok:
        raise ValueError(
            "batch: engine 'lanes' holds only the paper plant with a 2-joint arm planar about x in the "
            "common controller scope; use engine 'auto' or 'scalar' for these runs"
        )
    return ok


def _run_lanes(inputs: BatchInputs, log_rows: int, parallel: bool):
    """:func:`run_inputs` on the lane engine: the batch padded to whole groups with copies of its
    last run (their results dropped)."""
    from aeromanip.sim import lanes

    n_runs = inputs.n_runs
    n_pad = -n_runs % lanes.LANES
    take = np.r_[np.arange(n_runs), np.full(n_pad, n_runs - 1)]
    a = {name: np.ascontiguousarray(getattr(inputs, name)[take]) for name in BatchInputs.__dataclass_fields__}
    n_all = n_runs + n_pad
    nx = inputs.X.shape[1]
    n = int(inputs.PAR[0, P_N_ROT])
    metrics = METRICS.zeros(n_all)
    log = np.full((n_all, log_rows, S.log_width(nx, n)), np.nan)
    work = np.zeros((n_all, S.work_size(n, nx)))
    n_groups = n_all // lanes.LANES
    ws = np.zeros((n_groups, lanes.WS_LANES))
    act = np.zeros((n_groups, lanes.ACT_WIDTH), dtype=np.int64)
    args = (a["X"], a["PAR"], a["MPAR"], a["CPAR"], a["CST"], a["SV"], a["REF_T"], a["REF_WP"], a["ARM_T"],
            a["ARM_WP"], a["DIST"], log, metrics, work, ws, act)
    # measured on the project's 2-core machine (2026-12-25, a 16-run campaign of four laws in a
    # fresh cache): 27-46 s with the parts compiled side by side, about 60 s of CPU in one process
    if announce_compile(lanes.lanes_batch, seconds=40 if available() else 60):
        precompile(lanes.COMPILE_PLAN)
    _on_threads(lanes.lanes_batch, args, n_groups, parallel)
    return metrics[:n_runs], log[:n_runs]


def run_inputs(inputs: BatchInputs, plant: str = "paper", log_rows: int = 0, parallel: bool = True,
               engine: str = "auto"):
    """Run a batch; returns ``(metrics, log)``: metrics (n_runs, N_METRICS) and the log
    (n_runs, log_rows, log_width), NaN after a divergence (``log_rows=0``: metrics only; the log
    then has shape (n_runs, 0, width)). Each run logs every ``SV_LOG_EVERY`` steps. ``engine``:
    :func:`uses_lanes` (the same numbers on either engine)."""
    if uses_lanes(inputs, plant, engine):
        return _run_lanes(inputs, log_rows, parallel)
    n_runs = inputs.n_runs
    nx = inputs.X.shape[1]
    n = int(inputs.PAR[0, P_N_ROT])
    metrics = METRICS.zeros(n_runs)
    log = np.full((n_runs, log_rows, S.log_width(nx, n)), np.nan)
    work = np.zeros((n_runs, S.work_size(n, nx)))
    kb = make_rk4_buffer(nx)
    kbuf = np.zeros((n_runs,) + kb.shape)
    driver = batch_driver(PLANTS[plant], inputs.CPAR[:, C_KIND], inputs.PAR, inputs.MPAR)
    plan = S.compile_plan(_DRIVER_LOOPS[driver])
    if announce_compile(driver, parallel=bool(plan)):
        precompile(plan)  # the loop's parts on every core first
    args = (inputs.X.copy(), inputs.PAR.copy(), inputs.MPAR.copy(), inputs.CPAR, inputs.CST.copy(), inputs.SV,
            inputs.REF_T, inputs.REF_WP, inputs.ARM_T, inputs.ARM_WP, inputs.DIST.copy(), log, metrics, work, kbuf)
    _on_threads(driver, args, n_runs, parallel)
    return metrics, log


def run_batch(
    scenario: str,
    controller: str | None,
    seeds: Sequence[int],
    config: str | None = None,
    overrides: Sequence[str] = (),
    plant: str = "paper",
    parallel: bool = True,
    vehicle: str | None = None,
    engine: str = "auto",
) -> np.ndarray:
    """The loop metrics (``loop.M_*`` columns) of one run per seed, shape (len(seeds), N_METRICS):
    the scenario as ``aeromanip run`` runs it on ``vehicle``, only the seed differs (each run is
    built by :func:`aeromanip.sim.assemble.assemble_run`, sharing one memo).

    ``scenario``, ``controller`` (None: the config's), ``config`` (a TOML file merged over the
    defaults), ``overrides`` (``--set`` strings), ``vehicle`` (a shipped name or a file) and
    ``plant`` (``paper`` or ``full``) as on the command line; ``parallel``: runs spread over
    numba's threads. ``engine``: ``"scalar"`` runs each run's loop alone; ``"lanes"`` steps groups
    of ``sim.lanes.LANES`` runs in lockstep with the plant vectorised across them (the paper plant
    with a 2-joint arm planar about x in the common controller scope only; other runs are refused
    with a ``ValueError``); ``"auto"`` takes the lanes where they hold the runs. Both engines give
    the same numbers bit for bit. :func:`aeromanip.analysis.metrics.metrics_dict` names one row's
    metrics (with the run's time step)."""
    sc, cfg, _ = resolve_run(scenario, vehicle, config, overrides)
    memo: dict = {}
    rows = [assemble_run(cfg, sc, controller, seed=seed, memo=memo).batch_row() for seed in seeds]
    metrics, _ = run_inputs(stack(rows), plant, parallel=parallel, engine=engine)
    return metrics
