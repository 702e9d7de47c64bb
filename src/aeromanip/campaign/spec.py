"""Campaign specification: a TOML file read and validated into a frozen, self-contained spec.

A campaign compares controllers over many runs of one scenario, each run with its own draws of
uncertain fields and its own noise seed. The file (see ``examples/campaigns/grab-robustness.toml``)::

    name = "grab-robustness"
    scenario = "grab"                 # a shipped scenario or a .toml file (relative to this file)
    vehicle = "octo-6dof"             # optional: a shipped vehicle or a vehicle file (relative to this file)
    config = "vehicle.toml"           # optional config file merged over the vehicle (or paper.toml)
    set = ["wind.gust_sigma=0.5"]     # optional overrides for every run
    plant = "paper"                   # paper or full
    controllers = ["backstepping", "pd"]
    runs = 1000                       # per controller; run i of every controller shares its draws
    seed = 1                          # master seed
    chunk_size = 100                  # runs per chunk (the unit of saving and of distribution)

    [success]                         # a run succeeds when all the given conditions hold
    grasp = true
    max_tilt_deg = 30.0

    [[vary]]                          # one uncertain field
    field = "body.mass"               # a config field, an element "body.inertia[0][0]", or "scenario.*"
    dist = "normal"                   # uniform (low, high), normal (mean, std, optional clip), choice (values)
    mean = 0.0
    std = 0.05
    clip = [-0.1, 0.1]
    mode = "relative"                 # absolute: the draw is the value; relative: nominal * (1 + draw);
                                      # offset: nominal + draw
    target = "plant"                  # plant: the truth (the controller keeps the nominal value);
                                      # controller: its belief only; both: the same draw for both

Fields of ``control.*`` are the controller's own (target ``controller``); ``sensors``, ``wind``
and ``initial`` describe the world (target ``plant``). ``scenario.object.*`` may aim at either
side: ``both`` (the default) moves the object and the controller knows where; ``plant`` moves it
where the controller does not look (a perception error); the rest of ``scenario.*`` (references,
arm motion, timing) is the task itself (target ``both``). ``simulation.*`` is the same for every
run (set it with ``set``). Everything is checked on load with one-line errors
naming the field; the resolved spec (scenario and vehicle config included, no file references)
is stored in the campaign folder, so a resumed campaign runs exactly what was started.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aeromanip.config.loader import (
    MAX_ABS_FLOAT,
    ConfigError,
    _resolved_types,
    _unwrap_optional,
    apply_overrides,
    build,
    config_from_document,
    default_document,
    merge_layer,
    read_toml,
    to_document,
)
from aeromanip.config.schema import Config, _f, _opt
from aeromanip.control.layout import CONTROLLER_KINDS
from aeromanip.scenarios.loader import load_scenario, plan, validate_scenario
from aeromanip.scenarios.schema import Scenario
from aeromanip.vehicle.catalog import choose_vehicle, shipped_vehicles

DISTRIBUTIONS = ("uniform", "normal", "choice")
MODES = ("absolute", "relative", "offset")
TARGETS = ("plant", "controller", "both")
CAMPAIGN_PLANTS = ("paper", "full")  # compiled plants; MuJoCo runs step from Python, too slow for thousands
FORMATS = ("auto", "parquet", "csv")

PHYSICAL_SECTIONS = ("environment", "body", "rotors", "arm", "load", "drag")
CONTROLLER_SECTIONS = ("control",)
WORLD_SECTIONS = ("sensors", "wind", "initial", "scenario")
SCENARIO_FIXED = ("name", "description", "config")


@dataclass(frozen=True)
class Success:
    grasp: bool | None = _opt("-", "require the grasp (default: true when the scenario has an object)")
    max_tilt_deg: float | None = _opt("deg", "largest tilt allowed over the run", "positive")
    max_ee_error: float | None = _opt("m", "largest end-effector error at the end of the reach", "positive")
    max_position_error: float | None = _opt("m", "largest O_h position error allowed over the run", "positive")


@dataclass(frozen=True)
class Output:
    format: str | None = _opt("-", "per-run table format (auto: Parquet if pyarrow is installed, else CSV)",
                              choices=FORMATS)
    trajectory_rate: float | None = _opt("Hz", "also keep each run's trajectory at this rate (0: metrics only)",
                                         "nonnegative")


@dataclass(frozen=True)
class VaryFile:
    field: str = _f("-", "the uncertain field")
    dist: str = _f("-", "distribution", choices=DISTRIBUTIONS)
    mode: str | None = _opt("-", "how the draw applies to the nominal value (default absolute)", choices=MODES)
    target: str | None = _opt("-", "who sees the draw", choices=TARGETS)
    low: float | None = _opt("", "uniform: lower bound")
    high: float | None = _opt("", "uniform: upper bound")
    mean: float | None = _opt("", "normal: mean")
    std: float | None = _opt("", "normal: standard deviation", "nonnegative")
    clip: tuple[float, float] | None = _opt("", "normal: draws outside [lo, hi] are set to the bound")


@dataclass(frozen=True)
class CampaignFile:
    name: str = _f("-", "campaign name")
    scenario: str = _f("-", "shipped scenario name or scenario .toml file")
    controllers: tuple[str, ...] = _f("-", "controllers to compare")
    runs: int = _f("-", "runs per controller", "positive", max=10_000_000,
                   why="every run's draws and seed are made at once, in memory")
    seed: int = _f("-", "master seed of the draws and the noise", "nonnegative")
    description: str | None = _opt("-", "one line on what the campaign asks")
    vehicle: str | None = _opt("-", "shipped vehicle name or vehicle .toml file (default: the paper's)")
    config: str | None = _opt("-", "config file merged over the vehicle file (or paper.toml)")
    set: tuple[str, ...] | None = _opt("-", "overrides section.key=value for every run")
    plant: str | None = _opt("-", "plant (default paper)", choices=CAMPAIGN_PLANTS)
    chunk_size: int | None = _opt("-", "runs per chunk (default 100)", "positive", max=100_000,
                                  why="a chunk's runs are built and held in memory at once")
    success: Success | None = _opt("", "success criteria")
    output: Output | None = _opt("", "what is stored per run")


@dataclass(frozen=True)
class Vary:
    """One uncertain field, resolved: ``path`` the config (or scenario) keys, ``index`` the
    element indices (empty: the whole value), ``kind`` its value type, ``sides`` who sees the
    draw (``plant``, ``controller``), ``nominal`` the whole field's base value (defaults resolved:
    what relative and offset draws apply to)."""

    field: str
    dist: str
    mode: str
    target: str
    low: float | None
    high: float | None
    mean: float | None
    std: float | None
    clip: tuple[float, float] | None
    values: tuple[Any, ...]
    weights: tuple[float, ...] | None
    path: tuple[str, ...]
    index: tuple[int, ...]
    kind: str  # "float", "int", "bool", "str"
    sides: tuple[str, ...]
    nominal: Any

    @property
    def column(self) -> str:
        """Name of the draw's column in the per-run table."""
        return f"{self.target}:{self.field}"

    @property
    def is_scenario(self) -> bool:
        return self.path[0] == "scenario"


