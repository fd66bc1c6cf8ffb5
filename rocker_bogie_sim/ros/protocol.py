"""What the nodes tell each other beyond a message's plain fields: the planner's state, the
traversability verdicts and the simulator's telemetry, each as an enum or dataclass with one
format and one parse. The nodes, the mission client, the test harness and the tests use these
instead of matching text prefixes or reading key/value pairs by hand.

The wire formats are those the nodes have always sent, so recorded bags and other clients
keep working:

* ``planner/status`` (std_msgs/String): the state's name, then what it is about:
  ``"idle: waiting for the terrain and a goal"``, ``"planning: 19 rays sent to the
  traversability node"``, ``"following ray -30 deg to (4.14, 1.50), plan 2"``, ``"homing wheel
  one on the goal (6.50, 2.50)"``, ``"arrived: ..."``, ``"stopped: ..."``, ``"goal refused:
  ..."``.
* ``traversability/request`` (diagnostic_msgs/DiagnosticArray, stamped with the simulated time
  of the request, frame ``map``): status ``start`` with the rover's state the look-ahead starts
  from (``x_m``, ``y_m``, ``yaw_rad`` of base_link, ``speed_mps``), then ``candidate/<k>`` per
  candidate (``target_x_m``, ``target_y_m``: the point wheel one is driven at; ``heading_rad``:
  the ray's). Numbers as text, exact (Python's shortest round-trip form). The older
  ``traversability/candidates`` (geometry_msgs/PoseArray, the points only) is still taken; it
  is judged from the rover's last odometry.
* ``traversability/verdicts`` (diagnostic_msgs/DiagnosticArray, the request's header): one
  status ``candidate/<k>`` per candidate in request order, level OK or ERROR, message the
  reason, key/values ``ok`` (true | false), ``reason``, ``heading_rad``, ``target_x_m``,
  ``target_y_m``, the look-ahead's start and age (``start_x_m``, ``start_y_m``,
  ``start_yaw_rad``, ``start_time_s``, ``age_s``, ``latency_s``), the run's ``time_s``,
  ``energy_J``, ``distance_m``, ``max_roll_rad``, ``max_pitch_rad``, ``lateral_slip_m``,
  ``final_distance_m`` and ``max_steering_rad`` (six comma-separated values).
* ``telemetry`` (diagnostic_msgs/DiagnosticArray): status ``rover`` first, then
  ``wheel/<name>`` for the six wheels (``conversions.telemetry`` writes it).

Numbers are SI (the unit is in each key's name); numbers go as text with six significant
digits.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header, String

from ..errors import ProtocolError
from ..model.params import WHEEL_NAMES

__all__ = [
    "LookaheadRequest",
    "PlannerState",
    "PlannerStatus",
    "VerdictRow",
    "verdicts_msg",
    "verdict_rows",
    "RoverStatus",
    "RoverTelemetry",
    "WheelTelemetry",
    "Telemetry",
    "ProtocolError",
]


# -- planner/status ----------------------------------------------------------------------------


class PlannerState(enum.Enum):
    """What the path planner is doing; the value is the name its status text starts with."""

    IDLE = "idle"  # no goal (waiting for the terrain and a goal)
    PLANNING = "planning"  # a goal taken: scanning, or waiting for the look-ahead's verdicts
    FOLLOWING = "following"  # driving along the chosen ray to its intermediate point
    HOMING = "homing"  # close to the goal: wheel one steered at the goal itself
    ARRIVED = "arrived"  # wheel one within arrive_distance of the goal
    STOPPED = "stopped"  # given up on the goal: no safe ray, no answer, a malformed answer
    REFUSED = "goal refused"  # the goal was not taken (off the map, not finite, another frame)

    @property
    def ends_goal(self) -> bool:
        """Whether the planner is done with its goal (arrived, stopped or refused it)."""
        return self in (PlannerState.ARRIVED, PlannerState.STOPPED, PlannerState.REFUSED)


#: How a state's name joins its detail: following and homing read on as a sentence
#: ("following ray ...", "homing wheel one ..."), the others take a colon.
_JOIN = {PlannerState.FOLLOWING: " ", PlannerState.HOMING: " "}

#: Status texts the planner sent before every text began with its state (kept so that bags
#: recorded then parse): the text's start and the state it meant.
_LEGACY = (
    ("goal held until", PlannerState.PLANNING),
    ("goal (", PlannerState.PLANNING),
    ("traversability answered", PlannerState.STOPPED),
    ("terrain rejected", PlannerState.IDLE),
)


@dataclass(frozen=True)
class PlannerStatus:
    """One ``planner/status`` message: the planner's ``state`` and ``detail`` (free text: the
    ray and point it follows, why it stopped or refused)."""

    state: PlannerState
    detail: str = ""

    @property
    def text(self) -> str:
        """The status as sent: the state's name, then the detail."""
        if not self.detail:
            return self.state.value
        return self.state.value + _JOIN.get(self.state, ": ") + self.detail

    def to_msg(self) -> String:
        return String(data=self.text)

    @classmethod
    def parse(cls, text: str) -> "PlannerStatus":
        """The status a text says; ProtocolError when it starts with no state's name."""
        if not isinstance(text, str):
            raise ProtocolError(f"planner status {text!r}: not text")
        for state in sorted(PlannerState, key=lambda s: -len(s.value)):
            name = state.value
            if text == name:
                return cls(state)
            join = _JOIN.get(state, ": ")
            if text.startswith(name + join):
                return cls(state, text[len(name) + len(join) :])
        for start, state in _LEGACY:
            if text.startswith(start):
                return cls(state, text)
        names = ", ".join(repr(s.value) for s in PlannerState)
        raise ProtocolError(f"planner status {text[:80]!r}: does not start with a planner state ({names})")

    @classmethod
    def from_msg(cls, msg: String) -> "PlannerStatus":
        return cls.parse(msg.data)


