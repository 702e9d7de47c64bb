"""The cold start: which compiled variant a run takes, and the "compiling the core once" notice.

The variant choice and the notice's cache detection are checked without compiling the core (a
tiny cached function in a temporary cache folder stands in for it); the numbers of the
common-scope variant against the everything-in-one loop, and the notice end to end in a fresh
cache, are checked on real (short) runs.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from aeromanip import _jit
from aeromanip.control.controller import SCOPE_ALL, SCOPE_COMMON, SCOPE_FIXED
from aeromanip.control.layout import C_KIND, KIND_BACKSTEPPING_ADAPTIVE, KIND_BACKSTEPPING_FF
from aeromanip.model.layout import P_N_ROT
from aeromanip.runner import resolve
from aeromanip.sim import loop as S
from aeromanip.sim.plants import PLANT_FULL, PLANT_PAPER
from aeromanip.sim.run import closed_loop

NOTICE = "compiling the core once"


def _setup(vehicle: str | None = None, controller: str = "backstepping"):
    _, cfg = resolve("hover", vehicle=vehicle)
    return closed_loop(cfg, controller)


@pytest.mark.parametrize("controller", ["backstepping", "pd", "pd-ff"])
def test_paper_vehicle_with_a_fixed_model_law_takes_the_fixed_variant(controller: str) -> None:
    """The paper's runs compile neither the feed-forward, nor the general arm, nor the adaptive law."""
    s = _setup(None, controller)
    assert S.scope_for(s.cpar[C_KIND], s.par, s.mpar) == SCOPE_FIXED
    assert S.simulate_entry(PLANT_PAPER, s.cpar[C_KIND], s.par, s.mpar) is S.simulate_paper_fixed
    assert S.simulate_entry(PLANT_FULL, s.cpar[C_KIND], s.par, s.mpar) is S.simulate_full_fixed
    # a batch keeps one variant for a campaign of any laws: the common one
    assert S.scope_for(s.cpar[C_KIND], s.par, s.mpar, adaptive_apart=False) == SCOPE_COMMON


def test_the_adaptive_law_takes_the_common_variant() -> None:
    s = _setup(None, "backstepping-adaptive")
    assert int(s.cpar[C_KIND]) == KIND_BACKSTEPPING_ADAPTIVE
    assert S.simulate_entry(PLANT_PAPER, s.cpar[C_KIND], s.par, s.mpar) is S.simulate_paper
    assert S.simulate_entry(PLANT_FULL, s.cpar[C_KIND], s.par, s.mpar) is S.simulate_full
    kinds = np.array([0.0, 1.0, float(KIND_BACKSTEPPING_ADAPTIVE)])  # one such run among a batch's rows
    assert S.scope_for(kinds, np.stack([s.par] * 3)) == SCOPE_COMMON


def test_feedforward_takes_the_full_variant() -> None:
    s = _setup(None, "backstepping-ff")
    assert int(s.cpar[C_KIND]) == KIND_BACKSTEPPING_FF
    assert S.simulate_entry(PLANT_PAPER, s.cpar[C_KIND], s.par, s.mpar) is S.simulate_paper_ff
    # one such run among a batch's rows is enough
    kinds = np.array([0.0, 1.0, float(KIND_BACKSTEPPING_FF)])
    assert S.scope_for(kinds, np.stack([s.par] * 3)) == SCOPE_ALL


@pytest.mark.parametrize("vehicle", ["quad", "octo-6dof"])
def test_arm_off_the_planar_fast_path_takes_the_full_variant(vehicle: str) -> None:
    """No arm, or an arm whose joints are not all about e_x: the general chain paths are needed."""
    s = _setup(vehicle)
    assert S.scope_for(s.cpar[C_KIND], s.par, s.mpar) == SCOPE_ALL


