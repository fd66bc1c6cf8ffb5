"""The live view (nodes/live_view.py): the running rover served to the Foxglove app over the
Foxglove SDK's WebSocket server, checked with an independent client written from the protocol
(rocker_bogie_sim.testing.foxglove_client, the ``websockets`` library) that decodes with rclpy's
CDR deserialization.

The translation (ros/live.py) is checked alone; the node as a process beside a simulator
process in a namespace of its own, on the simulator's wall-clock pacing (sync off: the live
view is an observer and never takes part in lockstep); and a whole mission with ``--live``
gives the same run as one without.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType
from rcl_interfaces.srv import SetParameters
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage
from websockets.exceptions import InvalidHandshake

from rocker_bogie_sim.errors import RockerBogieError
from rocker_bogie_sim.nodes.mission import SIMULATED_FIGURES
from rocker_bogie_sim.ros import live, qos
from rocker_bogie_sim.testing.foxglove_client import FoxgloveClient, connect_when_up, live_view_address
from rocker_bogie_sim.testing.process import NodeProcess, node_executable

NS = "/live_test"
PUBLISH_RATE = 20.0  # the simulator's default odom rate, per simulated second
RTF = 5.0


# -- the translation alone ---------------------------------------------------------------------------


def test_values_from_the_app_take_the_parameters_own_type_where_nothing_is_lost():
    v = live.to_ros_value(20, ParameterType.PARAMETER_DOUBLE)  # the app sends 20 for 20.0
    assert v.type == ParameterType.PARAMETER_DOUBLE and v.double_value == 20.0
    v = live.to_ros_value(20, ParameterType.PARAMETER_INTEGER)
    assert v.type == ParameterType.PARAMETER_INTEGER and v.integer_value == 20
    v = live.to_ros_value(2.5, ParameterType.PARAMETER_INTEGER)  # the node refuses it, in its words
    assert v.type == ParameterType.PARAMETER_DOUBLE
    v = live.to_ros_value([1, 2], ParameterType.PARAMETER_DOUBLE_ARRAY)
    assert v.type == ParameterType.PARAMETER_DOUBLE_ARRAY and list(v.double_array_value) == [1.0, 2.0]
    v = live.to_ros_value([], ParameterType.PARAMETER_STRING_ARRAY)
    assert v.type == ParameterType.PARAMETER_STRING_ARRAY
    assert live.to_ros_value(True, ParameterType.PARAMETER_INTEGER).type == ParameterType.PARAMETER_BOOL
    for value in ("rock", True, 3, 0.25, [True], [1, 2], [0.5], ["a", "b"]):
        assert live.to_native(live.to_ros_value(value, 0)) == value
    with pytest.raises(ValueError, match="mixed"):
        live.to_ros_value([1, "a"], 0)
    with pytest.raises(ValueError, match="dict"):
        live.to_ros_value({"a": 1}, 0)


def test_parameter_names_are_the_nodes_full_name_and_the_parameter():
    nodes = ["/ns/simulator", "/ns/sim"]
    assert live.parameter_name("/ns/simulator", "real_time_factor") == "/ns/simulator.real_time_factor"
    assert live.split_parameter_name("/ns/simulator.start_x", nodes) == ("/ns/simulator", "start_x")
    assert live.split_parameter_name("/ns/sim.a.b", nodes) == ("/ns/sim", "a.b")
    assert live.split_parameter_name("/ns/simulator.", nodes) is None
    assert live.split_parameter_name("/other.x", nodes) is None


def test_client_channels_only_to_the_allow_list_with_the_tables_type_in_cdr():
    allowed = {"/r/cmd_vel": "cmd_vel", "/r/goal_pose": "goal_pose"}
    assert live.client_topic_refusal("/r/cmd_vel", "cdr", "geometry_msgs/msg/Twist", allowed) is None
    assert live.client_topic_refusal("/r/goal_pose", "cdr", "geometry_msgs/PoseStamped", allowed) is None
    why = live.client_topic_refusal("/r/cmd_steering", "cdr", "std_msgs/msg/Float64MultiArray", allowed)
    assert "not on the allow-list" in why and "/r/cmd_vel, /r/goal_pose" in why
    assert "allowed: cdr" in live.client_topic_refusal(
        "/r/cmd_vel", "json", "geometry_msgs/msg/Twist", allowed
    )
    why = live.client_topic_refusal("/r/cmd_vel", "cdr", "geometry_msgs/msg/TwistStamped", allowed)
    assert "allowed: geometry_msgs/msg/Twist" in why
    live.check_client_topics(["cmd_vel", "/goal_pose", "cmd_steering"])
    with pytest.raises(RockerBogieError, match="client_topics entry 'odom'.*allowed: .*cmd_vel"):
        live.check_client_topics(["odom"])


def test_schemas_are_the_definitions_with_their_dependencies():
    text = live.schema_text("nav_msgs/msg/Odometry").decode()
    assert text.startswith("std_msgs/Header header\nstring child_frame_id\n")
    assert "\nMSG: geometry_msgs/PoseWithCovariance\n" in text and "\nMSG: std_msgs/Header\n" in text
    assert live.service_definitions(SetBool) == (
        "std_srvs/srv/SetBool",
        "bool data",
        "bool success\nstring message",
    )
    assert live.service_definitions(Trigger) == ("std_srvs/srv/Trigger", "", "bool success\nstring message")


def test_a_nan_anywhere_in_a_message_is_found_by_name():
    t = Twist()
    assert live.nonfinite_field(t) is None
    t.angular.z = math.inf
    assert live.nonfinite_field(t) == "angular.z = inf"
    assert live.nonfinite_field(Float64MultiArray(data=[0.1, math.nan])) == "data[1] = nan"


def test_a_client_topic_off_the_table_fails_at_start_naming_the_entry(harness):
    from rocker_bogie_sim.nodes.live_view import LiveViewNode

    with pytest.raises(ValueError, match="client_topics.*'odom'.*allowed"):
        LiveViewNode(**harness.kw(client_topics=["odom"], port=0))


# -- the node beside a simulator ---------------------------------------------------------------------


class Rover:
    """A simulator and a live view, as processes in namespace NS."""

    def __init__(self, tmp: Path):
        ros = ["--ros-args", "-r", f"__ns:={NS}"]
        self.sim = NodeProcess(
            node_executable("simulator"),
            [*ros, "-p", f"real_time_factor:={RTF}", "-p", f"publish_rate:={PUBLISH_RATE}"],
            tmp / "simulator.log",
        )
        self.view = NodeProcess(node_executable("live_view"), [*ros, "-p", "port:=0"], tmp / "live_view.log")
        self.url = self._url()

    def _url(self) -> str:
        url = live_view_address(self.view)
        assert url is not None, f"no address in the live view's log:\n{self.view.exit_report()}"
        return url

    def client(self, *wait_for: str) -> FoxgloveClient:
        c = FoxgloveClient(self.url)
        topics = [t if t.startswith("/") else f"{NS}/{t}" for t in wait_for]
        assert c.pump_until(lambda: all(t in c.got.channels for t in topics), 30), sorted(c.got.channels)
        return c

    def alive(self) -> None:
        assert self.sim.alive(), self.sim.exit_report()
        assert self.view.alive(), self.view.exit_report()

    def stop(self) -> None:
        self.view.stop()
        self.sim.stop()


@pytest.fixture(scope="module")
def rover(tmp_path_factory):
    r = Rover(tmp_path_factory.mktemp("live"))
    yield r
    r.stop()


def _odom(c: FoxgloveClient, topic: str = "odom") -> list[tuple[int, Odometry]]:
    return [(t, deserialize_message(b, Odometry)) for t, b in c.got.messages.get(f"{NS}/{topic}", [])]


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _statuses(c: FoxgloveClient) -> str:
    return "\n".join(s["message"] for s in c.got.statuses)


@pytest.mark.slow
def test_odom_tf_and_the_urdf_arrive_at_the_simulations_rate_on_its_clock(rover, harness):
    ros_stamps = []  # what a ROS subscriber gets of the same topic meanwhile
    harness.probe.create_subscription(
        Odometry, f"{NS}/odom", lambda m: ros_stamps.append(_stamp_ns(m)), qos.STATE_READ
    )
    c = rover.client("odom", "/tf", "robot_description")
    try:
        info = c.got.server_info
        assert {"time", "clientPublish", "parameters", "services"} <= set(info["capabilities"])
        assert info["supportedEncodings"] == ["cdr"]
        assert c.got.channels[f"{NS}/odom"]["schemaName"] == "nav_msgs/msg/Odometry"
        assert c.got.channels[f"{NS}/odom"]["encoding"] == "cdr"
        c.subscribe(f"{NS}/odom", "/tf", f"{NS}/robot_description")
        end = time.monotonic() + 30
        while len(_odom(c)) < 60 and time.monotonic() < end:
            c.pump(0.05)
            harness.spin_until(lambda: False, 0.02)
        harness.spin_until(lambda: False, 0.3)
        odom = _odom(c)
        stamps = [_stamp_ns(m) for _, m in odom]
        # every message the simulator sent meanwhile, as a ROS subscriber got them, none lost,
        # at the simulation's rate: 1/publish_rate simulated s apart (off lockstep the simulator
        # skips a publication when it catches up with the wall clock: a multiple of it then)
        period = round(1e9 / PUBLISH_RATE)
        lo, hi = max(stamps[0], ros_stamps[0]), min(stamps[-1], ros_stamps[-1])
        assert hi - lo > 20 * period, (len(stamps), len(ros_stamps))
        assert [t for t in stamps if lo <= t <= hi] == [t for t in ros_stamps if lo <= t <= hi]
        steps = [b - a for a, b in zip(stamps, stamps[1:])]
        assert all(d > 0 and d % period == 0 for d in steps), sorted(set(steps))[:5]
        assert sorted(steps)[len(steps) // 2] == period
        # simulated time throughout: a message's log time is its header stamp, the server's
        # time the simulation clock (/clock), and /tf, with no header, is logged at the clock
        assert [t for t, _ in odom] == stamps
        assert c.got.times and c.got.times == sorted(c.got.times)
        assert abs(c.got.times[-1] - stamps[-1]) < 1e9
        tf_times = [t for t, _ in c.got.messages["/tf"]]
        assert tf_times == sorted(tf_times) and abs(tf_times[-1] - stamps[-1]) < 1e9
        urdf_topic = f"{NS}/robot_description"
        assert c.pump_until(lambda: c.got.messages.get(urdf_topic), 10), (
            sorted(c.got.messages),
            rover.view.tail(),
        )
        (urdf,) = [deserialize_message(b, String).data for _, b in c.got.messages[urdf_topic]]
        assert urdf.lstrip().startswith("<?xml") and "<robot" in urdf
        frames = {
            tf.child_frame_id
            for _, b in c.got.messages["/tf"]
            for tf in deserialize_message(b, TFMessage).transforms
        }
        assert "base_link" in frames
    finally:
        c.close()


@pytest.mark.slow
def test_a_client_that_comes_late_gets_the_latched_topics(rover):
    time.sleep(1.0)  # the latched topics were published long ago
    c = rover.client("robot_description", "terrain/mesh", "terrain/map", "/tf_static")
    try:
        latched = [f"{NS}/{t}" for t in ("robot_description", "terrain/mesh", "terrain/map")] + ["/tf_static"]
        c.subscribe(*latched)
        assert c.pump_until(lambda: all(c.got.messages.get(t) for t in latched), 10), {
            t: len(c.got.messages.get(t, [])) for t in latched
        }
    finally:
        c.close()


def _truth_x(c: FoxgloveClient) -> float:
    return _odom(c, "ground_truth/odom")[-1][1].pose.pose.position.x


@pytest.mark.slow
def test_a_twist_published_on_cmd_vel_moves_the_rover(rover):
    c = rover.client("ground_truth/odom", "cmd_vel")
    try:
        c.subscribe(f"{NS}/ground_truth/odom")
        assert c.pump_until(lambda: len(_odom(c, "ground_truth/odom")) > 5, 20)
        c.pump(1.0)
        x0 = _truth_x(c)
        c.advertise(11, f"{NS}/cmd_vel", "geometry_msgs/msg/Twist")
        twist = Twist()
        twist.linear.x = 0.05
        for _ in range(30):  # 1.5 wall s, 7.5 simulated s at 5x: the watchdog never times out
            c.publish(11, serialize_message(twist))
            c.pump(0.05)
        c.pump(0.5)
        moved = _truth_x(c) - x0
        assert moved > 0.15, f"moved {moved:.3f} m\n{_statuses(c)}"
        assert "refused" not in _statuses(c)
    finally:
        c.close()


@pytest.mark.slow
def test_publishing_off_the_allow_list_or_malformed_is_refused_and_the_node_goes_on(rover, harness):
    steering = []
    harness.probe.create_subscription(Float64MultiArray, f"{NS}/cmd_steering", steering.append, 10)
    c = rover.client("odom", "cmd_vel")
    try:
        c.advertise(21, f"{NS}/cmd_steering", "std_msgs/msg/Float64MultiArray")
        c.advertise(22, f"{NS}/cmd_vel", "geometry_msgs/msg/TwistStamped")  # the wrong type
        c.advertise(23, f"{NS}/cmd_vel", "geometry_msgs/msg/Twist")
        c.pump(0.3)
        c.publish(21, serialize_message(Float64MultiArray(data=[0.05, 0.3])))
        c.publish(22, b"\x00\x01\x00\x00" + bytes(40))
        c.publish(23, b"\x00\x01garbage")  # not CDR of a Twist
        bad = Twist()
        bad.linear.x = math.nan
        c.publish(23, serialize_message(bad))
        c.publish(999, b"no such channel")
        c.ws.send(b"\xff\x00\x00")  # no such opcode
        c.ws.send("{not json")
        c.send_json({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 987654}]})
        c.pump(1.0)
        harness.spin_until(lambda: False, 0.5)
        text = _statuses(c)
        assert f"client channel on '{NS}/cmd_steering': not on the allow-list" in text
        assert f"client channel on '{NS}/cmd_vel': type 'geometry_msgs/msg/TwistStamped'" in text
        assert "does not decode as Twist CDR" in text
        assert "linear.x = nan: must be finite" in text
        assert "not an accepted channel" in text
        assert not steering, "a refused channel reached ROS"
        # a flood of refusals: statuses go to every client, so they are throttled
        other = rover.client("odom")
        c.pump(1.1)
        for _ in range(3000):  # on the refused channel: each one reaches the node
            c.publish(21, serialize_message(Float64MultiArray(data=[0.05, 0.3])))
        c.pump(1.0)
        other.pump(1.0)
        told = [s for s in other.got.statuses if "refused" in s["message"]]
        other.close()
        assert 1 <= len(told) <= 12, len(told)
        rover.alive()
        c.subscribe(f"{NS}/odom")
        assert c.pump_until(lambda: len(_odom(c)) > 5, 20), "the node stopped serving"
    finally:
        c.close()
    assert "refused:" in rover.view.tail(50000)


def _set_via_ros(harness, name: str, value: float) -> str:
    node = harness.probe
    client = node.create_client(SetParameters, f"{NS}/simulator/set_parameters")
    assert client.wait_for_service(timeout_sec=20)
    req = SetParameters.Request(parameters=[ParameterMsg(name=name, value=live.to_ros_value(value, 0))])
    future = client.call_async(req)
    assert harness.spin_until(future.done, 20)
    return future.result().results[0].reason


@pytest.mark.slow
def test_a_parameter_set_from_the_app_is_validated_as_a_ros_one(rover, harness):
    c = rover.client("odom")
    rtf, rate = f"{NS}/simulator.real_time_factor", f"{NS}/simulator.publish_rate"

    def pushed(name, value):  # an update the client did not ask for (no request id)
        return any(
            p.get("id") is None and any(q["name"] == name and q["value"] == value for q in p["parameters"])
            for p in c.got.parameters
        )

    try:
        c.get_parameters([], "all")
        assert c.pump_until(lambda: c.reply("all") and c.reply("all")["parameters"], 20)
        served = {p["name"].split(".")[0] for p in c.reply("all")["parameters"]}
        assert f"{NS}/simulator" in served
        c.send_json({"op": "subscribeParameterUpdates", "parameterNames": [rtf, rate]})
        c.set_parameters({rtf: -5}, "bad")
        assert c.pump_until(lambda: c.reply("bad"), 20)
        (value,) = c.reply("bad")["parameters"]
        assert value["value"] == RTF  # unchanged
        assert c.pump_until(lambda: any(s["level"] == 2 for s in c.got.statuses), 20)
        errors = [s["message"] for s in c.got.statuses if s["level"] == 2]
        ros_reason = _set_via_ros(harness, "real_time_factor", -5.0)
        assert ros_reason.startswith("parameter 'real_time_factor' = -5.0: out of range; allowed:")
        assert errors == [ros_reason]  # the same words as the ROS parameter service
        c.set_parameters({rate: 10}, "good")  # 10 for 10.0
        assert c.pump_until(lambda: c.reply("good"), 20)
        assert c.pump_until(lambda: pushed(rate, 10.0), 20)  # the node took it: /parameter_events
        # a change made from ROS reaches the watching client unasked
        assert _set_via_ros(harness, "publish_rate", 15.0) == ""
        assert c.pump_until(lambda: pushed(rate, 15.0), 20)
        c.get_parameters([rate], "now")
        assert c.pump_until(lambda: c.reply("now"), 20)
        assert c.reply("now")["parameters"] == [{"name": rate, "type": "float64", "value": 15.0}]
        c.set_parameters({rate: PUBLISH_RATE}, "back")
        assert c.pump_until(lambda: pushed(rate, PUBLISH_RATE), 20)
        c.set_parameters({"/nobody.x": 1}, "none")
        assert c.pump_until(lambda: "not a parameter of" in _statuses(c), 10)
        rover.alive()
    finally:
        c.close()


@pytest.mark.slow
def test_the_pause_and_reset_services_are_served(rover):
    c = rover.client("odom")
    try:
        assert c.pump_until(lambda: {f"{NS}/pause", f"{NS}/reset"} <= set(c.got.services), 10)
        assert c.got.services[f"{NS}/pause"]["type"] == "std_srvs/srv/SetBool"
        c.call_service(f"{NS}/pause", 1, serialize_message(SetBool.Request(data=True)))
        assert c.pump_until(lambda: 1 in c.got.responses, 20), c.got.failures
        assert deserialize_message(c.got.responses[1], SetBool.Response).message == "paused"
        c.pump(0.3)
        held = c.got.times[-1] if c.got.times else None
        c.pump(1.0)
        assert held is not None and c.got.times[-1] == held  # the clock stands still
        c.call_service(f"{NS}/pause", 2, serialize_message(SetBool.Request(data=False)))
        c.call_service(f"{NS}/reset", 3, serialize_message(Trigger.Request()))
        assert c.pump_until(lambda: {2, 3} <= set(c.got.responses), 20), c.got.failures
        assert deserialize_message(c.got.responses[3], Trigger.Response).success
        c.pump(1.0)
        assert c.got.times[-1] > held  # running again
        c.call_service(f"{NS}/pause", 4, b"\x00")  # not a SetBool request
        assert c.pump_until(lambda: 4 in c.got.failures, 20)
        rover.alive()
    finally:
        c.close()


CLIENT_SCRIPT = """
import sys
from rocker_bogie_sim.testing.foxglove_client import FoxgloveClient, connect_when_up, live_view_address
c = FoxgloveClient(sys.argv[1])
c.pump_until(lambda: len(c.got.channels) > 10, 30)
c.subscribe(*c.got.channels)
print("subscribed", flush=True)
while True:
    c.pump(1.0)
