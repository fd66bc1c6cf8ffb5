"""Node parameters: every one declared with a description, a default and (for numbers) a
range, so a bad value on the command line or in a YAML file fails at start-up naming the
parameter and the allowed range, and a bad value set at run time is refused with the reason.

Every refusal reads ``parameter 'NAME' = VALUE: WHY; allowed: WHAT``. The node's parameter
services (``~/set_parameters`` and the rest, which rclpy creates) are replaced by ones that
answer any request: a value of an unknown type (rclpy's own service raises ValueError and
the exception ends ``executor.spin()``), an undeclared or empty name, a wrong type, NaN or
inf, out of range, read-only. Each malformed request is answered and logged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    GetParameterTypes,
    ListParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..errors import RockerBogieError

__all__ = [
    "Param",
    "declare_all",
    "values",
    "refusal",
    "refuse_value",
    "harden_parameter_services",
    "parameter_from_msg",
    "start_pose_spec",
]

#: ParameterType codes and how a refusal names them.
TYPE_NAMES = {
    ParameterType.PARAMETER_NOT_SET: "not set",
    ParameterType.PARAMETER_BOOL: "bool",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "bool array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
}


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


def declare_all(
    node: Node, spec: dict[str, Param], check: Callable[[dict[str, Any]], None] | None = None
) -> None:
    """Declare every parameter of ``spec``; ValueError naming the parameter, its value and
    the allowed range when a given value is out of range, NaN, or fails ``check``.

    ``check(values)`` gets the values of all of ``spec``'s parameters (the proposed ones in
    place of the current) and raises RockerBogieError or ValueError with the reason a
    combination is invalid; it runs at start-up and on every set at run time.
    """
    harden_parameter_services(node)
    for name, p in spec.items():
        try:
            node.declare_parameter(name, p.default, _descriptor(name, p))
        except ParameterException as exc:
            allowed = (
                f"allowed [{p.range[0]:g}, {p.range[1]:g}]" if p.range else f"type {type(p.default).__name__}"
            )
            raise ValueError(f"parameter '{name}': {exc} ({allowed}; {p.description})") from None
        v = node.get_parameter(name).value
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"parameter '{name}' = {v}: must be finite ({p.description})")
    if check is not None:
        current = values(node, spec)
        try:
            check(current)
        except (RockerBogieError, ValueError) as exc:
            raise ValueError(_check_reason(node, spec, current, list(spec), exc)) from None
    node.add_on_set_parameters_callback(lambda params: _on_set(node, spec, check, params))


def _check_reason(
    node: Node, spec: dict[str, Param], proposed: dict[str, Any], names: list[str], exc: Exception
) -> str:
    shown = ", ".join(f"'{n}' = {proposed[n]!r}" for n in names)
    allowed = "; ".join(f"{n} {_allowed(node.describe_parameter(n))}" for n in names if node.has_parameter(n))
    return f"parameter {shown}: {exc}" + (f"; allowed: {allowed}" if allowed else "")


def _on_set(node: Node, spec: dict[str, Param], check, params) -> SetParametersResult:
    """Refuse NaN/inf (rclpy lets NaN through a parameter without a range) and, with
    ``check``, any combination it refuses."""
    mine = [prm for prm in params if prm.name in spec]
    for prm in mine:
        if isinstance(prm.value, float) and not math.isfinite(prm.value):
            return SetParametersResult(
                successful=False,
                reason=refusal(node, prm) or f"parameter '{prm.name}' = {prm.value}: must be finite",
            )
    if check is not None and mine:
        proposed = values(node, spec)
        proposed.update({prm.name: prm.value for prm in mine})
        try:
            check(proposed)
        except (RockerBogieError, ValueError) as exc:
            return SetParametersResult(
                successful=False, reason=_check_reason(node, spec, proposed, [p.name for p in mine], exc)
            )
    return SetParametersResult(successful=True)


def refuse_value(node: Node, name: str, allowed: Callable[[Any], bool], why: str) -> None:
    """Refuse, at run time, values of a parameter the node did not declare itself (e.g.
    rclpy's ``use_sim_time``) for which ``allowed(value)`` is false, with ``why``."""

    def guard(params) -> SetParametersResult:
        for prm in params:
            if prm.name == name and not allowed(prm.value):
                return SetParametersResult(
                    successful=False, reason=f"parameter '{name}' = {prm.value!r}: {why}"
                )
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(guard)


def values(node: Node, spec: Mapping[str, Param]) -> dict[str, Any]:
    return {name: node.get_parameter(name).value for name in spec}


# -- refusals with the reason --------------------------------------------------------------------


def _num(v: float) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _allowed(d: ParameterDescriptor) -> str:
    """What a descriptor allows, in words: type and range (and read-only)."""
    text = TYPE_NAMES.get(d.type, f"type {d.type}")
    if d.floating_point_range:
        r = d.floating_point_range[0]
        text += f" in [{_num(r.from_value)}, {_num(r.to_value)}], finite"
    elif d.integer_range:
        r = d.integer_range[0]
        text += f" in [{r.from_value}, {r.to_value}]"
    elif d.type == ParameterType.PARAMETER_DOUBLE:
        text += ", finite"
    if d.read_only:
        text += ", read-only (give it at start-up: --ros-args -p NAME:=VALUE)"
    return text


def _shown(value: Any) -> str:
    """A value as a refusal shows it: arrays to 8 items, text to 80 characters."""
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        items = list(value)
        return repr(items[:8] + ["..."] if len(items) > 8 else items)
    text = repr(value)
    return text if len(text) <= 80 else f"{text[:77]}... ({len(value)} characters)"


def refusal(node: Node, prm: Parameter) -> str | None:
    """Why ``node`` refuses ``prm`` by its declaration (name, type, finiteness, range,
    read-only), naming the parameter, the value and what is allowed; None if it passes (the
    node's on-set callbacks may still refuse it)."""
    name, value = prm.name, prm.value
    if not name or not node.has_parameter(name):
        declared = ", ".join(sorted(node.list_parameters([], 0).names))
        return (
            f"parameter '{name}' = {_shown(value)}: not a parameter of {node.get_fully_qualified_name()}; "
            f"allowed: {declared}"
        )
    d = node.describe_parameter(name)
    allowed = _allowed(d)
    if prm.type_ == Parameter.Type.NOT_SET:
        return f"parameter '{name}': a declared parameter cannot be unset; allowed: {allowed}"
    if d.read_only:
        return f"parameter '{name}' = {_shown(value)}: read-only; allowed: {allowed}"
    if not d.dynamic_typing and prm.type_.value != d.type:
        return (
            f"parameter '{name}' = {_shown(value)}: "
            f"wrong type {TYPE_NAMES.get(prm.type_.value, prm.type_.value)}; allowed: {allowed}"
        )
    if isinstance(value, float):
        if not math.isfinite(value):
            return f"parameter '{name}' = {value!r}: must be finite; allowed: {allowed}"
        if d.floating_point_range:
            r = d.floating_point_range[0]
            lo, hi = min(r.from_value, r.to_value), max(r.from_value, r.to_value)
            edge = math.isclose(value, lo, rel_tol=Node.PARAM_REL_TOL) or math.isclose(
                value, hi, rel_tol=Node.PARAM_REL_TOL
            )
            if not (edge or lo < value < hi):
                return f"parameter '{name}' = {value!r}: out of range; allowed: {allowed}"
    if isinstance(value, int) and not isinstance(value, bool) and d.integer_range:
        r = d.integer_range[0]
        if not min(r.from_value, r.to_value) <= value <= max(r.from_value, r.to_value):
            return f"parameter '{name}' = {value!r}: out of range; allowed: {allowed}"
    return None


def parameter_from_msg(msg) -> tuple[Parameter | None, str | None]:
    """An rcl_interfaces/Parameter message as an rclpy Parameter, or the reason it is not one
    (rclpy's ``Parameter.from_parameter_msg`` raises ValueError on an unknown type code)."""
    code = msg.value.type
    if code not in TYPE_NAMES:
        kinds = ", ".join(f"{k} {v}" for k, v in TYPE_NAMES.items())
        return (
            None,
            f"parameter '{msg.name}': value type {code} is not a parameter type; allowed types: {kinds}",
        )
    try:
        return Parameter.from_parameter_msg(msg), None
    except (ValueError, TypeError) as exc:
        return None, f"parameter '{msg.name}': malformed value ({exc})"


# -- the parameter services ----------------------------------------------------------------------

#: Wall seconds between two logged refusals of one node's parameter services.
LOG_PERIOD = 1.0


class _ParameterServices:
    """Robust callbacks for the six parameter services rclpy creates for a node. Each
    refused or malformed request is logged (at most one log line a second, which counts
    the ones not logged since)."""

    def __init__(self, node: Node):
        self.node = node
        self._logged_at = -math.inf
        self._unlogged = 0

    def _log(self, text: str) -> None:
        now = time.monotonic()
        if now - self._logged_at < LOG_PERIOD:
            self._unlogged += 1
            return
        more = f" ({self._unlogged} more since the last report)" if self._unlogged else ""
        self._logged_at, self._unlogged = now, 0
        self.node.get_logger().warning(text + more)

    def _set(self, prms: list[Parameter]) -> SetParametersResult:
        try:
            return self.node.set_parameters_atomically(prms)
        except Exception as exc:  # noqa: BLE001 - whatever rclpy raises, the request is answered
            return SetParametersResult(
                successful=False,
                reason=f"parameter {', '.join(repr(p.name) for p in prms)}: {type(exc).__name__}: {exc}",
            )

    def _log_refusals(self, service: str, results: list[SetParametersResult]) -> None:
        refused = [r.reason for r in results if not r.successful]
        if refused:
            self._log(f"{service}: refused {len(refused)} of {len(results)}: " + " | ".join(refused))

    def _convert(self, msg) -> tuple[Parameter | None, str | None]:
        prm, why = parameter_from_msg(msg)
        if why is not None and msg.name and self.node.has_parameter(msg.name):
            why += f"; allowed for '{msg.name}': {_allowed(self.node.describe_parameter(msg.name))}"
        return prm, why or refusal(self.node, prm)

    def set_parameters(self, request, response):
        for msg in request.parameters:
            prm, why = self._convert(msg)
            response.results.append(
                SetParametersResult(successful=False, reason=why) if why else self._set([prm])
            )
        self._log_refusals("set_parameters", response.results)
        return response

    def set_parameters_atomically(self, request, response):
        prms, whys = [], []
        for msg in request.parameters:
            prm, why = self._convert(msg)
            (whys.append(why) if why else prms.append(prm))
        response.result = (
            SetParametersResult(successful=False, reason=" | ".join(whys)) if whys else self._set(prms)
        )
        self._log_refusals("set_parameters_atomically", [response.result])
        return response

    def _unknown(self, service: str, names) -> list[str]:
        unknown = [n for n in names if not n or not self.node.has_parameter(n)]
        if unknown:
            self._log(
                f"{service}: no parameter named {', '.join(repr(n) for n in unknown)}; "
                "answered with an empty list"
            )
        return unknown

    def describe_parameters(self, request, response):
        if not self._unknown("describe_parameters", request.names):
            response.descriptors = [self.node.describe_parameter(n) for n in request.names]
        return response

    def get_parameters(self, request, response):
        if not self._unknown("get_parameters", request.names):
            response.values = [self.node.get_parameter(n).get_parameter_value() for n in request.names]
        return response

    def get_parameter_types(self, request, response):
        if not self._unknown("get_parameter_types", request.names):
            response.types = [self.node.get_parameter_type(n) for n in request.names]
        return response

    def list_parameters(self, request, response):
        try:
            response.result = self.node.list_parameters(list(request.prefixes), int(request.depth))
        except (TypeError, ValueError) as exc:
            self._log(f"list_parameters: {exc}; answered with an empty list")
        return response


_SERVICES = {
    SetParameters: "set_parameters",
    SetParametersAtomically: "set_parameters_atomically",
    DescribeParameters: "describe_parameters",
    GetParameters: "get_parameters",
    GetParameterTypes: "get_parameter_types",
    ListParameters: "list_parameters",
}


def harden_parameter_services(node: Node) -> None:
    """Replace the callbacks of the parameter services rclpy created for ``node`` (its
    ``~/set_parameters`` etc.) with ones that answer every request; idempotent."""
    if getattr(node, "_rbs_parameter_services", None) is not None:
        return
    impl = _ParameterServices(node)
    for srv in node.services:
        what = _SERVICES.get(srv.srv_type)
        if what is not None and srv.srv_name.rsplit("/", 1)[-1] == what:
            srv.callback = getattr(impl, what)
    node._rbs_parameter_services = impl  # noqa: SLF001 - marks the node as done


# -- the simulator's start pose ------------------------------------------------------------------


def start_pose_spec(vehicle, terrain, start: Mapping[str, float]):
    """The ``start_x``, ``start_y``, ``start_yaw`` parameters and their check.

    The declared x and y ranges are the map shrunk by the smaller half-extent of the wheel
    centres (half the wheelbase or half the track): outside them, at every heading, a wheel
    centre, and with it the tire under it, is off the map. Within them the check places the
    rover (``placement.place``, milliseconds) at the proposed pose and refuses the value
    with the placement's reason, so a start where the rover cannot stand is refused when it
    is set, not at the next reset.
    """
    from ..model.kinematics import configuration_from_pose, forward_kinematics
    from ..model.placement import place

    wc = forward_kinematics(
        vehicle, configuration_from_pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    ).wheel_centres
    wc = wc.reshape(-1, 3)
    half = min(float(abs(wc[:, 0]).max()), float(abs(wc[:, 1]).max()))
    x0, x1, y0, y1 = terrain.bounds
    xr = (x0 + half, x1 - half) if x1 - x0 > 2 * half else (x0, x1)
    yr = (y0 + half, y1 - half) if y1 - y0 > 2 * half else (y0, y1)
    spec = {
        "start_x": Param(
            float(start.get("x", 0.5 * (x0 + x1))), "start x of the body, m (where the rover can stand)", xr
        ),
        "start_y": Param(
            float(start.get("y", 0.5 * (y0 + y1))), "start y of the body, m (where the rover can stand)", yr
        ),
        "start_yaw": Param(float(start.get("yaw", 0.0)), "start yaw, rad", (-math.pi, math.pi)),
    }

    def check(v: dict[str, Any]) -> None:
        try:
            place(vehicle, terrain, v["start_x"], v["start_y"], v["start_yaw"])
        except RockerBogieError as exc:
            raise RockerBogieError(f"the rover cannot be placed there: {exc}") from None

    return spec, check
