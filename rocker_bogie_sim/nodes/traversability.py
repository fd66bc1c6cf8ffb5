"""traversability node: look-ahead simulations of candidate paths (model/lookahead.py).

Subscribes ``odom`` (the start of every look-ahead), ``terrain`` (the simulator's latched
PointCloud2; the look-ahead sees it cropped to the candidates plus ``margin``) and
``traversability/candidates`` (geometry_msgs/PoseArray: the points wheel one is to be driven
at). For each request it runs all candidates at once with the batched model and publishes
``traversability/verdicts`` (diagnostic_msgs/DiagnosticArray, one status per candidate in
request order, with the request's header), ``traversability/costmap`` (nav_msgs/OccupancyGrid,
latched: -1 unknown, 0 free .. 100 lethal) and ``traversability/paths`` (MarkerArray: the
simulated tracks, green through, red not). With ``fan_period`` > 0 it also evaluates a fan of
its own rays around the rover's heading that often (simulated s), keeping the costmap fresh.

The look-ahead runs in a worker thread (the compiled model releases the GIL), so the node keeps
taking odometry and answering its services while it evaluates; requests are answered in turn,
the newest replacing one not yet started, each from the rover's pose at its start. Every
verdict carries that start (``start_x_m``, ``start_y_m``, ``start_time_s``, simulated) and its
``age_s`` when published, so a planner that keeps driving knows how old its answer is.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PoseArray
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import RockerBogieError
from ..model.kinematics import configuration_from_pose
from ..model.lookahead import LookaheadParams, cost_grid, evaluate_candidates
from ..model.params import ControllerParams, load_vehicle, parse_faults
from ..model.planner import aim_point
from ..model.simulator import compile_model
from ..ros import conversions as cv, qos
from ..ros.params import Param, declare_all, values
from ..ros.protocol import RoverTelemetry, VerdictRow, verdicts_msg
from ..ros.runner import run_node

__all__ = ["TraversabilityNode", "main", "PARAMS"]

PARAMS = {
    "vehicle": Param("rocky3", "vehicle preset or YAML file", read_only=True),
    "time_step": Param(
        0.2,
        "base model time step of the look-ahead, s (four times the simulator's; with refine_step "
        "its verdicts agreed with 0.05 s steps on 97 % of 1,024 candidates, benchmarks/lookahead.py)",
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
        0.1,
        "hinge and roll moment tolerance of the look-ahead rovers' settle, N m (the thesis's "
        "0.1 of Sec. 4.3; the simulator's is 0.01)",
        (0.001, 1.0),
    ),
    "allow_stop_hit": Param(True, "a mechanical stop hit is acceptable"),
    "allow_side_lift": Param(False, "one side's wheels all off the ground is acceptable"),
    "allow_interference": Param(False, "the body or a link touching the terrain is acceptable"),
    "costmap_resolution": Param(0.1, "cell size of the cost map, m", (0.01, 5.0)),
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
    if p["faults"] != "follow":
        parse_faults(p["faults"], "traversability parameter faults")


def lookahead_params(p: dict) -> LookaheadParams:
    return LookaheadParams.from_mapping({k: p[k] for k in LIMIT_KEYS}, source="traversability parameters")


class TraversabilityNode(Node):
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
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="lookahead")
        self.job: tuple[Future, dict] | None = None
        self.pub_verdicts = self.create_publisher(DiagnosticArray, "traversability/verdicts", qos.COMMAND)
        self.pub_cost = self.create_publisher(OccupancyGrid, "traversability/costmap", qos.LATCHED)
        self.pub_paths = self.create_publisher(MarkerArray, "traversability/paths", qos.LATCHED)
        self.create_subscription(Odometry, "odom", self.on_odom, qos.STATE_SUB)
        self.create_subscription(PointCloud2, "terrain", self.on_terrain, qos.LATCHED)
        self.create_subscription(PoseArray, "traversability/candidates", self.on_candidates, qos.COMMAND)
        self.create_subscription(DiagnosticArray, "telemetry", self.on_telemetry, qos.STATE_SUB)
        self.timer = self.create_timer(0.02, self.step_once)

    def on_telemetry(self, msg: DiagnosticArray) -> None:
        """The drive faults the simulator reports (its rover status's ``faults`` value)."""
        for st in msg.status:
            if st.name != "rover":
                continue
            try:
                text = RoverTelemetry.from_status(st).faults
                if text is None:
                    return
                faults = parse_faults(text, "telemetry faults")
            except RockerBogieError as exc:
                self.get_logger().warning(f"telemetry faults ignored: {exc}", throttle_duration_sec=5.0)
                return
            if faults != self.reported_faults:
                self.get_logger().info(f"look-ahead drive faults follow the simulator: {text or 'none'}")
            self.reported_faults = faults
            return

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

    def on_candidates(self, msg: PoseArray) -> None:
        pts, _ = cv.candidates_from(msg)
        if not 1 <= len(pts) <= MAX_CANDIDATES or not np.all(np.isfinite(pts)):
            self.get_logger().warning(
                f"candidates rejected: {len(pts)} points; need 1 to {MAX_CANDIDATES} finite points",
                throttle_duration_sec=1.0,
            )
            return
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
        return self.get_clock().now().nanoseconds * 1e-9

    def step_once(self) -> None:
        """Publish a finished look-ahead; start the next: the pending request, or the own fan
        when it is due."""
        if self.job is not None:
            future, job = self.job
            if not future.done():
                return
            self.job = None
            self.finish(job, future)
        if self.terrain is None or self.odom is None:
            return
        if self.pending is not None:
            msg, self.pending = self.pending, None
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec, len(msg.poses))
            if self.answered is not None and self.answered[0] == key:
                self.pub_verdicts.publish(self.answered[1])  # a repeated request: the same answer
                return
            pts, headings = cv.candidates_from(msg)
            self.start(pts, headings, msg.header, key)
            return
        period = self.get_parameter("fan_period").value
        now = self.now_s()
        if period > 0 and now - self.last_fan >= period:
            self.last_fan = now
            start, _ = self.start_pose()
            n = self.get_parameter("fan_rays").value
            view = math.radians(self.get_parameter("fan_view_deg").value)
            hd = start[2] + (np.linspace(-0.5, 0.5, n) * view if n > 1 else np.zeros(1))
            R = self.get_parameter("fan_horizon").value
            pts = start[:2] + R * np.stack([np.cos(hd), np.sin(hd)], -1)
            aims = aim_point(start[:2], pts, self.vehicle.track)
            self.start(aims, hd, cv.header(now), None)

    def start(self, pts: np.ndarray, headings: np.ndarray, header, key) -> None:
        """Run a look-ahead of the candidates ``pts`` from the rover's current pose in the worker."""
        start, start_time = self.start_pose()
        job = {
            "pts": pts,
            "headings": headings,
            "header": header,
            "key": key,
            "start": start,
            "start_time": start_time,
            "wall0": time.monotonic(),
        }
        args = (self.rover(), self.terrain, start, pts, self.limits(), self.ctrl, self.threads)
        self.job = (self.worker.submit(evaluate_candidates, *args), job)

    def finish(self, job: dict, future: Future) -> None:
        try:
            result = future.result()
        except RockerBogieError as exc:
            self.get_logger().error(f"look-ahead refused: {exc}")
            return
        wall = time.monotonic() - job["wall0"]
        self.evaluations += 1
        ok = sum(v.ok for v in result.verdicts)
        age = self.now_s() - job["start_time"]
        self.get_logger().info(
            f"look-ahead {self.evaluations}: {ok} of {len(result.verdicts)} candidates pass "
            f"({result.rover_steps} rover-steps in {wall:.2f} s, {age:.1f} s simulated since "
            "its start)"
        )
        rows = [
            VerdictRow.from_verdict(
                v,
                job["headings"][k],
                job["pts"][k],
                start=job["start"],
                start_time=job["start_time"],
                age=age,
                wall=wall,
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

    def destroy_node(self):
        self.worker.shutdown(wait=True, cancel_futures=True)
        return super().destroy_node()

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


def main(args=None) -> int:
    return run_node(TraversabilityNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
