"""Every node survives whatever reaches its services and topics (issue 18).

The six nodes run as real processes (the console scripts ``ros2 run`` starts); this test
process sends them malformed parameter requests (a value of unknown type 99, which ended
rclpy's own parameter service and the process; NaN, wrong types, wrong array lengths,
empty and unknown names) and malformed messages on every topic they take, and checks that
every request is answered with a reason that names the parameter, and that each node is
still running and still publishing or answering afterwards. Bounded waits, no sleeps.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    GetParameterTypes,
    ListParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, String
from type_description_interfaces.srv import GetTypeDescription

from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.protocol import PlannerState, PlannerStatus, Telemetry

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[1]


class Processes:
    """Child processes (each in its own session) that are always killed, children included."""

    def __init__(self, logs: Path):
        self.logs = logs
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, cmd: list[str]) -> None:
        log = open(self.logs / f"{name}.log", "wb")
        self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def alive(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text(errors="replace")

    def _descendants(self, pid: int) -> list[int]:
        kids = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                child = int(stat.parent.name)
                kids += [child] + self._descendants(child)
        return kids

    def stop(self) -> None:
        for name, p in self.procs.items():
            if p.poll() is None:
                kids = self._descendants(p.pid)
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()
                for k in kids:  # the mission's own children, should it not have stopped them
                    try:
                        os.kill(k, signal.SIGKILL)
                    except ProcessLookupError:
                        pass


def param(name: str, type_: int, **value) -> ParameterMsg:
    return ParameterMsg(name=name, value=ParameterValue(type=type_, **value))


#: Parameter requests no node may die of; (declared name, what must be in every reason).
def malformed_sets(real: str) -> list[ParameterMsg]:
    return [
        param(real, 99),  # the crash of issue 18
        param(real, 255, double_value=1.0),
        param("", ParameterType.PARAMETER_DOUBLE, double_value=math.nan),
        param("no_such_parameter", ParameterType.PARAMETER_DOUBLE, double_value=1.0),
        param(real, ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[1.0, 2.0, 3.0]),
        param(real, ParameterType.PARAMETER_STRING, string_value="x" * 10000),
        param(real, ParameterType.PARAMETER_NOT_SET),
        param("use_sim_time", 99),
        param("use_sim_time", ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=[]),
    ]


class Prober:
    def __init__(self, harness):
        self.h = harness
        self.node = harness.node("prober")
        self.clients = {}

    def call(self, srv_type, name: str, request, timeout: float = 30.0):
        key = (srv_type, name)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(srv_type, name)
        cli = self.clients[key]
        assert self.h.spin_until(cli.service_is_ready, timeout=60), f"{name} not offered"
        fut = cli.call_async(request)
        assert self.h.spin_until(fut.done, timeout=timeout), f"{name} did not answer"
        return fut.result()


def bad_cloud(kind: str) -> PointCloud2:
    if kind == "fields":
        return PointCloud2(
            height=2,
            width=2,
            fields=[PointField(name="q", offset=0, datatype=PointField.FLOAT32, count=1)],
            point_step=4,
            row_step=8,
            data=bytes(16),
        )
    if kind == "size":  # the right layout, the wrong amount of data
        fields = [
            PointField(name=n, offset=8 * k, datatype=PointField.FLOAT64, count=1)
            for k, n in enumerate("xyz")
        ]
        fields.append(PointField(name="soil", offset=24, datatype=PointField.UINT8, count=1))
        return PointCloud2(height=3, width=3, fields=fields, point_step=32, row_step=96, data=bytes(100))
    arr = np.zeros((2, 2, 4))  # NaN coordinates
    arr[...] = math.nan
    fields = [
        PointField(name=n, offset=8 * k, datatype=PointField.FLOAT64, count=1) for k, n in enumerate("xyz")
    ]
    fields.append(PointField(name="soil", offset=24, datatype=PointField.UINT8, count=1))
    return PointCloud2(
        height=2, width=2, fields=fields, point_step=32, row_step=64, data=arr.astype("<f8").tobytes()
    )


def bad_odoms() -> list[Odometry]:
    out = []
    for pos, quat in (
        ((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        ((1.0, 2.0, 0.1), (0.0, 0.0, 0.0, 0.0)),
        ((math.inf, 1e308, -1e308), (math.nan, 0.0, 0.0, 1.0)),
    ):
        od = Odometry()
        od.header.frame_id = "map"
        od.pose.pose.position.x, od.pose.pose.position.y, od.pose.pose.position.z = pos
        q = od.pose.pose.orientation
        q.x, q.y, q.z, q.w = quat
        out.append(od)
    return out


@pytest.fixture
def nodes(harness, tmp_path):
    ns = harness.namespace
    mission_ns = ns + "_m"
    procs = Processes(tmp_path)
    ros = ["--ros-args", "-r", f"__ns:=/{ns}"]
    procs.start(
        "simulator", [str(BIN / "simulator"), *ros, "-p", "terrain:=flat", "-p", "real_time_factor:=5.0"]
    )
    procs.start("path_planner", [str(BIN / "path_planner"), *ros, "-p", "use_sim_time:=true"])
    procs.start("traversability", [str(BIN / "traversability"), *ros, "-p", "use_sim_time:=true"])
    procs.start(
        "bag_recorder",
        [str(BIN / "bag_recorder"), *ros, "-p", f"output:={tmp_path / 'rec'}", "-p", "topics:=['odom']"],
    )
    procs.start(
        "bag_player",
        [
            str(BIN / "bag_player"),
            *ros,
            "-p",
            f"bag:={REPO / 'bags' / 'default_mission'}",
            "-p",
            "topics:=['/odom']",
            "-p",
            "clock:=false",
            "-p",
            f"prefix:={ns}/replay",
            "-p",
            "loop:=true",
            "-p",
            "exit_when_done:=false",
        ],
    )
    # the mission starts its own three nodes, in a namespace of their own; a far goal, no look-ahead
    procs.start(
        "mission",
        [
            str(BIN / "mission"),
            "--namespace",
            mission_ns,
            "--terrain",
            "flat",
            "--goal",
            "4.5",
            "2.5",
            "--real-time-factor",
            "1",
            "--timeout",
            "600",
            "--planner-param",
            "use_traversability:=false",
            "--planner-param",
            "speed:=0.01",
        ],
    )
    try:
        yield procs, ns, mission_ns
    finally:
        procs.stop()


#: A parameter each node declares (the mission's own node: use_sim_time), by process name.
DECLARED = {
    "simulator": "real_time_factor",
    "path_planner": "horizon",
    "traversability": "max_roll",
    "bag_recorder": "chunk_size",
    "bag_player": "rate",
    "mission": "use_sim_time",
}


def fully_qualified(name: str, ns: str, mission_ns: str) -> str:
    """The node of process ``name``: the mission's in its own namespace, the others in ``ns``."""
    return f"/{mission_ns}/mission" if name == "mission" else f"/{ns}/{name}"


