"""Counter-based random numbers for the compiled loop: reproducible, per run, order-free.

Sample ``k`` of stream ``s`` under seed ``seed`` is a pure function of the three: the key
``mix(seed + G) ^ (s * C)`` indexes a SplitMix64 sequence ``mix(key + (k + 1) G)``,
so a run draws the same numbers whether it runs alone, in a batch or in any chunk on any
worker, and no generator state is shared between runs. (SplitMix64 is the seeding generator
of xoshiro; its output passes BigCrush, and as a counter-based hash it needs no state.)
Normal deviates come from the Box-Muller transform of two uniforms; its sine and cosine are
model/trig.py's (the angle is in (0, 2 pi), where ``sincos`` is ``sincos_poly``): arithmetic, so
that :func:`normal_pairs_into` packs several pairs into vector instructions with ``sincos_poly``
inlined, while the single draws call the compiled ``sincos`` (cheaper to compile) for the same
numbers.
"""

from __future__ import annotations

import math

import numpy as np

from aeromanip._jit import block, kernel
from aeromanip.model.trig import sincos, sincos_poly

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_STREAM = np.uint64(0xD1B54A32D192ED03)


@kernel
def _mix(z):
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@kernel
def uniform(seed: int, stream: int, k: int) -> float:
    """A uniform deviate in (0, 1) for (seed, stream, counter)."""
    key = _mix(np.uint64(seed) + _GOLDEN) ^ (np.uint64(stream) * _STREAM)
    z = _mix(key + (np.uint64(k) + np.uint64(1)) * _GOLDEN)
    return ((z >> _S11) + np.uint64(1)) * (1.0 / 9007199254740994.0)


@kernel
def normal(seed: int, stream: int, k: int) -> float:
    """A standard normal deviate for (seed, stream, counter) by Box-Muller."""
    u1 = uniform(seed, stream, 2 * k)
    u2 = uniform(seed, stream, 2 * k + 1)
    return math.sqrt(-2.0 * math.log(u1)) * sincos(2.0 * math.pi * u2)[1]


@kernel
def normal_pair(seed: int, stream: int, k: int):
    """Two independent standard normal deviates for (seed, stream, counter): both outputs of the
    Box-Muller transform of the uniforms :func:`normal` uses (the first equals ``normal``), so
    two noise channels cost one logarithm and one square root."""
    u1 = uniform(seed, stream, 2 * k)
    u2 = uniform(seed, stream, 2 * k + 1)
    r = math.sqrt(-2.0 * math.log(u1))
    s, c = sincos(2.0 * math.pi * u2)
    return r * c, r * s


@kernel
def normal_pairs_into(seed: int, stream0: int, k: int, n: int, out: np.ndarray) -> None:
    """:func:`normal_pair` of streams ``stream0 + 2 p``, ``p = 0 .. n - 1``, at counter ``k`` into
    ``out[2 p], out[2 p + 1]``: the same operations, so the same numbers, in three loops over the
    pairs (the hashes; the logarithms, libm calls; the square roots and sincos) so that the first
    and the last are packed. One pair alone is a chain of dependent operations (about 40 ns);
    eight packed cost a fraction of eight in turn."""
    for p in range(n):
        out[2 * p] = uniform(seed, stream0 + 2 * p, 2 * k)
        out[2 * p + 1] = uniform(seed, stream0 + 2 * p, 2 * k + 1)
    for p in range(n):
        out[2 * p] = -2.0 * math.log(out[2 * p])
    for p in range(n):
        r = math.sqrt(out[2 * p])
        s, c = sincos_poly(2.0 * math.pi * out[2 * p + 1])
        out[2 * p] = r * c
        out[2 * p + 1] = r * s


@block
def normal_pair_call(seed: int, stream: int, k: int):
    """:func:`normal_pair` compiled once as a function of its own, for a caller that draws many
    pairs (the sensor model's eight): inlined, each pair is two hashes, a log, a sqrt and a sincos
    more for the compiler; called, a few nanoseconds against the draw's hundreds. The same
    operations, so the same numbers."""
    return normal_pair(seed, stream, k)
