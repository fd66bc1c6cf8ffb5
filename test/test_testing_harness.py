"""rocker_bogie_sim.testing, the harness users import: deterministic stepping in simulated
time, the accessors, and every helper's failure message (what was awaited, what was seen).
The example under examples/ is the end-to-end use; these pin the parts."""

import math
import os
import select
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from rocker_bogie_sim.ros.protocol import RoverStatus
from rocker_bogie_sim.testing import HarnessError, RosHarness, RoverPose, WaitTimeout, start_rover_sim
from rocker_bogie_sim.testing.rover import EVENT_NAMES

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


class Driver:
    """A test's own node: on every odom it sends cmd_vel (forward ``speed``, yaw rate ``yaw``)
    and notes the simulated time of the odom and of the simulator's clock when it ran."""

    def __init__(self, harness, sim, speed=0.07, yaw=0.0):
        self.node = harness.node("driver")
        self.pub = self.node.create_publisher(Twist, "cmd_vel", 5)
        self.cmd = Twist()
        self.cmd.linear.x, self.cmd.angular.z = speed, yaw
        self.sim = sim
        self.seen = []  # (odom stamp, simulator clock when the callback ran), s
        self.node.create_subscription(Odometry, "odom", self.on_odom, 10)

    def on_odom(self, msg):
        clock = getattr(getattr(self.sim, "node", None), "clock", math.nan)
        self.seen.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, clock))
        self.pub.publish(self.cmd)


# -- in process: simulated time is the test's ------------------------------------------------


def test_advance_moves_simulated_time_by_exactly_the_request(rover_sim):
    sim = rover_sim("flat", start=(1.5, 2.5))  # nobody commands it: it rests, speed 0
    assert sim.time == 0.0
    # At rest the model's step is its base time step, 0.05 s: 0.37 s is 7 whole steps, and the
    # 0.02 s left over is not stepped into (the state never runs ahead of the clock).
    assert sim.advance(0.37) == pytest.approx(0.37, abs=1e-12)
    assert int(sim.node.sim.totals.steps[0]) == 7
    assert sim.node.clock == pytest.approx(0.35, abs=1e-12)
    # a wait spends simulated time too: the /clock message comes at the end of a 0.01 s slice
    clock = sim.wait_for_message("/clock", "rosgraph_msgs/msg/Clock", timeout=0.01)
    assert (clock.clock.sec, clock.clock.nanosec) == (0, 380_000_000)
    # the remainder carries over: 0.03 s more ends at 0.41, which has room for the 8th step
    assert sim.advance(0.03) == pytest.approx(0.41, abs=1e-12)
    assert int(sim.node.sim.totals.steps[0]) == 8
    for _ in range(10):
        sim.advance(0.1)
    assert sim.time == pytest.approx(1.41, abs=1e-9)
    assert int(sim.node.sim.totals.steps[0]) == 28 and sim.node.clock == pytest.approx(1.40, abs=1e-9)
    with pytest.raises(HarnessError, match=r"advance\(seconds = -1\): must be a finite number >= 0"):
        sim.advance(-1)
    with pytest.raises(HarnessError, match=r"advance\(seconds = nan\)"):
        sim.advance(math.nan)


def test_the_tests_own_node_runs_between_steps_and_its_commands_arrive(rover_sim, ros_harness):
    sim = rover_sim("flat", start=(1.5, 2.5))
    driver = Driver(ros_harness, sim, speed=0.05)
    sim.advance(10.0)
    # every odom was taken while the simulator still stood at the time it was published
    assert len(driver.seen) >= 100
    assert all(stamp == pytest.approx(clock, abs=1e-9) for stamp, clock in driver.seen)
    # and the commands it answered with drove the rover: 0.05 m/s forward, about 0.4 m in 10 s
    assert sim.telemetry.speed_mps == pytest.approx(0.05, abs=0.005)
    assert 0.2 < sim.pose.x - 1.5 < 0.5
    assert abs(sim.pose.y - 2.5) < 1e-6 and abs(sim.pose.yaw) < 1e-6


