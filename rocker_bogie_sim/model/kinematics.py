"""Forward kinematics and frames (thesis Sec. 2.3, Fig. 2.8-2.9, Eq. 2.13 and 3.28).

Configuration (REP-103, batched over any leading shape in the Python API):

* ``x, y, z``: body centroid in the world (m). The centroid is the vehicle's reference point
  (assumption 25) and lies on the rocker pivot axis (assumption 19).
* ``yaw, roll``: the *level frame* L = Rz(yaw) Rx(roll) (assumption 5: yaw first, then roll;
  its x axis stays horizontal). This is the thesis's local frame.
* ``pitch``: body pitch about L's y axis; the differential holds it at the mean of the two
  rockers' angles (Eq. 3.49), so the rockers sit at pitch +/- ``rocker``.
* ``rocker``: the left rocker's joint angle relative to the body (rad); the right one is
  ``-rocker`` (the differential).
* ``bogie_left, bogie_right``: each bogie's joint angle relative to its rocker (rad); it is the
  thesis's theta_L - theta_12, the angle the mechanical stops bound.
* ``steering``: (..., 6) steering angles (rad, CCW about the body's z from its x axis).

Every pitch-like angle is a rotation about +y (right-hand rule), so positive = nose down as
in REP-103; the thesis's angles are the same magnitudes with the opposite sign. Reported roll,
pitch and yaw of ``base_link`` (``body_rpy``) are REP-103's fixed-axis angles of the body's
rotation matrix; they equal the mechanism's yaw/roll/pitch whenever roll or pitch is zero.

Inside the kernels a configuration is one float array ``q`` (``Q_SIZE``, layout ``Q_*``) and
the kinematics one ``KIN_T`` record; the dataclasses below are the batched Python view.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .jit import kernel
from .mass import MassProperties, mass_properties
from .params import VehicleParams

__all__ = [
    "Configuration",
    "Kinematics",
    "forward_kinematics",
    "pose_angles",
    "body_rpy",
    "body_quaternion",
    "contact_xy_level",
    "configuration_from_pose",
    "Q_X",
    "Q_Y",
    "Q_Z",
    "Q_YAW",
    "Q_ROLL",
    "Q_PITCH",
    "Q_ROCKER",
    "Q_BOGIE_L",
    "Q_BOGIE_R",
    "Q_STEER",
    "Q_SIZE",
    "KIN_T",
    "forward_kinematics_into",
    "level_frame_into",
    "body_rotation_into",
    "rpy_of",
    "level_xy",
    "quaternion_into",
]

#: Layout of a configuration array ``q`` in the kernels.
Q_X, Q_Y, Q_Z, Q_YAW, Q_ROLL, Q_PITCH, Q_ROCKER, Q_BOGIE_L, Q_BOGIE_R, Q_STEER = range(10)
Q_SIZE = Q_STEER + 6
_SCALARS = ("x", "y", "z", "yaw", "roll", "pitch", "rocker", "bogie_left", "bogie_right")

#: World positions and frames of one rover (m, unit vectors); per side (left, right), per
#: wheel in WHEEL_NAMES order. ``level``'s and ``body``'s columns are the frames' axes.
KIN_T = np.dtype(
    [
        ("position", "f8", (3,)),
        ("level", "f8", (3, 3)),
        ("body", "f8", (3, 3)),
        ("rocker_pivots", "f8", (2, 3)),
        ("bogie_pivots", "f8", (2, 3)),
        ("rocker_cgs", "f8", (2, 3)),
        ("bogie_cgs", "f8", (2, 3)),
        ("centres", "f8", (6, 3)),
        ("heading", "f8", (6, 3)),
        ("up", "f8", (6, 3)),
        ("axle", "f8", (6, 3)),
    ]
)


@dataclass(frozen=True)
class Configuration:
    """The rover's configuration; every field broadcasts to one batch shape (see module doc)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    yaw: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    rocker: np.ndarray
    bogie_left: np.ndarray
    bogie_right: np.ndarray
    steering: np.ndarray  # (..., 6)

    @classmethod
    def make(
        cls,
        x=0.0,
        y=0.0,
        z=0.0,
        yaw=0.0,
        roll=0.0,
        pitch=0.0,
        rocker=0.0,
        bogie_left=0.0,
        bogie_right=0.0,
        steering=None,
    ) -> "Configuration":
        scal = np.broadcast_arrays(
            *(np.asarray(v, float) for v in (x, y, z, yaw, roll, pitch, rocker, bogie_left, bogie_right))
        )
        shape = scal[0].shape
        st = (
            np.zeros(shape + (6,))
            if steering is None
            else np.broadcast_to(np.asarray(steering, float), shape + (6,))
        )
        return cls(*(np.array(v) for v in scal), np.array(st))

    @classmethod
    def from_array(cls, q: np.ndarray) -> "Configuration":
        """The configuration of kernel arrays ``q`` (..., Q_SIZE)."""
        q = np.asarray(q, float)
        return cls(*(q[..., k].copy() for k in range(Q_STEER)), q[..., Q_STEER:].copy())

    def to_array(self) -> np.ndarray:
        """As kernel arrays (..., Q_SIZE)."""
        shape = self.shape
        q = np.empty(shape + (Q_SIZE,))
        for k, name in enumerate(_SCALARS):
            q[..., k] = getattr(self, name)
        q[..., Q_STEER:] = np.broadcast_to(self.steering, shape + (6,))
        return q

    @property
    def shape(self) -> tuple[int, ...]:
        return self.x.shape

    @property
    def rocker_left(self) -> np.ndarray:
        return self.rocker

    @property
    def rocker_right(self) -> np.ndarray:
        return -self.rocker

    def rocker_absolute(self) -> np.ndarray:
        """(..., 2) rocker angles in the level frame (left, right), rad."""
        return np.stack([self.pitch + self.rocker, self.pitch - self.rocker], -1)

    def bogie_absolute(self) -> np.ndarray:
        """(..., 2) bogie angles in the level frame (left, right), rad."""
        r = self.rocker_absolute()
        return r + np.stack([self.bogie_left, self.bogie_right], -1)

    def joints(self) -> np.ndarray:
        """(..., 4) rocker_left, rocker_right, bogie_left, bogie_right (rad)."""
        return np.stack([self.rocker, -self.rocker, self.bogie_left, self.bogie_right], -1)

    def replace(self, **kw) -> "Configuration":
        return dataclasses.replace(self, **{k: np.asarray(v, float) for k, v in kw.items()})


