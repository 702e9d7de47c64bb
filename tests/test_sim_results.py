"""Result folders (io/results.py): HDF5 time series equal to the log, attributes, config round
trip, metadata, and atomic writing."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from aeromanip import __version__
from aeromanip.analysis.derived import euler_series, inertia_series
from aeromanip.config.loader import ConfigError, load_config
from aeromanip.errors import ResultsError
from aeromanip.io import results as R
from aeromanip.model import layout as L
from aeromanip.model.chain import pack_chain
from aeromanip.vehicle.build import vehicle_spec
from sim_helpers import run_cached, temp_leftovers

FILES = {"timeseries.h5", "config.toml", "scenario.toml", "scenario.json", "meta.json", "metrics.json"}


@pytest.fixture(scope="module")
def grab_run():
    return run_cached("grab", "backstepping", ("wind.gust_sigma=0.3",), 2)


@pytest.fixture(scope="module")
def written(grab_run, tmp_path_factory) -> Path:
    return R.write_run(grab_run, tmp_path_factory.mktemp("res") / "grab-bs")


def _expected(result) -> dict[str, np.ndarray]:
    tr = result.trajectory
    x = tr["x"]
    n = len(result.cfg.rotors.angles_deg)
    ref = tr["ref"]
    return {
        "time": tr["t"],
        "position": x[:, L.X_P : L.X_P + 3],
        "velocity": x[:, L.X_V : L.X_V + 3],
        "quaternion": x[:, L.X_Q : L.X_Q + 4],
        "rate": x[:, L.X_W : L.X_W + 3],
        "theta": x[:, L.X_TH : L.X_TH + 2],
        "theta_rate": x[:, L.x_thd(2) : L.x_thd(2) + 2],
        "rotor_thrust": x[:, L.x_rotor(2) : L.x_rotor(2) + n],
        "rotor_command": tr["f_cmd"],
        "joint_torque": tr["tau_j"],
        "desired_quaternion": tr["q_d"],
        "position_reference": ref[:, 0:3],
        "velocity_reference": ref[:, 3:6],
        "acceleration_reference": ref[:, 6:9],
        "yaw_reference": ref[:, 9],
        "end_effector": tr["ee"],
        "grasped": tr["grasped"],
        "wind": tr["wind"],
        "allocation_flags": tr["alloc_flags"],
    }


def test_folder_holds_the_files(written: Path) -> None:
    assert {p.name for p in written.iterdir()} == FILES
    assert temp_leftovers(written.parent) == []


def test_timeseries_equal_the_log_bit_for_bit(grab_run, written: Path) -> None:
    ts = R.load_timeseries(written)
    exp = _expected(grab_run)
    for name, want in exp.items():
        got = ts[name]
        assert got.shape == want.shape, name
        if name in ("grasped", "allocation_flags"):  # stored as integers, the values are 0/1, flags
            assert np.array_equal(got.astype(float), want), name
        else:
            assert got.dtype == np.float64, name
            assert got.tobytes() == np.ascontiguousarray(want).tobytes(), name
    # the derived signals are those of the logged state
    x = grab_run.trajectory["x"]
    assert np.array_equal(ts["euler"], euler_series(np.ascontiguousarray(x[:, L.X_Q : L.X_Q + 4])))
    v = vehicle_spec(grab_run.cfg)  # inertia_series reads the packed chain and J_h (any arm)
    J = inertia_series(np.ascontiguousarray(x[:, L.X_TH : L.X_TH + 2]), pack_chain(v.arm), np.array(v.body_inertia))
    assert np.array_equal(ts["J_tot"], J)
    assert ts["grasped"].max() == 1 and ts["grasped"][0] == 0


def test_every_dataset_has_units_and_description(written: Path) -> None:
    with h5py.File(written / "timeseries.h5", "r") as f:
        names = list(f.keys())
        # 21 before pick and place ("released") and the adaptive law's two estimates, then its
        # load offset and body mass estimates (issue 12)
        assert len(names) == 26
        for k in names:
            units = f[k].attrs["units"]
            desc = f[k].attrs["description"]
            assert isinstance(units, str) and units, k
            assert isinstance(desc, str) and len(desc) > 3, k
        assert f["position"].attrs["units"] == "m"
        assert f["rotor_thrust"].attrs["units"] == "N"
        assert f["J_tot"].attrs["units"] == "kg m^2"
        assert f["time"].attrs["units"] == "s"


def test_file_attributes(grab_run, written: Path) -> None:
    attrs = R.load_timeseries(written)["attrs"]
    assert attrs["scenario"] == "grab" and attrs["controller"] == "backstepping"
    assert attrs["seed"] == 2 and attrs["version"] == __version__ and attrs["plant"] == "paper"
    assert np.array_equal(attrs["object_position_m"], grab_run.plan.object_position)
    assert "[control.attitude]" in attrs["config_toml"]


def test_config_toml_loads_back_to_the_same_config(grab_run, written: Path) -> None:
    cfg = load_config(written / "config.toml")
    # the run's config with what the command line chose recorded in it, so that it reruns exactly
    assert cfg == R.rerun_config(grab_run)
    assert (cfg.control.controller, cfg.simulation.seed, cfg.simulation.plant) == ("backstepping", 2, "paper")
    assert cfg.wind.gust_sigma == 0.3


def test_meta_and_metrics_json(grab_run, written: Path) -> None:
    meta = json.loads((written / "meta.json").read_text())
    assert meta["seed"] == 2
    assert meta["version"] == __version__
    assert meta["scenario"] == "grab"
    assert meta["controller"] == "backstepping"
    assert "command" in meta
    assert meta["vehicle"] == {"name": "paper", "file": None, "sha256": None}  # no --vehicle: paper.toml alone
    metrics = json.loads((written / "metrics.json").read_text())
    assert metrics == grab_run.metrics
    sc = json.loads((written / "scenario.json").read_text())
    assert sc["name"] == "grab" and sc["arm"]["reach_start"] == 9.0


def test_run_without_object_has_no_object_attribute(tmp_path: Path) -> None:
    r = run_cached("hover", "pd")
    ts = R.load_timeseries(R.write_run(r, tmp_path / "hover"))
    assert "object_position_m" not in ts["attrs"]
    assert json.loads((tmp_path / "hover" / "metrics.json").read_text())["ee_error_m"] is None


def test_load_timeseries_refuses_a_non_result(tmp_path: Path) -> None:
    with pytest.raises(ResultsError, match="no timeseries.h5") as exc:  # a result folder's error
        R.load_timeseries(tmp_path)
    assert "\n" not in str(exc.value)


# ---------------------------------------------------------------- atomicity


def test_exception_inside_atomic_folder_leaves_nothing(tmp_path: Path) -> None:
    dest = tmp_path / "out"
    with pytest.raises(RuntimeError, match="boom"):
        with R.atomic_folder(dest) as tmp:
            assert tmp.parent == tmp_path and tmp.is_dir()
            (tmp / "meta.json").write_text("{}")
            raise RuntimeError("boom")
    assert not dest.exists()
    assert list(tmp_path.iterdir()) == []


def test_interrupt_inside_atomic_folder_leaves_nothing(tmp_path: Path) -> None:
    dest = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        with R.atomic_folder(dest) as tmp:
            (tmp / "timeseries.h5").write_bytes(b"partial")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def _partial_writer(monkeypatch, exc: BaseException) -> None:
    """write_run_files that writes meta.json and half a time series file, then dies."""

    def partial(result, folder):
        folder = Path(folder)
        (folder / "meta.json").write_text(json.dumps(result.meta()))
        (folder / "timeseries.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
        raise exc

    monkeypatch.setattr(R, "write_run_files", partial)


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_run_killed_mid_write_leaves_no_complete_looking_folder(grab_run, tmp_path: Path, monkeypatch, exc) -> None:
    dest = tmp_path / "run"
    _partial_writer(monkeypatch, exc)
    with pytest.raises(type(exc)):
        R.write_run(grab_run, dest)
    assert not dest.exists()
    assert list(tmp_path.iterdir()) == []


def test_run_killed_mid_write_keeps_the_previous_result(grab_run, tmp_path: Path, monkeypatch) -> None:
    dest = R.write_run(grab_run, tmp_path / "run")
    before = {p.name: p.read_bytes() for p in dest.iterdir()}
    _partial_writer(monkeypatch, OSError(5, "I/O error"))
    with pytest.raises(OSError):
        R.write_run(grab_run, dest)
    assert {p.name: p.read_bytes() for p in dest.iterdir()} == before
    assert temp_leftovers(tmp_path) == []


def test_existing_non_result_folder_is_refused(grab_run, tmp_path: Path) -> None:
    dest = tmp_path / "precious"
    dest.mkdir()
    (dest / "thesis.tex").write_text("do not delete")
    with pytest.raises(ConfigError) as exc:
        R.write_run(grab_run, dest)
    msg = str(exc.value)
    assert "\n" not in msg and "not an aeromanip result folder" in msg and str(dest) in msg
    assert [p.name for p in dest.iterdir()] == ["thesis.tex"]
    assert (dest / "thesis.tex").read_text() == "do not delete"
    assert temp_leftovers(tmp_path) == []


def test_existing_file_is_refused(grab_run, tmp_path: Path) -> None:
    dest = tmp_path / "a-file"
    dest.write_text("x")
    with pytest.raises(ConfigError, match="exists and is not a folder"):
        R.write_run(grab_run, dest)
    assert dest.read_text() == "x"


def test_existing_result_folder_is_replaced(grab_run, tmp_path: Path) -> None:
    dest = R.write_run(run_cached("hover", "pd"), tmp_path / "run")
    (dest / "stale-extra.txt").write_text("from the old run")
    R.write_run(grab_run, dest)
    assert {p.name for p in dest.iterdir()} == FILES
    assert json.loads((dest / "meta.json").read_text())["scenario"] == "grab"
    assert R.load_timeseries(dest)["time"].shape == grab_run.trajectory["t"].shape
    assert temp_leftovers(tmp_path) == []
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_empty_existing_folder_is_used(grab_run, tmp_path: Path) -> None:
    dest = tmp_path / "empty"
    dest.mkdir()
    R.write_run(grab_run, dest)
    assert {p.name for p in dest.iterdir()} == FILES


def test_missing_parents_are_created(grab_run, tmp_path: Path) -> None:
    dest = R.write_run(grab_run, tmp_path / "a" / "b" / "run")
    assert {p.name for p in dest.iterdir()} == FILES
