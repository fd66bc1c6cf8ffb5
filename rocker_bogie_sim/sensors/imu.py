"""The IMU: orientation, angular velocity and specific force of the body (``imu_link``, which
sits on base_link with its axes), with white noise and a bias random walk (seeded).

Specific force f = R^T (a - g), the body's acceleration a less gravity g = (0, 0, -g_v)
(``VehicleParams.g``), both in the world frame, rotated into the body by its attitude R (body
to world): at rest it is R^T (0, 0, g_v), the reaction of the ground, pointing up. The body's
acceleration is the model's: forward, a_x of the traction balance (Sec. 3.2), and across, the
lateral slip acceleration A_z (Sec. 3.3) plus the centripetal v r of a turn, in the level frame
(Eq. 4.2-4.8). The quasi-static model has no vertical dynamics (Eq. 4.39 drops the vertical
velocity; the settle sets the height): no vertical acceleration enters.

Angular velocity: the body rate that turns the attitude of the last sample into this one in
the time between them (the log map of R_prev^T R, over dt), in the body frame. The first
sample, and one after a gap longer than ``max_gap`` (nobody listened, a reset), has no rate to
give: it reads zero and says so (``first``; sensor_msgs/Imu's covariance element 0 = -1).

Noise (when on), per axis and sample at rate 1/dt: white with sigma = density sqrt(1/dt), and
a bias that walks by sigma_b = random_walk sqrt(dt) per sample; orientation gets white noise
of ``attitude_sigma`` (rad) about each axis. Covariances are the white variances (the
orientation's ``attitude_sigma``^2), never zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.params import check_fields, spec

__all__ = [
    "ImuParams",
    "ImuModel",
    "rotation_log",
    "axis_angle_matrix",
    "quaternion_matrix",
    "matrix_quaternion",
]


_IMU_FIELDS = {
    "gyro_noise_density": spec("rad/s/sqrt(Hz)", "gyro white noise density", 0.0, 10.0),
    "gyro_random_walk": spec("rad/s^2/sqrt(Hz)", "gyro bias random walk", 0.0, 10.0),
    "accel_noise_density": spec("m/s^2/sqrt(Hz)", "accelerometer white noise density", 0.0, 10.0),
    "accel_random_walk": spec("m/s^3/sqrt(Hz)", "accelerometer bias random walk", 0.0, 10.0),
    "attitude_sigma": spec("rad", "attitude noise, 1 sigma", 0.0, 10.0),
}


@dataclass(frozen=True)
class ImuParams:
    """Noise of a tactical-grade MEMS IMU: gyro noise density (rad/s/sqrt(Hz)) and bias random
    walk (rad/s^2/sqrt(Hz)), accelerometer noise density (m/s^2/sqrt(Hz)) and bias random walk
    (m/s^3/sqrt(Hz)), attitude noise (rad, 1 sigma)."""

    gyro_noise_density: float = 1.7e-4
    gyro_random_walk: float = 2.0e-5
    accel_noise_density: float = 2.0e-3
    accel_random_walk: float = 3.0e-4
    attitude_sigma: float = 2.0e-3

    def __post_init__(self) -> None:
        check_fields(self, _IMU_FIELDS, "imu")


def quaternion_matrix(q) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_quaternion(r) -> np.ndarray:
    """The unit quaternion (x, y, z, w, w >= 0) of a rotation matrix (Shepperd's method: the
    largest of w, x, y, z from the diagonal, the others from the off-diagonal terms, so no
    component loses its digits to a difference of nearly equal numbers)."""
    r = np.asarray(r, float)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    k = int(np.argmax([tr, r[0, 0], r[1, 1], r[2, 2]]))
    if k == 0:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = 2.0 * math.sqrt(max(1.0 + r[0, 0] - r[1, 1] - r[2, 2], 0.0))
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(max(1.0 - r[0, 0] + r[1, 1] - r[2, 2], 0.0))
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(max(1.0 - r[0, 0] - r[1, 1] + r[2, 2], 0.0))
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def rotation_log(r) -> np.ndarray:
    """The rotation vector (rad, axis times angle) of a rotation matrix."""
    r = np.asarray(r, float)
    cos = max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))
    angle = math.acos(cos)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-9:
        return 0.5 * v
    return v * (angle / (2.0 * math.sin(angle)))


def axis_angle_matrix(v) -> np.ndarray:
    """The rotation matrix of a rotation vector ``v`` (rad)."""
    v = np.asarray(v, float)
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


class ImuModel:
    """One IMU (module doc): ``sample`` takes the true attitude and acceleration and returns
    what it measures. ``gravity``: g_v (m/s^2); ``noise``: on or off; ``seed``: its generator."""

    def __init__(self, gravity: float, params: ImuParams | None = None, *, noise=True, seed=0):
        self.gravity = float(gravity)
        self.params = params or ImuParams()
        self.noise = bool(noise)
        self.rng = np.random.default_rng(seed)
        self.gyro_bias = np.zeros(3)
        self.accel_bias = np.zeros(3)
        self.last_rotation: np.ndarray | None = None
        self.last_time: float | None = None
        self.rate = np.zeros(3)
        self.first = True  # the last sample had no rate (the first, or after a gap)

    def specific_force(self, rotation, accel_world) -> np.ndarray:
        """f = R^T (a - g) (m/s^2, body frame) for attitude ``rotation`` (body to world) and
        the body's acceleration ``accel_world`` (m/s^2, world)."""
        a = np.asarray(accel_world, float) - np.array([0.0, 0.0, -self.gravity])
        return np.asarray(rotation, float).T @ a

    def reset(self) -> None:
        """Forget the last sample: the next one is a first (no rate)."""
        self.last_rotation = self.last_time = None
        self.rate = np.zeros(3)

    def sample(self, t: float, rotation, accel_world, max_gap: float = math.inf):
        """The IMU's reading at time ``t`` (s): (orientation quaternion x, y, z, w; angular
        velocity rad/s and specific force m/s^2, body frame). After a gap longer than
        ``max_gap`` (s) the sample is a first one (``first`` true afterwards)."""
        rotation = np.asarray(rotation, float)
        dt = 0.0 if self.last_time is None else t - self.last_time
        self.first = not (self.last_rotation is not None and 0.0 < dt <= max_gap)
        if self.first:
            dt = 0.0
            self.rate = np.zeros(3)
        else:
            self.rate = rotation_log(self.last_rotation.T @ rotation) / dt
        self.last_rotation, self.last_time = rotation, t
        gyro = self.rate.copy()
        force = self.specific_force(rotation, accel_world)
        est = rotation
        p = self.params
        if self.noise and dt > 0.0:
            n = self.rng.standard_normal((4, 3))
            self.gyro_bias += n[0] * p.gyro_random_walk * math.sqrt(dt)
            self.accel_bias += n[1] * p.accel_random_walk * math.sqrt(dt)
            gyro += self.gyro_bias + n[2] * p.gyro_noise_density / math.sqrt(dt)
            force += self.accel_bias + n[3] * p.accel_noise_density / math.sqrt(dt)
            est = rotation @ axis_angle_matrix(self.rng.standard_normal(3) * p.attitude_sigma)
        return matrix_quaternion(est), gyro, force

    def covariances(self, dt: float) -> tuple[list[float], list[float], list[float]]:
        """Orientation, angular velocity and linear acceleration covariances (3 x 3 row-major)
        of sensor_msgs/Imu at sample interval ``dt`` (s): the white variances; 1e-12 when the
        noise is off; the angular velocity's element 0 is -1 (no estimate) on a first sample."""
        p = self.params
        if self.noise and dt > 0.0:
            att, gyr, acc = p.attitude_sigma**2, p.gyro_noise_density**2 / dt, p.accel_noise_density**2 / dt
        else:
            att = gyr = acc = 0.0
        out = tuple([float(max(v, 1e-12)) * e for e in np.eye(3).reshape(-1)] for v in (att, gyr, acc))
        if self.first:
            out[1][0] = -1.0
        return out