@dataclass(frozen=True)
class CampaignSpec:
    """Everything a campaign needs, with no reference to files: scenario and base config resolved."""

    name: str
    description: str
    scenario: Scenario
    base: dict  # the vehicle config document (paper.toml, config file, scenario and spec overrides), defaults
    # not yet resolved, so a link's default CoM and inertia follow its drawn mass and length
    controllers: tuple[str, ...]
    runs: int
    seed: int
    chunk_size: int
    plant: str
    success: Success
    table_format: str  # "parquet" or "csv"
    trajectory_rate: float
    varies: tuple[Vary, ...]
    source: str  # the spec file's text, for the record
    vehicle: dict | None = None  # the vehicle chosen: name, file, sha256 (None: the paper's)

    @property
    def n_chunks_per_controller(self) -> int:
        return -(-self.runs // self.chunk_size)

    def chunks(self) -> list[Chunk]:
        """All chunks, controller by controller, in run order."""
        out = []
        for c in self.controllers:
            for j in range(self.n_chunks_per_controller):
                start = j * self.chunk_size
                out.append(Chunk(c, j, start, min(self.runs, start + self.chunk_size)))
        return out


@dataclass(frozen=True)
class Chunk:
    controller: str
    index: int
    start: int
    stop: int

    @property
    def name(self) -> str:
        return f"{self.controller}-{self.index:05d}"

    @property
    def n_runs(self) -> int:
        return self.stop - self.start


# ---------------------------------------------------------------- field paths

_FIELD_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)((?:\[\d+\])*)$")


