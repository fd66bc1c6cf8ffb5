"""Key/value pairs of diagnostic_msgs as the nodes' protocol (``protocol``, ``telemetry``)
writes and reads them: numbers as text, exact or to six significant digits, and the reads that
raise a ProtocolError naming the key and where it was."""

from __future__ import annotations

from typing import Any, Mapping

from diagnostic_msgs.msg import KeyValue

from ..errors import ProtocolError

__all__ = ["exact_kv", "kv", "values_of", "whole_of", "float_of"]


def exact_kv(key: str, value: float) -> KeyValue:
    """``value`` exactly, as Python's shortest round-trip text."""
    return KeyValue(key=key, value=repr(float(value)))


def kv(key: str, value: Any) -> KeyValue:
    """``value`` as text; a float to six significant digits."""
    if isinstance(value, float):
        value = f"{value:.6g}"
    return KeyValue(key=key, value=str(value))


def whole_of(values: Mapping[str, str], key: str, where: str, most: int) -> int | None:
    """``values[key]`` as a whole number in [0, ``most``] (None when absent)."""
    if key not in values:
        return None
    text = values[key].strip()
    if not (text.isascii() and text.isdigit()) or int(text) > most:
        raise ProtocolError(f"{where}: '{key}' = {values[key]!r}, needs a whole number in [0, {most}]")
    return int(text)


def float_of(values: Mapping[str, str], key: str, where: str, required: bool = False) -> float | None:
    """``values[key]`` as a float (None when absent and not ``required``)."""
    if key not in values:
        if required:
            raise ProtocolError(f"{where}: no '{key}'")
        return None
    try:
        return float(values[key])
    except ValueError:
        raise ProtocolError(f"{where}: '{key}' = {values[key]!r} is not a number") from None


def values_of(status) -> dict[str, str]:
    """A DiagnosticStatus's key/values as a dict."""
    return {pair.key: pair.value for pair in status.values}
