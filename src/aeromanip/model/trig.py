"""Sine and cosine of one angle in plain arithmetic, for the plant's joint angles.

The planar plant pass takes one ``sin, cos`` per joint and RK4 stage. As libm calls they were a
third of the lane engine's RK4 step (sim/lanes.py), and a call inside a loop over the lanes
keeps the compiler from packing it. :func:`sincos_poly` is the same computation as fdlibm's
``sin``/``cos`` (Sun Microsystems, 1993; FreeBSD's ``e_rem_pio2.c``, ``k_sin.c``, ``k_cos.c``),
written without calls, branches or integer conversions, so a loop over lanes vectorises:

* argument reduction ``x = n pi/2 + (y0 + y1)`` by Cody-Waite with ``pi/2`` split in three
  parts (fdlibm's first two rounds, always both: exact to about 118 bits for ``|x| < 2^19 pi/2``);
* ``n`` rounded by the ``1.5 * 2^52`` trick and its quadrant ``n mod 4`` kept as a double
  (no conversion to integers, no ``floor``: neither packs on AVX2 nor exists on CUDA alike);
* fdlibm's minimax kernels on ``[-pi/4, pi/4]``, with the tail ``y1``;
* the quadrant's swap and signs as exact products with 0, 1 and -1 (no branches).

The result is within one unit in the last place of the exact value (fdlibm's bound; checked
against libm and against exact values in tests/test_trig.py), but it is not libm's value bit for
bit: a run's numbers move at that level against libm (the README's *Performance* section says how
much the paper vehicle's metrics moved). :func:`sincos_inline` (and its compiled twin
:func:`sincos`) adds the large-argument branch: beyond :data:`REDUCTION_LIMIT` it calls libm, so
any finite angle gets a correct result; infinities and NaN give NaN, as libm does.
"""

from __future__ import annotations

import math

from aeromanip._jit import block, kernel

REDUCTION_LIMIT = 1.0e5  # rad; the two-round reduction is exact far beyond (|n| < 2^20)

_INVPIO2 = 6.36619772367581382433e-01  # 0x3FE45F30 6DC9C883
_PIO2_1 = 1.57079632673412561417e00  # 0x3FF921FB 54400000: first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11  # 0x3DD0B461 1A626331: pi/2 - _PIO2_1
_PIO2_2 = 6.07710050630396597660e-11  # 0x3DD0B461 1A600000: next 33 bits
_PIO2_2T = 2.02226624879595063154e-21  # 0x3BA3198A 2E037073: pi/2 - _PIO2_1 - _PIO2_2
_ROUND = 6755399441055744.0  # 1.5 * 2^52: (v + _ROUND) - _ROUND rounds v to the nearest integer

_S1 = -1.66666666666666324348e-01  # 0xBFC55555 55555549
_S2 = 8.33333333332248946124e-03  # 0x3F811111 1110F8A6
_S3 = -1.98412698298579493134e-04  # 0xBF2A01A0 19C161D5
_S4 = 2.75573137070700676789e-06  # 0x3EC71DE3 57B1FE7D
_S5 = -2.50507602534068634195e-08  # 0xBE5AE5E6 8A2B9CEB
_S6 = 1.58969099521155010221e-10  # 0x3DE5D93A 5ACFD57C

_C1 = 4.16666666666666019037e-02  # 0x3FA55555 5555554C
_C2 = -1.38888888888741095749e-03  # 0xBF56C16C 16C15177
_C3 = 2.48015872894767294178e-05  # 0x3EFA01A0 19CB1590
_C4 = -2.75573143513906633035e-07  # 0xBE927E4F 809C52AD
_C5 = 2.08757232129817482790e-09  # 0x3E21EE9E BDB4B1C4
_C6 = -1.13596475577881948265e-11  # 0xBDA8FAE9 BE8838D4


@kernel
def sincos_poly(x: float) -> tuple[float, float]:
    """``(sin x, cos x)`` for ``|x| <= REDUCTION_LIMIT`` in arithmetic only (module docstring)."""
    fn = (x * _INVPIO2 + _ROUND) - _ROUND
    # e_rem_pio2's medium case, both rounds
    t = x - fn * _PIO2_1
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    # k_sin (with the tail) and k_cos
    z = y0 * y0
    v = z * y0
    zz = z * z
    # the polynomials by Estrin's scheme rather than Horner's: a shorter chain of dependent
    # operations (this is latency-bound in scalar code); their rounding sits some 2^-20 below
    # the result's last place
    rs = (_S2 + z * _S3) + zz * ((_S4 + z * _S5) + zz * _S6)
    s = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * _S1)
    rc = z * ((_C1 + z * _C2) + zz * _C3) + (zz * zz) * ((_C4 + z * _C5) + zz * _C6)
    hz = 0.5 * z
    w1 = 1.0 - hz
    c = w1 + (((1.0 - w1) - hz) + (z * rc - y0 * y1))
    # quadrant n mod 4 = 2 hi + odd, all in doubles (exact for |n| < 2^51): n - 4 rint(n / 4) is
    # in -2..2. No floor (numba types math.floor as an integer, and doubles to 64-bit integers
    # are not packed on AVX2; np.floor does not exist on CUDA) and no selects (they became
    # branches in scalar code, which random angles mispredict): products with 0, 1 and -1
    rem = fn - 4.0 * ((0.25 * fn + _ROUND) - _ROUND)
    quad = rem + 4.0 * (rem < 0.0)
    hi = 1.0 * (quad >= 2.0)
    odd = quad - 2.0 * hi
    sin_r = (1.0 - odd) * s + odd * c
    cos_r = (1.0 - odd) * c + odd * s
    return (1.0 - 2.0 * hi) * sin_r, ((1.0 - 2.0 * hi) * (1.0 - 2.0 * odd)) * cos_r


@kernel
def sincos_inline(x: float) -> tuple[float, float]:
    """``(sin x, cos x)``: :func:`sincos_poly`, libm beyond ``REDUCTION_LIMIT`` (within one ulp;
    NaN for infinities and NaN), inlined: for the plant's and the controllers' joint angles,
    which sit in the step's chain of dependent operations."""
    if abs(x) > REDUCTION_LIMIT:
        return math.sin(x), math.cos(x)
    return sincos_poly(x)


# the same compiled once and called, for callers that are many but not on the step's critical
# path (the Box-Muller draws of single deviates): inlined into each, it cost a cold start 1.4 s
@block
def sincos(x: float) -> tuple[float, float]:
    """:func:`sincos_inline` as a function of its own: the same numbers."""
    return sincos_inline(x)
