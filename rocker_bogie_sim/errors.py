"""Precise exception types. Every message names the field, the bad value and what is allowed."""

__all__ = [
    "RockerBogieError",
    "ParameterError",
    "TerrainError",
    "PlacementError",
    "ConfigError",
    "ProtocolError",
]


class RockerBogieError(Exception):
    """Base class of every error this package raises on purpose."""


class ParameterError(RockerBogieError, ValueError):
    """A vehicle, controller or command parameter is missing, unknown, NaN or out of range."""

    def __init__(self, field: str, value: object, allowed: str, source: str | None = None):
        self.field = field
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f" in {source}" if source else ""
        super().__init__(f"parameter '{field}'{where} = {value!r}: {allowed}")


class TerrainError(RockerBogieError, ValueError):
    """A terrain description or file is malformed, unknown, or a query falls off the map."""


class PlacementError(RockerBogieError):
    """No configuration puts all six wheels on the terrain at the requested pose."""


class ConfigError(RockerBogieError, ValueError):
    """A configuration file is missing, unreadable, malformed YAML, or of the wrong shape."""


class BagError(RockerBogieError, OSError):
    """A bag is missing, truncated, corrupted or not in the layout this package reads."""


class ProtocolError(RockerBogieError, ValueError):
    """A message between the nodes (planner status, verdicts, telemetry) is not in the form
    they send (rocker_bogie_sim/ros/protocol.py): the message names the key and its value."""
