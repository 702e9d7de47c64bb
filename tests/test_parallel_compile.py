"""The cold start's compile spread over processes (aeromanip._parallel_compile).

The scheduler and the helpers are checked on tiny cached functions in a temporary cache (a
callee and its caller, a job whose helper fails); the plans of the simulation loops end to end:
a cold run in a fresh cache whose own process compiles none of the planned parts, with the
numbers of this process's run bit for bit.
"""

from __future__ import annotations

import importlib.util
import inspect
import json
import logging
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from aeromanip import _jit
from aeromanip import _parallel_compile as P
from aeromanip.sim import loop as S

TINY = """
from numba import njit


@njit(cache=True)
def leaf(x):
    return 2.0 * x


@njit(cache=True)
def caller(x):
    return leaf(x) + 1.0
"""


def _tiny_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, on_path: bool = True):
    """A module of two cached functions (``caller`` calls ``leaf``), its cache under ``tmp_path``;
    ``on_path``: whether a helper process can import it (PYTHONPATH)."""
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    src = tmp_path / "mods" / f"{name}.py"
    src.parent.mkdir(exist_ok=True)
    src.write_text(TINY)
    if on_path:
        monkeypatch.setenv("PYTHONPATH", str(src.parent))
    spec = importlib.util.spec_from_file_location(name, src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    if on_path:
        monkeypatch.setitem(sys.modules, name, mod)
    return mod


def _plan(mod) -> tuple[P.Job, ...]:
    f8 = (numba.float64,)
    return (P.Job("leaf", 1.0, ((mod.leaf, f8),)), P.Job("caller", 1.0, ((mod.caller, f8),), after=("leaf",)))


def test_the_longest_chain_after_a_job_goes_first_then_its_weight() -> None:
    """A heavy job only the last one waits for comes after the parts of the chain before it."""
    none = ()
    plan = (
        P.Job("part_a", 2.0, none),
        P.Job("part_b", 6.0, none),
        P.Job("plant", 7.0, none),
        P.Job("tick", 3.0, none, after=("part_a", "part_b")),
        P.Job("loop", 4.0, none, after=("tick", "plant")),
        P.Job("alone", 9.0, none),
    )
    r = P.ranks(plan)
    assert r == {"part_a": (7.0, 2.0), "part_b": (7.0, 6.0), "plant": (4.0, 7.0), "tick": (4.0, 3.0),
                 "loop": (0.0, 4.0), "alone": (0.0, 9.0)}
    ready = sorted(("part_a", "part_b", "plant", "alone"), key=r.get, reverse=True)
    assert ready == ["part_b", "part_a", "plant", "alone"]


@pytest.mark.parametrize(("value", "expected"), [("3", 3), ("1", 1), ("0", 1), ("-2", 1)])
def test_the_number_of_processes_follows_the_environment(monkeypatch, value, expected) -> None:
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", value)
    assert P.processes() == expected


def test_a_bad_number_of_processes_means_one_with_a_warning(monkeypatch, caplog) -> None:
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "many")
    with caplog.at_level(logging.WARNING, logger="aeromanip.jit"):
        assert P.processes() == 1
    assert "AEROMANIP_COMPILE_JOBS='many' is not an integer" in caplog.text


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="Linux only")
def test_unset_the_number_of_processes_is_the_cpus_this_process_may_use_at_most_4(monkeypatch) -> None:
    monkeypatch.delenv("AEROMANIP_COMPILE_JOBS", raising=False)
    monkeypatch.setattr(P, "_cpu_quota", lambda: 1 << 16)
    assert P.processes() == min(len(os.sched_getaffinity(0)), 4)


def test_a_cpu_quota_caps_the_processes(monkeypatch) -> None:
    monkeypatch.delenv("AEROMANIP_COMPILE_JOBS", raising=False)
    monkeypatch.setattr(P, "_cpu_quota", lambda: 1)
    assert P.processes() == 1
    assert not P.available()


def test_independent_jobs_are_all_waited_for(tmp_path, monkeypatch) -> None:
    """Two jobs no job waits for: both are compiled before precompile returns (none is cut short
    when the last one has been handed out)."""
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "2")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_free")
    f8 = (numba.float64,)
    plan = (P.Job("leaf", 1.0, ((mod.leaf, f8),)), P.Job("caller", 1.0, ((mod.caller, f8),)))
    assert P.precompile(plan) == 2
    assert _jit.is_compiled_or_cached(mod.leaf) and _jit.is_compiled_or_cached(mod.caller)