def _leaf_type(path: tuple[str, ...], where: str) -> Any:
    """The schema type of a config or scenario leaf, or a one-line error."""
    cls: Any = Scenario if path[0] == "scenario" else Config
    keys = path[1:] if path[0] == "scenario" else path
    tp: Any = cls
    for depth, key in enumerate(keys):
        if not dataclasses.is_dataclass(tp):
            raise ConfigError(f"{where}: '{'.'.join(path[: depth + 1])}' is a value, not a section")
        hints = _resolved_types(tp)
        if key not in hints:
            known = ", ".join(f.name for f in dataclasses.fields(tp))
            raise ConfigError(f"{where}: unknown key '{key}' (known here: {known})")
        tp, _ = _unwrap_optional(hints[key])
    if dataclasses.is_dataclass(tp):
        raise ConfigError(f"{where}: is a section; vary one of its keys")
    return tp


def _index_type(tp: Any, index: tuple[int, ...], nominal: Any, where: str) -> tuple[Any, Any]:
    """Descend ``index`` into a tuple type and the nominal value."""
    for i in index:
        if typing.get_origin(tp) is not tuple:
            raise ConfigError(f"{where}: cannot index a single value")
        if not isinstance(nominal, list) or i >= len(nominal):
            raise ConfigError(f"{where}: index {i} is out of range (the value has {len(nominal or [])} elements)")
        args = typing.get_args(tp)
        tp = args[0] if len(args) == 2 and args[1] is Ellipsis else args[i]
        nominal = nominal[i]
    return tp, nominal


def _kind(tp: Any) -> str:
    while typing.get_origin(tp) is tuple:
        tp = typing.get_args(tp)[0]
    return {float: "float", int: "int", bool: "bool", str: "str"}[tp]


def get_path(doc: dict, path: tuple[str, ...]) -> Any:
    node: Any = doc
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


def _default_target(path: tuple[str, ...]) -> str:
    if path[0] == "scenario":
        return "both"
    return "controller" if path[0] in CONTROLLER_SECTIONS else "plant"


def _sides(target: str) -> tuple[str, ...]:
    return ("plant", "controller") if target == "both" else (target,)


def freeze(v: Any) -> Any:
    """Nested lists as nested tuples (a Vary is hashable)."""
    return tuple(freeze(x) for x in v) if isinstance(v, (list, tuple)) else v


def thaw(v: Any) -> Any:
    return [thaw(x) for x in v] if isinstance(v, (list, tuple)) else v


def _all_zero(v: Any) -> bool:
    return all(_all_zero(x) for x in v) if isinstance(v, list) else v == 0


# ---------------------------------------------------------------- loading