def _drive_and_record(domain, seconds):
    sys.path.insert(0, str(EXAMPLES))
    try:
        from pure_pursuit_follower import PurePursuitFollower
    finally:
        sys.path.remove(str(EXAMPLES))
    with RosHarness(domain) as h:
        sim = start_rover_sim(h, "hill_ahead")
        h.add(PurePursuitFollower(**sim.kw(path=[1.0, 2.5, 2.6, 2.5, 3.3, 1.4], speed=0.07)))
        sim.advance(seconds)
        track = [(p.time, p.x, p.y, p.z, p.roll, p.pitch, p.yaw) for p in sim.trajectory]
        sim.close()
    return track


def test_in_process_runs_are_identical(ros_domain):
    """The closed loop (simulator -> odom -> the user's follower -> cmd_vel -> simulator) gives
    the same run twice: lock-stepped, not racing the wall clock."""
    first, second = _drive_and_record(ros_domain, 25.0), _drive_and_record(ros_domain, 25.0)
    assert len(first) > 200
    assert first[-1][1] - first[0][1] > 1.0 and first[-1][2] < 2.45  # it drove, and turned off the straight
    assert first == second


def test_accessors_give_pose_joints_telemetry_and_time(rover_sim):
    sim = rover_sim("side_slope")  # start (1.5, 2.5), the ground tilted 15 degrees about x
    sim.advance(1.0)
    p = sim.pose
    assert isinstance(p, RoverPose)
    assert (p.x, p.y) == pytest.approx((1.5, 2.5), abs=1e-3) and p.time == pytest.approx(1.0, abs=0.06)
    assert abs(p.roll) == pytest.approx(math.radians(15.0), abs=0.02)  # the rover leans with the slope
    js = sim.joint_states
    assert set(js) >= {"rocker_left", "rocker_right", "bogie_left", "bogie_right", "front_left_wheel"}
    assert js["rocker_left"].position == pytest.approx(-js["rocker_right"].position)  # the differential
    tel = sim.telemetry
    assert tel.status is RoverStatus.RUNNING and tel.roll_rad == pytest.approx(p.roll, abs=0.01)
    assert set(sim.wheel_telemetry) == {
        "front_left",
        "middle_left",
        "rear_left",
        "front_right",
        "middle_right",
        "rear_right",
    }
    weight = sum(w.normal_force_N for w in sim.wheel_telemetry.values())
    assert weight == pytest.approx(sim.node.sim.m_t * sim.vehicle.g * math.cos(math.radians(15.0)), rel=0.03)
    assert sim.events == frozenset() and sim.status == "running"


@pytest.mark.parametrize("mode", ["in_process", "process"])
def test_the_harness_gives_the_senses_and_the_truth(rover_sim, mode):
    """RoverSim's ``odom``/``pose`` are the ground truth; ``wheel_odom``, ``imu`` and
    ``camera_points`` what the rover senses (exact here: sensor_noise false)."""
    sim = rover_sim(
        "side_slope", mode=mode, params={"sensor_noise": False, "camera_width": 80, "camera_height": 60}
    )
    sim.watch_sensors()
    sim.advance(1.0)
    truth, wheel = sim.odom, sim.wheel_odom
    assert truth.header.frame_id == "map" and wheel.header.frame_id == "odom"
    # no wheel turned: the odometry is still at the start pose; the truth settled a fraction of
    # a millimetre down the slope as the tires took the load, which no encoder sees
    a, b = truth.pose.pose.position, wheel.pose.pose.position
    assert (b.x, b.y) == pytest.approx((1.5, 2.5), abs=1e-9)
    assert 0.0 < b.y - a.y < 1e-3 and abs(a.x - b.x) < 1e-4
    assert min(wheel.pose.covariance[k * 7] for k in range(6)) > 0.0
    imu = sim.imu
    f = imu.linear_acceleration
    assert math.hypot(f.x, f.y, f.z) == pytest.approx(sim.vehicle.g, abs=1e-6)
    assert math.degrees(math.atan2(f.y, f.z)) == pytest.approx(15.0, abs=1.5)  # leaning on the slope
    cloud = sim.camera_points
    assert cloud.header.frame_id == "camera_link" and (cloud.height, cloud.width) == (60, 80)
    # the frames fused as the planner's sensed map fuses them: exact points, the true heights
    emap = sim.elevation_map
    assert emap.frames >= 1 and emap.known.sum() > 50
    err = abs(emap.heights - sim.terrain.heights)[emap.known]
    assert err.max() < 1e-3


