"""simulator node: steps the quasi-static model (B = 1) faster than real time and publishes
the rover's state and senses; takes steering and velocity goals.

Publishes (relative names): ``ground_truth/odom`` (nav_msgs/Odometry in ``map``: the model's
true state), ``odom`` (nav_msgs/Odometry in ``odom``: the wheel odometry, which drifts with
slip, covariances filled in), ``imu`` (sensor_msgs/Imu, ``imu_rate``), ``camera/points``
(sensor_msgs/PointCloud2 in ``camera_link``, ``camera_rate``) with ``camera/pose``
(geometry_msgs/PoseStamped in ``map``: the camera's true pose at each frame, as the planner's
elevation map takes it; these while someone subscribes; ``rocker_bogie_sim.sensors``),
``pose`` (geometry_msgs/PoseStamped, the truth), ``joint_states`` (sensor_msgs/JointState),
``telemetry`` (diagnostic_msgs/DiagnosticArray), ``markers`` (visualization_msgs/MarkerArray),
``model_state`` (diagnostic_msgs/DiagnosticArray,
``ros.protocol.ModelState``: the rover's whole model state with odom, while someone
subscribes; the planner hands it to the look-ahead; in lockstep, this, ``ground_truth/odom``
and ``joint_states`` go out once a round, the newest just before the tick, while only
participants that use the newest message alone read them: ``ros.sync.Participant``'s
``latest``), ``terrain`` (sensor_msgs/PointCloud2,
latched, exact), ``terrain/map`` (nav_msgs/OccupancyGrid, latched, for display),
``terrain/mesh`` (visualization_msgs/Marker TRIANGLE_LIST, latched, for display),
``robot_description`` (std_msgs/String, latched: the URDF), ``/tf`` (tf2_msgs/TFMessage: map
-> odom with ``localization`` perfect, odom -> base_link from the wheel odometry, base_link ->
base_footprint, the joints) and ``/tf_static`` (the fixed imu_link and camera_link),
``physics`` (rocker_bogie_sim_msgs/PhysicsStep, every model step, while someone subscribes)
and ``/clock``. /tf, /tf_static and physics need the interface packages that ``make venv``
builds (ros/interfaces.py); without them they are left out, with a note. With
``physics_bag`` set, every model step also goes into that bag.
Subscribes ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped with ``cmd_vel_stamped``) and
``cmd_steering`` (std_msgs/Float64MultiArray [forward speed m/s, wheel one's steering angle
rad]); every command is counted in telemetry: received, rejected, and dropped before it
reached the node (ros/commands.py). A command older than ``command_timeout`` brakes the rover
(ros/watchdog.py); in lockstep a command its writer holds does not age while the writer is in
the barrier and will be asked again (ros/sync.py's ``holds``). Services ``reset``
(std_srvs/Trigger) and ``pause`` (std_srvs/SetBool: true pauses, false resumes).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import Marker, MarkerArray

from ..bags.physics import PHYSICS_TOPIC, PHYSICS_TYPE, physics_step_cdr
from ..bags.writer import BagWriter
from ..errors import RockerBogieError
from ..model.params import ControllerParams, faults_text, load_vehicle
from ..model.simulator import (
    EVENTS,
    RUNNING,
    STALLED,
    STATE_LAYOUT,
    STATUS,
    Simulator,
    compile_model,
    state_bytes,
)
from ..model.terrain import load_terrain
from ..ros import commands as goals, conversions as cv, qos, topics as T
from ..ros.barrier import ns_of, seconds_of
from ..ros.commands import CommandCount, CommandRefused, command_subscription
from ..ros.interfaces import TF_TYPE, message_class, unavailable_reason
from ..ros.params import declare_all, refuse_value, start_pose_spec, values
from ..ros.protocol import ModelState
from ..ros.runner import LeanNode, run_node
from ..ros.sensors import camera_cloud, camera_pose, imu_message, sensor_transforms, wheel_odometry
from ..ros.sync import Coordinator, publish_later, published as messages_published
from ..ros.terrain_mesh import terrain_mesh_marker
from ..ros.tf import state_tf, static_tf
from ..ros.urdf import robot_joints, robot_urdf
from ..ros.watchdog import CommandWatchdog
from ..sensors import CameraParams, RoverSensors
from .simulator_params import PARAMS, check_params

__all__ = ["SimulatorNode", "main", "PARAMS"]

#: The round is open: the world waits for the participants' answers (``step_sync``).
OPEN = object()
#: With sync on and no participant limiting the world, it moves on in rounds this long, ns.
FREE_RUN_NS = 100_000_000


class SimulatorNode(LeanNode):
    """The model behind topics; ``step_once`` is the whole timer callback."""

    def __init__(self, **kw):
        super().__init__("simulator", **kw)
        if self.get_parameter("use_sim_time").value:
            self.get_logger().warning(
                "the simulator is the /clock source and runs on wall time; use_sim_time ignored"
            )
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])
        refuse_value(
            self,
            "use_sim_time",
            lambda v: v is not True,
            "the simulator is the /clock source and runs on wall time; allowed: false",
        )
        declare_all(self, PARAMS, check=check_params)
        p = values(self, PARAMS)
        self._load_world(p)
        self._create_publishers(p)
        self._create_inputs(p)
        self._set_up_lockstep(p)
        # wall times of the last state and telemetry publications, s
        self.pub_wall = self.tel_wall = -math.inf
        self.rtf_window: list[tuple[float, float]] = []  # (wall s, simulated s) of the last stepping calls
        self.paused = False
        self.reset_model()
        self._publish_latched(p)
        if self.coordinator is None:  # in lockstep the first state goes out with the first round
            self.publish_state(force=True)
        self.diag_wall = -math.inf
        self.timer = self.create_timer(p["loop_period"], self.step_once)
        self.go_on = self.create_guard_condition(self.step_once)
        if self.coordinator is not None:
            self.coordinator.beacon()  # sync is on: nodes that see this join

    def _load_world(self, p) -> None:
        """The vehicle (with its faults), the terrain, the start pose parameters and the model."""
        self.vehicle = load_vehicle(p["vehicle"])
        self.file_faults = self.vehicle.faults
        if p["faults"]:
            self.vehicle = self.vehicle.replace(faults=p["faults"])
        self.applied_faults = p["faults"]
        self.terrain = load_terrain(
            p["terrain"],
            height=None if p["terrain_height"] < 0 else p["terrain_height"],
            soil=p["soil"] or None,
        )
        # declared where the rover can stand; a start it cannot be placed at is refused
        declare_all(
            self, *start_pose_spec(self.vehicle, self.terrain, self.terrain.scenario.get("start", {}))
        )
        # arrive_radius 0: a cmd_aim destination never ends the run (the planner says arrived)
        self.ctrl = ControllerParams(
            dt=p["time_step"], max_time=1.0e6, traction_law=p["traction_law"], arrive_radius=0.0
        )
        compile_model(self.get_logger())
        self.sim = Simulator(self.vehicle, self.terrain, self.ctrl, batch=1)

    def _create_publishers(self, p) -> None:
        """Every state, sensor, latched and /tf publisher, and the rover's sensors."""
        self.pub_odom = self.create_publisher(Odometry, T.ODOM, qos.STATE_PUB)
        self.pub_truth = self.create_publisher(Odometry, T.TRUTH, qos.STATE_PUB)
        self.pub_imu = self.create_publisher(Imu, T.IMU, qos.STATE_PUB)
        self.pub_camera = self.create_publisher(PointCloud2, T.CAMERA_POINTS, qos.STATE_PUB)
        self.pub_camera_pose = self.create_publisher(PoseStamped, T.CAMERA_POSE, qos.STATE_PUB)
        self.localization = p["localization"] == "perfect"
        self.sensors = RoverSensors(
            self.sim,
            noise=p["sensor_noise"],
            seed=p["sensor_seed"],
            camera=CameraParams(
                view_angle=p["camera_view_angle"],
                horizon=p["camera_horizon"],
                resolution=p["camera_resolution"],
                width=p["camera_width"],
                height=p["camera_height"],
            ),
        )
        self.pub_pose = self.create_publisher(PoseStamped, T.POSE, qos.STATE_PUB)
        self.pub_joints = self.create_publisher(JointState, T.JOINT_STATES, qos.STATE_PUB)
        self.pub_tel = self.create_publisher(DiagnosticArray, T.TELEMETRY, qos.STATE_PUB)
        self.pub_model_state = self.create_publisher(DiagnosticArray, T.MODEL_STATE, qos.STATE_PUB)
        self.pub_markers = self.create_publisher(MarkerArray, T.MARKERS, qos.STATE_PUB)
        self.pub_terrain = self.create_publisher(PointCloud2, T.TERRAIN, qos.LATCHED)
        self.pub_map = self.create_publisher(OccupancyGrid, T.TERRAIN_MAP, qos.LATCHED)
        self.pub_clock = self.create_publisher(Clock, T.CLOCK, qos.CLOCK)
        self.pub_description = self.create_publisher(String, T.ROBOT_DESCRIPTION, qos.LATCHED)
        self.pub_mesh = self.create_publisher(Marker, T.TERRAIN_MESH, qos.LATCHED)
        self.pub_faults = self.create_publisher(String, T.FAULTS, qos.LATCHED)
        self.joints = robot_joints(self.vehicle)
        self.pub_tf = self.pub_tf_static = self.pub_physics = None
        if message_class(TF_TYPE) is not None:
            self.pub_tf = self.create_publisher(message_class(TF_TYPE), T.TF, qos.TF)
            self.pub_tf_static = self.create_publisher(message_class(TF_TYPE), T.TF_STATIC, qos.LATCHED)
        else:
            self.get_logger().info(f"/tf and /tf_static not published: {unavailable_reason(TF_TYPE)}")
        if message_class(PHYSICS_TYPE) is not None:
            self.pub_physics = self.create_publisher(message_class(PHYSICS_TYPE), T.PHYSICS, qos.STATE_PUB)
        else:
            self.get_logger().info(f"physics not published: {unavailable_reason(PHYSICS_TYPE)}")

    def _create_inputs(self, p) -> None:
        """The command subscriptions, the reset and pause services, the physics bag and /diagnostics."""
        self.commands = CommandCount()
        if p["cmd_vel_stamped"]:
            command_subscription(
                self, TwistStamped, T.CMD_VEL, lambda m: self.on_cmd_vel(m.twist), self.commands
            )
        else:
            command_subscription(self, Twist, T.CMD_VEL, self.on_cmd_vel, self.commands)
        command_subscription(self, Float64MultiArray, T.CMD_STEERING, self.on_cmd_steering, self.commands)
        command_subscription(self, Float64MultiArray, T.CMD_AIM, self.on_cmd_aim, self.commands)
        self.create_service(Trigger, "reset", self.on_reset)
        self.create_service(SetBool, "pause", self.on_pause)
        self.physics = None
        if p["physics_bag"]:
            self.physics = BagWriter(p["physics_bag"], custom_data={"writer": "rocker_bogie_sim simulator"})
            self.physics.add_topic(PHYSICS_TOPIC, PHYSICS_TYPE, [qos.to_bag_qos(qos.STATE_PUB)])
        self.pub_diag = self.create_publisher(DiagnosticArray, T.DIAGNOSTICS, qos.STATE_PUB)

    def _set_up_lockstep(self, p) -> None:
        """The simulated clock and, with ``sync`` on, the barrier's coordinator (ros/sync.py)."""
        self.clock = 0.0  # simulated time, s; monotonic across resets
        # lockstep (ros/sync.py): the barrier, and the world's time at the last round, ns
        self.lockstep = bool(p["sync"])
        # lockstep: what goes out once a round, before the tick (publish_held): topic ->
        # (publisher, the message's builder) of the last publication held back
        self.held: dict[str, tuple] = {}
        # publications counted before the tick, built and sent after it (lockstep): (send, build)
        self.deferred: list[tuple[Callable[[Any], None], Callable[[], Any]]] = []
        self.deferred_telemetry: int | None = None  # the index in deferred of telemetry's
        self.state_due = False  # lockstep: a forced state (reset, pause) goes out before the next tick
        self.coordinator: Coordinator | None = None
        self.world_ns = 0
        self.sync_target: int | None | object = OPEN
        self.state_topics = [
            self.resolve_topic_name(t) for t in (T.ODOM, T.POSE, T.JOINT_STATES, T.TF, T.PHYSICS)
        ]
        self.telemetry_topics = [self.resolve_topic_name(t) for t in (T.TELEMETRY, T.MARKERS)]
        self.truth_topic = self.resolve_topic_name(T.TRUTH)
        self.imu_topic, self.camera_topic, self.camera_pose_topic = (
            self.resolve_topic_name(t) for t in (T.IMU, T.CAMERA_POINTS, T.CAMERA_POSE)
        )
        if self.lockstep:
            self.coordinator = Coordinator(
                self,
                [n for n in p["sync_participants"] if n],
                p["sync_timeout"],
                on_change=lambda: self.go_on.trigger(),
            )
            self.coordinator.scan()  # every publication from here on is counted

    def _publish_latched(self, p) -> None:
        """The terrain (cloud, grid, mesh), the URDF, the faults and /tf_static, once."""
        self.pub_terrain.publish(cv.terrain_to_cloud(self.terrain, 0.0))
        self.pub_map.publish(cv.terrain_to_grid(self.terrain, 0.0))
        self.pub_mesh.publish(terrain_mesh_marker(self.terrain, 0.0, p["terrain_mesh_cells"]))
        self.pub_description.publish(String(data=robot_urdf(self.vehicle)))
        self.pub_faults.publish(String(data=faults_text(self.vehicle.faults)))
        if self.pub_tf_static is not None:
            self.pub_tf_static.publish(static_tf(self.vehicle, 0.0))

    # -- model -------------------------------------------------------------------------------
    def reset_model(self) -> None:
        x, y, yaw = (self.get_parameter(k).value for k in ("start_x", "start_y", "start_yaw"))
        status = self.sim.reset(x, y, yaw)
        if status[0] != RUNNING:
            raise RockerBogieError(
                f"the rover cannot be placed at start ({x:g}, {y:g}): {STATUS[int(status[0])]}"
            )
        self.sim.set_command(speed=0.0, curvature=0.0)
        self.model_t0 = self.clock  # the world's clock when the model's own time was zero
        self.sensors.reset()
        # the IMU and the camera sample on a grid of simulated time from here (the first model
        # step ending at or after each grid time), whoever subscribes when
        self.sensor_t0 = self.next_imu = self.next_camera = self.clock
        self.imu_k = self.camera_k = -1  # the grid index last sampled
        self.imu_time: float | None = None
        self.watchdog = CommandWatchdog()
        # the last accepted command: its topic (resolved) and its writer's sequence number
        self.command_from: tuple[str, int | None] | None = None
        self.last_pub = self.last_tel = -math.inf
        self.wall0, self.clock0 = time.monotonic(), self.clock
        self.achieved_rtf = 0.0

    def step_once(self) -> None:
        """The timer's callback: one lockstep call (``step_sync``) with sync on, else advance
        simulated time toward real_time_factor x the wall time since the last (re)start,
        stepping the model, and publish what is due."""
        if self.paused:
            return
        faults = self.get_parameter("faults").value
        if faults != self.applied_faults:  # validated when set
            self.sim.set_faults(faults or self.file_faults)
            self.vehicle, self.applied_faults = self.sim.vehicle, faults
            self.pub_faults.publish(String(data=faults_text(self.vehicle.faults)))
            self.get_logger().info(f"drive faults now: {faults or 'none'}")
        if self.coordinator is not None:
            self.step_sync()
            self.publish_diagnostics()
            return
        rtf = self.get_parameter("real_time_factor").value
        budget_end = time.monotonic() + 0.8 * self.get_parameter("loop_period").value + 0.02
        target = self.clock0 + rtf * (time.monotonic() - self.wall0) if rtf > 0 else math.inf
        start_clock = self.clock
        # at most half the command timeout per call: commands are taken between calls, so a
        # commander that answers every /clock update never finds its command timed out; the
        # guard condition calls again as soon as the executor has taken them
        advance_end = start_clock + 0.5 * self.get_parameter("command_timeout").value
        while self.clock < target and time.monotonic() < budget_end:
            if self.clock >= advance_end:
                self.go_on.trigger()
                break
            self.step_model(until=min(target, advance_end))
        if rtf <= 0:
            self.go_on.trigger()  # as fast as possible: on at once, after the executor's other work
        elif self.clock < target - rtf * 1.0:  # more than a wall second behind: stop catching up
            self.wall0, self.clock0 = time.monotonic(), self.clock
        self.measure_rtf(time.monotonic())
        self.pub_clock.publish(Clock(clock=cv.to_stamp(self.clock)))
        self.publish_diagnostics()

    # -- lockstep ------------------------------------------------------------------------------
    def step_sync(self) -> None:
        """One call of the lockstep loop (ros/sync.py): when every participant due has
        answered the round, advance the world to the next round's time (paced by
        real_time_factor; 0: at once) and announce it. Called by the timer and as soon as a
        participant answers; returns while the round is open or the pacing holds the world."""
        co = self.coordinator
        budget_end = time.monotonic() + 0.02  # then the executor takes what arrived
        while True:
            if self.sync_target is OPEN:
                if not co.ready():
                    return
                self.sync_target = co.next_time()
                self._pace_from_here()
            if not self._advance_world(self.sync_target, budget_end):
                return
            self.publish_held()
            if co.has_fresh() or self.state_due:  # a participant joined, a reset or a pause
                self.state_due = False
                self.publish_state(force=True)
            self.pub_clock.publish(Clock(clock=cv.to_stamp(seconds_of(self.world_ns))))
            co.tick(self.world_ns)
            self.sync_target = OPEN
            # the odometry's integration and the telemetry announced while the participants work
            self.sensors.flush()
            self.publish_deferred()
            self.measure_rtf(time.monotonic())
            if time.monotonic() > budget_end:
                self.go_on.trigger()
                return

    def _pace_from_here(self) -> None:
        """After a wait at the barrier the pacing starts again from the world's time (no
        catching up on time the world stood still)."""
        rtf = self.get_parameter("real_time_factor").value
        allowed = self.clock0 + rtf * (time.monotonic() - self.wall0)
        if rtf > 0 and allowed > seconds_of(self.world_ns) + 0.1 * rtf:
            self.wall0, self.clock0 = time.monotonic(), seconds_of(self.world_ns)

    def _advance_world(self, target_ns: int | None, budget_end: float) -> bool:
        """Step the model toward ``target_ns`` (None: nobody limits the world, a free-run
        chunk); True when the world got there, or stopped early at a publication that makes a
        participant due (then the world's time is that publication's); False when the
        pacing or the call's wall budget holds it (the next call goes on)."""
        end_ns = self.world_ns + FREE_RUN_NS if target_ns is None else target_ns
        rtf = self.get_parameter("real_time_factor").value
        limit_ns = end_ns
        if rtf > 0:
            limit_ns = min(end_ns, ns_of(self.clock0 + rtf * (time.monotonic() - self.wall0)))
        end = seconds_of(limit_ns)
        while True:
            running = self.sim.status[0] == RUNNING
            dt = float(self.sim.next_dt()[0]) if running else self.ctrl.dt
            if self.clock + dt > end + 1e-9:
                break
            if time.monotonic() > budget_end:
                self.go_on.trigger()
                return False
            published = self.step_model(until=end)
            if any(self.coordinator.wakes_on(t) for t in published):
                self.world_ns = max(self.world_ns, ns_of(self.clock))
                return True
        if limit_ns < end_ns:
            return False
        self.world_ns = end_ns
        return True

    def publish_diagnostics(self) -> None:
        """Wall-clock figures (the real-time factor reached; the barrier's state) on
        /diagnostics once a wall second: kept out of the state topics, which depend on
        simulated time alone."""
        wall = time.monotonic()
        if wall - self.diag_wall < 1.0:
            return
        self.diag_wall = wall
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name=f"{self.get_fully_qualified_name()}: simulator",
            hardware_id="rocker_bogie_sim",
            message="lockstep" if self.coordinator is not None else "paced by the wall clock",
        )
        values = {
            "real_time_factor": f"{self.achieved_rtf:.6g}",
            "real_time_factor_goal": f"{self.get_parameter('real_time_factor').value:g}",
            "time_s": f"{self.clock:.6f}",
            # how many ground-truth messages went out so far (in lockstep once a round while
            # only latest readers read it, else publish_rate a simulated second)
            "ground_truth_messages": str(messages_published(self.pub_truth)),
        }
        if self.coordinator is not None:
            b = self.coordinator.barrier
            values.update(
                round=str(b.round),
                waiting_for=",".join(b.waiting() if b.started else sorted(b.expected - b.ever)),
                **{k: str(v) for k, v in self.coordinator.status().items()},
            )
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(header=cv.header(self.clock, ""), status=[st])
        self.pub_diag.publish(msg)

    def measure_rtf(self, wall: float) -> None:
        """The real-time factor reached: simulated seconds over wall seconds across the last
        second or so of stepping calls (idle time between calls included)."""
        self.rtf_window.append((wall, self.clock))
        while len(self.rtf_window) > 2 and wall - self.rtf_window[1][0] >= 1.0:
            self.rtf_window.pop(0)
        w0, c0 = self.rtf_window[0]
        if wall - w0 > 0.05:
            self.achieved_rtf = (self.clock - c0) / (wall - w0)

    def step_model(self, until: float | None = None) -> list[str]:
        """Model steps, then the state messages that are due: one step, or with ``until`` (the
        world's simulated time, s) every step that ends by then and before the next
        publication or the watchdog falls due, in one compiled call (one step each while the
        physics is recorded, or the watchdog measures a stop). Once the run has ended (tipped,
        stalled...) the world's clock goes on without the model. Returns the topics published
        (``state_topics``, ``telemetry_topics``)."""
        self.check_command_age()
        running = self.sim.status[0] == RUNNING
        single = until is None or self.physics_wanted() or self.watchdog.measuring
        physics = []
        if running and single:
            self.sim.step()
            self.clock += float(self.sim.last_dt[0])
            self.watchdog.observe(self.clock, float(self.sim.totals.distance[0]), float(self.sim.speed[0]))
            if self.write_physics():
                physics = [self.state_topics[-1]]
        elif running:
            publish = self.last_pub + 1.0 / self.get_parameter("publish_rate").value
            if (
                not self.lockstep
                and time.monotonic() - self.pub_wall < 1.0 / self.get_parameter("max_publish_hz").value
            ):
                publish = math.inf  # no publication is allowed yet: step on to ``until``
            end = min(
                until,
                publish,
                self.watchdog.expires(self.get_parameter("command_timeout").value),
                self.next_imu if self.pub_imu.get_subscription_count() else math.inf,
                self.next_camera if self.pub_camera.get_subscription_count() else math.inf,
            )
            self.sim.step_until(end - self.model_t0, min_steps=1)
            self.clock = self.model_t0 + float(self.sim.time[0])
            self.watchdog.observe(self.clock, float(self.sim.totals.distance[0]), float(self.sim.speed[0]))
        elif until is None or self.lockstep:  # finished (tipped, stalled...): the clock goes on
            self.clock += self.ctrl.dt  # in fixed steps (lockstep: pacing never moves a publication)
        else:
            self.clock = max(self.clock + self.ctrl.dt, until)
        return physics + self.publish_state() + self.publish_sensors()

    def publish_state_now(self) -> None:
        """The state at once (a reset, a pause); in lockstep before the next tick instead: a
        message sent inside a round would overtake the one the round announced in a reader that
        keeps only the newest (``latest``), and that round would miss it."""
        if self.coordinator is not None:
            self.state_due = True
        else:
            self.publish_state(force=True)

    def publish_held(self) -> None:
        """In lockstep, before a round's tick: the newest ground truth, joint states and model
        state that ``publish_state`` held back (each read by latest readers only)."""
        held, self.held = self.held, {}
        for pub, build in held.values():
            pub.publish(build())

    def _publish_or_hold(self, pub, build: Callable[[], Any], hold: bool) -> bool:
        """Publish ``build()`` on ``pub`` now, or with ``hold`` (lockstep) while only latest
        readers read it (``Coordinator.newest_only``) keep ``build`` for ``publish_held`` instead;
        a message sent now is newer than one held, which is dropped. True when sent now."""
        if hold and self.coordinator.newest_only(pub):
            self.held[pub.topic_name] = (pub, build)
            return False
        self.held.pop(pub.topic_name, None)
        pub.publish(build())
        return True

    def publish_sensors(self) -> list[str]:
        """The IMU's sample and the camera's frame where they are due (``imu_rate``,
        ``camera_rate`` per simulated second) and someone subscribes. Returns the topics."""
        out = []
        if self.pub_imu.get_subscription_count():
            period = 1.0 / self.get_parameter("imu_rate").value
            k = self._grid_index(period)
            if k > self.imu_k:
                dt = 0.0 if self.imu_time is None else self.clock - self.imu_time
                # after samples nobody took (or none yet) the angular velocity has no estimate
                self.pub_imu.publish(imu_message(self.sensors, self.clock, dt, max_gap=1.5 * period))
                self.imu_time, self.imu_k = self.clock, k
                out.append(self.imu_topic)
            self.next_imu = self.sensor_t0 + (k + 1) * period
        if self.pub_camera.get_subscription_count():
            period = 1.0 / self.get_parameter("camera_rate").value
            k = self._grid_index(period)
            if k > self.camera_k:
                self.pub_camera.publish(camera_cloud(self.sensors.camera_frame(), self.clock))
                self.pub_camera_pose.publish(camera_pose(self.sensors, self.sensors.truth(), self.clock))
                self.camera_k = k
                out += [self.camera_topic, self.camera_pose_topic]
            self.next_camera = self.sensor_t0 + (k + 1) * period
        return out

    def _grid_index(self, period: float) -> int:
        """The last grid time (``sensor_t0`` + k ``period``) at or before now: k."""
        return int(math.floor((self.clock - self.sensor_t0) / period + 1e-9))

    def advance(self, seconds: float, after_step: Callable[[], None] | None = None) -> float:
        """Advance simulated time by exactly ``seconds`` (s), however long that takes in wall
        time: the hook for tests that step the simulator themselves (rocker_bogie_sim.testing).

        The first call stops the wall-clock timer; from then on only ``advance`` moves time.
        The model takes its own steps (``Simulator.next_dt`` for the current speed, 0.005-0.05 s) while
        the next one ends at or before the new time, so the state never runs ahead of it; the
        remainder carries over to the next call. State messages go out as they fall due, each
        publication followed by /clock; ``after_step()`` runs after every model step (a harness
        lets its other nodes take what was published there). While paused (the ``pause``
        service) nothing moves and the call returns at once. Returns the simulated time, s.
        """
        if (
            isinstance(seconds, bool)
            or not isinstance(seconds, (int, float))
            or not math.isfinite(seconds)
            or seconds < 0
        ):
            raise ValueError(f"advance seconds = {seconds!r}: must be a finite number >= 0")
        if getattr(self, "advanced_to", None) is None:
            self.timer.cancel()
            self.advanced_to = self.clock
        if self.paused:
            return self.advanced_to
        self.advanced_to += float(seconds)
        while True:
            running = self.sim.status[0] == RUNNING
            dt = float(self.sim.next_dt()[0]) if running else self.ctrl.dt
            if self.clock + dt > self.advanced_to + 1e-9:
                break
            published = self.last_pub
            self.step_model()
            if self.last_pub != published:
                self.pub_clock.publish(Clock(clock=cv.to_stamp(self.clock)))
            if after_step is not None:
                after_step()
        self.pub_clock.publish(Clock(clock=cv.to_stamp(self.advanced_to)))
        return self.advanced_to

    @property
    def braked(self) -> bool:
        """True once the watchdog has set the speed goal to zero (or before any command)."""
        return self.watchdog.braking

    def check_command_age(self) -> None:
        """Before every model step: brake once the last command is older than
        ``command_timeout``. In lockstep a command whose writer holds it (``ros.sync``'s
        ``holds``: the path planner's) does not age while the writer is in the barrier."""
        if self.coordinator is not None:
            held = self.command_from is not None and self.coordinator.holds(*self.command_from)
            self.watchdog.hold(held, self.clock, float(self.sim.totals.distance[0]))
        if self.watchdog.expired(self.clock, self.get_parameter("command_timeout").value):
            self.sim.set_command(speed=0.0, curvature=0.0)
            self.get_logger().info("command timed out: braking")

    def physics_wanted(self) -> bool:
        """Whether every model step is to be written (``physics_bag``, or ``physics`` subscribers)."""
        return self.physics is not None or (
            self.pub_physics is not None and self.pub_physics.get_subscription_count() > 0
        )

    def write_physics(self) -> bool:
        """This step as PhysicsStep into ``physics_bag`` and on ``physics`` (the same bytes),
        where either wants it; True if it went out on ``physics``."""
        live = self.pub_physics is not None and self.pub_physics.get_subscription_count() > 0
        if self.physics is None and not live:
            return False
        rec = self._record()
        pts = self.sim.contact.point
        soils = [self.terrain.soil_name(int(k)) for k in self.terrain.soil_at(pts[0, :, 0], pts[0, :, 1])]
        data = physics_step_cdr(
            rec, rec["quaternion"], pts, soils, float(self.sim.last_dt[0]), STATUS[int(self.sim.status[0])]
        )
        if self.physics is not None:
            self.physics.write(PHYSICS_TOPIC, data, int(round(self.clock * 1e9)))
        if live:
            self.pub_physics.publish(data)
        return live

    def destroy_node(self):
        if self.physics is not None:
            self.physics.close()
            self.physics = None
        return super().destroy_node()

    # -- publishing ------------------------------------------------------------------------
    def publish_period(self) -> float:
        """Simulated seconds between state publications (1 / ``publish_rate``)."""
        return 1.0 / self.get_parameter("publish_rate").value

    def _record(self):
        """The model's record now (``rover_state.RECORD_T``, leading (1,) axis) at the node's clock, as a
        plain structured array: a recarray's field look-ups cost several times as much."""
        rec = self.sim.record(as_dict=False).view(np.ndarray)
        rec["time"] = self.clock
        return rec

    def publish_state(self, force: bool = False) -> list[str]:
        """odom and joint_states when due (``publish_rate`` per simulated second), with pose and
        /tf while someone subscribes to them; telemetry too when it is due (``telemetry_rate``),
        with markers while someone subscribes; on wall time, at most ``max_publish_hz`` a wall
        second. Returns the topics published."""
        rate = self.get_parameter("publish_rate").value
        tel_rate = self.get_parameter("telemetry_rate").value
        if not force and self.clock - self.last_pub < 1.0 / rate - 1e-9:
            return []
        wall = time.monotonic()
        # on wall time (not stepped by ``advance`` and not in lockstep): publications are capped
        paced_by_advance = getattr(self, "advanced_to", None) is not None
        paced = not paced_by_advance and not self.lockstep
        if not force and paced and wall - self.pub_wall < 1.0 / self.get_parameter("max_publish_hz").value:
            return []
        self.pub_wall = wall
        rec = self._record()
        quat = rec["quaternion"]
        published = [self.state_topics[2], self.truth_topic]
        # in lockstep, the ground truth, joints and model state that only latest readers read go
        # out once a round (the newest, before the tick: publish_held)
        hold = self.lockstep and not force and self.coordinator is not None and not paced_by_advance
        if not force:  # on its schedule: a forced state (a join, a pause) leaves the integration be
            # in lockstep integrated after the round's tick (step_sync), unless read before
            self.sensors.update_odometry(rec, defer=hold)
        if not self._publish_or_hold(self.pub_truth, lambda: cv.odometry(rec, quat), hold):
            published.remove(self.truth_topic)
        # the wheel odometry is integrated on its schedule whoever listens; sent while someone does
        truth = None  # the sensors' view of the truth, for the topics that need it
        if self.pub_odom.get_subscription_count():
            truth = self.sensors.truth(rec)
            self.pub_odom.publish(wheel_odometry(self.sensors, truth, self.clock, self.publish_period()))
            published.append(self.state_topics[0])
        if not self._publish_or_hold(self.pub_joints, lambda: cv.joint_state(rec), hold):
            published.remove(self.state_topics[2])
        if self.pub_model_state.get_subscription_count():  # for the planner's look-ahead requests
            state = ModelState(self.clock, state_bytes(self.sim.state[0]), STATE_LAYOUT)
            self._publish_or_hold(self.pub_model_state, state.to_msg, hold)
        # display topics, dear to build: only while someone listens (as /physics)
        if self.pub_pose.get_subscription_count():
            self.pub_pose.publish(cv.pose_stamped(rec, quat))
            published.append(self.state_topics[1])
        if self.pub_tf is not None and self.pub_tf.get_subscription_count():
            truth = truth or self.sensors.truth(rec)
            base = sensor_transforms(self.sensors, truth, self.clock, self.localization)
            self.pub_tf.publish(state_tf(self.joints, rec, quat, base=base))
            published.append(self.state_topics[3])
        self.last_pub = self.clock
        if force or (
            self.clock - self.last_tel >= 1.0 / tel_rate - 1e-9
            and (not paced or wall - self.tel_wall >= 5.0 / self.get_parameter("max_publish_hz").value)
        ):
            self.last_tel, self.tel_wall = self.clock, wall
            published += self.publish_telemetry(rec, quat, later=hold)
        return published

    def publish_deferred(self) -> None:
        """The publications counted before a tick and left for after it (``publish_telemetry``'s
        ``later``), in order."""
        deferred, self.deferred = self.deferred, []
        self.deferred_telemetry = None
        for send, build in deferred:
            try:
                msg = build()
            except Exception as exc:  # noqa: BLE001 - announced: something must go out
                self.get_logger().error(f"telemetry not built ({exc!r}): an empty one sent instead")
                msg = DiagnosticArray(header=cv.header(self.clock, cv.BASE_FRAME))
            send(msg)

    def publish_telemetry(self, rec, quat, later: bool = False) -> list[str]:
        """telemetry from the record ``rec`` (quaternion ``quat``), with markers while someone
        subscribes to them; returns the topics published. ``later`` (lockstep, no markers
        wanted): the message is counted now, announced by the next tick, and built and sent
        after it (``publish_deferred``), while the participants work."""
        ev = int(self.sim.events[0])
        events = [name for name, bit in EVENTS.items() if ev & bit]
        pts = np.array(self.sim.state.contact["point"])  # (B, 6, 3), as ``Simulator.contact``'s
        ter = self.terrain
        soils = lambda: [ter.soil_name(int(s)) for s in ter.soil_at(pts[0, :, 0], pts[0, :, 1])]  # noqa: E731
        status = "paused" if self.paused else STATUS[int(self.sim.status[0])]
        extra = {
            "stability_margin_m": float(self.sim.stability_margin()[0]),
            **self.commands.as_dict(),
            **self.watchdog.telemetry(),
            "max_roll_rad": float(self.sim.totals.max_roll[0]),
            "max_pitch_rad": float(self.sim.totals.max_pitch[0]),
            "not_converged_steps": int(self.sim.totals.not_converged[0]),
            "rate_limited_steps": int(self.sim.totals.rate_limited[0]),
            "faults": faults_text(self.vehicle.faults),
            **cv.window_values(self.sim.feature_window(0)),
            **(self.coordinator.status() if self.coordinator is not None else {}),
        }
        markers = self.pub_markers.get_subscription_count() > 0
        if later and not markers:
            build = lambda: cv.telemetry(rec, status, events, soils(), pts, extra)  # noqa: E731
            k = self.deferred_telemetry
            if k is not None and self.coordinator.newest_only(self.pub_tel):
                # every reader keeps only the newest: the one counted for this tick is this one
                self.deferred[k] = (self.deferred[k][0], build)
            else:
                self.deferred_telemetry = len(self.deferred)
                self.deferred.append((publish_later(self.pub_tel), build))
        else:
            self.publish_deferred()  # what was counted before goes first
            self.pub_tel.publish(cv.telemetry(rec, status, events, soils(), pts, extra))
        published = [self.telemetry_topics[0]]
        if markers:
            v = self.vehicle
            body = (v.body_length, v.body_width, v.body_height)
            forces = rec["normal_force"]
            self.pub_markers.publish(
                cv.rover_markers(self.sim.kin, pts, forces, quat, self.clock, v.r, v.w_t, body)
            )
            published.append(self.telemetry_topics[1])
        return published

    # -- commands ----------------------------------------------------------------------------
    @property
    def rejected(self) -> int:
        return self.commands.rejected

    def _reject(self, what: str) -> None:
        """Count and log a refused command; the last accepted one is held no longer (it ages
        from now: the writer meant it to be replaced)."""
        self.commands.reject(self.get_logger(), what)
        self.command_from = None

    def _accept(self, topic: str, **cmd) -> None:
        """Take the command ``cmd`` (the model's ``set_command`` fields) that came on ``topic``
        (relative name; in lockstep its writer may hold it: ``check_command_age``)."""
        # a subnormal value (|x| < 2.2e-308) is zero for the rover, and the model's geometry
        # overflows on it
        cmd = {k: 0.0 if abs(v) < sys.float_info.min else v for k, v in cmd.items()}
        try:
            self.sim.set_command(**cmd)
        except RockerBogieError as exc:
            self._reject(str(exc))
            return
        self.watchdog.command(self.clock, float(self.sim.totals.distance[0]))
        self.command_from = (self.resolve_topic_name(topic), self.commands.last_seq)
        moving = cmd.get("speed", 0.0) > 0.0 or cmd.get("yaw_rate", 0.0) != 0.0
        if moving and self.sim.status[0] == STALLED:
            # a stall is the controller's judgement (no progress for stall_time), not damage:
            # a command to drive on restarts the run where the rover is, on the world's clock
            self.sim.unstall()
            self.model_t0 = self.clock - float(self.sim.time[0])
            self.get_logger().info(f"the stalled rover drives again at t = {self.clock:.3f} s")

    def on_cmd_vel(self, msg: Twist) -> None:
        """linear.x forward speed (m/s, >= 0), angular.z yaw rate (rad/s); zero speed with a
        yaw rate turns in place (``commands.velocity_goal``)."""
        vmax, wmax = self.get_parameter("max_speed").value, self.get_parameter("max_yaw_rate").value
        try:
            goal = goals.velocity_goal(msg.linear.x, msg.angular.z, vmax, wmax)
        except CommandRefused as exc:
            return self._reject(str(exc))
        self._accept(T.CMD_VEL, **goal)

    def on_cmd_steering(self, msg: Float64MultiArray) -> None:
        """[forward speed m/s, wheel one's steering angle rad] (``commands.steering_goal``)."""
        try:
            goal = goals.steering_goal(msg.data, self.get_parameter("max_speed").value, self.ctrl.max_steer)
        except CommandRefused as exc:
            return self._reject(str(exc))
        self._accept(T.CMD_STEERING, **goal)

    def on_cmd_aim(self, msg: Float64MultiArray) -> None:
        """[forward speed m/s, x m, y m]: wheel one steered at the point (x, y) of the map by the
        model's own law at every model step (Eq. 2.5-2.6, Mode.DESTINATION), as the look-ahead
        drives its rovers (``commands.aim_goal``)."""
        try:
            v, point = goals.aim_goal(msg.data, self.get_parameter("max_speed").value, self.terrain)
            self.sim.set_destination(point)
        except RockerBogieError as exc:  # a CommandRefused too
            return self._reject(str(exc))
        self._accept(T.CMD_AIM, speed=0.0 if abs(v) < sys.float_info.min else v)

    def on_reset(self, request, response):
        try:
            self.reset_model()
        except RockerBogieError as exc:
            response.success, response.message = False, str(exc)
            return response
        self.publish_state_now()
        response.success, response.message = True, f"reset to the start pose at t = {self.clock:.3f} s"
        return response

    def on_pause(self, request, response):
        if request.data == self.paused:
            response.success, response.message = True, "already " + ("paused" if self.paused else "running")
            return response
        self.paused = bool(request.data)
        if not self.paused:
            self.wall0, self.clock0 = time.monotonic(), self.clock
        self.publish_state_now()
        response.success, response.message = True, "paused" if self.paused else "resumed"
        return response


def main(args=None) -> int:
    return run_node(SimulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