# -- traversability/request ----------------------------------------------------------------------


def _exact(key: str, value: float) -> KeyValue:
    return KeyValue(key=key, value=repr(float(value)))


@dataclass(frozen=True)
class LookaheadRequest:
    """A look-ahead request: the rover's ``start`` (base_link x, y in m, yaw in rad, map frame)
    and forward ``speed`` (m/s) at the simulated time ``stamp_ns``, and the candidates: the
    points wheel one is to be driven at, ``targets`` (K, 2) m, along the rays ``headings``
    (K,) rad."""

    stamp_ns: int
    start: tuple[float, float, float]
    speed: float
    targets: tuple[tuple[float, float], ...]
    headings: tuple[float, ...]

    @property
    def key(self) -> tuple[int, int, int]:
        """What tells requests apart (a repeat has the same): stamp and candidate count."""
        return (self.stamp_ns // 1_000_000_000, self.stamp_ns % 1_000_000_000, len(self.targets))

    def header(self) -> Header:
        h = Header(frame_id="map")
        h.stamp.sec, h.stamp.nanosec = self.stamp_ns // 1_000_000_000, self.stamp_ns % 1_000_000_000
        return h

    def to_msg(self) -> DiagnosticArray:
        start = DiagnosticStatus(level=DiagnosticStatus.OK, name="start", message="look-ahead start")
        start.values = [
            _exact("x_m", self.start[0]),
            _exact("y_m", self.start[1]),
            _exact("yaw_rad", self.start[2]),
            _exact("speed_mps", self.speed),
        ]
        out = DiagnosticArray(header=self.header(), status=[start])
        for k, ((x, y), h) in enumerate(zip(self.targets, self.headings)):
            st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"candidate/{k}")
            st.values = [_exact("target_x_m", x), _exact("target_y_m", y), _exact("heading_rad", h)]
            out.status.append(st)
        return out

    @classmethod
    def from_msg(cls, msg: DiagnosticArray, max_candidates: int = 361) -> "LookaheadRequest":
        """The request a message holds; ProtocolError naming what is missing or not finite."""
        if not msg.status or msg.status[0].name != "start":
            raise ProtocolError("traversability/request: the first status must be 'start'")
        where = "traversability/request status 'start'"
        v = _values(msg.status[0])
        start = tuple(_float(v, k, where, required=True) for k in ("x_m", "y_m", "yaw_rad"))
        speed = _float(v, "speed_mps", where) or 0.0
        targets, headings = [], []
        for k, st in enumerate(msg.status[1:]):
            if st.name != f"candidate/{k}":
                raise ProtocolError(
                    f"traversability/request status {k + 1}: {st.name!r}, needs 'candidate/{k}'"
                )
            cv = _values(st)
            w = f"traversability/request status '{st.name}'"
            targets.append((_float(cv, "target_x_m", w, True), _float(cv, "target_y_m", w, True)))
            headings.append(_float(cv, "heading_rad", w) or 0.0)
        if not 1 <= len(targets) <= max_candidates:
            raise ProtocolError(
                f"traversability/request: {len(targets)} candidates; allowed 1 to {max_candidates}"
            )
        if not all(math.isfinite(x) for x in (*start, speed, *headings, *sum(targets, ()))):
            raise ProtocolError("traversability/request: start and candidates must be finite")
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        return cls(stamp, start, float(speed), tuple(targets), tuple(headings))