def _resolve_vary(i: int, raw: Any, base: dict, scenario_doc: dict) -> Vary:
    where = f"vary[{i}]"
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a table ([[vary]] with field, dist, ...)")
    raw = dict(raw)
    values = raw.pop("values", None)
    weights = raw.pop("weights", None)
    vf = build(VaryFile, raw, where)
    m = _FIELD_RE.match(vf.field)
    if not m:
        raise ConfigError(f"{where}.field = {vf.field!r}: expected section.key or section.key[i] (e.g. body.mass)")
    path = tuple(m.group(1).split("."))
    index = tuple(int(k) for k in re.findall(r"\[(\d+)\]", m.group(2)))
    where = f"vary[{i}] ({vf.field})"
    section = path[0]
    if section == "simulation":
        raise ConfigError(f"{where}: simulation settings are the same for every run; set them with 'set'")
    if section == "scenario" and len(path) > 1 and path[1] in SCENARIO_FIXED:
        raise ConfigError(f"{where}: the scenario's {path[1]} cannot vary")
    if path == ("control", "controller"):
        raise ConfigError(f"{where}: the controllers to compare are the campaign's 'controllers' list")
    if section not in PHYSICAL_SECTIONS + CONTROLLER_SECTIONS + WORLD_SECTIONS:
        known = ", ".join(PHYSICAL_SECTIONS + CONTROLLER_SECTIONS + WORLD_SECTIONS)
        raise ConfigError(f"{where}: unknown section '{section}' (known: {known})")
    if len(path) < 2:
        raise ConfigError(f"{where}: is a section; vary one of its keys")
    tp = _leaf_type(path, where)
    nominal_doc = scenario_doc if section == "scenario" else base
    whole = get_path(nominal_doc, path[1:] if section == "scenario" else path)
    tp, nominal = _index_type(tp, index, whole, where)
    kind = _kind(tp)
    target = vf.target or _default_target(path)
    if section in CONTROLLER_SECTIONS and target != "controller":
        raise ConfigError(f"{where}: target = {target!r}: control.* is the controller's own; use 'controller'")
    if section == "scenario":
        if path[1] != "object" and target != "both":
            raise ConfigError(f"{where}: target = {target!r}: the scenario's {path[1]} is the task, known to both "
                              "sides; use 'both' (only scenario.object.* may differ between world and controller)")
    elif section in WORLD_SECTIONS and target != "plant":
        raise ConfigError(f"{where}: target = {target!r}: {section} describes the world; use 'plant'")
    mode = vf.mode or "absolute"
    is_list = isinstance(nominal, list)
    if mode != "absolute":
        if kind not in ("float",):
            raise ConfigError(f"{where}: mode = {mode!r} needs a numeric field ({kind} here); use absolute")
        if nominal is None:
            raise ConfigError(f"{where}: mode = {mode!r} needs a nominal value, and the field is not set")
        if mode == "relative" and _all_zero(nominal):
            raise ConfigError(f"{where}: mode = 'relative' on a nominal value of 0 never changes it; "
                              "use 'offset' or 'absolute'")
    elif is_list:
        raise ConfigError(f"{where}: an absolute draw is one value; vary one element, e.g. {vf.field}[0]")
    _check_distribution(where, vf, values, weights, kind)
    if vf.dist == "choice":
        values = tuple(_convert_choice(where, v, kind) for v in values)
        if weights is not None:
            total = float(sum(weights))
            weights = tuple(float(w) / total for w in weights)
    else:
        values = ()
        if kind not in ("float",):
            raise ConfigError(f"{where}: dist = {vf.dist!r} draws numbers, the field is {kind}; use dist = 'choice'")
    return Vary(vf.field, vf.dist, mode, target, vf.low, vf.high, vf.mean, vf.std, vf.clip, values, weights,
                path, index, kind, _sides(target), freeze(whole))


