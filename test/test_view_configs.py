"""config/rviz and config/foxglove: they parse, show the robot model from robot_description,
tf, the terrain mesh and odometry, and name only topics the nodes publish or take."""

import json
from pathlib import Path

import yaml

from rocker_bogie_sim.nodes.bag_recorder import DEFAULT_TOPICS

CONFIG = Path(__file__).resolve().parents[1] / "config"
#: what the nodes publish: the recorder's default topics, and the camera's (not recorded by default)
TOPICS = {t if t.startswith("/") else f"/{t}" for t in DEFAULT_TOPICS} | {
    "/traversability/costmap_updates",
    "/elevation_map/known_updates",
    "/camera/points",
}


def _topic_values(node):
    """Every ``Topic: {Value: /name}`` (and a RobotModel's Description Topic) in an RViz tree."""
    if isinstance(node, dict):
        for key, val in node.items():
            if key in ("Topic", "Description Topic", "Update Topic") and isinstance(val, dict):
                yield val["Value"]
            else:
                yield from _topic_values(val)
    elif isinstance(node, list):
        for item in node:
            yield from _topic_values(item)


def test_rviz_config_shows_the_robot_model_tf_mesh_and_odometry():
    (path,) = sorted((CONFIG / "rviz").glob("*.rviz"))
    cfg = yaml.safe_load(path.read_text())
    vm = cfg["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "map"
    displays = {d["Class"]: d for d in vm["Displays"]}
    model = displays["rviz_default_plugins/RobotModel"]
    assert (
        model["Description Source"] == "Topic" and model["Description Topic"]["Value"] == "/robot_description"
    )
    assert (
        model["Description Topic"]["Durability Policy"] == "Transient Local"
    )  # latched: a late RViz still gets it
    odometry = {d["Topic"]["Value"] for d in vm["Displays"] if d["Class"] == "rviz_default_plugins/Odometry"}
    assert "rviz_default_plugins/TF" in displays and odometry == {"/odom", "/ground_truth/odom"}
    clouds = {d["Topic"]["Value"] for d in vm["Displays"] if d["Class"] == "rviz_default_plugins/PointCloud2"}
    assert clouds == {"/camera/points", "/elevation_map"}  # the mast camera; the sensed map
    assert displays["rviz_default_plugins/Marker"]["Topic"]["Value"] == "/terrain/mesh"
    assert set(_topic_values(vm)) <= TOPICS, set(_topic_values(vm)) - TOPICS


def test_foxglove_layout_shows_the_urdf_from_robot_description_and_the_terrain_mesh():
    (path,) = sorted((CONFIG / "foxglove").glob("*.json"))
    layout = json.loads(path.read_text())
    panels = layout["configById"]
    three_d = next(v for k, v in panels.items() if k.startswith("3D!"))
    urdf = next(layer for layer in three_d["layers"].values() if layer["layerId"] == "foxglove.Urdf")
    assert urdf["sourceType"] == "topic" and urdf["topic"] == "/robot_description"
    assert three_d["followTf"] == "base_link"
    assert three_d["topics"]["/terrain/mesh"]["visible"] and three_d["topics"]["/odom"]["visible"]
    assert (
        three_d["topics"]["/ground_truth/odom"]["visible"] and three_d["topics"]["/camera/points"]["visible"]
    )
    assert [p["value"] for p in panels["Plot!imu"]["paths"]] == [
        f"/imu.linear_acceleration.{a}" for a in "xyz"
    ]
    assert set(three_d["topics"]) <= TOPICS
    # live (the live_view node): the goal tool and the Publish panel send what it lets through
    from rocker_bogie_sim.ros.live import CLIENT_TOPICS

    assert three_d["publish"]["type"] == "pose" and three_d["publish"]["poseTopic"] == "/goal_pose"
    publish = panels["Publish!cmd_vel"]
    assert publish["topicName"] == "/cmd_vel" and publish["datatype"] == "geometry_msgs/msg/Twist"
    assert json.loads(publish["value"])["linear"]["x"] == 0.05
    assert {"cmd_vel", "goal_pose"} <= set(CLIENT_TOPICS)
    assert any(k.startswith("Parameters!") for k in panels)

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)  # every panel placed, none missing
