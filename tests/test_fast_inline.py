"""aeromanip._fast_inline: the faster numba-IR inliner compiles the same machine code.

The module memoises a callee's untyped IR within one top-level compile and copies an IR's
blocks with one memo; neither may change what is compiled. Checked here: it is in place on
the installed numba, a cold compile with it and without it (two processes, fresh caches)
gives the same assembly up to numba's function-uid counters, and the memo does not outlive a
compile (a global changed between two compiles is seen by the second).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from numba import njit
from numba.core import inline_closurecall as icc

import aeromanip._jit  # noqa: F401  (applies it, as on every import of the compiled core)
from aeromanip import _fast_inline

ROOT = Path(__file__).resolve().parent.parent

PROBE = r"""
import hashlib, json, re, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from aeromanip import _fast_inline
from aeromanip.sim.integrator import make_rk4_buffer, rk4_step_paper_planar
from test_rk4_exact import _setup
par, x, f_cmd, tau_j, dist = _setup("paper", True, 0.2, 1)
kbuf = make_rk4_buffer(x.size)
for _ in range(20):
    rk4_step_paper_planar(x, f_cmd, tau_j, dist, par, 1e-3, kbuf)
asm = next(iter(rk4_step_paper_planar.inspect_asm().values()))
# numba's function-uid counter ("B3v41B") differs with the number of functions built before
asm = re.sub(r"B[0-9]+v[0-9]+B", "B#v#B", asm)
print(json.dumps({"applied": _fast_inline.applied, "asm": hashlib.sha256(asm.encode()).hexdigest(),
                  "n_asm": len(asm), "x": x.tobytes().hex()}))
"""


def test_applied_on_the_installed_numba() -> None:
    """If numba's inliner changes shape the patch steps aside; this says so, since the cold start
    then doubles (issue 13)."""
    assert _fast_inline.applied


def test_same_machine_code_with_and_without(tmp_path: Path) -> None:
    procs = {}
    for flag in ("0", "1"):
        env = dict(
            os.environ,
            AEROMANIP_FAST_INLINE=flag,
            NUMBA_CACHE_DIR=str(tmp_path / f"cache{flag}"),
            PYTHONPATH=str(ROOT / "src"),
        )
        procs[flag] = subprocess.Popen(
            [sys.executable, "-c", PROBE, str(ROOT / "tests")],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    out = {}
    for flag, p in procs.items():
        stdout, stderr = p.communicate(timeout=600)
        assert p.returncode == 0, stderr
        out[flag] = json.loads(stdout.strip().splitlines()[-1])
    assert out["0"]["applied"] is False and out["1"]["applied"] is True
    assert out["0"]["n_asm"] > 50_000  # the whole inlined RK4 step, not a stub
    assert out["0"]["asm"] == out["1"]["asm"]
    assert out["0"]["x"] == out["1"]["x"]


def _probe_namespace(k: float) -> dict:
    # functions "defined in aeromanip", so the memo applies to them
    return {"__name__": "aeromanip._fast_inline_probe", "K": k, "njit": njit}


def test_a_callee_is_built_once_per_compile(monkeypatch) -> None:
    ns = _probe_namespace(1.0)
    exec("def leaf(x):\n    return x + K\n", ns)
    ns["kleaf"] = njit(inline="always")(ns["leaf"])
    exec("def caller(x):\n    return kleaf(x) * kleaf(x) + kleaf(2.0 * x)\n", ns)
    built = []
    run = icc.InlineWorker.run_untyped_passes

    def counting(self, func, *a, **k):
        built.append(func.__name__)
        return run(self, func, *a, **k)

    monkeypatch.setattr(icc.InlineWorker, "run_untyped_passes", counting)
    assert njit(ns["caller"])(1.0) == 2.0 * 2.0 + 3.0
    assert built == ["leaf"]  # three call sites, one IR


def test_the_memo_does_not_outlive_a_compile() -> None:
    ns = _probe_namespace(1.0)
    exec("def leaf(x):\n    return x + K\n", ns)
    ns["kleaf"] = njit(inline="always")(ns["leaf"])
    exec("def first(x):\n    return kleaf(x)\n", ns)
    exec("def second(x):\n    return kleaf(x) + 0.0\n", ns)
    assert njit(ns["first"])(1.0) == 2.0
    ns["K"] = 10.0  # numba freezes globals when it builds the IR: the second compile builds it anew
    assert njit(ns["second"])(1.0) == 11.0
    assert not _fast_inline._untyped_ir


def test_code_outside_aeromanip_is_inlined_by_numba_itself(monkeypatch) -> None:
    ns = {"__name__": "someone_elses_module", "K": 3.0}
    exec("def leaf(x):\n    return x + K\n", ns)
    ns["kleaf"] = njit(inline="always")(ns["leaf"])
    exec("def caller(x):\n    return kleaf(x) + kleaf(x)\n", ns)
    built = []
    run = icc.InlineWorker.run_untyped_passes

    def counting(self, func, *a, **k):
        built.append(func.__name__)
        return run(self, func, *a, **k)

    monkeypatch.setattr(icc.InlineWorker, "run_untyped_passes", counting)
    assert njit(ns["caller"])(np.float64(1.0)) == 8.0
    assert built == ["leaf", "leaf"]  # numba's behaviour: once per call site


def test_the_shape_check_refuses_an_unknown_inliner() -> None:
    class Other:
        copy = None

    assert not _fast_inline._expected_shape(Other)
    assert _fast_inline.apply()  # already in place: applying again changes nothing
    assert icc.InlineWorker.inline_ir.__name__ == "inline_ir_shared"
