"""aeromanip: modelling, control and simulation of aerial manipulators.

The public API, imported lazily so that ``import aeromanip`` stays light::

    from aeromanip import load_config, run_scenario, mass_properties

    cfg = load_config(overrides=["arm.link1.mass=0.4"])
    result = run_scenario("grab", "backstepping", overrides=["wind.gust_sigma=0.5"], seed=3)
    print(result.metrics["ee_error_m"], result.trajectory["x"].shape)
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

try:
    __version__ = version("aeromanip")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

_EXPORTS = {
    "Config": "aeromanip.config.schema",
    "ConfigError": "aeromanip.config.loader",
    "load_config": "aeromanip.config.loader",
    "mass_properties": "aeromanip.model.properties",
    "MassProperties": "aeromanip.model.properties",
    "load_scenario": "aeromanip.scenarios.loader",
    "run_scenario": "aeromanip.runner",
    "RunResult": "aeromanip.runner",
    "Simulator": "aeromanip.simulator",
    "write_run": "aeromanip.io.results",
    "load_timeseries": "aeromanip.io.results",
}

# written out (not built from _EXPORTS) so that linters and type checkers read it; a test checks
# that the two agree
__all__ = [
    "__version__",
    "Config",
    "ConfigError",
    "load_config",
    "mass_properties",
    "MassProperties",
    "load_scenario",
    "run_scenario",
    "RunResult",
    "write_run",
    "load_timeseries",
    "Simulator",
]

if TYPE_CHECKING:  # type checkers and IDEs see the real objects; at run time they load lazily
    from aeromanip.config.loader import ConfigError, load_config
    from aeromanip.config.schema import Config
    from aeromanip.io.results import load_timeseries, write_run
    from aeromanip.model.properties import MassProperties, mass_properties
    from aeromanip.runner import RunResult, run_scenario
    from aeromanip.scenarios.loader import load_scenario
    from aeromanip.simulator import Simulator


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'aeromanip' has no attribute '{name}'")


def __dir__() -> list[str]:
    # the public names (the lazy ones are not in the namespace until first used) and the module's
    # dunders, not the helpers imported here
    return sorted({*__all__, *(n for n in globals() if n.startswith("__"))})
