"""The warm ``run_scenario``'s Python setup: what is kept between runs, and that it changes nothing.

Parsed TOML texts, configs built from documents, vehicle specs and (in ``assemble_run`` without a
caller's memo) the plan, parameters, gains and initial state are kept for the process; each run
gets its own copies. Checked here: the kept parts are equal to freshly built ones, a run's
arrays are its own (writing to them does not reach the next run), and a changed input is never
answered from the cache.
"""

from __future__ import annotations

import numpy as np
import pytest

from aeromanip.config.loader import apply_overrides, config_from_document, default_document
from aeromanip.layout import Layout
from aeromanip.safeio import parse_toml
from aeromanip.sim import layout as SL
from aeromanip.sim.assemble import BATCH_KEYS, assemble_run, resolve_run


def test_parsed_text_is_kept_but_each_caller_gets_its_own_document() -> None:
    text = "[a]\nx = [1.0, 2.0]\ny = { z = 'w' }\n"
    d1 = parse_toml(text, "t")
    d1["a"]["x"].append(3.0)
    d1["a"]["y"]["z"] = "changed"
    d2 = parse_toml(text, "t")
    assert d2 == {"a": {"x": [1.0, 2.0], "y": {"z": "w"}}}
    assert parse_toml(text.replace("2.0", "5.0"), "t")["a"]["x"] == [1.0, 5.0]


def test_config_from_a_document_is_the_same_config_and_a_changed_one_is_not() -> None:
    doc = default_document()
    a, b = config_from_document(doc), config_from_document(default_document())
    assert a is b  # kept
    c = config_from_document(apply_overrides(doc, ["body.mass=3.5"]))
    assert c.body.mass == 3.5 and a.body.mass != 3.5
    assert config_from_document(doc) is a  # the changed copy did not replace it


def test_a_bad_document_fails_every_time() -> None:
    from aeromanip.errors import ConfigError

    doc = default_document()
    doc["body"]["mass"] = -1.0
    for _ in range(2):
        with pytest.raises(ConfigError, match="body.mass"):
            config_from_document(doc)


@pytest.mark.parametrize("vehicle", [None, "quad-hook"])
def test_kept_run_inputs_equal_fresh_ones_and_are_the_runs_own(vehicle: str | None) -> None:
    """assemble_run without a memo (kept for the process) against a fresh memo (built anew):
    equal arrays, and writing into one run's arrays does not reach the next run's."""
    sc, cfg, _ = resolve_run("grab", vehicle)
    fresh = assemble_run(cfg, sc, "backstepping", memo={}).batch_row()
    first = assemble_run(cfg, sc, "backstepping")
    row = first.batch_row()
    for k in BATCH_KEYS:
        np.testing.assert_array_equal(row[k], fresh[k], err_msg=k)
    for k in BATCH_KEYS:
        row[k][...] = np.nan  # a run that writes into its arrays (par and mpar may be one array)
    first.plan.reach_theta[...] = np.nan
    again = assemble_run(cfg, sc, "backstepping")
    for k in BATCH_KEYS:
        np.testing.assert_array_equal(again.batch_row()[k], fresh[k], err_msg=k)
    assert np.isfinite(again.plan.reach_theta).all()
    assert again.setup.par is not first.setup.par


def test_another_seed_or_law_is_built_for_itself() -> None:
    sc, cfg, _ = resolve_run("grab")
    a = assemble_run(cfg, sc, "backstepping", seed=1)
    b = assemble_run(cfg, sc, "pd", seed=2)
    assert a.sv[SL.SETTINGS.offset("seed")] == 1 and b.sv[SL.SETTINGS.offset("seed")] == 2
    np.testing.assert_array_equal(b.setup.cpar, assemble_run(cfg, sc, "pd", memo={}).setup.cpar)
    assert not np.array_equal(a.setup.cpar, b.setup.cpar)


def test_an_edited_urdf_is_read_again(tmp_path) -> None:
    """A URDF arm's Config holds the file's path, not its contents: runs built after the file
    changed (a notebook editing it) must see the new masses, not the process's kept parts."""
    import shutil
    from importlib.resources import files

    data = files("aeromanip.data") / "vehicles"
    for name in ("octo-6dof.toml", "octo-6dof.urdf"):
        shutil.copy(str(data / name), tmp_path / name)
    vehicle = str(tmp_path / "octo-6dof.toml")
    sc, cfg, _ = resolve_run("grab", vehicle)
    before = assemble_run(cfg, sc, "backstepping").setup.par.copy()
    urdf = tmp_path / "octo-6dof.urdf"
    text = urdf.read_text(encoding="utf-8")
    assert '<mass value="0.25"/>' in text
    urdf.write_text(text.replace('<mass value="0.25"/>', '<mass value="0.3"/>'), encoding="utf-8")
    sc2, cfg2, _ = resolve_run("grab", vehicle)
    after = assemble_run(cfg2, sc2, "backstepping").setup.par
    assert not np.array_equal(after, before)
    np.testing.assert_array_equal(after, assemble_run(cfg2, sc2, "backstepping", memo={}).setup.par)


@pytest.mark.parametrize("sizes", [{"nx": 19, "n_rotors": 6, "n_joints": 2}, {"nx": 13, "n_rotors": 4, "n_joints": 0},
                                   {"nx": 29, "n_rotors": 8, "n_joints": 6}])
def test_layout_slices_in_one_pass_equal_offset_and_width(sizes: dict[str, int]) -> None:
    lay: Layout = SL.LOG_ROW
    s = lay.slices(**sizes)
    assert list(s) == [f.name for f in lay]
    for f in lay:
        o = lay.offset(f.name, **sizes)
        assert s[f.name] == slice(o, o + lay.width(f.name, **sizes))
    assert max(v.stop for v in s.values()) == lay.size(**sizes)
