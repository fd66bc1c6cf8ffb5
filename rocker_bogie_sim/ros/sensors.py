"""The rover's senses (``rocker_bogie_sim.sensors``) as ROS messages: wheel odometry
(nav_msgs/Odometry on ``odom``), the IMU (sensor_msgs/Imu on ``imu``), the mast camera's
points (sensor_msgs/PointCloud2 on ``camera/points``) and its true pose at each frame
(geometry_msgs/PoseStamped on ``camera/pose``), the REP-105 transforms: map -> odom (a perfect
localizer), odom -> base_link (the odometry), base_link -> base_footprint; and the elevation
map the planner builds from the frames (``elevation_map``: PointCloud2 of the known nodes,
``elevation_map/known``: OccupancyGrid of what is known).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, TransformStamped, Vector3
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import Imu, PointCloud2, PointField

from ..sensors import RoverSensors, Truth, matrix_quaternion
from . import conversions as cv
from .tf import stamped_transform

__all__ = [
    "FOOTPRINT_FRAME",
    "IMU_FRAME",
    "CAMERA_FRAME",
    "wheel_odometry",
    "imu_message",
    "camera_cloud",
    "camera_pose",
    "pose_of",
    "sensor_transforms",
    "elevation_cloud",
    "known_grid",
    "CameraFrames",
]

FOOTPRINT_FRAME, IMU_FRAME, CAMERA_FRAME = "base_footprint", "imu_link", "camera_link"

_CAMERA_FIELDS = [
    PointField(name=n, offset=4 * k, datatype=PointField.FLOAT32, count=1) for k, n in enumerate("xyz")
]


def _quat(r) -> Quaternion:
    q = matrix_quaternion(r)
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _stamped(t: float, parent: str, child: str, p, r) -> TransformStamped:
    return stamped_transform(cv.to_stamp(t), parent, child, p, _quat(r))


def wheel_odometry(sensors: RoverSensors, truth: Truth, t: float, dt: float) -> Odometry:
    """nav_msgs/Odometry of the wheel odometry: pose in ``odom``, twist in ``base_link``,
    covariances filled in (never zero)."""
    pos, rot = sensors.odom_pose(truth)
    o = sensors.odometry
    msg = Odometry(header=cv.header(t, cv.ODOM_FRAME), child_frame_id=cv.BASE_FRAME)
    msg.pose.pose = Pose(
        position=Point(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])), orientation=_quat(rot)
    )
    att = sensors.imu.params.attitude_sigma**2 if sensors.noise else 0.0
    msg.pose.covariance = o.pose_covariance(1e6, att, att)  # z: not estimated (planar)
    msg.twist.twist.linear = Vector3(x=float(o.twist[0]), y=float(o.twist[1]), z=0.0)
    msg.twist.twist.angular = Vector3(x=0.0, y=0.0, z=float(o.twist[2]))
    msg.twist.covariance = o.twist_covariance(dt)
    return msg


def imu_message(sensors: RoverSensors, t: float, dt: float, max_gap: float = float("inf")) -> Imu:
    """sensor_msgs/Imu in ``imu_link`` at time ``t`` (s), ``dt`` (s) since the last sample (a
    first sample, with no angular velocity estimate, after a gap over ``max_gap`` s)."""
    q, gyro, force = sensors.imu_sample(t, max_gap)
    c_att, c_gyro, c_acc = sensors.imu.covariances(dt)
    return Imu(
        header=cv.header(t, IMU_FRAME),
        orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        orientation_covariance=c_att,
        angular_velocity=Vector3(x=float(gyro[0]), y=float(gyro[1]), z=float(gyro[2])),
        angular_velocity_covariance=c_gyro,
        linear_acceleration=Vector3(x=float(force[0]), y=float(force[1]), z=float(force[2])),
        linear_acceleration_covariance=c_acc,
    )


def camera_cloud(points: np.ndarray, t: float) -> PointCloud2:
    """An organized PointCloud2 in ``camera_link`` (height x width, float32 x, y, z, m; NaN
    where the ray saw nothing, so ``is_dense`` is false)."""
    h, w, _ = points.shape
    data = np.ascontiguousarray(points, dtype="<f4")
    return PointCloud2(
        header=cv.header(t, CAMERA_FRAME),
        height=h,
        width=w,
        fields=_CAMERA_FIELDS,
        is_bigendian=False,
        point_step=12,
        row_step=12 * w,
        data=data.tobytes(),
        is_dense=False,
    )


def sensor_transforms(
    sensors: RoverSensors, truth: Truth, t: float, localization: bool
) -> list[TransformStamped]:
    """map -> odom (only with ``localization``: the simulator as a perfect localizer), odom ->
    base_link (the wheel odometry) and base_link -> base_footprint, stamped ``t`` (s)."""
    out = []
    if localization:
        out.append(_stamped(t, cv.MAP_FRAME, cv.ODOM_FRAME, *sensors.map_to_odom(truth)))
    out.append(_stamped(t, cv.ODOM_FRAME, cv.BASE_FRAME, *sensors.odom_pose(truth)))
    out.append(_stamped(t, cv.BASE_FRAME, FOOTPRINT_FRAME, *sensors.footprint(truth)))
    return out


def camera_pose(sensors: RoverSensors, truth: Truth, t: float) -> PoseStamped:
    """camera_link in ``map`` at time ``t`` (s), from the truth: the pose each camera frame was
    taken at (the planner's elevation map is built at it, as it plans on the true pose)."""
    pos, rot = sensors.camera_pose(truth)
    return PoseStamped(
        header=cv.header(t),
        pose=Pose(position=Point(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])), orientation=_quat(rot)),
    )


