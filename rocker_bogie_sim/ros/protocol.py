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
  from (``x_m``, ``y_m``, ``yaw_rad`` of base_link, ``speed_mps``), the speed goal it is to
  drive at (``speed_goal_mps``) and, when the rover is on a ray, the lead (``lead_aim_x_m``,
  ``lead_aim_y_m``: wheel one's aim point now; ``lead_point_x_m``, ``lead_point_y_m``,
  ``lead_radius_m``: it drives on until wheel one's centre is that close to that point, the
  re-plan, looked at every ``lead_period_s`` from ``lead_phase_s`` after the state, where the
  planner looks; each candidate starts from there), ``arrive_radius_m`` (a candidate's run
  ends with wheel one this close to its target), the rover's model state where the simulator
  hands it over (``model_state``: base64 of ``model.simulator.state_bytes``,
  ``model_state_layout``, ``model_state_time_s``: the simulated time it is of; the
  look-ahead then starts from it, moving as the rover is, instead of from rest at the pose),
  ``wave`` (a whole number n > 0: judge the candidates n at a time in the order of their
  ``rank`` and stop after the first group that holds a safe one; absent or 0: all at once),
  then ``candidate/<k>`` per candidate
  (``target_x_m``, ``target_y_m``: the point wheel one is driven at; ``heading_rad``: the
  ray's; ``rank``: its place in the judging order, 0 first, each of 0..K-1 once, given for
  every candidate or none). Numbers as text, exact (Python's shortest round-trip form). The older
  ``traversability/candidates`` (geometry_msgs/PoseArray, the points only) is still taken; it
  is judged from the rover's last odometry.
* ``traversability/verdicts`` (diagnostic_msgs/DiagnosticArray, the request's header): one
  status ``candidate/<k>`` per candidate in request order, level OK or ERROR, message the
  reason (``not_evaluated`` for a candidate a ``wave`` request did not run), key/values
  ``ok`` (true | false), ``reason``, ``heading_rad``, ``target_x_m``, ``target_y_m``, the
  look-ahead's start and age (``start_x_m``, ``start_y_m``,
  ``start_yaw_rad``, ``start_time_s``, ``age_s``, ``latency_s``), the run's ``time_s``,
  ``energy_J``, ``distance_m``, ``max_roll_rad``, ``max_pitch_rad``, ``lateral_slip_m``,
  ``final_distance_m`` and ``max_steering_rad`` (six comma-separated values); with a lead,
  ``lead_time_s`` and ``lead_failed``; for a candidate judged ok, ``track``: its predicted
  track, ``t,x,y`` triples (simulated s, m, m) about every simulated second, ``;``-separated.
* ``model_state`` (diagnostic_msgs/DiagnosticArray, stamped with the simulated time, frame
  ``map``; published with odom while someone subscribes): status ``model_state`` with the
  rover's whole model state (``data``: base64 of ``model.simulator.state_bytes``, ``layout``:
  ``model.simulator.STATE_LAYOUT``), which the planner hands to the look-ahead so it starts
  from the rover as it is.
* ``telemetry`` (diagnostic_msgs/DiagnosticArray): status ``rover`` first, then
  ``wheel/<name>`` for the six wheels (``conversions.telemetry`` writes it; ``telemetry``
  reads it, re-exported here).