def _check_distribution(where: str, vf: VaryFile, values: Any, weights: Any, kind: str) -> None:
    given = {k for k in ("low", "high", "mean", "std", "clip") if getattr(vf, k) is not None}
    needs = {"uniform": {"low", "high"}, "normal": {"mean", "std"}, "choice": set()}[vf.dist]
    allowed = needs | ({"clip"} if vf.dist == "normal" else set())
    if needs - given:
        raise ConfigError(f"{where}: dist = {vf.dist!r} needs {', '.join(sorted(needs - given))}")
    if given - allowed:
        raise ConfigError(f"{where}: dist = {vf.dist!r} does not take {', '.join(sorted(given - allowed))}")
    if vf.dist == "uniform" and not vf.low < vf.high:
        raise ConfigError(f"{where}: low = {vf.low}, high = {vf.high}: needs low < high")
    if vf.clip is not None and not vf.clip[0] < vf.clip[1]:
        raise ConfigError(f"{where}: clip = {list(vf.clip)}: needs lo < hi")
    if vf.dist == "choice":
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: dist = 'choice' needs values = [...] (one or more)")
        if weights is not None:
            ok = (isinstance(weights, list) and len(weights) == len(values)
                  and all(isinstance(w, (int, float)) and not isinstance(w, bool) and math.isfinite(w) and w >= 0
                          for w in weights) and 0 < sum(weights) < math.inf)
            if not ok:
                raise ConfigError(f"{where}: weights = {weights}: need one nonnegative number per value, not all 0")
    elif values is not None or weights is not None:
        raise ConfigError(f"{where}: values and weights belong to dist = 'choice'")


def _convert_choice(where: str, v: Any, kind: str) -> Any:
    ok = {
        "float": isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= MAX_ABS_FLOAT,
        "int": isinstance(v, int) and not isinstance(v, bool),
        "bool": isinstance(v, bool),
        "str": isinstance(v, str),
    }[kind]
    if not ok:
        raise ConfigError(f"{where}: values: {v!r} is not a {kind} value for this field")
    return float(v) if kind == "float" else v


def _scenario_document(sc: Scenario) -> dict:
    def strip(d: Any) -> Any:
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if v is not None}
        return d

    return strip(to_document(sc))


