"""A cold start's compile spread over the machine's cores (issue 13).

numba compiles one function at a time, in one process. A cold ``aeromanip run grab`` compiles a
simulation loop whose heavy parts are independent compiled functions (``block``s and ``entry``s,
aeromanip._jit): the attitude update, the arm update, the RK4 step, the measurement. Each is cached
on disk on its own, and a function that calls one loads it from the cache instead of compiling it
(numba's ``Dispatcher.compile`` asks the cache first). So helper processes can compile the parts
side by side into the shared cache, then the loop (which loads them), and the process that asked
loads the loop.

A plan (:data:`Plan`) is a small graph of :class:`Job` s: each one or more ``(dispatcher,
signature)`` steps compiled in order in one helper, once the jobs it names in ``after`` (its
callees) are done. Ready jobs go to idle helpers, the longest chain after them first
(:func:`ranks`). The signatures are the ones the loop's compile asks for
(``tests/test_parallel_compile.py`` checks that a cold run's own process compiles none of a plan's
parts). A wrong or stale signature only wastes a helper's work: the loop then compiles that part
itself, the same code.

The compiled code is the same: a part compiled in a helper is the same compile as inside the
loop's (numba compiles a callee as a function of its own either way) and is linked into its
caller from its cached LLVM module, as on every warm start. ``bench/bench_coldstart.py`` compares
the run's metrics byte for byte across trees; the tests compare a run compiled this way with one
compiled in the test process, bit for bit.

Helpers are plain ``python`` processes running :func:`_worker` (no fork: a parent with
threads, like a Dask worker or a notebook, stays safe), as many as the CPUs this process may use
(``os.sched_getaffinity``), at most 4; the process that asked only waits. ``AEROMANIP_COMPILE_JOBS`` sets the
number (1: no helpers, the serial compile). A helper that fails, dies or cannot start changes
nothing but the time: what it did not compile is compiled by the process that asked, when it
calls the function. A helper compiles only for the same sources as the process that asked (the
hash of the package's files that keys the cache, aeromanip._jit) and only into the folders its
dispatchers cache in; otherwise it declines the job. Measured (``bench/bench_coldstart.py
--jobs 2 --jobs 1``, 2-core machine, 2026-12-22): a cold ``run grab`` took 20.1 s of wall time
and 31.8 s of CPU with two helpers, 31.7 s and 31.9 s in one process: the helpers' own start
(Python, numba) is within the noise of the CPU time. A helper leaves with ``os._exit`` when its
input closes (the interpreter's clean-up took 0.6-0.7 s per helper, waited for in turn), and
numba's own set-up in this process overlaps the last job (:func:`_warm_numba`): 22.5 -> 20.0 s
median on 2026-12-25's host (README, Performance).

numba writes a function's cache index without a lock (read, add the entry, write back). Two
helpers compiling the same callee with the same signature write the same entry, which is safe;
with different signatures one entry could be lost or point at the other's data. No function in
today's plans is reached by two jobs with different signatures; a plan that adds one should give
that callee a job of its own.
"""

from __future__ import annotations

import importlib
import logging
import os
import pickle
import selectors
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger("aeromanip.jit")

Step = tuple[Any, tuple]  # (dispatcher, numba signature)

_ENV = "AEROMANIP_COMPILE_JOBS"
# helpers still compiling after this many times the plan's weight (at least 300 s) are stopped:
# what they did not finish compiles in this process
_TIMEOUT_FACTOR, _TIMEOUT_MIN_S = 10.0, 300.0


@dataclass(frozen=True)
class Job:
    """One part of a plan: ``steps`` compiled in order in one helper, once the jobs named in
    ``after`` are in the cache (their functions are this part's callees). ``weight``: its compile
    seconds as measured (``bench/bench_coldstart.py --breakdown``), only to order the work."""

    name: str
    weight: float
    steps: tuple[Step, ...]
    after: tuple[str, ...] = ()


