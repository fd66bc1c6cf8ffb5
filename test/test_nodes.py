"""Each node alone on a pub/sub harness (test/conftest.py): inputs in, outputs checked, bad
parameters and commands refused while the node keeps running. Bounded waits, no sleeps."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from rocker_bogie_sim.errors import TerrainError
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.nodes.path_planner import PathPlannerNode
from rocker_bogie_sim.nodes.simulator import SimulatorNode
from rocker_bogie_sim.nodes.traversability import TraversabilityNode
from rocker_bogie_sim.ros import conversions as cv, qos
from rocker_bogie_sim.ros.protocol import (
    LookaheadRequest,
    PlannerState,
    PlannerStatus,
    RoverStatus,
    Telemetry,
    VerdictRow,
    verdict_rows,
    verdicts_msg,
)
from rocker_bogie_sim.ros.sync import Participant


class Inbox:
    """The last message and a count per topic."""

    def __init__(self, node, spec):
        self.last, self.count = {}, {}
        for topic, (typ, profile) in spec.items():
            self.count[topic] = 0
            node.create_subscription(typ, topic, self._cb(topic), profile)

    def _cb(self, topic):
        def cb(msg):
            self.last[topic] = msg
            self.count[topic] += 1

        return cb


def rover_values(tel: DiagnosticArray):
    return Telemetry.from_msg(tel).rover


def planner_status(inbox) -> PlannerStatus | None:
    """The planner's last status, or None before the first."""
    msg = inbox.last.get("planner/status")
    return None if msg is None else PlannerStatus.from_msg(msg)


def planner_state(inbox) -> PlannerState | None:
    status = planner_status(inbox)
    return None if status is None else status.state


# -- simulator ----------------------------------------------------------------------------


@pytest.fixture
def sim_node(harness):
    node = harness.add(
        SimulatorNode(**harness.kw(terrain="flat", real_time_factor=50.0, start_x=1.5, start_y=2.5))
    )
    probe = harness.node("probe")
    inbox = Inbox(
        probe,
        {
            "odom": (Odometry, qos.STATE_SUB),
            "joint_states": (JointState, qos.STATE_SUB),
            "telemetry": (DiagnosticArray, qos.STATE_SUB),
        },
    )
    pub_vel = probe.create_publisher(Twist, "cmd_vel", qos.COMMAND)
    pub_steer = probe.create_publisher(Float64MultiArray, "cmd_steering", qos.COMMAND)
    assert harness.spin_until(
        lambda: (
            pub_vel.get_subscription_count()
            and pub_steer.get_subscription_count()
            and inbox.count["odom"]
            and inbox.count["telemetry"]
        )
    )
    return node, probe, inbox, pub_vel, pub_steer


def test_simulator_publishes_state_terrain_and_clock(harness, sim_node):
    node, probe, inbox, *_ = sim_node
    late = Inbox(
        probe,
        {
            "terrain": (PointCloud2, qos.LATCHED),
            "terrain/map": (OccupancyGrid, qos.LATCHED),
            "/clock": (__import__("rosgraph_msgs.msg").msg.Clock, qos.CLOCK),
        },
    )
    assert harness.spin_until(lambda: all(late.count.values()))  # latched: received though subscribed late
    t = cv.cloud_to_terrain(late.last["terrain"])
    assert np.array_equal(t.heights, load_terrain("flat").heights)
    od = inbox.last["odom"]
    assert od.header.frame_id == "odom" and od.child_frame_id == "base_link"
    rest = Simulator(load_vehicle("rocky3"), load_terrain("flat"))
    rest.reset(1.5, 2.5, 0.0)  # the same rest state as the model's: tires compressed under the weight
    assert od.pose.pose.position.z == pytest.approx(float(rest.config.z[0]), abs=1e-4)  # a few steps at rest
    js = inbox.last["joint_states"]
    assert list(js.name) == cv.JOINT_NAMES and all(
        abs(a) < 0.02 for a in js.position[:4]
    )  # tires compressed unevenly
    tel = inbox.last["telemetry"]
    assert [s.name for s in tel.status][:2] == ["rover", "wheel/front_left"]
    weight = sum(w.normal_force_N for w in Telemetry.from_msg(tel).wheels.values())
    sim = Simulator(load_vehicle("rocky3"), load_terrain("flat"))
    assert weight == pytest.approx(sim.m_t * sim.vehicle.g, rel=0.01)  # forces sum to the weight at rest


