"""How the compiled core is compiled.

``kernel``: small pure helpers over scalars, tuples and arrays (quaternion algebra, mass
properties, the plant's terms). They are inlined into their callers at numba-IR level, so the
plant derivative is one flat function that LLVM optimises as a whole.

``block``: larger units called once per controller update (a position-loop update, a filter
step, an allocation). Compiled as separate functions: inlining them too would multiply compile
time (measured 22 s against 7 s for one control update) for no measurable gain, since a call
between compiled functions without the runtime costs a few nanoseconds.

``entry``: functions called from Python or forming a loop (a plant derivative, an integrator
step, a rollout, a simulation). Cached on disk, so a warm start does not recompile; the cache
folder is keyed by a hash of the package's sources (below).

All are compiled without numba's runtime (``_nrt=False``): the core never allocates, and
without the runtime the compiler refuses any code that would, so "allocation-free in the step"
is checked at compile time. It also drops the atomic reference counting on array arguments,
which measured 40 % of a plant evaluation (175 ns -> 108 ns). All run as plain Python under
``NUMBA_DISABLE_JIT=1`` and under the CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``).

A cold cache (a fresh install, or any edit of the sources) compiles the core once; the entry
about to run says so first (:func:`announce_compile`, on the ``aeromanip.jit`` logger, which the
command line prints and a library user sees only if they configure logging).
"""

import hashlib
import logging
import os
import types
from pathlib import Path
from typing import Any, TypeVar

import numba
from numba import njit

from aeromanip import _fast_inline


def source_hash() -> str:
    """Hash of every source file of the package (16 hex digits): which code produced a result."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


SOURCE_HASH = source_hash()  # of the sources this process imported: its cache folder's key


def _source_keyed_cache_dir() -> str:
    """A numba cache folder keyed by the hash of every source file of the package.

    numba invalidates a cached function when *its own* file changes, not when a function it
    calls (and has compiled into itself) changes in another file: after an edit to, say, the
    controller, the cached simulation loop would still run the old controller. Keying the whole
    cache on the package's sources makes any edit recompile everything once.

    ``NUMBA_CACHE_DIR`` (a cluster's shared or node-local folder) chooses where the cache lives,
    not whether it is keyed: the folder is ``$NUMBA_CACHE_DIR/aeromanip-HASH``, so edited sources
    never run stale compiled code there either."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return str(Path(user) / f"aeromanip-{SOURCE_HASH}")
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "aeromanip"
    return str(base / f"numba-{SOURCE_HASH}")


numba.config.CACHE_DIR = _source_keyed_cache_dir()
_fast_inline.apply()  # before anything compiles: halves a cold compile (see the module)

kernel = njit(cache=True, inline="always", _nrt=False, error_model="numpy")
block = njit(cache=True, _nrt=False, error_model="numpy")
entry = njit(cache=True, _nrt=False, error_model="numpy")

if numba.config.ENABLE_CUDASIM:
    # The CUDA simulator (NUMBA_ENABLE_CUDASIM=1, sim/gpu.py) runs a kernel as Python, so its
    # callees must be Python too: a compiled function cannot take the simulator's arrays. The
    # core is then the plain Python that NUMBA_DISABLE_JIT=1 runs, for this process only.
    def _plain(f):
        return f

    kernel = block = entry = _plain


F = TypeVar("F")

# a module's globals -> a copy with every compiled function replaced by its plain version
_PLAIN_GLOBALS: dict[int, dict[str, Any]] = {}
_PLAIN: dict[Any, Any] = {}


def python_of(f: F) -> F:
    """``f``'s own Python code, run by the interpreter, with every compiled function it calls
    (through its module's globals) also its Python code: calling it compiles nothing and loads
    nothing from numba's cache. For the few calls the Python side makes per run (a plan's
    inverse kinematics, the hover trim, mass properties): compiling those took about 8 s of a
    cold run's CPU (issue 13), against microseconds to milliseconds interpreted. The same
    operations in the same order on the same libm, so the same numbers (tests/test_coldstart.py
    compares them bit for bit). A function that is not compiled (``NUMBA_DISABLE_JIT=1``) is
    returned as it is."""
    py = getattr(f, "py_func", None)
    if py is None:
        return f
    done = _PLAIN.get(f)
    if done is not None:
        return done
    g = py.__globals__
    fill = id(g) not in _PLAIN_GLOBALS
    shadow = _PLAIN_GLOBALS.setdefault(id(g), dict(g))
    # the function holds the shadow itself, filled below: names resolve when it runs, so
    # functions that call each other (or a module reached again) see the finished table
    done = _PLAIN[f] = types.FunctionType(py.__code__, shadow, py.__name__, py.__defaults__, py.__closure__)
    done.__kwdefaults__ = py.__kwdefaults__
    done.__doc__, done.__qualname__, done.__module__ = py.__doc__, py.__qualname__, py.__module__
    if fill:
        for k, v in g.items():
            if hasattr(v, "py_func"):
                shadow[k] = python_of(v)
    return done  # type: ignore[return-value]


def compiled_or_python(f: F) -> F:
    """``f`` itself where calling it compiles nothing (compiled in this process, or in numba's
    cache: :func:`is_compiled_or_cached`), else :func:`python_of` ``f``: for a loop over a log's
    rows on the Python side (the derived signals of a run file), where a compile of its own would
    cost seconds of a cold start (``chain_fk``: 3 s) and the interpreter about 50 us a row."""
    return f if is_compiled_or_cached(f) else python_of(f)


log = logging.getLogger("aeromanip.jit")

# What the notice promises, s of wall time: a cold `aeromanip run grab` on the project's 2-core
# machine, bench/bench_coldstart.py (2026-12-22): 21 s with its compile spread over both cores
# (aeromanip._parallel_compile), about 33 s in one process. A rough figure: a faster machine or
# more cores take less, a loaded machine more.
COLD_COMPILE_S = 33
COLD_COMPILE_PARALLEL_S = 21


def is_compiled_or_cached(dispatcher) -> bool:
    """Whether calling ``dispatcher`` will not compile: it has a compiled signature in this
    process, or numba's cache folder holds its index file (one ``stat``, no loading). A function
    that is not a numba dispatcher (``NUMBA_DISABLE_JIT=1``) never compiles."""
    if getattr(dispatcher, "signatures", None):
        return True
    try:
        index = dispatcher._cache._cache_file._index_path  # numba's FunctionCache (internals)
    except AttributeError:
        return True  # not a cached dispatcher, or numba's internals changed: claim nothing
    return os.path.exists(index)


def announce_compile(dispatcher, seconds: float | None = None, parallel: bool = False) -> bool:
    """Say "compiling the core once (about N s) ..." on the ``aeromanip.jit`` logger when
    ``dispatcher`` is about to compile (a cold cache); returns whether it said so. ``seconds``:
    the figure to say (default: :data:`COLD_COMPILE_PARALLEL_S` where ``parallel`` (the caller
    has a plan for :mod:`aeromanip._parallel_compile`) and helpers can run here, else
    :data:`COLD_COMPILE_S`)."""
    if is_compiled_or_cached(dispatcher):
        return False
    if seconds is None:
        from aeromanip._parallel_compile import available

        seconds = COLD_COMPILE_PARALLEL_S if parallel and available() else COLD_COMPILE_S
    log.info("compiling the core once (about %d s) ...", round(seconds))
    return True
