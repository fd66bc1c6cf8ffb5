"""The sample bag opens with the robot in 3D: bags/default_mission holds /tf, /tf_static,
robot_description and the terrain mesh; two independent readers (rosbags with its own Jazzy
typestore, and mcap + mcap-ros2-support from the embedded schemas) decode them; the schema
recorded for tf2_msgs/msg/TFMessage is the standard one; and the recorded transforms agree
with the recorded odometry (odom -> base_link the wheel odometry, map -> base_link the ground
truth) and with the model's kinematics of the recorded physics."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from rocker_bogie_sim.model.kinematics import configuration_from_pose, forward_kinematics
from rocker_bogie_sim.model.params import WHEEL_NAMES, load_vehicle
from rocker_bogie_sim.nodes.bag_recorder import DEFAULT_TOPICS
from rocker_bogie_sim.ros.urdf import JOINT_NAMES, robot_urdf

BAG = Path(__file__).resolve().parents[1] / "bags" / "default_mission"
ROBOT_TOPICS = ("/tf", "/tf_static", "/robot_description", "/terrain/mesh")
UPSTREAM_TFMESSAGE = "geometry_msgs/TransformStamped[] transforms"


def ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


def quat_matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.fixture(scope="module")
def rosbags_decoded():
    """Every message of the robot topics, /odom, /ground_truth/odom and /physics, decoded by
    rosbags: the standard types with rosbags' own Jazzy store, PhysicsStep from the definition
    the bag embeds."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, list] = {}
    with Reader(BAG) as r:
        for c in r.connections:
            if c.msgtype not in store.types:  # the package's own: from the bag, not from this package
                for i, part in enumerate(c.msgdef.data.split("=" * 80 + "\n")):
                    name, text = (
                        (c.msgtype, part)
                        if i == 0
                        else (
                            part.split("\n", 1)[0][len("MSG: ") :].replace("/", "/msg/", 1),
                            part.split("\n", 1)[1],
                        )
                    )
                    if name not in store.types:
                        store.register(get_types_from_msg(text, name))
        wanted = [
            c for c in r.connections if c.topic in ROBOT_TOPICS + ("/odom", "/ground_truth/odom", "/physics")
        ]
        for c, t, raw in r.messages(connections=wanted):
            out.setdefault(c.topic, []).append(store.deserialize_cdr(raw, c.msgtype))
    return out