# -- helpers' failure messages ---------------------------------------------------------------


@pytest.mark.parametrize("mode", ["in_process", pytest.param("process", marks=pytest.mark.slow)])
def test_unknown_terrain_vehicle_or_start_fail_before_anything_starts(rover_sim, mode):
    with pytest.raises(
        HarnessError,
        match=r"terrain = 'hill_behind': unknown terrain 'hill_behind': not a preset "
        r"\(.*hill_ahead.*\)",
    ):
        rover_sim("hill_behind", mode=mode)
    with pytest.raises(HarnessError, match=r"vehicle = 'rocky9'"):
        rover_sim("flat", "rocky9", mode=mode)
    with pytest.raises(HarnessError, match=r"start = \(9, 2.5\): off the map of flat, x in \[0, 5\]"):
        rover_sim("flat", start=(9.0, 2.5), mode=mode)
    with pytest.raises(HarnessError, match=r"unknown simulator parameter 'speed'; allowed: .*max_speed"):
        rover_sim("flat", params={"speed": 0.1}, mode=mode)
    with pytest.raises(HarnessError, match="mode = 'thread': allowed in_process, process"):
        rover_sim("flat", mode="thread")


def test_a_parameter_the_simulator_refuses_fails_with_its_reason(rover_sim):
    with pytest.raises(HarnessError, match=r"time_step.*1"):
        rover_sim("flat", params={"time_step": 5.0})
    with pytest.raises(HarnessError, match="real_time_factor: applies to mode='process' only"):
        rover_sim("flat", real_time_factor=5.0)


def test_wait_for_a_node_that_never_publishes_names_topic_type_and_publisher(rover_sim, ros_harness):
    sim = rover_sim("flat", start=(1.5, 2.5))
    silent = ros_harness.node("silent_node")
    silent.create_publisher(String, "status", 5)  # announced, never published
    with pytest.raises(WaitTimeout) as err:
        sim.wait_for_message("status", String, timeout=2.0)
    text = str(err.value)
    ns = sim.namespace
    assert (
        "waited 2 s of simulated time (t = 0.00 -> 2.00 s) "
        f"for a message on {ns}/status (std_msgs/msg/String)" in text
    )
    assert f"no message arrived; publishers of {ns}/status: {ns}/silent_node" in text
    assert sim.time == pytest.approx(2.0, abs=1e-9)  # the wait spent exactly its simulated timeout
    # a topic nobody publishes: the failure lists what the namespace does have (a typo shows)
    with pytest.raises(
        WaitTimeout, match=rf"publishers of {ns}/odometry: none; topics in {ns}/: .*{ns}/odom,"
    ):
        sim.wait_for_message("odometry", Odometry, timeout=0.5)
    # messages that arrive but never satisfy the predicate: the count and the last one
    talker = ros_harness.node("talker")
    chatter = talker.create_publisher(String, "chatter", 5)
    talker.create_subscription(Odometry, "odom", lambda _: chatter.publish(String(data="following")), 10)

    def is_arrived(msg):
        return msg.data == "arrived"

    with pytest.raises(
        WaitTimeout,
        match=r"[1-9]\d* message\(s\) arrived, none satisfying is_arrived; the last: "
        r"std_msgs.msg.String\(data='following'\)",
    ):
        sim.wait_for_message("chatter", String, timeout=1.0, predicate=is_arrived)


def test_harness_wait_for_message_is_in_wall_seconds(ros_harness):
    with pytest.raises(
        WaitTimeout,
        match=r"waited 0.3 s \(wall clock\) for a message on /.*/nothing "
        r"\(std_msgs/msg/String\): no message arrived; publishers of .*: none",
    ):
        ros_harness.wait_for_message("nothing", String, timeout=0.3)
    with pytest.raises(HarnessError, match="message type 'std_msgs/msg/Strin'"):
        ros_harness.wait_for_message("nothing", "std_msgs/msg/Strin", timeout=0.3)


