"""``aeromanip campaign run | resume | report``: Monte Carlo robustness campaigns."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

EXAMPLE = """examples:
  aeromanip campaign run examples/campaigns/grab-robustness.toml --out campaigns/grab
  aeromanip campaign run spec.toml --out c1 --executor dask --scheduler local
  aeromanip campaign run spec.toml --out c1 --executor dask --scheduler tcp://10.0.0.5:8786
  aeromanip campaign resume campaigns/grab           # after a crash, a kill or Ctrl-C
  aeromanip campaign report campaigns/grab
"""


def register(sub: argparse._SubParsersAction, add_config: Callable[[argparse.ArgumentParser], None]) -> None:
    p = sub.add_parser(
        "campaign",
        help="Monte Carlo robustness campaigns (run, resume, report)",
        description="Run many randomised runs of a scenario per controller (uncertain masses, inertias, load, "
        "noise, gusts, object position, model mismatch), save them chunk by chunk, and report success rates "
        "with confidence intervals.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    csub = p.add_subparsers(dest="campaign_command", metavar="ACTION")
    csub.required = True

    r = csub.add_parser("run", help="start a campaign from a spec file", epilog=EXAMPLE,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("spec", type=Path, help="campaign .toml file (see examples/campaigns/)")
    r.add_argument("--out", required=True, type=Path, help="campaign folder to create (missing or empty)")
    _executor_arguments(r)
    r.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    r.set_defaults(run=run)

    s = csub.add_parser("resume", help="continue a campaign that was stopped", epilog=EXAMPLE,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("folder", type=Path, help="campaign folder")
    _executor_arguments(s)
    s.add_argument("--allow-code-change", action="store_true",
                   help="continue even if aeromanip's sources changed since the campaign started")
    s.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    s.set_defaults(run=resume)

    t = csub.add_parser("report", help="success rates, percentiles and figures of a campaign", epilog=EXAMPLE,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    t.add_argument("folder", type=Path, help="campaign folder")
    t.add_argument("--no-figures", action="store_true", help="numbers only")
    t.set_defaults(run=report)


def _executor_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--executor", default="local", choices=("local", "dask"),
                   help="local: this process, all cores (default); dask: a Dask cluster")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="with --executor dask: 'local' (start a LocalCluster, default) or tcp://HOST:PORT")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local: threads (default all cores); dask local: worker processes (default one per core)")


def run(args: argparse.Namespace) -> int:
    import shutil

    from aeromanip.campaign.spec import load_spec
    from aeromanip.campaign.store import create
    from aeromanip.errors import AeromanipError

    _check_executor(args)
    spec = load_spec(args.spec)
    campaign = create(args.out, spec, command=" ".join(["aeromanip"] + sys.argv[1:]), keep_lock=True)
    try:
        return _execute(campaign, args, header=f"campaign {spec.name}: {spec.runs} runs x {len(spec.controllers)} "
                        f"controllers ({', '.join(spec.controllers)}) in {len(spec.chunks())} chunks -> {args.out}")
    except AeromanipError:
        # the executor refused before any chunk was saved (a scheduler that does not answer):
        # the folder this command made holds nothing, so it goes, as after any other input error
        if not campaign.done():
            shutil.rmtree(campaign.folder, ignore_errors=True)
        raise
    finally:
        campaign.unlock()


def resume(args: argparse.Namespace) -> int:
    from aeromanip.campaign.store import open_campaign

    _check_executor(args)
    campaign = open_campaign(args.folder, allow_code_change=args.allow_code_change)
    campaign.lock()  # before touching anything: a running process's temporary files are not debris
    try:
        removed = campaign.remove_partial()
        bad = campaign.drop_damaged()
        for name, why in bad.items():
            sys.stderr.write(f"campaign {campaign.spec.name}: chunk {name} {why}: it runs again\n")
        done = len(campaign.spec.chunks()) - len(campaign.pending())
        return _execute(campaign, args, header=f"campaign {campaign.spec.name}: {done} of "
                        f"{len(campaign.spec.chunks())} chunks were done"
                        + (f", {removed} partial file(s) removed" if removed else ""))
    finally:
        campaign.unlock()


MAX_WORKERS = 4096  # a LocalCluster of 10^9 processes would be started, not refused


def _check_executor(args: argparse.Namespace) -> None:
    from aeromanip.campaign.executors import check_scheduler
    from aeromanip.config.loader import ConfigError

    if args.scheduler is not None and args.executor != "dask":
        raise ConfigError("--scheduler: only with --executor dask")
    check_scheduler(args.scheduler)  # before any folder is made
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: must be >= 1")
    if args.workers is not None and args.workers > MAX_WORKERS:
        raise ConfigError(f"--workers {args.workers}: at most {MAX_WORKERS} (one process or thread each)")
    if args.executor == "dask":
        import importlib.util

        if importlib.util.find_spec("distributed") is None:  # before any folder is made
            raise ConfigError("--executor dask: needs dask's distributed package (pip install 'aeromanip[dask]')")
    if args.executor == "local" and args.workers is not None:
        import numba

        if args.workers > numba.config.NUMBA_NUM_THREADS:
            raise ConfigError(f"--workers {args.workers}: the local executor has at most "
                              f"{numba.config.NUMBA_NUM_THREADS} threads on this machine")


def _execute(campaign, args: argparse.Namespace, header: str = "") -> int:
    from aeromanip.campaign.executors import execute
    from aeromanip.campaign.progress import Progress

    spec = campaign.spec
    total = spec.runs * len(spec.controllers)
    pending = campaign.pending()
    done_runs = total - sum(c.n_runs for c in pending)
    progress = Progress(total, done_runs)

    def start() -> None:  # once the executor is ready: no progress line before a connection error
        if header:
            sys.stderr.write(header + "\n")
        progress.show()

    t0 = time.perf_counter()
    try:
        execute(campaign, args.executor, args.scheduler, args.workers,
                on_done=lambda r: progress.update(r.chunk.n_runs), on_start=start)
    except KeyboardInterrupt:
        left = len(campaign.pending())
        sys.stderr.write(f"\ninterrupted: {len(spec.chunks()) - left} of {len(spec.chunks())} chunks are saved; "
                         f"continue with: aeromanip campaign resume {campaign.folder}\n")
        return 130
    except OSError as exc:  # a full disk, a folder removed under us
        sys.stderr.write(f"\naeromanip campaign: error: cannot write in {campaign.folder}: {exc.strerror or exc}; "
                         f"the finished chunks are saved, continue with: aeromanip campaign resume {campaign.folder}\n")
        return 1
    except RuntimeError as exc:
        sys.stderr.write(f"\naeromanip campaign: error: {exc}; the finished chunks are saved, "
                         f"continue with: aeromanip campaign resume {campaign.folder}\n")
        return 1
    path = campaign.finalize()
    sys.stderr.write(f"{total - done_runs} runs in {time.perf_counter() - t0:.1f} s; table: {path}\n")
    if not args.no_report:
        from aeromanip.campaign.report import write_report

        summary, dest = write_report(campaign)
        from aeromanip.campaign.report import markdown

        print(markdown(summary), end="")
        sys.stderr.write(f"report: {dest}\n")
    return 0


def report(args: argparse.Namespace) -> int:
    from aeromanip.campaign.report import markdown, write_report
    from aeromanip.campaign.store import open_campaign

    campaign = open_campaign(args.folder, allow_code_change=True)  # reading old results is always fine
    campaign.lock()  # report/ is replaced: not while a run or resume writes, nor two reports at once
    try:
        summary, dest = write_report(campaign, figures=not args.no_figures)
    finally:
        campaign.unlock()
    print(markdown(summary), end="")
    sys.stderr.write(f"report: {dest}\n")
    return 0