def scenario_from_document(doc: dict) -> Scenario:
    sc = build(Scenario, doc, "scenario")
    validate_scenario(sc)
    return sc


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and check a campaign file; paths in it are relative to the file."""
    from aeromanip.safeio import parse_toml, read_text, show_path

    path = Path(path)
    text = read_text(path, "campaign file")  # a regular file of bounded size, read once
    raw = parse_toml(text, f"campaign file '{show_path(path)}'")
    return spec_from_document(raw, path.parent, text)


def spec_from_document(raw: dict, root: Path = Path("."), text: str = "") -> CampaignSpec:
    """Check a campaign document (as parsed from TOML) and resolve it into a :class:`CampaignSpec`."""
    raw = dict(raw)
    varies_raw = raw.pop("vary", [])
    if not isinstance(varies_raw, list):
        raise ConfigError("vary: expected [[vary]] tables")
    cf = build(CampaignFile, raw, "campaign")
    if not cf.controllers:
        raise ConfigError("campaign.controllers = []: name at least one controller")
    for c in cf.controllers:
        if c not in CONTROLLER_KINDS:
            raise ConfigError(f"campaign.controllers: '{c}' is unknown (known: {', '.join(CONTROLLER_KINDS)})")
    if len(set(cf.controllers)) != len(cf.controllers):
        raise ConfigError(f"campaign.controllers = {list(cf.controllers)}: a controller is listed twice")
    vehicle = None
    if cf.vehicle:
        vehicle = cf.vehicle if cf.vehicle in shipped_vehicles() else str(root / cf.vehicle)
    choice = choose_vehicle(vehicle)
    scen = cf.scenario
    scen_path = root / scen
    sc = load_scenario(str(scen_path) if scen.endswith(".toml") or scen_path.exists() else scen, choice.name)
    doc = default_document()
    if choice.file is not None:
        doc = merge_layer(doc, read_toml(choice.file, "vehicle file"), Path(choice.file).parent)
    if cf.config:
        doc = merge_layer(doc, read_toml(root / cf.config), (root / cf.config).parent)
    doc = apply_overrides(doc, list(sc.config) + list(cf.set or ()))
    cfg = config_from_document(doc)
    plan(sc, cfg, choice.name)  # the nominal run must be plannable (reach pose reachable)
    resolved = to_document(cfg)  # nominal values, defaults filled in
    scenario_doc = _scenario_document(sc)
    varies = tuple(_resolve_vary(i, v, resolved, scenario_doc) for i, v in enumerate(varies_raw))
    for i, v in enumerate(varies):
        for j, w in enumerate(varies[:i]):
            nested = v.index[: len(w.index)] == w.index or w.index[: len(v.index)] == v.index
            shared = set(v.sides) & set(w.sides)
            if v.path == w.path and nested and shared:
                what = "varied twice" if v.index == w.index else "overlaps"
                raise ConfigError(f"vary[{i}] ({v.field}): {what} for the {' and '.join(sorted(shared))} "
                                  f"(also vary[{j}] ({w.field}))")
    success = cf.success or Success()
    if success.grasp is None:
        success = dataclasses.replace(success, grasp=bool(sc.object.enabled))
    if success.grasp and not sc.object.enabled:
        raise ConfigError(f"success.grasp = true: scenario '{sc.name}' has no object to grasp")
    if success.max_ee_error is not None and not (sc.object.enabled and sc.arm.reach_start is not None):
        raise ConfigError(f"success.max_ee_error = {success.max_ee_error}: scenario '{sc.name}' has no reach to an "
                          "object, so no end-effector error")
    out = cf.output or Output()
    _check_trajectories(out.trajectory_rate or 0.0, cfg, sc.duration, cf.chunk_size or 100)
    return CampaignSpec(
        name=cf.name,
        description=cf.description or "",
        scenario=sc,
        base=doc,
        controllers=cf.controllers,
        runs=cf.runs,
        seed=cf.seed,
        chunk_size=cf.chunk_size or 100,
        plant=cf.plant or "paper",
        success=success,
        table_format=resolve_format(out.format or "auto"),
        trajectory_rate=out.trajectory_rate or 0.0,
        varies=varies,
        source=text,
        vehicle=None if choice.file is None else choice.as_json(),
    )


MAX_TRAJECTORY_BYTES = 1 << 30  # per chunk, in memory before it is written


def _check_trajectories(rate: float, cfg: Config, duration: float, chunk_size: int) -> None:
    """A kept trajectory rate must divide the physics rate and a chunk's logs must fit in memory."""
    if rate == 0.0:
        return
    from aeromanip.model.layout import state_size
    from aeromanip.sim.loop import log_width

    dt = cfg.simulation.dt
    steps = 1.0 / (rate * dt)
    if steps < 1.0 - 1e-9:
        raise ConfigError(f"campaign.output.trajectory_rate = {rate:g}: exceeds the physics rate {1.0 / dt:g} Hz")
    if abs(steps - round(steps)) > 1e-6 * steps:
        raise ConfigError(f"campaign.output.trajectory_rate = {rate:g}: must divide the physics rate "
                          f"{1.0 / dt:g} Hz into a whole number of steps")
    n = len(cfg.rotors.positions) if cfg.rotors.positions is not None else len(cfg.rotors.angles_deg)
    nj = len(cfg.initial.theta_deg)  # one angle per joint (checked when the config was built)
    rows = int(round(duration / dt)) // round(steps) + 1
    size = chunk_size * rows * log_width(state_size(n, nj), n, nj) * 8
    if size > MAX_TRAJECTORY_BYTES:
        raise ConfigError(f"campaign.output.trajectory_rate = {rate:g}: a chunk of {chunk_size} runs would hold "
                          f"{size / 2**30:.1f} GiB of trajectories (limit 1 GiB); lower the rate or chunk_size")


def resolve_format(fmt: str) -> str:
    if fmt == "csv":
        return "csv"
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        if fmt == "parquet":
            raise ConfigError("output.format = 'parquet': pyarrow is not installed (pip install pyarrow)") from None
        return "csv"
    return "parquet"


# ---------------------------------------------------------------- stored form


