"""The array declarations: the mechanism, the constants derived from them, the generated page."""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip import layout_docs
from aeromanip.control import layout as C
from aeromanip.layout import Field, Layout
from aeromanip.model import layout as L
from aeromanip.model import paper_plant
from aeromanip.sim import layout as SL
from aeromanip.sim import loop as S

DEMO = Layout(
    "demo",
    "a test layout",
    [
        Field("a", 3, "m", "three"),
        Field("b", "n_joints", "rad", "fixed rule"),
        Field("c", "2*n_rotors", "N", "run-time rule"),
        Field("d", 1, "s", "after the run-time field"),
    ],
    {"n_joints": 2},
)


def test_offsets_widths_and_sizes_follow_the_rules():
    assert [DEMO.offset(n, n_rotors=4) for n in "abcd"] == [0, 3, 5, 13]
    assert DEMO.width("c", n_rotors=4) == 8
    assert DEMO.size(n_rotors=4) == 14
    assert DEMO.slices(n_rotors=1) == {"a": slice(0, 3), "b": slice(3, 5), "c": slice(5, 7), "d": slice(7, 8)}
    assert DEMO.offset("c") == 5  # only fixed widths before it: a constant
    assert DEMO.after("d") == ("n_rotors",) and DEMO.base_offset("d") == 5
    assert DEMO.runtime_sizes == ("n_rotors",)
    assert DEMO.fixed_size() == 5
    with pytest.raises(KeyError, match="n_rotors"):
        DEMO.offset("d")
    with pytest.raises(KeyError, match="unknown sizes"):
        DEMO.size(n_rotors=1, n_legs=3)


def test_a_size_rule_is_arithmetic_only():
    bad = Layout("bad", "", [Field("x", "__import__('os')", "1", "")])
    with pytest.raises(ValueError, match="only ints"):
        bad.size()


def test_views_name_the_fields_and_write_through():
    x = np.zeros((5, DEMO.size(n_rotors=2)))
    v = DEMO.view(x, n_rotors=2)
    v.c = 7.0
    v["a"] = (1.0, 2.0, 3.0)
    assert np.all(x[:, 5:9] == 7.0) and np.all(x[:, 0:3] == (1.0, 2.0, 3.0))
    assert v.d.shape == (5, 1) and list(v) == ["a", "b", "c", "d"]
    with pytest.raises(AttributeError):
        _ = v.e
    with pytest.raises(ValueError, match="last axis"):
        DEMO.view(x, n_rotors=3)


def test_the_constants_keep_their_values():
    # the numbers the compiled code and stored results were built with
    assert (L.X_P, L.X_V, L.X_Q, L.X_W, L.X_TH, L.N_RIGID) == (0, 3, 6, 10, 13, 13)
    # the joints are a run-time size: theta_dot and the rotors follow them (paper: 15 and 17, as before)
    assert (L.x_thd(2), L.x_rotor(2), L.x_thd(0), L.x_rotor(6)) == (15, 17, 13, 25)
    assert L.state_size(6, 2) == 23 and L.state_size(4, 0) == 17
    assert (L.P_M_LOAD, L.P_ROT_POS, L.P_ROT_DIR, L.P_ROT_SPIN, L.P_ALLOC, L.P_ALLOC_PINV, L.P_CHAIN, L.N_PAR) == (
        11, 19, 55, 91, 103, 175, 247, 706)  # 706 = 247 + CHAIN_SIZE (the chain block is last; 703 before the
    # load's CoM offset added the chain header's load point)
    # backstepping-adaptive appended its gains (5 + the 3 MAX_JOINTS nominal CoMs) and its state
    # (3 flags, the load and MAX_JOINTS link estimates) after the earlier fields, which keep their offsets
    # then issue 12's load offset, thrust channel and anti-windup appended theirs (9 gains, 21 states)
    assert (C.C_K1, C.C_PHI_RATE, C.C_DT_POS, C.C_ADAPT_LAMBDA, C.C_COM_NOM, C.C_GAMMA_LOAD_MOMENT, C.N_CPAR) == (
        15, 41, 54, 55, 60, 84, 93)
    assert (C.S_QD, C.S_QD_RAW, C.S_FTOT, C.S_THDD_REF, C.S_GRIPPER, C.S_LOAD_EST, C.S_LINK_EST, C.S_LOAD_MOMENT_EST,
            C.N_CST) == (9, 19, 23, 25, 33, 36, 37, 45, 66)
    assert (S.SV_NOISE, S.SV_WIND, S.SV_SEED, S.SV_COS_TILT_LIMIT) == (15, 21, 26, 32)
    # pick and place appended its settings and metrics after the older ones, which keep their offsets
    assert (S.SV_PLACE_ON, S.SV_PLACE_TARGET, S.SV_PLACE_TOL, S.SV_RELEASE_STEP, S.N_SV) == (33, 34, 37, 38, 39)
    assert (S.M_STATUS, S.M_MAX_TILT, S.M_MAX_THRUST_ACT) == (0, 6, 13)
    assert (S.M_RELEASED, S.M_PLACE_ERROR, S.M_LOAD_MASS_ESTIMATE, S.N_METRICS) == (14, 17, 18, 19)
    assert all(isinstance(getattr(m, k), int) for m in (L, C, S) for k in vars(m) if k[:2] in ("X_", "P_", "C_",
                                                                                               "S_", "M_"))


