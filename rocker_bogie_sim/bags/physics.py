"""The simulator's full-rate record as rocker_bogie_sim_msgs/msg/PhysicsStep messages (msg_defs/),
serialized with rosbags' typestore. No rclpy: the simulator node hands in one step's record, and
publishes the same bytes live (raw) where the interface package is built."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..model.params import WHEEL_NAMES
from .typestore import package_typestore

__all__ = ["PHYSICS_TOPIC", "PHYSICS_TYPE", "physics_step_cdr", "physics_step_from_cdr"]

PHYSICS_TOPIC = "/physics"
PHYSICS_TYPE = "rocker_bogie_sim_msgs/msg/PhysicsStep"


def physics_step_cdr(
    rec: dict,
    quat: np.ndarray,
    contacts: np.ndarray,
    soils: Sequence[str],
    dt: float,
    status: str,
    b: int = 0,
) -> bytes:
    """One step of ``Simulator.record()`` (rover ``b``) as CDR bytes of PhysicsStep."""
    ts = package_typestore()
    T = ts.types
    Time, Pose = T["builtin_interfaces/msg/Time"], T["geometry_msgs/msg/Pose"]
    Point, Quat = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    Wheel, Step = T["rocker_bogie_sim_msgs/msg/WheelState"], T[PHYSICS_TYPE]
    ns = int(round(float(rec["time"][b]) * 1e9))
    f = lambda k: float(rec[k][b])  # noqa: E731
    wheels = []
    for w, name in enumerate(WHEEL_NAMES):
        g = lambda k: float(rec[k][b, w])  # noqa: E731
        c = contacts[b, w]
        wheels.append(
            Wheel(
                name=name,
                steering_angle=g("steering"),
                spin_angle=g("wheel_angle"),
                spin_rate=g("wheel_rate"),
                normal_force=g("normal_force"),
                contact_angle=g("contact_angle"),
                contact_point=Point(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                tractive_force=g("tractive_force"),
                rolling_resistance=g("resistance"),
                sinkage=g("sinkage"),
                lateral_slip=g("slip"),
                torque=g("torque"),
                power=g("power"),
                soil=str(soils[w]),
            )
        )
    q = quat[b]
    msg = Step(
        stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
        dt=float(dt),
        pose=Pose(
            position=Point(x=f("x"), y=f("y"), z=f("z")),
            orientation=Quat(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        ),
        roll=f("roll"),
        pitch=f("pitch"),
        yaw=f("yaw"),
        speed=f("speed"),
        lateral_velocity=f("lateral_velocity"),
        vertical_velocity=f("vertical_velocity"),
        yaw_rate=f("yaw_rate"),
        rocker_left=f("rocker_left"),
        rocker_right=f("rocker_right"),
        bogie_left=f("bogie_left"),
        bogie_right=f("bogie_right"),
        wheels=wheels,
        distance=f("distance"),
        work=f("work"),
        energy=f("energy"),
        events=int(rec["events"][b]),
        status=status,
    )
    return bytes(ts.serialize_cdr(msg, PHYSICS_TYPE))


def physics_step_from_cdr(data: bytes):
    """Decode PhysicsStep bytes into rosbags' message object."""
    return package_typestore().deserialize_cdr(data, PHYSICS_TYPE)