def test_cmd_vel_drives_nan_is_rejected_and_a_stale_command_brakes(harness, sim_node):
    node, probe, inbox, pub_vel, _ = sim_node
    x0 = inbox.last["odom"].pose.pose.position.x
    go = Twist()
    go.linear.x = 0.05

    # keep commanding until the speed is in the goal band
    def moving():
        pub_vel.publish(go)
        return inbox.last["odom"].twist.twist.linear.x > 0.045

    assert harness.spin_until(moving, timeout=30)
    assert inbox.last["odom"].pose.pose.position.x > x0
    bad = Twist()
    bad.linear.x = math.nan
    pub_vel.publish(bad)
    rev = Twist()
    rev.linear.x = -0.05
    pub_vel.publish(rev)
    assert harness.spin_until(lambda: rover_values(inbox.last["telemetry"]).rejected_commands >= 2)
    # the bad ones never reached the model: its goal is the last good one, or the timeout's brake
    assert node.sim.cmd.speed_min[0] in (0.0, 0.05)
    # no more commands: after command_timeout (1 s simulated) the rover brakes to a stop
    assert harness.spin_until(
        lambda: node.braked and inbox.last["odom"].twist.twist.linear.x < 0.005, timeout=30
    )
    assert rover_values(inbox.last["telemetry"]).status is RoverStatus.RUNNING  # held still, not stalled


def test_cmd_steering_sets_wheel_one_and_malformed_ones_are_rejected(harness, sim_node):
    node, probe, inbox, _, pub_steer = sim_node
    assert harness.spin_until(
        lambda: (
            pub_steer.publish(Float64MultiArray(data=[0.05, 0.3]))
            or abs(inbox.last["joint_states"].position[4] - 0.3) < 1e-6
        )
    )
    n0 = node.rejected
    pub_steer.publish(Float64MultiArray(data=[0.05]))
    pub_steer.publish(Float64MultiArray(data=[0.05, 2.0]))
    pub_steer.publish(Float64MultiArray(data=[math.inf, 0.0]))
    assert harness.spin_until(lambda: node.rejected >= n0 + 3)
    assert node.sim.cmd.wheel_one[0] == pytest.approx(0.3)


def test_reset_and_pause_services(harness, sim_node):
    node, probe, inbox, pub_vel, _ = sim_node
    go = Twist()
    go.linear.x = 0.05
    assert harness.spin_until(
        lambda: pub_vel.publish(go) or inbox.last["odom"].pose.pose.position.x > 1.52, timeout=30
    )
    pause = probe.create_client(SetBool, "pause")
    reset = probe.create_client(Trigger, "reset")
    assert harness.spin_until(lambda: pause.service_is_ready() and reset.service_is_ready())
    fut = pause.call_async(SetBool.Request(data=True))
    assert harness.spin_until(fut.done) and fut.result().success
    clock = node.clock
    harness.spin_until(lambda: False, timeout=0.3)  # a bounded stretch of spinning while paused
    assert node.clock == clock
    fut = pause.call_async(SetBool.Request(data=False))
    assert harness.spin_until(fut.done) and fut.result().message == "resumed"
    fut = reset.call_async(Trigger.Request())
    assert harness.spin_until(fut.done) and fut.result().success
    assert node.sim.config.x[0] == pytest.approx(1.5, abs=1e-6)
    assert node.clock >= clock  # simulated time never runs backwards


