"""The prange batch engine: a run's metrics do not depend on the batch it ran in."""

from __future__ import annotations

import numpy as np

from aeromanip.runner import run_scenario
from aeromanip.sim import loop as S
from aeromanip.sim.batch import run_batch


def test_batch_runs_equal_single_runs_in_any_chunking():
    """Seeds 0-5 in one batch, in chunks of 2 and 1, and as single runs: identical metrics bit
    for bit (own rows, counter-based noise streams keyed by the seed)."""
    seeds = [0, 1, 2, 3, 4, 5]
    whole = run_batch("hover", "backstepping", seeds)
    chunks = np.vstack([run_batch("hover", "backstepping", seeds[i : i + 2]) for i in range(0, 6, 2)])
    single = np.array([run_scenario("hover", "backstepping", seed=s, with_log=False).trajectory.metrics for s in seeds])
    np.testing.assert_array_equal(np.nan_to_num(whole), np.nan_to_num(chunks))
    np.testing.assert_array_equal(np.nan_to_num(whole), np.nan_to_num(single))
    assert len({tuple(r) for r in np.nan_to_num(whole)}) == len(seeds)  # the seeds do differ
    assert np.all(whole[:, S.M_STATUS] == S.STATUS_OK)
