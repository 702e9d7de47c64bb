"""Fuzzing the edges (issue 14) with hypothesis: random values for every numeric field, random
override text, TOML and JSON documents, paths, names, seeds, damaged chunk bytes and edited
campaign.json / meta.json. The property everywhere: the input is accepted (and then it is sane:
bounded, finite, a run of at least one and at most MAX_STEPS steps, rows that are exactly the
campaign's) or refused with the library's one-line error; never another exception (a
traceback), a numpy warning, a hang, or a file written where it should not be."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import shutil
import typing
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from aeromanip.config.loader import (
    MAX_ABS_FLOAT,
    MAX_INT,
    MAX_STEPS,
    _resolved_types,
    _unwrap_optional,
    apply_overrides,
    check_run_length,
    config_from_document,
    default_document,
    load_config,
    merge,
    parse_override,
)
from aeromanip.config.schema import Config
from aeromanip.errors import AeromanipError, CampaignError, ConfigError, ResultsError
from aeromanip.safeio import MAX_NESTING, nesting_depth, parse_toml, read_json_file, read_text, safe_name
from hardening_helpers import SHORT, fake_campaign, write_spec

FUZZ = settings(max_examples=100, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
MANY = settings(FUZZ, max_examples=400)  # the cheap, wide ones: every field, every kind of value


def _leaves(cls: type = Config, prefix: str = "") -> list[tuple[str, typing.Any]]:
    """Every leaf field of the config schema with its type (sections descended)."""
    out = []
    for f in dataclasses.fields(cls):
        tp, _ = _unwrap_optional(_resolved_types(cls)[f.name])
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp):
            out += _leaves(tp, path + ".")
        else:
            out.append((path, tp))
    return out


LEAVES = [p for p, _ in _leaves() if not p.startswith("arm.joints")]
NUMERIC_LEAVES = [p for p, tp in _leaves() if tp in (float, int) and not p.startswith("arm.joints")]


def _toml_number(x: float | int) -> str:
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    return str(x)


NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True).map(_toml_number),
    st.integers(min_value=-(2**80), max_value=2**80).map(str),
    st.sampled_from(["5e-324", "1e308", "-1e308", "1e-300", "1e13", "9007199254740992", "0", "-0.0", "1e12"]),
    st.integers(min_value=300, max_value=6000).map(lambda n: "9" * n),
)
VALUES = st.one_of(
    NUMBERS,
    st.lists(NUMBERS, max_size=8).map(lambda v: "[" + ", ".join(v) + "]"),
    st.integers(min_value=1, max_value=3000).map(lambda d: "[" * d + "]" * d),
    st.text(max_size=30),
    st.sampled_from(["true", "false", '"x"', "{a = 1}", "[[1, 2], [3]]", ""]),
)


def _accepted_config_is_sane(cfg: Config) -> None:
    def walk(v: typing.Any) -> None:
        if dataclasses.is_dataclass(v):
            for f in dataclasses.fields(v):
                walk(getattr(v, f.name))
        elif isinstance(v, tuple):
            for x in v:
                walk(x)
        elif isinstance(v, bool) or v is None or isinstance(v, str):
            return
        elif isinstance(v, int):
            assert abs(v) <= MAX_INT
        elif isinstance(v, float):
            # inputs are within MAX_ABS_FLOAT; defaults derived from them (m l^2 / 12) may be larger,
            # but far from overflow; inf only where a field admits it (joint limits)
            assert not math.isnan(v) and (abs(v) <= MAX_ABS_FLOAT**3 or math.isinf(v))

    walk(cfg)
    s = cfg.simulation
    assert 1 <= check_run_length(cfg, s.duration, "simulation.duration") <= MAX_STEPS
    assert 0 <= s.seed < 2**53


@MANY
@given(field=st.sampled_from(NUMERIC_LEAVES), value=VALUES)
def test_fuzz_any_value_for_any_numeric_field(field, value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy overflow or invalid-value warning fails the test
        try:
            cfg = load_config(overrides=[f"{field}={value}"])
        except ConfigError as exc:
            assert "\n" not in str(exc) and len(str(exc)) < 2000
            return
    _accepted_config_is_sane(cfg)


@MANY
@given(field=st.sampled_from(LEAVES), value=VALUES)
def test_fuzz_any_value_for_any_field(field, value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            cfg = load_config(overrides=[f"{field}={value}"])
        except ConfigError:
            return
    _accepted_config_is_sane(cfg)


@FUZZ
@given(text=st.text(max_size=60), first=st.sampled_from(LEAVES), second=st.sampled_from(LEAVES),
       sep=st.sampled_from(["\n", "\r\n", "\r", "\n\n"]))
def test_fuzz_override_text(text, first, second, sep):
    for t in (text, f"{first}=1{sep}{second}=2", f"{first}={text}"):
        try:
            parts, value = parse_override(t)
            apply_overrides(default_document(), [t])
        except ConfigError:
            continue
        # accepted: one key and one value; two assignments are never folded into one silently
        assert sep + second + "=" not in t or not t.startswith(first + "=1")
        assert nesting_depth(value) <= MAX_NESTING


TOML_SCALARS = st.one_of(st.integers(min_value=-(2**70), max_value=2**70), st.floats(), st.booleans(),
                         st.text(max_size=8))
DOCS = st.recursive(TOML_SCALARS, lambda kids: st.one_of(
    st.lists(kids, max_size=3), st.dictionaries(st.sampled_from(["a", "b", "mass", "body", "arm"]), kids, max_size=3)),
    max_leaves=60)


@FUZZ
@given(section=st.sampled_from(["body", "rotors", "arm", "simulation", "control", "initial", "sensors", "x"]),
       doc=st.dictionaries(st.sampled_from(["mass", "inertia", "dt", "duration", "seed", "pivot", "link1",
                                            "attitude_rate", "position", "theta_deg", "radius", "urdf"]),
                           DOCS, max_size=3))
def test_fuzz_config_documents(section, doc):
    try:
        cfg = config_from_document(merge(default_document(), {section: doc}))
    except ConfigError:
        return
    _accepted_config_is_sane(cfg)


@FUZZ
@given(data=st.binary(max_size=400), depth=st.integers(min_value=0, max_value=3000))
def test_fuzz_toml_and_json_bytes(tmp_path_factory, data, depth):
    folder = tmp_path_factory.mktemp("bytes")
    for blob in (data, b"v = " + b"[" * depth + b"]" * depth, b'{"a": ' * depth + b"1" + b"}" * depth):
        p = folder / "f"
        p.write_bytes(blob)
        for read in (lambda p=p: parse_toml(read_text(p, "config file"), "config file"),
                     lambda p=p: read_json_file(p, "result file", ResultsError)):
            try:
                doc = read()
            except AeromanipError as exc:
                assert "\n" not in str(exc)
                continue
            assert nesting_depth(doc) <= MAX_NESTING


SCENARIO_EDITS = st.sampled_from([
    ("duration", NUMBERS), ("name", st.text(max_size=70).map(json.dumps)),
    ("reference.times", VALUES), ("reference.position", VALUES), ("arm.times", VALUES),
    ("arm.theta_deg", VALUES), ("arm.reach_start", NUMBERS), ("object.grasp_window", NUMBERS),
])


@FUZZ
@given(data=st.data())
def test_fuzz_scenarios(tmp_path_factory, data):
    from aeromanip.scenarios.loader import check_for_vehicle, load_scenario

    key, values = data.draw(SCENARIO_EDITS)
    value = data.draw(values)
    base = parse_toml(SHORT, "short")
    try:
        edit = parse_toml(f"v = {value}", "v")["v"]
    except ConfigError:
        return
    section, _, leaf = key.rpartition(".")
    if section:
        base[section][leaf] = edit
    else:
        base[leaf] = edit
    folder = tmp_path_factory.mktemp("scen")
    p = folder / "s.toml"
    from aeromanip.config.loader import to_toml

    try:
        p.write_text(to_toml(base))
    except (TypeError, ValueError):
        return
    cfg = load_config()
    try:
        sc = load_scenario(p)
        check_for_vehicle(sc, cfg)
    except ConfigError:
        return
    assert safe_name(sc.name, "name") == sc.name and "/" not in sc.name and not sc.name.startswith(".")
    assert 1 <= check_run_length(cfg, sc.duration, "scenario.duration") <= MAX_STEPS


@FUZZ
@given(text=st.one_of(st.integers(min_value=-(2**70), max_value=2**70).map(str), st.text(max_size=50)))
def test_fuzz_seed_argument(text):
    import argparse

    from aeromanip.cli import seed_type

    try:
        seed = seed_type(text)
    except argparse.ArgumentTypeError:
        return
    assert 0 <= seed < 2**53 and float(seed) == seed


@FUZZ
@given(name=st.text(max_size=80))
def test_fuzz_names_never_leave_their_folder(tmp_path_factory, name):
    folder = tmp_path_factory.mktemp("names")
    try:
        safe_name(name, "scenario.name")
    except ConfigError:
        return
    assert (folder / name).resolve().parent == folder.resolve()
    assert (folder / "figures" / f"{name}_rotors.png").resolve().parent == (folder / "figures").resolve()


@FUZZ
@given(path=st.one_of(st.text(max_size=40), st.integers(min_value=250, max_value=5000).map(lambda n: "p" * n),
                      st.lists(st.text(alphabet="ab/.", max_size=300), max_size=20).map("/".join)))
def test_fuzz_paths(path):
    try:
        read_text(path, "config file")
    except ConfigError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 1000


# ---------------------------------------------------------------- campaign folders


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    root = tmp_path_factory.mktemp("template")
    camp = fake_campaign(root / "camp", write_spec(root / "s"))
    rows = camp.read_runs()
    return camp.folder, {k: v.tolist() for k, v in rows.items()}


def _copy(template, tmp_path_factory) -> Path:
    dest = tmp_path_factory.mktemp("camp") / "camp"
    shutil.copytree(template[0], dest)
    return dest


@FUZZ
@given(chunk=st.integers(min_value=0, max_value=5), how=st.sampled_from(["truncate", "flip", "insert", "replace"]),
       at=st.floats(min_value=0, max_value=1), blob=st.binary(min_size=1, max_size=40))
def test_fuzz_damaged_chunks(template, tmp_path_factory, chunk, how, at, blob):
    from aeromanip.campaign.store import open_campaign

    folder = _copy(template, tmp_path_factory)
    camp = open_campaign(folder, allow_code_change=True)
    p = camp.chunk_path(camp.spec.chunks()[chunk].name)
    data = p.read_bytes()
    i = min(int(at * len(data)), len(data) - 1)
    new = {"truncate": data[:i], "flip": data[:i] + bytes([data[i] ^ (1 + blob[0] % 255)]) + data[i + 1:],
           "insert": data[:i] + blob + data[i:], "replace": blob}[how]
    assume(new != data)
    p.write_bytes(new)
    try:
        rows = open_campaign(folder, allow_code_change=True).read_runs()
    except CampaignError as exc:
        assert p.name in str(exc)
        assert open_campaign(folder, allow_code_change=True).drop_damaged().keys() == {p.stem}
        return
    raise AssertionError(f"damaged chunk accepted: {len(rows['run'])} rows")


SPEC_KEYS = ["runs", "seed", "chunk_size", "controllers", "plant", "table_format", "trajectory_rate", "varies",
             "scenario", "base", "name", "success", "source"]
JSON_VALUES = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(min_value=-(2**70), max_value=2**70),
                                     st.floats(allow_nan=False), st.text(max_size=10)),
                           lambda kids: st.one_of(st.lists(kids, max_size=3),
                                                  st.dictionaries(st.text(max_size=5), kids, max_size=3)),
                           max_leaves=15)


@FUZZ
@given(key=st.sampled_from(SPEC_KEYS), value=JSON_VALUES)
def test_fuzz_edited_campaign_json(template, tmp_path_factory, key, value):
    from aeromanip.campaign.store import open_campaign

    folder = _copy(template, tmp_path_factory)
    path = folder / "campaign.json"
    meta = json.loads(path.read_text())
    meta["spec"][key] = value
    path.write_text(json.dumps(meta))
    try:
        camp = open_campaign(folder, allow_code_change=True)
        rows = camp.read_runs()
    except CampaignError as exc:
        assert "\n" not in str(exc)
        return
    # accepted: what the spec says is still a campaign, and the rows are the ones on disk
    spec = camp.spec
    assert 1 <= spec.chunk_size and 1 <= spec.runs and spec.controllers
    assert set(rows["controller"].tolist()) <= set(spec.controllers)


@FUZZ
@given(meta=JSON_VALUES, scenario=st.text(max_size=30), controller=st.text(max_size=10))
def test_fuzz_result_meta(tmp_path_factory, meta, scenario, controller):
    from aeromanip.io.results import read_run_meta

    folder = tmp_path_factory.mktemp("res")
    for doc in (meta, {"scenario": scenario, "controller": controller}):
        (folder / "meta.json").write_text(json.dumps(doc))
        try:
            got = read_run_meta(folder)
        except ResultsError:
            continue
        for name in (got["scenario"], got["controller"]):
            assert (folder / "figures" / name).resolve().parent == (folder / "figures").resolve()


@FUZZ
@given(low=st.floats(allow_nan=True, allow_infinity=True), high=st.floats(allow_nan=True, allow_infinity=True),
       runs=st.one_of(st.integers(min_value=-5, max_value=10**12).map(str), NUMBERS))
def test_fuzz_campaign_specs(tmp_path_factory, low, high, runs):
    from aeromanip.campaign.sampling import all_draws
    from aeromanip.campaign.spec import load_spec

    folder = tmp_path_factory.mktemp("spec")
    p = write_spec(folder)
    p.write_text(p.read_text().replace("low = 0.1", f"low = {_toml_number(low)}")
                 .replace("high = 0.3", f"high = {_toml_number(high)}").replace("runs = 6", f"runs = {runs}"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            spec = load_spec(p)
        except ConfigError:
            return
        draws = all_draws(spec)
    assert 1 <= spec.runs <= 10_000_000
    assert all(np.all(np.isfinite(v)) for v in draws.values())


def test_fuzz_suite_covers_every_numeric_field():
    """The fields the numeric fuzzers draw from are all the schema's numbers (none forgotten)."""
    assert len(NUMERIC_LEAVES) >= 40
    assert {"simulation.dt", "simulation.seed", "control.attitude_rate", "sensors.attitude_deg",
            "control.attitude.rate_filter_wn", "load.mass"} <= set(NUMERIC_LEAVES)
    assert not any(p.startswith("arm.joints") for p in NUMERIC_LEAVES)  # a table array: not --set-able


def test_fuzz_copy_is_unchanged_template(template, tmp_path_factory):
    from aeromanip.campaign.store import open_campaign

    rows = open_campaign(_copy(template, tmp_path_factory), allow_code_change=True).read_runs()
    assert {k: v.tolist() for k, v in rows.items()} == template[1]
    assert copy.deepcopy(template[1])["run"] == [0, 1, 2, 3, 4, 5] * 2


@FUZZ
@given(field=st.sampled_from(LEAVES), value=VALUES, command=st.sampled_from(["inspect", "inspect --json"]))
def test_fuzz_the_command_line(capsys, field, value, command):
    """The whole command in this process: exit 0 with output, or exit 2 with one error line; any
    other exception is a traceback and fails the test."""
    from aeromanip.cli.main import main

    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            rc = main([*command.split(), "--set", f"{field}={value}"])
        except SystemExit as exc:
            rc = exc.code
    out, err = capsys.readouterr()
    if rc == 0:
        assert out and err == ""
    else:
        assert rc == 2 and out == "" and len(err.splitlines()) == 1 and "error" in err, err[-500:]
