"""The rover's transforms as tf2_msgs/TFMessage: /tf (odom -> base_link and every joint of the
URDF at the published joint angles) and /tf_static (map -> odom, the identity: the simulator
knows the true pose). The same tree robot_state_publisher would compute from
``robot_description`` and ``joint_states``; each message carries one stamp (simulated time).

tf2_msgs is not among the PyPI ROS wheels: ``make venv`` builds it (interfaces/build.py).
``tf_available()`` says whether it imports; the simulator publishes no /tf where it does not.
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Quaternion, Transform, TransformStamped, Vector3

from ..model.params import VehicleParams
from . import conversions as cv
from .interfaces import TF_TYPE, message_class
from .urdf import BASE_LINK, Joint, joint_positions, joint_transform, robot_joints

__all__ = ["tf_available", "rotation_quaternion", "odom_transform", "joint_transforms", "state_tf", "static_tf"]


def tf_available() -> bool:
    """True where tf2_msgs/msg/TFMessage has Python type support."""
    return message_class(TF_TYPE) is not None


def rotation_quaternion(R: np.ndarray) -> Quaternion:
    """A rotation matrix as a unit geometry_msgs/Quaternion (Shepperd's method: stable for
    every angle, w >= 0)."""
    m = np.asarray(R, float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i], q[j], q[k] = 0.25 * s, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
    q = np.array(q)
    q = q / np.linalg.norm(q) * (1.0 if q[3] >= 0 else -1.0)
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _stamped(t: float, parent: str, child: str, p, q: Quaternion) -> TransformStamped:
    return TransformStamped(header=cv.header(t, parent), child_frame_id=child,
                            transform=Transform(translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                                                rotation=q))


def odom_transform(rec: dict, quat: np.ndarray, b: int = 0) -> TransformStamped:
    """odom -> base_link: the body centroid (m) and orientation, as ``odom`` publishes them."""
    q = quat[b]
    return _stamped(float(rec["time"][b]), cv.ODOM_FRAME, BASE_LINK, (rec["x"][b], rec["y"][b], rec["z"][b]),
                    Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def joint_transforms(joints: tuple[Joint, ...], positions: dict[str, float], t: float) -> list[TransformStamped]:
    """parent -> child of every joint at ``positions`` (rad by joint name; mimic joints follow
    their leader), stamped ``t`` (s)."""
    out = []
    for j in joints:
        q = positions[j.mimic[0]] * j.mimic[1] if j.mimic else positions[j.name]
        R, p = joint_transform(j, q)
        out.append(_stamped(t, j.parent, j.child, p, rotation_quaternion(R)))
    return out


def state_tf(vehicle: VehicleParams | tuple[Joint, ...], rec: dict, quat: np.ndarray, b: int = 0):
    """The /tf message of one published state of ``Simulator.record()``: odom -> base_link and
    the 16 joints' transforms, all stamped with ``rec['time']``."""
    TFMessage = message_class(TF_TYPE)
    joints = robot_joints(vehicle) if isinstance(vehicle, VehicleParams) else vehicle
    t = float(rec["time"][b])
    return TFMessage(transforms=[odom_transform(rec, quat, b)] + joint_transforms(joints, joint_positions(rec, b), t))


def static_tf(t: float = 0.0):
    """The /tf_static message: map -> odom, the identity."""
    TFMessage = message_class(TF_TYPE)
    return TFMessage(transforms=[_stamped(t, cv.MAP_FRAME, cv.ODOM_FRAME, (0.0, 0.0, 0.0), Quaternion(w=1.0))])
