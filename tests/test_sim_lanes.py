"""The lane engine (sim/lanes.py): groups of runs in lockstep, the plant vectorised across them,
give the scalar batch engine's metrics and logs bit for bit, and the packed loop does vectorise."""

from __future__ import annotations

import re

import numpy as np
import pytest

from aeromanip.sim import lanes
from aeromanip.sim import loop as S
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.batch import run_inputs, stack, uses_lanes

N_RUNS = 11  # not a multiple of LANES: the last group is padded


def _inputs(scenario: str, controller: str, n_runs: int = N_RUNS, overrides=(), vehicle=None):
    sc, cfg, _ = resolve_run(scenario, vehicle, None, overrides)
    memo: dict = {}
    return stack([assemble_run(cfg, sc, controller, seed=s, memo=memo).batch_row() for s in range(n_runs)])


def _same(a: np.ndarray, b: np.ndarray) -> None:
    """Bit for bit, NaN where NaN (and the sign of every zero)."""
    assert a.shape == b.shape
    assert np.array_equal(a.view(np.int64), b.view(np.int64)), np.argwhere(a.view(np.int64) != b.view(np.int64))[:5]


@pytest.mark.parametrize("scenario", ["grab", "hover"])
@pytest.mark.parametrize("controller", ["pd", "backstepping"])
def test_lanes_equal_scalar_bit_for_bit(scenario, controller):
    """Whole runs with sensor noise and wind: the metrics of every run equal the scalar engine's
    bit for bit (the same operations in the same order, no FMA, no fast-math)."""
    inp = _inputs(scenario, controller)
    assert uses_lanes(inp)
    scalar, _ = run_inputs(inp, engine="scalar")
    lane, _ = run_inputs(inp, engine="lanes")
    _same(scalar, lane)
    assert np.all(scalar[:, S.M_STATUS] == S.STATUS_OK)
    assert len({tuple(r) for r in np.nan_to_num(scalar)}) == N_RUNS  # the seeds do differ
    if scenario == "grab" and controller == "backstepping":
        assert np.all(scalar[:, S.M_GRASPED] == 1.0)  # the load joined the lane plant mid-run


@pytest.mark.parametrize(
    ("scenario", "controller", "vehicle", "overrides"),
    [
        ("grab", "pd-ff", None, ()),
        ("grab", "backstepping-adaptive", None, ("control.knows_load=false",)),
        ("pick-and-place", "backstepping", None, ()),  # the release: the load leaves the lane plant
        ("pick-and-place", "backstepping-adaptive", None, ("control.knows_load=false",)),
        # a load held off the end effector: the lane plant's load point (sim/lanes.py _lane_with_load)
        ("pick-and-place", "backstepping-adaptive", None,
         ("control.knows_load=false", "load.offset=[0.01, 0.03, 0.02]")),
        ("hover", "backstepping", "hexa-tilted", ()),  # tilted rotors: lateral force rows of B act
    ],
)
def test_lanes_equal_scalar_other_laws_events_and_vehicles(scenario, controller, vehicle, overrides):
    """The other laws of the common scope, the release event and a fully actuated vehicle with the
    paper's arm: bit for bit as the scalar engine."""
    inp = _inputs(scenario, controller, overrides=overrides, vehicle=vehicle)
    assert uses_lanes(inp)
    scalar, _ = run_inputs(inp, engine="scalar")
    lane, _ = run_inputs(inp, engine="lanes")
    _same(scalar, lane)
    assert np.all(scalar[:, S.M_STATUS] == S.STATUS_OK)
    if scenario == "pick-and-place":
        assert np.all(scalar[:, S.M_RELEASED] == 1.0)