Plan = tuple[Job, ...]


# helpers by default at most: a plan has about eight parts and a loop that waits for them all, so
# more would each start Python and numba (and hold a compile's memory) for little
_DEFAULT_MAX = 4


def processes() -> int:
    """How many helper processes a cold compile may use: ``AEROMANIP_COMPILE_JOBS`` if set (at
    least 1), else the CPUs this process may run on, at most 4."""
    raw = os.environ.get(_ENV, "").strip()
    if raw:
        try:
            return max(1, int(raw))
        except ValueError:
            log.warning("%s=%r is not an integer: compiling in one process", _ENV, raw)
            return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, _cpu_quota(), _DEFAULT_MAX))


def _cpu_quota() -> int:
    """The CPUs a cgroup v2 quota allows this process (a container's ``--cpus``), rounded up;
    large where there is none or it cannot be read."""
    try:
        quota, period = Path("/sys/fs/cgroup/cpu.max").read_text().split()[:2]
        if quota != "max":
            return max(1, -(-int(quota) // int(period)))
    except (OSError, ValueError):
        pass
    return 1 << 16


def available() -> bool:
    """Whether helpers can run here: more than one process allowed (:func:`processes`), not on
    Windows (no selectors on pipes), not in a frozen or embedded application (``sys.executable``
    would start the application, not Python), not in a Dask worker."""
    return (processes() > 1 and os.name != "nt" and bool(sys.executable) and not getattr(sys, "frozen", False)
            and not _in_dask_worker())


def _in_dask_worker() -> bool:
    """Whether this process is a Dask worker (its node's cores are the cluster's, busy with the
    other workers: helpers there would only compete with them)."""
    if "distributed" not in sys.modules:
        return False
    try:
        sys.modules["distributed"].get_worker()
    except (ValueError, AttributeError):
        return False
    return True


def ranks(plan: Plan) -> dict[str, tuple[float, float]]:
    """The order in which ready jobs are handed out, highest first: the heaviest chain of jobs
    that wait for a job (their weights, not its own), then its own weight. A heavy job that only
    the last one waits for (the plant's step) then runs beside the chain before it (the
    controllers' tick) rather than ahead of that chain's parts: on two cores this measured a
    cold ``run grab`` 2 s shorter than ranking by the whole path through the job."""
    after_me: dict[str, list[str]] = {j.name: [] for j in plan}
    for j in plan:
        for a in j.after:
            if a in after_me:
                after_me[a].append(j.name)
    weight = {j.name: j.weight for j in plan}
    memo: dict[str, float] = {}

    def rank(name: str) -> float:
        if name not in memo:
            memo[name] = weight[name] + max((rank(n) for n in after_me[name]), default=0.0)
        return memo[name]

    return {j.name: (max((rank(n) for n in after_me[j.name]), default=0.0), weight[j.name]) for j in plan}


def _cached(job: Job) -> bool:
    from aeromanip._jit import is_compiled_or_cached

    return all(is_compiled_or_cached(d) for d, _ in job.steps)


def _cache_path(dispatcher: Any) -> str | None:
    """The folder numba caches ``dispatcher`` in (fixed when it was made; numba internals)."""
    return getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)


def _message(job: Job) -> bytes:
    steps = [(d.py_func.__module__, d.py_func.__qualname__, sig, _cache_path(d)) for d, sig in job.steps]
    data = pickle.dumps((job.name, steps))
    return struct.pack("<I", len(data)) + data


# A helper imports this very package (the folder holding it first on its path, as in this process,
# without touching PYTHONPATH, which would put that folder ahead of the standard library for every
# import), then runs _worker.
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[1])
_HELPER_MAIN = (
    "import sys; sys.path.insert(0, sys.argv[1]); from aeromanip._parallel_compile import _worker; "
    "raise SystemExit(_worker())"
)


