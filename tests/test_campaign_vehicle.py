"""Campaigns on another vehicle: ``vehicle = NAME|FILE`` in the spec (a path relative to the spec
file), the scenario's per-vehicle table applied, the choice recorded in the resolved spec, and the
runs equal to ``aeromanip run`` on that vehicle (one assembly)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from aeromanip.campaign.engine import run_chunk
from aeromanip.campaign.spec import Chunk, load_spec, spec_from_stored, spec_to_document
from aeromanip.config.loader import ConfigError
from aeromanip.vehicle.catalog import shipped_vehicles
from campaign_helpers import write_spec

HOOK_TABLE = """
[vehicles.quad-hook.arm]
times = [0.0]
theta_deg = [[0.0]]
[vehicles.quad-hook.object]
position = [0.0, 0.17677669529663687, 0.7732233047033631]
"""


def _hook_spec(tmp_path: Path, vehicle: str) -> Path:
    p = write_spec(tmp_path, "", runs=2, chunk_size=2, controllers=("backstepping",), extra=f'vehicle = "{vehicle}"')
    scen = tmp_path / "short-grab.toml"
    scen.write_text(scen.read_text() + HOOK_TABLE)
    return p


def test_spec_names_a_shipped_vehicle_and_records_it(tmp_path: Path) -> None:
    spec = load_spec(_hook_spec(tmp_path, "quad-hook"))
    f = shipped_vehicles()["quad-hook"]
    assert spec.vehicle == {"name": "quad-hook", "file": str(f.resolve()),
                            "sha256": hashlib.sha256(f.read_bytes()).hexdigest()}
    assert spec.scenario.arm.theta_deg == ((0.0,),)  # the scenario's quad-hook table
    assert spec.base["body"]["mass"] == 1.5 and len(spec.base["arm"]["joints"]) == 1
    again = spec_from_stored(spec_to_document(spec))  # what a resumed campaign reads back
    assert again.vehicle == spec.vehicle and again.scenario == spec.scenario


def test_vehicle_file_is_relative_to_the_spec(tmp_path: Path) -> None:
    own = tmp_path / "vehicles" / "quad-hook.toml"
    own.parent.mkdir()
    own.write_bytes(shipped_vehicles()["quad-hook"].read_bytes())
    spec = load_spec(_hook_spec(tmp_path, "vehicles/quad-hook.toml"))
    assert spec.vehicle["name"] == "quad-hook" and spec.vehicle["file"] == str(own.resolve())


def test_bad_vehicle_in_a_spec_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^vehicle '.*nope.toml': no such file$"):
        load_spec(_hook_spec(tmp_path, "nope.toml"))


def test_campaign_runs_grasp_with_the_hook(tmp_path: Path) -> None:
    spec = load_spec(_hook_spec(tmp_path, "quad-hook"))
    res = run_chunk(spec, Chunk("backstepping", 0, 0, 2), parallel=False)
    assert list(res.columns["status"]) == ["ok", "ok"]
    assert np.all(res.columns["grasped"]), res.columns["min_ee_distance_m"]