def test_idle_helpers_exit_at_once_when_their_input_closes(tmp_path, monkeypatch) -> None:
    """At the end every helper is idle: closing its input ends it with status 0, by itself (not
    killed), and without the interpreter's clean-up (an atexit handler in the helper never runs),
    which took 0.6-0.7 s per helper that the process that asked waited for."""
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "2")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_exit")
    marks = tmp_path / "marks"
    marks.mkdir()
    mark = f"open(os.path.join({str(marks)!r}, str(os.getpid())), 'w').close()"
    at_exit = f"import atexit, os; atexit.register(lambda: {mark}); "
    monkeypatch.setattr(P, "_HELPER_MAIN", at_exit + P._HELPER_MAIN)
    helpers = []
    start = P._Helper.__init__

    def keep(self) -> None:
        start(self)
        helpers.append(self)

    monkeypatch.setattr(P._Helper, "__init__", keep)
    assert P.precompile(_plan(mod)) == 2
    assert len(helpers) == 2
    assert [h.proc.returncode for h in helpers] == [0, 0]
    assert list(marks.iterdir()) == []


def test_edited_sources_start_no_helper(tmp_path, monkeypatch, caplog) -> None:
    """Sources that changed after this process imported them: a helper would compile the files on
    disk, not the code this process runs, into a folder keyed by the old sources."""
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "2")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_edited")
    monkeypatch.setattr(_jit, "SOURCE_HASH", "0" * 16)
    with caplog.at_level(logging.DEBUG, logger="aeromanip.jit"):
        assert P.precompile(_plan(mod)) == 0
    assert "the sources changed since they were imported" in caplog.text
    assert not _jit.is_compiled_or_cached(mod.leaf)


def test_a_helper_declines_a_job_whose_cache_folder_is_not_the_callers(tmp_path, monkeypatch, caplog) -> None:
    """numba's cache folder changed after the functions were made: their caches stay where they
    were, so a helper (which would cache into the new folder) declines rather than fill a folder
    this process never reads."""
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "2")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_moved")
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "elsewhere"))
    with caplog.at_level(logging.DEBUG, logger="aeromanip.jit"):
        assert P.precompile(_plan(mod)) == 0
    assert "caches in" in caplog.text
    assert not (tmp_path / "elsewhere").exists() or not any((tmp_path / "elsewhere").rglob("*.nbi"))


def test_helpers_compile_a_callee_and_then_its_caller_into_the_cache(tmp_path, monkeypatch) -> None:
    """Two helpers, the caller after its callee: both land in the cache, and this process then
    loads the caller from it (a cache hit, no compile here), with the right number."""
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "2")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_ok")
    assert not _jit.is_compiled_or_cached(mod.caller)
    assert P.precompile(_plan(mod)) == 2
    assert _jit.is_compiled_or_cached(mod.leaf) and _jit.is_compiled_or_cached(mod.caller)
    assert mod.caller(1.5) == 4.0
    assert mod.caller.stats.cache_hits and not mod.caller.stats.cache_misses
    assert P.precompile(_plan(mod)) == 0  # nothing pending: no helper starts


def test_a_failing_helper_changes_nothing_but_the_time(tmp_path, monkeypatch, caplog) -> None:
    """A job the helper cannot import fails there: precompile returns without it and without
    raising, and the function then compiles here as usual."""
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "2")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_unreachable", on_path=False)
    with caplog.at_level(logging.DEBUG, logger="aeromanip.jit"):
        assert P.precompile(_plan(mod)) == 0
    assert "leaf failed in a helper (ModuleNotFoundError" in caplog.text
    assert not _jit.is_compiled_or_cached(mod.caller)
    assert mod.caller(1.5) == 4.0
    assert mod.caller.stats.cache_misses  # compiled here


def test_one_process_allowed_starts_no_helper(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "1")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_serial")
    assert P.precompile(_plan(mod)) == 0
    assert not _jit.is_compiled_or_cached(mod.leaf)


