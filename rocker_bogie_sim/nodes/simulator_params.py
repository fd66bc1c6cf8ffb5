"""The simulator node's parameters (``PARAMS``, declared by ``nodes.simulator``; docs/usage.md
lists them) and their checks beyond each one's range (``check_params``)."""

from __future__ import annotations

import math

from ..model.params import parse_faults
from ..ros.params import Param

__all__ = ["PARAMS", "check_params"]

PARAMS = {
    "vehicle": Param("rocky3", "vehicle preset name or YAML file", read_only=True),
    "terrain": Param("hill_ahead", "terrain preset name, terrain YAML or height-map file", read_only=True),
    "terrain_height": Param(
        -1.0,
        "override of the terrain's main feature height or depth, m (negative: keep the file's)",
        (-1.0, 10.0),
        read_only=True,
    ),
    "soil": Param(
        "", "override of the terrain's soil: rock, sand or empty to keep the file's", read_only=True
    ),
    "time_step": Param(0.05, "base model time step t, s (thesis 0.05 s)", (0.001, 1.0), read_only=True),
    "faults": Param(
        "",
        "faults, settable at run time: '<wheel>.drive=free|locked|torque_limit(T N m)', "
        "'<wheel>.steering=stuck(A rad)', '<wheel>.soil=sand|rock', '<bogie>.stop=broken', joined by "
        "commas, e.g. "
        "'front_right.drive=locked'; empty: the vehicle file's",
    ),
    "traction_law": Param(
        "optimal",
        "traction law: optimal (smallest largest ratio of tractive to normal force) or "
        "thesis (Chottiner's C_p split)",
        read_only=True,
    ),
    "real_time_factor": Param(
        10.0,
        "simulated seconds per wall second (1.0 = real time; 0 = as fast as possible); the node "
        "runs at most this fast and reports what it reached on /diagnostics",
        (0.0, 1000.0),
    ),
    "sync": Param(
        False,
        "lockstep: simulated time advances only as far as every participant of sync/tick and "
        "sync/ready allows (ros/sync.py, docs/lockstep.md); false: paced by the wall clock alone",
        read_only=True,
    ),
    "sync_participants": Param(
        [""],
        "with sync: the participants (node names, relative ones in this namespace) the clock "
        "waits for before it starts",
        read_only=True,
    ),
    "sync_timeout": Param(
        10.0,
        "with sync: a participant due to answer that sends nothing for this long (wall s) is "
        "dropped from the barrier until it is heard again",
        (0.1, 3600.0),
    ),
    "publish_rate": Param(20.0, "odom, pose and joint_states per simulated second", (0.1, 1000.0)),
    "max_publish_hz": Param(
        400.0,
        "at most this many state publications per wall second, and a fifth as many of "
        "telemetry and markers (at a high real_time_factor they go out less often than "
        "publish_rate and telemetry_rate ask)",
        (1.0, 100000.0),
    ),
    "telemetry_rate": Param(5.0, "telemetry and markers per simulated second", (0.1, 1000.0)),
    "command_timeout": Param(
        0.5,
        "a command older than this (simulated s) sets the speed goal to zero and the rover "
        "brakes (diff_drive_controller's cmd_vel_timeout)",
        (0.01, 3600.0),
    ),
    "loop_period": Param(0.01, "wall-clock period of the stepping timer, s", (0.001, 1.0), read_only=True),
    "max_speed": Param(0.3, "largest forward-speed goal accepted, m/s", (0.0, 5.0)),
    "max_yaw_rate": Param(1.0, "largest yaw-rate goal accepted, rad/s", (0.0, 5.0)),
    "terrain_mesh_cells": Param(
        100,
        "largest number of cells along a side of the terrain/mesh marker (the grid is decimated to fit)",
        (1, 5000),
        read_only=True,
    ),
    "localization": Param(
        "perfect",
        "who publishes map -> odom: perfect (the simulator, from the true pose) or none (a "
        "localizer of the user's)",
        read_only=True,
    ),
    "sensor_noise": Param(
        True, "noise on the odometry, IMU and camera; false: exact sensors", read_only=True
    ),
    "sensor_seed": Param(0, "seed of the sensors' noise", (0, 2**31 - 1), read_only=True),
    "imu_rate": Param(
        20.0,
        "IMU samples per simulated second, at most one per model step (0.005 to 0.05 s: the "
        "quasi-static model has nothing in between)",
        (1.0, 1000.0),
        read_only=True,
    ),
    "camera_rate": Param(5.0, "camera frames per simulated second", (0.1, 100.0), read_only=True),
    "camera_width": Param(320, "camera image width, pixels", (1, 4096), read_only=True),
    "camera_height": Param(240, "camera image height, pixels", (1, 4096), read_only=True),
    "camera_view_angle": Param(
        math.radians(120.0),
        "camera horizontal view angle theta_a, rad",
        (0.01, math.radians(170.0)),
        read_only=True,
    ),
    "camera_horizon": Param(2.0, "camera horizon C_h: its longest range, m", (0.1, 100.0), read_only=True),
    "camera_resolution": Param(
        0.02, "camera resolution C_r: the rays' shortest march step, m", (0.001, 1.0), read_only=True
    ),
    "cmd_vel_stamped": Param(
        False,
        "cmd_vel as geometry_msgs/TwistStamped (Jazzy's diff_drive_controller); false: Twist "
        "(Nav2's default)",
        read_only=True,
    ),
    "physics_bag": Param(
        "",
        "write every model step (rocker_bogie_sim_msgs/msg/PhysicsStep on /physics) into this new "
        "bag directory; empty: off",
        read_only=True,
    ),
}


def check_params(v) -> None:
    """The checks that no single parameter's range says: the faults text, the localization."""
    parse_faults(v["faults"], "simulator parameter faults")
    if v["localization"] not in ("perfect", "none"):
        raise ValueError(f"localization = {v['localization']!r}: allowed perfect, none")