def pose_of(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,) m, quaternion (x, y, z, w)) of a PoseStamped."""
    p, q = msg.pose.position, msg.pose.orientation
    return np.array([p.x, p.y, p.z], float), np.array([q.x, q.y, q.z, q.w], float)


_MAP_FIELDS = [
    PointField(name=n, offset=4 * k, datatype=PointField.FLOAT32, count=1)
    for k, n in enumerate(("x", "y", "z", "variance"))
]


def elevation_cloud(emap, t: float) -> PointCloud2:
    """The known nodes of an ``ElevationMap`` as an unorganized PointCloud2 in ``map``: x, y,
    the height estimate z (m) and its ``variance`` (m^2), float32."""
    known = emap.known
    X, Y = emap.prior.node_xy()
    pts = np.column_stack([X[known], Y[known], emap.h[known], emap.variance[known]]).astype("<f4")
    return PointCloud2(
        header=cv.header(t),
        height=1,
        width=len(pts),
        fields=_MAP_FIELDS,
        is_bigendian=False,
        point_step=16,
        row_step=16 * len(pts),
        data=pts.tobytes(),
        is_dense=True,
    )


def known_grid(emap, t: float) -> OccupancyGrid:
    """What the map knows as an OccupancyGrid (one cell per node, centred on it): -1 unknown,
    else the height's standard deviation as a share of ``known_sigma`` (0 exact .. 100)."""
    known = emap.known
    sigma = np.sqrt(np.where(known, emap.variance, 0.0)) / emap.params.known_sigma
    grid = np.where(known, np.clip(np.round(100.0 * sigma), 0, 100), -1).T  # (ny, nx)
    U = emap.prior.resolution
    x0, y0 = emap.prior.origin
    return cv.cost_to_grid(grid, (x0 - 0.5 * U, y0 - 0.5 * U), U, t)


class CameraFrames:
    """Pairs ``camera/points`` with ``camera/pose`` by stamp and fuses each pair into ``emap``
    (an ``ElevationMap``), in stamp order; an older frame left unpaired is dropped."""

    def __init__(self, emap):
        self.emap = emap
        self.pending: dict[int, list] = {}  # stamp (ns) -> [cloud, pose]

    def add(self, k: int, msg) -> bool:
        """A frame's cloud (``k`` 0) or pose (1); True when a pair was fused. RockerBogieError
        (TerrainError, ParameterError) when the pair is malformed."""
        t_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        pair = self.pending.setdefault(t_ns, [None, None])
        pair[k] = msg
        if pair[0] is None or pair[1] is None:
            return False
        for old in [s for s in self.pending if s <= t_ns]:
            del self.pending[old]
        self.emap.fuse(cv.cloud_xyz(pair[0]), *pose_of(pair[1]), t_ns * 1e-9)
        return True
