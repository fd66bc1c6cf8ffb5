"""The simulator's robot model on the wire: /tf is one REP-105 tree (map -> odom -> base_link
-> base_footprint and the joints) whose odom -> base_link is the wheel odometry, whose map ->
base_link is the ground truth and whose wheel frames are the model's wheel centres at the same
stamp, /tf_static and robot_description are latched, the terrain mesh, the live
physics topic, and everything but /tf without tf2_msgs. Pub/sub harness, bounded waits."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import Marker

from rocker_bogie_sim.bags.physics import PHYSICS_TYPE
from rocker_bogie_sim.model.params import WHEEL_NAMES, load_vehicle
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.nodes.simulator import SimulatorNode
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.conversions import from_stamp
from rocker_bogie_sim.ros.interfaces import TF_TYPE, message_class, unavailable_reason
from rocker_bogie_sim.ros.terrain_mesh import ROCK_RAMP, SAND_RAMP, mesh_nodes, mesh_stride, mesh_triangles
from rocker_bogie_sim.ros.urdf import JOINT_NAMES, robot_urdf

needs_tf = pytest.mark.skipif(message_class(TF_TYPE) is None, reason=unavailable_reason(TF_TYPE))
#: on the flank of hill_ahead's mound: roll, pitch, rockers and bogies all non-zero
ON_THE_HILL = dict(terrain="hill_ahead", start_x=3.3, start_y=2.1, start_yaw=0.4, real_time_factor=50.0)


class Frames:
    """Every /tf message by stamp (ns): {stamp: {child: (parent, p, q)}}."""

    def __init__(self):
        self.by_stamp: dict[int, dict] = {}

    def __call__(self, msg):
        for t in msg.transforms:
            ns = t.header.stamp.sec * 10**9 + t.header.stamp.nanosec
            tr, r = t.transform.translation, t.transform.rotation
            self.by_stamp.setdefault(ns, {})[t.child_frame_id] = (
                t.header.frame_id,
                np.array([tr.x, tr.y, tr.z]),
                np.array([r.x, r.y, r.z, r.w]),
            )


def quat_matrix(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def in_frame(frames: dict, child: str, root: str = "map"):
    """(R, p) of ``child`` in ``root``, composing the transforms up the tree."""
    R, p = np.eye(3), np.zeros(3)
    while child != root:
        parent, t, q = frames[child]
        Rq = quat_matrix(q)
        R, p = Rq @ R, Rq @ p + t
        child = parent
    return R, p


def by_stamp(box: dict):
    """A callback that keeps each message in ``box`` under its stamp (ns)."""
    return lambda m: box.__setitem__(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m)


def assert_one_rep105_tree(f: dict) -> None:
    """map -> odom -> base_link -> base_footprint, and base_link -> rockers -> bogies ->
    steering -> wheels, every joint of joint_states."""
    assert set(f) == {"odom", "base_link", "base_footprint", *JOINT_NAMES}
    assert (f["odom"][0], f["base_link"][0], f["base_footprint"][0]) == ("map", "odom", "base_link")
    assert [f[f"bogie_{s}"][0] for s in ("left", "right")] == ["rocker_left", "rocker_right"]
    assert f["rear_left_steering"][0] == "rocker_left" and f["front_left_wheel"][0] == "front_left_steering"


def assert_base_link_is_odometry_in_odom_and_truth_in_map(f: dict, odom: Odometry, truth: Odometry) -> None:
    """base_link in odom is the wheel odometry's pose, bit for bit; in map, the ground truth."""
    od = odom.pose.pose
    assert odom.header.frame_id == "odom" and truth.header.frame_id == "map"
    assert f["base_link"][1].tolist() == [od.position.x, od.position.y, od.position.z]
    assert f["base_link"][2].tolist() == [
        od.orientation.x,
        od.orientation.y,
        od.orientation.z,
        od.orientation.w,
    ]
    gt = truth.pose.pose
    R_map, p_map = in_frame(f, "base_link")
    assert np.abs(p_map - [gt.position.x, gt.position.y, gt.position.z]).max() < 1e-9
    q = gt.orientation
    assert np.abs(R_map - quat_matrix([q.x, q.y, q.z, q.w])).max() < 1e-9