# -- traversability/verdicts ---------------------------------------------------------------------


def _kv(key: str, value: Any) -> KeyValue:
    if isinstance(value, float):
        value = f"{value:.6g}"
    return KeyValue(key=key, value=str(value))


def _float(values: Mapping[str, str], key: str, where: str, required: bool = False) -> float | None:
    """``values[key]`` as a float (None when absent and not ``required``)."""
    if key not in values:
        if required:
            raise ProtocolError(f"{where}: no '{key}'")
        return None
    try:
        return float(values[key])
    except ValueError:
        raise ProtocolError(f"{where}: '{key}' = {values[key]!r} is not a number") from None


#: The run's figures in a verdict, in the order they are sent (after ok, reason, heading,
#: target and the start), each a ``VerdictRow`` field of the same name.
_RUN_KEYS = (
    "time_s",
    "energy_J",
    "distance_m",
    "max_roll_rad",
    "max_pitch_rad",
    "lateral_slip_m",
    "final_distance_m",
)
_START_KEYS = ("start_x_m", "start_y_m", "start_yaw_rad")
_WHEN_KEYS = ("start_time_s", "age_s", "latency_s", "wall_s")


@dataclass(frozen=True)
class VerdictRow:
    """One candidate's verdict as sent on ``traversability/verdicts``.

    ``ok``: the rover got through; ``reason``: "ok" or why not (``model.lookahead.REASONS``: stalled,
    tipped, side_lift, stop_hit, interference, roll_limit, pitch_limit, slip_limit, beyond_horizon, timeout,
    no_placement); ``heading_rad`` the ray's heading and ``target_x_m``/``target_y_m`` the point
    wheel one was driven at (m, map frame); the look-ahead's start pose (m, rad), its start time
    and age when published and the onboard computer's latency (simulated s; ``wall_s``, the
    wall time an evaluation took, only from older senders: it is on /diagnostics now); the
    run's time (s), energy (J), distance (m), largest roll and pitch (rad), lateral slip (m),
    wheel one's final distance to
    the target (m) and the largest |steering angle| per wheel (6, rad). A field another sender
    left out is None.
    """

    ok: bool
    reason: str
    heading_rad: float | None = None
    target_x_m: float | None = None
    target_y_m: float | None = None
    start_x_m: float | None = None
    start_y_m: float | None = None
    start_yaw_rad: float | None = None
    start_time_s: float | None = None
    age_s: float | None = None
    latency_s: float | None = None
    wall_s: float | None = None
    time_s: float | None = None
    energy_J: float | None = None
    distance_m: float | None = None
    max_roll_rad: float | None = None
    max_pitch_rad: float | None = None
    lateral_slip_m: float | None = None
    final_distance_m: float | None = None
    max_steering_rad: tuple[float, ...] | None = None

    @classmethod
    def from_verdict(
        cls,
        verdict,
        heading: float,
        target: Sequence[float],
        start=None,
        start_time: float | None = None,
        age: float | None = None,
        wall: float | None = None,
        latency: float | None = None,
    ) -> "VerdictRow":
        """The row of a model ``lookahead.Verdict`` for the candidate at ``target`` (x, y; m)
        along ``heading`` (rad), with the look-ahead's ``start`` (x, y, yaw), ``start_time``,
        ``age`` and the onboard computer's ``latency`` (simulated s) and ``wall`` (s) where
        given."""
        s = verdict.summary()
        st = [None] * 3 if start is None else [float(v) for v in start[:3]]
        return cls(
            ok=bool(verdict.ok),
            reason=str(verdict.reason),
            heading_rad=float(heading),
            target_x_m=float(target[0]),
            target_y_m=float(target[1]),
            start_x_m=st[0],
            start_y_m=st[1],
            start_yaw_rad=st[2],
            start_time_s=None if start_time is None else float(start_time),
            age_s=None if age is None else float(age),
            latency_s=None if latency is None else float(latency),
            wall_s=None if wall is None else float(wall),
            **{k: float(s[k]) for k in _RUN_KEYS},
            max_steering_rad=tuple(float(a) for a in s["max_steering_rad"]),
        )

    def to_status(self, k: int) -> DiagnosticStatus:
        """Candidate ``k``'s DiagnosticStatus (fields left None are not sent)."""
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK if self.ok else DiagnosticStatus.ERROR,
            name=f"candidate/{k}",
            hardware_id="traversability",
            message=self.reason,
        )
        st.values = [_kv("ok", str(self.ok).lower()), _kv("reason", self.reason)]
        for key in ("heading_rad", "target_x_m", "target_y_m", *_START_KEYS, *_WHEN_KEYS, *_RUN_KEYS):
            value = getattr(self, key)
            if value is not None:
                st.values.append(_kv(key, float(value)))
        if self.max_steering_rad is not None:
            st.values.append(_kv("max_steering_rad", ",".join(f"{a:.4f}" for a in self.max_steering_rad)))
        return st

    @classmethod
    def from_status(cls, status: DiagnosticStatus) -> "VerdictRow":
        """The row a status says; ProtocolError naming the status and key when ``ok`` is not
        true or false, ``reason`` is missing or a number is not one."""
        where = f"verdict '{status.name}'"
        values = {kv.key: kv.value for kv in status.values}
        ok = values.get("ok")
        if ok not in ("true", "false"):
            raise ProtocolError(f"{where}: 'ok' = {ok!r}, expected 'true' or 'false'")
        if "reason" not in values:
            raise ProtocolError(f"{where}: no 'reason'")
        nums = {
            k: _float(values, k, where)
            for k in ("heading_rad", "target_x_m", "target_y_m", *_START_KEYS, *_WHEN_KEYS, *_RUN_KEYS)
        }
        steer = None
        if "max_steering_rad" in values:
            try:
                steer = tuple(float(a) for a in values["max_steering_rad"].split(","))
            except ValueError:
                raise ProtocolError(
                    f"{where}: 'max_steering_rad' = {values['max_steering_rad']!r} is not "
                    "comma-separated numbers"
                ) from None
        return cls(ok=ok == "true", reason=values["reason"], max_steering_rad=steer, **nums)

    @property
    def target(self) -> tuple[float, float] | None:
        """(target_x_m, target_y_m), or None when the sender left either out."""
        if self.target_x_m is None or self.target_y_m is None:
            return None
        return self.target_x_m, self.target_y_m


