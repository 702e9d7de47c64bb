"""Where a campaign's chunks run: ``local`` (in this process, one compiled batch per chunk over
all cores) or ``dask`` (a ``distributed`` cluster: an existing scheduler, or a LocalCluster).

Either way the chunks come back to this process, which alone writes the folder (so the workers
need no shared file system), chunk by chunk as they finish.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from aeromanip.campaign.engine import ChunkResult, run_chunk
from aeromanip.campaign.spec import CampaignSpec, Chunk
from aeromanip.campaign.store import Campaign
from aeromanip.config.loader import ConfigError

EXECUTORS = ("local", "dask")


SCHEMES = ("tcp://", "tls://", "ws://", "wss://", "inproc://", "ucx://")


def check_scheduler(scheduler: str | None) -> None:
    """Refuse a ``--scheduler`` that is neither ``local`` nor an address, before anything is made."""
    if scheduler is None or scheduler == "local":
        return
    rest = scheduler.split("://", 1)[1] if "://" in scheduler else ""
    if not scheduler.startswith(SCHEMES) or not rest or any(ch.isspace() for ch in scheduler):
        raise ConfigError(f"--scheduler '{scheduler[:200]}': expected 'local' or an address like tcp://HOST:8786")


def run_local(campaign: Campaign, chunks: list[Chunk], on_done: Callable[[ChunkResult], None],
              threads: int | None = None, on_start: Callable[[], None] = lambda: None) -> None:
    """Run ``chunks`` one after the other, each as one compiled batch on ``threads`` threads
    (default: numba's, i.e. all cores; sim/batch.py spreads its runs over them)."""
    if threads is not None:
        import numba

        numba.set_num_threads(threads)
    on_start()
    for chunk in chunks:
        res = run_chunk(campaign.spec, chunk, parallel=True)
        campaign.write_chunk(res)
        on_done(res)


def _dask_chunk(spec: CampaignSpec, chunk: Chunk) -> ChunkResult:
    # A worker thread runs its chunk on its own thread without the GIL: several worker threads
    # run at once, and numba's thread pool (not safe to enter from several threads) is not used.
    return run_chunk(spec, chunk, parallel=False)


def _connect(scheduler: str, workers: int | None):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("--executor dask: needs dask's distributed package (pip install 'aeromanip[dask]')") from None
    if scheduler == "local":
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        return Client(cluster), cluster
    check_scheduler(scheduler)
    try:
        return Client(scheduler, timeout=15), None
    except OSError as exc:
        raise ConfigError(f"--scheduler '{scheduler}': cannot connect ({exc})") from None


def run_dask(campaign: Campaign, chunks: list[Chunk], on_done: Callable[[ChunkResult], None],
             scheduler: str = "local", workers: int | None = None,
             on_start: Callable[[], None] = lambda: None) -> None:
    """Submit every chunk to a Dask cluster and save each as it comes back. ``scheduler``:
    ``local`` starts a LocalCluster of ``workers`` single-threaded processes (default: one per
    core); otherwise the address of a running scheduler, whose workers must have aeromanip."""
    client, cluster = _connect(scheduler, workers)  # first: it explains a missing distributed in one line
    from distributed import as_completed

    try:
        on_start()
        spec_future = client.scatter(campaign.spec, broadcast=True)
        futures = [client.submit(_dask_chunk, spec_future, c, key=f"aeromanip-{c.name}-{id(campaign)}", pure=False)
                   for c in chunks]
        for fut in as_completed(futures):
            try:
                res = fut.result()
            except Exception as exc:  # a worker's failure: stop, keeping what is saved
                for f in futures:
                    f.cancel()
                raise RuntimeError(f"a chunk failed on a Dask worker: {type(exc).__name__}: {exc}") from exc
            campaign.write_chunk(res)
            on_done(res)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def execute(campaign: Campaign, executor: str = "local", scheduler: str | None = None, workers: int | None = None,
            on_done: Callable[[ChunkResult], None] = lambda r: None,
            on_start: Callable[[], None] = lambda: None) -> None:
    """Run the campaign's pending chunks on ``executor``; finished chunks are never rerun.
    ``on_start`` is called once the executor is ready (a Dask scheduler connected), before the
    first chunk: a progress line drawn there never precedes a connection error."""
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor '{executor}': unknown (known: {', '.join(EXECUTORS)})")
    if scheduler is not None and executor != "dask":
        raise ConfigError("--scheduler: only with --executor dask")
    chunks = campaign.pending()
    if not chunks:
        on_start()
        return
    if executor == "local":
        run_local(campaign, chunks, on_done, threads=workers, on_start=on_start)
    else:
        run_dask(campaign, chunks, on_done, scheduler or "local", workers, on_start=on_start)
