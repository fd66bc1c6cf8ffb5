"""The rover's own senses, from the model's state: wheel odometry that drifts with slip
(``odometry``), an IMU (``imu``) and the mast camera as a range sensor (``camera``).

No ROS here (the nodes translate): ``RoverSensors`` reads one rover of a ``Simulator`` and
gives what its flight software would measure beside the ground truth. Frames (REP-103/105):
``map`` (the terrain's), ``odom`` (the wheel odometry's: it starts at the rover's true pose
in map coordinates, so map -> odom is the identity until it drifts), ``base_link`` (the body
centroid, the model's body frame), ``base_footprint`` (below base_link on the ground, yaw
only), ``imu_link`` (on base_link, same axes) and ``camera_link`` (``camera.camera_mount``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import CameraParams, RangeCamera, camera_mount
from .imu import ImuModel, ImuParams, matrix_quaternion, quaternion_matrix
from .odometry import WheelOdometry, arc_twist, rigid_twist, rolling_matrix, wheel_positions

__all__ = [
    "RoverSensors",
    "Truth",
    "CameraParams",
    "RangeCamera",
    "ImuParams",
    "ImuModel",
    "WheelOdometry",
    "camera_mount",
    "rigid_twist",
    "wheel_positions",
    "quaternion_matrix",
    "matrix_quaternion",
]


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class Truth:
    """The model's true state of one rover: base_link's position (m, map) and attitude
    (3 x 3, body to map), the level frame's yaw (rad) and the body's acceleration (m/s^2,
    map)."""

    position: np.ndarray
    rotation: np.ndarray
    level_yaw: float
    accel: np.ndarray


class RoverSensors:
    """Odometry, IMU and camera of rover ``rover`` of ``sim`` (a ``model.Simulator``).

    ``noise`` False turns every sensor's noise off; ``seed`` seeds them (each its own stream).
    Call ``reset()`` after the simulator's, ``update_odometry()`` at every state publication.
    ``update_odometry(defer=True)`` only takes the encoders' reading: it is integrated, in
    order and to the same bits, by ``flush()`` or when the odometry is next read (``odometry``,
    ``skid``), so that a caller can do that work later (the simulator node in lockstep: while
    the participants work on a round).
    """

    def __init__(
        self,
        sim,
        *,
        noise: bool = True,
        seed: int = 0,
        camera: CameraParams | None = None,
        imu: ImuParams | None = None,
        odometry_sigma: tuple[float, float] = (0.01, 0.02),
        rover: int = 0,
    ):
        self.sim, self.b = sim, rover
        self.noise = bool(noise)
        seeds = np.random.SeedSequence(seed).spawn(3)
        v = sim.vehicle
        self._readings: list[tuple] = []  # encoder readings taken and not yet integrated
        self._odometry = WheelOdometry(
            v.r, travel_sigma=odometry_sigma[0], yaw_sigma=odometry_sigma[1], noise=noise, seed=seeds[0]
        )
        self.imu = ImuModel(v.g, imu, noise=noise, seed=seeds[1])
        self.camera_params = camera or CameraParams()
        self._camera: RangeCamera | None = None
        self._camera_seed = seeds[2]
        self.mount = camera_mount(v)
        self.last_time = 0.0
        self._skid_sum = np.zeros(6)

    @property
    def odometry(self) -> WheelOdometry:
        """The wheel odometry, integrated up to the last reading (``update_odometry``)."""
        self.flush()
        return self._odometry

    @property
    def skid(self) -> np.ndarray:
        """(6,) m: each wheel's true slip along its rolling direction so far (``_skid``)."""
        self.flush()
        return self._skid_sum

    # -- truth -----------------------------------------------------------------------------
    def truth(self, rec=None) -> Truth:
        """The model's state now (``Truth``); ``rec``: its ``Simulator.record`` if at hand."""
        rec = self.sim.record(as_dict=False) if rec is None else rec
        b = self.b
        rot = quaternion_matrix(rec["quaternion"][b])
        pos = np.array([rec["x"][b], rec["y"][b], rec["z"][b]], float)
        st = self.sim.state[b]
        accel = np.zeros(3)
        if st["has_traction"] and int(st["status"]) == 0:
            level = self.sim.kin_record[b]["level"]
            a_level = np.array(
                [st["accel_prev"], st["lateral"]["lateral_accel"] + st["speed"] * st["yaw_rate"], 0.0]
            )
            accel = level @ a_level
        return Truth(pos, rot, float(rec["level_yaw"][b]), accel)

    # -- odometry --------------------------------------------------------------------------
    def reset(self) -> None:
        """Start the odometry at the rover's pose now (odom = map there) and the IMU afresh."""
        self.flush()  # the readings before the reset draw their noise first, as they came
        tr = self.truth()
        st = self.sim.state[self.b]
        odo = self._odometry
        odo.reset(np.array(st["wheel_angle"], float))
        odo.x, odo.y, odo.z = (float(v) for v in tr.position)
        odo.yaw = tr.level_yaw
        self._skid_sum = np.zeros(6)
        self._last_truth = (
            np.array([tr.position[0], tr.position[1], tr.level_yaw]),
            np.array(st["wheel_angle"], float),
        )
        self.imu.reset()
        self.last_time = float(self.sim.time[self.b])

    def update_odometry(self, rec=None, defer: bool = False) -> None:
        """Integrate the encoders since the last call (at the model's time now); ``rec``: the
        simulator's record now if at hand. ``defer``: only take the reading (``flush``)."""
        st = self.sim.state[self.b]
        rec = self.sim.record(as_dict=False) if rec is None else rec
        b = self.b
        kin = self.sim.kin_record[b]
        self._readings.append(
            (
                float(self.sim.time[b]),
                np.array(st["wheel_angle"], float),
                np.array(rec["steering"][b], float),
                wheel_positions(kin["position"], kin["level"], kin["centres"]),
                float(rec["level_roll"][b]),  # the IMU's, its noise averaged out
                np.array([rec["x"][b], rec["y"][b], rec["level_yaw"][b]], float),
            )
        )
        if not defer:
            self.flush()

    def flush(self) -> None:
        """Integrate the readings taken and not yet integrated, in order."""
        readings, self._readings = self._readings, []
        for t, encoders, steering, xy, roll, pose in readings:
            if t < self.last_time:  # a new run (the model's clock at zero again): start from here
                self._odometry.last = encoders
                self._last_truth = (pose, encoders)
                self.last_time = t
                continue
            self._odometry.update(encoders, steering, xy, roll, t - self.last_time)
            self._skid(pose, encoders, steering, xy, roll)
            self.last_time = t

    def _skid(self, pose, encoders, steering, xy, roll) -> None:
        """Ground truth of each wheel's slip since the last update, summed into ``skid`` (6,
        m): its travel along its rolling direction in the body's true motion less what its
        encoder turned (r times the angle); ``pose``: (x, y, level yaw) of the reading."""
        last, self._last_truth = self._last_truth, (pose, encoders)
        if last is None:
            return
        (x0, y0, yaw0), enc0 = last
        c, s = math.cos(yaw0), math.sin(yaw0)
        mx = c * (pose[0] - x0) + s * (pose[1] - y0)
        my = (-s * (pose[0] - x0) + c * (pose[1] - y0)) / max(math.cos(roll), 1e-6)
        dpsi = math.atan2(math.sin(pose[2] - yaw0), math.cos(pose[2] - yaw0))
        dx, dy = arc_twist(mx, my, dpsi)
        true_travel = rolling_matrix(steering, xy) @ np.array([dx, dy, dpsi])
        self._skid_sum += true_travel - (encoders - enc0) * self.sim.vehicle.r

    def odom_rotation(self, truth: Truth | None = None) -> np.ndarray:
        """The odometry's attitude (body to odom): the true roll and pitch, the odometry's yaw
        (the true attitude turned about z by the heading error)."""
        truth = truth or self.truth()
        return _rz(self.odometry.yaw - truth.level_yaw) @ truth.rotation

    def odom_pose(self, truth: Truth | None = None) -> tuple[np.ndarray, np.ndarray]:
        """base_link in odom: position (m) and rotation (3 x 3)."""
        o = self.odometry
        return np.array([o.x, o.y, o.z]), self.odom_rotation(truth)

    def map_to_odom(self, truth: Truth | None = None) -> tuple[np.ndarray, np.ndarray]:
        """map -> odom as a perfect localizer sees it: T_map_base (truth) T_odom_base^-1."""
        truth = truth or self.truth()
        p_o, r_o = self.odom_pose(truth)
        rot = truth.rotation @ r_o.T
        return truth.position - rot @ p_o, rot

    def footprint(self, truth: Truth | None = None) -> tuple[np.ndarray, np.ndarray]:
        """base_link -> base_footprint: the point of the terrain below base_link, with
        base_link's yaw only (roll and pitch undone); translation (m) and rotation in
        base_link."""
        truth = truth or self.truth()
        ground = float(self.sim.terrain.height(truth.position[0], truth.position[1]))
        r_fp = _rz(math.atan2(truth.rotation[1, 0], truth.rotation[0, 0]))  # footprint in map
        down = np.array(
            [0.0, 0.0, (ground if math.isfinite(ground) else truth.position[2]) - truth.position[2]]
        )
        return truth.rotation.T @ down, truth.rotation.T @ r_fp

    # -- IMU -------------------------------------------------------------------------------
    def imu_sample(self, t: float, max_gap: float = math.inf):
        """The IMU's reading at world time ``t`` (s): quaternion, angular velocity, specific
        force (``ImuModel.sample``; a first sample after a gap over ``max_gap`` s)."""
        tr = self.truth()
        return self.imu.sample(t, tr.rotation, tr.accel, max_gap)

    # -- camera ----------------------------------------------------------------------------
    @property
    def camera(self) -> RangeCamera:
        if self._camera is None:
            self._camera = RangeCamera(
                self.sim.terrain, self.camera_params, noise=self.noise, seed=self._camera_seed
            )
        return self._camera

    def camera_pose(self, truth: Truth | None = None) -> tuple[np.ndarray, np.ndarray]:
        """camera_link in map: optical centre (m) and rotation (3 x 3), from the truth."""
        truth = truth or self.truth()
        offset, rot = self.mount
        return truth.position + truth.rotation @ offset, truth.rotation @ rot

    def camera_frame(self) -> np.ndarray:
        """One camera frame: points (height, width, 3) in camera_link (m), NaN: none."""
        return self.camera.frame(*self.camera_pose())
