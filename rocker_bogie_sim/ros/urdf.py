"""The rover as a URDF, generated from its VehicleParams, and the link poses its joints give.

Pure Python, numpy and xml.etree (no rclpy): ``rocker_bogie urdf`` prints it, the simulator
publishes it on ``robot_description`` and ros/tf.py chains the same joints for /tf.

Tree (every joint's child link carries the joint's name, the names ``joint_states`` uses)::

    base_link                       body centroid, orientation L Ry(pitch) (model/kinematics.py)
      rocker_left / rocker_right    revolute about y at (0, +/- track/2, 0)
        bogie_<side>                revolute about y at (d1, 0, 0), stops [stop_min, stop_max]
          front_<side>_steering     revolute about z at (a, 0, -e)
          middle_<side>_steering    revolute about z at (-b, 0, -e)
        rear_<side>_steering        revolute about z at (-d2, 0, -e), on the rocker
          <wheel>_wheel             continuous about y (spin: positive rolls forward)
      imu_link                      fixed at the centroid, base_link's axes
      camera_link                   fixed at (mast_x, 0, mast_height), pitched down by
                                    camera_tilt (rpy 0 camera_tilt 0; REP-103 axes, x forward)

Why the rocker joints sit on base_link: the model's body frame is L Ry(pitch) and the rockers
are at level-frame angles pitch +/- rocker (the differential holds the body pitch at their
mean), so in the body frame the left rocker is at Ry(rocker) and the right one at
Ry(-rocker) = Ry(rocker_right): two ordinary revolute joints about the body's y axis through
the centroid (which lies on the pivot axis, assumption 19). ``rocker_right`` mimics
``rocker_left`` with multiplier -1 (the differential); joint_states carries both.

Steering: the model turns a wheel about the level frame's z axis (assumption 24); a URDF joint
axis is fixed in its parent, so here it turns about its bogie's (or rocker's) z axis, as the
steering motor on a real bogie does. Wheel centres are exact either way (the joint sits at the
axle); a steered wheel's axle direction differs from the model's by the link's level-frame
pitch when both are non-zero (at most sin|delta| sin|theta| in its components).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..model.mass import MassProperties, mass_properties
from ..model.params import WHEEL_NAMES, VehicleParams

__all__ = [
    "BASE_LINK",
    "JOINT_NAMES",
    "Joint",
    "robot_joints",
    "robot_urdf",
    "joint_transform",
    "link_poses",
    "joint_positions",
    "parse_joints",
    "sensor_mounts",
    "rpy_matrix",
]

BASE_LINK = "base_link"
SIDES = ("left", "right")
#: The revolute joints in joint_states order: rockers, bogies, six steering, six wheel spins.
JOINT_NAMES = (
    tuple(f"rocker_{s}" for s in SIDES)
    + tuple(f"bogie_{s}" for s in SIDES)
    + tuple(f"{w}_steering" for w in WHEEL_NAMES)
    + tuple(f"{w}_wheel" for w in WHEEL_NAMES)
)
Y_AXIS, Z_AXIS = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
#: No rocker stop is modelled; the URDF needs limits for a revolute joint.
ROCKER_LIMIT = math.pi / 2
#: Steering angles lie in (-pi/2, pi/2] (kinematics.quasi_ackerman).
STEERING_LIMIT = math.pi / 2


@dataclass(frozen=True)
class Joint:
    """One URDF joint: origin ``xyz`` (m, in the parent link, no rotation), ``axis`` (unit, in
    the child frame = the parent frame at zero angle), limits (rad) for revolute joints, and
    ``mimic`` = (joint, multiplier) where the differential couples it."""

    name: str
    parent: str
    child: str
    kind: str  # revolute | continuous
    xyz: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float | None = None
    upper: float | None = None
    mimic: tuple[str, float] | None = None


def robot_joints(v: VehicleParams) -> tuple[Joint, ...]:
    """The rover's joints (module docstring) in JOINT_NAMES order."""
    rockers, bogies, steering, wheels = [], [], [], []
    for side, sign in zip(SIDES, (1.0, -1.0)):
        rocker, bogie = f"rocker_{side}", f"bogie_{side}"
        rockers.append(
            Joint(
                rocker,
                BASE_LINK,
                rocker,
                "revolute",
                (0.0, sign * v.half_track, 0.0),
                Y_AXIS,
                -ROCKER_LIMIT,
                ROCKER_LIMIT,
                ("rocker_left", -1.0) if side == "right" else None,
            )
        )
        bogies.append(
            Joint(bogie, rocker, bogie, "revolute", (v.d1, 0.0, 0.0), Y_AXIS, v.stop_min, v.stop_max)
        )
    for w in WHEEL_NAMES:
        position, side = w.split("_")
        parent = f"rocker_{side}" if position == "rear" else f"bogie_{side}"
        x = {"front": v.a, "middle": -v.b, "rear": -v.d2}[position]
        steer = f"{w}_steering"
        steering.append(
            Joint(steer, parent, steer, "revolute", (x, 0.0, -v.e), Z_AXIS, -STEERING_LIMIT, STEERING_LIMIT)
        )
        wheels.append(Joint(f"{w}_wheel", steer, f"{w}_wheel", "continuous", (0.0, 0.0, 0.0), Y_AXIS))
    joints = tuple(rockers + bogies + steering + wheels)
    assert tuple(j.name for j in joints) == JOINT_NAMES
    return joints