def assert_base_footprint_below_base_link(f: dict, terrain) -> None:
    """base_footprint: on the ground below base_link, level, with base_link's heading."""
    R_map, p_map = in_frame(f, "base_link")
    R_fp, p_fp = in_frame(f, "base_footprint")
    assert p_fp[:2] == pytest.approx(p_map[:2], abs=1e-9)
    assert p_fp[2] == pytest.approx(float(terrain.height(p_map[0], p_map[1])), abs=1e-9)
    assert R_fp[2, 2] == pytest.approx(1.0, abs=1e-12)
    assert math.atan2(R_fp[1, 0], R_fp[0, 0]) == pytest.approx(math.atan2(R_map[1, 0], R_map[0, 0]), abs=1e-9)


def assert_frames_are_the_models(f: dict, kin) -> None:
    """The wheel frames are the model's wheel centres now, the pivots its pivots, base_link
    its body frame."""
    for k, w in enumerate(WHEEL_NAMES):
        assert np.abs(in_frame(f, f"{w}_wheel")[1] - kin.wheel_centres[0, k]).max() < 1e-9, w
    for s, side in enumerate(("left", "right")):
        assert np.abs(in_frame(f, f"rocker_{side}")[1] - kin.rocker_pivots[0, s]).max() < 1e-9
        assert np.abs(in_frame(f, f"bogie_{side}")[1] - kin.bogie_pivots[0, s]).max() < 1e-9
    assert np.abs(in_frame(f, "base_link")[0] - kin.body_frame[0]).max() < 1e-12


def assert_joints_are_joint_states(f: dict, joints: JointState) -> None:
    """The joints are the ones joint_states published at that stamp, and not trivially zero."""
    js = dict(zip(joints.name, joints.position))
    assert min(abs(js[n]) for n in ("rocker_left", "bogie_left", "bogie_right", "front_left_steering")) > 1e-3
    for name in ("rocker_left", "bogie_right"):  # rotation about the parent's y by the joint angle
        parent = f[name][0]
        R = in_frame(f, parent)[0].T @ in_frame(f, name)[0]
        assert R[0, 0] == pytest.approx(math.cos(js[name]), abs=1e-12) and R[0, 2] == pytest.approx(
            math.sin(js[name]), abs=1e-12
        )
    spin = in_frame(f, "front_left_steering")[0].T @ in_frame(f, "front_left_wheel")[0]
    assert math.atan2(spin[0, 2], spin[0, 0]) == pytest.approx(
        math.remainder(js["front_left_wheel"], 2 * math.pi), abs=1e-9
    )


@needs_tf
def test_tf_is_one_tree_base_link_is_the_truth_in_map_and_wheel_odometry_in_odom(harness):
    node = harness.add(SimulatorNode(**harness.kw(**ON_THE_HILL)))
    node.advance(0.0)  # the test holds the clock from here (the wall-clock timer stops)
    probe = harness.node("probe")
    frames, odoms, truths, joints = Frames(), {}, {}, {}
    probe.create_subscription(message_class(TF_TYPE), "/tf", frames, qos.TF)
    probe.create_subscription(Odometry, "odom", by_stamp(odoms), qos.STATE_PUB)
    probe.create_subscription(Odometry, "ground_truth/odom", by_stamp(truths), qos.STATE_PUB)
    probe.create_subscription(JointState, "joint_states", by_stamp(joints), qos.STATE_PUB)
    steer = probe.create_publisher(Float64MultiArray, "cmd_steering", qos.COMMAND)
    assert harness.spin_until(lambda: steer.get_subscription_count() > 0)
    # steer and drive for exactly 2 simulated seconds (the test holds the clock, so the pose is
    # the same on any machine): steering and spin angles non-zero, on the mound's flank
    node.advance(
        2.0, after_step=lambda: (steer.publish(Float64MultiArray(data=[0.05, 0.3])), harness.drain())
    )
    assert node.clock == pytest.approx(2.0, abs=1e-9) and len(frames.by_stamp) >= 5
    node.paused = True  # the model holds still: its state is the one we publish next
    node.publish_state(force=True)
    stamp = int(round(node.clock * 1e9))
    assert harness.spin_until(
        lambda: stamp in frames.by_stamp and stamp in odoms and stamp in truths and stamp in joints,
        timeout=20,
    )
    f = frames.by_stamp[stamp]
    assert_one_rep105_tree(f)
    assert_base_link_is_odometry_in_odom_and_truth_in_map(f, odoms[stamp], truths[stamp])
    assert_base_footprint_below_base_link(f, node.terrain)
    assert_frames_are_the_models(f, node.sim.kin)
    assert_joints_are_joint_states(f, joints[stamp])