def test_lanes_mixed_lengths_events_and_divergence_with_log():
    """One group holds runs of different lengths, a forced early grasp, a tilt stop and a
    non-finite divergence, without and with rotor lag; metrics and the logged rows equal the
    scalar engine's bit for bit, and each lane stopped where its run did."""
    inp = _inputs("grab", "backstepping")
    dt = inp.SV[0, S.SV_DT]
    n = 1500
    inp.SV[:, S.SV_N_STEPS] = n
    inp.SV[:, S.SV_LOG_EVERY] = 50
    inp.SV[3, S.SV_N_STEPS] = 700  # shorter runs end first, the others go on
    inp.SV[9, S.SV_N_STEPS] = 1
    inp.SV[1, S.SV_REACH_STEP] = 400  # grasp window from 0.4 s, any distance: grasps at step 400
    inp.SV[1, S.SV_GRASP_LAST_STEP] = n
    inp.SV[1, S.SV_GRASP_TOL] = 10.0
    inp.SV[2, S.SV_TILT_LIMIT] = 1e-4  # stops on its tilt limit
    inp.SV[2, S.SV_COS_TILT_LIMIT] = np.cos(1e-4)
    inp.X[5, S.X_W] = np.inf  # diverges at once: non-finite state after the first step
    from aeromanip.model.layout import P_T_ROT

    inp.PAR[6, P_T_ROT] = 0.0  # no rotor lag in this lane: the thrust state is the saturated command
    # the measurement, drawn for the whole group: a lane without noise measures its state, one
    # without attitude noise keeps its attitude, one with only encoder noise adds 0 elsewhere
    inp.SV[7, S.SV_NOISE : S.SV_NOISE + 6] = 0.0
    inp.SV[8, S.SV_NOISE + S.SN_ATTITUDE] = 0.0
    inp.SV[10, S.SV_NOISE : S.SV_NOISE + 6] = 0.0
    inp.SV[10, S.SV_NOISE + S.SN_ENCODER] = 1e-3
    rows = n // 50 + 1
    scalar, log_s = run_inputs(inp, log_rows=rows, engine="scalar")
    lane, log_l = run_inputs(inp, log_rows=rows, engine="lanes")
    _same(scalar, lane)
    _same(log_s, log_l)
    assert np.isfinite(log_s[:, :, 1:]).any()  # the rows were written
    st = scalar[:, S.M_STATUS]
    assert st[2] == S.STATUS_TILT and st[5] == S.STATUS_NONFINITE
    assert scalar[5, S.M_STATUS_STEP] == 1
    assert scalar[1, S.M_GRASPED] == 1.0 and scalar[1, S.M_GRASP_TIME] == pytest.approx(400 * dt)
    assert scalar[3, S.M_STATUS_STEP] == 700 and scalar[9, S.M_STATUS_STEP] == 1
    assert np.all(st[[0, 1, 3, 4, 6, 7, 8, 9, 10]] == S.STATUS_OK)