def watch_outputs(harness, watch) -> dict:
    """What the nodes publish, once the simulator, the player and the telemetry are on: the
    ground-truth and replayed odometry counted, the newest telemetry, every planner status."""
    seen = {"odom": 0, "replay": 0, "telemetry": None, "status": []}
    watch.create_subscription(
        Odometry, "ground_truth/odom", lambda m: seen.update(odom=seen["odom"] + 1), qos.STATE_SUB
    )
    watch.create_subscription(
        Odometry, "replay/odom", lambda m: seen.update(replay=seen["replay"] + 1), qos.STATE_SUB
    )
    watch.create_subscription(DiagnosticArray, "telemetry", lambda m: seen.update(telemetry=m), qos.STATE_SUB)
    every_status = QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    watch.create_subscription(
        String, "planner/status", lambda m: seen["status"].append(PlannerStatus.from_msg(m)), every_status
    )
    assert harness.spin_until(
        lambda: seen["odom"] and seen["replay"] and seen["telemetry"] is not None, timeout=90
    )
    return seen


def check_parameter_services_refuse_malformed_requests(probe, name: str, fq: str) -> None:
    """Every parameter service of node ``fq`` (process ``name``) answers malformed requests:
    each set refused with a reason naming its parameter, unknown names described as none."""
    declared = DECLARED[name]
    bad = malformed_sets(declared)
    res = probe.call(SetParameters, f"{fq}/set_parameters", SetParameters.Request(parameters=bad))
    assert len(res.results) == len(bad)
    for msg, r in zip(bad, res.results):
        assert not r.successful, (name, msg)
        assert f"parameter '{msg.name}'" in r.reason, (name, r.reason)
    assert "value type 99 is not a parameter type" in res.results[0].reason
    res = probe.call(
        SetParametersAtomically,
        f"{fq}/set_parameters_atomically",
        SetParametersAtomically.Request(parameters=[param(declared, 99), param("use_sim_time", 99)]),
    )
    assert not res.result.successful and "type 99" in res.result.reason
    res = probe.call(
        DescribeParameters, f"{fq}/describe_parameters", DescribeParameters.Request(names=["nope", ""])
    )
    assert list(res.descriptors) == []
    res = probe.call(GetParameters, f"{fq}/get_parameters", GetParameters.Request(names=["", "nope"]))
    assert list(res.values) == []
    res = probe.call(
        GetParameterTypes, f"{fq}/get_parameter_types", GetParameterTypes.Request(names=["nope"])
    )
    assert list(res.types) == []
    res = probe.call(
        ListParameters,
        f"{fq}/list_parameters",
        ListParameters.Request(prefixes=["", "/", "no.such"], depth=2**64 - 1),
    )
    assert res is not None
    res = probe.call(
        GetTypeDescription,
        f"{fq}/get_type_description",
        GetTypeDescription.Request(type_name="no_such/msg/Type", type_hash="RIHS01_zz"),
    )
    assert not res.successful