@needs_tf
def test_tf_static_and_robot_description_are_latched(harness):
    harness.add(SimulatorNode(**harness.kw(terrain="flat", start_x=1.5, start_y=2.5, real_time_factor=20.0)))
    probe = harness.node("late")
    got = {}
    probe.create_subscription(
        message_class(TF_TYPE), "/tf_static", lambda m: got.__setitem__("static", m), qos.LATCHED
    )
    probe.create_subscription(String, "robot_description", lambda m: got.__setitem__("urdf", m), qos.LATCHED)
    assert harness.spin_until(lambda: len(got) == 2, timeout=20)  # subscribed after the publish
    # the URDF's fixed joints: the IMU on base_link, the camera on its mast pitched down
    mounts = {t.child_frame_id: t for t in got["static"].transforms}
    assert set(mounts) == {"imu_link", "camera_link"}
    assert {t.header.frame_id for t in mounts.values()} == {"base_link"}
    r, p = mounts["imu_link"].transform.rotation, mounts["imu_link"].transform.translation
    assert (p.x, p.y, p.z, r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    v = load_vehicle("rocky3")
    r, p = mounts["camera_link"].transform.rotation, mounts["camera_link"].transform.translation
    assert (p.x, p.y, p.z) == (v.mast_x, 0.0, v.mast_height)
    R = quat_matrix([r.x, r.y, r.z, r.w])
    # the optical axis (x) dips below the horizon by camera_tilt
    assert R[:, 0] == pytest.approx([math.cos(v.camera_tilt), 0.0, -math.sin(v.camera_tilt)], abs=1e-12)
    assert got["urdf"].data == robot_urdf(load_vehicle("rocky3"))
    assert ET.fromstring(got["urdf"].data).get("name") == "rocky3"


def test_without_tf2_msgs_everything_else_is_published(harness, monkeypatch):
    import rocker_bogie_sim.nodes.simulator as sim_mod

    monkeypatch.setattr(sim_mod, "message_class", lambda msgtype: None)  # as in a venv without a compiler
    node = harness.add(
        SimulatorNode(**harness.kw(terrain="flat", start_x=1.5, start_y=2.5, real_time_factor=20.0))
    )
    assert node.pub_tf is None and node.pub_physics is None
    probe = harness.node("probe")
    got = {}
    probe.create_subscription(String, "robot_description", lambda m: got.__setitem__("urdf", m), qos.LATCHED)
    probe.create_subscription(Odometry, "odom", lambda m: got.__setitem__("odom", m), qos.STATE_SUB)
    assert harness.spin_until(lambda: len(got) == 2, timeout=20)
    mine = [
        t
        for t, _ in probe.get_topic_names_and_types()
        if t.startswith(f"/{harness.namespace}/") or t.startswith("/tf")
    ]
    assert f"/{harness.namespace}/terrain/mesh" in mine and not any(t.startswith("/tf") for t in mine)


@pytest.mark.skipif(message_class(PHYSICS_TYPE) is None, reason=unavailable_reason(PHYSICS_TYPE))
def test_physics_is_published_every_model_step_while_subscribed(harness):
    node = harness.add(
        SimulatorNode(**harness.kw(terrain="flat", start_x=1.5, start_y=2.5, real_time_factor=50.0))
    )
    probe = harness.node("probe")
    got = []
    probe.create_subscription(
        message_class(PHYSICS_TYPE),
        "physics",
        got.append,
        qos.QoSProfile(depth=1000, reliability=qos.ReliabilityPolicy.RELIABLE),
    )
    assert harness.spin_until(lambda: len(got) >= 60, timeout=60)
    t = np.array([from_stamp(m.stamp) for m in got])
    dt = np.array([m.dt for m in got])
    assert np.all(np.diff(t) > 0)
    assert np.allclose(np.diff(t), dt[1:], atol=2e-9)  # consecutive: no step left out
    weight = sum(w.normal_force for w in got[-1].wheels)
    assert weight == pytest.approx(node.sim.m_t * node.sim.vehicle.g, rel=0.02)


# -- the terrain mesh ------------------------------------------------------------------------


def test_mesh_keeps_every_kth_node_and_the_last():
    assert mesh_stride((11, 3), 5) == 2 and mesh_stride((3, 12), 5) == 3  # the longer side decides
    assert mesh_stride((5, 5), 100) == 1
    assert mesh_nodes(11, 2).tolist() == [0, 2, 4, 6, 8, 10]
    assert mesh_nodes(12, 3).tolist() == [0, 3, 6, 9, 11]  # 4 cells <= 5
    assert mesh_nodes(5, 1).tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="max_cells = 0"):
        mesh_stride((5, 5), 0)