def test_the_plant_disturbance_constants_equal_the_declaration():
    # paper_plant.py re-exports the declaration's D_*
    assert (paper_plant.D_FORCE, paper_plant.D_TORQUE, paper_plant.D_WIND, paper_plant.N_DIST) == (
        L.D_FORCE, L.D_TORQUE, L.D_WIND, L.N_DIST)


def test_the_compiled_log_writer_offsets_match_the_declaration():
    # _write_log_row adds nx to the offsets after x, nx + n_rotors to tau_j's and
    # nx + n_rotors + n_joints to those after tau_j
    for f in SL.LOG_ROW.fields:
        expect = {"t": (), "x": (), "f_cmd": ("nx",), "tau_j": ("n_rotors", "nx")}.get(
            f.name, ("n_joints", "n_rotors", "nx"))
        assert SL.LOG_ROW.after(f.name) == expect, f.name
    assert S.log_layout(23, 6)["wind"] == slice(51, 54)
    assert S.log_layout(23, 6)["released"] == slice(54, 55)  # appended: the older columns keep their place
    # + load_mass_estimate (1) and link_moment_estimate (n_joints) after it
    assert S.log_layout(23, 6)["load_mass_estimate"] == slice(55, 56)
    # + load_offset_estimate (3) and body_mass_estimate (1) after those (issue 12's load offset)
    assert S.log_layout(23, 6)["load_offset_estimate"] == slice(58, 61)
    assert S.log_layout(23, 6)["body_mass_estimate"] == slice(61, 62)
    assert S.log_width(23, 6) == 62
    # no arm, four rotors: x has 17 entries, no joint torques
    assert S.log_layout(17, 4)["tau_j"] == slice(22, 22) and S.log_width(17, 4) == 50  # + released, the estimates
    with pytest.raises(ValueError):
        S.log_layout(18, 4)


def test_the_work_scratch_has_constant_offsets_and_room_for_every_vehicle():
    assert SL.WORK.runtime_sizes == ()
    assert S.work_size(L.MAX_ROTORS, L.state_size(L.MAX_ROTORS, L.MAX_JOINTS)) == SL.WORK.size()
    with pytest.raises(ValueError):
        S.work_size(L.MAX_ROTORS + 1, L.state_size(L.MAX_ROTORS + 1, 0))
    with pytest.raises(ValueError):
        S.work_size(L.MAX_ROTORS, L.state_size(L.MAX_ROTORS, L.MAX_JOINTS + 1))


def test_every_dataset_name_is_unique():
    names = [g.dataset for f in SL.LOG_ROW for g in (f.layout or [f]) if g.dataset]
    assert len(names) == len(set(names))


def test_the_committed_layout_page_is_the_generated_one():
    assert layout_docs.PAGE.read_text(encoding="utf-8") == layout_docs.render(), (
        "docs/layouts.md is out of date: run python -m aeromanip.layout_docs")
