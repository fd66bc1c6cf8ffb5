"""RoverSim: the simulator node on a terrain and vehicle of the test's choosing, with accessors
and assertions in simulated time.

Two modes behind one interface:

* ``in_process`` (default): the SimulatorNode runs on the test's executor and only moves when
  the test calls ``advance(seconds)``; simulated time then advances by exactly that, however
  long it takes in wall time, and after every publication the harness runs every callback
  that became ready (the test's own nodes take the state and their commands reach the
  simulator before its next step). Messages between nodes of one process are delivered while
  they are published, so the same test gives the same run every time.
* ``process``: the ``simulator`` executable as ``ros2 run`` starts it. In lockstep (the
  default, ``sync=True``; ros/sync.py) the test process is a participant of the simulator's
  barrier: the world stands still between the test's calls, ``advance(seconds)`` lets exactly
  that much simulated time pass (as fast as the machine can: the default real-time factor is
  0, as fast as possible), the test's own nodes get every message in the round it was
  published in and their commands take effect in the same round, and a wait stops the world
  at the first round its predicate holds, so a run repeats exactly here too (nodes should read
  with reliable subscriptions: a best-effort one is not waited for). With ``sync=False`` the
  simulator runs on wall time at ``real_time_factor`` and ``advance`` waits until /clock has
  moved on. The child is killed at teardown, and with the test process if that dies.

The accessors read what the simulator publishes (``ground_truth/odom`` as ``odom`` and
``pose``, the wheel odometry ``odom`` as ``wheel_odom``, ``joint_states``, ``telemetry``,
``/clock``; after ``watch_sensors()`` also ``imu`` and ``camera/points``), as the test's own
nodes see it. Events and the attitude extremes come from every
model step in process (telemetry samples in process mode, whose statuses that end a run -
tipped, stalled, off_map - are never missed).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from rclpy.qos import QoSProfile

from ..errors import ProtocolError, RockerBogieError
from ..model.codes import EVENTS
from ..ros import topics as T
from ..ros.protocol import RoverStatus, Telemetry
from .arguments import (
    check_in_process,
    load_models,
    positive,
    process_params,
    ros_arg,
    simulator_params,
    target_xy,
)
from .errors import HarnessError, WaitTimeout
from .harness import PROBE_QOS, MessageLog, RosHarness, type_name

__all__ = [
    "RoverSim",
    "InProcessRoverSim",
    "ProcessRoverSim",
    "RoverPose",
    "JointReading",
    "start_rover_sim",
    "MODES",
    "EVENT_NAMES",
]

MODES = ("in_process", "process")
#: Event names ``assert_no_event`` knows: the model's event bits (``model.codes.EVENTS``).
EVENT_NAMES = tuple(EVENTS)


@dataclass(frozen=True)
class RoverPose:
    """base_link in the map frame (REP-103): position (m), attitude (rad: fixed-axis roll about
    x, pitch about y, yaw about z) and the simulated time it was published at (s)."""

    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float
    time: float


@dataclass(frozen=True)
class JointReading:
    """One joint of ``joint_states``: position (rad), velocity (rad/s), effort (N m; motor
    torque for the wheels)."""

    position: float
    velocity: float
    effort: float


def _stamp(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def _rpy(q) -> tuple[float, float, float]:
    roll = math.atan2(2.0 * (q.w * q.x + q.y * q.z), 1.0 - 2.0 * (q.x * q.x + q.y * q.y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (q.w * q.y - q.z * q.x))))
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return roll, pitch, yaw


class RoverSim:
    """What both modes share: the probe subscriptions, the accessors and the assertions.
    Make one with the ``rover_sim`` fixture or ``start_rover_sim``."""

    mode = ""

    def __init__(
        self,
        harness: RosHarness,
        terrain_name: str,
        vehicle_name: str,
        terrain,
        vehicle,
        params: dict[str, Any],
    ):
        self.harness = harness
        self.terrain_name = terrain_name
        self.vehicle_name = vehicle_name
        self.terrain = terrain  # the model's Terrain (heights, bounds, scenario start/goal)
        self.vehicle = vehicle  # the model's VehicleParams
        self.params = dict(params)
        self.namespace = "/" + harness.namespace
        self.bags: list[Path] = []
        self._recorders: list[Any] = []
        self._odom = self._joints = self._tel = self._wheel_odom = self._imu = self._points = None
        self._sensor_subs: list[Any] = []
        self._clock = 0.0
        self._track: list[RoverPose] = []  # every odom message's pose
        self._first_event: dict[str, tuple[float, float, float]] = {}  # name -> (t, x, y)
        self._max = {"roll": (0.0, 0.0), "pitch": (0.0, 0.0)}  # |angle| rad, at t s
        self._status = "running"  # a ros.protocol.RoverStatus value
        self.closed = False
        self.poll = 1.0 / float(params.get("publish_rate", 20.0))  # simulated s between checks in waits

    def _subscribe(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        self.probe = self.harness.node("rover_sim_probe")
        self.probe.create_subscription(Odometry, T.TRUTH, self._on_odom, PROBE_QOS)
        self.probe.create_subscription(Odometry, T.ODOM, self._on_wheel_odom, PROBE_QOS)
        self.probe.create_subscription(JointState, T.JOINT_STATES, self._on_joints, PROBE_QOS)
        self.probe.create_subscription(DiagnosticArray, T.TELEMETRY, self._on_telemetry, PROBE_QOS)
        self.probe.create_subscription(Clock, T.CLOCK, self._on_clock, PROBE_QOS)

    # -- probe callbacks -----------------------------------------------------------------------
    def _on_odom(self, msg) -> None:
        self._odom = msg
        p = msg.pose.pose
        self._track.append(
            RoverPose(
                p.position.x, p.position.y, p.position.z, *_rpy(p.orientation), _stamp(msg.header.stamp)
            )
        )

    def _on_joints(self, msg) -> None:
        self._joints = msg

    def _on_wheel_odom(self, msg) -> None:
        self._wheel_odom = msg

    def watch_sensors(self) -> None:
        """Subscribe to ``imu``, ``camera/points`` and ``camera/pose`` (the simulator samples
        them only while someone does: a camera frame costs about 10 ms of CPU); then ``imu`` and
        ``camera_points`` give the last of each, and ``elevation_map`` the map fused from every
        frame since (as the path planner's ``terrain_source:=sensed`` fuses it)."""
        if self._sensor_subs:
            return
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import Imu, PointCloud2

        from ..ros.sensors import CameraFrames
        from ..sensors.elevation_map import ElevationMap

        self._emap = ElevationMap(self.terrain)
        self._frames = CameraFrames(self._emap)
        self._sensor_subs = [
            self.probe.create_subscription(Imu, T.IMU, lambda m: setattr(self, "_imu", m), PROBE_QOS),
            self.probe.create_subscription(
                PointCloud2, T.CAMERA_POINTS, lambda m: self._on_frame(0, m), PROBE_QOS
            ),
            self.probe.create_subscription(
                PoseStamped, T.CAMERA_POSE, lambda m: self._on_frame(1, m), PROBE_QOS
            ),
        ]

    def _on_frame(self, k: int, msg) -> None:
        """A camera frame's cloud (k 0) or pose (k 1): fused once both of a stamp are here."""
        if k == 0:
            self._points = msg
        self._frames.add(k, msg)

    def _on_telemetry(self, msg) -> None:
        self._tel = msg

    def _on_clock(self, msg) -> None:
        self._clock = max(self._clock, _stamp(msg.clock))

    # -- accessors -----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time, s."""
        raise NotImplementedError

    def _current(self) -> None:
        """Take what has arrived (never waits)."""
        self.harness.drain()

    def _need(self, what: str, value):
        if value is None:
            raise WaitTimeout(
                f"no {what} message from the simulator yet at t = {self.time:.3f} s "
                f"(namespace {self.namespace}); advance() first"
            )
        return value

    @property
    def odom(self):
        """The last ground truth (nav_msgs/Odometry on ``ground_truth/odom``: pose in map,
        twist in base_link)."""
        self._current()
        return self._need(T.TRUTH, self._odom)

    @property
    def wheel_odom(self):
        """The last wheel odometry (nav_msgs/Odometry on ``odom``: pose in odom, drifting with
        slip, covariances filled in)."""
        self._current()
        return self._need(T.ODOM, self._wheel_odom)

    @property
    def imu(self):
        """The last sensor_msgs/Imu (``watch_sensors`` first)."""
        self._current()
        return self._need(T.IMU, self._imu)

    @property
    def camera_points(self):
        """The last camera frame, sensor_msgs/PointCloud2 in camera_link (``watch_sensors``
        first)."""
        self._current()
        return self._need(T.CAMERA_POINTS, self._points)

    @property
    def elevation_map(self):
        """The ``sensors.elevation_map.ElevationMap`` fused from every camera frame since
        ``watch_sensors`` (heights, variance, known; ``view()`` as a terrain)."""
        self._current()
        if not self._sensor_subs:
            raise WaitTimeout("no elevation map: call watch_sensors() first")
        return self._emap

    @property
    def pose(self) -> RoverPose:
        """base_link in the map frame from the last odom message (published ``publish_rate``
        times per simulated second)."""
        self.odom  # noqa: B018 - fails clearly before the first message
        return self._track[-1]

    @property
    def joint_state_msg(self):
        """The last sensor_msgs/JointState."""
        self._current()
        return self._need(T.JOINT_STATES, self._joints)

    @property
    def joint_states(self) -> dict[str, JointReading]:
        """Joint name -> JointReading from the last joint_states: rocker_left/right,
        bogie_left/right, six ``<wheel>_steering``, six ``<wheel>_wheel``."""
        js = self.joint_state_msg
        n = len(js.name)
        pad = lambda seq: list(seq) + [math.nan] * (n - len(seq))  # noqa: E731
        return {
            name: JointReading(p, v, e)
            for name, p, v, e in zip(js.name, pad(js.position), pad(js.velocity), pad(js.effort))
        }

    @property
    def telemetry_msg(self):
        """The last diagnostic_msgs/DiagnosticArray of ``telemetry``."""
        self._current()
        return self._need(T.TELEMETRY, self._tel)

    @property
    def telemetry(self):
        """The last telemetry's ``rover`` values, a ``ros.protocol.RoverTelemetry`` (SI units in
        the field names: speed_mps, power_W, energy_J, distance_m, roll_rad, stability_margin_m,
        ...; ``status`` a RoverStatus, ``events`` names)."""
        return Telemetry.from_msg(self.telemetry_msg).rover

    @property
    def wheel_telemetry(self):
        """Wheel name -> the last telemetry's ``ros.protocol.WheelTelemetry`` for it
        (normal_force_N, contact_x_m, ...)."""
        return dict(Telemetry.from_msg(self.telemetry_msg).wheels)

    @property
    def status(self) -> str:
        """The rover's status: running, or what ended the run (tipped, stalled, off_map...)."""
        self._current()
        return self._status

    @property
    def events(self) -> frozenset[str]:
        """Every event that has occurred since the start (side_lift, tipped, stop_hit, ...)."""
        self._current()
        return frozenset(self._first_event)

    @property
    def trajectory(self) -> list[RoverPose]:
        """The pose of every odom message since the start, oldest first."""
        self._current()
        return list(self._track)

    def event_times(self) -> dict[str, float]:
        """Event name -> simulated time it first occurred, s."""
        self._current()
        return {k: v[0] for k, v in self._first_event.items()}

    def max_attitude(self) -> dict[str, tuple[float, float]]:
        """'roll' / 'pitch' -> (largest |angle| since the start, rad; simulated time, s)."""
        self._current()
        return dict(self._max)

    def kw(self, **params) -> dict:
        """Constructor keywords for a node of your own beside this simulator: the harness's
        context and namespace, ``use_sim_time`` on, and ``params`` as overrides."""
        return self.harness.kw(use_sim_time=True, **params)

    # -- time ----------------------------------------------------------------------------------
    def advance(self, seconds: float) -> float:
        """Let ``seconds`` of simulated time pass (the test's nodes run meanwhile); returns the
        simulated time, s."""
        raise NotImplementedError

    def _run_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Let simulated time pass until ``predicate()`` holds or ``timeout`` s have passed."""
        raise NotImplementedError

    def wait_until(
        self, predicate: Callable[[], bool], timeout: float, what: str, seen: Callable[[], str] | None = None
    ) -> None:
        """Let simulated time pass until ``predicate()`` holds; WaitTimeout after ``timeout``
        simulated seconds, naming ``what`` was awaited and, from ``seen()``, what was seen."""
        timeout = positive("timeout", timeout)
        t0 = self.time
        if not self._run_until(predicate, timeout):
            raise WaitTimeout(
                f"waited {timeout:g} s of simulated time (t = {t0:.2f} -> {self.time:.2f} s) for {what}: "
                + (seen() if seen else "it did not happen")
                + f" [{self.describe()}]"
            )

    def wait_for_message(
        self,
        topic: str,
        msg_type: type | str,
        timeout: float = 10.0,
        predicate: Callable[[Any], bool] | None = None,
        qos: QoSProfile | None = None,
    ):
        """The first message on ``topic`` (relative names resolve in the simulator's namespace)
        of ``msg_type`` (a class or 'pkg/msg/Name') that satisfies ``predicate``, within
        ``timeout`` simulated seconds; WaitTimeout otherwise, naming the topic, the type, what
        arrived and who publishes it. Without ``qos`` the subscription matches the publishers
        present (a latched topic delivers its last message)."""
        log = MessageLog(self.harness, topic, msg_type, qos)
        try:
            self.wait_until(
                lambda: log.first(predicate) is not None,
                timeout,
                f"a message on {log.topic} ({type_name(log.cls)})",
                lambda: log.seen(predicate),
            )
            return log.first(predicate)
        finally:
            log.close()

    # -- assertions ----------------------------------------------------------------------------
    def assert_reaches(self, target, within: float, timeout: float) -> RoverPose:
        """Let simulated time pass until base_link comes within ``within`` m (horizontal
        distance) of ``target`` ((x, y) m in map, a Point, Pose or PoseStamped); returns the
        pose of the first odom message there. Fails after ``timeout`` simulated seconds, or as
        soon as the run ends (tipped, stalled, off the map), with the closest approach."""
        gx, gy = target_xy(target)
        within = positive("within", within)
        start = max(0, len(self._track) - 1)  # from the pose the rover is in now
        scan = [start]
        hit: list[RoverPose] = []

        def reached() -> bool:
            for pose in self._track[scan[0] :]:
                if math.hypot(pose.x - gx, pose.y - gy) <= within:
                    hit.append(pose)
                    return True
            scan[0] = len(self._track)
            return self._status != "running"

        def seen() -> str:
            part = self._track[start:]
            if not part:
                return "no odom message arrived"
            c = min(part, key=lambda e: math.hypot(e.x - gx, e.y - gy))
            ended = f"the run ended: status {self._status}; " if self._status != "running" else ""
            return (
                f"{ended}closest {math.hypot(c.x - gx, c.y - gy):.3f} m at t = {c.time:.2f} s "
                f"at ({c.x:.3f}, {c.y:.3f}) m"
            )

        what = f"base_link within {within:g} m of ({gx:.3f}, {gy:.3f}) m"
        self.wait_until(reached, timeout, what, seen)
        if not hit:
            raise WaitTimeout(f"{what}: {seen()} [{self.describe()}]")
        return hit[0]

    def assert_no_event(self, name: str, during: float | None = None) -> None:
        """No ``name`` event (one of EVENT_NAMES; tipped, stalled and off_map also as the
        status that ended the run) since the start; with ``during`` (simulated s) let that
        much time pass first, failing at once when it occurs."""
        if name not in EVENT_NAMES:
            raise HarnessError(f"event {name!r}: unknown; allowed: {', '.join(EVENT_NAMES)}")
        if during is not None:
            self._run_until(lambda: name in self._first_event, positive("during", during))
        self._current()
        if name in self._first_event:
            t, x, y = self._first_event[name]
            raise AssertionError(
                f"event {name!r} occurred at t = {t:.3f} s with base_link at ({x:.3f}, {y:.3f}) m; "
                f"events so far: {', '.join(sorted(self._first_event))} [{self.describe()}]"
            )

    def assert_stays_within(
        self, roll: float | None = None, pitch: float | None = None, during: float | None = None
    ) -> None:
        """|roll| <= ``roll`` and |pitch| <= ``pitch`` (rad) at every model step since the
        start; with ``during`` (simulated s) let that much time pass first, failing at once
        when a limit is passed."""
        limits = {k: positive(k, v, allow_none=True) for k, v in (("roll", roll), ("pitch", pitch))}
        limits = {k: v for k, v in limits.items() if v is not None}
        if not limits:
            raise HarnessError("assert_stays_within: give roll= and/or pitch= (rad)")

        def beyond() -> list[str]:
            return [k for k, lim in limits.items() if self._max[k][0] > lim]

        if during is not None:
            positive("during", during)
            self._run_until(lambda: bool(beyond()), during)
        self._settle_attitude()
        bad = beyond()
        if bad:
            text = "; ".join(
                f"max |{k}| {self._max[k][0]:.4f} rad at t = {self._max[k][1]:.2f} s, limit {limits[k]:g} rad"
                for k in bad
            )
            raise AssertionError(f"attitude beyond its limit: {text} [{self.describe()}]")

    def _settle_attitude(self) -> None:
        """Make the attitude extremes current (process mode waits for telemetry)."""
        self._current()

    # -- evidence ------------------------------------------------------------------------------
    def record_bag(self, path: str | Path, topics: Sequence[str] | None = None) -> Path:
        """Record the simulator's topics (default: everything the package's nodes publish and
        take, /clock included; relative names resolve in the simulator's namespace) into a new
        rosbag2 bag directory ``path`` (MCAP, the package's own writer), log times in simulated
        time. The bag is closed when the simulator is (at the latest at teardown), so a
        failing test leaves it complete; the failure report names it."""
        from ..nodes.bag_recorder import DEFAULT_TOPICS, BagRecorderNode

        path = Path(path)
        try:
            rec = BagRecorderNode(
                **self.harness.kw(output=str(path), use_sim_time=True, topics=list(topics or DEFAULT_TOPICS))
            )
        except RockerBogieError as exc:
            raise HarnessError(f"record_bag({str(path)!r}): {exc}") from None
        self.harness.add(rec)
        self._recorders.append(rec)
        self.bags.append(path)
        self.harness.drain()
        return path

    def describe(self) -> str:
        """One line on the simulator's state, for failure messages and reports."""
        if self._track:
            p = self._track[-1]
            at = f"base_link at ({p.x:.3f}, {p.y:.3f}) m, yaw {p.yaw:.3f} rad (odom t = {p.time:.2f} s)"
        else:
            at = "no odom yet"
        ev = ", ".join(
            f"{k} at {v[0]:.2f} s" for k, v in sorted(self._first_event.items(), key=lambda kv: kv[1][0])
        )
        return (
            f"rover_sim {self.mode} on {self.terrain_name} ({self.vehicle_name}) in {self.namespace}: "
            f"t = {self.time:.2f} s, {at}, status {self._status}, events: {ev or 'none'}, "
            f"max |roll| {self._max['roll'][0]:.3f} rad, max |pitch| {self._max['pitch'][0]:.3f} rad"
        )

    def close(self) -> None:
        """Close the bags, stop the simulator, drop the probe. Idempotent."""
        if self.closed:
            return
        self.closed = True
        for rec in self._recorders:
            rec.close()
            self.harness.remove(rec)
        self._stop()
        self.harness.remove(self.probe)

    def _stop(self) -> None:
        raise NotImplementedError


class InProcessRoverSim(RoverSim):
    """The SimulatorNode on the test's executor, stepped by the test (see the module doc)."""

    mode = "in_process"

    def __init__(self, harness: RosHarness, terrain_name, vehicle_name, terrain, vehicle, params):
        from ..model.simulator import EVENTS, STATUS
        from ..nodes.simulator import SimulatorNode

        super().__init__(harness, terrain_name, vehicle_name, terrain, vehicle, params)
        self._event_bits = EVENTS
        self._status_names = STATUS
        try:
            self.node = SimulatorNode(**harness.kw(**params))
        except (RockerBogieError, ValueError) as exc:
            raise HarnessError(
                f"rover_sim could not start the simulator on {terrain_name!r}: {exc}"
            ) from None
        harness.add(self.node)
        self.node.advance(0.0)  # the test holds the clock from here on
        self._subscribe()
        self._last_pub = None
        self.node.publish_state(force=True)  # the start state, now that the probe listens
        self._observe()
        self.harness.drain()

    @property
    def time(self) -> float:
        return float(self.node.advanced_to)

    def _observe(self) -> None:
        """After every model step: events, status and attitude extremes from the model."""
        sim = self.node.sim
        bits = int(sim.events[0])
        status = self._status_names[int(sim.status[0])]
        failed = RoverStatus(status).failed  # the run ended: the status is an event of that name
        if bits or failed:
            x, y = float(sim.config.x[0]), float(sim.config.y[0])
            for name, bit in self._event_bits.items():
                if bits & bit and name not in self._first_event:
                    self._first_event[name] = (self.node.clock, x, y)
            if failed and status not in self._first_event:
                self._first_event[status] = (self.node.clock, x, y)
        self._status = status
        for k, arr in (("roll", sim.totals.max_roll), ("pitch", sim.totals.max_pitch)):
            v = float(arr[0])
            if v > self._max[k][0]:
                self._max[k] = (v, self.node.clock)
        if self.node.last_pub != self._last_pub:  # a publication: let every node take it and answer
            self._last_pub = self.node.last_pub
            self.harness.drain()

    def advance(self, seconds: float) -> float:
        """Advance simulated time by exactly ``seconds``: the model steps (never past the new
        time), and after each publication every callback that became ready runs. Returns the
        simulated time, s."""
        if (
            isinstance(seconds, bool)
            or not isinstance(seconds, (int, float))
            or not math.isfinite(seconds)
            or seconds < 0
        ):
            raise HarnessError(f"advance(seconds = {seconds!r}): must be a finite number >= 0 (simulated s)")
        for rec in self._recorders:  # topics that appeared since: recorded from the first step on
            rec.discover()
        t = self.node.advance(float(seconds), self._observe)
        self.harness.drain()
        return t

    def _run_until(self, predicate, timeout) -> bool:
        end = self.time + timeout
        self.harness.drain()  # what is already there (a latched message) costs no simulated time
        while not predicate():
            left = end - self.time
            if left <= 1e-9:
                return bool(predicate())
            self.advance(min(self.poll, left))
        return True

    def _stop(self) -> None:
        self.harness.remove(self.node)


class ProcessRoverSim(RoverSim):
    """The ``simulator`` executable in a child process, as ``ros2 run`` starts it."""

    mode = "process"

    def __init__(
        self,
        harness: RosHarness,
        terrain_name,
        vehicle_name,
        terrain,
        vehicle,
        params,
        log: Path,
        start_timeout: float = 60.0,
        stall_timeout: float = 30.0,
    ):
        from ..ros.sync import Participant
        from .process import NodeProcess, node_executable

        super().__init__(harness, terrain_name, vehicle_name, terrain, vehicle, params)
        self.stall_timeout = stall_timeout
        self._subscribe()  # before the child starts, so nothing it publishes is missed
        self.sync: Participant | None = None
        if params.get("sync"):
            # the test process takes part in the barrier with all of the harness's nodes
            self._target_ns: int | None = None  # the world may run to here (None: hold it)
            self._predicate: Callable[[], bool] | None = None
            self._held = False
            params["sync_participants"] = [self.probe.get_fully_qualified_name()]
            self.sync = Participant(
                self.probe,
                self._on_round,
                nodes=lambda: list(self.harness.nodes),
                timeout=float(params.get("sync_timeout", 10.0)),
            )
        args = ["--ros-args", "-r", f"__ns:={self.namespace}"]
        for k, v in params.items():
            args += ["-p", f"{k}:={ros_arg(v)}"]
        self.process = NodeProcess(node_executable("simulator"), args, log)
        self.log = self.process.log
        self.command = self.process.command
        self._tel_time = -math.inf
        if self.sync is not None:
            ready = lambda: self._held  # noqa: E731 - the first round is held for the test
        else:
            ready = lambda: self._odom is not None and self._tel is not None and self._clock > 0.0  # noqa: E731
        if (
            not self.harness.spin_until(lambda: ready() or not self.process.alive(), start_timeout)
            or not ready()
        ):
            report = self.process.exit_report()
            self.process.stop()
            self.harness.remove(self.probe)
            raise HarnessError(
                f"rover_sim (mode='process') on {terrain_name!r}: the simulator sent no odom, telemetry "
                f"and /clock within {start_timeout:g} s (wall clock) of starting "
                f"{' '.join(self.command)}; {report}"
            )

    def _on_telemetry(self, msg) -> None:
        try:
            rover = Telemetry.from_msg(msg).rover
        except ProtocolError:
            return  # not the simulator's telemetry
        super()._on_telemetry(msg)
        t = rover.time_s
        self._tel_time = max(self._tel_time, t)
        self._status = rover.status.value
        names = list(rover.events)
        if rover.status.failed:  # the run ended: the status is an event of that name
            names.append(rover.status.value)
        x, y = (self._track[-1].x, self._track[-1].y) if self._track else (math.nan, math.nan)
        for name in names:
            self._first_event.setdefault(name, (t, x, y))
        for k, m in (("roll", rover.max_roll_rad), ("pitch", rover.max_pitch_rad)):
            if m is not None and m > self._max[k][0]:
                self._max[k] = (m, t)

    def _on_round(self, t_ns: int):
        """A lockstep round (the harness's nodes have taken its messages): hold the world
        (answer later) once the wait's predicate holds or its end is reached."""
        from ..ros.sync import BUSY

        self._clock = max(self._clock, t_ns * 1e-9)
        if self._target_ns is None or t_ns >= self._target_ns or (self._predicate and self._predicate()):
            self._held = True
            return BUSY
        return self._target_ns

    @property
    def time(self) -> float:
        self.harness.drain()
        if self.sync is not None:
            return self.sync.now_s
        return self._clock

    def _run_until(self, predicate, timeout) -> bool:
        if self.sync is not None:
            return self._run_sync(predicate, timeout)
        end = self._clock + timeout
        last_clock, last_change = self._clock, time.monotonic()
        while True:
            self.harness.executor.spin_once(timeout_sec=0.01)
            if predicate():
                return True
            if self._clock >= end - 1e-9:
                return bool(predicate())
            if not self.process.alive():
                raise WaitTimeout(
                    f"the simulator process ended at t = {self._clock:.2f} s: {self.process.exit_report()}"
                )
            if self._clock > last_clock:
                last_clock, last_change = self._clock, time.monotonic()
            elif time.monotonic() - last_change > self.stall_timeout:
                raise WaitTimeout(
                    f"simulated time stalled at t = {self._clock:.2f} s: no /clock advance for "
                    f"{self.stall_timeout:g} s (wall clock); {self.process.exit_report()}"
                )

    def _run_sync(self, predicate, timeout) -> bool:
        """Lockstep: release the world up to ``timeout`` simulated seconds on, and spin until
        a round holds it again (the predicate held, or the time is up)."""
        from ..ros.barrier import ns_of

        if predicate():
            return True
        self._predicate, self._target_ns = predicate, ns_of(self.sync.now_s + timeout)
        self._held = False
        self.sync.finish(self._target_ns)
        rounds, last_change = self.sync.rounds, time.monotonic()
        try:
            while not self._held:
                self.harness.executor.spin_once(timeout_sec=0.05)
                if not self.process.alive():
                    raise WaitTimeout(
                        f"the simulator process ended at t = {self.sync.now_s:.2f} s: "
                        + self.process.exit_report()
                    )
                if self.sync.rounds != rounds:
                    rounds, last_change = self.sync.rounds, time.monotonic()
                elif time.monotonic() - last_change > self.stall_timeout:
                    raise WaitTimeout(
                        f"simulated time stalled at t = {self.sync.now_s:.2f} s: no lockstep round for "
                        f"{self.stall_timeout:g} s (wall clock); {self.process.exit_report()}"
                    )
        finally:
            self._predicate = None
        return bool(predicate())

    def advance(self, seconds: float) -> float:
        """Let ``seconds`` of simulated time pass (the test's nodes spin meanwhile); returns the
        simulated time, s. In lockstep exactly that much; otherwise the simulator runs on its
        own at real_time_factor and this waits until /clock has moved on that much."""
        if (
            isinstance(seconds, bool)
            or not isinstance(seconds, (int, float))
            or not math.isfinite(seconds)
            or seconds < 0
        ):
            raise HarnessError(f"advance(seconds = {seconds!r}): must be a finite number >= 0 (simulated s)")
        if seconds > 0:
            self._run_until(lambda: False, float(seconds))
        return self.time

    def _settle_attitude(self) -> None:
        """Wait for a telemetry message stamped at or after now (its extremes cover every model
        step up to it)."""
        now = self.time
        period = 1.0 / float(self.params.get("telemetry_rate", 5.0))
        self.wait_until(
            lambda: self._tel_time >= now,
            4.0 * period + 1.0,
            f"telemetry stamped at or after t = {now:.2f} s",
            lambda: f"the last telemetry is from t = {self._tel_time:.2f} s",
        )

    def _stop(self) -> None:
        if self.sync is not None:
            self.sync.leave()
        self.process.stop()


def start_rover_sim(
    harness: RosHarness,
    terrain: str | Path = "hill_ahead",
    vehicle: str | Path = "rocky3",
    *,
    mode: str = "in_process",
    start: Sequence[float] | None = None,
    soil: str | None = None,
    terrain_height: float | None = None,
    real_time_factor: float | None = None,
    sync: bool = True,
    params: dict[str, Any] | None = None,
    log_dir: str | Path | None = None,
    start_timeout: float = 60.0,
) -> RoverSim:
    """Start the simulator in ``harness``'s namespace.

    ``terrain``: a preset name (flat, hill_ahead, terrain_I...) or a terrain YAML / height-map
    file; ``vehicle``: a preset name (rocky3...) or a vehicle YAML; ``start``: (x, y) or
    (x, y, yaw) of base_link in m / rad (default: the terrain's start); ``soil``: rock or sand
    instead of the terrain's; ``terrain_height``: the main feature's height, m;
    ``real_time_factor``: mode 'process' only (default 0, as fast as the barrier allows, in
    lockstep; 5 with ``sync=False``, where the simulator runs on wall time and a test process's
    commands must reach it within its 0.5 s simulated watchdog); ``sync``: mode 'process' only,
    lockstep (default: the test holds simulated time, the run repeats exactly); ``params``: further
    simulator parameters (time_step, publish_rate, telemetry_rate, command_timeout, max_speed,
    max_yaw_rate, ...). Bad values fail here with HarnessError naming the argument and what is
    allowed. ``log_dir``: where a process's output goes (default: the working directory).
    """
    from ..nodes.simulator import PARAMS

    if mode not in MODES:
        raise HarnessError(f"rover_sim mode = {mode!r}: allowed {', '.join(MODES)}")
    terrain_map, vehicle_params = load_models(terrain, vehicle, terrain_height, soil)
    node_params = simulator_params(
        terrain,
        vehicle,
        terrain_map,
        PARAMS,
        start=start,
        soil=soil,
        terrain_height=terrain_height,
        params=params,
    )
    if mode == "in_process":
        check_in_process(real_time_factor, sync)
        return InProcessRoverSim(
            harness, str(terrain), str(vehicle), terrain_map, vehicle_params, node_params
        )
    node_params = process_params(node_params, sync, real_time_factor, PARAMS)
    log = Path(log_dir or ".") / f"simulator_{harness.namespace}.log"
    return ProcessRoverSim(
        harness,
        str(terrain),
        str(vehicle),
        terrain_map,
        vehicle_params,
        node_params,
        log,
        start_timeout=start_timeout,
    )
