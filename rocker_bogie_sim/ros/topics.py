"""Every topic the package's nodes publish or take, in one table: its name (relative unless it
starts with ``/``), its type, its QoS profile (``ros/qos.py``), who publishes it, whether the bag
recorder records it by default, and what it carries. The nodes, the recorder's default list and
the test harness take the names from here; ``test/test_topics.py`` checks that every node's
publishers and subscriptions are in the table and that the README and docs/usage.md list every
topic.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Topic", "TABLE", "recorded", "published_by"]


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # pkg/msg/Name
    qos: str  # the publisher's profile: its name in ros/qos.py (TICK, READY: ros/sync.py)
    by: tuple[str, ...]  # who publishes it: a node of the package, or "user" (live_view: for the app)
    recorded: bool
    doc: str


# the names, one constant each (the nodes use these)
CLOCK = "/clock"
TF = "/tf"
TF_STATIC = "/tf_static"
DIAGNOSTICS = "/diagnostics"
ROBOT_DESCRIPTION = "robot_description"
ODOM = "odom"
TRUTH = "ground_truth/odom"
POSE = "pose"
IMU = "imu"
CAMERA_POINTS = "camera/points"
CAMERA_POSE = "camera/pose"
JOINT_STATES = "joint_states"
TELEMETRY = "telemetry"
MODEL_STATE = "model_state"
MARKERS = "markers"
TERRAIN = "terrain"
TERRAIN_MAP = "terrain/map"
TERRAIN_MESH = "terrain/mesh"
FAULTS = "faults"
PHYSICS = "physics"
CMD_VEL = "cmd_vel"
CMD_STEERING = "cmd_steering"
CMD_AIM = "cmd_aim"
GOAL_POSE = "goal_pose"
PLAN = "plan"
INTERMEDIATE_POINT = "planner/intermediate_point"
RAYS = "planner/rays"
PLANNER_STATUS = "planner/status"
PROMISES = "planner/promises"
ELEVATION_MAP = "elevation_map"
ELEVATION_KNOWN = "elevation_map/known"
REQUEST = "traversability/request"
CANDIDATES = "traversability/candidates"
VERDICTS = "traversability/verdicts"
COSTMAP = "traversability/costmap"
PATHS = "traversability/paths"
SYNC_TICK = "sync/tick"
SYNC_READY = "sync/ready"

_SIM = ("simulator",)
_PLAN = ("path_planner",)
_LOOK = ("traversability",)

TABLE: tuple[Topic, ...] = (
    Topic(CLOCK, "rosgraph_msgs/msg/Clock", "CLOCK", _SIM, True, "simulated time; in lockstep once a round"),
    Topic(TF, "tf2_msgs/msg/TFMessage", "TF", _SIM, True, "map -> odom -> base_link and every joint"),
    Topic(TF_STATIC, "tf2_msgs/msg/TFMessage", "LATCHED", _SIM, True, "the URDF's fixed joints"),
    Topic(
        DIAGNOSTICS,
        "diagnostic_msgs/msg/DiagnosticArray",
        "STATE_PUB",
        ("simulator", "traversability"),
        False,
        "wall-clock figures: the real-time factor reached, evaluation times",
    ),
    Topic(ROBOT_DESCRIPTION, "std_msgs/msg/String", "LATCHED", _SIM, True, "the URDF"),
    Topic(ODOM, "nav_msgs/msg/Odometry", "STATE_PUB", _SIM, True, "the wheel odometry in odom"),
    Topic(TRUTH, "nav_msgs/msg/Odometry", "STATE_PUB", _SIM, True, "the model's true state in map"),
    Topic(IMU, "sensor_msgs/msg/Imu", "STATE_PUB", _SIM, True, "the IMU, while someone listens"),
    Topic(CAMERA_POINTS, "sensor_msgs/msg/PointCloud2", "STATE_PUB", _SIM, False, "the mast camera's points"),
    Topic(CAMERA_POSE, "geometry_msgs/msg/PoseStamped", "STATE_PUB", _SIM, True, "the camera's true pose"),
    Topic(
        POSE, "geometry_msgs/msg/PoseStamped", "STATE_PUB", _SIM, True, "the true pose, while someone listens"
    ),
    Topic(
        JOINT_STATES,
        "sensor_msgs/msg/JointState",
        "STATE_PUB",
        _SIM,
        True,
        "rockers, bogies, steering, wheels",
    ),
    Topic(
        TELEMETRY, "diagnostic_msgs/msg/DiagnosticArray", "STATE_PUB", _SIM, True, "rover and wheel figures"
    ),
    Topic(
        MODEL_STATE, "diagnostic_msgs/msg/DiagnosticArray", "STATE_PUB", _SIM, False, "the whole model state"
    ),
    Topic(
        MARKERS, "visualization_msgs/msg/MarkerArray", "STATE_PUB", _SIM, True, "body, links, wheels, forces"
    ),
    Topic(TERRAIN, "sensor_msgs/msg/PointCloud2", "LATCHED", _SIM, True, "the exact terrain, node by node"),
    Topic(TERRAIN_MAP, "nav_msgs/msg/OccupancyGrid", "LATCHED", _SIM, True, "heights for display"),
    Topic(TERRAIN_MESH, "visualization_msgs/msg/Marker", "LATCHED", _SIM, True, "the terrain as a surface"),
    Topic(PHYSICS, "rocker_bogie_sim_msgs/msg/PhysicsStep", "STATE_PUB", _SIM, False, "every model step"),
    Topic(
        CMD_VEL,
        "geometry_msgs/msg/Twist",
        "COMMAND",
        ("user", "live_view"),
        True,
        "forward speed and yaw rate",
    ),
    Topic(
        CMD_STEERING,
        "std_msgs/msg/Float64MultiArray",
        "COMMAND",
        ("user", "path_planner"),
        True,
        "[speed, wheel one's steering angle]",
    ),  # fmt: skip
    Topic(
        GOAL_POSE,
        "geometry_msgs/msg/PoseStamped",
        "COMMAND",
        ("user", "mission", "live_view"),
        True,
        "the planner's goal",
    ),
    Topic(PLAN, "nav_msgs/msg/Path", "LATCHED", _PLAN, True, "the ray taken, to the goal"),
    Topic(INTERMEDIATE_POINT, "geometry_msgs/msg/PointStamped", "LATCHED", _PLAN, True, "the ray's point"),
    Topic(RAYS, "visualization_msgs/msg/MarkerArray", "LATCHED", _PLAN, True, "the scan's rays"),
    Topic(PLANNER_STATUS, "std_msgs/msg/String", "LATCHED", _PLAN, True, "the planner's state and why"),
    Topic(
        PROMISES,
        "diagnostic_msgs/msg/DiagnosticArray",
        "LATCHED",
        _PLAN,
        True,
        "verdicts followed, kept or broken",
    ),
    Topic(ELEVATION_MAP, "sensor_msgs/msg/PointCloud2", "LATCHED", _PLAN, True, "the sensed elevation map"),
    Topic(ELEVATION_KNOWN, "nav_msgs/msg/OccupancyGrid", "LATCHED", _PLAN, True, "what the map knows"),
    Topic(REQUEST, "diagnostic_msgs/msg/DiagnosticArray", "COMMAND", _PLAN, True, "a look-ahead request"),
    Topic(CANDIDATES, "geometry_msgs/msg/PoseArray", "COMMAND", ("user",), True, "points only (older form)"),
    Topic(VERDICTS, "diagnostic_msgs/msg/DiagnosticArray", "COMMAND", _LOOK, True, "one verdict a candidate"),
    Topic(COSTMAP, "nav_msgs/msg/OccupancyGrid", "LATCHED", _LOOK, True, "cost along the simulated tracks"),
    Topic(PATHS, "visualization_msgs/msg/MarkerArray", "LATCHED", _LOOK, True, "the simulated tracks"),
    Topic(FAULTS, "std_msgs/msg/String", "LATCHED", _SIM, True, "the drive faults in force"),
    Topic(CMD_AIM, "std_msgs/msg/Float64MultiArray", "COMMAND", _PLAN, True, "[speed, aim x, aim y]"),
    Topic(SYNC_TICK, "diagnostic_msgs/msg/DiagnosticArray", "TICK", _SIM, False, "a lockstep round"),
    Topic(
        SYNC_READY,
        "diagnostic_msgs/msg/DiagnosticArray",
        "READY",
        ("path_planner", "traversability", "mission", "bag_recorder"),
        False,
        "a participant's answer",
    ),  # fmt: skip
)


def recorded() -> list[str]:
    """The topics the bag recorder records by default."""
    return [t.name for t in TABLE if t.recorded]


def published_by(node: str) -> list[Topic]:
    return [t for t in TABLE if node in t.by]