def test_every_plan_step_has_its_functions_arity() -> None:
    """A signature per argument of each planned function (what a cold run then checks in full)."""
    from aeromanip.sim import lanes

    plans = [*S.COMPILE_PLANS.values(), S.CONTROL_PLAN_COMMON, lanes.COMPILE_PLAN]
    for plan in plans:
        names = [j.name for j in plan]
        assert len(set(names)) == len(names)
        for job in plan:
            assert set(job.after) <= set(names)
            for d, sig in job.steps:
                f = getattr(d, "py_func", d)
                assert len(sig) == len(inspect.signature(f).parameters), (job.name, f.__qualname__)


COLD_RUN = textwrap.dedent(
    """
    import json, sys
    from numba.core import event as ev
    import aeromanip.sim.run as R
    here = []
    class L(ev.Listener):
        def on_start(self, e):
            here.append(e.data["dispatcher"].py_func.__qualname__)
        def on_end(self, e):
            pass
    ev.register("numba:compile", L())
    helped = [0]
    pre = R.precompile
    R.precompile = lambda plan: helped.append(pre(plan)) or helped[-1]
    from aeromanip.runner import run_scenario
    out = []
    for arg in sys.argv[1:]:
        controller, plant = arg.split("@")
        here.clear()
        r = run_scenario("hover", controller, plant=plant, overrides=["simulation.duration=0.3"])
        out.append({"metrics": r.trajectory.metrics.tolist(), "here": sorted(set(here)), "helped": helped[-1]})
        helped.append(0)
    print(json.dumps(out))
    """
)


def _cold_runs(tmp_path: Path, jobs: int, runs: list[str]) -> list[dict]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache-{jobs}"), AEROMANIP_COMPILE_JOBS=str(jobs))
    env["PYTHONPATH"] = str(Path(_jit.__file__).resolve().parents[1])
    r = subprocess.run([sys.executable, "-c", COLD_RUN, *runs], env=env, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_cold_run_compiles_no_planned_part_in_its_own_process(tmp_path) -> None:
    """In a fresh cache with two helpers, a run of three variants with a plan (backstepping on the
    paper plant and on the full plant: the fixed-model laws; backstepping-adaptive: the common
    scope) has every part compiled by the helpers: its own process compiles none of them (so the
    plan's signatures are the ones the loop asks for). The numbers equal those of the same runs
    compiled in one process (a fresh cache of its own) bit for bit."""
    runs = ["backstepping@paper", "backstepping@full", "backstepping-adaptive@paper"]
    variants = [S.simulate_paper_fixed, S.simulate_full_fixed, S.simulate_paper]
    parallel = _cold_runs(tmp_path, 2, runs)
    serial = _cold_runs(tmp_path, 1, runs)
    cached: set = set()  # what the runs before compiled: later plans share most parts with the first
    for run, variant, par, ser in zip(runs, variants, parallel, serial, strict=True):
        plan = S.compile_plan(variant)
        planned = {d.py_func.__qualname__ for job in plan for d, _ in job.steps}
        new = {d.py_func.__qualname__ for job in plan for d, _ in job.steps if d not in cached}
        assert par["helped"] == sum(any(d not in cached for d, _ in job.steps) for job in plan), run
        cached |= {d for job in plan for d, _ in job.steps}
        assert not planned & set(par["here"]), (run, par["here"])
        assert ser["helped"] == 0 and new <= set(ser["here"]), run  # one process: it compiled them itself
        np.testing.assert_array_equal(np.array(par["metrics"]), np.array(ser["metrics"]))


def test_a_dask_worker_starts_no_helper(tmp_path, monkeypatch) -> None:
    """In a Dask worker the node's cores are the other workers': it compiles in its own process."""
    import types

    monkeypatch.setenv("AEROMANIP_COMPILE_JOBS", "2")
    mod = _tiny_module(tmp_path, monkeypatch, "tiny_pc_dask")
    monkeypatch.setitem(sys.modules, "distributed", types.SimpleNamespace(get_worker=lambda: object()))
    assert P.precompile(_plan(mod)) == 0
    assert not _jit.is_compiled_or_cached(mod.leaf)

    def not_a_worker():
        raise ValueError("No worker found")

    monkeypatch.setitem(sys.modules, "distributed", types.SimpleNamespace(get_worker=not_a_worker))
    assert P.precompile(_plan(mod)) == 2