def test_assert_reaches_reports_the_closest_approach(rover_sim):
    sim = rover_sim("hill_ahead")  # starts at (1.0, 2.5); nobody drives it
    with pytest.raises(WaitTimeout) as err:
        sim.assert_reaches((6.5, 2.5), within=0.1, timeout=3.0)
    text = str(err.value)
    assert (
        "waited 3 s of simulated time (t = 0.00 -> 3.00 s) for base_link within 0.1 m of (6.500, 2.500) m"
        in text
    )
    assert "closest 5.500 m at t = " in text and "at (1.000, 2.500) m" in text  # 6.5 - 1.0, it stood still
    with pytest.raises(HarnessError, match="within = -1"):
        sim.assert_reaches((6.5, 2.5), within=-1, timeout=3.0)
    with pytest.raises(HarnessError, match="target = 'goal'"):
        sim.assert_reaches("goal", within=0.1, timeout=3.0)


def test_assert_no_event_catches_the_body_scraping_a_step(rover_sim, ros_harness):
    """A 0.2 m step with the optimal traction law: the wheels get up it, but Rocky III's body
    box (0.115 m above flat ground) and rockers scrape the edge on the way (docs/obstacles.md),
    an ``interference`` event."""
    sim = rover_sim("step", terrain_height=0.2)
    Driver(ros_harness, sim, speed=0.07)
    with pytest.raises(AssertionError, match=r"event 'interference' occurred at t = \d+\.\d+ s"):
        sim.assert_no_event("interference", during=60.0)
    assert "interference" in sim.events


@pytest.mark.parametrize("mode", ["in_process", pytest.param("process", marks=pytest.mark.slow)])
def test_assert_no_event_names_when_and_where_it_occurred(rover_sim, ros_harness, mode):
    """Against a 0.3 m step the rover with the thesis's traction law stalls (it climbs 0.07 m;
    the optimal law 0.23 m, and pitches over taller walls): the model's stall detection
    ends the run about 20 s after it stops moving."""
    sim = rover_sim("step", terrain_height=0.3, mode=mode, params={"traction_law": "thesis"})
    Driver(ros_harness, sim, speed=0.07)
    sim.assert_no_event("tipped")
    with pytest.raises(
        AssertionError,
        match=r"event 'stalled' occurred at t = \d+\.\d+ s with base_link at "
        r"\(2\.\d+, 2\.500\) m",
    ):
        sim.assert_no_event("stalled", during=60.0)
    assert "stalled" in sim.events and sim.status == "stalled"
    assert sim.time < 60.0 + 1.0  # failed when it happened, did not wait the whole 60 s out
    with pytest.raises(WaitTimeout, match=r"the run ended: status stalled; closest"):
        sim.assert_reaches((4.0, 2.5), within=0.1, timeout=30.0)  # ends at once: nothing more can happen
    with pytest.raises(HarnessError, match=r"event 'flipped': unknown; allowed: side_lift, tipped"):
        sim.assert_no_event("flipped")
    assert set(EVENT_NAMES) >= {"tipped", "stalled", "side_lift", "off_map"}


def test_assert_stays_within_gives_the_extreme_and_its_time(rover_sim):
    sim = rover_sim("side_slope")
    sim.advance(0.5)
    sim.assert_stays_within(roll=0.3, pitch=0.05)  # 15 degrees = 0.262 rad
    with pytest.raises(AssertionError, match=r"max \|roll\| 0\.2[45]\d\d rad at t = 0\.05 s, limit 0\.2 rad"):
        sim.assert_stays_within(roll=0.2, pitch=0.05)
    with pytest.raises(HarnessError, match="give roll= and/or pitch="):
        sim.assert_stays_within()


# -- evidence and processes --------------------------------------------------------------------