class _Helper:
    """One helper process: it reads jobs from its stdin, compiles each into the cache and answers
    one line (``ok`` or ``fail ...``) per job on its stdout."""

    def __init__(self) -> None:
        import numba

        self.proc = subprocess.Popen([sys.executable, "-c", _HELPER_MAIN, _PACKAGE_ROOT], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        self.job: Job | None = None
        from aeromanip._jit import SOURCE_HASH

        self._send(pickle.dumps((numba.config.CACHE_DIR, SOURCE_HASH)))  # type: ignore[attr-defined]

    def _send(self, data: bytes) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(struct.pack("<I", len(data)) + data)
        self.proc.stdin.flush()

    def give(self, job: Job) -> None:
        self.job = job
        assert self.proc.stdin is not None
        self.proc.stdin.write(_message(job))
        self.proc.stdin.flush()

    def answer(self) -> bool | None:
        """The answer to the job it holds: True (compiled), False (failed), None (it died, or
        answered for another job: then it is of no further use)."""
        assert self.proc.stdout is not None and self.job is not None
        line = self.proc.stdout.readline()
        word, _, rest = line.decode(errors="replace").strip().partition(" ")
        name, _, why = rest.partition(" ")
        if word not in ("ok", "fail") or name != self.job.name:
            log.debug("parallel compile: a helper died or answered %r for %s", line[:200], self.job.name)
            return None
        if word == "fail":
            log.debug("parallel compile: %s failed in a helper (%s); it compiles here", name, why)
            return False
        return True

    def stop(self) -> None:
        """End it: an idle helper exits when its stdin closes; a busy one (the parent stopped
        early: a timeout, an interrupt) is killed."""
        if self.proc.poll() is None:
            try:
                if self.job is not None:
                    raise OSError("busy")
                assert self.proc.stdin is not None
                self.proc.stdin.close()
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


def precompile(plan: Plan) -> int:
    """Compile ``plan``'s jobs that are not compiled or cached yet in helper processes
    (:func:`processes` of them), each once the jobs it waits for are done, the longest remaining
    chain first; return how many jobs the helpers compiled. This process only hands out the
    work. Does nothing (returns 0) where the core is not compiled (``NUMBA_DISABLE_JIT=1``), where
    one process is allowed, on Windows, in a Dask worker, or where nothing is pending. Never
    raises for a helper's failure: what a helper did not compile compiles in this process when
    it is called."""
    if not available() or not all(hasattr(d, "py_func") for j in plan for d, _ in j.steps):
        return 0
    from aeromanip._jit import SOURCE_HASH, source_hash

    todo = {j.name: j for j in plan if not _cached(j)}
    if len(todo) < 2:
        return 0
    if source_hash() != SOURCE_HASH:  # edited since this process imported them: helpers would compile other code
        log.debug("parallel compile: the sources changed since they were imported; compiling here")
        return 0
    order = ranks(plan)
    done = {j.name for j in plan if j.name not in todo}
    helpers: list[_Helper] = []
    started: list[_Helper] = []  # every helper, for the clean-up (a dead one leaves helpers)
    compiled = 0
    warmed = False
    timeout_s = max(_TIMEOUT_MIN_S, _TIMEOUT_FACTOR * sum(j.weight for j in plan))
    t0 = time.perf_counter()
    sel = selectors.DefaultSelector()
    try:
        for _ in range(min(processes(), len(todo))):
            try:
                helpers.append(_Helper())
                started.append(helpers[-1])
            except OSError as e:
                log.debug("parallel compile: a helper did not start (%s)", e)
        idle = list(helpers)
        while helpers and (todo or any(h.job is not None for h in helpers)):
            ready = [j for j in todo.values() if all(a in done for a in j.after)]
            ready.sort(key=lambda j: order[j.name], reverse=True)
            while ready and idle:
                h, job = idle.pop(), ready.pop(0)
                del todo[job.name]
                try:
                    h.give(job)
                except OSError:
                    helpers.remove(h)
                    done.add(job.name)
                    continue
                assert h.proc.stdout is not None
                sel.register(h.proc.stdout, selectors.EVENT_READ, h)
            busy = [h for h in helpers if h.job is not None]
            if not busy:
                break  # nothing ready and nothing running: a job waits for one outside the plan
            if not todo and not warmed:
                warmed = True
                _warm_numba()
            timeout = timeout_s - (time.perf_counter() - t0)
            if timeout <= 0:
                log.debug("parallel compile: stopped after %.0f s", timeout_s)
                break
            for key, _ in sel.select(timeout=timeout):
                h = key.data
                sel.unregister(key.fileobj)
                result = h.answer()
                assert h.job is not None
                done.add(h.job.name)  # compiled, or failed: what waits for it compiles the rest itself
                h.job = None
                if result is None:
                    helpers.remove(h)
                    continue
                compiled += bool(result)
                idle.append(h)
        return compiled
    finally:
        sel.close()
        for h in started:
            h.stop()


def _warm_numba() -> None:
    """numba's one-time set-up of its typing and target contexts (its registries of numpy and
    math implementations: about 0.4 s), which the first compile or cache load in a process does.
    Done while the last jobs compile (every job handed out: a core is free), it is off the path
    of the load of the compiled loop that follows. Under numba's compiler lock, as numba's own
    calls (another thread of this process may be compiling); a failure only costs the time."""
    try:
        from numba.core.compiler_lock import global_compiler_lock
        from numba.core.registry import cpu_target

        with global_compiler_lock:
            cpu_target.target_context.refresh()  # refreshes the typing context too
    except Exception as e:  # an optimisation only: precompile never raises for it
        log.debug("parallel compile: numba's set-up ahead of the load failed (%s)", e)


def _read(stream) -> bytes | None:
    head = stream.read(4)
    if len(head) < 4:
        return None
    (n,) = struct.unpack("<I", head)
    return stream.read(n)


def _worker() -> int:
    """A helper's body: the parent's cache folder, then jobs until stdin ends, one answer each."""
    stdin = sys.stdin.buffer
    stdout = os.fdopen(os.dup(1), "wb")  # the answers; anything a compile prints goes to stderr instead
    os.dup2(2, 1)
    first = _read(stdin)
    if first is None:
        return 0
    import numba

    import aeromanip._jit  # noqa: F401  (sets numba's cache folder, which the parent's folder then replaces)

    cache_dir, parent_hash = pickle.loads(first)
    # the parent's folder, before any module of the jobs makes its dispatchers (numba's config has no stubs)
    numba.config.CACHE_DIR = cache_dir  # type: ignore[attr-defined]
    same_sources = aeromanip._jit.SOURCE_HASH == parent_hash
    while (data := _read(stdin)) is not None:
        name, steps = pickle.loads(data)
        try:
            if not same_sources:  # the files on disk are not the code the parent runs
                raise RuntimeError("the sources differ from the parent's")
            for module, qualname, sig, path in steps:
                obj: Any = importlib.import_module(module)
                for part in qualname.split("."):
                    obj = getattr(obj, part)
                if path != _cache_path(obj):  # the parent would not find it
                    raise RuntimeError(f"{qualname} caches in {_cache_path(obj)}, the parent in {path}")
                obj.compile(sig)
        except Exception as e:  # reported to the parent, which compiles the part itself
            stdout.write(f"fail {name} {type(e).__name__}: {e}".replace("\n", " ")[:500].encode() + b"\n")
        else:
            stdout.write(f"ok {name}\n".encode())
        stdout.flush()
    # the answers are flushed and every compile's cache files are closed: skip the interpreter's
    # clean-up of numba's and LLVM's objects, which took 0.6-0.7 s per helper that the process
    # that asked waited for (it stops its helpers one by one before it goes on)
    os._exit(0)