@pytest.mark.parametrize(
    "params, match",
    [
        ({"real_time_factor": -1.0}, "real_time_factor"),
        ({"time_step": 5.0}, "time_step"),
        ({"terrain": "flat", "start_x": 40.0}, "start_x"),
        ({"publish_rate": math.nan}, "publish_rate"),
    ],
)
def test_simulator_bad_parameters_fail_at_start_naming_them(harness, params, match):
    with pytest.raises(ValueError, match=match):
        SimulatorNode(**harness.kw(**params))


def test_unknown_terrain_fails_clearly(harness):
    with pytest.raises(TerrainError, match="unknown terrain 'nowhere'"):
        SimulatorNode(**harness.kw(terrain="nowhere"))


def test_parameter_set_at_run_time_is_checked(harness, sim_node):
    node = sim_node[0]
    res = node.set_parameters([Parameter("real_time_factor", value=5000.0)])
    assert not res[0].successful
    res = node.set_parameters([Parameter("real_time_factor", value=math.nan)])
    assert not res[0].successful and "real_time_factor" in res[0].reason
    assert node.get_parameter("real_time_factor").value == 50.0


# -- path planner ---------------------------------------------------------------------------


def fake_odom(x, y, yaw, z=0.1524):
    od = Odometry()
    od.header.frame_id = "map"
    od.pose.pose.position.x, od.pose.pose.position.y, od.pose.pose.position.z = x, y, z
    od.pose.pose.orientation = cv.yaw_quaternion(yaw)
    return od


@pytest.fixture
def planner(harness):
    node = harness.add(
        PathPlannerNode(
            **harness.kw(horizon=2.0, view_angle_deg=90.0, central_tendency=0.1, direct_goal_distance=0.0)
        )
    )
    world = harness.node("world")
    terrain_pub = world.create_publisher(PointCloud2, "terrain", qos.LATCHED)
    terrain_pub.publish(cv.terrain_to_cloud(load_terrain("hill_ahead")))
    odom_pub = world.create_publisher(Odometry, "ground_truth/odom", qos.STATE_PUB)
    goal_pub = world.create_publisher(PoseStamped, "goal_pose", qos.COMMAND)
    verdict_pub = world.create_publisher(DiagnosticArray, "traversability/verdicts", qos.COMMAND)
    inbox = Inbox(
        world,
        {
            "planner/status": (String, qos.LATCHED),
            "traversability/request": (DiagnosticArray, qos.COMMAND),
            "cmd_aim": (Float64MultiArray, qos.COMMAND),
            "planner/intermediate_point": (__import__("geometry_msgs.msg").msg.PointStamped, qos.LATCHED),
        },
    )
    assert harness.spin_until(
        lambda: (
            node.planner is not None
            and goal_pub.get_subscription_count()
            and odom_pub.get_subscription_count()
            and verdict_pub.get_subscription_count()
        )
    )
    return node, world, odom_pub, goal_pub, verdict_pub, inbox


def goal(x, y, frame="map"):
    g = PoseStamped()
    g.header.frame_id = frame
    g.pose.position.x, g.pose.position.y = x, y
    g.pose.orientation.w = 1.0
    return g


def answer(request: DiagnosticArray, ok) -> DiagnosticArray:
    """A traversability answer with only the verdicts: each candidate ok, or tipped."""
    return verdicts_msg(
        [VerdictRow(ok=good, reason="ok" if good else "tipped") for good in ok], request.header
    )


def candidates(request: DiagnosticArray) -> tuple[np.ndarray, np.ndarray]:
    """A request's candidate points (K, 2) and ray headings (K,)."""
    req = LookaheadRequest.from_msg(request)
    return np.array(req.targets), np.array(req.headings)


