"""Forward kinematics, placement on terrain (Sec. 2.3) and quasi-Ackerman steering (Sec. 2.2).

Configuration (REP-103, batched over any leading shape):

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
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import numpy as np

from ..errors import ParameterError, PlacementError
from .contact import ContactScan, rim_points, scan_contacts
from .mass import MassProperties, mass_properties, rot_y
from .params import FRONT, LEFT, MIDDLE, REAR, RIGHT, VehicleParams
from .terrain import Terrain

__all__ = [
    "Configuration",
    "Kinematics",
    "forward_kinematics",
    "level_frame",
    "body_rpy",
    "Placement",
    "place",
    "place_batch",
    "SteeringSolution",
    "quasi_ackerman",
    "yaw_rate_from_wheel_one",
    "yaw_rate_from_radius",
    "ackerman_pivot_x",
    "contact_xy_level",
    "steer_and_place",
    "body_quaternion",
    "wheel_one_steering",
    "configuration_from_pose",
]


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
    def make(cls, x=0.0, y=0.0, z=0.0, yaw=0.0, roll=0.0, pitch=0.0, rocker=0.0, bogie_left=0.0,
             bogie_right=0.0, steering=None) -> "Configuration":
        scal = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                     (x, y, z, yaw, roll, pitch, rocker, bogie_left, bogie_right)))
        shape = scal[0].shape
        st = np.zeros(shape + (6,)) if steering is None else np.broadcast_to(np.asarray(steering, float), shape + (6,))
        return cls(*(np.array(v) for v in scal), np.array(st))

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


def level_frame(yaw, roll) -> np.ndarray:
    """L = Rz(yaw) Rx(roll), (..., 3, 3): columns are L's x, y, z axes in the world."""
    yaw, roll = np.broadcast_arrays(np.asarray(yaw, float), np.asarray(roll, float))
    cy, sy, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(roll), np.sin(roll)
    L = np.zeros(cy.shape + (3, 3))
    L[..., 0, 0] = cy
    L[..., 0, 1] = -sy * cr
    L[..., 0, 2] = sy * sr
    L[..., 1, 0] = sy
    L[..., 1, 1] = cy * cr
    L[..., 1, 2] = -cy * sr
    L[..., 2, 1] = sr
    L[..., 2, 2] = cr
    return L


