"""path_planner node: the horizon-slope scan of thesis Sec. 4.4 (model/planner.py) on topics.

Subscribes ``odom``, ``joint_states`` (to place wheel one), ``terrain`` (the simulator's
latched PointCloud2), ``goal_pose`` (geometry_msgs/PoseStamped, as RViz and Nav2 send it) and
``traversability/verdicts``. Publishes ``cmd_aim`` (std_msgs/Float64MultiArray [speed, x, y]:
wheel one's aim point, which the simulator's model steers at every model step by Eq.
2.5-2.6, as the look-ahead drives its rovers; ``steering:=angle``: ``cmd_steering`` [speed,
wheel one's angle] computed at the control rate instead), ``plan`` (nav_msgs/Path),
``planner/intermediate_point``
(geometry_msgs/PointStamped), ``planner/rays`` (visualization_msgs/MarkerArray),
``planner/status`` (std_msgs/String, latched) and ``traversability/request``
(diagnostic_msgs/DiagnosticArray, ``ros.protocol.LookaheadRequest``: the rover's state and the
candidate points).

The look-ahead runs while the rover drives: once the rover is within ``replan_distance`` +
``lookahead_lead`` of its intermediate point, the planner sends the scan's rays from where the
rover is, and keeps following its ray while the traversability node evaluates them; at the
re-plan (within ``replan_distance``, Sec. 4.4) it takes the best ray not judged unsafe from that
answer, without stopping (the scan then started at most ``replan_distance`` + ``lookahead_lead``
before the rover, where the thesis scans from the rover itself).
Only the first plan of a goal, or a re-plan with no fresh answer, holds the rover still and
waits (bounded by ``traversability_timeout``). With no safe ray it stops and says why on
``planner/status``.

In lockstep (the simulator's ``sync``, ros/sync.py) the planner is a participant: its control
steps run at the simulated times of its control rate, woken at once by a goal or an answer,
and every wait (the look-ahead's timeout, the request's repeats) is in simulated seconds.
With aim steering a control step that provably cannot change what the planner decides (no
distance it watches can reach its threshold by then at a bound on the rover's speed) is
skipped, and an unchanged command is repeated every ``command_refresh`` for the simulator's
watchdog only. Off lockstep those waits are wall seconds and the control steps follow its
timer on /clock, each sending its command.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from ..errors import RockerBogieError
from ..model.kinematics import configuration_from_pose, forward_kinematics
from ..model.params import load_vehicle
from ..model.planner import HorizonPlanner, PlannerParams
from ..model.steering import wheel_one_steering
from ..ros import conversions as cv, qos
from ..ros.params import Param, declare_all, values
from ..ros.protocol import LookaheadRequest, PlannerState, PlannerStatus, ProtocolError, VerdictRow
from ..ros.runner import LeanNode, run_node
from ..ros.sync import Participant, ns_of

__all__ = ["PathPlannerNode", "main", "PARAMS"]

#: Seconds (simulated in lockstep, else wall) between repeats of an unanswered look-ahead request.
RESEND_PERIOD = 2.0
#: Wall seconds a lockstep planner waits for a traversability node to appear before it joins
#: without one (a look-ahead request then waits for its answer like any other).
JOIN_GRACE = 5.0

PARAMS = {
    "vehicle": Param(
        "rocky3", "vehicle preset or YAML file (its width W for Eq. 4.45, wheel one's place)", read_only=True
    ),
    "view_angle_deg": Param(
        90.0, "camera view angle theta_a, deg (under 5: steer straight at the goal)", (0.0, 360.0)
    ),
    "horizon": Param(2.0, "camera horizon C_h, m", (0.2, 50.0)),
    "resolution": Param(0.1, "camera resolution C_r (ray sample spacing), m", (0.005, 5.0)),
    "central_tendency": Param(
        0.1, "central tendency factor C_t (added slope per rad off the direct line)", (0.0, 100.0)
    ),
    "replan_distance": Param(
        0.3, "re-plan when the centre of gravity is this close to the intermediate point, m", (0.0, 10.0)
    ),
    "home_distance": Param(
        0.5, "home wheel one on the goal when the centre of gravity is this close, m", (0.0, 10.0)
    ),
    "arrive_distance": Param(0.1, "arrived when wheel one is this close to the goal, m", (0.01, 5.0)),
    "replan_every": Param(
        0.0, "also re-plan after this much travel, m (0 = off; the thesis suggests 0.5)", (0.0, 50.0)
    ),
    "speed": Param(0.05, "forward-speed goal, m/s", (0.0, 5.0)),
    "approach_distance": Param(
        0.3, "slow down in proportion when wheel one is this close to the goal, m (0 = off)", (0.0, 10.0)
    ),
    "control_rate": Param(10.0, "steering updates per simulated second", (0.1, 1000.0), read_only=True),
    "use_traversability": Param(True, "ask the traversability node about the rays before taking one"),
    "lookahead_lead": Param(
        0.3,
        "ask for the next scan's verdicts this far before the re-plan point, m (0: stop "
        "and wait at each re-plan)",
        (0.0, 10.0),
    ),
    "traversability_timeout": Param(
        120.0,
        "seconds to wait for verdicts before stopping (simulated in lockstep, else wall)",
        (0.1, 3600.0),
    ),
    "steering": Param(
        "aim",
        "how wheel one is steered: aim (cmd_aim: the point, steered at by the simulator's model every "
        "model step, as the look-ahead drives) or angle (cmd_steering: the angle, at the control rate)",
        read_only=True,
    ),
    "command_refresh": Param(
        0.25,
        "in lockstep, an unchanged command is sent again this often, simulated s (keep it under the "
        "simulator's command_timeout)",
        (0.01, 3600.0),
    ),
    "verdict_match_tolerance": Param(
        0.02,
        "verdicts whose candidate points lie this close to the request's answer it "
        "even with another stamp (bag replays), m",
        (0.0, 1.0),
    ),
}


#: The parameters that make the model's PlannerParams (validated, and applied at run time, by it).
PLANNER_KEYS = (
    "view_angle_deg",
    "horizon",
    "resolution",
    "central_tendency",
    "replan_distance",
    "home_distance",
    "arrive_distance",
    "replan_every",
    "speed",
    "approach_distance",
)


def planner_params(p: dict) -> PlannerParams:
    return PlannerParams.from_mapping({k: p[k] for k in PLANNER_KEYS}, source="path_planner parameters")


@dataclass
class OpenRequest:
    """An open request to the traversability node: its stamp key, the scan it asks about, the
    message (repeated while unanswered), when it was last sent and when the planner gives up
    (``PathPlannerNode.clock_s`` times), and whether the rover holds still meanwhile."""

    key: tuple[int, int]
    scan: object
    msg: DiagnosticArray
    sent: float
    deadline: float
    blocking: bool


class PathPlannerNode(LeanNode):
    def __init__(self, **kw):
        super().__init__("path_planner", **kw)
        declare_all(self, PARAMS, check=planner_params)
        p = values(self, PARAMS)
        self.vehicle = load_vehicle(p["vehicle"])
        self.params = planner_params(p)
        self.add_post_set_parameters_callback(lambda _: self.apply_params())
        self.planner: HorizonPlanner | None = None
        self.odom: Odometry | None = None
        self.joints: JointState | None = None
        self.pending_goal = None
        self.request: OpenRequest | None = None
        self.answer = None  # (scan, safe, reasons) of the last answered look-ahead while driving
        self.status: PlannerStatus | None = None  # the last one published
        self.plans = 0
        self.recent_verdicts: list[DiagnosticArray] = []
        if p["steering"] not in ("aim", "angle"):
            raise ValueError(f"parameter 'steering' = {p['steering']!r}: allowed aim or angle")
        self.aim_steering = p["steering"] == "aim"
        self.pub_cmd = self.create_publisher(
            Float64MultiArray, "cmd_aim" if self.aim_steering else "cmd_steering", qos.COMMAND
        )
        self.last_command: tuple | None = None  # (values, simulated s sent) in lockstep
        self.last_aim: tuple[float, float] | None = None  # wheel one's last aim point, m
        self.pub_plan = self.create_publisher(Path, "plan", qos.LATCHED)
        self.pub_point = self.create_publisher(PointStamped, "planner/intermediate_point", qos.LATCHED)
        self.pub_rays = self.create_publisher(MarkerArray, "planner/rays", qos.LATCHED)
        self.pub_status = self.create_publisher(String, "planner/status", qos.LATCHED)
        self.pub_request = self.create_publisher(DiagnosticArray, "traversability/request", qos.COMMAND)
        self.create_subscription(Odometry, "odom", self.on_odom, qos.STATE_READ)
        self.create_subscription(JointState, "joint_states", self.on_joints, qos.STATE_READ)
        self.create_subscription(PointCloud2, "terrain", self.on_terrain, qos.LATCHED)
        self.create_subscription(PoseStamped, "goal_pose", self.on_goal, qos.COMMAND)
        self.create_subscription(DiagnosticArray, "traversability/verdicts", self.on_verdicts, qos.COMMAND)
        self.say(PlannerState.IDLE, "waiting for the terrain and a goal")
        self.control_ns = ns_of(1.0 / p["control_rate"])
        self.next_control_ns = 0
        self.created_wall = time.monotonic()
        self.sync = Participant(
            self, self.on_tick, wake=("goal_pose", "traversability/verdicts"), join_when=self.can_join
        )
        self.timer = self.create_timer(1.0 / p["control_rate"], self.on_timer)

    # -- lockstep ----------------------------------------------------------------------------
    def can_join(self) -> bool:
        """Join the barrier once the terrain is here, the simulator is up and the commands and
        requests reach their readers (a traversability node is waited for JOIN_GRACE s)."""
        if (
            self.planner is None
            or self.count_publishers("odom") == 0
            or self.pub_cmd.get_subscription_count() == 0
        ):
            return False
        if not self.get_parameter("use_traversability").value:
            return True
        lookahead = self.pub_request.get_subscription_count() > 0 and self.count_publishers(
            "traversability/verdicts"
        )
        return bool(lookahead) or time.monotonic() - self.created_wall > JOIN_GRACE

    def on_tick(self, t_ns: int) -> int | None:
        """A lockstep round at simulated time t: the control step when one is due; asks again
        at the next control time that could change a decision while a goal or a request is
        open (else only when woken)."""
        if self.next_control_ns <= t_ns:
            self.step_once()
            skip = self.quiet_steps()
            self.next_control_ns = (t_ns // self.control_ns + 1 + skip) * self.control_ns
            if self.last_command is not None:  # the watchdog's refresh
                due = ns_of(self.last_command[1] + self.get_parameter("command_refresh").value)
                self.next_control_ns = max(
                    min(self.next_control_ns, -(-due // self.control_ns) * self.control_ns),
                    (t_ns // self.control_ns + 1) * self.control_ns,
                )
        busy = (self.planner is not None and self.planner.goal is not None) or self.request is not None
        return self.next_control_ns if busy else None

    def quiet_steps(self) -> int:
        """How many of the next control steps cannot change what the planner decides: with aim
        steering and nothing waited for, the distances it watches (to the re-plan and request
        points, the home and approach radii, the re-plan interval) shrink at most at a bound on
        the rover's speed (three times the speed goal plus 0.02 m/s: wheel one swings ahead of
        the centre of gravity in a turn), so none reaches its threshold sooner than its margin
        over that speed. 0 while homing or approaching the goal (the speed goal changes)."""
        if not (self.aim_steering and self.planner is not None and self.planner.goal is not None):
            return 0
        if self.request is not None or self.odom is None or self.planner.point is None:
            return 0
        prm = self.planner.params
        cg, w1, _ = self._rover()
        goal = self.planner.goal
        to_point = float(np.hypot(*(cg - self.planner.point)))
        margins = [
            to_point - prm.replan_distance,
            float(np.hypot(*(cg - goal))) - prm.home_distance,
            float(np.hypot(*(w1 - goal))) - max(prm.arrive_distance, prm.approach_distance),
        ]
        lead = self.get_parameter("lookahead_lead").value
        if self.get_parameter("use_traversability").value and lead > 0 and self.answer is None:
            margins.append(to_point - prm.replan_distance - lead)
        if prm.replan_every > 0 and self.planner.plan_origin is not None:
            margins.append(prm.replan_every - float(np.hypot(*(cg - self.planner.plan_origin))))
        margin = min(margins)
        if margin <= 0:
            return 0
        bound = 3.0 * max(prm.speed, 0.0) + 0.02
        return max(0, int(margin / bound / (self.control_ns * 1e-9)) - 1)

    def on_timer(self) -> None:
        if not self.sync.on:  # in lockstep the rounds run the control steps
            self.step_once()

    def clock_s(self) -> float:
        """The clock the planner's waits run on: simulated time in lockstep, else the wall's, s."""
        return self.sync.now_s if self.sync.on else time.monotonic()

    def destroy_node(self):
        self.sync.leave()
        return super().destroy_node()

    def apply_params(self) -> None:
        """A parameter set at run time takes effect at the next control step."""
        self.params = planner_params(values(self, PARAMS))
        if self.planner is not None:
            self.planner.params = self.params

    # -- inputs ------------------------------------------------------------------------------
    @property
    def state(self) -> PlannerState:
        """What the planner is doing (the state of the last status published)."""
        return self.status.state if self.status is not None else PlannerState.IDLE

    def say(self, state: PlannerState, detail: str, error: bool = False) -> None:
        """Publish the planner's state and what it is about on ``planner/status`` (when it
        changed) and log it."""
        status = PlannerStatus(state, detail)
        if status != self.status:
            self.status = status
            self.pub_status.publish(status.to_msg())
            if error:  # rclpy ties a severity to each call site, so two calls
                self.get_logger().error(status.text)
            else:
                self.get_logger().info(status.text)

    def on_odom(self, msg: Odometry) -> None:
        if not cv.odometry_is_finite(msg):
            self.get_logger().warning(
                "odom rejected: pose not finite or orientation not a unit quaternion",
                throttle_duration_sec=1.0,
            )
            return
        self.odom = msg

    def on_joints(self, msg: JointState) -> None:
        if not all(map(math.isfinite, msg.position)) or len(msg.name) != len(msg.position):
            self.get_logger().warning(
                "joint_states rejected: positions not finite or not one per name", throttle_duration_sec=1.0
            )
            return
        self.joints = msg

    def on_terrain(self, msg: PointCloud2) -> None:
        try:
            terrain = cv.cloud_to_terrain(msg)
        except RockerBogieError as exc:
            if self.state is PlannerState.IDLE:
                self.say(PlannerState.IDLE, f"terrain rejected: {exc}", error=True)
            else:  # a goal is under way on the terrain it has: the status stays what it does
                self.get_logger().error(f"terrain rejected: {exc}")
            return
        self.planner = HorizonPlanner(terrain, self.params, self.vehicle.track)
        self.get_logger().info(
            f"terrain {terrain.shape[0]} x {terrain.shape[1]} nodes at {terrain.resolution:g} m"
        )
        if self.pending_goal is not None:
            goal, self.pending_goal = self.pending_goal, None
            self.set_goal(goal)

    def on_goal(self, msg: PoseStamped) -> None:
        if msg.header.frame_id not in ("", cv.MAP_FRAME, cv.ODOM_FRAME):
            self.say(
                PlannerState.REFUSED, f"frame '{msg.header.frame_id}' is not '{cv.MAP_FRAME}'", error=True
            )
            return
        goal = (msg.pose.position.x, msg.pose.position.y)
        if not all(map(math.isfinite, goal)):
            self.say(PlannerState.REFUSED, f"({goal[0]}, {goal[1]}) is not finite", error=True)
            return
        if self.planner is None:
            self.pending_goal = goal
            self.say(PlannerState.PLANNING, "goal held until the terrain arrives")
            return
        self.set_goal(goal)

    def set_goal(self, goal) -> None:
        try:
            self.planner.set_goal(goal)
        except RockerBogieError as exc:
            self.say(PlannerState.REFUSED, str(exc), error=True)
            return
        self.request = self.answer = None
        self.say(PlannerState.PLANNING, f"goal ({goal[0]:.3f}, {goal[1]:.3f}) accepted")

    def _answers(self, msg: DiagnosticArray) -> bool:
        """Whether ``msg`` answers the open request: the same stamp, or (a replayed bag, whose
        recorded stamps differ from this run's) the same candidate points within
        ``verdict_match_tolerance``."""
        key, scan = self.request.key, self.request.scan
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) == key:
            return True
        if len(msg.status) != len(scan.aim):
            return False
        try:
            targets = [VerdictRow.from_status(st).target for st in msg.status]
        except ProtocolError:
            return False
        if any(t is None for t in targets):
            return False
        pts = np.array(targets)
        return bool(
            np.max(np.hypot(*(pts - scan.aim).T)) <= self.get_parameter("verdict_match_tolerance").value
        )

    def on_verdicts(self, msg: DiagnosticArray) -> None:
        self.recent_verdicts = (self.recent_verdicts + [msg])[-8:]
        if self.request is None or not self._answers(msg):
            return  # an answer to another request
        self.use_verdicts(msg)

    def use_verdicts(self, msg: DiagnosticArray) -> None:
        scan, blocking = self.request.scan, self.request.blocking
        self.request = None
        if len(msg.status) != len(scan.heading):
            self.say(
                PlannerState.STOPPED,
                f"traversability answered {len(msg.status)} verdicts for {len(scan.heading)} rays",
                error=True,
            )
            self.planner.stopped_reason = "malformed traversability answer"
            return
        safe, reasons = [], []
        for st in msg.status:
            try:
                row = VerdictRow.from_status(st)
            except ProtocolError as exc:  # a malformed verdict does not make its ray safe
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                row = VerdictRow(ok=False, reason="malformed verdict")
            safe.append(row.ok)
            reasons.append(row.reason)
        safe = np.array(safe, bool)
        if blocking:
            self.take(scan, safe, reasons)
        else:  # a look-ahead of the next leg, answered while the rover drives: kept for the re-plan
            self.answer = (scan, safe, reasons)

    # -- control -----------------------------------------------------------------------------
    def _rover(self):
        """Centre of gravity, wheel one's position (m) and heading (rad) from odom and joints."""
        pose = self.odom.pose.pose
        j = {n: v for n, v in zip(self.joints.name, self.joints.position)} if self.joints else {}
        cfg = configuration_from_pose(
            [pose.position.x, pose.position.y, pose.position.z],
            [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w],
            rocker=j.get("rocker_left", 0.0),
            bogie_left=j.get("bogie_left", 0.0),
            bogie_right=j.get("bogie_right", 0.0),
        )
        kin = forward_kinematics(self.vehicle, cfg)
        w1 = kin.wheel_centres[0, :2]
        return np.array([pose.position.x, pose.position.y]), w1, float(cfg.yaw)

    def now_s(self) -> float:
        """Simulated time, s: the lockstep round's, else the node's clock (/clock)."""
        if self.sync.on:
            return self.sync.now_s
        return self.get_clock().now().nanoseconds * 1e-9

    def command(self, speed: float, angle: float = 0.0, aim=None) -> None:
        """Command the rover: ``speed`` (m/s) and, with aim steering, wheel one's ``aim`` point
        (x, y, m; None: hold still, steering on toward the last aim point, or straight ahead
        before there is one), else wheel one's ``angle`` (rad). In lockstep an unchanged
        command goes out again only after ``command_refresh``."""
        if self.aim_steering:
            if aim is None:
                speed, aim = 0.0, self.last_aim
                if aim is None:
                    _, w1, yaw = self._rover() if self.odom is not None else (None, np.zeros(2), 0.0)
                    aim = (w1[0] + math.cos(yaw), w1[1] + math.sin(yaw))
            else:
                self.last_aim = (float(aim[0]), float(aim[1]))
            data = (float(speed), float(aim[0]), float(aim[1]))
        else:
            data = (float(speed), float(angle))
        if self.sync.on:
            now = self.clock_s()
            last = self.last_command
            if (
                last is not None
                and last[0] == data
                and now - last[1] < self.get_parameter("command_refresh").value
            ):
                return
            self.last_command = (data, now)
        self.pub_cmd.publish(Float64MultiArray(data=list(data)))

    def send_request(self, scan, blocking: bool) -> None:
        """Ask the traversability node about the scan's rays (``blocking``: hold still until it
        answers; else keep driving and keep the answer for the re-plan)."""
        pose, twist = self.odom.pose.pose, self.odom.twist.twist
        request = LookaheadRequest(
            ns_of(self.now_s()),
            (pose.position.x, pose.position.y, self._rover()[2]),
            float(twist.linear.x),
            tuple((float(x), float(y)) for x, y in scan.aim),
            tuple(float(h) for h in scan.heading),
        )
        msg = request.to_msg()
        now = self.clock_s()
        self.request = OpenRequest(
            (msg.header.stamp.sec, msg.header.stamp.nanosec),
            scan,
            msg,
            now,
            now + self.get_parameter("traversability_timeout").value,
            blocking,
        )
        self.pub_request.publish(msg)

    def step_once(self) -> None:
        """One control step: decide, plan when due, steer wheel one."""
        if self.planner is None or self.odom is None:
            return
        cg, w1, yaw = self._rover()
        if self.request is not None:
            req, now = self.request, self.clock_s()
            blocking = req.blocking
            if blocking:
                self.command(0.0, 0.0)  # hold still while the look-ahead runs
            if now - req.sent > RESEND_PERIOD:
                # Requests are volatile: one published before the traversability node matched
                # (or before it restarted) is lost. Re-sending is harmless, the node answers a
                # repeat from its cache.
                self.pub_request.publish(req.msg)
                req.sent = now
            if now > req.deadline:
                self.request = None
                if blocking:
                    self.planner.stopped_reason = "no answer from the traversability node"
                    self.say(
                        PlannerState.STOPPED,
                        "no answer from the traversability node "
                        f"within {self.get_parameter('traversability_timeout').value:g} s",
                        error=True,
                    )
            if blocking:
                return
        d = self.planner.update(cg, w1)
        if d.mode == "idle":
            return
        if d.mode == "arrived":
            self.command(0.0, 0.0)
            at = self.planner.arrived_at
            self.say(
                PlannerState.ARRIVED, f"wheel one at ({at[0]:.3f}, {at[1]:.3f}) after {self.plans} plans"
            )
            return
        if d.mode == "stopped":
            self.command(0.0, 0.0)
            self.say(PlannerState.STOPPED, d.reason, error=True)
            return
        lead = self.get_parameter("lookahead_lead").value
        use_lookahead = self.get_parameter("use_traversability").value
        if d.mode == "plan":
            ans, self.answer = self.answer, None
            if (
                ans is not None
                and np.hypot(*(ans[0].origin - cg)) <= lead + self.planner.params.replan_distance
            ):
                self.plans += 1  # the look-ahead of this leg ran while the rover drove here
                self.take(*ans)
                return
            scan = self.planner.scan(cg)
            self.plans += 1
            if use_lookahead and scan.on_map.any():
                if self.request is not None and self._answers_late(scan):
                    return
                self.send_request(scan, blocking=True)
                for old in reversed(self.recent_verdicts):  # already answered (a replay can run ahead)
                    if self._answers(old):
                        self.use_verdicts(old)
                        return
                self.pub_rays.publish(
                    cv.ray_markers(scan.samples, scan.cost, None, None, self.now_s(), self.planner.terrain)
                )
                self.command(0.0, 0.0)
                self.say(PlannerState.PLANNING, f"{len(scan.heading)} rays sent to the traversability node")
                return
            self.take(scan, None, None)
            return
        if (
            d.mode == "follow"
            and use_lookahead
            and lead > 0
            and self.request is None
            and self.answer is None
            and self.planner.point is not None
            and np.hypot(*(cg - self.planner.point)) < self.planner.params.replan_distance + lead
        ):
            scan = self.planner.scan(cg)
            if scan.on_map.any():
                self.send_request(scan, blocking=False)
        self.steer(w1, yaw, d.aim, d.mode)

    def _answers_late(self, scan) -> bool:
        """At a re-plan with a look-ahead of the next leg still running: wait for it (holding
        still) if its scan started within ``lookahead_lead`` of the rover, instead of asking
        again."""
        pending = self.request.scan
        if np.hypot(*(pending.origin - scan.origin)) > (
            self.get_parameter("lookahead_lead").value + self.planner.params.replan_distance
        ):
            return False
        self.request.blocking = True
        self.command(0.0, 0.0)
        self.say(PlannerState.PLANNING, f"waiting for the look-ahead of {len(pending.heading)} rays")
        return True

    def take(self, scan, safe, reasons) -> None:
        d = self.planner.choose(scan, safe, reasons)
        t = self.now_s()
        k = d.ray
        self.pub_rays.publish(cv.ray_markers(scan.samples, scan.cost, safe, k, t, self.planner.terrain))
        if d.mode == "stopped":
            self.command(0.0, 0.0)
            self.say(PlannerState.STOPPED, d.reason, error=True)
            return
        self.pub_point.publish(
            PointStamped(
                header=cv.header(t),
                point=Point(x=float(self.planner.point[0]), y=float(self.planner.point[1]), z=0.0),
            )
        )
        self.pub_plan.publish(
            cv.path_msg(np.vstack([scan.samples[k], self.planner.goal[None, :]]), t, self.planner.terrain)
        )
        self.say(
            PlannerState.FOLLOWING,
            f"ray {math.degrees(scan.heading[k]):.0f} deg to "
            f"({self.planner.point[0]:.2f}, {self.planner.point[1]:.2f}), plan {self.plans}",
        )

    def steer(self, w1, yaw, aim, mode) -> None:
        if self.aim_steering:
            self.command(self.planner.speed_goal(w1), aim=aim)
        else:
            delta = float(wheel_one_steering(w1, yaw, aim, self.params.max_steer))
            self.command(self.planner.speed_goal(w1), delta)
        if mode == "home":
            self.say(
                PlannerState.HOMING,
                f"wheel one on the goal ({self.planner.goal[0]:.2f}, {self.planner.goal[1]:.2f})",
            )


def main(args=None) -> int:
    return run_node(PathPlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
