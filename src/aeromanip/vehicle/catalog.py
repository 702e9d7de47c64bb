"""The shipped vehicles (``data/vehicles/NAME.toml``) and loading a configuration for one.

A vehicle file is a configuration layer like ``--config``: it is merged over ``paper.toml`` and
holds only what it changes. :func:`load_vehicle_config` stacks paper.toml, the vehicle file, the
``--config`` file, then the ``--set`` overrides. A vehicle file's first comment line says what it
is; :func:`vehicle_summary` adds rotors, joints and actuation.
"""

from __future__ import annotations

import hashlib
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from aeromanip.config.schema import Config
from aeromanip.errors import VehicleError

PACKAGE = "aeromanip.data.vehicles"


def vehicles_folder() -> Path:
    """The folder of the shipped vehicle files."""
    return Path(str(resources.files(PACKAGE)))


def shipped_vehicles() -> dict[str, Path]:
    """Shipped vehicle names and their files, sorted by name."""
    return {p.stem: p for p in sorted(vehicles_folder().glob("*.toml"), key=lambda p: p.stem)}


def resolve_vehicle(name_or_path: str | Path) -> Path:
    """The file of a shipped vehicle name, or a vehicle file path; raises :class:`VehicleError`."""
    shipped = shipped_vehicles()
    text = str(name_or_path)
    if text in shipped:
        return shipped[text]
    p = Path(text)
    from aeromanip.safeio import path_stat, show_path

    st = path_stat(p, "vehicle", VehicleError)  # a path too long to look up is one line, not OSError
    if p.suffix == ".toml" or len(p.parts) > 1 or st is not None:
        if st is None or not stat.S_ISREG(st.st_mode):
            raise VehicleError(f"vehicle '{show_path(text)}': "
                               + ("no such file" if st is None else "is not a regular file"))
        return p
    raise VehicleError(f"vehicle '{text}': unknown (shipped: {', '.join(shipped)}; or give a .toml file)")


DEFAULT_VEHICLE = "paper"  # the vehicle of a run that names none (paper.toml alone)


@dataclass(frozen=True)
class VehicleChoice:
    """The vehicle a run uses: its name (a shipped name, or a vehicle file's stem, which also
    selects a scenario's ``[vehicles.NAME]`` table), its file and the file's SHA-256."""

    name: str
    file: str | None  # absolute path of the vehicle file (None: paper.toml alone)
    sha256: str | None  # of the vehicle file's bytes

    def as_json(self) -> dict[str, str | None]:
        return {"name": self.name, "file": self.file, "sha256": self.sha256}


def choose_vehicle(vehicle: str | Path | None) -> VehicleChoice:
    """The vehicle named by ``--vehicle NAME|FILE`` (None: the paper vehicle); raises
    :class:`aeromanip.errors.VehicleError` (a ConfigError) for an unknown name or a missing file."""
    if vehicle is None:
        return VehicleChoice(DEFAULT_VEHICLE, None, None)
    path = resolve_vehicle(vehicle)
    name = str(vehicle) if str(vehicle) in shipped_vehicles() else path.stem
    from aeromanip.safeio import read_text

    data = read_text(path, "vehicle file", error=VehicleError).encode("utf-8")  # bounded: not a 10 GB file
    return VehicleChoice(name, str(path.resolve()), hashlib.sha256(data).hexdigest())


def vehicle_description(path: str | Path) -> str:
    """The first comment line of a vehicle file (what it is)."""
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line.startswith("#"):
            return line.lstrip("#").strip()
        if line:
            break
    return ""


def load_vehicle_config(
    vehicle: str | Path | None = None, config_path: str | Path | None = None, overrides: Sequence[str] = ()
) -> Config:
    """paper.toml, then the ``vehicle`` (shipped name or file), then ``config_path``, then the
    ``section.key=value`` overrides, validated into a :class:`Config`."""
    from aeromanip.config.loader import (
        apply_overrides,
        config_from_document,
        default_document,
        merge_layer,
        read_toml,
    )

    doc = default_document()
    for layer in (resolve_vehicle(vehicle) if vehicle is not None else None, config_path):
        if layer is not None:
            doc = merge_layer(doc, read_toml(layer), Path(layer).parent)
    return config_from_document(apply_overrides(doc, overrides))


def vehicle_summary(cfg: Config) -> str:
    """``"6 rotors, 2 joints, rank 4 (under-actuated)"``."""
    from aeromanip.vehicle import allocation as alloc
    from aeromanip.vehicle.build import vehicle_spec

    v = vehicle_spec(cfg)
    r = alloc.rank(alloc.allocation_of(v.rotors))
    act = "fully actuated" if r == 6 else "under-actuated"
    joints = "no arm" if v.arm is None else f"{v.n_joints} joint{'s' if v.n_joints != 1 else ''}"
    return f"{v.n_rotors} rotors, {joints}, rank {r} ({act})"
