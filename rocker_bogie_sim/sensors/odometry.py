"""Wheel odometry as a rover's flight software computes it: dead reckoning from the six wheel
encoders and the steering angles, with the attitude from the IMU.

Each update takes the encoder increments since the last one (``wheel_angle``, rad, times the
tire radius r: each wheel's travel along its rolling direction), the steering angles and the
wheels' positions in the body's level frame (from the joint angles: ``wheel_positions``). A
rigid body moving with velocity (v_x, v_y) at base_link and yaw rate w moves wheel i at
(v_x - w y_i, v_y + w x_i). The steering geometry fixes the direction of that motion (the
quasi-Ackerman turn about the point where the axles meet: no wheel moves along its axle), the
six encoders its size, in the least-squares sense (``rigid_twist``); the motion is integrated
as a constant twist over the interval (exact on an arc). The fit's residual (m, RMS over the
wheels) is what the encoders disagree with the steering: slip that the rover can measure.

The model moves the body in its level frame (Eq. 4.2-4.8: yaw and roll, no pitch), so the
travel is horizontal along x and tilted by the roll along y; the odometry does the same with
the IMU's roll. It is planar, as diff_drive_controller's: z stays at the start's height (the
climb is the localizer's to add, in map -> odom). Everything
the encoders do not see makes it drift: lateral and yaw slip (Sec. 3.3) moves the body with
no wheel turning, a locked wheel skids with its encoder still, and the geometry is the
wheels' centres, not their contact points, which the model's steering uses.

Covariance: propagated as an EKF's prediction in (x, y, yaw): P <- F P F^T + G Q G^T, with Q
the travel noise (``travel_sigma`` per metre of travel, along and across), the yaw noise
(``yaw_sigma`` per radian turned) and the fit's residual (slip), so it grows with distance and
with slip, and starts at ``floor`` (never zero). Roll and pitch get the IMU's variances; z,
which the planar odometry does not estimate, a large one (``ros.sensors``: 1e6 m^2).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["WheelOdometry", "rigid_twist", "wheel_positions", "arc_twist", "rolling_matrix"]


def wheel_positions(position, level_frame, wheel_centres) -> np.ndarray:
    """Wheel centres (6, 2) in the body's level frame relative to base_link (m), from one
    rover's kinematics: base_link ``position`` (3, m), ``level_frame`` (3 x 3) and
    ``wheel_centres`` (6, 3, m), as flight software computes them from its joint angles."""
    rel = np.asarray(wheel_centres, float).reshape(6, 3) - np.asarray(position, float).reshape(3)
    return (rel @ np.asarray(level_frame, float).reshape(3, 3))[:, :2]


#: Steering that lets every wheel roll: the axle equations' smallest singular value under this
#: fraction of their largest (the wheel centres against the contact points the model steers
#: by leave about 1e-4)
CONSISTENT = 1e-2


def rolling_matrix(steering, xy) -> np.ndarray:
    """(6, 3): each wheel's travel along its rolling direction per unit of the body's motion
    (dx, dy, dpsi) at base_link, for ``steering`` (6, rad) and positions ``xy`` (6, 2, m)."""
    c, s = np.cos(steering), np.sin(steering)
    return np.column_stack([c, s, -c * xy[:, 1] + s * xy[:, 0]])


def arc_twist(mx: float, my: float, dpsi: float) -> tuple[float, float]:
    """The constant twist (dx, dy) (m, body frame at the start) that carries base_link by
    (mx, my) (m, same frame) while it turns by ``dpsi`` (rad): the inverse of the arc."""
    if abs(dpsi) < 1e-12:
        return mx, my
    sn, cs = math.sin(dpsi), math.cos(dpsi)
    a, b = sn / dpsi, (1.0 - cs) / dpsi  # (mx, my) = [[a, -b], [b, a]] (dx, dy)
    det = a * a + b * b
    return (a * mx + b * my) / det, (-b * mx + a * my) / det


def rigid_twist(travel, steering, xy) -> tuple[np.ndarray, float]:
    """The rigid motion (dx, dy, dpsi) at base_link (m, m, rad) that the steering allows and
    that best explains each wheel's ``travel`` (6, m) along its rolling direction at
    ``steering`` (6, rad) from its position ``xy`` (6, 2, m).

    The steering allows the motions in which no wheel moves sideways, n_i . v_i = 0 with n_i
    its axle direction (quasi-Ackerman: the axles meet on the Ackerman axis, the motion is a
    turn about that point; all straight, a translation along x): the null space of those six
    equations, one direction (the right singular vector of the smallest singular value, signed
    to drive forward). Its size is the least-squares fit of the six travels. Returns the
    motion and the residual (m, RMS over the wheels): what the encoders disagree with it."""
    c, s = np.cos(steering), np.sin(steering)
    x, y = xy[:, 0], xy[:, 1]
    roll = np.column_stack([c, s, -c * y + s * x])  # travel along the rolling direction (rolling_matrix)
    use = np.ones(6, bool)
    if not np.any(steering):
        xi = np.array([1.0, 0.0, 0.0])  # all straight: a translation along x
    else:
        side = np.column_stack([-s, c, s * y + c * x])  # motion along the axle
        _, sv, vt = np.linalg.svd(side)
        xi = vt[-1]
        if sv[-1] > CONSISTENT * sv[0]:
            # no motion lets every wheel roll (a wheel's steering stuck): the five that agree
            # best decide, the sixth's misfit is slip
            best = np.inf
            for w in range(6):
                keep = np.arange(6) != w
                _, sv5, vt5 = np.linalg.svd(side[keep])
                if sv5[-1] < best:
                    best, xi, use = sv5[-1], vt5[-1], keep
    a = roll @ xi
    if a[use].sum() < 0.0:
        xi, a = -xi, -a
    norm = float(a[use] @ a[use])
    size = float(a[use] @ travel[use]) / norm if norm > 0.0 else 0.0
    res = travel - a * size
    return xi * size, float(math.sqrt(np.mean(res * res)))


class WheelOdometry:
    """Dead reckoning from the wheel encoders (module doc). ``radius`` (m): the tire radius
    the software assumes; ``travel_sigma``: travel noise per metre (1 sigma, applied to each
    encoder's increment when ``noise``); ``yaw_sigma``: rad per rad turned; ``seed``: of its
    generator."""

    def __init__(
        self,
        radius: float,
        *,
        travel_sigma: float = 0.01,
        yaw_sigma: float = 0.02,
        noise: bool = True,
        seed: int = 0,
        floor: float = 1e-9,
    ):
        self.radius = float(radius)
        self.travel_sigma, self.yaw_sigma = float(travel_sigma), float(yaw_sigma)
        self.noise = bool(noise)
        self.rng = np.random.default_rng(seed)
        self.floor = float(floor)
        self.reset()

    def reset(self, wheel_angle=None) -> None:
        """Back to the odom origin (identity pose, covariance ``floor``) with the encoders
        read at ``wheel_angle`` (6, rad; None: the next update only sets them)."""
        self.x = self.y = self.z = self.yaw = 0.0
        self.cov = np.eye(3) * self.floor  # x, y, yaw
        self.twist = np.zeros(3)  # v_x, v_y (m/s, base_link), yaw rate (rad/s)
        self.distance = 0.0  # m, the odometry's own travelled distance
        self.residual = 0.0  # m, the last fit's RMS residual
        self.slip_measured = 0.0  # m, the fit residuals summed
        self.last = None if wheel_angle is None else np.array(wheel_angle, float)

    def update(self, wheel_angle, steering, xy, roll: float, dt: float) -> None:
        """Integrate the encoders' increments since the last update (``wheel_angle`` 6 rad,
        ``steering`` 6 rad, ``xy`` (6, 2) m in the level frame) over ``dt`` (s), with the
        level frame's ``roll`` (rad, from the IMU)."""
        angle = np.array(wheel_angle, float)
        if self.last is None:
            self.last = angle
            return
        travel = (angle - self.last) * self.radius
        self.last = angle
        if self.noise and self.travel_sigma > 0.0:
            travel = travel + self.rng.standard_normal(6) * self.travel_sigma * np.abs(travel)
        (dx, dy, dpsi), res = rigid_twist(travel, np.asarray(steering, float), np.asarray(xy, float))
        if abs(dpsi) > 1e-12:  # the constant twist over the interval: an arc (SE(2) exponential)
            sn, cs = math.sin(dpsi), math.cos(dpsi)
            mx = (sn * dx - (1.0 - cs) * dy) / dpsi
            my = ((1.0 - cs) * dx + sn * dy) / dpsi
        else:
            mx, my = dx, dy
        cr = math.cos(roll)
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        wx, wy = cy * mx - sy * my * cr, sy * mx + cy * my * cr  # level frame -> odom, horizontal
        self.x += wx
        self.y += wy
        self.yaw = math.atan2(math.sin(self.yaw + dpsi), math.cos(self.yaw + dpsi))
        step = math.hypot(mx, my)
        self.distance += step
        self.residual = res
        self.slip_measured += res
        if dt > 0.0:
            self.twist[:] = (dx / dt, dy / dt, dpsi / dt)
        # covariance: F = d(new)/d(old), G Q G^T the step's noise in odom axes
        f = np.array([[1.0, 0.0, -wy], [0.0, 1.0, wx], [0.0, 0.0, 1.0]])
        s_along = (self.travel_sigma * step) ** 2 + res * res
        rot = np.array([[cy, -sy], [sy, cy]])
        q_xy = rot @ np.diag([s_along, s_along]) @ rot.T
        q = np.zeros((3, 3))
        q[:2, :2] = q_xy
        half_track = max(float(np.ptp(np.asarray(xy)[:, 1])) / 2.0, 1e-3)
        q[2, 2] = (self.yaw_sigma * dpsi) ** 2 + (res / half_track) ** 2
        self.cov = f @ self.cov @ f.T + q

    def pose_covariance(self, z_var: float, roll_var: float, pitch_var: float) -> list[float]:
        """The 6 x 6 row-major covariance (x, y, z, roll, pitch, yaw) of nav_msgs/Odometry."""
        c = np.zeros((6, 6))
        c[np.ix_([0, 1, 5], [0, 1, 5])] = self.cov
        c[2, 2] = max(z_var, self.floor)
        c[3, 3], c[4, 4] = max(roll_var, self.floor), max(pitch_var, self.floor)
        return [float(v) for v in c.reshape(-1)]

    def twist_covariance(self, dt: float) -> list[float]:
        """The 6 x 6 twist covariance: the last step's travel and yaw variances per dt^2."""
        c = np.eye(6) * self.floor
        if dt > 0.0:
            v = math.hypot(*self.twist[:2])
            c[0, 0] = c[1, 1] = max((self.travel_sigma * v) ** 2 + (self.residual / dt) ** 2, self.floor)
            c[5, 5] = max((self.yaw_sigma * self.twist[2]) ** 2, self.floor)
        return [float(v) for v in c.reshape(-1)]