def test_recorder_records_the_robot_model_by_default():
    assert {"/tf", "/tf_static", "robot_description", "terrain/mesh"} <= set(DEFAULT_TOPICS)
    meta = yaml.safe_load((BAG / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(ROBOT_TOPICS) <= set(topics)
    from rosbags.typesys import Stores, get_typestore

    tf = topics["/tf"]["topic_metadata"]
    assert tf["type"] == "tf2_msgs/msg/TFMessage"
    assert tf["type_description_hash"] == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(
        "tf2_msgs/msg/TFMessage"
    )
    assert (
        topics["/tf_static"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    )
    assert topics["/tf"]["message_count"] > 1000 and topics["/robot_description"]["message_count"] == 1


def test_rosbags_decodes_tf_and_robot_description(rosbags_decoded):
    tf, static, desc = (
        rosbags_decoded["/tf"],
        rosbags_decoded["/tf_static"],
        rosbags_decoded["/robot_description"],
    )
    children = {t.child_frame_id: t.header.frame_id for t in tf[0].transforms}
    assert set(children) == {"odom", "base_link", "base_footprint", *JOINT_NAMES}
    assert (children["odom"], children["base_link"], children["base_footprint"]) == (
        "map",
        "odom",
        "base_link",
    )
    assert len({ns(t.header.stamp) for t in tf[-1].transforms}) == 1  # one stamp per state
    fixed = {t.child_frame_id: t.header.frame_id for t in static[0].transforms}
    assert fixed == {"imu_link": "base_link", "camera_link": "base_link"}
    root = ET.fromstring(desc[0].data)
    moving = [j.get("name") for j in root.findall("joint") if j.get("type") != "fixed"]
    assert moving == list(JOINT_NAMES)
    current = ET.fromstring(robot_urdf(load_vehicle("rocky3")))
    assert {k.get("name") for k in root.findall("link")} == {k.get("name") for k in current.findall("link")}
    mesh = rosbags_decoded["/terrain/mesh"][0]
    assert (
        mesh.type == 11 and len(mesh.points) % 3 == 0 and len(mesh.colors) == len(mesh.points)
    )  # TRIANGLE_LIST


def test_mcap_ros2_decodes_them_from_the_embedded_standard_schemas():
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    seen: dict[str, int] = {}
    schemas = {}
    (mcap_file,) = sorted(BAG.glob("*.mcap"))
    with open(mcap_file, "rb") as fh:
        for schema, channel, message, decoded in make_reader(
            fh, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages(topics=list(ROBOT_TOPICS)):
            schemas[schema.name] = (schema.encoding, schema.data.decode())
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if channel.topic == "/robot_description":
                assert ET.fromstring(decoded.data).get("name") == "rocky3"
            elif channel.topic == "/tf":
                assert len(decoded.transforms) == 3 + len(JOINT_NAMES)
                assert [t.child_frame_id for t in decoded.transforms[:3]] == [
                    "odom",
                    "base_link",
                    "base_footprint",
                ]
    assert set(seen) == set(ROBOT_TOPICS) and seen["/robot_description"] == 1
    encoding, text = schemas["tf2_msgs/msg/TFMessage"]
    assert encoding == "ros2msg"
    assert text.split("\n")[0] == UPSTREAM_TFMESSAGE  # upstream's definition, then its dependencies
    assert "MSG: geometry_msgs/TransformStamped\n" in text and schemas["std_msgs/msg/String"][1].startswith(
        "string data"
    )


def test_recorded_tf_is_the_recorded_odometry_and_the_models_kinematics(rosbags_decoded):
    tf = {ns(m.transforms[0].header.stamp): m for m in rosbags_decoded["/tf"]}
    odom = {ns(m.header.stamp): m for m in rosbags_decoded["/odom"]}
    truth = {ns(m.header.stamp): m for m in rosbags_decoded["/ground_truth/odom"]}
    physics = {ns(m.stamp): m for m in rosbags_decoded["/physics"]}
    both = sorted(set(tf) & set(odom) & set(truth))
    assert len(both) > 1000
    for t in both:
        frames = {x.child_frame_id: x for x in tf[t].transforms}
        base = frames["base_link"].transform
        pose = odom[t].pose.pose
        assert (base.translation.x, base.translation.y, base.translation.z) == (
            pose.position.x,
            pose.position.y,
            pose.position.z,
        )
        assert (base.rotation.x, base.rotation.y, base.rotation.z, base.rotation.w) == (
            pose.orientation.x,
            pose.orientation.y,
            pose.orientation.z,
            pose.orientation.w,
        )
    for t in both[:: max(1, len(both) // 50)]:  # map -> odom -> base_link is the ground truth
        frames = {x.child_frame_id: x for x in tf[t].transforms}
        R, p = np.eye(3), np.zeros(3)
        for child in ("base_link", "odom"):
            x = frames[child].transform
            Rq = quat_matrix(x.rotation)
            R, p = Rq @ R, Rq @ p + np.array([x.translation.x, x.translation.y, x.translation.z])
        gt = truth[t].pose.pose
        assert np.abs(p - [gt.position.x, gt.position.y, gt.position.z]).max() < 1e-9
        assert np.abs(R - quat_matrix(gt.orientation)).max() < 1e-9
    v = load_vehicle("rocky3")
    common = sorted(set(tf) & set(physics))
    assert len(common) > 1000
    worst = 0.0
    for t in common[:: max(1, len(common) // 50)]:
        frames = {x.child_frame_id: x for x in tf[t].transforms}
        ph = physics[t]
        q = ph.pose.orientation
        cfg = configuration_from_pose(
            [ph.pose.position.x, ph.pose.position.y, ph.pose.position.z],
            [q.x, q.y, q.z, q.w],
            ph.rocker_left,
            ph.bogie_left,
            ph.bogie_right,
            [w.steering_angle for w in ph.wheels],
        )
        kin = forward_kinematics(v, cfg)
        for k, w in enumerate(WHEEL_NAMES):
            child, R, p = f"{w}_wheel", np.eye(3), np.zeros(3)
            while child != "map":
                x = frames[child]
                Rq = quat_matrix(x.transform.rotation)
                tr = x.transform.translation
                R, p = Rq @ R, Rq @ p + np.array([tr.x, tr.y, tr.z])
                child = x.header.frame_id
            worst = max(worst, float(np.abs(p - kin.wheel_centres[k]).max()))
    assert worst < 1e-9
