"""Many independent runs in one compiled ``prange`` batch (the engine for Monte Carlo studies).

Each run has its own row of every array (state, plant and controller parameters, controller
state, settings with its seed, disturbance, metrics, scratch), so runs share nothing and give
the same numbers alone, in a batch or in any chunk: the loop body is
:func:`aeromanip.sim.loop.simulate`, and the noise comes from counter-based streams keyed by each
run's seed. Logs are not kept (metrics only).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit, prange

from aeromanip.model.layout import P_N_ROT
from aeromanip.runner import resolve
from aeromanip.scenarios.loader import plan
from aeromanip.sim import loop as S
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.plants import PLANTS
from aeromanip.sim.run import closed_loop, settings_vector


@njit(parallel=True, cache=True)
def simulate_batch(plant, X, PAR, MPAR, CPAR, CST, SV, ref_t, ref_wp, arm_t, arm_wp, DIST, log0, METRICS, WORK, KBUF):
    """Run ``len(X)`` closed loops in parallel; row ``i`` of each array belongs to run ``i``."""
    for i in prange(X.shape[0]):
        S.simulate(plant, X[i], PAR[i], MPAR[i], CPAR[i], CST[i], SV[i], ref_t, ref_wp, arm_t, arm_wp, DIST[i], log0,
                   METRICS[i], WORK[i], KBUF[i])


def run_batch(
    scenario: str,
    controller: str | None,
    seeds: Sequence[int],
    config: str | None = None,
    overrides: Sequence[str] = (),
    plant: str = "paper",
) -> np.ndarray:
    """The loop metrics (``loop.M_*`` columns) of one run per seed, shape (len(seeds), N_METRICS)."""
    sc, cfg = resolve(scenario, config, overrides)
    pl = plan(sc, cfg)
    setup = closed_loop(cfg, controller)
    n_runs = len(seeds)
    nx = setup.x0.size
    n = int(setup.par[P_N_ROT])
    sv0 = settings_vector(cfg, sc.duration, with_noise=True, with_wind=True, obj=pl.object_position,
                          grasp_tolerance=sc.object.grasp_tolerance, reach_end=pl.reach_end,
                          grasp_window=sc.object.grasp_window)
    SV = np.repeat(sv0[None, :], n_runs, axis=0)
    SV[:, S.SV_SEED] = np.asarray(seeds, dtype=float)

    def rows(a):
        return np.repeat(a[None, ...], n_runs, axis=0)

    metrics = np.zeros((n_runs, S.N_METRICS))
    kb = make_rk4_buffer(nx)
    simulate_batch(
        PLANTS[plant], rows(setup.x0), rows(setup.par), rows(setup.mpar), rows(setup.cpar), rows(setup.cst), SV,
        pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp, rows(setup.dist), np.zeros((0, S.log_width(nx, n))), metrics,
        np.zeros((n_runs, S.work_size(n, nx))), rows(kb),
    )
    return metrics