def verdicts_msg(rows: Sequence[VerdictRow], request: Header) -> DiagnosticArray:
    """The verdicts answer: every row in the request's order, with the request's header (the
    planner matches an answer to its request by stamp)."""
    out = DiagnosticArray(header=Header(stamp=request.stamp, frame_id=request.frame_id))
    out.status = [row.to_status(k) for k, row in enumerate(rows)]
    return out


def verdict_rows(msg: DiagnosticArray) -> list[VerdictRow]:
    """Every candidate's row of a verdicts answer, in order; ProtocolError on the first that
    is malformed."""
    return [VerdictRow.from_status(st) for st in msg.status]


# -- telemetry -------------------------------------------------------------------------------------


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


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
        values = _values(status)
        try:
            state = RoverStatus(values.get("status"))
        except ValueError:
            raise ProtocolError(
                f"{where}: 'status' = {values.get('status')!r}, expected one of "
                f"{', '.join(s.value for s in RoverStatus)}"
            ) from None
        nums: dict[str, Any] = {k: _float(values, k, where, required=True) for k in _ROVER_NUMBERS}
        for k in _ROVER_NUMBERS:
            if not math.isfinite(nums[k]):
                raise ProtocolError(f"{where}: '{k}' = {values[k]!r} is not finite")
        nums.update({k: _float(values, k, where) for k in _ROVER_OPTIONAL})
        for k in _ROVER_COUNTS:
            v = _float(values, k, where)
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
        values = _values(status)
        nums = {k: _float(values, k, where, required=True) for k in _WHEEL_NUMBERS}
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
