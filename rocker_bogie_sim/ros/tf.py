"""The rover's transforms as tf2_msgs/TFMessage: /tf (map -> odom -> base_link -> base_footprint
from ``ros.sensors``, and every joint of the URDF at the published joint angles) and /tf_static
(the URDF's fixed sensor mounts: imu_link, camera_link). The same tree robot_state_publisher
would compute from ``robot_description`` and ``joint_states``; each message carries one
stamp (simulated time).

tf2_msgs is not among the PyPI ROS wheels: ``make venv`` builds it (interfaces/build.py).
``tf_available()`` says whether it imports; the simulator publishes no /tf where it does not.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3
from std_msgs.msg import Header

from ..model.params import VehicleParams
from ..sensors.imu import matrix_quaternion
from . import conversions as cv
from .interfaces import TF_TYPE, message_class
from .urdf import BASE_LINK, Joint, joint_positions, robot_joints, rpy_matrix, sensor_mounts

__all__ = [
    "tf_available",
    "axis_angle_quaternion",
    "stamped_transform",
    "odom_transform",
    "joint_transforms",
    "state_tf",
    "static_tf",
]


def tf_available() -> bool:
    """True where tf2_msgs/msg/TFMessage has Python type support."""
    return message_class(TF_TYPE) is not None


def stamped_transform(stamp, parent: str, child: str, p, q: Quaternion) -> TransformStamped:
    """parent -> child at ``stamp``: translation ``p`` (m) and rotation ``q``."""
    return TransformStamped(
        header=Header(stamp=stamp, frame_id=parent),
        child_frame_id=child,
        transform=Transform(translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])), rotation=q),
    )


def axis_angle_quaternion(axis, angle: float) -> Quaternion:
    """The rotation by ``angle`` (rad) about a unit ``axis`` as a geometry_msgs/Quaternion."""
    s = math.sin(0.5 * angle)
    return Quaternion(x=axis[0] * s, y=axis[1] * s, z=axis[2] * s, w=math.cos(0.5 * angle))


def odom_transform(rec: dict, quat: np.ndarray, b: int = 0) -> TransformStamped:
    """odom -> base_link: the body centroid (m) and orientation, as ``odom`` publishes them."""
    q = quat[b]
    return stamped_transform(
        cv.to_stamp(float(rec["time"][b])),
        cv.ODOM_FRAME,
        BASE_LINK,
        (rec["x"][b], rec["y"][b], rec["z"][b]),
        Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def joint_transforms(
    joints: tuple[Joint, ...], positions: dict[str, float], t: float
) -> list[TransformStamped]:
    """parent -> child of every joint at ``positions`` (rad by joint name; mimic joints follow
    their leader), stamped ``t`` (s): the joint's origin, then its rotation about its axis
    (``urdf.joint_transform``, here as a quaternion)."""
    stamp = cv.to_stamp(t)
    out = []
    for j in joints:
        q = positions[j.mimic[0]] * j.mimic[1] if j.mimic else positions[j.name]
        out.append(
            stamped_transform(stamp, j.parent, j.child, j.xyz, axis_angle_quaternion(j.axis, float(q)))
        )
    return out


def state_tf(vehicle: VehicleParams | tuple[Joint, ...], rec: dict, quat: np.ndarray, b: int = 0, base=None):
    """The /tf message of one published state of ``Simulator.record()``: ``base`` (the
    transforms down to base_link, ``ros.sensors.sensor_transforms``; default odom -> base_link
    at the true pose) and the 16 joints' transforms, all stamped with ``rec['time']``."""
    TFMessage = message_class(TF_TYPE)
    joints = robot_joints(vehicle) if isinstance(vehicle, VehicleParams) else vehicle
    t = float(rec["time"][b])
    base = [odom_transform(rec, quat, b)] if base is None else list(base)
    return TFMessage(transforms=base + joint_transforms(joints, joint_positions(rec, b), t))


def static_tf(vehicle: VehicleParams, t: float = 0.0):
    """The /tf_static message: the URDF's fixed joints, base_link -> imu_link and camera_link
    (what robot_state_publisher sends for them)."""
    TFMessage = message_class(TF_TYPE)
    out = []
    for child, xyz, rpy in sensor_mounts(vehicle):
        x, y, z, w = (float(c) for c in matrix_quaternion(rpy_matrix(*rpy)))
        out.append(stamped_transform(cv.to_stamp(t), BASE_LINK, child, xyz, Quaternion(x=x, y=y, z=z, w=w)))
    return TFMessage(transforms=out)
