"""path_planner node: the horizon-slope scan of thesis Sec. 4.4 with the look-ahead in it
(model/autonomy.py ``Navigator``: the decisions; this node only translates messages).

Subscribes ``ground_truth/odom`` (the rover's pose; never the drifting ``odom``),
``joint_states`` (to place wheel one), ``model_state`` (the simulator's
rover state, ``ros.protocol.ModelState``, handed to the look-ahead so it starts from the rover
as it is; without it the look-ahead starts from rest at the pose), ``terrain`` (the
simulator's latched PointCloud2), ``goal_pose`` (geometry_msgs/PoseStamped, as RViz and Nav2
send it) and ``traversability/verdicts``. Publishes ``cmd_aim`` (std_msgs/Float64MultiArray
[speed, x, y]: wheel one's aim point, which the simulator's model steers at every model step
by Eq. 2.5-2.6, as the look-ahead drives its rovers; ``steering:=angle``: ``cmd_steering``
[speed, wheel one's angle] computed at the control rate instead), ``plan`` (nav_msgs/Path),
``planner/intermediate_point`` (geometry_msgs/PointStamped), ``planner/rays``
(visualization_msgs/MarkerArray), ``planner/status`` (std_msgs/String, latched),
``planner/promises`` (diagnostic_msgs/DiagnosticArray, latched: every verdict followed, kept
or broken, where and why) and ``traversability/request`` (diagnostic_msgs/DiagnosticArray,
``ros.protocol.LookaheadRequest``).

With ``terrain_source:=sensed`` it also subscribes ``camera/points`` and ``camera/pose`` and
fuses every frame into an elevation map (sensors/elevation_map.py; docs/perception.md): the
scans run on that map, each request carries the patch of it the look-ahead needs, a followed
verdict the map seen closer contradicts is overturned, and the map goes out on
``elevation_map`` (PointCloud2) and ``elevation_map/known`` (OccupancyGrid) while someone
subscribes.

The cycle (model/autonomy.py has it in full): the first plan of a goal is made at rest; while
the rover follows its ray, the next scan goes out ``lookahead_lead`` before the re-plan point
with the lead (the look-ahead drives on along this ray from the rover's state to the re-plan
point and starts every candidate there, moving), and at the re-plan the best safe ray of that
answer is taken without stopping. The verdict followed is a promise: off its predicted track
by more than ``promise_deviation`` or behind it by more than ``promise_lag`` breaks it, and
the rover stops and plans again at rest. With no safe ray the scan widens (rays turning away,
then all around), remembered failures veto rays and a coarse route over the map centres the
scan, before it stops with the reasons (``search_budget``).

In lockstep (the simulator's ``sync``, ros/sync.py) the planner is a participant: its control
steps run at the simulated times of its control rate, woken at once by a goal or an answer,
and every wait (the look-ahead's timeout, the request's repeats) is in simulated seconds.
With aim steering a control step that provably cannot change what the planner decides
(``Navigator.quiet_time``) is skipped, and an unchanged command is not sent again: the planner
holds its command topic (ros/sync.py's ``holds``), so the simulator's watchdog does not age the
command while the planner is in the barrier, and brakes the rover ``command_timeout`` after the
planner left it or was dropped from it. Off lockstep those waits are wall seconds and the
control steps follow its timer on /clock, each sending its command (the watchdog's feed).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from ..errors import ParameterError, RockerBogieError
from ..model import jit
from ..model.autonomy import AUTONOMY_FIELDS, AutonomyParams, Navigator
from ..model.decisions import (
    CommandLink,
    Judgement,
    Observation,
    quiet_steps,
    rover_seen,
    straight_ahead,
)
from ..model.lookahead import edge_step, footprint_extent
from ..model.params import load_vehicle
from ..model.planner import PlannerParams
from ..model.steering import wheel_one_steering
from ..ros import conversions as cv, qos, topics as T
from ..ros.barrier import ns_of
from ..ros.params import Param, declare_all, values
from ..ros.protocol import (
    LookaheadRequest,
    ModelState,
    PlannerState,
    PlannerStatus,
    ProtocolError,
    VerdictRow,
    promises_msg,
)
from ..ros.runner import LeanNode, run_node
from ..ros.sensors import CameraFrames, elevation_cloud, known_grid
from ..ros.sync import Participant
from ..sensors.elevation_map import MAP_FIELDS, ElevationMap, MapParams

__all__ = ["PathPlannerNode", "main", "PARAMS"]


def _from_spec(fields, cls, name: str, prefix: str = "") -> Param:
    """The node parameter of model field ``name`` of ``cls``: its default, meaning and range,
    from the model's own field table (one home for each)."""
    sp = fields[name]
    return Param(float(getattr(cls, name)), f"{prefix}{sp.doc}, {sp.unit}", (float(sp.lo), float(sp.hi)))