def body_rpy(cfg: Configuration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """REP-103 roll, pitch, yaw (rad) of base_link, from R = L Ry(pitch) (fixed-axis XYZ)."""
    R = level_frame(cfg.yaw, cfg.roll) @ rot_y(cfg.pitch)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return roll, pitch, yaw


def body_quaternion(cfg: Configuration) -> np.ndarray:
    """base_link orientation as a unit quaternion (..., 4) in (x, y, z, w) order."""
    R = level_frame(cfg.yaw, cfg.roll) @ rot_y(cfg.pitch)
    w = 0.5 * np.sqrt(np.maximum(1.0 + R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2], 1e-12))
    x = (R[..., 2, 1] - R[..., 1, 2]) / (4 * w)
    y = (R[..., 0, 2] - R[..., 2, 0]) / (4 * w)
    z = (R[..., 1, 0] - R[..., 0, 1]) / (4 * w)
    q = np.stack([x, y, z, w], -1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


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


def _local_geometry(p: VehicleParams, mass: MassProperties, cfg: Configuration):
    """Pivots, centroids and axles in the level frame (origin at the centroid)."""
    shape = cfg.shape
    r_abs, b_abs = cfg.rocker_absolute(), cfg.bogie_absolute()
    Rr, Rb = rot_y(r_abs), rot_y(b_abs)  # (..., 2, 3, 3)
    pivot = np.zeros(shape + (2, 3))
    pivot[..., 0, 1], pivot[..., 1, 1] = p.half_track, -p.half_track

    def tf(R, v):
        return np.einsum("...ij,j->...i", R, np.asarray(v, float))

    bogie_pivot = pivot + tf(Rr, [p.d1, 0.0, 0.0])
    rear = pivot + tf(Rr, [-p.d2, 0.0, -p.e])
    front = bogie_pivot + tf(Rb, [p.a, 0.0, -p.e])
    middle = bogie_pivot + tf(Rb, [-p.b, 0.0, -p.e])
    rocker_cg = pivot + tf(Rr, mass.rocker.cg)
    bogie_cg = bogie_pivot + tf(Rb, mass.bogie.cg)
    axles = np.stack([front[..., 0, :], middle[..., 0, :], rear[..., 0, :],
                      front[..., 1, :], middle[..., 1, :], rear[..., 1, :]], -2)
    return pivot, bogie_pivot, rocker_cg, bogie_cg, axles


def forward_kinematics(p: VehicleParams, cfg: Configuration, mass: MassProperties | None = None) -> Kinematics:
    """World positions of pivots, link centroids and wheel centres, and each wheel's frame.

    Side view at zero angles: rear axle (-d2, -e) and bogie pivot (d1, 0) from the rocker
    pivot; front (a, -e) and middle (-b, -e) axles from the bogie pivot (Fig. 2.9, Eq. 2.13,
    3.28 with rigid rotations). Steering turns a wheel about the level frame's z axis at its
    axle (assumption 24: no lateral offsets), so a steered wheel's plane holds its heading and
    L's z axis.
    """
    mass = mass or mass_properties(p)
    L = level_frame(cfg.yaw, cfg.roll)
    pos = np.stack([cfg.x, cfg.y, cfg.z], -1)
    pivot, bogie_pivot, rocker_cg, bogie_cg, axles = _local_geometry(p, mass, cfg)

    def world(v):
        return pos[..., None, :] + np.einsum("...ij,...kj->...ki", L, v)

    d = cfg.steering
    zero = np.zeros_like(d)
    heading_l = np.stack([np.cos(d), np.sin(d), zero], -1)
    axle_l = np.stack([-np.sin(d), np.cos(d), zero], -1)
    up_l = np.broadcast_to(np.array([0.0, 0.0, 1.0]), heading_l.shape)
    rot = lambda v: np.einsum("...ij,...kj->...ki", L, v)  # noqa: E731
    return Kinematics(
        position=pos,
        level_frame=L,
        body_frame=L @ rot_y(cfg.pitch),
        rocker_pivots=world(pivot),
        bogie_pivots=world(bogie_pivot),
        rocker_cgs=world(rocker_cg),
        bogie_cgs=world(bogie_cg),
        wheel_centres=world(axles),
        wheel_heading=rot(heading_l),
        wheel_up=rot(up_l),
        wheel_axle=rot(axle_l),
    )


# -- placement on terrain, Sec. 2.3 -----------------------------------------------------------

_UNKNOWNS = ("z", "roll", "pitch", "rocker", "bogie_left", "bogie_right")


@dataclass(frozen=True)
class Placement:
    """Result of placing the rover (batched). ``ok`` is False where no placement exists; then
    ``reason`` says why (off_map, stop, no_convergence) and the rest is the last iterate."""

    config: Configuration
    kinematics: Kinematics
    contact: ContactScan
    ok: np.ndarray
    reason: np.ndarray  # str array, "" where ok
    residual: np.ndarray  # max |clearance| (m)
    iterations: int


def _with_unknowns(base: Configuration, q: np.ndarray) -> Configuration:
    return dataclasses.replace(base, **{k: q[..., i] for i, k in enumerate(_UNKNOWNS)})


def _scan(p: VehicleParams, mass: MassProperties, terrain: Terrain, cfg: Configuration, step: float):
    kin = forward_kinematics(p, cfg, mass)
    scan = scan_contacts(terrain, kin.wheel_centres, kin.wheel_heading, kin.wheel_up, p.r, step=step)
    return kin, scan


def _initial_guess(p: VehicleParams, mass: MassProperties, terrain: Terrain, base: Configuration) -> np.ndarray:
    """Level the nominal footprint on the terrain heights under the six axles."""
    kin = forward_kinematics(p, base.replace(z=np.zeros(base.shape)), mass)
    xy = kin.wheel_centres[..., :2]
    h = terrain.height(xy[..., 0], xy[..., 1])
    ax = np.array(p.nominal_axles_x)
    front, rear = h[..., list(FRONT)].mean(-1), h[..., list(REAR)].mean(-1)
    pitch = -np.arctan2(front - rear, ax[0] - ax[2])
    roll = np.arctan2(h[..., list(LEFT)].mean(-1) - h[..., list(RIGHT)].mean(-1), p.track)
    z = h.mean(-1) + p.ride_height
    q = np.zeros(base.shape + (6,))
    q[..., 0], q[..., 1], q[..., 2] = z, roll, pitch
    return q


def place_batch(p: VehicleParams, terrain: Terrain, x, y, yaw, *, steering=None, tol: float = 1e-9,
                max_iter: int = 60, scan_step: float = np.radians(1.0),
                mass: MassProperties | None = None) -> Placement:
    """Place B rovers: for each planar pose (x, y, yaw) find z, roll, body pitch, the rocker
    and both bogie angles such that all six tires touch the terrain (Sec. 2.3).

    Six unknowns, six contact conditions: the lowest point of each tire (rim scan, Eq.
    2.9-2.10) must lie on the terrain. Solved by damped Newton (Levenberg-Marquardt) with an
    envelope-theorem Jacobian: moving a tire's contact point by dp changes its clearance by
    dp_z - grad(h) . dp_xy. This replaces the thesis's five nested loops (wheel two's
    contact angle, theta_12, wheel three, wheel four's shift, roll), which stop at 0.01 rad
    and 0.01-0.015 m tolerances and can oscillate; here every clearance is below ``tol``
    (1e-9 m) at convergence and the differential, the equal roll of all links and the pose
    hold exactly by construction. Like the thesis, it does not return a placement with a
    wheel in the air: where the bogie angle it needs lies beyond a mechanical stop, or part
    of a tire lies off the map, ``ok`` is False with the reason.
    """
    mass = mass or mass_properties(p)
    base = Configuration.make(x, y, 0.0, yaw, steering=steering)
    shape = base.shape
    q = _initial_guess(p, mass, terrain, base)
    off0 = ~np.isfinite(q).all(-1)
    q = np.where(off0[..., None], 0.0, q)
    cfg = _with_unknowns(base, q)
    kin, scan = _scan(p, mass, terrain, cfg, scan_step)
    g = scan.clearance
    bad = off0 | scan.off_map.any(-1)
    it = 0
    h = 1e-7
    for it in range(1, max_iter + 1):
        norm = np.where(bad, 0.0, np.abs(np.nan_to_num(g)).max(-1))
        active = ~bad & (norm > tol)
        if not active.any():
            break
        # Jacobian of each contact point's clearance, the rim angle held (envelope theorem).
        grad = -scan.terrain_normal[..., :2] / scan.terrain_normal[..., 2:3]  # (..., 6, 2) dz/dx, dz/dy
        J = np.empty(shape + (6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            kin_j = forward_kinematics(p, _with_unknowns(base, q + dq), mass)
            pj = rim_points(kin_j.wheel_centres, kin_j.wheel_heading, kin_j.wheel_up, p.r,
                            scan.angle[..., None])[..., 0, :]
            dp = (pj - scan.point) / h
            J[..., j] = dp[..., 2] - (grad * dp[..., :2]).sum(-1)
        gz = np.nan_to_num(g)
        JT = np.swapaxes(J, -1, -2)
        lam = 1e-12 + 1e-6 * np.minimum(norm, 1e-3)
        step = -np.linalg.solve(JT @ J + lam[..., None, None] * np.eye(6), (JT @ gz[..., None]))[..., 0]
        step = np.where(active[..., None], step, 0.0)
        # Backtracking: accept the largest of 1, 1/2, 1/4, ... that lowers max |clearance|.
        alpha = np.ones(shape)
        accepted = ~active
        q_new, scan_new = q, scan
        for _ in range(12):
            q_try = q + alpha[..., None] * step
            kin_t, scan_t = _scan(p, mass, terrain, _with_unknowns(base, q_try), scan_step)
            n_try = np.abs(np.nan_to_num(scan_t.clearance, nan=np.inf)).max(-1)
            good = ~accepted & (n_try < norm)
            sel = good[..., None]
            q_new = np.where(sel, q_try, q_new)
            scan_new = _select_scan(good, scan_t, scan_new)
            accepted |= good
            if accepted.all():
                break
            alpha = np.where(accepted, alpha, 0.5 * alpha)
        stuck = active & ~accepted
        q, scan = q_new, scan_new
        g = scan.clearance
        bad = bad | scan.off_map.any(-1)
        if stuck.any():
            # No descent: take a plain small Newton step so a kink does not freeze it.
            q = np.where(stuck[..., None], q + 0.05 * step, q)
            kin_s, scan_s = _scan(p, mass, terrain, _with_unknowns(base, q), scan_step)
            scan = _select_scan(stuck, scan_s, scan)
            g = scan.clearance
    cfg = _with_unknowns(base, q)
    kin = forward_kinematics(p, cfg, mass)
    kin = dataclasses.replace(kin, contact_points=scan.point, contact_angles=scan.angle)
    residual = np.where(np.isnan(g).any(-1), np.inf, np.abs(np.nan_to_num(g)).max(-1))
    reason = np.full(shape, "", dtype=object)
    off = off0 | scan.off_map.any(-1)
    reason[off] = "off_map"
    no_conv = ~off & (residual > max(tol * 10, 1e-7))
    reason[no_conv] = "no_convergence"
    stops = ~off & ~no_conv & ((np.minimum(cfg.bogie_left, cfg.bogie_right) < p.stop_min - 1e-12)
                               | (np.maximum(cfg.bogie_left, cfg.bogie_right) > p.stop_max + 1e-12))
    reason[stops] = "stop"
    ok = reason == ""
    return Placement(cfg, kin, scan, ok, reason, residual, it)


def _select_scan(mask: np.ndarray, new: ContactScan, old: ContactScan) -> ContactScan:
    m1, m2 = mask[..., None], mask[..., None, None]
    return ContactScan(
        clearance=np.where(m1, new.clearance, old.clearance),
        angle=np.where(m1, new.angle, old.angle),
        point=np.where(m2, new.point, old.point),
        terrain_normal=np.where(m2, new.terrain_normal, old.terrain_normal),
        off_map=np.where(m1, new.off_map, old.off_map),
    )


def place(p: VehicleParams, terrain: Terrain, x: float, y: float, yaw: float = 0.0, *, steering=None,
          **kw) -> Placement:
    """Place one rover; raise PlacementError (naming the reason) where no placement exists."""
    for name, v in (("x", x), ("y", y), ("yaw", yaw)):
        if not np.isfinite(v):
            raise ParameterError(name, v, "must be a finite number")
    res = place_batch(p, terrain, x, y, yaw, steering=steering, **kw)
    if not res.ok:
        why = str(res.reason)
        x0, x1, y0, y1 = terrain.bounds
        if why == "off_map":
            msg = (f"no placement at (x={x:g}, y={y:g}, yaw={yaw:g}): part of a tire lies off the map "
                   f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]")
        elif why == "stop":
            c = res.config
            detail = ", ".join(f"{n} = {float(getattr(c, n)):.4f} rad" for n in ("bogie_left", "bogie_right"))
            msg = (f"no placement at (x={x:g}, y={y:g}, yaw={yaw:g}) with all six wheels on the ground: "
                   f"it needs {detail}, beyond the mechanical stops [{p.stop_min:g}, {p.stop_max:g}] rad")
        else:
            msg = (f"no placement at (x={x:g}, y={y:g}, yaw={yaw:g}): solver did not converge "
                   f"(max clearance error {float(res.residual):.3g} m after {res.iterations} iterations)")
        raise PlacementError(msg)
    return res


# -- quasi-Ackerman steering, Sec. 2.2 -----------------------------------------------------------

def ackerman_pivot_x(p: VehicleParams, wheel_x: np.ndarray | None = None) -> np.ndarray | float:
    """x (m, level frame) of the line on which the Ackerman axis lies.

    Six-wheel steering: the body's lateral axis through the centroid (thesis Sec. 2.2), x = 0.
    Four-wheel steering (Rocky III, middle wheels fixed): the middle axle line, the mean x of
    the two middle wheels (their normals must meet the axis).
    """
    if p.steering == "six_wheel":
        return 0.0
    if wheel_x is None:
        return p.nominal_axles_x[MIDDLE[0]]
    return np.asarray(wheel_x)[..., list(MIDDLE)].mean(-1)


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


def quasi_ackerman(wheel_xy, speed, yaw_rate, *, wheel_radius: float, pivot_x=0.0,
                   contact_angles=None) -> SteeringSolution:
    """Steering angles and spin rates with no lateral or tangential slip (Eq. 2.18-2.23).

    The vector form of Eq. 2.23 (modeling-notes.md Sec. 2): the point (pivot_x, 0) of the level
    frame moves forward at ``speed`` (m/s) and the body turns at ``yaw_rate`` (rad/s, CCW), so
    wheel i's contact at R_i moves at v_i = speed x + yaw_rate z x (R_i - pivot). Its steering
    angle is v_i's direction (folded into (-pi/2, pi/2], rolling backwards when folded), and
    its spin is omega_i = |v_i| / (r cos(lambda_i)) (Eq. 2.20-2.21: the horizontal component
    causes the rotation about the Ackerman axis). Every wheel's rolling axis then passes
    through the one Ackerman axis at (pivot_x, speed / yaw_rate). ``speed`` = 0 with a yaw rate
    turns in place about the pivot (the centroid for six-wheel steering). The lateral
    acceleration of the centroid is yaw_rate^2 times its distance to the axis, towards it
    (V^2 / (z_AK + W/2) of Eq. 2.22 for six-wheel steering).

    wheel_xy: (..., 6, 2) horizontal contact (or axle) positions in the level frame (m).
    """
    xy = np.asarray(wheel_xy, float)
    V = np.asarray(speed, float)
    W = np.asarray(yaw_rate, float)
    px = np.asarray(pivot_x, float)
    for name, v in (("speed", V), ("yaw_rate", W)):
        if not np.all(np.isfinite(v)):
            raise ParameterError(name, v, "must be finite")
    vx = V[..., None] - W[..., None] * xy[..., 1]
    vy = W[..., None] * (xy[..., 0] - px[..., None])
    ang = np.arctan2(vy, vx)
    backwards = (ang > np.pi / 2 + 1e-12) | (ang <= -np.pi / 2 + 1e-12)
    ang = np.where(backwards, ang - np.sign(ang) * np.pi, ang)
    ang = np.where(np.hypot(vx, vy) == 0.0, 0.0, ang)
    speed_i = np.hypot(vx, vy) * np.where(backwards, -1.0, 1.0)
    lam = np.zeros_like(speed_i) if contact_angles is None else np.asarray(contact_angles, float)
    spin = speed_i / (wheel_radius * np.cos(lam))
    with np.errstate(divide="ignore"):
        icr_y = np.where(W != 0.0, V / np.where(W != 0.0, W, 1.0), np.inf)
    # Centroid's centripetal acceleration: -W^2 (c - ICR), lateral (y) component.
    lat = np.where(W != 0.0, W * W * np.where(W != 0.0, icr_y, 0.0), 0.0)
    return SteeringSolution(ang, spin, speed_i, icr_y, np.broadcast_to(px, V.shape), W, lat)


def yaw_rate_from_wheel_one(steer_angle, speed, wheel_one_xy, pivot_x=0.0) -> np.ndarray:
    """Yaw rate (rad/s) that puts wheel one (front_left) at ``steer_angle`` (rad).

    Wheel one's normal (its axle line) meets the Ackerman axis line x = pivot_x at
    y_AK = y_1 + (x_1 - pivot_x) cot(delta_1) (Eq. 2.14-2.15 in vector form), and
    yaw_rate = speed / y_AK. A zero angle drives straight.
    """
    d = np.asarray(steer_angle, float)
    V = np.asarray(speed, float)
    xy = np.asarray(wheel_one_xy, float)
    if not np.all(np.isfinite(d)) or np.any(np.abs(d) >= np.pi / 2):
        raise ParameterError("steer_angle", d, "wheel one's steering angle must be finite and in (-pi/2, pi/2) rad")
    s = np.sin(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        y_ak = xy[..., 1] + (xy[..., 0] - pivot_x) * np.cos(d) / s
        return np.where(s == 0.0, 0.0, V / y_ak)


def wheel_one_steering(wheel_one_xy, heading, target_xy, max_steer: float) -> np.ndarray:
    """Wheel one's steering angle (rad) that points it at ``target_xy`` (Eq. 2.5-2.6).

    The thesis's proportional law: the angle between the rover's heading (rad, the level
    frame's x axis) and the bearing from wheel one (its contact point, m) to the target, with
    atan2 so every quadrant works (modeling-notes.md), limited to +/- max_steer. Shapes (..., 2)
    and (...) broadcast.
    """
    w = np.asarray(wheel_one_xy, float)
    t = np.asarray(target_xy, float)
    bearing = np.arctan2(t[..., 1] - w[..., 1], t[..., 0] - w[..., 0])
    delta = np.angle(np.exp(1j * (bearing - np.asarray(heading, float))))
    return np.clip(np.nan_to_num(delta), -max_steer, max_steer)


def configuration_from_pose(position, quaternion, rocker=0.0, bogie_left=0.0, bogie_right=0.0,
                            steering=None) -> Configuration:
    """The Configuration of a base_link pose (position m, unit quaternion x, y, z, w) and the
    joint angles (rad): the inverse of ``body_quaternion``.

    base_link's rotation is R = Rz(yaw) Rx(roll) Ry(pitch) (level frame, then body pitch), so
    roll = asin(R21), pitch = atan2(-R20, R22), yaw = atan2(-R01, R11).
    """
    q = np.asarray(quaternion, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = (q[..., k] for k in range(4))
    r01 = 2 * (x * y - z * w)
    r11 = 1 - 2 * (x * x + z * z)
    r20 = 2 * (x * z - y * w)
    r21 = 2 * (y * z + x * w)
    r22 = 1 - 2 * (x * x + y * y)
    pos = np.asarray(position, float)
    return Configuration.make(pos[..., 0], pos[..., 1], pos[..., 2], yaw=np.arctan2(-r01, r11),
                              roll=np.arcsin(np.clip(r21, -1.0, 1.0)), pitch=np.arctan2(-r20, r22),
                              rocker=rocker, bogie_left=bogie_left, bogie_right=bogie_right, steering=steering)


def yaw_rate_from_radius(radius, speed) -> np.ndarray:
    """Yaw rate (rad/s) for a turning radius (m, + = left, inf = straight) at ``speed`` (m/s)."""
    R = np.asarray(radius, float)
    V = np.asarray(speed, float)
    if np.any(np.isnan(R)) or np.any(R == 0.0):
        raise ParameterError("turning_radius", R, "must be non-zero (use a yaw rate to turn in place) and not NaN")
    return V / R



def contact_xy_level(kin: Kinematics, points: np.ndarray | None = None) -> np.ndarray:
    """Horizontal positions (..., 6, 2) of the contacts (or axles) in the level frame, m."""
    pts = kin.wheel_centres if points is None else points
    local = np.einsum("...ji,...kj->...ki", kin.level_frame, pts - kin.position[..., None, :])
    return local[..., :2]


def steer_and_place(p: VehicleParams, terrain: Terrain, x: float, y: float, yaw: float, *, speed: float = 0.0,
                    yaw_rate: float = 0.0, passes: int | None = None, angle_tol: float = 1e-7,
                    **kw) -> tuple[Placement, SteeringSolution]:
    """Quasi-Ackerman steering and placement together, as the thesis iterates them (Sec. 2.2).

    Steering angles are first found from the axle positions (the 2-D analysis), the rover is
    placed with them, and the steering is recomputed from the actual contact points and
    contact angles, and so on. The thesis stops after two placements (``passes=2``); by
    default this iterates until no steering angle moves by more than ``angle_tol`` rad (at
    most 20 placements), so the returned angles are those of the returned contacts.
    """
    mass = kw.pop("mass", None) or mass_properties(p)
    kin0 = forward_kinematics(p, Configuration.make(x, y, 0.0, yaw), mass)
    xy = contact_xy_level(kin0)
    sol = quasi_ackerman(xy, speed, yaw_rate, wheel_radius=p.r, pivot_x=ackerman_pivot_x(p, xy[..., 0]))
    res = place(p, terrain, x, y, yaw, steering=sol.angles, mass=mass, **kw)
    limit = 20 if passes is None else passes
    for _ in range(max(limit - 1, 0)):
        xy = contact_xy_level(res.kinematics, res.contact.point)
        new = quasi_ackerman(xy, speed, yaw_rate, wheel_radius=p.r, pivot_x=ackerman_pivot_x(p, xy[..., 0]),
                             contact_angles=res.contact.angle)
        moved = float(np.abs(new.angles - sol.angles).max())
        if passes is None and moved <= angle_tol:
            return res, sol
        sol = new
        res = place(p, terrain, x, y, yaw, steering=sol.angles, mass=mass, **kw)
    return res, sol