def test_lanes_gusts_attitude_mode_tip_links_and_a_logged_release():
    """The branches the packed checks select between, in one group: gusts (their innovation drawn
    per lane after the packed decay), attitude mode (no position error booked), the tip on the
    first link and no tip (the end effector by a select), a release on a logged step (the state
    brought to the run's row once for both); metrics and logs bit for bit as the scalar engine."""
    from aeromanip.control.layout import S_FTOT, S_QD_RAW
    from aeromanip.model.chain import C_TIP
    from aeromanip.model.layout import P_CHAIN, P_N_ROT

    inp = _inputs("pick-and-place", "backstepping", n_runs=8, overrides=("wind.gust_sigma=0.3",))
    assert np.all(inp.SV[:, S.SV_GUST_B] != 0.0)  # the gusts do draw
    inp.SV[0, S.SV_GUST_B] = 0.0  # one lane without: the innovation is skipped, not added as 0
    n = int(inp.SV[0, S.SV_RELEASE_STEP]) + 200
    inp.SV[:, S.SV_N_STEPS] = n
    inp.SV[:, S.SV_LOG_EVERY] = 50
    inp.SV[:, S.SV_RELEASE_STEP] = 50 * (int(inp.SV[0, S.SV_RELEASE_STEP]) // 50)  # on a logged step
    inp.SV[1, S.SV_MODE] = S.MODE_ATTITUDE
    inp.CST[1, S_QD_RAW : S_QD_RAW + 4] = (1.0, 0.0, 0.0, 0.0)
    inp.CST[1, S_FTOT] = 20.0
    inp.PAR[2, P_CHAIN + C_TIP] = 0.0  # the end effector on the first link
    inp.PAR[3, P_CHAIN + C_TIP] = -1.0  # no end effector: at the body's origin
    rows = n // 50 + 1
    scalar, log_s = run_inputs(inp, log_rows=rows, engine="scalar")
    lane, log_l = run_inputs(inp, log_rows=rows, engine="lanes")
    _same(scalar, lane)
    _same(log_s, log_l)
    assert scalar[1, S.M_N_POS_ERR] == 0.0 and np.all(scalar[[0, 2, 3, 4], S.M_N_POS_ERR] > 0.0)
    assert np.all(scalar[[4, 5, 6, 7], S.M_RELEASED] == 1.0)
    wind = log_s[4, :, S.log_layout(inp.X.shape[1], int(inp.PAR[0, P_N_ROT]))["wind"]]
    assert np.ptp(wind[np.isfinite(wind[:, 0]), 0]) > 0.0  # the gusts blew


def test_lanes_chunking_does_not_matter():
    """A run's metrics do not depend on the lanes beside it: 11 runs together equal the runs
    one by one (each padded to a group of copies of itself)."""
    inp = _inputs("hover", "backstepping")
    whole, _ = run_inputs(inp, engine="lanes")
    for i in (0, 7, 10):
        one = stack([{f.lower(): getattr(inp, f)[i] for f in inp.__dataclass_fields__}])
        single, _ = run_inputs(one, engine="lanes")
        _same(whole[i : i + 1], single)


@pytest.mark.parametrize("engine", ["lanes", "scalar"])
def test_threads_do_not_matter(monkeypatch, engine):
    """The runs (the lane engine's groups) spread over threads (sim/batch.py ``_on_threads``:
    chunks handed out as threads come free) give the metrics and log of one thread bit for bit:
    41 runs (6 groups), 2-3 threads, one or a few items per chunk, runs of different lengths so
    the chunks end at different times."""
    import numba

    inp = _inputs("hover", "backstepping", n_runs=41)
    inp.SV[:, S.SV_N_STEPS] = 100 + (37 * np.arange(41)) % 400
    inp.SV[:, S.SV_LOG_EVERY] = 100
    rows = int(inp.SV[:, S.SV_N_STEPS].max()) // 100 + 1
    one_thread, log_one = run_inputs(inp, engine=engine, log_rows=rows, parallel=False)
    threads = min(3, numba.config.NUMBA_NUM_THREADS)
    monkeypatch.setattr(numba, "get_num_threads", lambda: threads)
    several, log_several = run_inputs(inp, engine=engine, log_rows=rows, parallel=True)
    _same(one_thread, several)
    _same(log_one, log_several)
    assert np.all(one_thread[:, S.M_STATUS_STEP] == inp.SV[:, S.SV_N_STEPS])


def test_dispatch_falls_back_and_refuses_in_one_line():
    """'auto' takes the lanes only where they hold the runs; 'lanes' elsewhere is an error naming the
    engine; an unknown engine is refused."""
    inp = _inputs("hover", "backstepping", n_runs=2)
    assert uses_lanes(inp) and not uses_lanes(inp, engine="scalar")
    assert not uses_lanes(inp, plant="full")
    with pytest.raises(ValueError, match="engine 'lanes' holds only"):
        uses_lanes(inp, plant="full", engine="lanes")
    with pytest.raises(ValueError, match="engine 'fast' is not one of"):
        uses_lanes(inp, engine="fast")
    ff = _inputs("hover", "backstepping-ff", n_runs=1)
    assert not uses_lanes(ff)  # the feed-forward law is outside the common scope


def _has_avx2() -> bool:
    from llvmlite import binding

    return bool(binding.get_host_cpu_features().get("avx2", False))


@pytest.mark.skipif(not _has_avx2(), reason="the host CPU has no AVX2: no 256-bit packed doubles to look for")
def test_packed_loop_vectorises():
    """The plant derivative across lanes compiles to packed double instructions on 256-bit or
    wider registers (AVX2 ymm, 4 lanes per instruction; zmm, 8 lanes, on a host with AVX-512):
    the property the lane engine exists for.
    Compiled here without the cache (a function loaded from numba's cache has no assembly to
    inspect), from the same source as the engine's: :func:`lanes._lane_derivative`, one stage of
    lanes.lanes_rk4 (the trial state ``xt`` into ``k4``)."""
    from numba import njit

    one_stage = njit(_nrt=False, error_model="numpy")(lanes._lane_derivative.py_func)

    inp = _inputs("hover", "pd", n_runs=1)
    ws = np.zeros(lanes.WS_LANES)
    for lane in range(lanes.LANES):
        ws[lanes.OP + lane : lanes.OP + lanes.N_PAR * lanes.LANES : lanes.LANES] = inp.PAR[0]
        ws[lanes.OXT + lane : lanes.OXT + inp.X.shape[1] * lanes.LANES : lanes.LANES] = inp.X[0]
    ws[lanes.OK4 : lanes.OK4 + lanes.NX_MAX * lanes.LANES] = np.nan  # every entry must be written
    nr = int(inp.PAR[0, lanes.P_N_ROT])
    one_stage(ws, nr)
    assert np.all(np.isfinite(ws[lanes.OK4 : lanes.OK4 + lanes.NX_MAX * lanes.LANES]))
    # the hover's initial state is an equilibrium of the paper plant: q_dot = 0, every lane alike
    dq = ws[lanes.OK4 + S.X_Q * lanes.LANES : lanes.OK4 + (S.X_Q + 4) * lanes.LANES]
    assert np.all(dq == 0.0)
    asm = "".join(one_stage.inspect_asm().values())
    packed = len(re.findall(r"\bv(?:mul|add|sub|div)pd\s[^\n]*%[yz]mm", asm))
    scalar = len(re.findall(r"\bv(?:mul|add|sub|div)sd\s", asm))
    assert packed > 300 and packed > scalar, (packed, scalar)
