"""One function that assembles a run: the plan, the closed loop's arrays and the run settings.

``aeromanip run``, the batch engine and every campaign run go through :func:`assemble_run`, so a
run is built the same way wherever it runs. The plant and the controller may see different
vehicles and different scenarios (model mismatch, a perception error): the controller builds its
model (``mpar``), gains, plan (references, reach pose) and expected load from ``controller_cfg``
and ``belief``; the plant, the sensors, the wind and the grasp check use ``plant_cfg`` and
``world``.

:func:`resolve_run` is the one place that reads a run's inputs: the scenario as it runs on the
chosen vehicle (its ``[vehicles.NAME]`` table merged) and the configuration stack paper.toml,
vehicle file, ``--config``, the scenario's ``config`` overrides, then ``--set``.
"""

from __future__ import annotations

from collections.abc import Callable, MutableMapping, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from aeromanip.config.loader import apply_overrides, config_from_document, to_document
from aeromanip.config.schema import Config
from aeromanip.control.controller import make_controller_state
from aeromanip.control.gains import build_cpar
from aeromanip.model.paper_plant import N_DIST
from aeromanip.model.params import build_params, initial_state
from aeromanip.scenarios.loader import Plan, check_for_vehicle, load_scenario, plan
from aeromanip.scenarios.schema import Scenario
from aeromanip.sim import loop as S
from aeromanip.sim.run import ClosedLoop, settings_vector
from aeromanip.vehicle.build import arm_kind
from aeromanip.vehicle.catalog import VehicleChoice, choose_vehicle, load_vehicle_config

__all__ = ["BATCH_KEYS", "RunInputs", "VehicleChoice", "assemble_run", "choose_vehicle", "resolve_run"]


def _document(cfg: Config) -> dict[str, Any]:
    """A resolved Config as a document again (optional fields left unset dropped)."""

    def strip(d: Any) -> Any:
        return {k: strip(v) for k, v in d.items() if v is not None} if isinstance(d, dict) else d

    return strip(to_document(cfg))


def resolve_run(
    scenario: str | Path | Scenario,
    vehicle: str | Path | None = None,
    config: str | Path | Config | None = None,
    overrides: Sequence[str] = (),
) -> tuple[Scenario, Config, VehicleChoice]:
    """The scenario as it runs on ``vehicle``, the configuration and the vehicle chosen.

    ``config``: a ``--config`` file merged over the vehicle file, or a :class:`Config` (then it
    is the vehicle: ``vehicle`` only picks the scenario's per-vehicle table and the name that
    results record). The scenario's ``config`` overrides apply next, then ``overrides``. A
    scenario object is taken as it is (its per-vehicle tables were merged when it was loaded).
    Raises ConfigError (one line) for a bad vehicle, scenario or configuration."""
    choice = choose_vehicle(vehicle)
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, choice.name)
    stack = list(sc.config) + list(overrides)
    if isinstance(config, Config):
        cfg = config_from_document(apply_overrides(_document(config), stack)) if stack else config
    else:
        cfg = load_vehicle_config(vehicle, config, stack)
    check_for_vehicle(sc, cfg, choice.name)
    return sc, cfg, choice

BATCH_KEYS = ("x", "par", "mpar", "cpar", "cst", "sv", "ref_t", "ref_wp", "arm_t", "arm_wp", "dist")


@dataclass(frozen=True)
class RunInputs:
    """Everything the compiled loop takes for one run (the arrays are shared: copy to modify)."""

    setup: ClosedLoop  # plant and controller arrays, initial state
    sv: np.ndarray  # run settings (loop.SV_*), seed included
    plan: Plan  # the controller's plan: references and reach

    def batch_row(self) -> dict[str, np.ndarray]:
        """The run as one row of the batch engine (:func:`aeromanip.sim.batch.stack`)."""
        s, p = self.setup, self.plan
        return {"x": s.x0, "par": s.par, "mpar": s.mpar, "cpar": s.cpar, "cst": s.cst, "sv": self.sv,
                "ref_t": p.ref_t, "ref_wp": p.ref_wp, "arm_t": p.arm_t, "arm_wp": p.arm_wp, "dist": s.dist}


def _cached(memo: MutableMapping[Any, Any], key: tuple, make: Callable[[], Any]) -> Any:
    # one lookup: another thread may clear the process memo between a store and a second read
    v = memo.get(key)
    if v is None:
        v = memo[key] = make()
    return v


