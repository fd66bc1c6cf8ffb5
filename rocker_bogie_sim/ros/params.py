"""Node parameters: every one declared with a description, a default and (for numbers) a
range, so a bad value on the command line or in a YAML file fails at start-up naming the
parameter and the allowed range, and a bad value set at run time is refused with the reason.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node

__all__ = ["Param", "declare_all", "values", "range_guard"]


@dataclass(frozen=True)
class Param:
    """A parameter: default, description, (low, high) for numbers, read_only."""

    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False


def _descriptor(name: str, p: Param) -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, description=p.description, read_only=p.read_only)
    if p.range is not None:
        lo, hi = p.range
        if isinstance(p.default, bool):
            pass
        elif isinstance(p.default, int):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        elif isinstance(p.default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


def declare_all(node: Node, spec: dict[str, Param]) -> None:
    """Declare every parameter of ``spec``; raises ParameterException (from rclpy) with the
    parameter's name and range when a given value is out of range or NaN."""
    for name, p in spec.items():
        try:
            node.declare_parameter(name, p.default, _descriptor(name, p))
        except ParameterException as exc:
            allowed = f"allowed [{p.range[0]:g}, {p.range[1]:g}]" if p.range else f"type {type(p.default).__name__}"
            raise ValueError(f"parameter '{name}': {exc} ({allowed}; {p.description})") from None
        v = node.get_parameter(name).value
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"parameter '{name}' = {v}: must be finite ({p.description})")
    node.add_on_set_parameters_callback(lambda params: range_guard(spec, params))


def range_guard(spec: dict[str, Param], params) -> SetParametersResult:
    """Refuse NaN/inf for float parameters (rclpy checks ranges itself but lets NaN through)."""
    for prm in params:
        p = spec.get(prm.name)
        if p is None:
            continue
        v = prm.value
        if isinstance(v, float) and not math.isfinite(v):
            return SetParametersResult(successful=False, reason=f"{prm.name} = {v}: must be finite")
    return SetParametersResult(successful=True)


def values(node: Node, spec: dict[str, Param]) -> dict[str, Any]:
    return {name: node.get_parameter(name).value for name in spec}