def spec_to_document(spec: CampaignSpec) -> dict:
    """The resolved spec as JSON-ready data (what the campaign folder stores)."""
    d = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
    d["scenario"] = _scenario_document(spec.scenario)
    d["base"] = copy.deepcopy(spec.base)
    d["controllers"] = list(spec.controllers)
    d["success"] = to_document(spec.success)
    d["varies"] = [to_document(v) for v in spec.varies]
    return d


MAX_RUNS = 10_000_000
MAX_CHUNK_SIZE = 100_000


def check_stored_spec(spec: CampaignSpec) -> None:
    """Checks of a spec read back from a campaign folder (its campaign.json may have been
    edited): what :func:`spec_from_document` guarantees for a spec it makes. Raises
    :class:`CampaignError` naming the field."""
    from aeromanip.errors import CampaignError

    def bad(field: str, value: Any, why: str) -> typing.NoReturn:
        raise CampaignError(f"{field} = {value!r}: {why}")

    for name, value, hi in (("runs", spec.runs, MAX_RUNS), ("chunk_size", spec.chunk_size, MAX_CHUNK_SIZE)):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= hi:
            bad(name, value, f"must be an integer in [1, {hi}]")
    if isinstance(spec.seed, bool) or not isinstance(spec.seed, int) or not 0 <= spec.seed < 2**63:
        bad("seed", spec.seed, "must be a nonnegative integer")
    if not spec.controllers or len(set(spec.controllers)) != len(spec.controllers):
        bad("controllers", list(spec.controllers), "must name each controller once")
    for c in spec.controllers:
        if c not in CONTROLLER_KINDS:
            bad("controllers", c, f"unknown (known: {', '.join(CONTROLLER_KINDS)})")
    if spec.plant not in CAMPAIGN_PLANTS:
        bad("plant", spec.plant, f"must be one of {', '.join(CAMPAIGN_PLANTS)}")
    if spec.table_format not in ("parquet", "csv"):
        bad("table_format", spec.table_format, "must be parquet or csv")
    if not isinstance(spec.trajectory_rate, float) or not 0.0 <= spec.trajectory_rate < math.inf:
        bad("trajectory_rate", spec.trajectory_rate, "must be a finite number >= 0")
    if not isinstance(spec.base, dict):
        bad("base", type(spec.base).__name__, "must be a configuration table")
    for v in spec.varies:
        if v.dist not in DISTRIBUTIONS or v.mode not in MODES or v.target not in TARGETS:
            bad("varies", v.field, "has an unknown dist, mode or target")
        if v.kind not in ("float", "int", "bool", "str"):
            bad("varies", v.field, f"has an unknown kind {v.kind!r}")
    # the nominal configuration must still be one (an edited base would fail in every run)
    cfg = config_from_document(copy.deepcopy(spec.base))
    plan(spec.scenario, cfg)
    _check_trajectories(spec.trajectory_rate, cfg, spec.scenario.duration, spec.chunk_size)


def spec_from_stored(d: dict) -> CampaignSpec:
    """Inverse of :func:`spec_to_document`."""
    varies = []
    for v in d["varies"]:
        v = dict(v)
        for k in ("values", "path", "index", "sides"):
            v[k] = tuple(v[k])
        v["nominal"] = freeze(v["nominal"])
        for k in ("clip", "weights"):
            v[k] = tuple(v[k]) if v[k] is not None else None
        varies.append(Vary(**v))
    return CampaignSpec(
        name=d["name"],
        description=d["description"],
        scenario=scenario_from_document(d["scenario"]),
        base=d["base"],
        controllers=tuple(d["controllers"]),
        runs=int(d["runs"]),
        seed=int(d["seed"]),
        chunk_size=int(d["chunk_size"]),
        plant=d["plant"],
        success=Success(**d["success"]),
        table_format=d["table_format"],
        trajectory_rate=float(d["trajectory_rate"]),
        varies=tuple(varies),
        source=d["source"],
        vehicle=d.get("vehicle"),
    )
