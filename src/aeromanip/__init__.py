"""aeromanip: modelling, control and simulation of aerial manipulators.

The public API, imported lazily so that ``import aeromanip`` stays light::

    from aeromanip import load_config, run_scenario, mass_properties

    cfg = load_config(overrides=["arm.link1.mass=0.4"])
    result = run_scenario("grab", "backstepping", overrides=["wind.gust_sigma=0.5"], seed=3)
    print(result.metrics["ee_error_m"], result.trajectory["x"].shape)
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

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

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'aeromanip' has no attribute '{name}'")
