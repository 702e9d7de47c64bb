"""Draws of a campaign's uncertain fields and noise seeds, independent of how runs are chunked.

Every vary gets its own generator, keyed by the master seed and the vary's column name
(``target:field``, not its position in the file), and draws the values of all runs at once; run
``i`` takes element ``i``.
So a run's draws do not depend on the chunk it lands in, on the worker, or on the other varies.
Run ``i`` of every controller uses the same draws and the same noise seed (common random numbers:
the controllers are compared on the same plants, noise and gusts).
"""

from __future__ import annotations

import copy
import functools
import zlib
from typing import Any

import numpy as np

from aeromanip.campaign.spec import CampaignSpec, Vary, thaw

_SEEDS = 0
_DRAWS = 1


@functools.lru_cache(maxsize=4)
def _run_seeds(master: int, runs: int) -> np.ndarray:
    s = np.random.default_rng([master, _SEEDS]).integers(0, 2**53, size=runs, dtype=np.int64)
    s.setflags(write=False)
    return s


def run_seeds(master: int, runs: int) -> np.ndarray:
    """Noise seeds of runs ``0 .. runs-1``: 53-bit integers (exact in the loop's float settings)."""
    return _run_seeds(master, runs)


def draw(vary: Vary, master: int, runs: int) -> np.ndarray:
    """The draws of ``vary`` for runs ``0 .. runs-1`` (floats, or the choice values)."""
    key = zlib.crc32(vary.column.encode())
    rng = np.random.default_rng([master, _DRAWS, key])
    if vary.dist == "uniform":
        return rng.uniform(vary.low, vary.high, size=runs)
    if vary.dist == "normal":
        x = rng.normal(vary.mean, vary.std, size=runs)
        return np.clip(x, *vary.clip) if vary.clip is not None else x
    idx = rng.choice(len(vary.values), size=runs, p=None if vary.weights is None else np.asarray(vary.weights))
    values = np.empty(len(vary.values), dtype=object)
    values[:] = list(vary.values)
    out = values[idx]
    return out.astype(float) if vary.kind == "float" else out


def all_draws(spec: CampaignSpec) -> dict[str, np.ndarray]:
    """Column name -> draws of every vary, for all runs (computed once per process and spec)."""
    return _all_draws(spec.seed, spec.runs, spec.varies)


@functools.lru_cache(maxsize=4)
def _all_draws(seed: int, runs: int, varies: tuple[Vary, ...]) -> dict[str, np.ndarray]:
    out = {v.column: draw(v, seed, runs) for v in varies}
    for a in out.values():
        a.setflags(write=False)  # shared between the chunks of this process
    return out


def applied(nominal: Any, vary: Vary, value: Any) -> Any:
    """The field's value for a draw: the draw itself, nominal * (1 + draw) or nominal + draw,
    element by element over a list."""
    if vary.mode == "absolute":
        return value.item() if isinstance(value, np.generic) else value
    if isinstance(nominal, list):
        return [applied(n, vary, value) for n in nominal]
    v = float(value)
    return float(nominal) * (1.0 + v) if vary.mode == "relative" else float(nominal) + v


def apply_to_document(doc: dict, vary: Vary, value: Any, scenario: bool) -> None:
    """Set the varied field in a config (or, ``scenario=True``, scenario) document, in place."""
    keys = vary.path[1:] if scenario else vary.path
    node = doc
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    last = keys[-1]
    if node.get(last) is None:  # a field left to its default: start from the resolved nominal value
        node[last] = thaw(vary.nominal)
    if not vary.index:
        node[last] = applied(node.get(last), vary, value)
        return
    node[last] = copy.deepcopy(node[last])
    cur = node[last]
    for i in vary.index[:-1]:
        cur = cur[i]
    cur[vary.index[-1]] = applied(cur[vary.index[-1]], vary, value)