Numbers are SI (the unit is in each key's name); numbers go as text with six significant
digits.
"""

from __future__ import annotations

import base64
import enum
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header, String

from ..errors import ProtocolError
from .keyvalues import exact_kv, float_of, kv, values_of, whole_of
from .telemetry import RoverStatus, RoverTelemetry, Telemetry, WheelTelemetry

__all__ = [
    "LookaheadRequest",
    "ModelState",
    "PlannerState",
    "PlannerStatus",
    "VerdictRow",
    "verdicts_msg",
    "promises_msg",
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
    RECOVERING = "recovering"  # a promise broke or no ray was safe: re-planning from where it is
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


_LEAD_KEYS = ("lead_aim_x_m", "lead_aim_y_m", "lead_point_x_m", "lead_point_y_m", "lead_radius_m")
_LEAD_CLOCK_KEYS = ("lead_period_s", "lead_phase_s")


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
    speed_goal: float | None = None  # the forward-speed goal to drive at, m/s (None: the node's)
    # aim x, y; point x, y; radius (m); the planner's control period and phase (s)
    lead: tuple[float, float, float, float, float, float, float] | None = None
    arrive_radius: float | None = None  # a candidate's run ends with wheel one this close, m
    model_state: bytes | None = None  # the rover's model state (simulator.state_bytes)
    model_state_layout: str = ""  # its layout (simulator.STATE_LAYOUT)
    model_state_time: float | None = None  # simulated s of that state (the odometry's stamp)
    # the part of the planner's elevation map to judge on (sensors.sensed_patch.SensedPatch)
    # and what to do with its unseen nodes (model.lookahead.UNKNOWN_CELLS); None: the terrain
    sensed: Any = None
    unknown_cells: str = "avoid"
    wave: int = 0  # judge the candidates this many at a time in ``order`` (0: all at once)
    order: tuple[int, ...] | None = None  # the candidates' indices, first judged first

    def __post_init__(self) -> None:
        if (
            isinstance(self.wave, bool)
            or not isinstance(self.wave, (int, np.integer))
            or not (0 <= self.wave <= 10_000)
        ):
            raise ProtocolError(
                f"traversability/request: wave = {self.wave!r}, needs a whole number in [0, 10000]"
            )
        if self.order is not None and (
            not all(isinstance(k, (int, np.integer)) and not isinstance(k, bool) for k in self.order)
            or sorted(int(k) for k in self.order) != list(range(len(self.targets)))
        ):
            raise ProtocolError(
                f"traversability/request: order = {self.order!r}, needs each of the "
                f"{len(self.targets)} candidates' indices once"
            )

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
            exact_kv("x_m", self.start[0]),
            exact_kv("y_m", self.start[1]),
            exact_kv("yaw_rad", self.start[2]),
            exact_kv("speed_mps", self.speed),
        ]
        if self.speed_goal is not None:
            start.values.append(exact_kv("speed_goal_mps", self.speed_goal))
        if self.lead is not None:
            start.values += [exact_kv(k, v) for k, v in zip(_LEAD_KEYS + _LEAD_CLOCK_KEYS, self.lead)]
        if self.arrive_radius is not None:
            start.values.append(exact_kv("arrive_radius_m", self.arrive_radius))
        if self.model_state is not None:
            start.values += [
                KeyValue(key="model_state", value=base64.b64encode(self.model_state).decode("ascii")),
                KeyValue(key="model_state_layout", value=self.model_state_layout),
                exact_kv("model_state_time_s", self.model_state_time or 0.0),
            ]
        if self.sensed is not None:
            start.values += _patch_values(self.sensed, self.unknown_cells)
        if self.wave:
            start.values.append(KeyValue(key="wave", value=str(int(self.wave))))
        rank = None
        if self.order is not None:
            rank = np.empty(len(self.order), int)
            rank[np.asarray(self.order, int)] = np.arange(len(self.order))
        out = DiagnosticArray(header=self.header(), status=[start])
        for k, ((x, y), h) in enumerate(zip(self.targets, self.headings)):
            st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"candidate/{k}")
            st.values = [exact_kv("target_x_m", x), exact_kv("target_y_m", y), exact_kv("heading_rad", h)]
            if rank is not None:
                st.values.append(KeyValue(key="rank", value=str(int(rank[k]))))
            out.status.append(st)
        return out

    @classmethod
    def from_msg(cls, msg: DiagnosticArray, max_candidates: int = 361) -> "LookaheadRequest":
        """The request a message holds; ProtocolError naming what is missing or not finite."""
        if not msg.status or msg.status[0].name != "start":
            raise ProtocolError("traversability/request: the first status must be 'start'")
        where = "traversability/request status 'start'"
        v = values_of(msg.status[0])
        start = tuple(float_of(v, k, where, required=True) for k in ("x_m", "y_m", "yaw_rad"))
        speed = float_of(v, "speed_mps", where) or 0.0
        goal = float_of(v, "speed_goal_mps", where)
        lead = None
        if any(k in v for k in _LEAD_KEYS):
            lead = tuple(float_of(v, k, where, required=True) for k in _LEAD_KEYS) + tuple(
                float_of(v, k, where) or 0.0 for k in _LEAD_CLOCK_KEYS
            )
            if not all(map(math.isfinite, lead)) or not lead[4] > 0 or min(lead[5:]) < 0:
                raise ProtocolError(
                    f"{where}: the lead must be finite, its radius > 0, its period and phase >= 0"
                )
        arrive = float_of(v, "arrive_radius_m", where)
        if arrive is not None and not (math.isfinite(arrive) and arrive > 0):
            raise ProtocolError(f"{where}: arrive_radius_m = {arrive}, needs a finite radius > 0")
        if goal is not None and not (math.isfinite(goal) and goal >= 0):
            raise ProtocolError(f"{where}: speed_goal_mps = {goal}, needs a finite speed >= 0")
        state = state_time = None
        if "model_state" in v:
            try:
                state = base64.b64decode(v["model_state"], validate=True)
            except ValueError:
                raise ProtocolError(f"{where}: model_state is not base64") from None
            state_time = float_of(v, "model_state_time_s", where, required=True)
            if not math.isfinite(state_time):
                raise ProtocolError(f"{where}: model_state_time_s = {state_time}, needs a finite time")
        wave = whole_of(v, "wave", where, 10_000)
        targets, headings, ranks = [], [], []
        for k, st in enumerate(msg.status[1:]):
            if st.name != f"candidate/{k}":
                raise ProtocolError(
                    f"traversability/request status {k + 1}: {st.name!r}, needs 'candidate/{k}'"
                )
            cv = values_of(st)
            w = f"traversability/request status '{st.name}'"
            targets.append((float_of(cv, "target_x_m", w, True), float_of(cv, "target_y_m", w, True)))
            headings.append(float_of(cv, "heading_rad", w) or 0.0)
            ranks.append(whole_of(cv, "rank", w, max_candidates))
        if not 1 <= len(targets) <= max_candidates:
            raise ProtocolError(
                f"traversability/request: {len(targets)} candidates; allowed 1 to {max_candidates}"
            )
        order = None
        if any(r is not None for r in ranks):
            if sorted(r for r in ranks if r is not None) != list(range(len(targets))):
                last = len(targets) - 1
                raise ProtocolError(
                    f"traversability/request: the candidates' rank must hold each of 0..{last} once"
                )
            order = tuple(int(k) for k in np.argsort(ranks))
        if not all(math.isfinite(x) for x in (*start, speed, *headings, *sum(targets, ()))):
            raise ProtocolError("traversability/request: start and candidates must be finite")
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        return cls(
            stamp,
            start,
            float(speed),
            tuple(targets),
            tuple(headings),
            speed_goal=goal,
            lead=lead,
            arrive_radius=arrive,
            model_state=state,
            model_state_layout=v.get("model_state_layout", ""),
            model_state_time=state_time,
            sensed=_patch_of(v, where) if "sensed_heights" in v else None,
            unknown_cells=v.get("sensed_unknown_cells", "avoid"),
            wave=wave or 0,
            order=order,
        )


def _patch_values(patch, unknown_cells: str) -> list[KeyValue]:
    """A sensed map patch as the request's values: its place on the lattice, and its heights
    and variances as base64 little-endian float64 (exact: the look-ahead reads the map the
    planner scanned)."""
    nx, ny = patch.heights.shape
    b64 = lambda a: base64.b64encode(np.ascontiguousarray(a, "<f8").tobytes()).decode("ascii")  # noqa: E731
    return [
        KeyValue(key="sensed_i0", value=str(int(patch.i0))),
        KeyValue(key="sensed_j0", value=str(int(patch.j0))),
        KeyValue(key="sensed_nx", value=str(nx)),
        KeyValue(key="sensed_ny", value=str(ny)),
        exact_kv("sensed_origin_x_m", patch.origin[0]),
        exact_kv("sensed_origin_y_m", patch.origin[1]),
        exact_kv("sensed_resolution_m", patch.resolution),
        exact_kv("sensed_uncertain_sigma_m", patch.uncertain_sigma),
        KeyValue(key="sensed_unknown_cells", value=unknown_cells),
        KeyValue(key="sensed_heights", value=b64(patch.heights)),
        KeyValue(key="sensed_variance", value=b64(patch.variance)),
    ]


def _patch_of(v: Mapping[str, str], where: str):
    """The sensed patch of a request's values; ProtocolError naming the bad one."""
    from ..errors import TerrainError
    from ..model.lookahead import UNKNOWN_CELLS
    from ..sensors.sensed_patch import SensedPatch

    try:
        i0, j0, nx, ny = (int(v[k]) for k in ("sensed_i0", "sensed_j0", "sensed_nx", "sensed_ny"))
    except (KeyError, ValueError):
        raise ProtocolError(
            f"{where}: sensed_i0, sensed_j0, sensed_nx, sensed_ny must be whole numbers"
        ) from None
    if not (2 <= nx <= 10_000 and 2 <= ny <= 10_000):
        raise ProtocolError(f"{where}: sensed map of {nx} x {ny} nodes; allowed 2 to 10000 each way")
    if v.get("sensed_unknown_cells", "avoid") not in UNKNOWN_CELLS:
        raise ProtocolError(
            f"{where}: sensed_unknown_cells = {v.get('sensed_unknown_cells')!r}; "
            f"allowed {', '.join(UNKNOWN_CELLS)}"
        )
    grids = []
    for key in ("sensed_heights", "sensed_variance"):
        try:
            raw = base64.b64decode(v.get(key, ""), validate=True)
        except ValueError:
            raise ProtocolError(f"{where}: {key} is not base64") from None
        if len(raw) != 8 * nx * ny:
            raise ProtocolError(
                f"{where}: {key} holds {len(raw)} bytes, needs {8 * nx * ny} ({nx} x {ny} float64)"
            )
        grids.append(np.frombuffer(raw, "<f8").reshape(nx, ny).astype(float))
    nums = [
        float_of(v, k, where, required=True)
        for k in ("sensed_origin_x_m", "sensed_origin_y_m", "sensed_resolution_m", "sensed_uncertain_sigma_m")
    ]
    try:
        return SensedPatch(i0, j0, grids[0], grids[1], (nums[0], nums[1]), nums[2], nums[3])
    except TerrainError as exc:
        raise ProtocolError(f"{where}: {exc}") from None


# -- traversability/verdicts ---------------------------------------------------------------------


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
#: On a sensed map (``model.lookahead.Verdict``): how much of the run's footprint was unseen,
#: or seen poorly.
_SIGHT_KEYS = ("unknown_fraction", "uncertain_fraction")
_START_KEYS = ("start_x_m", "start_y_m", "start_yaw_rad")
_WHEN_KEYS = ("start_time_s", "age_s", "latency_s", "wall_s")
_FAIL_KEYS = ("fail_x_m", "fail_y_m")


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
    lead_time_s: float | None = None
    lead_failed: bool = False
    track: tuple[tuple[float, float, float], ...] | None = None  # (simulated s, x m, y m)
    fail_x_m: float | None = None  # where a failed run failed (m, map frame)
    fail_y_m: float | None = None
    unknown_fraction: float | None = None  # on a sensed map: the footprint unseen, 0..1
    uncertain_fraction: float | None = None  # ... and seen poorly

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
        sensed: bool = False,
    ) -> "VerdictRow":
        """The row of a model ``lookahead.Verdict`` for the candidate at ``target`` (x, y; m)
        along ``heading`` (rad), with the look-ahead's ``start`` (x, y, yaw), ``start_time``,
        ``age`` and the onboard computer's ``latency`` (simulated s) and ``wall`` (s) where
        given; ``sensed``: judged on a sensed map (the unknown and uncertain fractions go too)."""
        s = verdict.summary()
        st = [None] * 3 if start is None else [float(v) for v in start[:3]]
        fa = verdict.fail_at
        fail = (None, None)
        if fa is not None and len(fa) == 2 and all(map(math.isfinite, fa)):
            fail = (float(fa[0]), float(fa[1]))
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
            lead_time_s=float(verdict.lead_time) if verdict.lead_time else None,
            lead_failed=bool(verdict.lead_failed),
            track=tuple((float(start_time or 0.0) + t, x, y) for t, x, y in verdict.track())
            if verdict.ok
            else None,
            fail_x_m=fail[0],
            fail_y_m=fail[1],
            **({k: float(s[k]) for k in _SIGHT_KEYS} if sensed else {}),
        )

    def to_status(self, k: int) -> DiagnosticStatus:
        """Candidate ``k``'s DiagnosticStatus (fields left None are not sent)."""
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK if self.ok else DiagnosticStatus.ERROR,
            name=f"candidate/{k}",
            hardware_id="traversability",
            message=self.reason,
        )
        st.values = [kv("ok", str(self.ok).lower()), kv("reason", self.reason)]
        for key in (
            "heading_rad",
            "target_x_m",
            "target_y_m",
            *_START_KEYS,
            *_WHEN_KEYS,
            *_RUN_KEYS,
            *_FAIL_KEYS,
            *_SIGHT_KEYS,
        ):
            value = getattr(self, key)
            if value is not None:
                st.values.append(kv(key, float(value)))
        if self.max_steering_rad is not None:
            st.values.append(kv("max_steering_rad", ",".join(f"{a:.4f}" for a in self.max_steering_rad)))
        if self.lead_time_s is not None:
            st.values.append(kv("lead_time_s", float(self.lead_time_s)))
            st.values.append(kv("lead_failed", str(self.lead_failed).lower()))
        if self.track:
            st.values.append(
                KeyValue(key="track", value=";".join(f"{t:.3f},{x:.4f},{y:.4f}" for t, x, y in self.track))
            )
        return st

    @classmethod
    def from_status(cls, status: DiagnosticStatus) -> "VerdictRow":
        """The row a status says; ProtocolError naming the status and key when ``ok`` is not
        true or false, ``reason`` is missing or a number is not one."""
        where = f"verdict '{status.name}'"
        values = values_of(status)
        ok = values.get("ok")
        if ok not in ("true", "false"):
            raise ProtocolError(f"{where}: 'ok' = {ok!r}, expected 'true' or 'false'")
        if "reason" not in values:
            raise ProtocolError(f"{where}: no 'reason'")
        nums = {
            k: float_of(values, k, where)
            for k in (
                "heading_rad",
                "target_x_m",
                "target_y_m",
                *_START_KEYS,
                *_WHEN_KEYS,
                *_RUN_KEYS,
                *_FAIL_KEYS,
                *_SIGHT_KEYS,
            )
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
        track = None
        if values.get("track"):
            try:
                track = tuple(tuple(float(v) for v in p.split(",")) for p in values["track"].split(";"))
            except ValueError:
                track = ()
            if not track or any(len(p) != 3 or not all(map(math.isfinite, p)) for p in track):
                raise ProtocolError(f"{where}: 'track' is not ';'-separated t,x,y triples")
        lead_time = float_of(values, "lead_time_s", where)
        return cls(
            ok=ok == "true",
            reason=values["reason"],
            max_steering_rad=steer,
            lead_time_s=lead_time,
            lead_failed=values.get("lead_failed") == "true",
            track=track,
            **nums,
        )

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


# -- planner/promises ----------------------------------------------------------------------------


def promises_msg(
    records: Sequence[Any], t: float, perception: Mapping[str, Any] | None = None
) -> DiagnosticArray:
    """``planner/promises``: one status ``promise/<plan>`` per verdict the planner followed
    (``model.promises.PromiseRecord``), level OK kept, WARN open, ERROR broken, message its
    outcome and why; values its ray's ``heading_rad``, ``start_x_m``, ``start_y_m``,
    ``start_time_s``, and once closed ``end_time_s``, ``end_x_m``, ``end_y_m``, and the largest
    ``deviation_m`` and ``lag_s`` seen, on a sensed map its verdict's ``unknown_fraction`` and
    ``uncertain_fraction``; stamped ``t`` (simulated s). ``perception`` (on a sensed map,
    ``model.autonomy.Navigator.perception_counts``) goes last, as status ``perception``."""
    levels = {"kept": DiagnosticStatus.OK, "open": DiagnosticStatus.WARN, "broken": DiagnosticStatus.ERROR}
    out = DiagnosticArray()
    sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
    out.header.stamp.sec, out.header.stamp.nanosec = sec, nsec
    out.header.frame_id = "map"
    for r in records:
        st = DiagnosticStatus(
            level=levels.get(r.outcome, DiagnosticStatus.WARN),
            name=f"promise/{r.plan}",
            message=f"{r.outcome}: {r.why}" if r.why else r.outcome,
        )
        st.values = [
            kv("heading_rad", float(r.heading)),
            kv("start_x_m", float(r.start[0])),
            kv("start_y_m", float(r.start[1])),
            kv("start_time_s", float(r.start_t)),
        ]
        if r.end_t is not None:
            st.values.append(kv("end_time_s", float(r.end_t)))
        if r.where is not None:
            st.values += [kv("end_x_m", float(r.where[0])), kv("end_y_m", float(r.where[1]))]
        st.values += [kv("deviation_m", float(r.deviation)), kv("lag_s", float(r.lag))]
        if perception is not None:
            st.values += [
                kv("unknown_fraction", float(r.unknown_fraction)),
                kv("uncertain_fraction", float(r.uncertain_fraction)),
            ]
        out.status.append(st)
    if perception is not None:
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name="perception", message="sensed map")
        st.values = [kv(k, v) for k, v in perception.items()]
        out.status.append(st)
    return out


