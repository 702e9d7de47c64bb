"""model/trig.py: sine and cosine in arithmetic (fdlibm's algorithm), against exact values and libm."""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
from numba import njit

from aeromanip._jit import python_of
from aeromanip.model.trig import REDUCTION_LIMIT, sincos, sincos_inline, sincos_poly


@njit(cache=False, error_model="numpy")
def _eval(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = sincos(x[i])


@njit(cache=False, error_model="numpy")
def _eval_poly_loop(x, s, c):
    # the shape of the lane engine's loop: no branch, no call, so the compiler packs it
    for i in range(x.shape[0]):
        s[i], c[i] = sincos_poly(x[i])


@njit(cache=False, error_model="numpy")
def _eval_inline(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = sincos_inline(x[i])


def _compiled(x):
    s = np.empty_like(x)
    c = np.empty_like(x)
    _eval(x, s, c)
    return s, c


def _exact(x: float) -> tuple[float, float]:
    """sin, cos of the double ``x`` to 60 digits (Taylor series after reduction by a 60-digit pi)."""
    getcontext().prec = 70
    pi = Decimal("3.14159265358979323846264338327950288419716939937510582097494459230781640628620899")
    d = Decimal(x)
    k = (d / (2 * pi)).to_integral_value()
    r = d - k * 2 * pi
    term_s, term_c = r, Decimal(1)
    s, c = term_s, term_c
    r2 = r * r
    for n in range(1, 60):
        term_s = -term_s * r2 / ((2 * n) * (2 * n + 1))
        term_c = -term_c * r2 / ((2 * n - 1) * (2 * n))
        s += term_s
        c += term_c
    return float(s), float(c)


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b) / np.spacing(np.maximum(np.abs(b), 1e-300))


@pytest.mark.parametrize("lo, hi", [(-1.0, 1.0), (-10.0, 10.0), (0.0, 2 * math.pi), (-1e3, 1e3), (-1e5, 1e5)])
def test_within_one_ulp_of_libm(lo, hi):
    x = np.random.default_rng(3).uniform(lo, hi, 100_000)
    s, c = _compiled(x)
    assert _ulps(s, np.sin(x)).max() <= 1.0
    assert _ulps(c, np.cos(x)).max() <= 1.0
    # libm is nearly correctly rounded: most results are its own
    assert np.mean(s == np.sin(x)) > 0.9 and np.mean(c == np.cos(x)) > 0.9


def test_against_exact_values():
    rng = np.random.default_rng(5)
    xs = np.concatenate([rng.uniform(-4.0, 4.0, 150), rng.uniform(-1e4, 1e4, 50),
                         [0.5 * math.pi, math.pi, 1.5 * math.pi, 2 * math.pi, -math.pi, 1e-8, 0.785398, 0.7854]])
    s, c = _compiled(xs)
    exact = np.array([_exact(float(x)) for x in xs])
    # fdlibm's bound is < 1 ulp; near multiples of pi/2 the tiny result's ulp is tiny
    # too, so the absolute error is checked there against the argument's own rounding
    err_s = np.abs(s - exact[:, 0])
    err_c = np.abs(c - exact[:, 1])
    assert np.all(err_s <= np.maximum(np.spacing(np.abs(exact[:, 0])), 1e-32))
    assert np.all(err_c <= np.maximum(np.spacing(np.abs(exact[:, 1])), 1e-32))


def test_exact_points_and_symmetry():
    s, c = _compiled(np.array([0.0, 1e-300, -0.3, 0.3]))
    assert (s[0], c[0]) == (0.0, 1.0)
    assert (s[1], c[1]) == (1e-300, 1.0)
    assert s[2] == -s[3] and c[2] == c[3]


def test_large_and_non_finite_arguments_take_libm():
    x = np.array([REDUCTION_LIMIT * 1.01, -3e7, 1e300, np.inf, -np.inf, np.nan])
    s, c = _compiled(x)
    assert np.array_equal(s[:3], np.sin(x[:3])) and np.array_equal(c[:3], np.cos(x[:3]))
    assert np.all(np.isnan(s[3:])) and np.all(np.isnan(c[3:]))


def test_packed_loop_and_python_give_the_same_numbers():
    x = np.random.default_rng(7).uniform(-20.0, 20.0, 4099)
    s, c = _compiled(x)
    sp = np.empty_like(x)
    cp = np.empty_like(x)
    _eval_poly_loop(x, sp, cp)
    assert np.array_equal(s, sp) and np.array_equal(c, cp)
    _eval_inline(x, sp, cp)
    assert np.array_equal(s, sp) and np.array_equal(c, cp)
    py = python_of(sincos)
    assert all(py(float(v)) == (a, b) for v, a, b in zip(x[:300], s[:300], c[:300], strict=True))