def test_record_bag_keeps_the_run_in_simulated_time(rover_sim, ros_harness, tmp_path):
    from rocker_bogie_sim.bags import BagReader

    sim = rover_sim("flat", start=(1.5, 2.5))
    bag = sim.record_bag(tmp_path / "evidence")
    Driver(ros_harness, sim, speed=0.05)
    sim.advance(5.0)
    sim.close()
    counts = BagReader(bag).verify()
    ns = sim.namespace
    assert counts[f"{ns}/odom"] >= 50 and counts[f"{ns}/cmd_vel"] >= 50 and counts["/clock"] >= 50
    assert counts[f"{ns}/terrain"] == 1  # latched, recorded though published before the recorder
    times = [m.log_time_ns * 1e-9 for m in BagReader(bag).messages(topics=[f"{ns}/odom"])]
    assert 0.0 <= times[0] and times[-1] <= 5.0 + 1e-6  # simulated time, not the wall clock


@pytest.mark.slow
def test_process_mode_runs_the_console_script_and_it_is_killed(rover_sim, ros_harness):
    # At 40x real time the 0.5 s watchdog is 12.5 ms of wall time, which a loaded machine's
    # commands miss now and then (the rover then brakes); 10x gives them 50 ms.
    sim = rover_sim("flat", start=(1.5, 2.5), mode="process", real_time_factor=10.0)
    assert Path(sim.command[0]).name == "simulator"
    env = Path(f"/proc/{sim.process.pid}/environ").read_bytes().split(b"\0")
    assert b"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in env
    assert f"ROS_DOMAIN_ID={ros_harness.domain_id}".encode() in env
    t0 = sim.time
    assert sim.advance(2.0) >= t0 + 2.0
    x0 = sim.pose.x
    Driver(ros_harness, sim, speed=0.05)
    # The driver's topics match the process's over DDS in wall time, which at 10x is simulated
    # seconds on a loaded machine (one run moved 0.1 m in the 10 s): the drive is timed from the
    # first commands that arrive, when the rover has rolled 5 mm.
    sim.wait_until(lambda: sim.pose.x > x0 + 0.005, timeout=60.0, what="the rover rolling on cmd_vel")
    sim.advance(10.0)
    assert sim.telemetry.speed_mps > 0.02 and sim.pose.x > 1.6
    sim.close()
    assert sim.process.popen.returncode is not None


@pytest.mark.slow
def test_a_simulator_process_dies_with_the_test_process(tmp_path):
    """Even when the test process is killed outright (no teardown runs), its simulator goes."""
    script = textwrap.dedent(f"""
        import os, signal, sys
        from rocker_bogie_sim.testing import RosHarness, reserved_domain, start_rover_sim
        with reserved_domain() as domain:
            h = RosHarness(domain)
            sim = start_rover_sim(h, "flat", mode="process", log_dir={str(tmp_path)!r})
            print(sim.process.pid, flush=True)
            os.kill(os.getpid(), signal.SIGKILL)
        """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == -signal.SIGKILL, out.stderr
    pid = int(out.stdout.split()[0])

    try:  # a pidfd turns readable when the process ends: a bounded wait, no polling
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return
    try:
        readable, _, _ = select.select([fd], [], [], 20.0)
        if not readable:
            os.kill(pid, signal.SIGKILL)  # leave nothing behind, then fail
        assert readable, f"simulator pid {pid} outlived the killed test process by 20 s"
    finally:
        os.close(fd)


@pytest.mark.slow
def test_a_simulator_process_that_fails_to_start_reports_its_output(rover_sim):
    with pytest.raises(
        HarnessError, match=r"(?s)sent no odom, telemetry and /clock.*exited with status 2.*time_step"
    ):
        rover_sim("flat", mode="process", params={"time_step": 5.0})


def test_each_harness_has_its_own_namespace_and_tears_down_clean(ros_domain):
    with RosHarness(ros_domain) as a, RosHarness(ros_domain) as b:
        assert a.namespace != b.namespace and a.ctx is not b.ctx
        node = a.node("n")
        assert node.get_namespace() == "/" + a.namespace
        stray = rclpy.create_node("stray", context=b.ctx)
        with pytest.raises(HarnessError, match="node stray was made in another context"):
            a.add(stray)
        b.add(stray)  # where it belongs: destroyed with b
    assert not a.ctx.ok() and not b.ctx.ok() and a.nodes == [] and b.nodes == []
    with pytest.raises(Exception):
        node.get_topic_names_and_types()  # destroyed with its harness
    with pytest.raises(HarnessError, match=r"domain_id = 300"):
        RosHarness(300)
