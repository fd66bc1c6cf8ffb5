"""rosbag2 bags (metadata.yaml v9 + MCAP storage) written and read without rosbag2_py.

No rclpy here: QoS profiles are plain dicts in the v9 layout; ros/ translates them.
"""

from .metadata import QOS_DEFAULT_DURATION, check_metadata, qos_dict
from .reader import BagMessage, BagReader
from .recover import recover_bag
from .typestore import message_definition, package_typestore
from .writer import BagWriter

__all__ = [
    "BagWriter",
    "BagReader",
    "BagMessage",
    "recover_bag",
    "package_typestore",
    "message_definition",
    "check_metadata",
    "qos_dict",
    "QOS_DEFAULT_DURATION",
]
