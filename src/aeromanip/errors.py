"""The library's error hierarchy: every problem a user can cause is one line.

``AeromanipError`` is a ``ValueError`` whose message never contains a line break (a key, value or
file name with one is escaped), so a command line can print it as ``aeromanip CMD: error: ...``.

- :class:`ConfigError`: bad configuration input (``field = value: reason``).
- :class:`VehicleError`: bad vehicle description (rotor layout, arm chain, URDF file).
- :class:`CampaignError`: bad campaign description or state.
- :class:`ResultsError`: reading or writing a result folder failed.
"""

from __future__ import annotations


class AeromanipError(ValueError):
    """Base of the library's errors: a one-line message."""

    def __init__(self, message: str) -> None:
        # a key, value or file name with a line break must not split the one-line message
        super().__init__(str(message).replace("\r", "\\r").replace("\n", "\\n"))


class ConfigError(AeromanipError):
    """A configuration problem, described in one line (field, value, reason)."""


class VehicleError(ConfigError):
    """A bad vehicle description: rotor layout, arm chain or URDF file (one line)."""


class CampaignError(AeromanipError):
    """A bad campaign description or campaign state (one line)."""


class ResultsError(AeromanipError):
    """Reading or writing a result folder failed (one line)."""


class SimulatorError(AeromanipError):
    """A simulator used out of order (stepping a finished run) or a controller's bad command (one line)."""
