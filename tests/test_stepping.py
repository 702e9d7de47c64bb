"""The closed loop driven in pieces (sim/stepping.py) equals the one-call compiled loop bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.control.controller import attitude_update
from aeromanip.model.layout import P_N_ROT, n_joints
from aeromanip.sim import loop as S
from aeromanip.sim.assemble import assemble_run, resolve_run
from aeromanip.sim.integrator import make_rk4_buffer
from aeromanip.sim.layout import METRICS
from aeromanip.sim.plants import PLANTS
from aeromanip.sim.run import simulate_settings
from aeromanip.sim.stepping import advance, sense


def _stepped(ri, ext: int, chunk: int | None):
    """Drive ``ri`` with sense/advance; with EXT_ATTITUDE the attitude law is called from here."""
    s, p, sv = ri.setup, ri.plan, ri.sv
    x, par, mpar, cst, dist = s.x0.copy(), s.par.copy(), s.mpar.copy(), s.cst.copy(), s.dist.copy()
    n, nj = int(par[P_N_ROT]), int(n_joints(par))
    n_total, log_every = int(sv[S.SV_N_STEPS]), int(sv[S.SV_LOG_EVERY])
    log = np.full((n_total // log_every + 1, S.log_width(x.size, n, nj)), np.nan)
    metrics, work, kbuf = METRICS.zeros(), np.zeros(S.work_size(n, x.size)), make_rk4_buffer(x.size)
    S.start(x, sv, dist, metrics, work)
    period = chunk or max(1, round(s.cpar[S.C_DT_ATT] / sv[S.SV_DT]))
    k = 0
    while k <= n_total:
        sense(k, x, par, mpar, s.cpar, cst, sv, p.ref_t, p.ref_wp, p.arm_t, p.arm_wp, metrics, work, ext)
        if ext & S.EXT_ATTITUDE:
            y = work[S.W_Y : S.W_Y + x.size]
            flags = attitude_update(
                y, mpar, s.cpar, cst, work[S.W_WRENCH : S.W_WRENCH + S.N_WRENCH], work[S.W_F_CMD : S.W_F_CMD + n],
                work[S.W_TMP : S.W_TMP + S.N_TMP],
            )
            S.record_command(flags, metrics, work, n)
        k = advance(PLANTS["paper"], x, par, mpar, s.cpar, cst, sv, p.ref_t, p.ref_wp, p.arm_t, p.arm_wp, dist, log,
                    metrics, work, kbuf, k, period, ext, True)
    return x, log, metrics


@pytest.mark.parametrize("vehicle", [None, "quad-hook"])
@pytest.mark.parametrize("ext,chunk", [(0, 7), (S.EXT_ATTITUDE, None)])
def test_stepped_loop_equals_compiled_loop(vehicle, ext, chunk):
    sc, cfg, _ = resolve_run("grab", vehicle)
    ri = assemble_run(cfg, sc, "backstepping")
    p = ri.plan
    ref = simulate_settings(ri.setup, ri.sv, p.ref_t, p.ref_wp, p.arm_t, p.arm_wp)
    _, log, metrics = _stepped(ri, ext, chunk)
    assert metrics[S.M_GRASPED] == 1.0  # the run did something worth comparing
    assert np.array_equal(metrics, ref.metrics, equal_nan=True)
    assert np.array_equal(log[: ref.log.shape[0]], ref.log, equal_nan=True)


def test_advance_stops_at_divergence_with_the_compiled_status():
    sc, cfg, _ = resolve_run("hover", None)
    ri = assemble_run(cfg, sc, "backstepping")
    ri.sv[S.SV_BOX] = 0.05  # O_h leaves this box within the run
    p = ri.plan
    ref = simulate_settings(ri.setup, ri.sv, p.ref_t, p.ref_wp, p.arm_t, p.arm_wp)
    assert ref.metrics[S.M_STATUS] == S.STATUS_BOX
    _, _, metrics = _stepped(ri, 0, 13)
    assert np.array_equal(metrics, ref.metrics, equal_nan=True)
