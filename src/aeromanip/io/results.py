"""Result folders: time series (HDF5), resolved config, seed and version, metrics; atomic.

A run folder holds::

    timeseries.h5   every logged signal as a named dataset with ``units`` and ``description``
                    attributes (readable from h5py, MATLAB's h5read, or any HDF5 tool)
    config.toml     the resolved configuration the run used (load it back with --config)
    scenario.json   the scenario, as run
    meta.json       scenario, controller, plant, vehicle (name, file, SHA-256), seed, package
                    version, command line
    metrics.json    the run's metrics

Every folder is written under a temporary name beside its destination and renamed into place in
one step, so an interrupted run leaves no folder that looks complete.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np

from aeromanip.analysis.derived import euler_series, inertia_series
from aeromanip.config.loader import ConfigError, to_document, to_toml
from aeromanip.model.chain import pack_chain
from aeromanip.sim.layout import LOG_ROW
from aeromanip.vehicle.build import vehicle_spec

MARKER = "meta.json"


def logged_datasets(trajectory) -> list[tuple[str, np.ndarray, str, str]]:
    """(name, data, units, description) of every logged signal: the fields of the log row
    (sim/layout.py LOG_ROW) that name a dataset, and those of its structured channels (the state,
    the reference); single columns become 1-D datasets."""
    out = []
    for f in LOG_ROW:
        if f.layout is not None:
            view = trajectory.view(f.name)
            fields = [(g, view[g.name]) for g in f.layout if g.dataset]
        else:
            fields = [(f, trajectory[f.name])] if f.dataset else []
        for g, data in fields:
            data = data[:, 0] if data.ndim == 2 and data.shape[1] == 1 else data
            out.append((g.dataset, data.astype(g.dtype) if g.dtype else data, g.unit, g.doc))
    return out


def _datasets(result) -> list[tuple[str, np.ndarray, str, str]]:
    """(name, data, units, description) of everything a run writes: the logged signals, and the
    Euler angles and J_tot derived from them."""
    tr = result.trajectory
    state = tr.view("x")
    v = vehicle_spec(result.cfg)
    J = inertia_series(np.ascontiguousarray(state.theta), pack_chain(v.arm), np.array(v.body_inertia))
    return [
        *logged_datasets(tr),
        ("euler", euler_series(np.ascontiguousarray(state.q)), "rad", "roll, pitch, yaw (Z-Y-X)"),
        ("J_tot", J, "kg m^2", "inertia about O_h, body axes, without the load (Eq. 11-12 corrected)"),
    ]


def check_destination(dest: Path) -> None:
    """Refuse, before any work, an output that cannot be written or would overwrite other data.

    ``dest`` may be missing (it is created, with its parents), empty, or an earlier aeromanip
    result (it holds meta.json, and is replaced)."""
    dest = Path(dest)
    if dest.exists() and not dest.is_dir():
        raise ConfigError(f"output '{dest}': exists and is not a folder")
    if dest.is_dir() and any(dest.iterdir()) and not (dest / MARKER).exists():
        raise ConfigError(f"output '{dest}': exists and is not an aeromanip result folder; choose another --out")
    ancestor = dest.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(f"output '{dest}': cannot be created, '{ancestor}' is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(f"output '{dest}': cannot write in '{ancestor}' (permission denied)")


@contextlib.contextmanager
def atomic_folder(dest: Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``dest``; on success it replaces ``dest`` in one rename.

    ``dest`` is checked by :func:`check_destination` first. On an exception the temporary folder
    is removed and ``dest`` is left as it was."""
    dest = Path(dest)
    check_destination(dest)
    parent = dest.parent if str(dest.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.tmp-", dir=parent))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; a result folder is not
    except OSError as exc:
        raise ConfigError(f"output '{dest}': cannot write there ({exc.strerror})") from None
    try:
        yield tmp
        if dest.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.old-", dir=parent))
            os.replace(dest, old / "x")
            os.replace(tmp, dest)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_run_files(result, folder: Path) -> None:
    """Write one run's files into ``folder`` (which the caller makes atomic)."""
    folder = Path(folder)
    meta = dict(result.meta(), command=" ".join(sys.argv))
    with h5py.File(folder / "timeseries.h5", "w") as f:
        for k, v in meta.items():
            f.attrs[k] = json.dumps(v) if isinstance(v, dict) else v  # HDF5 attributes hold no mappings
        f.attrs["config_toml"] = to_toml(result.cfg)
        if result.plan.object_position is not None:
            f.attrs["object_position_m"] = result.plan.object_position
        for name, data, units, desc in _datasets(result):
            d = f.create_dataset(name, data=np.ascontiguousarray(data))
            d.attrs["units"] = units
            d.attrs["description"] = desc
    (folder / "config.toml").write_text(to_toml(result.cfg) + "\n", encoding="utf-8")
    (folder / "scenario.json").write_text(json.dumps(to_document(result.scenario), indent=2) + "\n", encoding="utf-8")
    (folder / "meta.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    (folder / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n", encoding="utf-8")


def write_run(result, dest: Path) -> Path:
    """Write one run as a result folder at ``dest``, atomically."""
    with atomic_folder(Path(dest)) as tmp:
        write_run_files(result, tmp)
    return Path(dest)


def load_timeseries(folder: Path) -> dict[str, np.ndarray]:
    """Every dataset of a run's timeseries.h5 as arrays, plus ``attrs`` (file attributes)."""
    path = Path(folder) / "timeseries.h5"
    if not path.exists():
        raise ConfigError(f"result '{folder}': no timeseries.h5 (not an aeromanip run folder)")
    with h5py.File(path, "r") as f:
        out = {k: f[k][()] for k in f.keys()}
        out["attrs"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in f.attrs.items()}
    return out
