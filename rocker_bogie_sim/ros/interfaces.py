"""The interface types this Python can put on the wire, and why not where it cannot.

``tf2_msgs`` and ``rocker_bogie_sim_msgs`` are not among the PyPI ROS wheels: ``make venv``
builds them into the venv (interfaces/build.py, which needs gcc, g++ and cmake); a full ROS 2
install has tf2_msgs, and colcon builds rocker_bogie_sim_msgs. Where a type is missing the
nodes leave its topics out and say so once; nothing else depends on them.
"""

from __future__ import annotations

import importlib

__all__ = ["message_class", "unavailable_reason", "TF_TYPE"]

TF_TYPE = "tf2_msgs/msg/TFMessage"


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name``, or None when there is no type support."""
    pkg, kind, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError):
        return None


def unavailable_reason(msgtype: str) -> str:
    """Why ``msgtype`` cannot be used here, for a log line or a test's skip reason."""
    pkg = msgtype.split("/")[0]
    return (
        f"{msgtype} has no Python type support here: {pkg} is not installed "
        "(in the venv, make venv builds it with interfaces/build.py, which needs gcc, g++ and cmake)"
    )