# -- kinematics of the tree -----------------------------------------------------------------


def _axis_rotation(axis, angle: float) -> np.ndarray:
    """Rotation matrix about a unit ``axis`` by ``angle`` rad (Rodrigues)."""
    k = np.asarray(axis, float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF ``rpy`` (fixed-axis roll, pitch, yaw, rad) as a rotation matrix Rz Ry Rx."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def joint_transform(joint: Joint, position: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the child frame in the parent frame at joint ``position`` (rad)."""
    return _axis_rotation(joint.axis, position), np.asarray(joint.xyz, float)


def link_poses(
    joints: tuple[Joint, ...], positions: Mapping[str, float]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(R, p) of every link in base_link (m), chaining the joints at ``positions`` (rad by
    joint name; a mimic joint follows its leader)."""
    poses = {BASE_LINK: (np.eye(3), np.zeros(3))}
    pending = list(joints)
    while pending:
        j = pending.pop(0)
        if j.parent not in poses:
            pending.append(j)
            continue
        q = positions[j.mimic[0]] * j.mimic[1] if j.mimic else positions[j.name]
        Rj, pj = joint_transform(j, float(q))
        Rp, pp = poses[j.parent]
        poses[j.child] = (Rp @ Rj, pp + Rp @ pj)
    return poses


def joint_positions(rec: Mapping[str, np.ndarray], b: int = 0) -> dict[str, float]:
    """Joint positions (rad) by name from ``Simulator.record()`` (rover ``b``): what
    joint_states publishes."""
    out = {
        "rocker_left": float(rec["rocker_left"][b]),
        "rocker_right": float(rec["rocker_right"][b]),
        "bogie_left": float(rec["bogie_left"][b]),
        "bogie_right": float(rec["bogie_right"][b]),
    }
    for k, w in enumerate(WHEEL_NAMES):
        out[f"{w}_steering"] = float(rec["steering"][b, k])
        out[f"{w}_wheel"] = float(rec["wheel_angle"][b, k])
    return out


def _floats(el: ET.Element | None, attr: str, default: str = "0 0 0") -> tuple[float, ...]:
    text = el.get(attr) if el is not None and el.get(attr) is not None else default
    return tuple(float(v) for v in text.split())


def sensor_mounts(v: VehicleParams) -> tuple[tuple[str, tuple, tuple], ...]:
    """The fixed joints of the sensors: (child link, xyz m, rpy rad) on base_link."""
    return (
        ("imu_link", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ("camera_link", (v.mast_x, 0.0, v.mast_height), (0.0, v.camera_tilt, 0.0)),
    )


def parse_joints(xml: str) -> tuple[Joint, ...]:
    """The moving joints of a URDF as ``robot_urdf`` writes them (origins without rotation;
    the fixed sensor mounts are left out); a ValueError names the joint where the file has
    something else."""
    out = []
    for el in ET.fromstring(xml).findall("joint"):
        name, origin = el.get("name"), el.find("origin")
        if el.get("type") == "fixed":
            continue
        if any(_floats(origin, "rpy")):
            raise ValueError(
                f"joint {name}: origin rpy {origin.get('rpy')!r} is not supported here (only xyz)"
            )
        lim, mimic = el.find("limit"), el.find("mimic")
        out.append(
            Joint(
                name,
                el.find("parent").get("link"),
                el.find("child").get("link"),
                el.get("type"),
                _floats(origin, "xyz"),
                _floats(el.find("axis"), "xyz", "1 0 0"),
                float(lim.get("lower")) if lim is not None else None,
                float(lim.get("upper")) if lim is not None else None,
                (mimic.get("joint"), float(mimic.get("multiplier", "1"))) if mimic is not None else None,
            )
        )
    return tuple(out)


# -- URDF XML ---------------------------------------------------------------------------------


def _f(x: float) -> str:
    return repr(float(x))


def _xyz(v) -> str:
    return " ".join(_f(c) for c in v)


def _origin(parent: ET.Element, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> None:
    ET.SubElement(parent, "origin", xyz=_xyz(xyz), rpy=_xyz(rpy))


def _geometry(parent: ET.Element, shape: str, **size: str) -> None:
    ET.SubElement(ET.SubElement(parent, "geometry"), shape, **size)


def _visual(
    link: ET.Element, shape: str, xyz, rpy, material: str, collision: bool = False, **size: str
) -> None:
    for tag in ("visual", "collision") if collision else ("visual",):
        el = ET.SubElement(link, tag)
        _origin(el, xyz, rpy)
        _geometry(el, shape, **size)
        if tag == "visual":
            ET.SubElement(el, "material", name=material)


def _inertial(link: ET.Element, mass: float, cg, inertia: np.ndarray) -> None:
    el = ET.SubElement(link, "inertial")
    _origin(el, cg)
    ET.SubElement(el, "mass", value=_f(mass))
    tensor = np.asarray(inertia, float)
    ET.SubElement(
        el,
        "inertia",
        ixx=_f(tensor[0, 0]),
        ixy=_f(tensor[0, 1]),
        ixz=_f(tensor[0, 2]),
        iyy=_f(tensor[1, 1]),
        iyz=_f(tensor[1, 2]),
        izz=_f(tensor[2, 2]),
    )


def _box_member(link: ET.Element, centre, size) -> None:
    _visual(link, "box", centre, (0.0, 0.0, 0.0), "link", size=_xyz(size))


def robot_urdf(v: VehicleParams, mass: MassProperties | None = None) -> str:
    """The URDF (XML text) of vehicle ``v``: the joints of ``robot_joints``, the body box
    (body_length x body_width x body_height), the links' square-stock members as the mass model
    places them (side ``s``), wheel cylinders of radius ``r`` and width ``w_t``, and the mass
    model's masses and inertias (each wheel assembly is part of its bogie or rocker there, so
    the steering and wheel links carry none)."""
    mass = mass or mass_properties(v)
    robot = ET.Element("robot", name=v.name)
    robot.append(
        ET.Comment(
            f" generated by rocker_bogie_sim from vehicle '{v.name}' (SI units, REP-103); "
            "joint effort and velocity limits are not modelled (0) "
        )
    )
    for name, rgba in (
        ("body", "0.80 0.80 0.80 1"),
        ("link", "0.20 0.30 0.90 1"),
        ("tire", "0.10 0.10 0.10 1"),
        ("hub", "0.60 0.60 0.60 1"),
    ):
        ET.SubElement(ET.SubElement(robot, "material", name=name), "color", rgba=rgba)
    body = ET.SubElement(robot, "link", name=BASE_LINK)
    size = (v.body_length, v.body_width, v.body_height)
    _visual(body, "box", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "body", collision=True, size=_xyz(size))
    _inertial(body, mass.body.mass, mass.body.cg, mass.body.inertia_cg)
    s, e = v.s, v.e
    for side in SIDES:
        rocker = ET.SubElement(robot, "link", name=f"rocker_{side}")
        _box_member(rocker, (-(v.d2 - s / 2), 0.0, -e / 2), (s, s, e))  # down to the rear axle
        _box_member(rocker, ((v.d1 - v.d2) / 2, 0.0, -s / 2), (v.d1 + v.d2 - s, s, s))
        _inertial(rocker, mass.rocker.mass, mass.rocker.cg, mass.rocker.inertia_cg)
        bogie = ET.SubElement(robot, "link", name=f"bogie_{side}")
        _box_member(bogie, (v.a - s / 2, 0.0, -e / 2), (s, s, e))
        _box_member(bogie, (-(v.b - s / 2), 0.0, -e / 2), (s, s, e))
        _box_member(bogie, ((v.a - v.b) / 2, 0.0, -s / 2), (v.a + v.b - 2 * s, s, s))
        _inertial(bogie, mass.bogie.mass, mass.bogie.cg, mass.bogie.inertia_cg)
    for w in WHEEL_NAMES:
        ET.SubElement(robot, "link", name=f"{w}_steering")
        wheel = ET.SubElement(robot, "link", name=f"{w}_wheel")
        # a cylinder's axis is its z: turned onto the axle (y) by Rx(pi/2)
        _visual(
            wheel,
            "cylinder",
            (0.0, 0.0, 0.0),
            (math.pi / 2, 0.0, 0.0),
            "tire",
            collision=True,
            radius=_f(v.r),
            length=_f(v.w_t),
        )
        _visual(
            wheel,
            "box",
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            "hub",  # a spoke, so the spin shows
            size=_xyz((1.6 * v.r, 1.02 * v.w_t, 0.15 * v.r)),
        )
    for j in robot_joints(v):
        el = ET.SubElement(robot, "joint", name=j.name, type=j.kind)
        ET.SubElement(el, "parent", link=j.parent)
        ET.SubElement(el, "child", link=j.child)
        _origin(el, j.xyz)
        ET.SubElement(el, "axis", xyz=_xyz(j.axis))
        if j.kind == "revolute":
            ET.SubElement(el, "limit", lower=_f(j.lower), upper=_f(j.upper), effort="0", velocity="0")
        if j.mimic:
            ET.SubElement(el, "mimic", joint=j.mimic[0], multiplier=_f(j.mimic[1]), offset="0.0")
    for child, xyz, rpy in sensor_mounts(v):
        link = ET.SubElement(robot, "link", name=child)
        if child == "camera_link":
            _visual(link, "box", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "hub", size=_xyz((0.02, 0.06, 0.02)))
        el = ET.SubElement(robot, "joint", name=f"{child[: -len('_link')]}_joint", type="fixed")
        ET.SubElement(el, "parent", link=BASE_LINK)
        ET.SubElement(el, "child", link=child)
        _origin(el, xyz, rpy)
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
