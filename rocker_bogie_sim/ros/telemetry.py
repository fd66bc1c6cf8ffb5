"""The simulator's ``telemetry`` (diagnostic_msgs/DiagnosticArray) as dataclasses: status
``rover`` first, then ``wheel/<name>`` for the six wheels (``conversions.telemetry`` writes it).
Numbers are SI, the unit in each key's name, as text with six significant digits. ``protocol``
re-exports these with the rest of what the nodes tell each other."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray

from ..errors import ProtocolError
from ..model.params import WHEEL_NAMES
from .keyvalues import float_of, values_of

__all__ = ["RoverStatus", "RoverTelemetry", "WheelTelemetry", "Telemetry"]


class RoverStatus(enum.Enum):
    """The rover's ``status`` in telemetry: the model's run status (``simulator.STATUS``), or
    paused (the simulator node's pause service)."""

    RUNNING = "running"
    REACHED = "reached"
    STALLED = "stalled"
    TIPPED = "tipped"
    TIMEOUT = "timeout"
    OFF_MAP = "off_map"
    NO_PLACEMENT = "no_placement"
    HALTED = "halted"
    PAUSED = "paused"

    @property
    def failed(self) -> bool:
        """Whether the run ended in a failure the rover cannot drive on from (tipped, stalled,
        off the map)."""
        return self in (RoverStatus.TIPPED, RoverStatus.STALLED, RoverStatus.OFF_MAP)


_ROVER_NUMBERS = (
    "time_s",
    "speed_mps",
    "power_W",
    "work_J",
    "energy_J",
    "distance_m",
    "roll_rad",
    "pitch_rad",
)
_ROVER_OPTIONAL = (
    "max_roll_rad",
    "max_pitch_rad",
    "stability_margin_m",
    "real_time_factor",
    "watchdog_stop_time_s",
    "watchdog_stop_distance_m",
)
_ROVER_COUNTS = (
    "not_converged_steps",
    "rate_limited_steps",
    "received_commands",
    "rejected_commands",
    "dropped_commands",
    "watchdog_stops",
)


@dataclass(frozen=True)
class RoverTelemetry:
    """The ``rover`` status of ``telemetry``.

    ``status``: a RoverStatus; ``events``: this step's events (side_lift, stop_hit, ...); time
    (simulated s), speed (m/s), power (W), work and energy (J), distance (m), body roll and
    pitch (rad). The simulator's further values, None where a sender left them out: the largest
    roll and pitch so far (rad), the stability margin (m), the real-time factor it reached, the
    settle's not-converged and rate-limited step counts, the commands received, rejected and
    dropped, and the command watchdog's state (commanded, stopping, braked), its stops and the
    last one's time and distance from the last command to standstill (s, m; NaN before the
    first); ``faults``: the faults in force, as the simulator's ``faults`` parameter writes
    them ('' none; ``params.parse_faults`` reads it). ``values``: every key/value as sent.
    """

    status: RoverStatus
    events: tuple[str, ...]
    time_s: float
    speed_mps: float
    power_W: float
    work_J: float
    energy_J: float
    distance_m: float
    roll_rad: float
    pitch_rad: float
    max_roll_rad: float | None = None
    max_pitch_rad: float | None = None
    stability_margin_m: float | None = None
    real_time_factor: float | None = None
    not_converged_steps: int | None = None
    rate_limited_steps: int | None = None
    received_commands: int | None = None
    rejected_commands: int | None = None
    dropped_commands: int | None = None
    watchdog: str | None = None
    watchdog_stops: int | None = None
    watchdog_stop_time_s: float | None = None
    watchdog_stop_distance_m: float | None = None
    faults: str | None = None
    values: Mapping[str, str] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_status(cls, status) -> "RoverTelemetry":
        """The values of a ``rover`` status; ProtocolError naming the key when the status is
        unknown or one of the eight numbers every telemetry has is missing or not finite."""
        where = f"telemetry status '{status.name}'"
        values = values_of(status)
        try:
            state = RoverStatus(values.get("status"))
        except ValueError:
            raise ProtocolError(
                f"{where}: 'status' = {values.get('status')!r}, expected one of "
                f"{', '.join(s.value for s in RoverStatus)}"
            ) from None
        nums: dict[str, Any] = {k: float_of(values, k, where, required=True) for k in _ROVER_NUMBERS}
        for k in _ROVER_NUMBERS:
            if not math.isfinite(nums[k]):
                raise ProtocolError(f"{where}: '{k}' = {values[k]!r} is not finite")
        nums.update({k: float_of(values, k, where) for k in _ROVER_OPTIONAL})
        for k in _ROVER_COUNTS:
            v = float_of(values, k, where)
            nums[k] = None if v is None or not math.isfinite(v) else int(v)
        events = tuple(e for e in values.get("events", "").split(",") if e)
        return cls(
            status=state,
            events=events,
            watchdog=values.get("watchdog"),
            faults=values.get("faults"),
            values=values,
            **nums,
        )


_WHEEL_NUMBERS = (
    "normal_force_N",
    "contact_angle_rad",
    "contact_x_m",
    "contact_y_m",
    "contact_z_m",
    "tractive_force_N",
    "sinkage_m",
    "slip_m",
    "torque_Nm",
    "power_W",
)


@dataclass(frozen=True)
class WheelTelemetry:
    """A ``wheel/<name>`` status of ``telemetry``: normal force (N), contact angle (rad) and
    point (m, map frame), tractive force (N), sinkage and slip (m), motor torque (N m) and
    power (W), and the soil under the contact."""

    name: str
    normal_force_N: float
    contact_angle_rad: float
    contact_x_m: float
    contact_y_m: float
    contact_z_m: float
    tractive_force_N: float
    sinkage_m: float
    slip_m: float
    torque_Nm: float
    power_W: float
    soil: str

    @classmethod
    def from_status(cls, status) -> "WheelTelemetry":
        where = f"telemetry status '{status.name}'"
        if not status.name.startswith("wheel/"):
            raise ProtocolError(f"{where}: not a wheel (expected 'wheel/<name>')")
        values = values_of(status)
        nums = {k: float_of(values, k, where, required=True) for k in _WHEEL_NUMBERS}
        return cls(name=status.name.split("/", 1)[1], soil=values.get("soil", ""), **nums)

    @property
    def contact(self) -> tuple[float, float, float]:
        """The contact point (x, y, z), m."""
        return self.contact_x_m, self.contact_y_m, self.contact_z_m


@dataclass(frozen=True)
class Telemetry:
    """One ``telemetry`` message: the rover's values and each wheel's, by wheel name
    (front_left, middle_left, rear_left, front_right, middle_right, rear_right)."""

    rover: RoverTelemetry
    wheels: Mapping[str, WheelTelemetry]

    @classmethod
    def from_msg(cls, msg: DiagnosticArray) -> "Telemetry":
        """The telemetry a message says; ProtocolError naming what is missing or malformed
        when it is not the simulator's (status ``rover`` first, then the six wheels)."""
        if not msg.status or msg.status[0].name != "rover":
            raise ProtocolError("telemetry: the first status is not 'rover'")
        rover = RoverTelemetry.from_status(msg.status[0])
        names = [st.name for st in msg.status[1:]]
        if names != [f"wheel/{w}" for w in WHEEL_NAMES]:
            raise ProtocolError(
                f"telemetry: statuses {names} after 'rover', expected wheel/<name> for "
                f"{', '.join(WHEEL_NAMES)}"
            )
        wheels = [WheelTelemetry.from_status(st) for st in msg.status[1:]]
        return cls(rover, {w.name: w for w in wheels})

    @property
    def wheel_one(self) -> WheelTelemetry:
        """Wheel one (front left), whose contact the planner steers to the goal."""
        return self.wheels[WHEEL_NAMES[0]]
