"""Load, override and validate a configuration into frozen dataclasses.

``load_config(path, overrides)`` reads the packaged ``paper.toml``, merges a user TOML file over
it (so a user file holds only what it changes), applies ``section.key=value`` overrides, checks
every key, type, unit bound and the physics that ties fields together, and returns a frozen
:class:`~aeromanip.config.schema.Config` with every optional field resolved to its documented
default. Any problem raises :class:`ConfigError` with one line naming the field, the value and
the reason.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from aeromanip.config.schema import Config, Link
from aeromanip.errors import ConfigError
from aeromanip.safeio import MAX_NESTING, nesting_depth, parse_toml, read_toml_file

# Bounds every number of every document obeys (a field's own bounds may be tighter): no physical
# quantity of a vehicle, task or controller here comes near 1e12 in SI units, and products of a
# few such numbers (m l^2, w_n^2, k1 k2 J) stay far from overflow, so no check or model term
# overflows into inf or NaN. Integers (seeds, signs, counts) stay exact as doubles (the loop keeps
# its settings, the noise seed included, in a float vector).
MAX_ABS_FLOAT = 1e12
MAX_INT = 2**53 - 1


def _fmt(value: Any) -> str:
    if isinstance(value, str):
        text = repr(value)
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, int) and value.bit_length() > 200:
        return f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    else:
        try:
            text = str(to_document(value)) if isinstance(value, tuple) else str(value)
        except (RecursionError, ValueError):  # a deeply nested list, an integer of thousands of digits
            text = "<a value too large to show>"
    # a one-line message stays readable whatever the value
    return text if len(text) <= 200 else text[:120] + f"... ({len(text)} characters)"


def _fail(path: str, value: Any, reason: str) -> typing.NoReturn:
    raise ConfigError(f"{path} = {_fmt(value)}: {reason}")


# ---------------------------------------------------------------- reading


def default_document() -> dict[str, Any]:
    """The packaged ``paper.toml`` as a plain dict."""
    text = resources.files("aeromanip.data").joinpath("paper.toml").read_text(encoding="utf-8")
    return parse_toml(text, "packaged paper.toml")


def read_toml(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """Read a TOML file, turning I/O and syntax problems into one-line :class:`ConfigError`: a
    regular file of bounded size (:func:`aeromanip.safeio.read_text`), nesting bounded."""
    return read_toml_file(path, what)


def merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge of ``over`` onto a copy of ``base``: tables merge, everything else replaces."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


_ARM_CHAIN_KEYS = ("urdf", "joints", "tip_link", "tip_offset", "torque_limit")


def _reset_arm_below(base: dict[str, Any], over_arm: Mapping[str, Any]) -> None:
    """A layer that names a new arm (``urdf`` or ``joints``) replaces the lower layers' arm chain
    (their urdf, joints, tip and torque limits); one that disables the arm drops their torque limits."""
    arm = base.get("arm")
    if not isinstance(arm, dict):
        return
    if "urdf" in over_arm or "joints" in over_arm:
        drop: tuple[str, ...] = _ARM_CHAIN_KEYS
    elif over_arm.get("enabled") is False:
        drop = ("torque_limit",)
    else:
        return
    for key in drop:
        if key not in over_arm:
            arm.pop(key, None)


def merge_layer(base: dict[str, Any], over: Mapping[str, Any], folder: str | Path | None = None) -> dict[str, Any]:
    """Merge one configuration layer (a vehicle or ``--config`` file) over ``base``.

    As :func:`merge`, and: a relative ``arm.urdf`` is made absolute against ``folder`` (the folder
    of the file that names it), and a layer naming a new arm replaces the lower layers' chain."""
    out = copy.deepcopy(base)
    over_arm = over.get("arm")
    if isinstance(over_arm, Mapping):
        _reset_arm_below(out, over_arm)
        urdf = over_arm.get("urdf")
        if isinstance(urdf, str) and urdf and folder is not None and not Path(urdf).is_absolute():
            over = dict(over)
            over["arm"] = dict(over_arm, urdf=str((Path(folder) / urdf).resolve()))
    return merge(out, over)


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"arm.link1.mass=0.4"`` -> (["arm", "link1", "mass"], 0.4). Values are TOML values
    (numbers, booleans, ``[1, 2]`` lists, quoted strings); a bare word is taken as a string."""
    if "=" not in text:
        raise ConfigError(f"override '{text}': expected section.key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise ConfigError(f"override '{text}': expected section.key=value")
    raw = raw.strip()
    try:
        doc = tomllib.loads(f"v = {raw}")
    except tomllib.TOMLDecodeError:
        # a bare word is a string; one with a line break or control character is a mistake
        # (two overrides pasted into one --set, say), not a value
        if any(ord(ch) < 32 or ord(ch) == 127 for ch in raw):
            raise ConfigError(f"override '{text}': the value holds a line break or control character; "
                              "give one key=value per --set") from None
        return parts, raw
    except (RecursionError, ValueError):
        doc = parse_toml(f"v = {raw}", f"override '{key}'")  # the same error, in one line
    if set(doc) != {"v"}:
        # "a=1\nb=2" parses as two keys: the second would be dropped silently
        raise ConfigError(f"override '{text}': holds more than one value (a line break?); "
                          "give one key=value per --set")
    if nesting_depth(doc) > MAX_NESTING:
        raise ConfigError(f"override '{key}': nests lists or tables more than {MAX_NESTING} levels deep")
    return parts, doc["v"]


def apply_overrides(doc: dict[str, Any], overrides: Sequence[str], schema: type = Config) -> dict[str, Any]:
    """Apply ``section.key=value`` overrides to a document; an unknown key is an error."""
    out = copy.deepcopy(doc)
    for text in overrides:
        parts, value = parse_override(text)
        if schema is Config and len(parts) == 2 and parts[0] == "arm":
            _reset_arm_below(out, {parts[1]: value})
        cls: Any = schema
        table = out
        for depth, name in enumerate(parts):
            fields = {f.name: f for f in dataclasses.fields(cls)}
            path = ".".join(parts[: depth + 1])
            if name not in fields:
                _fail(path, value, f"unknown key (known here: {', '.join(fields)})")
            ftype = _resolved_types(cls)[name]
            last = depth == len(parts) - 1
            if dataclasses.is_dataclass(ftype):
                if last:
                    _fail(path, value, "is a section; override one of its keys")
                table = table.setdefault(name, {})
                cls = ftype
            elif not last:
                _fail(path, value, f"'{name}' is a value, not a section")
            else:
                table[name] = value
    return out


# ---------------------------------------------------------------- building


@functools.cache
def _resolved_types(cls: type) -> dict[str, Any]:
    # get_type_hints evaluates the string annotations each call: cached, it is most of a build's cost
    return typing.get_type_hints(cls)


def _unwrap_optional(tp: Any) -> tuple[Any, bool]:
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0], True
    return tp, False


def _check_scalar(path: str, value: Any, check: str | None, unit: str) -> None:
    if check is None:
        return
    u = f" {unit}" if unit and unit != "-" else ""
    if check == "positive" and not value > 0:
        _fail(path, value, f"must be > 0{u}")
    if check == "nonnegative" and not value >= 0:
        _fail(path, value, f"must be >= 0{u}")
    if check == "sign" and value not in (-1, 1):
        _fail(path, value, "must be +1 or -1")


def _check_range(path: str, value: float, meta: Mapping[str, Any]) -> None:
    hi = meta.get("max")
    if hi is not None and value > hi:
        unit = meta.get("unit", "")
        u = f" {unit}" if unit and unit != "-" else ""
        _fail(path, value, f"must be <= {hi:g}{u}" + (f" ({meta['why']})" if meta.get("why") else ""))


def _convert(path: str, value: Any, tp: Any, meta: Mapping[str, Any]) -> Any:
    """Convert a TOML value to the field type ``tp``, checking type, length and bounds."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, path)
    if tp is str:
        choices = meta.get("choices") or ()
        if not isinstance(value, str):
            _fail(path, value, "expected a string" + (f" (one of {', '.join(choices)})" if choices else ""))
        if choices and value not in choices:
            _fail(path, value, f"must be one of {', '.join(choices)}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            _fail(path, value, "expected true or false")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(path, value, "expected a number")
        if isinstance(value, int) and abs(value) > MAX_ABS_FLOAT:
            _fail(path, value, f"must lie within +-{MAX_ABS_FLOAT:g}")
        if math.isnan(value) or (not math.isfinite(value) and meta.get("check") != "extended"):
            _fail(path, value, "must be finite")
        if math.isfinite(value) and abs(value) > MAX_ABS_FLOAT:
            _fail(path, value, f"must lie within +-{MAX_ABS_FLOAT:g}")
        _check_scalar(path, float(value), meta.get("check"), meta.get("unit", ""))
        _check_range(path, float(value), meta)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer() and abs(value) <= MAX_INT:
                value = int(value)
            else:
                _fail(path, value, "expected an integer")
        if abs(value) > MAX_INT:
            _fail(path, value, "must lie within +-(2^53 - 1) (integers are kept exactly as doubles)")
        _check_scalar(path, value, meta.get("check"), meta.get("unit", ""))
        _check_range(path, value, meta)
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            _fail(path, value, "expected a list")
        variadic = len(args) == 2 and args[1] is Ellipsis
        length = meta.get("length") if variadic else len(args)
        if length is not None and len(value) != length:
            _fail(path, value, f"expected a list of {length} values, got {len(value)}")
        elem_types = [args[0]] * len(value) if variadic else list(args)
        inner_meta = dict(meta)
        inner_meta["length"] = None
        return tuple(
            _convert(f"{path}[{i}]", v, t, inner_meta) for i, (v, t) in enumerate(zip(value, elem_types, strict=True))
        )
    _fail(path, value, f"unsupported type {tp}")


def build(cls: type, raw: Any, prefix: str = "") -> Any:
    """Build dataclass ``cls`` from a TOML table, rejecting unknown and missing keys."""
    if not isinstance(raw, Mapping):
        _fail(prefix or "config", raw, "expected a table")
    hints = _resolved_types(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in raw:
        if key not in fields:
            path = f"{prefix}.{key}" if prefix else key
            _fail(path, raw[key], f"unknown key (known here: {', '.join(fields)})")
    kwargs = {}
    for name, f in fields.items():
        path = f"{prefix}.{name}" if prefix else name
        tp, optional = _unwrap_optional(hints[name])
        if name not in raw:
            if optional:
                kwargs[name] = None
                continue
            raise ConfigError(f"{path}: missing (required{', a section' if dataclasses.is_dataclass(tp) else ''})")
        if dataclasses.is_dataclass(tp):
            kwargs[name] = build(tp, raw[name], path)
        else:
            kwargs[name] = _convert(path, raw[name], tp, f.metadata)
    return cls(**kwargs)


# ---------------------------------------------------------------- defaults and physics


def _resolve_link(path: str, link: Link) -> Link:
    com = link.length / 2.0 if link.com is None else link.com
    inertia = link.inertia
    if inertia is None:
        jt = link.mass * link.length * link.length / 12.0
        if not math.isfinite(jt):
            _fail(f"{path}.length", link.length, "too large: the default link inertia m l^2 / 12 overflows")
        inertia = (jt, 0.0, jt)
    return dataclasses.replace(link, com=com, inertia=inertia)


def resolve_defaults(cfg: Config) -> Config:
    """Fill the optional fields with their documented defaults (link CoM, slender-rod inertia, the
    arm's joints, ``arm.enabled``, the torque limits one per joint, an absolute ``arm.urdf``).
    Fields whose default is "absent" (``rotors.positions``, ``arm.urdf``, ...) stay ``None``."""
    from aeromanip.vehicle.build import resolve_arm

    arm = dataclasses.replace(
        cfg.arm,
        link1=_resolve_link("arm.link1", cfg.arm.link1),
        link2=_resolve_link("arm.link2", cfg.arm.link2),
    )
    return dataclasses.replace(cfg, arm=resolve_arm(arm))


_TRIANGLE = "principal moments violate the triangle inequality (no real body has them)"


def _check_link(path: str, link: Link) -> None:
    assert link.com is not None and link.inertia is not None
    if link.com > link.length:
        _fail(f"{path}.com", link.com, f"must lie on the link (<= length {link.length} m)")
    a, b, c = link.inertia
    # principal moments of a real body satisfy the triangle inequalities
    if a + b < c - 1e-12 or b + c < a - 1e-12 or a + c < b - 1e-12:
        _fail(f"{path}.inertia", link.inertia, _TRIANGLE)


def validate_physics(cfg: Config) -> None:
    """Checks that tie fields together; raises :class:`ConfigError`."""
    J = np.array(cfg.body.inertia)
    if not np.allclose(J, J.T, rtol=0, atol=1e-12):
        _fail("body.inertia", cfg.body.inertia, "must be symmetric")
    eig = np.linalg.eigvalsh(J)
    if eig.min() <= 0:
        _fail(
            "body.inertia", cfg.body.inertia, f"must be positive definite (smallest eigenvalue {eig.min():.4g} kg m^2)"
        )
    a, b, c = np.sort(eig)
    if a + b < c * (1 - 1e-9):
        _fail("body.inertia", cfg.body.inertia, _TRIANGLE)
    from aeromanip.vehicle.build import arm_kind, validate_vehicle

    if arm_kind(cfg.arm) == "paper":
        _check_link("arm.link1", cfg.arm.link1)
        _check_link("arm.link2", cfg.arm.link2)
    validate_vehicle(cfg)  # rotor layout, hover, arm chain, one initial angle per joint
    check_run_length(cfg, cfg.simulation.duration, "simulation.duration")
    _validate_rates(cfg)


MAX_STEPS = 50_000_000  # physics steps per run: 14 h of flight at 1 kHz, minutes to hours of compute
MAX_LOG_BYTES = 2 << 30  # a run's logged time series, allocated before the run starts


def check_run_length(cfg: Config, duration: float, where: str) -> int:
    """The number of physics steps of a run of ``duration`` s (named ``where`` in errors): at
    least one (a shorter run would report "ok" without having run), at most :data:`MAX_STEPS`,
    and its log (``simulation.log_rate``) within :data:`MAX_LOG_BYTES`. Checked before anything
    is allocated, so a typo in ``simulation.dt`` or a duration of 1e6 s is one line, not a
    MemoryError or an all-NaN result."""
    s = cfg.simulation
    steps = duration / s.dt  # both finite and positive (schema): at worst inf, never an exception
    if steps < 1.0 - 1e-9:
        _fail(where, duration, f"is shorter than one physics step (simulation.dt = {s.dt:g} s): nothing would run")
    if steps > MAX_STEPS:
        _fail(where, duration, f"would take {steps:.3g} physics steps of simulation.dt = {s.dt:g} s, more than "
                               f"the {MAX_STEPS:,} a run may take (raise simulation.dt or shorten the run)")
    from aeromanip.model.layout import state_size
    from aeromanip.sim.layout import LOG_ROW

    n_rot = len(cfg.rotors.positions) if cfg.rotors.positions is not None else len(cfg.rotors.angles_deg)
    nj = len(cfg.initial.theta_deg)
    per_log = s.log_rate * s.dt
    every = max(1, round(1.0 / per_log)) if per_log * MAX_STEPS >= 1.0 else MAX_STEPS
    rows = int(round(steps)) // every + 1
    size = rows * LOG_ROW.size(nx=state_size(n_rot, nj), n_rotors=n_rot, n_joints=nj) * 8
    if size > MAX_LOG_BYTES:
        _fail(where, duration, f"its log at simulation.log_rate = {s.log_rate:g} Hz would take {size / 2**30:.1f} GiB "
                               f"(limit {MAX_LOG_BYTES / 2**30:.0f} GiB); lower the log rate or shorten the run")
    return int(round(steps))


def _validate_rates(cfg: Config) -> None:
    """Controller and log rates must be whole fractions of the physics rate (integer step counters)."""
    dt = cfg.simulation.dt
    for path, rate in (
        ("control.attitude_rate", cfg.control.attitude_rate),
        ("control.position_rate", cfg.control.position_rate),
        ("simulation.log_rate", cfg.simulation.log_rate),
    ):
        per_step = rate * dt  # updates per physics step; may underflow to 0, never divided by before checked
        if per_step > 1.0 + 1e-9:
            _fail(path, rate, f"exceeds the physics rate 1/simulation.dt = {1.0 / dt:g} Hz")
        if per_step * MAX_STEPS < 1.0:
            _fail(path, rate, f"is too slow: fewer than one update in {MAX_STEPS:,} physics steps of {dt:g} s")
        steps = 1.0 / per_step
        if abs(steps - round(steps)) > 1e-6 * steps:
            _fail(path, rate, f"must divide the physics rate {1.0 / dt:g} Hz into a whole number of steps")
    if cfg.control.position.tilt_max_deg >= 90.0:
        _fail("control.position.tilt_max_deg", cfg.control.position.tilt_max_deg, "must be below 90 deg")
    dt_att = round(1.0 / (cfg.control.attitude_rate * dt)) * dt
    a = cfg.control.attitude
    if a.quat_filter_wn * dt_att > 0.5:
        _fail(
            "control.attitude.quat_filter_wn",
            a.quat_filter_wn,
            f"too fast for the attitude rate: w_n dt = {a.quat_filter_wn * dt_att:.3g} > 0.5 (RK4 filter step)",
        )


# ---------------------------------------------------------------- entry points


_CONFIGS: dict[Any, Config] = {}
_CONFIGS_MAX = 64


def _frozen(v: Any) -> Any:
    """A hashable image of a document (tables as sorted items, arrays as tuples, types kept:
    1 and 1.0 and True are different keys, as they are different inputs)."""
    if isinstance(v, Mapping):
        return ("{", tuple(sorted((k, _frozen(x)) for k, x in v.items())))
    if isinstance(v, list | tuple):
        return ("[", tuple(_frozen(x) for x in v))
    return (type(v).__name__, v)


def config_from_document(doc: Mapping[str, Any]) -> Config:
    """Validate a complete document (all required keys present) into a resolved Config.

    The same document gives the same Config (frozen): kept, so a run that resolves the same
    vehicle again (each ``run_scenario``) skips building and checking it. Not for a URDF arm
    (its file is read, and a relative path resolved, at each build)."""
    arm = doc.get("arm")
    key = None
    if not (isinstance(arm, Mapping) and arm.get("urdf")):
        try:
            key = _frozen(doc)
            hash(key)
        except TypeError:
            key = None
        if key is not None and key in _CONFIGS:
            return _CONFIGS[key]
    cfg = resolve_defaults(build(Config, doc))
    validate_physics(cfg)
    if key is not None:
        if len(_CONFIGS) >= _CONFIGS_MAX:
            _CONFIGS.clear()
        _CONFIGS[key] = cfg
    return cfg


def load_config(path: str | Path | None = None, overrides: Sequence[str] = ()) -> Config:
    """The packaged paper configuration, with a user file merged over it and overrides applied.

    >>> load_config(overrides=["body.mass=3.5"]).body.mass
    3.5
    """
    doc = default_document()
    if path is not None:
        doc = merge_layer(doc, read_toml(path), Path(path).parent)
    doc = apply_overrides(doc, overrides)
    return config_from_document(doc)


def to_document(obj: Any) -> Any:
    """A Config (or section) as plain dicts/lists, ready to write as TOML or JSON."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_document(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, float) and math.isinf(obj):
        return obj
    if isinstance(obj, tuple):
        return [to_document(v) for v in obj]
    return obj


def _without_none(v: Any) -> Any:
    # None is "absent" (a default the loader fills again): not written
    if isinstance(v, dict):
        return {k: _without_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_without_none(x) for x in v]
    return v


def to_toml(obj: Any) -> str:
    """Serialise a Config (or scenario) as TOML that :func:`load_config` reads back to an equal
    Config, with tomli-w. An empty table is written too: a required section with only optional
    keys ([arm] of a scenario whose arm holds still) must be there when the file is read back."""
    import tomli_w

    return tomli_w.dumps(_without_none(to_document(obj))).rstrip("\n")
