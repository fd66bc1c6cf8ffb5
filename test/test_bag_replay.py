"""The sample bag (bags/default_mission) replayed through a fresh path planner: the planner,
fed the recorded odometry, terrain, goal, clock and look-ahead verdicts in lockstep (the
player is the coordinator: the bag's time waits for the planner), takes the same decisions as
the planner that ran the mission (the pose from /ground_truth/odom, as the planner reads it)."""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, String

from rocker_bogie_sim.bags import BagReader
from rocker_bogie_sim.nodes.bag_player import BagPlayerNode
from rocker_bogie_sim.nodes.path_planner import PathPlannerNode
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.protocol import PlannerState, PlannerStatus

INPUTS = [
    "/ground_truth/odom",
    "/joint_states",
    "/terrain",
    "/goal_pose",
    "/traversability/verdicts",
    "/clock",
]


@pytest.fixture(scope="module")
def recorded(repo):
    bag = repo / "bags" / "default_mission"
    r = BagReader(bag)
    points = [
        deserialize_message(m.data, PointStamped).point for m in r.messages(["/planner/intermediate_point"])
    ]
    status = [
        PlannerStatus.from_msg(deserialize_message(m.data, String)) for m in r.messages(["/planner/status"])
    ]
    return bag, [(p.x, p.y) for p in points], status


def test_sample_bag_is_small_complete_and_verifies(recorded):
    bag, points, status = recorded
    size = sum(f.stat().st_size for f in bag.iterdir())
    assert size < 5 * 1024 * 1024
    r = BagReader(bag)
    counts = r.verify()
    assert counts["/physics"] > 1000 and set(INPUTS) <= set(counts)
    assert status[-1].state is PlannerState.ARRIVED and len(points) >= 3


def test_replay_through_the_path_planner_takes_the_recorded_decisions(harness, recorded):
    bag, points, status = recorded
    harness.add(PathPlannerNode(**harness.kw(verdict_match_tolerance=0.05, traversability_timeout=600.0)))
    got_points, got_status = [], []
    probe = harness.node("probe")
    # the planner joins the lockstep once its command and requests have readers, as in a mission
    probe.create_subscription(Float64MultiArray, "cmd_aim", lambda m: None, qos.COMMAND)
    probe.create_subscription(DiagnosticArray, "traversability/request", lambda m: None, qos.COMMAND)
    probe.create_subscription(
        PointStamped,
        "planner/intermediate_point",
        lambda m: got_points.append((m.point.x, m.point.y)),
        qos.LATCHED,
    )
    probe.create_subscription(
        String, "planner/status", lambda m: got_status.append(PlannerStatus.from_msg(m)), qos.LATCHED
    )
    assert harness.spin_until(lambda: bool(got_status))
    player = harness.add(
        BagPlayerNode(
            **harness.kw(
                bag=str(bag),
                prefix=harness.namespace,
                topics=INPUTS,
                exit_when_done=False,
                start_delay=0.5,
                sync=True,  # the bag's time waits for the planner: the same decisions under any load
                sync_participants=["path_planner"],
            )
        )
    )
    done = harness.spin_until(lambda: got_status[-1].state.ends_goal, timeout=240)
    assert done, (got_status, player.played)
    assert got_status[-1].state is PlannerState.ARRIVED, got_status
    assert len(got_points) == len(points), (got_points, points)
    for (x, y), (rx, ry) in zip(got_points, points):
        assert math.hypot(x - rx, y - ry) < 0.05, (got_points, points)

    # the same rays, in the same order
    def rays(statuses):  # "ray -30 deg" of each "following ray -30 deg to (x, y), plan n"
        return [s.detail.split(" to ")[0] for s in statuses if s.state is PlannerState.FOLLOWING]

    assert rays(got_status) == rays(status)
