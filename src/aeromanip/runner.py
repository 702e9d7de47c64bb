"""One scenario with one controller: configuration, plan, compiled run, metrics."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from aeromanip import __version__
from aeromanip.analysis.metrics import metrics_dict
from aeromanip.config.loader import ConfigError, load_config
from aeromanip.config.schema import Config
from aeromanip.control.layout import CONTROLLER_KINDS
from aeromanip.scenarios.loader import Plan, load_scenario, plan
from aeromanip.scenarios.schema import Scenario
from aeromanip.sim.plants import PLANT_NAMES
from aeromanip.sim.run import Trajectory, closed_loop, settings_vector, simulate_settings


@dataclass
class RunResult:
    scenario: Scenario
    controller: str
    plant: str
    cfg: Config
    plan: Plan
    seed: int
    trajectory: Trajectory
    metrics: dict

    def meta(self) -> dict:
        return {
            "scenario": self.scenario.name,
            "controller": self.controller,
            "plant": self.plant,
            "seed": self.seed,
            "version": __version__,
        }


def resolve(
    scenario: str | Scenario, config: str | None = None, overrides: Sequence[str] = ()
) -> tuple[Scenario, Config]:
    """The scenario and the vehicle config with the scenario's overrides, then the user's."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    cfg = load_config(config, list(sc.config) + list(overrides))
    return sc, cfg


def run_scenario(
    scenario: str | Scenario,
    controller: str | None = None,
    config: str | None = None,
    overrides: Sequence[str] = (),
    seed: int | None = None,
    with_log: bool = True,
    plant: str = "paper",
) -> RunResult:
    """Run ``scenario`` with ``controller`` (``backstepping``, ``pd``, ``backstepping-ff``) on
    ``plant`` (``paper``, ``full``, ``mujoco``) with sensor noise and wind from the config;
    ``controller=None`` takes ``control.controller``; ``seed`` overrides ``simulation.seed``."""
    if controller is not None and controller not in CONTROLLER_KINDS:
        raise ConfigError(f"controller '{controller}': unknown (known: {', '.join(CONTROLLER_KINDS)})")
    if plant not in PLANT_NAMES:
        raise ConfigError(f"plant '{plant}': unknown (known: {', '.join(PLANT_NAMES)})")
    sc, cfg = resolve(scenario, config, overrides)
    controller = cfg.control.controller if controller is None else controller
    pl = plan(sc, cfg)
    seed = cfg.simulation.seed if seed is None else seed
    setup = closed_loop(cfg, controller)
    sv = settings_vector(
        cfg,
        sc.duration,
        with_noise=True,
        with_wind=True,
        seed=seed,
        obj=pl.object_position,
        grasp_tolerance=sc.object.grasp_tolerance,
        reach_end=pl.reach_end,
        grasp_window=sc.object.grasp_window,
    )
    tr = simulate_settings(setup, sv, pl.ref_t, pl.ref_wp, pl.arm_t, pl.arm_wp, with_log=with_log, plant=plant)
    return RunResult(sc, controller, plant, cfg, pl, seed, tr, metrics_dict(tr.metrics, cfg.simulation.dt))
