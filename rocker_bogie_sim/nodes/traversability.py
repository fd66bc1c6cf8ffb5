"""traversability node: look-ahead simulations of candidate paths (model/lookahead.py).

Subscribes ``traversability/request`` (diagnostic_msgs/DiagnosticArray,
``ros.protocol.LookaheadRequest``: the rover's state to start from and the points wheel one
is to be driven at), ``terrain`` (the simulator's latched PointCloud2; the look-ahead sees it
cropped to the candidates plus ``margin``) and ``faults`` (the simulator's latched drive
faults, which the look-ahead rovers follow). The older ``traversability/candidates``
(geometry_msgs/PoseArray, the points alone) is judged from the rover's last ``ground_truth/odom``, which
the node subscribes to when such a request first comes (or with ``fan_period`` set). For
each request it runs its candidates with the batched model (all at once, or as the
request's ``wave`` says: a few at a time in its order until a group holds a safe one, the
rest answered ``not_evaluated``) and publishes
``traversability/verdicts`` (diagnostic_msgs/DiagnosticArray, one status per candidate in
request order, with the request's header), ``traversability/costmap`` (nav_msgs/OccupancyGrid,
latched: -1 unknown, 0 free .. 100 lethal) and ``traversability/paths`` (MarkerArray: the
simulated tracks, green through, red not). With ``fan_period`` > 0 it also evaluates a fan of
its own rays around the rover's heading that often (simulated s), keeping the costmap fresh.

The look-ahead runs in a worker thread (the compiled model releases the GIL), so the node keeps
taking odometry and answering its services while it evaluates; requests are answered in turn,
the newest replacing one not yet started, each from the rover's pose at its start, or, when
the request carries them, from the rover's own model state (moving as it is) and after its
lead (it drives on along the ray it is on to the re-plan point; every candidate starts from
there), at the request's speed goal; an ok verdict then carries its predicted ``track``. Every
verdict carries that start (``start_x_m``, ``start_y_m``, ``start_time_s``, simulated) and its
``age_s`` when published, so a planner that keeps driving knows how old its answer is.

The rover's onboard computer is modelled in simulated time (``flight_computer``,
``model.lookahead.ComputeLatency``): an answer to a request whose look-ahead started at
simulated time t goes out at t + latency (fixed + per rover-step), never earlier. In lockstep
(the simulator's ``sync``, ros/sync.py) the node is a participant: a request is evaluated in
the round it arrives in (the world waits for it), and its answer is published in the round at
t + latency. The wall time an evaluation took goes to /diagnostics.

``terrain_source``: ``auto`` (default) judges a request on the part of the planner's
elevation map it carries (``terrain_source:=sensed`` on the planner), else on ``terrain``;
``truth`` always on ``terrain``; ``sensed`` only on a carried map (a request without one is
answered ``unknown_terrain`` for every candidate). On a sensed map every verdict says how much
of its footprint was unseen or seen poorly (``unknown_fraction``, ``uncertain_fraction``), and
the request says what an unseen node means (``unknown_cells``: avoid or extrapolate).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseArray
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import ParameterError, RockerBogieError
from ..model.kinematics import configuration_from_pose
from ..model.lookahead import (
    FLIGHT_COMPUTERS,
    NOT_EVALUATED,
    ComputeLatency,
    Lead,
    LookaheadParams,
    LookaheadResult,
    Verdict,
    cost_grid,
    evaluate_candidates,
)
from ..model.params import ControllerParams, load_vehicle, parse_faults
from ..model.planner import aim_point
from ..model.simulator import compile_model, state_from_bytes
from ..ros import conversions as cv, qos, topics as T
from ..ros.barrier import ns_of, seconds_of
from ..ros.params import Param, declare_all, values
from ..ros.protocol import LookaheadRequest, ProtocolError, VerdictRow, verdicts_msg
from ..ros.runner import LeanNode, run_node
from ..ros.sync import Participant

__all__ = ["TraversabilityNode", "main", "PARAMS"]

PARAMS = {
    "vehicle": Param("rocky3", "vehicle preset or YAML file", read_only=True),
    "time_step": Param(
        0.05,
        "base model time step of the look-ahead, s (the simulator's, so a verdict is the drive the "
        "rover will make; 0.2 with refine_step is about four times faster and agreed with 0.05 s "
        "steps on 97 % of 1,024 candidates, benchmarks/lookahead.py)",
        (0.001, 1.0),
        read_only=True,
    ),
    "faults": Param(
        "follow",
        "faults of the look-ahead rovers: 'follow' (those the simulator reports in telemetry), "
        "'' (the vehicle file's) or a list as the simulator's faults parameter",
    ),
    "traction_law": Param(
        "optimal",
        "traction law of the look-ahead rovers: optimal or thesis (as the simulator's)",
        read_only=True,
    ),
    "threads": Param(
        0,
        "threads of a look-ahead batch (0: $ROCKER_BOGIE_THREADS, else every core; the simulator "
        "beside it needs a small part of one)",
        (0, 64),
        read_only=True,
    ),
    "max_time": Param(90.0, "simulated time limit per candidate, s", (1.0, 3600.0)),
    "arrive_radius": Param(0.3, "wheel one this close to the candidate point: got there, m", (0.01, 5.0)),
    "margin": Param(1.0, "terrain seen beyond the farthest candidate, m", (0.0, 20.0)),
    "terrain_source": Param(
        "auto",
        "what the look-ahead judges on: auto (the sensed map a request carries, else the terrain), "
        "truth (the terrain) or sensed (only a carried map)",
        read_only=True,
    ),
    "max_roll": Param(0.5, "largest body roll allowed, rad", (0.0, 1.6)),
    "max_pitch": Param(0.6, "largest body pitch allowed, rad", (0.0, 1.6)),
    "max_slip": Param(0.25, "largest lateral slip of the centre of gravity over a run, m", (0.0, 100.0)),
    "speed": Param(0.05, "forward-speed goal of the look-ahead, m/s", (0.0, 5.0)),
    "rest_stall_time": Param(
        1.0,
        "at rest with the traction at its limit this long: stalled, s (0 = only the "
        "controller's stall_time without progress)",
        (0.0, 3600.0),
    ),
    "refine_step": Param(
        0.05,
        "a look-ahead step that changed the run abruptly is retaken in steps of at most this, s (0 = off)",
        (0.0, 10.0),
    ),
    "refine_force": Param(
        1.0,
        "abrupt: a wheel's contact force changed by this times the mean wheel load m_t g / 6",
        (0.0, 100.0),
    ),
    "stall_rests": Param(
        2,
        "stopped by the traction limit this many times without progress: stalled (0 = off)",
        (0, 1000000),
    ),
    "joint_tolerance": Param(
        0.01,
        "hinge and roll moment tolerance of the look-ahead rovers' settle, N m (the simulator's; "
        "the thesis's 0.1 of Sec. 4.3 is faster)",
        (0.001, 1.0),
    ),
    "allow_stop_hit": Param(True, "a mechanical stop hit is acceptable"),
    "allow_side_lift": Param(False, "one side's wheels all off the ground is acceptable"),
    "allow_interference": Param(False, "the body or a link touching the terrain is acceptable"),
    "costmap_resolution": Param(0.1, "cell size of the cost map, m", (0.01, 5.0)),
    "flight_computer": Param(
        "instant",
        "the onboard computer whose latency answers take (simulated time): "
        + ", ".join(FLIGHT_COMPUTERS)
        + " or custom (latency_fixed + latency_per_rover_step)",
    ),
    "latency_fixed": Param(
        0.0, "with flight_computer custom: the fixed part of an answer's latency, simulated s", (0.0, 3600.0)
    ),
    "latency_per_rover_step": Param(
        0.0,
        "with flight_computer custom: an answer's latency per rover-step evaluated, simulated s",
        (0.0, 10.0),
    ),
    "fan_period": Param(
        0.0, "evaluate a fan of own rays this often, simulated s (0 = only on request)", (0.0, 3600.0)
    ),
    "fan_view_deg": Param(90.0, "the fan's view angle, deg", (0.0, 360.0)),
    "fan_rays": Param(7, "rays in the fan", (1, 181)),
    "fan_horizon": Param(2.0, "the fan's ray length, m", (0.2, 50.0)),
}


#: The most candidates one request may hold (a 360 deg scan in 1 deg steps); more are refused.
MAX_CANDIDATES = 361

#: The parameters that make the model's LookaheadParams (validated by it).
LIMIT_KEYS = (
    "max_time",
    "arrive_radius",
    "margin",
    "max_roll",
    "max_pitch",
    "max_slip",
    "speed",
    "rest_stall_time",
    "stall_rests",
    "refine_step",
    "refine_force",
    "joint_tolerance",
    "allow_stop_hit",
    "allow_side_lift",
    "allow_interference",
)


def _check(p: dict) -> None:
    lookahead_params(p)
    compute_latency(p)
    if p["faults"] != "follow":
        parse_faults(p["faults"], "traversability parameter faults")
    if p["terrain_source"] not in ("auto", "truth", "sensed"):
        raise ParameterError("terrain_source", p["terrain_source"], "one of auto, truth, sensed")


def compute_latency(p: dict) -> ComputeLatency:
    """The onboard computer's latency model from the node's parameters."""
    name = p["flight_computer"]
    if name == "custom":
        return ComputeLatency(p["latency_fixed"], p["latency_per_rover_step"])
    if name not in FLIGHT_COMPUTERS:
        raise ValueError(f"flight_computer = {name!r}: allowed {', '.join(FLIGHT_COMPUTERS)} or custom")
    return FLIGHT_COMPUTERS[name]


def lookahead_params(p: dict) -> LookaheadParams:
    return LookaheadParams.from_mapping({k: p[k] for k in LIMIT_KEYS}, source="traversability parameters")


class TraversabilityNode(LeanNode):
    def __init__(self, **kw):
        super().__init__("traversability", **kw)
        declare_all(self, PARAMS, check=_check)
        p = values(self, PARAMS)
        self.vehicle = load_vehicle(p["vehicle"])
        self.reported_faults: tuple | None = None  # the simulator's, from telemetry
        self.ctrl = ControllerParams(dt=p["time_step"], traction_law=p["traction_law"])
        self.threads = p["threads"] or None
        compile_model(self.get_logger())
        self.terrain = None
        self.odom: Odometry | None = None
        self.pending: PoseArray | None = None
        self.last_fan = -math.inf
        self.evaluations = 0
        self.answered = None  # (request key, verdicts message) of the last request answered
        self.held: list[dict] = []  # answers waiting for their time (the onboard computer's latency)
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="lookahead")
        self.job: tuple[Future, dict] | None = None
        self.pub_verdicts = self.create_publisher(DiagnosticArray, T.VERDICTS, qos.COMMAND)
        self.pub_cost = self.create_publisher(OccupancyGrid, T.COSTMAP, qos.LATCHED)
        self.pub_paths = self.create_publisher(MarkerArray, T.PATHS, qos.LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, T.DIAGNOSTICS, qos.STATE_PUB)
        self.create_subscription(PointCloud2, T.TERRAIN, self.on_terrain, qos.LATCHED)
        self.create_subscription(DiagnosticArray, T.REQUEST, self.on_request, qos.COMMAND)
        self.create_subscription(PoseArray, T.CANDIDATES, self.on_candidates, qos.COMMAND)
        self.create_subscription(String, T.FAULTS, self.on_faults, qos.LATCHED)
        self.odom_sub = None  # made when the rover's pose is needed (older requests, the fan)
        if p["fan_period"] > 0:
            self.subscribe_odom()
        self.sync = Participant(
            self,
            self.on_tick,
            wake=(T.REQUEST, T.CANDIDATES),
            join_when=self.can_join,
        )
        self.timer = self.create_timer(0.02, self.on_timer)

    # -- lockstep ----------------------------------------------------------------------------
    def can_join(self) -> bool:
        """Join the barrier once the terrain is here and the answers reach a reader (or nobody
        asks: no planner's requests have a publisher yet)."""
        return self.terrain is not None and (
            self.pub_verdicts.get_subscription_count() > 0
            or self.count_publishers(T.REQUEST) + self.count_publishers(T.CANDIDATES) == 0
        )

    def subscribe_odom(self) -> None:
        if self.odom_sub is None:
            self.odom_sub = self.create_subscription(Odometry, T.TRUTH, self.on_odom, qos.STATE_READ)

    def on_tick(self, t_ns: int) -> int | None:
        """A lockstep round at simulated time t: answers due by now go out; a request that
        arrived is evaluated now (the world waits), its answer held for its latency; the own
        fan when due. Asks again when the next held answer or fan falls due."""
        self.publish_due(seconds_of(t_ns))
        if self.terrain is not None:
            work = self.next_work(seconds_of(t_ns))
            if work is not None:
                with self.sync.working():  # heartbeats while the look-ahead runs
                    result = work[1]()
                self.answer(work[0], result)
                self.publish_due(seconds_of(t_ns))
        wake = [ns_of(a["at"]) for a in self.held]
        period = self.get_parameter("fan_period").value
        if period > 0:
            wake.append(ns_of(self.last_fan + period) if self.odom is not None else t_ns + ns_of(0.05))
        if self.pending is not None:  # an older request waits for the rover's pose on odom
            wake.append(t_ns + ns_of(0.05))
        return max(t_ns, min(wake)) if wake else None

    def on_timer(self) -> None:
        if not self.sync.on:  # in lockstep the rounds do the work
            self.step_once()

    def destroy_node(self):
        self.sync.leave()
        self.worker.shutdown(wait=True, cancel_futures=True)
        return super().destroy_node()

    def on_faults(self, msg: String) -> None:
        """The drive faults the simulator has (its latched ``faults``)."""
        try:
            faults = parse_faults(msg.data, "the simulator's faults")
        except RockerBogieError as exc:
            self.get_logger().warning(f"faults ignored: {exc}", throttle_duration_sec=5.0)
            return
        if faults != self.reported_faults:
            self.get_logger().info(f"look-ahead drive faults follow the simulator: {msg.data or 'none'}")
        self.reported_faults = faults

    def rover(self):
        """The vehicle the look-ahead runs: with the faults ``faults`` names (``follow``: the
        simulator's as last reported, the vehicle file's before the first report)."""
        spec = self.get_parameter("faults").value
        if spec == "follow":
            return (
                self.vehicle
                if self.reported_faults is None
                else self.vehicle.replace(faults=self.reported_faults)
            )
        return self.vehicle.replace(faults=spec) if spec else self.vehicle

    def limits(self) -> LookaheadParams:
        return lookahead_params(values(self, PARAMS))

    def on_odom(self, msg: Odometry) -> None:
        if not cv.odometry_is_finite(msg):
            self.get_logger().warning(
                "odom rejected: pose not finite or orientation not a unit quaternion",
                throttle_duration_sec=1.0,
            )
            return
        self.odom = msg

    def on_terrain(self, msg: PointCloud2) -> None:
        try:
            self.terrain = cv.cloud_to_terrain(msg)
        except RockerBogieError as exc:
            self.get_logger().error(f"terrain rejected: {exc}")

    def on_request(self, msg: DiagnosticArray) -> None:
        try:
            req = LookaheadRequest.from_msg(msg, MAX_CANDIDATES)
        except ProtocolError as exc:
            self.get_logger().warning(f"request rejected: {exc}", throttle_duration_sec=1.0)
            return
        self.pending = req  # the newest request replaces an older one not yet run

    def on_candidates(self, msg: PoseArray) -> None:
        """An older request (the points only): judged from the rover's pose on odom."""
        pts, _ = cv.candidates_from(msg)
        if not 1 <= len(pts) <= MAX_CANDIDATES or not np.all(np.isfinite(pts)):
            self.get_logger().warning(
                f"candidates rejected: {len(pts)} points; need 1 to {MAX_CANDIDATES} finite points",
                throttle_duration_sec=1.0,
            )
            return
        self.subscribe_odom()
        self.pending = msg  # the newest request replaces an older one not yet run

    def start_pose(self) -> tuple[np.ndarray, float]:
        """The rover's (x, y, yaw) (m, rad) from the last odometry, and its stamp (simulated s)."""
        pose = self.odom.pose.pose
        cfg = configuration_from_pose(
            [pose.position.x, pose.position.y, pose.position.z],
            [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w],
        )
        return np.array([pose.position.x, pose.position.y, float(cfg.yaw)]), cv.from_stamp(
            self.odom.header.stamp
        )

    def now_s(self) -> float:
        """Simulated time, s: the lockstep round's, else the node's clock (/clock)."""
        if self.sync.on:
            return self.sync.now_s
        return self.get_clock().now().nanoseconds * 1e-9

    def step_once(self) -> None:
        """Off lockstep: publish the answers whose time has come; when a look-ahead has
        finished, hold its answer for its latency; start the next (the pending request, or
        the own fan when it is due) in the worker."""
        self.publish_due(self.now_s())
        if self.job is not None:
            future, job = self.job
            if not future.done():
                return
            self.job = None
            try:
                result = future.result()
            except RockerBogieError as exc:
                self.get_logger().error(f"look-ahead refused: {exc}")
                return
            self.answer(job, result)
            self.publish_due(self.now_s())
        if self.terrain is None:
            return
        work = self.next_work(self.now_s())
        if work is not None:
            self.job = (self.worker.submit(work[1]), work[0])

    def next_work(self, now: float) -> tuple[dict, tuple] | None:
        """The next look-ahead to run, (job, evaluate_candidates arguments): the pending
        request (a repeat of one answered is answered again at once; of one still held,
        dropped), or the own fan when it is due; None when there is none."""
        if self.pending is not None:
            msg = self.pending
            if isinstance(msg, LookaheadRequest):
                key, header = msg.key, msg.header()
                pts, headings = np.array(msg.targets, float), np.array(msg.headings, float)
                start, start_time = np.array(msg.start, float), msg.stamp_ns * 1e-9
                extra = self.request_extras(msg)
            elif self.odom is None:
                return None  # an older request: it waits for the rover's pose
            else:
                key, header = (msg.header.stamp.sec, msg.header.stamp.nanosec, len(msg.poses)), msg.header
                pts, headings = cv.candidates_from(msg)
                start, start_time = self.start_pose()
                extra = {}
            self.pending = None
            if any(a["key"] == key for a in self.held):
                return None  # a repeat of a request whose answer waits for its time
            if self.answered is not None and self.answered[0] == key:
                self.pub_verdicts.publish(self.answered[1])  # a repeated request: the same answer
                return None
            return self.job_for(pts, headings, header, key, start, start_time, **extra)
        period = self.get_parameter("fan_period").value
        if period > 0 and self.odom is not None and now - self.last_fan >= period:
            self.last_fan = now
            start, _ = self.start_pose()
            n = self.get_parameter("fan_rays").value
            view = math.radians(self.get_parameter("fan_view_deg").value)
            hd = start[2] + (np.linspace(-0.5, 0.5, n) * view if n > 1 else np.zeros(1))
            R = self.get_parameter("fan_horizon").value
            pts = start[:2] + R * np.stack([np.cos(hd), np.sin(hd)], -1)
            aims = aim_point(start[:2], pts, self.vehicle.track)
            return self.job_for(aims, hd, cv.header(now), None, *self.start_pose())
        return None

    def request_extras(self, msg: LookaheadRequest) -> dict:
        """What a request adds to the look-ahead: the speed goal, the lead (the ray the rover
        is on, to the re-plan point) and the rover's model state to start from. A state of
        another layout (another version of the model) is left out with a warning: the
        look-ahead then starts from rest at the pose."""
        extra: dict = {
            "speed_goal": msg.speed_goal,
            "arrive_radius": msg.arrive_radius,
            "wave": msg.wave,
            "order": msg.order,
        }
        source = self.get_parameter("terrain_source").value
        if msg.sensed is not None and source != "truth":
            extra["sensed"] = (msg.sensed, msg.unknown_cells)
        elif source == "sensed":
            extra["sensed"] = (None, msg.unknown_cells)
        if msg.lead is not None:
            a_x, a_y, p_x, p_y, r, period, phase = msg.lead
            try:
                extra["lead"] = Lead((a_x, a_y), (p_x, p_y), r, period, phase)
            except RockerBogieError as exc:
                self.get_logger().warning(
                    f"traversability/request: lead not used ({exc})", throttle_duration_sec=5.0
                )
        if msg.model_state is not None:
            try:
                extra["initial"] = state_from_bytes(msg.model_state, msg.model_state_layout)
                extra["state_time"] = msg.model_state_time
            except RockerBogieError as exc:
                self.get_logger().warning(
                    f"traversability/request: model state not used ({exc}); judging from rest at the pose",
                    throttle_duration_sec=5.0,
                )
        return extra

    def job_for(
        self,
        pts,
        headings,
        header,
        key,
        start,
        start_time: float,
        speed_goal: float | None = None,
        arrive_radius: float | None = None,
        lead: Lead | None = None,
        initial: np.ndarray | None = None,
        state_time: float | None = None,
        sensed: tuple | None = None,
        wave: int = 0,
        order: tuple[int, ...] | None = None,
    ) -> tuple[dict, Callable[[], Any]]:
        """A look-ahead of the candidates ``pts`` from ``start`` (x, y, yaw: m, rad) at
        ``start_time`` (simulated s; its answer is due its latency later), driven at
        ``speed_goal`` (m/s; None: the node's ``speed``), each run ending with wheel one within
        ``arrive_radius`` (m; None: the node's) of its target, after ``lead``, from the model state
        ``initial`` of ``state_time`` (simulated s: where the predicted tracks' clocks start),
        on ``sensed`` (a request's sensed map patch and its unknown_cells; patch None: none came
        where one is required) instead of the terrain; ``wave`` at a time in ``order`` until a
        group holds a safe one (0: all at once; ``evaluate_candidates``)."""
        job = {
            "pts": pts,
            "headings": headings,
            "header": header,
            "key": key,
            "start": start,
            "start_time": start_time,
            "track_time": start_time if state_time is None else state_time,
            "wall0": time.monotonic(),  # wall: the evaluation's wall time, for /diagnostics only
            "sensed": sensed is not None,
        }
        limits = self.limits()
        if speed_goal is not None:
            limits = dataclasses.replace(limits, speed=float(speed_goal))
        if arrive_radius is not None and 0.01 <= arrive_radius <= 5.0:
            limits = dataclasses.replace(limits, arrive_radius=float(arrive_radius))
        terrain, extra = self.terrain, {}
        if sensed is not None:
            patch, unknown_cells = sensed
            if patch is None:
                return job, functools.partial(_unseen, pts)
            try:
                terrain = patch.terrain(self.terrain)
            except RockerBogieError as exc:
                self.get_logger().error(f"traversability/request: sensed map not used ({exc})")
                return job, functools.partial(_unseen, pts)
            extra = {"sensed": patch, "unknown_cells": unknown_cells}
        run = functools.partial(
            evaluate_candidates,
            self.rover(),
            terrain,
            start,
            pts,
            limits,
            self.ctrl,
            self.threads,
            lead=lead,
            initial=initial,
            wave=wave,
            order=order,
            **extra,
        )
        return job, run

    def answer(self, job: dict, result) -> None:
        """The verdicts, cost map and paths of a finished look-ahead, held until its start
        time plus the onboard computer's latency (``publish_due`` sends them)."""
        wall = time.monotonic() - job["wall0"]  # wall: reported on /diagnostics, decides nothing
        self.evaluations += 1
        latency = compute_latency(values(self, PARAMS)).of(result.rover_steps)
        ok = sum(v.ok for v in result.verdicts)
        left = sum(v.reason == NOT_EVALUATED for v in result.verdicts)
        judged = f", {left} not judged (wave)" if left else ""
        self.get_logger().info(
            f"look-ahead {self.evaluations}: {ok} of {len(result.verdicts)} candidates pass{judged} "
            f"({result.rover_steps} rover-steps in {wall:.2f} s; the answer takes {latency:.2f} s "
            "of simulated time)"
        )
        self.publish_wall_figures(wall, result.rover_steps)
        self.held.append(
            {
                "at": job["start_time"] + latency,
                "job": job,
                "result": result,
                "latency": latency,
                "key": job["key"],
            }
        )
        self.held.sort(key=lambda a: a["at"])

    def publish_due(self, now: float) -> None:
        """Publish every held answer whose time has come (simulated s), oldest first."""
        while self.held and self.held[0]["at"] <= now + 1e-9:
            a = self.held.pop(0)
            self.publish_answer(a["job"], a["result"], a["latency"], now)

    def publish_answer(self, job: dict, result, latency: float, now: float) -> None:
        age = now - job["start_time"]
        rows = [
            VerdictRow.from_verdict(
                v,
                job["headings"][k],
                job["pts"][k],
                start=job["start"],
                start_time=job["track_time"],
                age=age,
                latency=latency,
                sensed=job["sensed"],
            )
            for k, v in enumerate(result.verdicts)
        ]
        out = verdicts_msg(rows, job["header"])
        if job["key"] is not None:
            self.pub_verdicts.publish(out)
            self.answered = (job["key"], out)
        res = self.get_parameter("costmap_resolution").value
        grid, origin = cost_grid(result, res, 0.5 * self.vehicle.track)
        t = cv.from_stamp(job["header"].stamp)
        self.pub_cost.publish(cv.cost_to_grid(grid, origin, res, t))
        self.pub_paths.publish(self.path_markers(result, t))

    def publish_wall_figures(self, wall: float, rover_steps: int) -> None:
        """What an evaluation cost in wall time, on /diagnostics (kept out of the verdicts,
        which depend on simulated time alone)."""
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name=f"{self.get_fully_qualified_name()}: look-ahead",
            hardware_id="rocker_bogie_sim",
            message=f"evaluation {self.evaluations}",
        )
        st.values = [
            KeyValue(key="wall_s", value=f"{wall:.6g}"),
            KeyValue(key="rover_steps", value=str(int(rover_steps))),
            KeyValue(key="rover_steps_per_s", value=f"{rover_steps / max(wall, 1e-9):.6g}"),
        ]
        self.pub_diag.publish(DiagnosticArray(header=cv.header(self.now_s(), ""), status=[st]))

    def path_markers(self, result, t: float) -> MarkerArray:
        hdr = cv.header(t)
        out = [Marker(header=hdr, ns="lookahead", id=0, action=Marker.DELETEALL)]
        for k, v in enumerate(result.verdicts):
            if not v.path.size:
                continue
            m = Marker(header=hdr, ns="lookahead", id=k + 1, type=Marker.LINE_STRIP, action=Marker.ADD)
            m.pose.orientation.w = 1.0
            m.scale.x = 0.015
            m.color = ColorRGBA(r=0.1, g=0.8, b=0.1, a=1.0) if v.ok else ColorRGBA(r=0.9, g=0.1, b=0.1, a=1.0)
            z = self.terrain.height(v.path[:, 0], v.path[:, 1])
            step = max(1, len(v.path) // 200)
            m.points = [
                Point(x=float(x), y=float(y), z=float(zz) + 0.03)
                for (x, y), zz in zip(v.path[::step], z[::step])
            ]
            out.append(m)
        return MarkerArray(markers=out)


def _unseen(pts) -> LookaheadResult:
    """The answer when a request must be judged on a sensed map and carries none: every
    candidate ``unknown_terrain``, with no run."""
    verdicts = [
        Verdict.unrun("unknown_terrain", p, unknown_fraction=1.0)
        for p in np.asarray(pts, float).reshape(-1, 2)
    ]
    return LookaheadResult(verdicts, (0.0, 0.0, 0.0, 0.0), 0, 0)


def main(args=None) -> int:
    return run_node(TraversabilityNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
