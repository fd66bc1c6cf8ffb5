"""Quasi-Ackerman steering (thesis Sec. 2.2, Eq. 2.5-2.6, 2.14-2.23).

Kernels work on one rover's six wheels; ``quasi_ackerman``, ``yaw_rate_from_wheel_one``,
``wheel_one_steering`` and ``ackerman_pivot_x`` are their batched Python view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .jit import kernel
from .params import MIDDLE, VehicleParams
from .records import FOUR_WHEEL

__all__ = [
    "SteeringSolution",
    "quasi_ackerman",
    "yaw_rate_from_wheel_one",
    "yaw_rate_from_radius",
    "ackerman_pivot_x",
    "wheel_one_steering",
    "quasi_ackerman_into",
    "pivot_x_of",
    "wheel_one_yaw_rate",
    "wheel_one_angle",
]


@kernel
def pivot_x_of(steering_mode, xy):
    """x (m, level frame) of the line on which the Ackerman axis lies, for the wheels' (6, 2)
    level-frame positions ``xy``. Six-wheel steering: the body's lateral axis through the
    centroid (Sec. 2.2), x = 0. Four-wheel steering (Rocky III, middle wheels fixed): the
    middle axle line, the mean x of the two middle wheels (their normals must meet the axis)."""
    if steering_mode == FOUR_WHEEL:
        return 0.5 * (xy[1, 0] + xy[4, 0])
    return 0.0


@kernel
def quasi_ackerman_into(xy, speed, yaw_rate, r, pivot_x, contact_angles, angles, wheel_speeds, spins):
    """Steering angles (rad, CCW from body x, in (-pi/2, pi/2]), horizontal contact speeds (m/s,
    signed like the spin) and spin rates (rad/s) with no lateral or tangential slip, into the
    (6,) arrays; returns the Ackerman axis' lateral position (m, inf when straight) and the
    centroid's centripetal acceleration (m/s^2, + left), Eq. 2.18-2.23.

    The vector form of Eq. 2.23: the point (pivot_x, 0) of the level frame moves forward at
    ``speed`` and the body turns at ``yaw_rate``, so wheel i's contact at R_i (``xy``) moves
    at v_i = speed x + yaw_rate z x (R_i - pivot). Its steering angle is v_i's direction
    (folded into (-pi/2, pi/2], rolling backwards when folded), and its spin omega_i =
    |v_i| / (r cos(lambda_i)) (Eq. 2.20-2.21, ``contact_angles`` lambda). Every rolling axis
    then passes through the one Ackerman axis at (pivot_x, speed / yaw_rate). Zero speed with a
    yaw rate turns in place about the pivot. The lateral acceleration is yaw_rate^2 times the
    distance to the axis, i.e. speed yaw_rate (V^2 / (z_AK + W/2) of Eq. 2.22), finite for any
    finite goal (a subnormal yaw rate puts the axis at infinity, not the acceleration).
    """
    for w in range(6):
        vx = speed - yaw_rate * xy[w, 1]
        vy = yaw_rate * (xy[w, 0] - pivot_x)
        ang = np.arctan2(vy, vx)
        backwards = ang > np.pi / 2 + 1e-12 or ang <= -np.pi / 2 + 1e-12
        if backwards:
            ang = ang - np.sign(ang) * np.pi
        v = np.hypot(vx, vy)
        if v == 0.0:
            ang = 0.0
        angles[w] = ang
        wheel_speeds[w] = -v if backwards else v
        spins[w] = wheel_speeds[w] / (r * np.cos(contact_angles[w]))
    icr_y = speed / yaw_rate if yaw_rate != 0.0 else np.inf
    return icr_y, speed * yaw_rate


@kernel
def wheel_one_yaw_rate(steer_angle, speed, x1, y1, pivot_x):
    """Yaw rate (rad/s) that puts wheel one (front_left, at (x1, y1) m in the level frame) at
    ``steer_angle`` (rad, |angle| < pi/2): its normal meets the Ackerman axis line x = pivot_x
    at y_AK = y_1 + (x_1 - pivot_x) cot(delta_1) (Eq. 2.14-2.15), yaw_rate = speed / y_AK. A
    zero angle drives straight."""
    s = np.sin(steer_angle)
    if s == 0.0:
        return 0.0
    return speed / (y1 + (x1 - pivot_x) * np.cos(steer_angle) / s)


@kernel
def wheel_one_angle(wx, wy, heading, tx, ty, max_steer):
    """Wheel one's steering angle (rad) that points it from its contact (wx, wy) at the target
    (tx, ty) (m), Eq. 2.5-2.6: the angle between the heading (rad) and the bearing, with atan2
    so every quadrant works, limited to +/- max_steer (0 for a NaN target)."""
    d = np.arctan2(ty - wy, tx - wx) - heading
    d = np.arctan2(np.sin(d), np.cos(d))
    if np.isnan(d):
        d = 0.0
    return min(max(d, -max_steer), max_steer)


# -- the batched Python view ----------------------------------------------------------------------


@dataclass(frozen=True)
class SteeringSolution:
    """Quasi-Ackerman steering for a body velocity goal; per-wheel arrays (..., 6)."""

    angles: np.ndarray  # rad, steering angle of each wheel (CCW from body x), in (-pi/2, pi/2]
    spin_rates: np.ndarray  # rad/s, wheel spin (positive rolls forward), Eq. 2.20-2.21
    wheel_speeds: np.ndarray  # m/s, horizontal speed of each contact, signed like spin
    icr_y: np.ndarray  # m, lateral position of the Ackerman axis (inf when straight)
    pivot_x: np.ndarray  # m, x of the line the Ackerman axis lies on
    yaw_rate: np.ndarray  # rad/s
    lateral_acceleration: np.ndarray  # m/s^2, centripetal, + towards the left, Eq. 2.22


@kernel
def _ackerman_batch(xy, speed, yaw_rate, r, pivot_x, lam, out, icr, lat):
    for b in range(xy.shape[0]):
        icr[b], lat[b] = quasi_ackerman_into(
            xy[b], speed[b], yaw_rate[b], r, pivot_x[b], lam[b], out[b, 0], out[b, 1], out[b, 2]
        )


def ackerman_pivot_x(p: VehicleParams, wheel_x: np.ndarray | None = None) -> np.ndarray | float:
    """x (m, level frame) of the line on which the Ackerman axis lies (kernel ``pivot_x_of``);
    ``wheel_x`` (..., 6) the wheels' level-frame x, default the nominal axles."""
    if p.steering == "six_wheel":
        return 0.0
    if wheel_x is None:
        return p.nominal_axles_x[MIDDLE[0]]
    return np.asarray(wheel_x)[..., list(MIDDLE)].mean(-1)


