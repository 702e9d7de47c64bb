"""Campaign draws: each distribution's moments, how a draw applies, independence of chunking."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeromanip.campaign.sampling import applied, draw, run_seeds
from aeromanip.campaign.spec import load_spec
from campaign_helpers import write_spec

N = 200_000


def _vary(tmp_path, body):
    return load_spec(write_spec(tmp_path, body, runs=N)).varies[0]


def test_uniform_moments(tmp_path):
    v = _vary(tmp_path, '[[vary]]\nfield = "load.mass"\ndist = "uniform"\nlow = 0.1\nhigh = 0.5\n')
    x = draw(v, 3, N)
    mean, var = 0.3, 0.4**2 / 12
    # sampling error of the mean: sqrt(var / N); of the variance: sqrt((mu4 - var^2) / N), mu4 = (b-a)^4 / 80
    assert abs(x.mean() - mean) < 5 * math.sqrt(var / N)
    assert abs(x.var() - var) < 5 * math.sqrt((0.4**4 / 80 - var**2) / N)
    assert x.min() >= 0.1 and x.max() < 0.5


def test_normal_moments(tmp_path):
    v = _vary(tmp_path, '[[vary]]\nfield = "body.mass"\ndist = "normal"\nmean = 0.02\nstd = 0.05\nmode = "relative"\n')
    x = draw(v, 3, N)
    assert abs(x.mean() - 0.02) < 5 * 0.05 / math.sqrt(N)
    assert abs(x.std() - 0.05) < 5 * 0.05 / math.sqrt(2 * N)


def _clipped_normal_moments(mu, s, lo, hi):
    """Mean and variance of clip(N(mu, s^2), lo, hi), in closed form."""
    a, b = (lo - mu) / s, (hi - mu) / s
    phi = lambda z: math.exp(-z * z / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    Phi = lambda z: 0.5 * (1 + math.erf(z / math.sqrt(2)))  # noqa: E731
    # E[Z; a<Z<b] = phi(a) - phi(b); E[Z^2; a<Z<b] = (Phi(b)-Phi(a)) + a phi(a) - b phi(b)
    p_in = Phi(b) - Phi(a)
    m1 = (phi(a) - phi(b)) + a * Phi(a) + b * (1 - Phi(b))
    m2 = p_in + a * phi(a) - b * phi(b) + a * a * Phi(a) + b * b * (1 - Phi(b))
    return mu + s * m1, s * s * (m2 - m1 * m1)


def test_clipped_normal_moments_and_bounds(tmp_path):
    v = _vary(tmp_path, '[[vary]]\nfield = "body.mass"\ndist = "normal"\nmean = 0.0\nstd = 0.1\n'
                        'clip = [-0.05, 0.15]\nmode = "relative"\n')
    x = draw(v, 11, N)
    mean, var = _clipped_normal_moments(0.0, 0.1, -0.05, 0.15)
    assert x.min() == -0.05 and x.max() == 0.15  # clipped onto the bounds, not resampled
    assert abs(x.mean() - mean) < 5 * math.sqrt(var / N)
    mu4 = np.mean((x - x.mean()) ** 4)  # the sampling error of the variance needs the fourth moment
    assert abs(x.var() - var) < 5 * math.sqrt((mu4 - var**2) / N)
    # the mass at the lower bound is Phi(-0.5)
    assert abs(np.mean(x == -0.05) - 0.5 * (1 + math.erf(-0.5 / math.sqrt(2)))) < 5 * math.sqrt(0.25 / N)


def test_choice_frequencies_follow_the_weights(tmp_path):
    v = _vary(tmp_path, '[[vary]]\nfield = "scenario.arm.elbow"\ndist = "choice"\nvalues = ["positive", "negative"]\n'
                        "weights = [3, 1]\n")
    x = draw(v, 5, N)
    p = np.mean(x == "positive")
    assert set(x) == {"positive", "negative"}
    assert abs(p - 0.75) < 5 * math.sqrt(0.75 * 0.25 / N)


def test_draws_do_not_depend_on_order_or_on_other_varies(tmp_path):
    a = '[[vary]]\nfield = "load.mass"\ndist = "uniform"\nlow = 0.1\nhigh = 0.5\n'
    b = '[[vary]]\nfield = "body.mass"\ndist = "normal"\nmean = 0.0\nstd = 0.1\nmode = "relative"\n'
    s1 = load_spec(write_spec(tmp_path, a + b, runs=50))
    s2 = load_spec(write_spec(tmp_path, b + a, runs=50))
    d1 = {v.column: draw(v, 1, 50) for v in s1.varies}
    d2 = {v.column: draw(v, 1, 50) for v in s2.varies}
    for k in d1:
        np.testing.assert_array_equal(d1[k], d2[k])
    assert not np.array_equal(draw(s1.varies[0], 1, 50), draw(s1.varies[0], 2, 50))  # the master seed matters


def test_run_seeds_are_distinct_exact_and_prefix_stable():
    s = run_seeds(42, 10_000)
    assert len(set(s.tolist())) == s.size
    assert np.all(s.astype(float).astype(np.int64) == s)  # exact as float (the loop's settings are floats)
    np.testing.assert_array_equal(run_seeds(42, 100), s[:100])


@pytest.mark.parametrize(
    ("mode", "nominal", "draw_", "expected"),
    [
        ("absolute", 3.0, 3.3, 3.3),
        ("relative", 3.0, 0.1, 3.3000000000000003),
        ("offset", 3.0, 0.25, 3.25),
        ("relative", [[1.0, 0.0], [0.0, 2.0]], -0.5, [[0.5, 0.0], [0.0, 1.0]]),
        ("offset", [1.0, 2.0], 0.5, [1.5, 2.5]),
    ],
)
def test_how_a_draw_applies(tmp_path, mode, nominal, draw_, expected):
    v = _vary(tmp_path, f'[[vary]]\nfield = "load.mass"\ndist = "uniform"\nlow = 0.1\nhigh = 0.5\nmode = "{mode}"\n')
    assert applied(nominal, v, draw_) == expected