def topic_publishers(harness, watch, mission_ns: str) -> dict:
    """A publisher on each topic the nodes take, by topic, once every one has its subscribers."""
    pub = {
        t: watch.create_publisher(typ, t, profile)
        for t, typ, profile in (
            ("cmd_vel", Twist, qos.COMMAND),
            ("cmd_steering", Float64MultiArray, qos.COMMAND),
            ("goal_pose", PoseStamped, qos.COMMAND),
            ("terrain", PointCloud2, qos.LATCHED),
            ("traversability/candidates", PoseArray, qos.COMMAND),
            ("traversability/verdicts", DiagnosticArray, qos.COMMAND),
            ("joint_states", JointState, qos.STATE_PUB),
        )
    }
    node_inputs = list(pub.values())  # each taken by a node
    pub["ground_truth/odom"] = watch.create_publisher(
        Odometry, "ground_truth/odom", qos.STATE_PUB
    )  # beside the simulator's own
    pub["mission/telemetry"] = watch.create_publisher(  # the mission's, in its namespace
        DiagnosticArray, f"/{mission_ns}/telemetry", qos.STATE_PUB
    )
    pub["/clock"] = watch.create_publisher(Clock, "/clock", qos.CLOCK)  # nodes on use_sim_time take it
    assert harness.spin_until(
        lambda: (
            all(p.get_subscription_count() for p in node_inputs)
            and pub["ground_truth/odom"].get_subscription_count() >= 2
            and pub["mission/telemetry"].get_subscription_count()
            and pub["/clock"].get_subscription_count() >= 2
        )
    )
    return pub


def publish_bad_commands(pub: dict) -> None:
    """Ten malformed commands to the simulator: five velocity, five steering."""
    for v, w in ((math.nan, 0.0), (math.inf, 0.0), (-1.0, 0.0), (1e308, 1e308), (0.05, math.nan)):
        t = Twist()
        t.linear.x, t.angular.z = v, w
        pub["cmd_vel"].publish(t)
    for data in ([], [0.05], [0.05, 0.1, 0.2], [math.nan, 0.0], [0.05, -math.inf]):
        pub["cmd_steering"].publish(Float64MultiArray(data=data))


def publish_bad_goals(pub: dict) -> None:
    """Goals the planner must refuse: not finite, in the wrong frame, off the map."""
    for x, frame in ((math.nan, "map"), (math.inf, "map"), (1.0, "base_link"), (1e308, "")):
        g = PoseStamped()
        g.header.frame_id = frame
        g.pose.position.x, g.pose.position.y = x, 2.5
        pub["goal_pose"].publish(g)


