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
import pytest
from numba import njit, prange
from numba.core import errors, untyped_passes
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


PTX_PROBE = r"""
import hashlib, json, re
from numba import cuda, types
from aeromanip import _fast_inline
from aeromanip.sim import gpu
from aeromanip.sim.integrator import rk4_step_paper_planar

def step_kernel(x, f_cmd, tau_j, dist, par, kbuf):
    if cuda.grid(1) == 0:
        rk4_step_paper_planar(x, f_cmd, tau_j, dist, par, 1e-3, kbuf)

a1 = types.Array(types.float64, 1, "C")
with gpu._target_cc((9, 0)):
    ptx, _ = cuda.compile_ptx(step_kernel, (a1, a1, a1, a1, a1, types.Array(types.float64, 2, "C")), cc=(9, 0))
ptx = re.sub(r"B[0-9]+v[0-9]+B", "B#v#B", ptx)
# numba's environment declarations come out in the order their functions were built: compared as a set
env = ".common .global .align 8 .u64 _ZN08NumbaEnv"
code = "\n".join(line for line in ptx.splitlines() if not line.startswith(env))
envs = "\n".join(sorted(line for line in ptx.splitlines() if line.startswith(env)))
print(json.dumps({"applied": "numba-cuda" in _fast_inline._INSTALLED, "n": len(ptx),
                  "code": hashlib.sha256(code.encode()).hexdigest(), "env": hashlib.sha256(envs.encode()).hexdigest()}))
"""


def _both_ways(script: str, tmp_path: Path, *args: str) -> dict[str, dict]:
    """``script``'s JSON line with the change off ("0") and on ("1"), two processes, fresh caches."""
    procs = {}
    for flag in ("0", "1"):
        env = dict(
            os.environ,
            AEROMANIP_FAST_INLINE=flag,
            NUMBA_CACHE_DIR=str(tmp_path / f"cache{flag}"),
            PYTHONPATH=str(ROOT / "src"),
        )
        procs[flag] = subprocess.Popen(
            [sys.executable, "-c", script, *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    out = {}
    for flag, p in procs.items():
        stdout, stderr = p.communicate(timeout=900)
        assert p.returncode == 0, stderr
        out[flag] = json.loads(stdout.strip().splitlines()[-1])
    return out


def test_applied_on_the_installed_numba() -> None:
    """If numba's inliner changes shape the patch steps aside; this says so, since the cold start
    then doubles (issue 13)."""
    assert _fast_inline.applied


def test_same_machine_code_with_and_without(tmp_path: Path) -> None:
    out = _both_ways(PROBE, tmp_path, str(ROOT / "tests"))
    assert out["0"]["applied"] is False and out["1"]["applied"] is True
    assert out["0"]["n_asm"] > 50_000  # the whole inlined RK4 step, not a stub
    assert out["0"]["asm"] == out["1"]["asm"]
    assert out["0"]["x"] == out["1"]["x"]


def test_same_ptx_with_and_without(tmp_path: Path) -> None:
    """numba-cuda's inliner (sim/gpu.py applies the change there): the RK4 step as a device
    function compiles to the same PTX, up to numba's uid counters and the order of its
    environment declarations."""
    pytest.importorskip("numba_cuda", reason="numba-cuda not installed (pip install aeromanip[gpu])")
    from numba.cuda.cudadrv import nvvm

    if not nvvm.is_available():
        pytest.skip("libNVVM not found (the nvidia-nvvm wheel, in the gpu extra)")
    out = _both_ways(PTX_PROBE, tmp_path)
    assert out["0"]["applied"] is False and out["1"]["applied"] is True
    assert out["0"]["n"] > 100_000  # the whole step, not a stub
    assert out["0"]["code"] == out["1"]["code"]
    assert out["0"]["env"] == out["1"]["env"]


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
    assert not _fast_inline._INSTALLED["numba"].untyped_ir


def test_a_failed_compile_leaves_no_state() -> None:
    ns = _probe_namespace(1.0)
    exec("def leaf(x):\n    return x + K\n", ns)
    exec("def broken(x):\n    return kleaf(x) + 'a'\n", ns)
    ns["kleaf"] = njit(inline="always")(ns["leaf"])
    with pytest.raises(errors.TypingError):
        njit(ns["broken"])(1.0)
    state = _fast_inline._INSTALLED["numba"]
    assert state.depth == 0 and not state.untyped_ir and not state.sharing and not state.scope_memos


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


def test_numba_cudas_inliner_has_the_shape_too() -> None:
    """numba-cuda (the gpu extra) compiles the core as device functions with its own copy of the
    inliner; sim/gpu.py applies the same change there (the PTX tests in test_gpu.py run with it)."""
    pytest.importorskip("numba_cuda", reason="numba-cuda not installed (pip install aeromanip[gpu])")
    assert _fast_inline.apply_cuda()
    from numba.cuda.core import inline_closurecall as cuda_icc

    assert cuda_icc.InlineWorker.inline_ir.__name__ == "inline_ir_shared"


def test_two_calls_in_one_prange_body_compile_as_in_numba() -> None:
    """Each call site's inlined variables get their own names: with one shared prefix parfors took
    the second site's for SSA versions of the first's ("Overwrite of parallel loop index")."""
    ns = _probe_namespace(0.0)
    ns["prange"] = prange
    exec("def leaf(x):\n    y = x * 2.0\n    return y\n", ns)
    ns["kleaf"] = njit(inline="always")(ns["leaf"])
    exec("def par(a, b):\n    for i in prange(a.size):\n        a[i] = kleaf(i) + kleaf(b[i])\n    return a\n", ns)
    b = np.arange(8.0)
    np.testing.assert_array_equal(njit(parallel=True)(ns["par"])(np.zeros(8), b), 2.0 * np.arange(8.0) + 2.0 * b)


def test_call_sites_get_distinct_variables(monkeypatch) -> None:
    ns = _probe_namespace(0.0)
    exec("def leaf(x):\n    y = x * 2.0\n    return y\n", ns)
    ns["kleaf"] = njit(inline="always")(ns["leaf"])
    exec("def ser(a):\n    return kleaf(a) + kleaf(a + 1.0)\n", ns)
    seen = {}
    run_pass = untyped_passes.InlineInlinables.run_pass

    def spy(self, state):
        out = run_pass(self, state)
        if state.func_id.func_name == "ser":
            scope = next(iter(state.func_ir.blocks.values())).scope
            seen["names"] = sorted(n for n in scope.localvars._con if n.startswith("leaf") and n.endswith("_y"))
            seen["versions"] = {k: v for k, v in scope.var_redefinitions.items() if k.startswith("leaf")}
        return out

    monkeypatch.setattr(untyped_passes.InlineInlinables, "run_pass", spy)
    assert njit(ns["ser"])(1.0) == 6.0
    assert len(seen["names"]) == 2 and not seen["versions"]


def test_callers_with_other_rewrite_flags_get_numbas_results() -> None:
    """Callers with and without rewrites (dead-branch pruning) get numba's own results: the memo
    lives within one inlining pass and is keyed on the flags that shape the callee's IR."""
    ns = _probe_namespace(0.0)
    exec("def leaf(x):\n    if K > 0.0:\n        return x + 'a'\n    return x\n", ns)
    ns["kleaf"] = njit(inline="always")(ns["leaf"])
    exec("def plain(x):\n    return kleaf(x)\n", ns)
    assert njit(ns["plain"])(1.0) == 1.0  # the string branch pruned (K = 0) before typing
    with pytest.raises(errors.TypingError):
        njit(no_rewrites=True)(ns["plain"])(1.0)  # numba's own result: no pruning, a typing error