"""


@pytest.mark.slow
def test_four_clients_at_once_and_one_killed_mid_stream_leave_the_simulation_running(rover):
    killed = subprocess.Popen(
        [sys.executable, "-c", CLIENT_SCRIPT, rover.url],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    clients = [rover.client("odom", "/tf") for _ in range(3)]
    try:
        assert killed.stdout.readline().strip() == "subscribed"
        for c in clients:
            c.subscribe(f"{NS}/odom", "/tf")
        for c in clients:
            assert c.pump_until(lambda c=c: len(_odom(c)) > 3, 20)
        time.sleep(0.5)
        os.killpg(killed.pid, signal.SIGKILL)  # gone mid-stream, no close handshake
        killed.wait()
        before = [len(_odom(c)) for c in clients]
        for c in clients:
            c.pump(1.5)
        after = [len(_odom(c)) for c in clients]
        assert all(a > b + 10 for a, b in zip(after, before)), (before, after)
        rover.alive()
    finally:
        for c in clients:
            c.close()
        if killed.poll() is None:
            os.killpg(killed.pid, signal.SIGKILL)


@pytest.mark.slow
def test_a_client_asking_for_the_old_subprotocol_is_refused(rover):
    with pytest.raises(InvalidHandshake):
        FoxgloveClient(rover.url, subprotocol="foxglove.websocket.v1")
    rover.alive()


# -- a mission watched live ----------------------------------------------------------------------------

MISSION = Path(sys.executable).parent / "mission"
SHORT = ["--terrain", "flat", "--goal", "3.2", "2.3", "--simulator-param", "start_x:=1.5"]


def _mission(tmp_path: Path, name: str, *args: str) -> subprocess.Popen:
    cmd = [str(MISSION), *SHORT, "--real-time-factor", "max", "--namespace", name, *args]
    cmd += ["--log-dir", str(tmp_path / name), "--timeout", "240"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_a_mission_watched_live_is_the_same_mission(tmp_path):
    plain = _mission(tmp_path, "plain")
    out, err = plain.communicate(timeout=300)
    assert plain.returncode == 0, err[-3000:]
    alone = json.loads(out)
    port = 20000 + os.getpid() % 20000
    watched = _mission(tmp_path, "watched", "--live", str(port))
    try:
        c = connect_when_up(f"ws://127.0.0.1:{port}", alive=lambda: watched.poll() is None)
        assert c is not None, "no live view to connect to"
        c.pump_until(lambda: "/watched/odom" in c.got.channels, 30)
        # everything but the camera's cloud and the commands (a client that watches goal_pose
        # subscribes to it in ROS: the mission must not count on that)
        skip = {"/watched/camera/points", "/watched/goal_pose", "/watched/cmd_vel"}
        c.subscribe(*[t for t in c.got.channels if t not in skip])
        while watched.poll() is None:
            try:
                c.pump(0.2)
            except Exception:  # noqa: BLE001 - the mission ended and took the server with it
                break
        out, err = watched.communicate(timeout=300)
    finally:
        if watched.poll() is None:
            watched.kill()
    assert watched.returncode == 0, err[-3000:]
    seen = json.loads(out)
    assert f"live view at ws://127.0.0.1:{port}" in err
    assert seen["live"] == f"ws://127.0.0.1:{port}"
    assert len(c.got.messages.get("/watched/odom", [])) > 10  # it was watched
    assert {k: seen.get(k) for k in SIMULATED_FIGURES} == {k: alone.get(k) for k in SIMULATED_FIGURES}


@pytest.mark.slow
def test_a_live_port_in_use_is_refused_before_any_node_starts(tmp_path):
    import socket

    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        out = subprocess.run(
            [str(MISSION), "--live", str(port), "--log-dir", str(tmp_path / "logs")],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert out.returncode == 2
    assert f"error: --live 127.0.0.1:{port}: cannot listen there (Address already in use)" in out.stderr
    assert not (tmp_path / "logs").exists()  # no node was started
