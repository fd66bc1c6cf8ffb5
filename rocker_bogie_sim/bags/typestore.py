"""The message types bags hold: rosbags' ROS 2 Jazzy typestore plus rocker_bogie_sim_msgs from
msg_defs/ (the same .msg files interfaces/rocker_bogie_sim_msgs builds into the live type).

``message_definition(type)`` gives what a rosbag2 MCAP schema embeds (the ``ros2msg`` text
with every dependency after a ``====`` separator line) and the RIHS01 type description hash
that Jazzy records per topic. Both come from rosbags; the hash equals what rclpy reports for
the same type (a test checks it).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ..errors import BagError
from ..resources import share_dir

__all__ = ["package_typestore", "message_definition", "PACKAGE_TYPES", "INTERFACE_PACKAGE"]

#: The interface package built from msg_defs/ (interfaces/rocker_bogie_sim_msgs).
INTERFACE_PACKAGE = "rocker_bogie_sim_msgs"
PACKAGE_TYPES = (f"{INTERFACE_PACKAGE}/msg/WheelState", f"{INTERFACE_PACKAGE}/msg/PhysicsStep")


def _msg_defs_dir() -> Path:
    return share_dir() / "msg_defs"


@lru_cache(maxsize=1)
def package_typestore() -> Typestore:
    """Jazzy's standard types and this package's .msg files, registered once."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in PACKAGE_TYPES:
        path = _msg_defs_dir() / f"{name.rsplit('/', 1)[1]}.msg"
        if not path.is_file():
            raise BagError(f"message definition {path} is missing (msg_defs/ is installed into share/)")
        types.update(get_types_from_msg(path.read_text(), name))
    store.register(types)
    return store


@lru_cache(maxsize=None)
def message_definition(msgtype: str) -> tuple[str, str]:
    """(ros2msg definition text with dependencies, RIHS01 hash) of ``pkg/msg/Name``."""
    store = package_typestore()
    if msgtype not in store.types:
        raise BagError(
            f"unknown message type '{msgtype}': not a ROS 2 Jazzy type nor one of {', '.join(PACKAGE_TYPES)}"
        )
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)