def test_planner_refuses_a_goal_off_the_map(harness, planner):
    node, world, odom_pub, goal_pub, _, inbox = planner
    goal_pub.publish(goal(12.0, 2.5))
    assert harness.spin_until(lambda: planner_state(inbox) is PlannerState.REFUSED)
    assert (
        "off the map" in planner_status(inbox).detail
        and "x must be in [0, 8]" in planner_status(inbox).detail
    )
    goal_pub.publish(goal(3.0, 2.5, frame="base_link"))
    assert harness.spin_until(
        lambda: planner_status(inbox) == PlannerStatus(PlannerState.REFUSED, "frame 'base_link' is not 'map'")
    )


def test_planner_asks_traversability_then_goes_around_the_hill_fig_4_17(harness, planner):
    node, world, odom_pub, goal_pub, verdict_pub, inbox = planner
    goal_pub.publish(goal(6.5, 2.5))
    assert harness.spin_until(
        lambda: odom_pub.publish(fake_odom(2.7, 2.5, 0.0)) or inbox.count["traversability/request"] > 0
    )
    req = inbox.last["traversability/request"]
    start = LookaheadRequest.from_msg(req)
    assert len(start.targets) == 19 and start.start == pytest.approx((2.7, 2.5, 0.0))  # from the rover
    assert harness.spin_until(lambda: "cmd_aim" in inbox.last)
    assert inbox.last["cmd_aim"].data[0] == 0.0  # held still while the look-ahead runs
    pts, hd = candidates(req)
    direct = int(np.argmin(np.abs(hd)))
    ok = [True] * len(hd)
    verdict_pub.publish(answer(req, ok))
    assert harness.spin_until(
        lambda: planner_state(inbox) is PlannerState.FOLLOWING and "planner/intermediate_point" in inbox.last
    )
    p = inbox.last["planner/intermediate_point"].point
    assert math.hypot(p.x - 4.0, p.y - 2.5) > 0.75  # not over the hill (radius 0.8 m)
    assert abs(math.degrees(math.atan2(p.y - 2.5, p.x - 2.7))) > 20
    assert harness.spin_until(
        lambda: (
            odom_pub.publish(fake_odom(2.7, 2.5, 0.0)) or inbox.last["cmd_aim"].data[0] == pytest.approx(0.05)
        )
    )
    # wheel one aimed at the chosen ray's aim point (Eq. 4.45), which the simulator steers at
    speed, ax, ay = inbox.last["cmd_aim"].data
    assert any(math.hypot(ax - x, ay - y) < 1e-9 for x, y in pts)
    assert inbox.count["traversability/request"] == 1 and direct == 9


def test_planner_never_takes_a_vetoed_ray_and_stops_when_none_is_safe(harness, planner):
    node, world, odom_pub, goal_pub, verdict_pub, inbox = planner
    goal_pub.publish(goal(6.5, 2.5))
    assert harness.spin_until(
        lambda: odom_pub.publish(fake_odom(1.0, 2.5, 0.0)) or inbox.count["traversability/request"] > 0
    )
    req = inbox.last["traversability/request"]
    _, hd = candidates(req)
    ok = [abs(h) > 0.3 for h in hd]  # the straight rays judged unsafe
    verdict_pub.publish(answer(req, ok))
    assert harness.spin_until(
        lambda: planner_state(inbox) is PlannerState.FOLLOWING and "planner/intermediate_point" in inbox.last
    )
    p = inbox.last["planner/intermediate_point"].point
    assert abs(math.atan2(p.y - 2.5, p.x - 1.0)) > 0.3
    # a new goal's scans in which nothing is safe (the planner's view, then the wider recovery
    # views, 180 and 360 deg) stop the rover, with the reasons
    goal_pub.publish(goal(6.5, 2.6))
    for n in (2, 3, 4):
        assert harness.spin_until(
            lambda: odom_pub.publish(fake_odom(1.0, 2.5, 0.0)) or inbox.count["traversability/request"] >= n
        )
        req = inbox.last["traversability/request"]
        verdict_pub.publish(answer(req, [False] * len(candidates(req)[1])))
    assert harness.spin_until(lambda: planner_state(inbox) is PlannerState.STOPPED)
    assert "no safe ray" in planner_status(inbox).detail and "tipped" in planner_status(inbox).detail
    assert harness.spin_until(
        lambda: odom_pub.publish(fake_odom(1.0, 2.5, 0.0)) or inbox.last["cmd_aim"].data[0] == 0.0
    )