def _tiny_cached(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A fresh dispatcher of a one-line cached function whose cache lives under ``tmp_path``."""
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    src = tmp_path / "tinymod.py"
    src.write_text("from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return 2.0 * x\n")
    spec = importlib.util.spec_from_file_location(f"tinymod_{len(list(tmp_path.iterdir()))}", src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.f


def test_cold_cache_is_detected_and_announced_once(tmp_path, monkeypatch, caplog) -> None:
    f = _tiny_cached(tmp_path, monkeypatch)
    assert not _jit.is_compiled_or_cached(f)
    with caplog.at_level(logging.INFO, logger="aeromanip.jit"):
        assert _jit.announce_compile(f, seconds=12.4)
    assert [r.getMessage() for r in caplog.records] == [f"{NOTICE} (about 12 s) ..."]
    assert f(1.5) == 3.0  # compiles and writes the cache
    assert _jit.is_compiled_or_cached(f)  # compiled in this process
    g = _tiny_cached(tmp_path, monkeypatch)  # a new process's view: nothing compiled, cache on disk
    assert not g.signatures
    assert _jit.is_compiled_or_cached(g)
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="aeromanip.jit"):
        assert not _jit.announce_compile(g)
    assert caplog.records == []


def test_plain_python_functions_never_announce() -> None:
    """Under NUMBA_DISABLE_JIT the entries are plain functions: nothing compiles, nothing is said."""
    assert _jit.is_compiled_or_cached(lambda: None)
    assert not _jit.announce_compile(lambda: None)


def test_notice_reaches_stderr_from_the_cli_not_from_the_library(capsys, monkeypatch) -> None:
    log = logging.getLogger("aeromanip.jit")
    handlers, level = list(log.handlers), log.level
    try:
        log.handlers = [h for h in log.handlers if type(h).__name__ != "_StderrLine"]
        log.setLevel(logging.NOTSET)
        log.info("%s (about 1 s) ...", NOTICE)  # library use: INFO is below logging's last resort
        assert NOTICE not in capsys.readouterr().err
        from aeromanip.cli import main as cli_main

        cli_main._show_compile_notice()
        cli_main._show_compile_notice()  # idempotent: one handler, one line
        log.info("%s (about 1 s) ...", NOTICE)
        assert capsys.readouterr().err == f"{NOTICE} (about 1 s) ...\n"
    finally:
        log.handlers, log.level = handlers, level


def _short_run(entry, s, plant=None, kind=None, duration=0.6):
    from aeromanip.scenarios.loader import plan
    from aeromanip.sim.integrator import make_rk4_buffer
    from aeromanip.sim.layout import METRICS
    from aeromanip.sim.run import settings_vector

    sc, cfg = resolve("grab")
    pl = plan(sc, cfg)
    sv = settings_vector(cfg, duration, with_noise=True, with_wind=True, log_every=10)
    n = int(s.par[P_N_ROT])
    rows = int(sv[S.SV_N_STEPS]) // 10 + 1
    log = np.full((rows, S.log_width(s.x0.size, n)), np.nan)
    metrics = METRICS.zeros()
    cpar = s.cpar.copy()
    if kind is not None:
        cpar[C_KIND] = kind
    args = (s.x0.copy(), s.par.copy(), s.mpar.copy(), cpar, s.cst.copy(), sv, pl.ref_t, pl.ref_wp, pl.arm_t,
            pl.arm_wp, s.dist.copy(), log, metrics, np.zeros(S.work_size(n, s.x0.size)), make_rk4_buffer(s.x0.size))
    entry(*args) if plant is None else entry(plant, *args)
    return log, metrics


@pytest.mark.parametrize(("variant", "kind"), [("simulate_paper", KIND_BACKSTEPPING_FF),
                                               ("simulate_paper_fixed", KIND_BACKSTEPPING_FF),
                                               ("simulate_paper_fixed", KIND_BACKSTEPPING_ADAPTIVE)])
def test_a_variant_refuses_what_it_was_not_compiled_for(variant: str, kind: int) -> None:
    """Asked for a law it does not hold, a variant refuses the run at its start (a status of its
    own), never flies it with another law; the same run in range runs."""
    s = _setup()
    log, metrics = _short_run(getattr(S, variant), s, kind=kind)
    assert int(metrics[S.M_STATUS]) == S.STATUS_SCOPE
    assert int(metrics[S.M_STATUS_STEP]) == 0
    assert np.isnan(log).all()  # nothing was simulated
    _, metrics = _short_run(getattr(S, variant), s)
    assert int(metrics[S.M_STATUS]) == S.STATUS_OK


@pytest.mark.parametrize(("variant", "controller"), [("simulate_paper", "backstepping"), ("simulate_paper", "pd"),
                                                     ("simulate_paper", "backstepping-adaptive"),
                                                     ("simulate_paper_fixed", "backstepping"),
                                                     ("simulate_paper_fixed", "pd")])
def test_a_pruned_variant_equals_the_everything_loop_bit_for_bit(variant: str, controller: str) -> None:
    """A pruned variant is the same code for the laws it holds: the same log and metrics, bit for
    bit, as the loop with every plant and law compiled in (noise and wind on, through the grasp
    window's start)."""
    s = _setup(None, controller)
    log_a, m_a = _short_run(getattr(S, variant), s)
    log_b, m_b = _short_run(S.simulate, s, plant=PLANT_PAPER)
    assert int(m_a[S.M_STATUS]) == S.STATUS_OK
    np.testing.assert_array_equal(log_a, log_b)
    np.testing.assert_array_equal(m_a, m_b)


def test_cli_says_it_compiles_on_a_cold_cache_only(tmp_path) -> None:
    """End to end, in a fresh cache: the first `aeromanip run` says it compiles, the second not."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), MPLBACKEND="Agg")
    env["PYTHONPATH"] = str(Path(_jit.__file__).resolve().parents[1])
    hover = Path(_jit.__file__).resolve().parent / "data" / "scenarios" / "hover.toml"
    short = tmp_path / "short-hover.toml"
    short.write_text(hover.read_text().replace("duration = 10.0", "duration = 0.2", 1))
    cmd = [sys.executable, "-m", "aeromanip", "run", str(short)]
    first = subprocess.run([*cmd, "--out", str(tmp_path / "a")], env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count(NOTICE) == 1
    second = subprocess.run([*cmd, "--out", str(tmp_path / "b")], env=env, capture_output=True, text=True)
    assert second.returncode == 0, second.stderr
    assert NOTICE not in second.stderr


# ---- the Python side's few calls run interpreted (aeromanip._jit.python_of) ----


def _globals_reached(fn, seen=None):
    """Every plain function reachable from ``fn`` through the globals its code names."""
    seen = {} if seen is None else seen
    if id(fn) in seen:
        return seen
    seen[id(fn)] = fn
    for name in fn.__code__.co_names:
        v = fn.__globals__.get(name)
        if callable(v) and hasattr(v, "__code__"):
            _globals_reached(v, seen)
    return seen


def test_python_of_reaches_no_compiled_function() -> None:
    """The interpreted chain code calls only interpreted code: every global it names (helpers of
    helpers, across modules) is a plain function, never a numba dispatcher that would compile."""
    from aeromanip.model import chain as C

    if not hasattr(C.chain_fk, "py_func"):
        pytest.skip("NUMBA_DISABLE_JIT: nothing is compiled")
    for f in (C.chain_fk, C.chain_bias, C.chain_ee_jacobian):
        reached = _globals_reached(_jit.python_of(f))
        assert len(reached) > 3  # it does reach the helpers (_fk_link, vec3, ...)
        for fn in reached.values():
            for name in fn.__code__.co_names:
                assert not hasattr(fn.__globals__.get(name), "py_func"), f"{fn.__qualname__} -> {name}"
    assert _jit.python_of(C.chain_fk) is _jit.python_of(C.chain_fk)  # built once
    plain = lambda x: x  # noqa: E731
    assert _jit.python_of(plain) is plain


@pytest.mark.parametrize("vehicle", [None, "octo-6dof"])
def test_python_of_gives_the_compiled_numbers_bit_for_bit(vehicle: str | None) -> None:
    """The chain's forward kinematics, Jacobian and bias terms and the bounded allocation,
    interpreted and compiled, at random poses of the paper arm and of a 6-joint URDF arm: the
    same numbers to the last bit (the plan and the hover trim use them)."""
    from aeromanip.model import chain as C
    from aeromanip.model.params import build_params
    from aeromanip.model.rotors import allocate
    from aeromanip.vehicle.build import vehicle_spec

    _, cfg = resolve("hover", vehicle=vehicle)
    chain = C.pack_chain(vehicle_spec(cfg).arm)
    par = build_params(cfg)
    n = int(chain[C.C_N])
    rng = np.random.default_rng(7)
    for _ in range(5):
        th, thd = rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        g = tuple(rng.normal(size=3) * 9.8)
        outs = []
        for fk, jac, bias in (
            (C.chain_fk, C.chain_ee_jacobian, C.chain_bias),
            (_jit.python_of(C.chain_fk), _jit.python_of(C.chain_ee_jacobian), _jit.python_of(C.chain_bias)),
        ):
            kin, J, b = np.zeros(C.KIN_SIZE), np.zeros(3 * C.MAX_JOINTS), np.zeros(max(n, 1))
            fk(chain, th, 0.3, kin)
            jac(kin, J)
            bias(kin, thd, g, np.zeros(6 * max(n, 1)), b)
            outs.append((kin, J, b))
        for a, c in zip(*outs, strict=True):
            np.testing.assert_array_equal(a, c)
        n_rot = int(par[P_N_ROT])
        w = np.concatenate([[0.0, 0.0, rng.uniform(5, 60)], rng.normal(size=3)])
        f_a, f_b = np.zeros(n_rot), np.zeros(n_rot)
        flags = (allocate(w, par, f_a, np.zeros(2 * n_rot)), _jit.python_of(allocate)(w, par, f_b, np.zeros(2 * n_rot)))
        assert flags[0] == flags[1]
        np.testing.assert_array_equal(f_a, f_b)


def test_a_plan_compiles_nothing(tmp_path) -> None:
    """In a fresh process and an empty cache, configuring and planning a grab (inverse
    kinematics, holding torques, hover trim, gains, the adaptive law's reference inertia)
    compiles no function and loads none."""
    code = (
        "from numba.core import event as ev\n"
        "seen = []\n"
        "class L(ev.Listener):\n"
        "    def on_start(self, e): seen.append(e.data['dispatcher'].py_func.__qualname__)\n"
        "    def on_end(self, e): pass\n"
        "ev.register('numba:compile', L())\n"
        "from aeromanip.sim.assemble import assemble_run, resolve_run\n"
        "for v in (None, 'octo-6dof'):\n"
        "    sc, cfg, _ = resolve_run('grab', v)\n"
        "    for law in ('backstepping', 'backstepping-adaptive'):\n"
        "        assemble_run(cfg, sc, law)\n"
        "print(seen)\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env["PYTHONPATH"] = str(Path(_jit.__file__).resolve().parents[1])
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"