def publish_bad_messages(pub: dict) -> None:
    """Malformed messages on every other topic: terrain, odometry, joints, traversability
    requests and verdicts, a negative /clock, the mission's telemetry."""
    for kind in ("fields", "size", "nan"):
        pub["terrain"].publish(bad_cloud(kind))
    for od in bad_odoms():
        pub["ground_truth/odom"].publish(od)
    pub["joint_states"].publish(JointState(name=["rocker_left"], position=[math.nan, 1.0]))
    many = PoseArray(poses=[Pose() for _ in range(5000)])
    nan = PoseArray(poses=[Pose()])
    nan.poses[0].position.x = math.nan
    for req in (PoseArray(), nan, many):
        pub["traversability/candidates"].publish(req)
    garbage = DiagnosticArray(
        status=[
            DiagnosticStatus(
                name="candidate/0",
                values=[KeyValue(key="ok", value="maybe"), KeyValue(key="target_x_m", value="x")],
            )
        ]
    )
    pub["traversability/verdicts"].publish(garbage)
    pub["/clock"].publish(Clock(clock=Time(sec=-5)))  # rclpy's time source raises ValueError on it
    for tel in (
        DiagnosticArray(),
        DiagnosticArray(status=[DiagnosticStatus(name="rover")]),
        DiagnosticArray(
            status=[
                DiagnosticStatus(name="rover", values=[KeyValue(key="time_s", value="abc")]),
                DiagnosticStatus(name="wheel/front_left"),
            ]
        ),
    ):
        pub["mission/telemetry"].publish(tel)


def assert_bad_commands_counted(harness, seen: dict, tel0) -> None:
    """The simulator counted the ten bad commands (in the telemetry it keeps publishing)."""

    def counted():
        tel = Telemetry.from_msg(seen["telemetry"]).rover
        return tel.rejected_commands - tel0.rejected_commands == 10

    assert harness.spin_until(counted, timeout=60)


def assert_bad_goals_refused(harness, seen: dict) -> None:
    """The planner refused each bad goal, saying why."""
    refused = [
        PlannerStatus(PlannerState.REFUSED, detail)
        for detail in (
            "(nan, 2.5) is not finite",
            "(inf, 2.5) is not finite",
            "frame 'base_link' is not 'map'",
        )
    ]
    assert harness.spin_until(
        lambda: (
            all(r in seen["status"] for r in refused)
            and any(s.state is PlannerState.REFUSED and "off the map" in s.detail for s in seen["status"])
        )
    )


def assert_still_publishing(harness, seen: dict) -> None:
    """The simulator and the player still publish."""
    n_odom, n_replay = seen["odom"], seen["replay"]
    assert harness.spin_until(lambda: seen["odom"] > n_odom + 5 and seen["replay"] > n_replay + 5, timeout=60)


def assert_every_node_answers_and_runs(probe, procs: Processes, ns: str, mission_ns: str) -> None:
    """Every node still answers a well-formed request, and every process still runs."""
    for name in DECLARED:
        fq = fully_qualified(name, ns, mission_ns)
        res = probe.call(GetParameters, f"{fq}/get_parameters", GetParameters.Request(names=["use_sim_time"]))
        assert len(res.values) == 1 and res.values[0].type == ParameterType.PARAMETER_BOOL
        assert procs.alive(name), procs.log(name)[-3000:]
    log = procs.log("simulator")
    assert "value type 99 is not a parameter type" in log and "Traceback" not in log


def assert_negative_clock_logged(harness, procs: Processes, clock_pub) -> None:
    """The negative /clock ended rclpy's spin in every use_sim_time node; here it is logged.
    /clock is a depth-1 topic the simulator publishes every loop, so a newer stamp can replace
    the bad one before the planner takes it: it is sent again until the planner has seen one."""

    def negative_clock_logged():
        clock_pub.publish(Clock(clock=Time(sec=-5)))
        return "the callback of subscription '/clock' raised; dropped it and kept running" in procs.log(
            "path_planner"
        )

    assert harness.spin_until(negative_clock_logged)


@pytest.mark.slow
def test_every_node_survives_malformed_requests_and_messages(harness, nodes):
    procs, ns, mns = nodes
    probe = Prober(harness)
    watch = harness.node("watch")
    seen = watch_outputs(harness, watch)
    for name in DECLARED:
        check_parameter_services_refuse_malformed_requests(probe, name, fully_qualified(name, ns, mns))
    # the topics each node takes
    pub = topic_publishers(harness, watch, mns)
    tel0 = Telemetry.from_msg(seen["telemetry"]).rover
    publish_bad_commands(pub)
    publish_bad_goals(pub)
    publish_bad_messages(pub)
    assert_bad_commands_counted(harness, seen, tel0)
    assert_bad_goals_refused(harness, seen)
    assert_still_publishing(harness, seen)
    assert_every_node_answers_and_runs(probe, procs, ns, mns)
    assert_negative_clock_logged(harness, procs, pub["/clock"])