def test_planner_bad_parameters_fail_at_start(harness):
    with pytest.raises(ValueError, match="horizon"):
        PathPlannerNode(**harness.kw(horizon=0.0))


# -- traversability ---------------------------------------------------------------------------


def test_traversability_rejects_a_tipping_candidate_and_accepts_a_flat_one(harness):
    node = harness.add(
        TraversabilityNode(
            **harness.kw(max_roll=1.6, max_pitch=1.6, allow_side_lift=True, allow_interference=True)
        )
    )
    world = harness.node("world")
    tp = world.create_publisher(PointCloud2, "terrain", qos.LATCHED)
    tp.publish(cv.terrain_to_cloud(load_terrain("hill_one_side", height=0.2)))
    req_pub = world.create_publisher(DiagnosticArray, "traversability/request", qos.COMMAND)
    inbox = Inbox(
        world,
        {
            "traversability/verdicts": (DiagnosticArray, qos.COMMAND),
            "traversability/costmap": (OccupancyGrid, qos.LATCHED),
        },
    )
    assert harness.spin_until(lambda: node.terrain is not None and req_pub.get_subscription_count())
    assert node.odom_sub is None  # the request brings the rover's state: odometry is not read
    points = ((4.2, 2.5), (3.0, 1.2))
    req = LookaheadRequest(3_250_000_000, (1.8, 2.5, 0.0), 0.0, points, (0.0, -0.9)).to_msg()
    req_pub.publish(req)
    assert harness.spin_until(
        lambda: inbox.count["traversability/verdicts"] and inbox.count["traversability/costmap"], timeout=120
    )
    out = inbox.last["traversability/verdicts"]
    assert out.header.stamp == req.header.stamp
    rows = verdict_rows(out)
    assert (rows[0].ok, rows[0].reason) == (False, "tipped") and out.status[0].level == DiagnosticStatus.ERROR
    assert rows[1].ok and rows[1].reason == "ok" and out.status[1].level == DiagnosticStatus.OK
    assert [r.target for r in rows] == [
        pytest.approx((4.2, 2.5)),
        pytest.approx((3.0, 1.2)),
    ]  # in request order
    grid = inbox.last["traversability/costmap"]
    assert 100 in grid.data and -1 in grid.data
    assert rows[0].start_x_m == 1.8 and rows[0].start_time_s == 3.25 and rows[0].latency_s == 0.0


def test_traversability_judges_an_older_pose_array_request_from_odometry(harness):
    node = harness.add(TraversabilityNode(**harness.kw()))
    world = harness.node("world")
    tp = world.create_publisher(PointCloud2, "terrain", qos.LATCHED)
    tp.publish(cv.terrain_to_cloud(load_terrain("flat")))
    odom_pub = world.create_publisher(Odometry, "ground_truth/odom", qos.STATE_PUB)
    req_pub = world.create_publisher(PoseArray, "traversability/candidates", qos.COMMAND)
    inbox = Inbox(world, {"traversability/verdicts": (DiagnosticArray, qos.COMMAND)})
    assert harness.spin_until(lambda: node.terrain is not None and req_pub.get_subscription_count())
    req_pub.publish(cv.candidates_msg(np.array([[3.0, 2.5]]), np.array([0.0]), 1.0))
    assert harness.spin_until(
        lambda: odom_pub.publish(fake_odom(1.5, 2.5, 0.0)) or inbox.count["traversability/verdicts"],
        timeout=120,
    )
    row = verdict_rows(inbox.last["traversability/verdicts"])[0]
    assert row.ok and row.start_x_m == pytest.approx(1.5)