# Without a caller's memo, the parts built from frozen inputs (configs, scenarios) are kept for
# the process, so a second run of the same scenario and vehicle (another seed, another law) does
# not plan and build them again (the warm ``run_scenario``, issue 13); the run gets copies. Not
# for a URDF arm: its Config holds the file's path, not its contents, and the file may change
# between runs of one process (a notebook), so it is read again (as the loader does).
_PROCESS_MEMO: dict[Any, Any] = {}
_PROCESS_MEMO_MAX = 256


def _copy_plan(pl: Plan) -> Plan:
    return replace(pl, **{f.name: getattr(pl, f.name).copy() for f in fields(pl)
                          if isinstance(getattr(pl, f.name), np.ndarray)})


def assemble_run(
    plant_cfg: Config,
    world: Scenario,
    controller: str | None = None,
    *,
    controller_cfg: Config | None = None,
    belief: Scenario | None = None,
    seed: int | None = None,
    log_every: int | None = None,
    memo: MutableMapping[Any, Any] | None = None,
) -> RunInputs:
    """Build one run of scenario ``world`` on the vehicle ``plant_cfg`` with ``controller``.

    ``controller``: the attitude law's name (None: ``control.controller`` of the controller's
    config); ``controller_cfg``: the vehicle and gains the controller believes (default: the
    plant's); ``belief``: the scenario as the controller plans it (default: ``world``); ``seed``:
    the noise and gust seed (default ``simulation.seed``); ``log_every``: physics steps between
    log rows (default from ``simulation.log_rate``); ``memo``: a dict that keeps the parts
    shared by runs with equal configs and scenarios (a campaign builds each once). Sensor noise
    and wind are on, as in ``aeromanip run``. Raises ConfigError if the controller cannot plan
    the scenario (an object out of reach)."""
    ccfg = plant_cfg if controller_cfg is None else controller_cfg
    belief = world if belief is None else belief
    own = memo is not None
    if not own:
        if arm_kind(plant_cfg.arm) == "urdf" or arm_kind(ccfg.arm) == "urdf":
            memo = {}
        else:
            if len(_PROCESS_MEMO) >= _PROCESS_MEMO_MAX:
                _PROCESS_MEMO.clear()
            memo = _PROCESS_MEMO
    assert memo is not None
    par = _cached(memo, ("par", plant_cfg), lambda: build_params(plant_cfg))
    mpar = par if ccfg is plant_cfg else _cached(memo, ("par", ccfg), lambda: build_params(ccfg))
    pl = _cached(memo, ("plan", belief, ccfg), lambda: plan(belief, ccfg))
    cpar = _cached(memo, ("cpar", ccfg, controller), lambda: build_cpar(ccfg, controller))
    x0 = _cached(memo, ("x0", plant_cfg), lambda: initial_state(plant_cfg, par))
    obj = np.array(world.object.position, dtype=float) if world.object.enabled else None
    pw = world.place  # the release follows the true scenario (like the grasp check)
    place_target = None if pw is None else np.array(pw.position, dtype=float)
    place_tol = 0.0 if pw is None else pw.tolerance
    release_time = np.inf if pw is None else pw.release_time
    sv = _cached(
        memo,
        ("sv", plant_cfg, ccfg, world, pl.reach_end, log_every),
        lambda: settings_vector(
            plant_cfg, world.duration, log_every=log_every, with_noise=True, with_wind=True, obj=obj,
            grasp_tolerance=world.object.grasp_tolerance, reach_end=pl.reach_end,
            grasp_window=world.object.grasp_window, belief=ccfg, place_target=place_target,
            place_tolerance=place_tol, release_time=release_time,
        ),
    ).copy()
    sv[S.SV_SEED] = plant_cfg.simulation.seed if seed is None else seed
    if not own:  # the process's memo keeps the originals: this run's arrays are its own
        mpar = par.copy() if mpar is par else mpar.copy()
        par = mpar if ccfg is plant_cfg else par.copy()
        pl, cpar, x0 = _copy_plan(pl), cpar.copy(), x0.copy()
    setup = ClosedLoop(plant_cfg, par, mpar, cpar, make_controller_state(), x0, np.zeros(N_DIST))
    return RunInputs(setup, sv, pl)
