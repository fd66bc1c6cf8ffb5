"""End to end: the three real node processes started from a colcon install tree (what
``ros2 run rocker_bogie_sim <node>`` runs), a goal sent over DDS, wheel one arriving within
0.1 m with no tip-over or stall. Every child is killed even when the test fails."""

import math
import os

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from rocker_bogie_sim.nodes.mission import Children, MissionWatch
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.protocol import PlannerState, PlannerStatus, RoverStatus, Telemetry
from rocker_bogie_sim.ros.sync import BUSY, Participant

pytestmark = pytest.mark.slow

GOAL = (3.6, 2.2)


def ros2_run(ws, exe, *ros_args):
    script = (
        f". {ws}/install/setup.sh && exec {ws}/install/rocker_bogie_sim/lib/rocker_bogie_sim/{exe} "
        "--ros-args " + " ".join(ros_args)
    )
    return ["bash", "-c", script]


@pytest.fixture
def children(tmp_path):
    kids = Children(grace=5.0)
    try:
        yield kids
    finally:
        kids.stop()
        for p in kids.procs:
            assert p.poll() is not None  # nothing left running


def start_nodes(children, ws, ns: str, log_dir) -> None:
    """The three nodes as ``ros2 run`` starts them from the install tree ``ws``: the simulator
    in lockstep with the planner, the traversability node and this test's probe."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    common = ["-r", f"__ns:=/{ns}"]
    children.start(
        ros2_run(
            ws,
            "simulator",
            *common,
            "-p",
            "terrain:=flat",
            "-p",
            "real_time_factor:=0.0",
            "-p",
            "start_x:=1.5",
            "-p",
            "start_y:=2.5",
            "-p",
            "sync:=true",
            "-p",
            "sync_participants:=[path_planner,traversability,probe]",
        ),
        log_dir / "simulator.log",
        env,
    )
    for exe in ("path_planner", "traversability"):
        children.start(ros2_run(ws, exe, *common, "-p", "use_sim_time:=true"), log_dir / f"{exe}.log", env)


def watch_mission(probe) -> tuple[MissionWatch, list]:
    """The mission client's watch, fed the planner status, the telemetry and the ground truth;
    and every planner status, in order."""
    watch = MissionWatch(rest_time=10.0)
    statuses = []

    def on_status(m):
        statuses.append(PlannerStatus.from_msg(m))
        watch.on_status(statuses[-1])

    probe.create_subscription(String, "planner/status", on_status, qos.LATCHED)
    probe.create_subscription(
        DiagnosticArray,
        "telemetry",
        lambda m: setattr(watch, "telemetry", Telemetry.from_msg(m)),
        qos.STATE_READ,
    )
    probe.create_subscription(
        Odometry, "ground_truth/odom", lambda m: setattr(watch, "odom", m), qos.STATE_READ
    )
    return watch, statuses


def send_goal_in_lockstep(probe, watch: MissionWatch) -> Participant:
    """The probe as a barrier participant: it sends the goal when the watch says so, and
    holds the barrier (BUSY) once the watch is done."""
    pub = probe.create_publisher(PoseStamped, "goal_pose", qos.COMMAND)
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x, goal.pose.position.y = GOAL
    goal.pose.orientation.w = 1.0

    def round_(t_ns):
        if watch.step(t_ns * 1e-9) == "send_goal":
            pub.publish(goal)
        return BUSY if watch.done else t_ns + 100_000_000

    return Participant(
        probe, round_, wake=("planner/status",), join_when=lambda: pub.get_subscription_count() > 0
    )


def assert_arrived_at_rest(watch: MissionWatch, statuses: list, logs) -> None:
    """Arrived after planning, at rest, wheel one within 0.1 m of the goal, not tipped or
    stalled. ``logs()``: the nodes' logs, for the message."""
    assert statuses[-1].state is PlannerState.ARRIVED, (statuses, logs())
    assert any(s.state is PlannerState.PLANNING for s in statuses)  # the look-ahead was asked
    assert abs(watch.odom.twist.twist.linear.x) < 0.002  # at rest
    tel = watch.telemetry
    rover, w1 = tel.rover, tel.wheel_one
    assert w1.name == "front_left"
    assert rover.status is RoverStatus.RUNNING, rover  # not tipped, not stalled
    assert rover.max_roll_rad < 0.1
    dist = math.hypot(w1.contact_x_m - GOAL[0], w1.contact_y_m - GOAL[1])
    assert dist < 0.1, (dist, w1)


def test_mission_from_the_install_tree_arrives(harness, install_tree, children, tmp_path):
    # In lockstep with this test as a participant (it sends the goal and waits for the rover to
    # rest, the mission client's rules: nodes.mission.MissionWatch): every wait of the nodes is in
    # simulated time, so a loaded machine only makes the run take longer, and it runs as fast as
    # the barrier allows.
    start_nodes(children, install_tree, harness.namespace, tmp_path)
    probe = harness.node("probe")
    watch, statuses = watch_mission(probe)
    send_goal_in_lockstep(probe, watch)

    def logs():
        return "\n".join(f"--- {p.name}\n{p.read_text()[-3000:]}" for p in sorted(tmp_path.glob("*.log")))

    def alive():
        assert all(p.poll() is None for p in children.procs), logs()
        return True

    assert harness.spin_until(lambda: alive() and watch.done, timeout=240), logs()
    assert_arrived_at_rest(watch, statuses, logs)


def test_the_readme_mission_command_prints_its_summary(tmp_path, ros_domain_id):
    """`mission` (what `make run` runs) on a short flat course: JSON summary, arrival within
    0.1 m at rest."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "mission"
    out = subprocess.run(
        [
            str(exe),
            "--terrain",
            "flat",
            "--goal",
            "3.6",
            "2.2",
            "--real-time-factor",
            "max",
            "--simulator-param",
            "start_x:=1.5",
            "--namespace",
            f"m{ros_domain_id}",
            "--log-dir",
            str(tmp_path / "logs"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    rep = json.loads(out.stdout)
    assert rep["outcome"] == "arrived" and rep["rover_status"] == "running"
    assert rep["wheel_one_to_goal_m"] < 0.1
    assert (
        rep["sim_time_s"] > 0 and "mission_real_time_factor" in rep
    )  # speed is reported, benchmarks judge it
    # its --bag is checked by test_lockstep.py's runs, which record and compare bags
