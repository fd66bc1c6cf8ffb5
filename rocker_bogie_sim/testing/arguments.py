"""What a test passes to ``start_rover_sim`` and to a RoverSim's waits and assertions, checked:
a bad value fails with HarnessError naming the argument and what is allowed. ``load_models``,
``simulator_params`` and ``process_params`` make the model's terrain and vehicle and the
simulator's parameters of ``start_rover_sim``'s arguments; ``ros_arg`` writes a parameter as
``-p name:=value`` takes it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..errors import RockerBogieError
from .errors import HarnessError

__all__ = [
    "target_xy",
    "positive",
    "ros_arg",
    "load_models",
    "start_params",
    "simulator_params",
    "check_in_process",
    "process_params",
]


def target_xy(target) -> tuple[float, float]:
    """(x, y) of a tuple, Point, Pose or PoseStamped."""
    if hasattr(target, "pose"):
        target = target.pose
    if hasattr(target, "position"):
        target = target.position
    if hasattr(target, "x") and hasattr(target, "y"):
        return float(target.x), float(target.y)
    try:
        x, y = float(target[0]), float(target[1])
    except (TypeError, IndexError, ValueError):
        raise HarnessError(
            f"target = {target!r}: give (x, y) in m, a Point, a Pose or a PoseStamped"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise HarnessError(f"target = ({x}, {y}): must be finite")
    return x, y


def positive(name: str, value, allow_none: bool = False) -> float | None:
    """``value`` as a float, which must be finite and > 0 (or None, with ``allow_none``)."""
    if value is None and allow_none:
        return None
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value <= 0
    ):
        raise HarnessError(f"{name} = {value!r}: must be a finite number > 0")
    return float(value)


def ros_arg(v) -> str:
    """A parameter value as ``-p name:=value`` takes it (YAML): floats keep a decimal point."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(ros_arg(x) for x in v) + "]"
    return str(v)


def load_models(terrain, vehicle, terrain_height: float | None, soil: str | None) -> tuple[Any, Any]:
    """The model's Terrain and VehicleParams that ``terrain`` and ``vehicle`` (preset names or
    files) name, the terrain with ``terrain_height`` and ``soil`` if given."""
    from ..model.params import load_vehicle
    from ..model.terrain import load_terrain, terrain_presets

    if not isinstance(terrain, (str, Path)):
        raise HarnessError(
            f"rover_sim terrain = {terrain!r}: give a preset name ({', '.join(terrain_presets())}) or a "
            "terrain file path"
        )
    try:
        terrain_map = load_terrain(terrain, height=terrain_height, soil=soil)
    except RockerBogieError as exc:
        raise HarnessError(f"rover_sim terrain = {str(terrain)!r}: {exc}") from None
    try:
        vehicle_params = load_vehicle(vehicle)
    except RockerBogieError as exc:
        raise HarnessError(f"rover_sim vehicle = {str(vehicle)!r}: {exc}") from None
    return terrain_map, vehicle_params


def start_params(start: Sequence[float], terrain_map, terrain) -> dict[str, float]:
    """The simulator's start_x, start_y (and start_yaw) of ``start``, (x, y) or (x, y, yaw) in
    m / rad, which must lie on ``terrain_map`` (the model's Terrain of ``terrain``)."""
    try:
        pose = [float(v) for v in start]
    except (TypeError, ValueError):
        raise HarnessError(f"rover_sim start = {start!r}: give (x, y) or (x, y, yaw) in m, rad") from None
    if len(pose) not in (2, 3) or not all(math.isfinite(v) for v in pose):
        raise HarnessError(f"rover_sim start = {start!r}: give (x, y) or (x, y, yaw), finite, in m, rad")
    x0, x1, y0, y1 = terrain_map.bounds
    if not (x0 <= pose[0] <= x1 and y0 <= pose[1] <= y1):
        raise HarnessError(
            f"rover_sim start = ({pose[0]:g}, {pose[1]:g}): off the map of {terrain!s}, "
            f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}] m"
        )
    if len(pose) == 3 and not -math.pi <= pose[2] <= math.pi:
        raise HarnessError(f"rover_sim start yaw = {pose[2]:g} rad: allowed [-pi, pi]")
    return dict(zip(("start_x", "start_y", "start_yaw"), pose))


def simulator_params(
    terrain,
    vehicle,
    terrain_map,
    table: Mapping[str, Any],
    *,
    start: Sequence[float] | None,
    soil: str | None,
    terrain_height: float | None,
    params: dict[str, Any] | None,
) -> dict[str, Any]:
    """The simulator's parameters of ``start_rover_sim``'s arguments, in both modes: terrain,
    vehicle, soil, terrain_height, the start pose and ``params``, each of which must be a
    parameter of ``table`` (the simulator node's ``PARAMS``); a whole number given for a float
    parameter becomes a float."""
    node_params: dict[str, Any] = {"terrain": str(terrain), "vehicle": str(vehicle)}
    if soil is not None:
        node_params["soil"] = soil
    if terrain_height is not None:
        node_params["terrain_height"] = float(terrain_height)
    if start is not None:
        node_params.update(start_params(start, terrain_map, terrain))
    known = set(table) - {"terrain", "vehicle", "soil", "terrain_height"}
    for k, v in (params or {}).items():
        if k not in known:
            raise HarnessError(
                f"rover_sim params: unknown simulator parameter {k!r}; allowed: {', '.join(sorted(known))} "
                "(terrain, vehicle, soil, terrain_height and start are arguments of their own)"
            )
        default = table[k].default
        node_params[k] = (
            float(v) if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool) else v
        )
    return node_params


def check_in_process(real_time_factor: float | None, sync: bool) -> None:
    """Mode 'in_process' takes neither ``real_time_factor`` nor ``sync=False``."""
    if real_time_factor is not None:
        raise HarnessError(
            "rover_sim real_time_factor: applies to mode='process' only (in process the test "
            "steps the simulator with advance())"
        )
    if not sync:
        raise HarnessError(
            "rover_sim sync=False: applies to mode='process' only (in process the test steps the "
            "simulator with advance())"
        )


def process_params(
    node_params: dict[str, Any], sync: bool, real_time_factor: float | None, table: Mapping[str, Any]
) -> dict[str, Any]:
    """``node_params`` with what mode 'process' sets: real_time_factor (default 0 in lockstep,
    5 without; within the range of ``table``'s), sync, and telemetry_rate 20 Hz unless given
    (events are sampled from telemetry in this mode)."""
    if not isinstance(sync, bool):
        raise HarnessError(f"rover_sim sync = {sync!r}: true or false")
    rtf = (0.0 if sync else 5.0) if real_time_factor is None else real_time_factor
    lo, hi = table["real_time_factor"].range
    if isinstance(rtf, bool) or not isinstance(rtf, (int, float)) or not lo <= rtf <= hi:
        raise HarnessError(f"rover_sim real_time_factor = {rtf!r}: allowed [{lo:g}, {hi:g}]")
    out = dict(node_params)
    out["real_time_factor"] = float(rtf)
    out["sync"] = sync
    out.setdefault("telemetry_rate", 20.0)
    return out