def quasi_ackerman(
    wheel_xy, speed, yaw_rate, *, wheel_radius: float, pivot_x=0.0, contact_angles=None
) -> SteeringSolution:
    """Steering angles and spin rates with no lateral or tangential slip (kernel
    ``quasi_ackerman_into``), batched. wheel_xy: (..., 6, 2) horizontal contact (or axle)
    positions in the level frame (m); speed (m/s), yaw_rate (rad/s), pivot_x (m) broadcast to
    the leading shape; contact_angles (..., 6) rad (default 0)."""
    xy = np.asarray(wheel_xy, float)
    V = np.asarray(speed, float)
    W = np.asarray(yaw_rate, float)
    for name, v in (("speed", V), ("yaw_rate", W)):
        if not np.all(np.isfinite(v)):
            raise ParameterError(name, v, "must be finite")
    shape = np.broadcast_shapes(xy.shape[:-2], V.shape, W.shape, np.shape(pivot_x))
    n = int(np.prod(shape, dtype=int))

    def flat(a, tail=()):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), shape + tail).reshape((n,) + tail))

    lam = np.zeros(shape + (6,)) if contact_angles is None else contact_angles
    out = np.empty((n, 3, 6))
    icr, lat = np.empty(n), np.empty(n)
    px = flat(pivot_x)
    _ackerman_batch(
        flat(xy, (6, 2)), flat(V), flat(W), float(wheel_radius), px, flat(lam, (6,)), out, icr, lat
    )
    out = out.reshape(shape + (3, 6))
    return SteeringSolution(
        out[..., 0, :],
        out[..., 2, :],
        out[..., 1, :],
        icr.reshape(shape),
        px.reshape(shape),
        np.broadcast_to(W, shape),
        lat.reshape(shape),
    )


def yaw_rate_from_wheel_one(steer_angle, speed, wheel_one_xy, pivot_x=0.0) -> np.ndarray:
    """Yaw rate (rad/s) that puts wheel one at ``steer_angle`` (rad): kernel
    ``wheel_one_yaw_rate``, batched."""
    d = np.asarray(steer_angle, float)
    if not np.all(np.isfinite(d)) or np.any(np.abs(d) >= np.pi / 2):
        raise ParameterError(
            "steer_angle", d, "wheel one's steering angle must be finite and in (-pi/2, pi/2) rad"
        )
    xy = np.asarray(wheel_one_xy, float)
    args = np.broadcast_arrays(
        d, np.asarray(speed, float), xy[..., 0], xy[..., 1], np.asarray(pivot_x, float)
    )
    return np.vectorize(wheel_one_yaw_rate, otypes=[float])(*args)


def wheel_one_steering(wheel_one_xy, heading, target_xy, max_steer: float) -> np.ndarray:
    """Wheel one's steering angle (rad) that points it at ``target_xy``: kernel
    ``wheel_one_angle``, batched over (..., 2) and (...) shapes."""
    w = np.asarray(wheel_one_xy, float)
    t = np.asarray(target_xy, float)
    args = np.broadcast_arrays(w[..., 0], w[..., 1], np.asarray(heading, float), t[..., 0], t[..., 1])
    return np.vectorize(lambda *a: wheel_one_angle(*a, float(max_steer)), otypes=[float])(*args)


def yaw_rate_from_radius(radius, speed) -> np.ndarray:
    """Yaw rate (rad/s) for a turning radius (m, + = left, inf = straight) at ``speed`` (m/s)."""
    R = np.asarray(radius, float)
    V = np.asarray(speed, float)
    if np.any(np.isnan(R)) or np.any(R == 0.0):
        raise ParameterError(
            "turning_radius", R, "must be non-zero (use a yaw rate to turn in place) and not NaN"
        )
    return V / R
