"""The batch engine: a run's metrics do not depend on the batch it ran in, and its threads stop
on an error."""

from __future__ import annotations

import threading
import time

import numba
import numpy as np
import pytest

from aeromanip.runner import run_scenario
from aeromanip.sim import batch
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


def test_an_error_in_one_chunk_drops_the_chunks_not_started(monkeypatch):
    """sim/batch.py ``_on_threads``: an error (or Ctrl-C) in one chunk reaches the caller, and the
    chunks that had not started are dropped, not run to the end of the batch first."""
    monkeypatch.setattr(numba, "get_num_threads", lambda: 2)
    ran = []
    lock = threading.Lock()

    def driver(i0, i1):
        with lock:
            ran.append(i0)
        if i0 == 0:
            raise KeyboardInterrupt
        time.sleep(0.05)

    with pytest.raises(KeyboardInterrupt):
        batch._on_threads(driver, (), 160, parallel=True)
    assert 0 in ran and len(ran) < 160 // 10, ran  # 16 chunks of 10 runs; at most a few started