# -- model_state ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelState:
    """The simulator's rover state at simulated ``time`` (s): ``data`` the bytes of one
    ``ROVER_T`` record (``model.simulator.state_bytes``) in ``layout``."""

    time: float
    data: bytes
    layout: str

    def to_msg(self) -> DiagnosticArray:
        sec, nsec = divmod(int(round(self.time * 1e9)), 1_000_000_000)
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name="model_state")
        st.values = [
            KeyValue(key="layout", value=self.layout),
            KeyValue(key="data", value=base64.b64encode(self.data).decode("ascii")),
        ]
        out = DiagnosticArray(status=[st])
        out.header.stamp.sec, out.header.stamp.nanosec = sec, nsec
        out.header.frame_id = "map"
        return out

    @classmethod
    def from_msg(cls, msg: DiagnosticArray) -> "ModelState":
        if len(msg.status) != 1 or msg.status[0].name != "model_state":
            raise ProtocolError("model_state: needs one status named 'model_state'")
        v = values_of(msg.status[0])
        if "data" not in v or "layout" not in v:
            raise ProtocolError("model_state: needs 'data' and 'layout'")
        try:
            data = base64.b64decode(v["data"], validate=True)
        except ValueError:
            raise ProtocolError("model_state: 'data' is not base64") from None
        t = int(msg.header.stamp.sec) + int(msg.header.stamp.nanosec) * 1e-9
        return cls(t, data, v["layout"])