@dataclass(frozen=True)
class Kinematics:
    """World positions of every joint, wheel and link centroid for a configuration (m).

    Per-wheel arrays are (..., 6, 3) in WHEEL_NAMES order; per-side arrays (..., 2, 3) are
    (left, right). ``contact_points``/``contact_angles`` are filled by a rim scan (placement).
    """

    position: np.ndarray  # (..., 3) body centroid
    level_frame: np.ndarray  # (..., 3, 3)
    body_frame: np.ndarray  # (..., 3, 3)
    rocker_pivots: np.ndarray
    bogie_pivots: np.ndarray
    rocker_cgs: np.ndarray
    bogie_cgs: np.ndarray
    wheel_centres: np.ndarray
    wheel_heading: np.ndarray  # unit, rolling direction
    wheel_up: np.ndarray  # unit, level-frame z
    wheel_axle: np.ndarray  # unit, heading rotated +90 degrees (left)
    contact_points: np.ndarray | None = None
    contact_angles: np.ndarray | None = None

    @classmethod
    def from_records(cls, kin, shape=None, contact_points=None, contact_angles=None) -> "Kinematics":
        """The batched view of ``KIN_T`` records (B,), reshaped to ``shape`` (default (B,))."""
        shape = tuple(kin.shape if shape is None else shape)

        def f(name, tail):
            return np.array(kin[name]).reshape(shape + tail)

        return cls(
            f("position", (3,)),
            f("level", (3, 3)),
            f("body", (3, 3)),
            f("rocker_pivots", (2, 3)),
            f("bogie_pivots", (2, 3)),
            f("rocker_cgs", (2, 3)),
            f("bogie_cgs", (2, 3)),
            f("centres", (6, 3)),
            f("heading", (6, 3)),
            f("up", (6, 3)),
            f("axle", (6, 3)),
            contact_points,
            contact_angles,
        )


