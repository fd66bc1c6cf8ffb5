"""The interface packages built into the venv (interfaces/build.py): tf2_msgs as upstream
defines it, rocker_bogie_sim_msgs from msg_defs/, both equal to what bags record; the set-up
without a compiler; the CMake package built by colcon as on a full ROS 2 install."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rocker_bogie_sim.bags.typestore import PACKAGE_TYPES, message_definition
from rocker_bogie_sim.ros.interfaces import TF_TYPE, message_class, unavailable_reason

REPO = Path(__file__).resolve().parents[1]
VENV = Path(sys.executable).parent.parent
#: upstream ros2/geometry2 tf2_msgs/msg/TFMessage.msg (Jazzy), byte for byte
UPSTREAM_TFMESSAGE = "geometry_msgs/TransformStamped[] transforms\n"


def needs(msgtype: str):
    return pytest.mark.skipif(message_class(msgtype) is None, reason=unavailable_reason(msgtype))


def rclpy_hash(harness, msgtype: str) -> str:
    from rocker_bogie_sim.nodes.bag_recorder import rihs01

    node = harness.node("hash_probe")
    topic = f"hash_{msgtype.rsplit('/', 1)[1].lower()}"
    node.create_publisher(message_class(msgtype), topic, 1)
    info = node.get_publishers_info_by_topic(f"/{harness.namespace}/{topic}")[0]
    assert info.topic_type == msgtype
    return rihs01(info.topic_type_hash)


def test_tf2_msgs_source_is_upstreams_definition():
    assert (REPO / "interfaces/tf2_msgs/msg/TFMessage.msg").read_text() == UPSTREAM_TFMESSAGE
    assert (REPO / "interfaces/tf2_msgs/COLCON_IGNORE").is_file()  # a full install keeps the real one
    text, _ = message_definition(TF_TYPE)
    assert text.split("\n=====")[0] + "\n" == UPSTREAM_TFMESSAGE  # what bags record for it


@needs(TF_TYPE)
def test_built_tfmessage_has_the_standard_type_hash(harness):
    assert rclpy_hash(harness, TF_TYPE) == message_definition(TF_TYPE)[1]
    # the hash is the standard one: rosbags' own Jazzy store, not a definition of ours
    from rosbags.typesys import Stores, get_typestore

    assert message_definition(TF_TYPE)[1] == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(TF_TYPE)


@pytest.mark.parametrize("msgtype", PACKAGE_TYPES)
def test_live_package_types_equal_the_bag_typestore(harness, msgtype):
    if message_class(msgtype) is None:
        pytest.skip(unavailable_reason(msgtype))
    assert (
        rclpy_hash(harness, msgtype) == message_definition(msgtype)[1]
    )  # same fields, same names, same types


@needs(PACKAGE_TYPES[1])
def test_physics_step_bytes_deserialize_into_the_live_type():
    from rclpy.serialization import deserialize_message
    from test_bags import physics_messages

    ((t, raw),) = physics_messages(1)
    msg = deserialize_message(raw, message_class(PACKAGE_TYPES[1]))
    assert msg.stamp.sec * 10**9 + msg.stamp.nanosec == t
    assert [w.name for w in msg.wheels][:2] == ["front_left", "middle_left"] and msg.status == "running"


@pytest.mark.slow
def test_without_a_compiler_the_setup_says_so_and_goes_on(tmp_path):
    stamp = tmp_path / "stamp"
    env = dict(os.environ, PATH=str(tmp_path), CC="", CXX="")
    out = subprocess.run(
        [sys.executable, str(REPO / "interfaces/build.py"), "--prefix", str(VENV), "--stamp", str(stamp)],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert out.returncode == 0, out.stderr
    assert "NOT BUILT (tf2_msgs, rocker_bogie_sim_msgs)" in out.stderr and "no cmake" in out.stderr
    assert "does not publish /tf" in out.stderr
    assert not stamp.exists()  # tried again on the next make


@pytest.mark.slow
def test_build_script_refuses_an_unknown_package():
    out = subprocess.run(
        [sys.executable, str(REPO / "interfaces/build.py"), "--prefix", str(VENV), "nav2_msgs"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "unknown package 'nav2_msgs'" in out.stderr


@pytest.mark.slow
@needs(PACKAGE_TYPES[1])  # the compiler and the venv's rosidl are there
def test_colcon_builds_the_interface_package_as_on_a_full_install(install_tree):
    """As the README says:
    colcon build --paths src/rocker_bogie_sim src/rocker_bogie_sim/interfaces/rocker_bogie_sim_msgs
    (the ``install_tree`` fixture runs exactly that)."""
    tmp_path = install_tree
    bin_ = VENV / "bin"
    assert not (tmp_path / "install" / "tf2_msgs").exists()
    probe = (
        "import rocker_bogie_sim_msgs.msg as m; from rocker_bogie_sim_msgs.msg import PhysicsStep; "
        "print(m.__file__); print(len(PhysicsStep().wheels))"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    run = subprocess.run(
        ["bash", "-c", f". install/setup.sh && {bin_ / 'python'} -c '{probe}'"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert run.returncode == 0, run.stderr
    where, wheels = run.stdout.split()
    assert where.startswith(str(tmp_path / "install" / "rocker_bogie_sim_msgs")) and wheels == "6"
    share = tmp_path / "install" / "rocker_bogie_sim_msgs" / "share" / "rocker_bogie_sim_msgs" / "msg"
    assert (share / "PhysicsStep.msg").read_text() == (REPO / "msg_defs" / "PhysicsStep.msg").read_text()
