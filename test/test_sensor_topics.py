"""The senses on the wire (simulator node, pub/sub harness, the test holding simulated time):
one REP-105 TF tree with the sensors' frames, camera points on the terrain after the /tf
chain, the IMU at rest, and a rover driven as a Nav2 controller drives it: only /tf (map ->
base_footprint), odom and cmd_vel (Twist and TwistStamped)."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, PointCloud2

from rocker_bogie_sim.nodes.simulator import SimulatorNode
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.interfaces import TF_TYPE, message_class, unavailable_reason
from rocker_bogie_sim.ros.sensors import pose_of
from rocker_bogie_sim.ros.urdf import JOINT_NAMES
from rocker_bogie_sim.sensors import quaternion_matrix

pytestmark = pytest.mark.skipif(message_class(TF_TYPE) is None, reason=unavailable_reason(TF_TYPE))

ROBOT_FRAMES = {"base_link", *JOINT_NAMES, "imu_link", "camera_link"}


class Tf:
    """The latest transform of every child frame from /tf and /tf_static: {child: (parent, R,
    p, stamp s)}, and ``pose(child, root)`` composed up the tree."""

    def __init__(self, node):
        self.frames: dict[str, tuple] = {}
        self.stamps: dict[str, set] = {}
        node.create_subscription(message_class(TF_TYPE), "/tf", self.take, qos.TF)
        node.create_subscription(message_class(TF_TYPE), "/tf_static", self.take, qos.LATCHED)

    def take(self, msg) -> None:
        for t in msg.transforms:
            tr, r = t.transform.translation, t.transform.rotation
            stamp = t.header.stamp.sec + 1e-9 * t.header.stamp.nanosec
            self.frames[t.child_frame_id] = (
                t.header.frame_id,
                quaternion_matrix([r.x, r.y, r.z, r.w]),
                np.array([tr.x, tr.y, tr.z]),
                stamp,
            )

    def pose(self, child: str, root: str = "map"):
        R, p = np.eye(3), np.zeros(3)
        while child != root:
            parent, Rq, t, _ = self.frames[child]
            R, p = Rq @ R, Rq @ p + t
            child = parent
        return R, p


def cloud_points(msg: PointCloud2) -> np.ndarray:
    a = np.frombuffer(bytes(msg.data), dtype="<f4").reshape(msg.height * msg.width, 3).astype(float)
    return a[np.isfinite(a[:, 0])]


def test_one_tf_tree_holds_map_odom_footprint_the_robot_and_its_sensors(harness):
    node = harness.add(SimulatorNode(**harness.kw(terrain="flat", start_x=1.5, start_y=2.5)))
    node.advance(0.0)
    tf = Tf(harness.node("probe"))
    node.advance(0.5, after_step=harness.drain)
    assert harness.spin_until(lambda: ROBOT_FRAMES | {"odom", "base_footprint"} <= set(tf.frames))
    parents = {c: f[0] for c, f in tf.frames.items()}
    assert set(parents) == ROBOT_FRAMES | {"odom", "base_footprint"}
    roots = {p for p in parents.values() if p not in parents}
    assert roots == {"map"}  # one tree: every frame leads up to map, and only to it
    for child in parents:
        seen = set()
        while child != "map":
            assert child not in seen  # no loop
            seen.add(child)
            child = parents[child]
    assert (parents["odom"], parents["base_link"], parents["base_footprint"]) == ("map", "odom", "base_link")
    assert parents["imu_link"] == parents["camera_link"] == "base_link"


def test_without_localization_the_simulator_leaves_map_to_odom_to_the_user(harness):
    node = harness.add(
        SimulatorNode(**harness.kw(terrain="flat", start_x=1.5, start_y=2.5, localization="none"))
    )
    node.advance(0.0)
    tf = Tf(harness.node("probe"))
    node.advance(0.5, after_step=harness.drain)
    assert harness.spin_until(lambda: {"base_link", "base_footprint"} <= set(tf.frames))
    assert "odom" not in tf.frames and tf.frames["base_link"][0] == "odom"


def test_camera_points_lie_on_the_terrain_after_the_tf_chain(harness):
    node = harness.add(
        SimulatorNode(
            **harness.kw(
                terrain="hill_ahead",
                sensor_noise=False,
                camera_horizon=5.0,
                camera_width=160,
                camera_height=120,
            )
        )
    )
    node.advance(0.0)
    probe = harness.node("probe")
    tf, frames = Tf(probe), []
    probe.create_subscription(PointCloud2, "camera/points", frames.append, qos.STATE_SUB)
    poses = []
    probe.create_subscription(PoseStamped, "camera/pose", poses.append, qos.STATE_SUB)
    assert harness.spin_until(lambda: node.pub_camera.get_subscription_count() > 0)
    node.advance(1.0, after_step=harness.drain)
    # the state and a frame at one stamp: the model holds still meanwhile
    node.paused = True
    node.publish_state(force=True)
    node.camera_k = -1  # a frame is due now (the grid's last sample forgotten)
    assert node.publish_sensors() == [node.camera_topic, node.camera_pose_topic]  # with its true pose
    stamp = node.clock
    assert harness.spin_until(lambda: frames and abs(tf.frames["base_link"][3] - stamp) < 1e-9)
    msg = frames[-1]
    assert msg.header.frame_id == "camera_link" and (msg.height, msg.width) == (120, 120 * 4 // 3)
    assert abs(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec - stamp) < 1e-9
    R, p = tf.pose("camera_link")
    world = cloud_points(msg) @ R.T + p
    assert len(world) > 5000
    ground = node.terrain.height(world[:, 0], world[:, 1])
    assert np.abs(world[:, 2] - ground).max() < 1e-3  # float32 points, to the mm
    assert np.linalg.norm(world - p, axis=1).max() <= 5.0 + 1e-3
    assert world[:, 2].max() > 0.2  # the hill
    # camera/pose: the frame's pose in map at the frame's stamp, as the tf chain has it
    assert harness.spin_until(lambda: poses and poses[-1].header.stamp == msg.header.stamp)
    position, quaternion = pose_of(poses[-1])
    assert poses[-1].header.frame_id == "map"
    np.testing.assert_allclose(position, p, atol=1e-9)
    np.testing.assert_allclose(quaternion_matrix(quaternion), R, atol=1e-9)


def test_the_imu_at_rest_reads_gravity_in_the_body_and_fills_its_covariances(harness):
    node = harness.add(SimulatorNode(**harness.kw(terrain="side_slope", sensor_noise=False, imu_rate=20.0)))
    node.advance(0.0)
    probe = harness.node("probe")
    imus, truths = [], {}
    probe.create_subscription(Imu, "imu", imus.append, qos.STATE_SUB)
    probe.create_subscription(
        Odometry,
        "ground_truth/odom",
        lambda m: truths.__setitem__(round(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, 6), m),
        qos.STATE_SUB,
    )
    assert harness.spin_until(lambda: node.pub_imu.get_subscription_count() > 0)
    node.advance(2.0, after_step=harness.drain)
    assert len(imus) >= 30
    matched = 0
    for m in imus[5:]:
        t = round(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, 6)
        if t not in truths:
            continue
        matched += 1
        q = truths[t].pose.pose.orientation
        R = quaternion_matrix([q.x, q.y, q.z, q.w])
        a = m.linear_acceleration
        assert np.abs(np.array([a.x, a.y, a.z]) - R.T @ [0.0, 0.0, node.vehicle.g]).max() < 1e-6
        assert m.header.frame_id == "imu_link"
        assert min(m.orientation_covariance[0], m.angular_velocity_covariance[0]) > 0.0
    assert matched >= 10


@pytest.mark.parametrize("stamped", [False, True])
def test_a_nav2_style_controller_follows_a_route_through_tf_odom_and_cmd_vel(harness, stamped):
    """The controller sees what Nav2's does: map -> base_footprint from /tf, odom, and sends
    cmd_vel (Twist, or TwistStamped as Jazzy's diff_drive_controller takes it)."""
    node = harness.add(
        SimulatorNode(**harness.kw(terrain="flat", start_x=1.0, start_y=1.5, cmd_vel_stamped=stamped))
    )
    node.advance(0.0)
    probe = harness.node("controller")
    tf, odoms = Tf(probe), []
    probe.create_subscription(Odometry, "odom", odoms.append, qos.STATE_SUB)
    pub = probe.create_publisher(TwistStamped if stamped else Twist, "cmd_vel", qos.COMMAND)
    assert harness.spin_until(lambda: pub.get_subscription_count() > 0)
    route = [(2.5, 1.5), (3.5, 2.5), (3.5, 3.8)]
    reached = []

    def control() -> None:
        harness.drain()
        if "base_footprint" not in tf.frames or len(reached) == len(route):
            return
        R, p = tf.pose("base_footprint")
        gx, gy = route[len(reached)]
        if math.hypot(gx - p[0], gy - p[1]) < 0.1:
            reached.append((round(node.clock, 3), p[0], p[1]))
            return
        yaw = math.atan2(R[1, 0], R[0, 0])
        err = math.remainder(math.atan2(gy - p[1], gx - p[0]) - yaw, 2 * math.pi)
        twist = Twist()
        twist.linear.x = 0.1 if abs(err) < 0.6 else 0.0
        twist.angular.z = max(-0.8, min(0.8, 1.5 * err))
        if stamped:
            msg = TwistStamped(twist=twist)
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = "base_link"
            pub.publish(msg)
        else:
            pub.publish(twist)

    for _ in range(120):
        node.advance(0.5, after_step=control)
        if len(reached) == len(route):
            break
    assert len(reached) == len(route), (reached, tf.pose("base_footprint")[1])
    assert node.commands.rejected == 0
    assert len(odoms) > 100
    for m in odoms:  # never a zero covariance
        assert min(m.pose.covariance[k * 7] for k in range(6)) > 0.0
        assert min(m.twist.covariance[k * 7] for k in range(6)) > 0.0