#: What the planner plans on (``terrain_source``).
TERRAIN_SOURCES = ("truth", "sensed")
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
    "promise_deviation": Param(
        0.1, "off the followed verdict's predicted track by more: the promise is broken, m", (0.01, 10.0)
    ),
    "promise_lag": Param(
        5.0,
        "behind the followed verdict's predicted track by more: the promise is broken, simulated s",
        (0.1, 3600.0),
    ),
    "memory_radius": Param(
        0.25, "a ray passing this close to a remembered failure is not taken, m (0: no memory)", (0.0, 10.0)
    ),
    "search_budget": Param(12, "plans without a promise kept before the planner stops", (1, 1000)),
    "lookahead_wave": Param(
        0,
        "the look-ahead judges the candidates this many at a time, the planner's choice first, and "
        "stops at the first group holding a safe one (0: every candidate)",
        (0, 10000),
    ),
    "route": Param(True, "once a failure is remembered, centre the scan on a coarse route over the map"),
    "direct_goal_distance": Param(
        4.0,
        "the goal this close: the straight drive at it is judged with the rays, taken when safe, m (0: off)",
        (0.0, 100.0),
    ),
    "steering": Param(
        "aim",
        "how wheel one is steered: aim (cmd_aim: the point, steered at by the simulator's model every "
        "model step, as the look-ahead drives) or angle (cmd_steering: the angle, at the control rate)",
        read_only=True,
    ),
    "terrain_source": Param(
        "truth",
        "what the planner and its look-aheads plan on: truth (the simulator's terrain) or sensed (an "
        "elevation map fused from camera/points at camera/pose; docs/perception.md)",
        read_only=True,
    ),
    "unknown_cells": Param(
        "avoid",
        "on a sensed map, terrain the camera has not seen: avoid (a candidate crossing it is not safe) "
        "or extrapolate (judged on the nearest seen height carried on)",
    ),
    "sight_tolerance": _from_spec(AUTONOMY_FIELDS, AutonomyParams, "sight_tolerance"),
    **{
        f"map_{name}": _from_spec(MAP_FIELDS, MapParams, name, "elevation map: ")
        for name in ("known_sigma", "uncertain_sigma", "max_age", "range_k")
    },
    "map_publish_period": Param(
        1.0, "elevation_map and elevation_map/known go out at most this often, simulated s", (0.0, 3600.0)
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


def autonomy_params(p: dict) -> AutonomyParams:
    """The Navigator's parameters; the answer's timeout is the node's own (wall off lockstep)."""
    return AutonomyParams.from_mapping(
        {
            "lookahead": bool(p["use_traversability"]),
            "lookahead_lead": p["lookahead_lead"],
            "promise_deviation": p["promise_deviation"],
            "promise_lag": p["promise_lag"],
            "memory_radius": p["memory_radius"],
            "search_budget": float(p["search_budget"]),
            "lookahead_wave": int(p["lookahead_wave"]),
            "route": bool(p["route"]),
            "direct_goal_distance": p["direct_goal_distance"],
            "answer_timeout": 36000.0,
            "unknown_cells": p["unknown_cells"],
            "sight_tolerance": p["sight_tolerance"],
        },
        source="path_planner parameters",
    )


def map_params(p: dict) -> MapParams:
    """The elevation map's parameters (sensors/elevation_map.py)."""
    return MapParams.from_mapping(
        {
            "known_sigma": p["map_known_sigma"],
            "uncertain_sigma": p["map_uncertain_sigma"],
            "max_age": p["map_max_age"],
            "range_k": p["map_range_k"],
        },
        source="path_planner parameters",
    )


def _check(p: dict) -> None:
    planner_params(p)
    autonomy_params(p)
    map_params(p)
    if p["terrain_source"] not in TERRAIN_SOURCES:
        raise ParameterError("terrain_source", p["terrain_source"], f"one of {', '.join(TERRAIN_SOURCES)}")


#: Navigator states as planner/status states.
_STATES = {
    "idle": PlannerState.IDLE,
    "planning": PlannerState.PLANNING,
    "following": PlannerState.FOLLOWING,
    "homing": PlannerState.HOMING,
    "recovering": PlannerState.RECOVERING,
    "arrived": PlannerState.ARRIVED,
    "stopped": PlannerState.STOPPED,
}


@dataclass
class OpenRequest:
    """An open request to the traversability node: its stamp key, the Navigator's key for it,
    its candidate points (K, 2) m, the message (repeated while unanswered), when it was last
    sent and when the planner gives up (``PathPlannerNode.clock_s`` times)."""

    key: tuple[int, int]
    nav_key: int
    targets: np.ndarray
    msg: DiagnosticArray
    sent: float
    deadline: float
    lockstep: bool  # the clock ``sent`` and ``deadline`` are on: simulated (lockstep) or wall


#: Wall seconds without the latched terrain, a simulator publishing it, before the planner
#: subscribes again (``PathPlannerNode.ask_terrain_again``).
TERRAIN_RETRY = 5.0


class PathPlannerNode(LeanNode):
    def __init__(self, **kw):
        super().__init__("path_planner", **kw)
        declare_all(self, PARAMS, check=_check)
        p = values(self, PARAMS)
        self.vehicle = load_vehicle(p["vehicle"])
        # wheel one from odom and joints: its kernel loaded now, not in the first control step
        jit.timed_first_call(
            "kinematics",
            lambda: rover_seen(self.vehicle, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
            self.get_logger(),
        )
        self.params = planner_params(p)
        self.add_post_set_parameters_callback(lambda _: self.apply_params())
        self.nav: Navigator | None = None
        self.odom: Odometry | None = None
        self.joints: JointState | None = None
        self.model_state: ModelState | None = None
        self._observed: tuple | None = None  # ((odom, joints, model_state, now), Observation)
        self.pending_goal = None
        self.request: OpenRequest | None = None
        self.status: PlannerStatus | None = None  # the last one published
        self.recent_verdicts: list[DiagnosticArray] = []
        self.promises_sent = None
        self.sensed = p["terrain_source"] == "sensed"
        self.emap: ElevationMap | None = None
        self.frames: CameraFrames | None = None  # the camera's frames into emap (sensed)
        self.map_sent = (-1, -math.inf)  # (map revision, simulated s) last published
        if p["steering"] not in ("aim", "angle"):
            raise ValueError(f"parameter 'steering' = {p['steering']!r}: allowed aim or angle")
        self.aim_steering = p["steering"] == "aim"
        self.pub_cmd = self.create_publisher(
            Float64MultiArray, T.CMD_AIM if self.aim_steering else T.CMD_STEERING, qos.COMMAND
        )
        self.link = CommandLink()  # what went out when, in lockstep
        self.memberships = 0  # the barrier memberships seen (a rejoin sends the command again)
        self.last_aim: tuple[float, float] | None = None  # wheel one's last aim point, m
        self.pub_plan = self.create_publisher(Path, T.PLAN, qos.LATCHED)
        self.pub_point = self.create_publisher(PointStamped, T.INTERMEDIATE_POINT, qos.LATCHED)
        self.pub_rays = self.create_publisher(MarkerArray, T.RAYS, qos.LATCHED)
        self.pub_status = self.create_publisher(String, T.PLANNER_STATUS, qos.LATCHED)
        self.pub_promises = self.create_publisher(DiagnosticArray, T.PROMISES, qos.LATCHED)
        self.pub_request = self.create_publisher(DiagnosticArray, T.REQUEST, qos.COMMAND)
        # the newest state is all the planner uses (in lockstep read at its rounds only)
        self.create_subscription(Odometry, T.TRUTH, self.on_odom, qos.STATE_LATEST)
        self.create_subscription(JointState, T.JOINT_STATES, self.on_joints, qos.STATE_LATEST)
        self.create_subscription(DiagnosticArray, T.MODEL_STATE, self.on_model_state, qos.STATE_LATEST)
        self.terrain_sub = self.create_subscription(PointCloud2, T.TERRAIN, self.on_terrain, qos.LATCHED)
        # wall: transport housekeeping (a lost latched sample asked for again), no rover decision
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.terrain_timer = self.create_timer(TERRAIN_RETRY, self.ask_terrain_again, clock=steady)
        self.create_subscription(PoseStamped, T.GOAL_POSE, self.on_goal, qos.COMMAND)
        self.create_subscription(DiagnosticArray, T.VERDICTS, self.on_verdicts, qos.COMMAND)
        if self.sensed:
            self.create_subscription(PointCloud2, T.CAMERA_POINTS, self.on_cloud, qos.STATE_READ)
            self.create_subscription(PoseStamped, T.CAMERA_POSE, self.on_camera_pose, qos.STATE_READ)
            self.pub_map = self.create_publisher(PointCloud2, T.ELEVATION_MAP, qos.LATCHED)
            self.pub_known = self.create_publisher(OccupancyGrid, T.ELEVATION_KNOWN, qos.LATCHED)
        self.say(PlannerState.IDLE, "waiting for the terrain and a goal")
        self.control_ns = ns_of(1.0 / p["control_rate"])
        self.next_control_ns = 0
        self.created_wall = time.monotonic()  # wall: when to stop waiting to join (housekeeping)
        self.sync = Participant(
            self,
            self.on_tick,
            wake=(T.GOAL_POSE, T.VERDICTS),
            join_when=self.can_join,
            latest=(T.TRUTH, T.JOINT_STATES, T.MODEL_STATE),
            holds=(T.CMD_AIM if self.aim_steering else T.CMD_STEERING,),
        )
        self.timer = self.create_timer(1.0 / p["control_rate"], self.on_timer)

    def ask_terrain_again(self) -> None:
        """Housekeeping on the wall clock (it decides nothing of the rover's): with no terrain
        TERRAIN_RETRY s after subscribing (the timer's period) while a simulator publishes it,
        subscribe again, so
        that its latched message is sent once more (a large latched sample can be lost in
        transport, e.g. to a node restarted mid-mission); done once the terrain is here."""
        if self.nav is not None:
            self.terrain_timer.cancel()
            return
        if self.count_publishers(T.TERRAIN) == 0:
            return
        self.get_logger().warning(
            f"no terrain {TERRAIN_RETRY:g} s after subscribing to it with a publisher up: subscribing again"
        )
        self.destroy_subscription(self.terrain_sub)
        self.terrain_sub = self.create_subscription(PointCloud2, T.TERRAIN, self.on_terrain, qos.LATCHED)

    # -- lockstep ----------------------------------------------------------------------------
    def can_join(self) -> bool:
        """Join the barrier once the terrain is here, the simulator is up and the commands and
        requests reach their readers (a traversability node is waited for JOIN_GRACE s)."""
        if (
            self.nav is None
            or self.count_publishers(T.TRUTH) == 0
            or self.pub_cmd.get_subscription_count() == 0
        ):
            return False
        if not self.get_parameter("use_traversability").value:
            return True
        lookahead = self.pub_request.get_subscription_count() > 0 and self.count_publishers(T.VERDICTS)
        # joining the barrier, before simulated time runs for this node; decides no drive
        waited = time.monotonic() - self.created_wall  # wall: joining only
        return bool(lookahead) or waited > JOIN_GRACE

    def on_tick(self, t_ns: int) -> int | None:
        """A lockstep round at simulated time t: the control step when one is due; asks again
        at the next control time that could change a decision while a goal or a request is
        open (else only when woken)."""
        if self.sync.memberships != self.memberships:  # (re)joined: the simulator may have
            self.memberships = self.sync.memberships  # braked meanwhile, so the command goes again
            self.link.last = None
        if self.next_control_ns <= t_ns:
            self.step_once()
            skip = self.quiet_steps()
            self.next_control_ns = (t_ns // self.control_ns + 1 + skip) * self.control_ns
        busy = (self.nav is not None and self.nav.goal is not None) or self.request is not None
        return self.next_control_ns if busy else None

    def quiet_steps(self) -> int:
        """How many of the next control steps cannot change what the planner decides
        (``decisions.quiet_steps``), with aim steering and nothing waited for."""
        if not (self.aim_steering and self.nav is not None and self.nav.goal is not None):
            return 0
        if self.request is not None or self.odom is None:
            return 0
        return quiet_steps(self.nav, self.observe(), self.control_ns * 1e-9)

    def on_timer(self) -> None:
        if not self.sync.on:  # in lockstep the rounds run the control steps
            self.step_once()

    def clock_s(self) -> float:
        """The clock the planner's waits run on: simulated time in lockstep, else the wall's, s."""
        return self.sync.now_s if self.sync.on else time.monotonic()  # wall: off lockstep only

    def destroy_node(self):
        self.sync.leave()
        return super().destroy_node()

    def apply_params(self) -> None:
        """A parameter set at run time takes effect at the next control step."""
        p = values(self, PARAMS)
        self.params = planner_params(p)
        if self.nav is not None:
            self.nav.planner.params = self.params
            self.nav.params = autonomy_params(p)

    # -- inputs ------------------------------------------------------------------------------
    @property
    def state(self) -> PlannerState:
        """What the planner is doing (the state of the last status published)."""
        return self.status.state if self.status is not None else PlannerState.IDLE

    @property
    def planner(self):
        """The horizon-slope planner (model/planner.py) the Navigator scans with (None before
        the terrain)."""
        return None if self.nav is None else self.nav.planner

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

    def on_model_state(self, msg: DiagnosticArray) -> None:
        try:
            self.model_state = ModelState.from_msg(msg)
        except ProtocolError as exc:
            self.get_logger().warning(f"model_state rejected: {exc}", throttle_duration_sec=5.0)

    def on_terrain(self, msg: PointCloud2) -> None:
        try:
            terrain = cv.cloud_to_terrain(msg)
        except RockerBogieError as exc:
            if self.state is PlannerState.IDLE:
                self.say(PlannerState.IDLE, f"terrain rejected: {exc}", error=True)
            else:  # a goal is under way on the terrain it has: the status stays what it does
                self.get_logger().error(f"terrain rejected: {exc}")
            return
        p = values(self, PARAMS)
        if self.sensed:
            self.emap = ElevationMap(terrain, map_params(p))
            self.frames = CameraFrames(self.emap)
        self.nav = Navigator(
            terrain,
            self.params,
            self.vehicle.track,
            autonomy_params(p),
            1.0 / p["control_rate"],
            sensed=self.emap,
            footprint=footprint_extent(self.vehicle),
            hole=self.vehicle.r,
            edge=edge_step(self.vehicle),
        )
        self.request = None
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
        if self.nav is None:
            self.pending_goal = goal
            self.say(PlannerState.PLANNING, "goal held until the terrain arrives")
            return
        self.set_goal(goal)

    def set_goal(self, goal) -> None:
        try:
            self.nav.set_goal(goal)
        except RockerBogieError as exc:
            self.say(PlannerState.REFUSED, str(exc), error=True)
            return
        self.request = None
        self.nav.status = None  # the Navigator's next status goes out whatever it is
        # a message takes no simulated time: in lockstep, the round that delivers the goal runs
        # the control step on it (as ``run_mission`` plans at the goal's time), not the next one
        self.next_control_ns = 0
        self.say(PlannerState.PLANNING, f"goal ({goal[0]:.3f}, {goal[1]:.3f}) accepted")
        self.publish_promises()

    def _answers(self, msg: DiagnosticArray) -> bool:
        """Whether ``msg`` answers the open request: the same stamp, or (a replayed bag, whose
        recorded stamps differ from this run's) the same candidate points within
        ``verdict_match_tolerance``."""
        key, targets = self.request.key, self.request.targets
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) == key:
            return True
        if len(msg.status) != len(targets):
            return False
        try:
            got = [VerdictRow.from_status(st).target for st in msg.status]
        except ProtocolError:
            return False
        if any(t is None for t in got):
            return False
        pts = np.array(got)
        return bool(
            np.max(np.hypot(*(pts - targets).T)) <= self.get_parameter("verdict_match_tolerance").value
        )

    def on_verdicts(self, msg: DiagnosticArray) -> None:
        self.recent_verdicts = (self.recent_verdicts + [msg])[-8:]
        if self.request is None or not self._answers(msg):
            return  # an answer to another request
        self.use_verdicts(msg)

    def use_verdicts(self, msg: DiagnosticArray) -> None:
        """The verdicts of the open request, as the Navigator's judgements."""
        req, self.request = self.request, None
        js = []
        for st in msg.status:
            try:
                row = VerdictRow.from_status(st)
            except ProtocolError as exc:  # a malformed verdict does not make its ray safe
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)
                row = VerdictRow(ok=False, reason="malformed verdict")
            fail = None
            if row.fail_x_m is not None and row.fail_y_m is not None:
                fail = (row.fail_x_m, row.fail_y_m)
            track = np.array(row.track, float) if row.ok and row.track else None
            js.append(
                Judgement(
                    row.ok,
                    row.reason,
                    track,
                    fail,
                    row.lead_failed,
                    row.unknown_fraction or 0.0,
                    row.uncertain_fraction or 0.0,
                )
            )
        self.nav.answer(req.nav_key, js)

    # -- control -----------------------------------------------------------------------------
    def _rover(self):
        """The pose's (x, y), wheel one's centre (m) and the heading (rad) from odom and joints
        (``decisions.rover_seen``)."""
        pose = self.odom.pose.pose
        j = {n: v for n, v in zip(self.joints.name, self.joints.position)} if self.joints else {}
        return rover_seen(
            self.vehicle,
            (pose.position.x, pose.position.y, pose.position.z),
            (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w),
            rocker=j.get("rocker_left", 0.0),
            bogie_left=j.get("bogie_left", 0.0),
            bogie_right=j.get("bogie_right", 0.0),
        )

    def observe(self) -> Observation:
        """What the Navigator knows of the rover now: odom and joints, and the simulator's model
        state when it is of the odometry's moment (within one control period). Made once for
        the same messages at the same time (a round's control step and its quiet steps)."""
        now = self.now_s()
        inputs = (self.odom, self.joints, self.model_state, now)
        seen = self._observed
        if seen is not None and all(a is b for a, b in zip(seen[0][:3], inputs)) and seen[0][3] == now:
            return seen[1]
        cg, w1, yaw = self._rover()
        state = None
        ms = self.model_state
        if ms is not None and abs(ms.time - cv.from_stamp(self.odom.header.stamp)) <= self.control_ns * 1e-9:
            state = ms  # passed on to the look-ahead as it came (a bag replay has none)
        obs = Observation(
            now,
            cg,
            w1,
            yaw,
            float(self.odom.twist.twist.linear.x),
            state,
            None if state is None else state.time,
        )
        self._observed = (inputs, obs)
        return obs

    def now_s(self) -> float:
        """Simulated time, s: the lockstep round's, else the node's clock (/clock)."""
        if self.sync.on:
            return self.sync.now_s
        return self.get_clock().now().nanoseconds * 1e-9

    def command(self, speed: float, aim=None) -> None:
        """Command the rover: ``speed`` (m/s) with wheel one steered at ``aim`` (x, y, m; None:
        hold still, steering on toward the last aim point, or straight ahead before there is
        one): with aim steering the point, else wheel one's angle toward it (Eq. 2.5-2.6 at the
        control rate). In lockstep an unchanged command does not go out again (the planner holds
        its command topic: the module doc)."""
        if aim is None:
            speed, aim = 0.0, self.last_aim
            if aim is None:
                obs = self.observe() if self.odom is not None else None
                aim = straight_ahead(obs.wheel_one, obs.yaw) if obs is not None else (1.0, 0.0)
        else:
            self.last_aim = (float(aim[0]), float(aim[1]))
        if self.aim_steering:
            data = (float(speed), float(aim[0]), float(aim[1]))
        else:
            obs = self.observe()  # this control step's, made once
            w1 = np.asarray(obs.wheel_one)
            data = (
                float(speed),
                float(wheel_one_steering(w1, obs.yaw, np.asarray(aim, float), self.params.max_steer)),
            )
        if self.sync.on and not self.link.send(data, self.clock_s()):
            return
        self.pub_cmd.publish(Float64MultiArray(data=list(data)))

    def send_request(self, req, obs: Observation) -> None:
        """Ask the traversability node about the Navigator's request (the candidates from the
        rover's state, after the lead when it has one)."""
        ms = req.state
        lead = None
        if req.lead is not None:
            lead = (*req.lead.aim, *req.lead.point, req.lead.radius, req.lead.period, req.lead.phase)
        request = LookaheadRequest(
            ns_of(req.t),
            req.start,
            float(obs.speed),
            tuple((float(x), float(y)) for x, y in req.targets),
            tuple(float(h) for h in req.headings),
            speed_goal=req.speed_goal,
            lead=lead,
            arrive_radius=req.arrive_radius,
            model_state=None if ms is None else ms.data,
            model_state_layout="" if ms is None else ms.layout,
            model_state_time=None if ms is None else ms.time,
            sensed=req.seen,
            unknown_cells=req.unknown_cells,
            wave=req.wave,
            order=req.order,
        )
        msg = request.to_msg()
        now = self.clock_s()
        self.request = OpenRequest(
            (msg.header.stamp.sec, msg.header.stamp.nanosec),
            req.key,
            np.asarray(req.targets, float),
            msg,
            now,
            now + self.get_parameter("traversability_timeout").value,
            self.sync.on,
        )
        self.pub_request.publish(msg)
        for old in reversed(self.recent_verdicts):  # already answered (a replay can run ahead)
            if self._answers(old):
                self.use_verdicts(old)
                break

    def step_once(self) -> None:
        """One control step: the Navigator's decision on what the rover is doing now, sent."""
        if self.nav is None or self.odom is None:
            return
        if self.request is not None:
            req, now = self.request, self.clock_s()
            if req.lockstep != self.sync.on:
                # sent before this node joined the barrier (a restarted planner), on the wall's
                # clock and maybe before the traversability node matched: again now, on this clock
                req.sent, req.deadline = -math.inf, now + self.get_parameter("traversability_timeout").value
                req.lockstep = self.sync.on
            if now - req.sent > RESEND_PERIOD:
                # Requests are volatile: one published before the traversability node matched
                # (or before it restarted) is lost. Re-sending is harmless, the node answers a
                # repeat from its cache.
                self.pub_request.publish(req.msg)
                req.sent = now
            if now > req.deadline:
                self.request = None
                timeout = self.get_parameter("traversability_timeout").value
                self.nav.give_up("no answer from the traversability node")
                self.command(0.0)
                self.say(
                    PlannerState.STOPPED,
                    f"no answer from the traversability node within {timeout:g} s",
                    error=True,
                )
                return
        if self.emap is not None and self.emap.frames == 0 and self.nav.goal is not None:
            self.get_logger().warning(
                "terrain_source sensed: no camera frame has come yet (camera/points with camera/pose); "
                "every unseen candidate is unknown_terrain",
                throttle_duration_sec=5.0,
            )
        obs = self.observe()
        act = self.nav.update(obs)
        if act.request is not None:
            self.send_request(act.request, obs)
        if act.taken is not None:
            self.show(*act.taken)
        if act.status is not None and act.status[0] != "idle":  # idle: the node's own words stand
            state, detail, error = act.status
            self.say(_STATES[state], detail, error)
        self.command(act.speed, act.aim)  # no aim: hold still
        self.publish_promises()
        self.publish_map()

    def show(self, scan, k, safe) -> None:
        """The scan's rays (the chosen one marked) and, for a ray taken, its point and plan."""
        t = self.now_s()
        terrain = self.nav.planner.terrain
        self.pub_rays.publish(cv.ray_markers(scan.samples, scan.cost, safe, k, t, terrain))
        direct = k is None and self.nav.direct and self.nav.phase == "follow"  # the goal's own drive
        if k is None and not direct:
            return
        point = self.nav.planner.point
        self.pub_point.publish(
            PointStamped(header=cv.header(t), point=Point(x=float(point[0]), y=float(point[1]), z=0.0))
        )
        goal = self.nav.goal
        line = np.vstack([scan.origin, goal]) if direct else np.vstack([scan.samples[k], goal[None, :]])
        self.pub_plan.publish(cv.path_msg(line, t, terrain))

    def publish_promises(self) -> None:
        """``planner/promises`` when a promise opened or closed: one status per verdict followed
        (level OK kept, WARN open, ERROR broken) with where and why."""
        recs = self.nav.promises if self.nav is not None else []
        perception = self.nav.perception_counts() if self.nav is not None and self.emap is not None else None
        key = (tuple((r.plan, r.outcome) for r in recs), perception)
        if key == self.promises_sent:
            return
        self.promises_sent = key
        t = self.now_s() if self.odom is not None else 0.0
        self.pub_promises.publish(promises_msg(recs, t, perception))

    # -- the elevation map (terrain_source sensed) ---------------------------------------------
    def on_cloud(self, msg: PointCloud2) -> None:
        self._frame(0, msg)

    def on_camera_pose(self, msg: PoseStamped) -> None:
        self._frame(1, msg)

    def _frame(self, k: int, msg) -> None:
        """A camera frame's cloud (k 0) or pose (k 1), fused once both of one stamp are here."""
        if self.frames is None:
            return
        try:
            self.frames.add(k, msg)
        except RockerBogieError as exc:
            self.get_logger().warning(f"camera frame rejected: {exc}", throttle_duration_sec=1.0)

    def publish_map(self) -> None:
        """``elevation_map`` and ``elevation_map/known`` when the map changed, at most every
        ``map_publish_period`` simulated s, while someone subscribes."""
        if self.emap is None or self.emap.revision == self.map_sent[0]:
            return
        t = self.now_s()
        if t - self.map_sent[1] < self.get_parameter("map_publish_period").value:
            return
        if self.pub_map.get_subscription_count() + self.pub_known.get_subscription_count() == 0:
            return
        self.map_sent = (self.emap.revision, t)
        self.pub_map.publish(elevation_cloud(self.emap, t))
        self.pub_known.publish(known_grid(self.emap, t))


def main(args=None) -> int:
    return run_node(PathPlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