def test_mesh_triangles_cover_the_map_face_up_and_are_coloured_by_height_and_soil():
    t = load_terrain("terrain_I")  # a ramp on rock, 501 x 501 nodes
    verts, cols = mesh_triangles(t, max_cells=50)
    assert verts.shape == (2 * 50 * 50, 3, 3) and cols.shape == (2 * 50 * 50, 3, 4)
    n = np.cross(verts[:, 1] - verts[:, 0], verts[:, 2] - verts[:, 0])
    assert np.all(n[:, 2] > 0)  # counter-clockwise from above
    x0, x1, y0, y1 = t.bounds
    assert (verts[..., 0].min(), verts[..., 0].max(), verts[..., 1].min(), verts[..., 1].max()) == (
        x0,
        x1,
        y0,
        y1,
    )
    z = verts[..., 2].ravel()
    assert np.allclose(z, t.height(verts[..., 0].ravel(), verts[..., 1].ravel()), atol=1e-12)  # nodes, exact
    c = cols.reshape(-1, 4)
    assert np.allclose(c[z.argmin(), :3], ROCK_RAMP[0]) and np.allclose(c[z.argmax(), :3], ROCK_RAMP[1])
    sand = load_terrain("terrain_I", soil="sand")
    _, scol = mesh_triangles(sand, max_cells=50)
    assert np.allclose(scol.reshape(-1, 4)[z.argmax(), :3], SAND_RAMP[1])


def test_simulator_publishes_the_mesh_latched(harness):
    harness.add(
        SimulatorNode(**harness.kw(terrain="hill_ahead", terrain_mesh_cells=40, real_time_factor=20.0))
    )
    probe = harness.node("late")
    got = []
    probe.create_subscription(Marker, "terrain/mesh", got.append, qos.LATCHED)
    assert harness.spin_until(lambda: got, timeout=20)
    m = got[0]
    assert m.type == Marker.TRIANGLE_LIST and m.header.frame_id == "map"
    assert len(m.points) == len(m.colors) == 3 * 2 * 40 * 25  # 160 x 100 cells at stride 4
    h = load_terrain("hill_ahead").heights
    kept = h[
        np.ix_(mesh_nodes(161, 4), mesh_nodes(101, 4))
    ]  # the nodes at stride 4 (the peak's column is not one)
    assert max(p.z for p in m.points) == float(kept.max()) and min(p.z for p in m.points) == float(kept.min())
    assert float(kept.max()) == pytest.approx(float(h.max()), abs=0.02)