def test_traversability_bad_parameter_fails_at_start(harness):
    with pytest.raises(ValueError, match="max_roll"):
        TraversabilityNode(**harness.kw(max_roll=3.0))


# -- the three together: the look-ahead runs while the rover drives --------------------------------


def test_the_planner_keeps_driving_while_look_ahead_verdicts_arrive(harness):
    # Simulator, planner and traversability node in one process on hill_ahead (a round hill
    # between start and goal), in lockstep with this test as a participant: after the first
    # plan, every later look-ahead is asked for and answered while the rover drives its current
    # ray, and the planner takes those answers at its re-plans without holding the rover still.
    # Lockstep makes the run the same on any machine (the drive used to be paced at 5x real time
    # so that an answer made its 6 simulated seconds on a loaded machine).
    probe = harness.node("probe")
    sim = harness.add(
        SimulatorNode(
            **harness.kw(
                terrain="hill_ahead",
                real_time_factor=0.0,
                sync=True,
                sync_participants=["path_planner", "traversability", "probe"],
            )
        )
    )
    harness.add(TraversabilityNode(**harness.kw(use_sim_time=True)))
    harness.add(PathPlannerNode(**harness.kw(use_sim_time=True)))
    arrivals = []  # (simulated time, rover speed) when verdicts arrived
    statuses, stops = [], []
    probe.create_subscription(
        DiagnosticArray,
        "traversability/verdicts",
        lambda m: arrivals.append((sim.clock, float(sim.sim.speed[0]), m)),
        qos.COMMAND,
    )
    probe.create_subscription(
        String, "planner/status", lambda m: statuses.append(PlannerStatus.from_msg(m)), qos.LATCHED
    )
    probe.create_subscription(
        Float64MultiArray,
        "cmd_aim",
        lambda m: stops.append(sim.clock) if m.data[0] == 0.0 else None,
        qos.COMMAND,
    )
    goal = probe.create_publisher(PoseStamped, "goal_pose", qos.COMMAND)
    msg = PoseStamped()
    msg.header.frame_id = "map"
    msg.pose.position.x, msg.pose.position.y = 6.5, 2.5
    sent = []

    def round_(t_ns):  # the probe's rounds: the goal in the first; until then nothing to do
        if not sent:
            sent.append(t_ns)
            goal.publish(msg)
        return None

    Participant(probe, round_, wake=("planner/status",), join_when=lambda: goal.get_subscription_count() > 0)
    done = harness.spin_until(lambda: statuses and statuses[-1].state.ends_goal, timeout=240)
    assert done and statuses[-1].state is PlannerState.ARRIVED, statuses[-3:]
    assert sent == [0]  # the goal went out at simulated time 0
    following = [s for s in statuses if s.state is PlannerState.FOLLOWING]
    assert len(following) >= 3, statuses
    assert len(arrivals) >= 3
    # The first answer was waited for (the rover at rest); every later one reached a rover moving
    # at its set speed, and no stop was commanded between the first ray and the goal's approach.
    first_follow = next(t for t, v, m in arrivals)
    assert all(v > 0.03 for t, v, m in arrivals[1:]), [(round(t, 1), round(v, 3)) for t, v, m in arrivals]
    assert not [t for t in stops if first_follow + 1.0 < t < sim.clock - 1.0]
    # Every answer says how old it is: the simulated time from its start pose to its publication;
    # no wall-clock figure is in it (that goes to /diagnostics).
    for t, v, m in arrivals:
        row = verdict_rows(m)[0]
        assert 0.0 <= row.age_s <= t - row.start_time_s + 1e-6
        assert row.latency_s == 0.0 and row.wall_s is None