# -- kernels ------------------------------------------------------------------------------------


@kernel
def level_frame_into(yaw, roll, L):
    """L = Rz(yaw) Rx(roll) into ``L`` (3, 3): its columns are the level frame's x, y, z axes."""
    cy, sy, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(roll), np.sin(roll)
    L[0, 0], L[0, 1], L[0, 2] = cy, -sy * cr, sy * sr
    L[1, 0], L[1, 1], L[1, 2] = sy, cy * cr, -cy * sr
    L[2, 0], L[2, 1], L[2, 2] = 0.0, sr, cr


@kernel
def body_rotation_into(L, pitch, R):
    """base_link's rotation R = L Ry(pitch) into ``R`` (3, 3)."""
    c, s = np.cos(pitch), np.sin(pitch)
    for i in range(3):
        R[i, 0] = L[i, 0] * c - L[i, 2] * s
        R[i, 1] = L[i, 1]
        R[i, 2] = L[i, 0] * s + L[i, 2] * c


@kernel
def rpy_of(R):
    """REP-103 roll, pitch, yaw (rad) of a rotation matrix (fixed-axis XYZ)."""
    yaw = np.arctan2(R[1, 0], R[0, 0])
    pitch = np.arcsin(min(max(-R[2, 0], -1.0), 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    return roll, pitch, yaw


@kernel
def quaternion_into(R, out):
    """The unit quaternion (x, y, z, w, w >= 0) of the rotation matrix R into ``out`` (4,), by
    Shepperd's method: the largest of w, x, y, z from the diagonal, the others from the
    off-diagonal terms divided by it. (From w alone, a heading near pi, where w is near 0, lost
    every digit: a rover at yaw pi was published at yaw 0.)"""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + tr)  # = 4 w
        x, y, z, w = (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * np.sqrt(max(1.0 + R[0, 0] - R[1, 1] - R[2, 2], 0.0))  # = 4 |x|
        x, y, z, w = 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * np.sqrt(max(1.0 - R[0, 0] + R[1, 1] - R[2, 2], 0.0))  # = 4 |y|
        x, y, z, w = (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s
    else:
        s = 2.0 * np.sqrt(max(1.0 - R[0, 0] - R[1, 1] + R[2, 2], 0.0))  # = 4 |z|
        x, y, z, w = (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s
    n = np.sqrt(x * x + y * y + z * z + w * w)
    if w < 0.0:
        n = -n
    out[0], out[1], out[2], out[3] = x / n, y / n, z / n, w / n


@kernel
def _rot_y_apply(c, s, v0, v1, v2):
    """Ry(angle) (v0, v1, v2) for cos, sin of the angle."""
    return c * v0 + s * v2, v1, -s * v0 + c * v2


@kernel
def _to_world(kin, lx, ly, lz, out):
    """position + L (lx, ly, lz) into ``out`` (3,)."""
    L = kin.level
    for i in range(3):
        out[i] = kin.position[i] + (L[i, 0] * lx + L[i, 1] * ly + L[i, 2] * lz)


@kernel
def forward_kinematics_into(m, q, kin):
    """World positions of pivots, link centroids and wheel centres, and each wheel's frame, for
    the configuration ``q`` into the ``KIN_T`` record ``kin`` (``m``: the model record).

    Side view at zero angles: rear axle (-d2, -e) and bogie pivot (d1, 0) from the rocker
    pivot; front (a, -e) and middle (-b, -e) axles from the bogie pivot (Fig. 2.9, Eq. 2.13,
    3.28 with rigid rotations). Steering turns a wheel about the level frame's z axis at its
    axle (assumption 24: no lateral offsets), so a steered wheel's plane holds its heading and
    L's z axis.
    """
    kin.position[0], kin.position[1], kin.position[2] = q[Q_X], q[Q_Y], q[Q_Z]
    level_frame_into(q[Q_YAW], q[Q_ROLL], kin.level)
    body_rotation_into(kin.level, q[Q_PITCH], kin.body)
    pitch, rocker = q[Q_PITCH], q[Q_ROCKER]
    rc, bc = m.mass.rocker_cg, m.mass.bogie_cg
    for s in range(2):
        r_abs = pitch + rocker if s == 0 else pitch - rocker
        b_abs = r_abs + (q[Q_BOGIE_L] if s == 0 else q[Q_BOGIE_R])
        cr, sr = np.cos(r_abs), np.sin(r_abs)
        cb, sb = np.cos(b_abs), np.sin(b_abs)
        py = m.half_track if s == 0 else -m.half_track
        _to_world(kin, 0.0, py, 0.0, kin.rocker_pivots[s])
        bx, _, bz = _rot_y_apply(cr, sr, m.d1, 0.0, 0.0)
        _to_world(kin, bx, py, bz, kin.bogie_pivots[s])
        x, _, z = _rot_y_apply(cr, sr, rc[0], rc[1], rc[2])
        _to_world(kin, x, py + rc[1], z, kin.rocker_cgs[s])
        x, _, z = _rot_y_apply(cb, sb, bc[0], bc[1], bc[2])
        _to_world(kin, bx + x, py + bc[1], bz + z, kin.bogie_cgs[s])
        fx, _, fz = _rot_y_apply(cb, sb, m.a, 0.0, -m.e)
        _to_world(kin, bx + fx, py, bz + fz, kin.centres[3 * s])
        mx, _, mz = _rot_y_apply(cb, sb, -m.b, 0.0, -m.e)
        _to_world(kin, bx + mx, py, bz + mz, kin.centres[3 * s + 1])
        rx, _, rz = _rot_y_apply(cr, sr, -m.d2, 0.0, -m.e)
        _to_world(kin, rx, py, rz, kin.centres[3 * s + 2])
    L = kin.level
    for w in range(6):
        cd, sd = np.cos(q[Q_STEER + w]), np.sin(q[Q_STEER + w])
        for i in range(3):
            kin.heading[w, i] = L[i, 0] * cd + L[i, 1] * sd
            kin.axle[w, i] = -L[i, 0] * sd + L[i, 1] * cd
            kin.up[w, i] = L[i, 2]


@kernel
def level_xy(kin, point):
    """Horizontal position (x, y) of a world point in the level frame, relative to the centroid, m."""
    L = kin.level
    d0, d1, d2 = point[0] - kin.position[0], point[1] - kin.position[1], point[2] - kin.position[2]
    return L[0, 0] * d0 + L[1, 0] * d1 + L[2, 0] * d2, L[0, 1] * d0 + L[1, 1] * d1 + L[2, 1] * d2


@kernel
def _forward_kinematics_batch(m, qs, kins):
    for b in range(qs.shape[0]):
        forward_kinematics_into(m, qs[b], kins[b])


@kernel
def _rotations_batch(qs, out):
    L = np.empty((3, 3))
    for b in range(qs.shape[0]):
        level_frame_into(qs[b, Q_YAW], qs[b, Q_ROLL], L)
        body_rotation_into(L, qs[b, Q_PITCH], out[b])


@kernel
def _quaternions(R, out):
    for b in range(R.shape[0]):
        quaternion_into(R[b], out[b])


@kernel
def _level_xy_batch(kins, points, out):
    for b in range(kins.shape[0]):
        for w in range(points.shape[1]):
            out[b, w, 0], out[b, w, 1] = level_xy(kins[b], points[b, w])


# -- the batched Python view --------------------------------------------------------------------


def forward_kinematics(
    p: VehicleParams, cfg: Configuration, mass: MassProperties | None = None
) -> Kinematics:
    """World positions of pivots, link centroids and wheel centres, and each wheel's frame
    (kernel ``forward_kinematics_into``), batched over ``cfg``'s shape."""
    from .records import model_record

    mass = mass or mass_properties(p)
    shape = cfg.shape
    q = np.ascontiguousarray(cfg.to_array().reshape(-1, Q_SIZE))
    kins = np.zeros(q.shape[0], KIN_T).view(np.recarray)
    _forward_kinematics_batch(model_record(p, mass), q, kins)
    return Kinematics.from_records(kins, shape)


def _rotations(cfg: Configuration) -> np.ndarray:
    q = np.ascontiguousarray(cfg.to_array().reshape(-1, Q_SIZE))
    out = np.empty((q.shape[0], 3, 3))
    _rotations_batch(q, out)
    return out.reshape(cfg.shape + (3, 3))


def body_rpy(cfg: Configuration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """REP-103 roll, pitch, yaw (rad) of base_link, from R = L Ry(pitch) (fixed-axis XYZ)."""
    R = _rotations(cfg)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return roll, pitch, yaw


def body_quaternion(cfg: Configuration) -> np.ndarray:
    """base_link orientation as a unit quaternion (..., 4) in (x, y, z, w) order (kernel
    ``quaternion_into``)."""
    R = _rotations(cfg).reshape(-1, 3, 3)
    out = np.empty((R.shape[0], 4))
    _quaternions(np.ascontiguousarray(R), out)
    return out.reshape(cfg.shape + (4,))


def contact_xy_level(kin: Kinematics, points: np.ndarray | None = None) -> np.ndarray:
    """Horizontal positions (..., 6, 2) of the contacts (or axles) in the level frame, m."""
    pts = kin.wheel_centres if points is None else np.asarray(points, float)
    shape = kin.position.shape[:-1]
    n = int(np.prod(shape, dtype=int))
    recs = np.zeros(n, KIN_T).view(np.recarray)
    recs["position"] = kin.position.reshape(n, 3)
    recs["level"] = kin.level_frame.reshape(n, 3, 3)
    out = np.empty((n, pts.shape[-2], 2))
    _level_xy_batch(recs, np.ascontiguousarray(pts.reshape(n, -1, 3)), out)
    return out.reshape(shape + (pts.shape[-2], 2))


def pose_angles(x, y, z, w):
    """(yaw, roll, pitch) (rad) of base_link's unit quaternion (x, y, z, w; floats or arrays):
    R = Rz(yaw) Rx(roll) Ry(pitch), so roll = asin(R21), pitch = atan2(-R20, R22), yaw =
    atan2(-R01, R11)."""
    r01 = 2 * (x * y - z * w)
    r11 = 1 - 2 * (x * x + z * z)
    r20 = 2 * (x * z - y * w)
    r21 = 2 * (y * z + x * w)
    r22 = 1 - 2 * (x * x + y * y)
    return np.arctan2(-r01, r11), np.arcsin(np.clip(r21, -1.0, 1.0)), np.arctan2(-r20, r22)


def configuration_from_pose(
    position, quaternion, rocker=0.0, bogie_left=0.0, bogie_right=0.0, steering=None
) -> Configuration:
    """The Configuration of a base_link pose (position m, unit quaternion x, y, z, w) and the
    joint angles (rad): the inverse of ``body_quaternion``.

    base_link's rotation is R = Rz(yaw) Rx(roll) Ry(pitch) (level frame, then body pitch), so
    roll = asin(R21), pitch = atan2(-R20, R22), yaw = atan2(-R01, R11).
    """
    q = np.asarray(quaternion, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    yaw, roll, pitch = pose_angles(*(q[..., k] for k in range(4)))
    pos = np.asarray(position, float)
    return Configuration.make(
        pos[..., 0],
        pos[..., 1],
        pos[..., 2],
        yaw=yaw,
        roll=roll,
        pitch=pitch,
        rocker=rocker,
        bogie_left=bogie_left,
        bogie_right=bogie_right,
        steering=steering,
    )
