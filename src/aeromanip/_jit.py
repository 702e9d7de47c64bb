"""The two ways the compiled core is compiled.

``kernel``: small pure helpers over scalars, tuples and arrays. They are inlined into their
callers at numba-IR level: a numba-to-numba call that builds array views costs tens of
nanoseconds (view construction and reference counting), more than the arithmetic inside.

``entry``: functions called from Python or forming a loop body (a plant derivative, an
integrator step, a rollout). Cached on disk so that a warm start does not recompile.

Both are compiled without numba's runtime (``_nrt=False``): the core never allocates, and
without the runtime the compiler refuses any code that would, so "allocation-free in the step"
is checked at compile time. It also drops the atomic reference counting on array arguments,
which measured 40 % of a plant evaluation (175 ns -> 108 ns, bench/bench_plant.py). Both run
as plain Python under ``NUMBA_DISABLE_JIT=1``.
"""

from numba import njit

kernel = njit(cache=True, inline="always", _nrt=False)
entry = njit(cache=True, _nrt=False)
