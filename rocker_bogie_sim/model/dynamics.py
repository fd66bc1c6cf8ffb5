"""Quasi-static dynamics of one time step (thesis Ch. III-IV with the Sec. 4.3 simplifications).

Every function is batched over a leading shape (B,) and per-wheel values are (B, 6) in
WHEEL_NAMES order. Forces are world vectors (N) unless a name says otherwise; the level frame
L (yaw then roll, x horizontal) is the thesis's local frame.

What the thesis's "quasi-static" program does each step, and where it lives here:

1. traction control and tire forces (Sec. 3.1): ``traction``;
2. lateral forces, the force-couple replacement of the yaw torque and lateral/yaw slip
   (Sec. 3.2): ``lateral_slip``;
3. body linear accelerations from the pivot forces (Eq. 3.44, 3.54, 3.57, converged as Sec. 3.3
   iterates them): ``linear_accelerations``;
4. advance the body with the joints locked (Eq. 4.2-4.8 with Eq. 4.39): ``advance``;
5. new contact forces from tire compression (Eq. 4.9-4.11): ``contact.tire_contact_forces``;
6. quasi-static adjustment of rockers, bogies and roll (Sec. 4.2 with M_12a = M_La = M_Bxa = 0,
   Sec. 4.3): ``settle``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .contact import (
    TireContact, bekker_sinkage_resistance, effective_stiffness, rim_points, split_two_contacts, tire_contact_forces,
    tire_force)
from .kinematics import Configuration, Kinematics, forward_kinematics, level_frame
from .mass import MassProperties
from .params import FRONT, REAR, ControllerParams, VehicleParams
from .terrain import SAND, Terrain

__all__ = [
    "time_step",
    "traction_control",
    "Traction",
    "traction",
    "LateralSlip",
    "lateral_slip",
    "linear_accelerations",
    "advance",
    "vertical_stiffness",
    "Equilibrium",
    "settle",
    "initial_stiffness",
    "tangents",
]


def time_step(ctrl: ControllerParams, speed) -> np.ndarray:
    """Time step (s) for a forward speed (m/s): modeling-notes.md Sec. 2 (Fig. 5.1 was lost).

    dt stays at its set value up to ``dt_knee_speed`` (0.07 m/s) and then shrinks linearly
    with speed, reaching ``dt_min_fraction`` (10 %) of it at twice the knee speed and staying
    there: dt = dt0 max(f_min, 1 - (1 - f_min)(|v| - v_k) / v_k) for |v| > v_k.
    """
    v = np.abs(np.asarray(speed, float))
    vk, fmin = ctrl.dt_knee_speed, ctrl.dt_min_fraction
    frac = np.where(v <= vk, 1.0, np.maximum(fmin, 1.0 - (1.0 - fmin) * (v - vk) / vk))
    return ctrl.dt * frac


def traction_control(ctrl: ControllerParams, previous, speed, elapsed, dt, total_mass: float,
                     speed_min=None, speed_max=None) -> np.ndarray:
    """Total dynamic tractive force f_d (N) of the traction controller (Eq. 3.12, Fig. 3.8).

    For the first ``startup_time`` (1 s) f_d = m_t a_0 with a_0 = 0.05 m/s^2 (Eq. 3.12).
    After that (modeling-notes.md Sec. 2; Fig. 3.8 was lost) f_d is zero while the forward
    speed is inside the goal band [v_lo, v_hi]; below it f_d grows exponentially in time with
    rate C_a (1/s), above it it falls exponentially, to braking, with rate C_d:

        v < v_lo:  f_d <- max(f_d, F_0 min(1, (v_lo - v) / v_lo)) exp(C_a dt)
        v > v_hi:  f_d <- min(f_d, -F_0 min(1, (v - v_hi) / v_lo)) exp(C_d dt)

    with F_0 = m_t a_0, bounded by 2 m_t g (the tires' friction limits it sooner). The seed
    makes the response proportional to the speed error at first; the growth makes it
    persistent, so a rover held back (a step edge, a bump, deep sand) pushes harder until it
    moves, and a large C_a overshoots into braking, as the thesis describes. A band of zero
    speed (v_lo = v_hi = 0) means "stop": only the braking branch acts. ``previous`` is the
    last step's f_d (zero at rest).
    """
    v = np.asarray(speed, float)
    lo = ctrl.speed_min if speed_min is None else np.asarray(speed_min, float)
    hi = ctrl.speed_max if speed_max is None else np.asarray(speed_max, float)
    f0 = total_mass * ctrl.startup_accel
    scale = np.maximum(lo, 0.01)
    dt = np.asarray(dt, float)
    prev = np.asarray(previous, float)
    below = np.maximum(prev, f0 * np.clip((lo - v) / scale, 0.0, 1.0)) * np.exp(ctrl.C_a * dt)
    above = np.minimum(prev, -f0 * np.clip((v - hi) / scale, 0.0, 1.0)) * np.exp(ctrl.C_d * dt)
    f = np.where(v < lo, below, np.where(v > hi, above, 0.0))
    cap = 2.0 * total_mass * 9.81
    f = np.clip(f, -cap, cap)
    startup = (np.asarray(elapsed, float) < ctrl.startup_time) & (np.asarray(lo) > 0) & (v < hi)
    return np.where(startup, f0, f)


def tangents(contact: TireContact, kin: Kinematics) -> np.ndarray:
    """Rolling direction of each tire at its contact: cos(l) h + sin(l) u, (B, 6, 3)."""
    lam = contact.angle[..., None]
    return np.cos(lam) * kin.wheel_heading + np.sin(lam) * kin.wheel_up


@dataclass(frozen=True)
class Traction:
    """Tire forces and motor figures of one step; arrays (B, 6)."""

    tractive: np.ndarray  # f_t, N, along the rolling direction (Eq. 3.13-3.15, 3.20-3.21)
    resistance: np.ndarray  # f_r, N, Bekker rolling resistance (0 on rock), Eq. 3.17
    sinkage: np.ndarray  # y_s, m, Eq. 3.17
    mu: np.ndarray  # coulomb friction under each tire
    torque: np.ndarray  # Gamma = (f_t + f_r) r, N m, Eq. 3.18
    spin: np.ndarray  # omega, rad/s, Eq. 2.20-2.21
    power: np.ndarray  # W, Eq. 3.19 driving or Eq. 3.22 braking (always >= 0)
    braking: np.ndarray  # bool: f_t + f_r < 0
    static_total: np.ndarray  # f_s (B,), N, Eq. 3.11
    dynamic_total: np.ndarray  # f_d (B,), N, Eq. 3.12 / Fig. 3.8


def soil_terms(terrain: Terrain, contact: TireContact, p: VehicleParams):
    """Friction mu, Bekker sinkage y_s (m) and resistance f_r (N) under each tire."""
    pts = contact.point
    soil = terrain.soil_at(pts[..., 0], pts[..., 1])
    mu = np.zeros(soil.shape)
    y_s = np.zeros(soil.shape)
    f_r = np.zeros(soil.shape)
    for k, spec in enumerate(terrain.soils):
        sel = soil == k
        if not sel.any():
            continue
        mu = np.where(sel, spec.mu, mu)
        if spec.bekker is not None:
            ys, fr = bekker_sinkage_resistance(contact.magnitude, p.r, p.w_t, spec.bekker)
            y_s = np.where(sel, ys, y_s)
            f_r = np.where(sel, fr, f_r)
    return mu, y_s, f_r


def traction(p: VehicleParams, ctrl: ControllerParams, terrain: Terrain, contact: TireContact,
             f_d: np.ndarray, wheel_speeds: np.ndarray, kin: Kinematics | None = None) -> Traction:
    """Tractive forces, resistance, torque and power of each wheel (Sec. 3.1).

    f_t = f_s + f_d (Eq. 3.13), split by C_p: C_p/2 to each rear wheel, (1 - C_p)/4 to each
    other wheel (Eq. 3.14-3.15); the front wheels never brake (modeling-notes.md Sec. 3), so a
    braking total is shared equally by the four other wheels. The static part f_s cancels the forward
    component of the contact forces (Eq. 3.11: "a horizontal magnitude which cancels the
    horizontal component of the contact force"). Eq. 3.11 sums f_c tan(lambda) over the
    wheels, which cancels exactly only when every wheel sees the same slope; once split by C_p
    a single wheel on a step edge then over-brakes the rover, and one against a wall (lambda
    near 90 degrees) asks for an unbounded force. Here each wheel's static force is
    proportional to its C_p share and to how horizontally its tire can push (t_i . x, its
    rolling direction's forward part), scaled so that the static forces cancel the contact
    forces' forward component exactly; with equal contact angles this is Eq. 3.11 split by
    Eq. 3.14-3.15. Each wheel is then held between -(mu f_c + f_r) and mu f_c - f_r (Eq. 3.16,
    3.20-3.21), what a saturated wheel cannot transmit going to the others (see
    ``_hold_within_friction``). Torque Gamma = (f_t + f_r) r (Eq. 3.18); spin omega = v / (r cos(lambda))
    (Eq. 2.20) from each wheel's horizontal speed; power Gamma omega (Eq. 3.19), or when
    braking (|f_t| - f_r) times the wheel's speed (Eq. 3.22: distance per step over the step).
    """
    f_c, lam = contact.magnitude, contact.angle
    mu, y_s, f_r = soil_terms(terrain, contact, p)
    drive = np.full(6, (1.0 - ctrl.C_p) / 4.0)
    drive[list(REAR)] = ctrl.C_p / 2.0
    front = np.zeros(6, bool)
    front[list(FRONT)] = True
    brake = np.where(front, 0.0, 0.25)  # shared equally by the four other wheels (modeling-notes.md Sec. 3)
    if kin is not None:
        fwd = kin.level_frame[..., :, 0]
        push = np.einsum("bwi,bi->b", contact.force, fwd)  # forward component of the contact forces
        tx = np.einsum("bwi,bi->bw", tangents(contact, kin), fwd)
    else:
        push = -(f_c * np.sin(lam)).sum(-1)
        tx = np.cos(lam)

    def static_split(share):
        # Each wheel holds in proportion to its share and to how horizontally it can push.
        w = share * np.maximum(tx, 0.0)
        den = (w * tx).sum(-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den[..., None] > 1e-9, -push[..., None] * w / np.where(den > 1e-9, den, 1.0)[..., None], 0.0)

    fs_drive, fs_brake = static_split(drive), static_split(brake)
    use_drive = (fs_drive.sum(-1) + f_d) >= 0.0
    f_s_i = np.where(use_drive[..., None], fs_drive, fs_brake)
    f_s = f_s_i.sum(-1)
    f_t = f_s_i + np.asarray(f_d, float)[..., None] * np.where(use_drive[..., None], drive, brake)
    upper = mu * f_c - f_r
    lower = np.where(front, np.maximum(-(mu * f_c + f_r), 0.0), -(mu * f_c + f_r))  # front: no braking
    upper = np.maximum(upper, lower)
    f_t = _hold_within_friction(f_t, lower, upper, np.where(use_drive[..., None], drive, brake))
    torque = (f_t + f_r) * p.r
    braking = (f_t + f_r) < 0.0
    tr = Traction(f_t, f_r, y_s, mu, torque, np.zeros_like(f_t), np.zeros_like(f_t), braking, f_s,
                  np.asarray(f_d, float))
    return motor_power(tr, p, contact, wheel_speeds)


def _hold_within_friction(f_t: np.ndarray, lower: np.ndarray, upper: np.ndarray, share: np.ndarray,
                          rounds: int = 4) -> np.ndarray:
    """Clip each wheel's tractive force (B, 6) to its friction limits (Eq. 3.16, 3.20-3.21) and
    hand what a saturated wheel cannot transmit to the wheels that still can, in proportion to
    their shares: "those that are in contact have to brake harder" (Sec. 3.1). The rover's
    total is kept whenever the tires together can hold it."""
    want = f_t.sum(-1)
    f = np.clip(f_t, lower, upper)
    for _ in range(rounds):
        short = want - f.sum(-1)
        room = np.where(short[..., None] > 0.0, upper - f, f - lower)
        w = share * (room > 1e-12)
        wsum = w.sum(-1)
        add = np.where(wsum[..., None] > 0.0, short[..., None] * w / np.where(wsum > 0.0, wsum, 1.0)[..., None], 0.0)
        f = np.clip(f + add, lower, upper)
    return f


def motor_power(tr: Traction, p: VehicleParams, contact: TireContact, wheel_speeds: np.ndarray) -> Traction:
    """Spin (Eq. 2.20) and motor power (Eq. 3.19, braking Eq. 3.22) for the wheels' horizontal
    speeds (m/s); use the mid-step speeds so that power times the step is the step's work
    under uniform acceleration (assumption 31)."""
    cos_l = np.maximum(np.cos(contact.angle), 0.05)
    spin = wheel_speeds / (p.r * cos_l)
    power = np.where(tr.braking, (np.abs(tr.tractive) - tr.resistance) * np.abs(wheel_speeds),
                     np.abs(tr.torque * spin))
    return dataclasses.replace(tr, spin=spin, power=np.maximum(power, 0.0))


@dataclass(frozen=True)
class LateralSlip:
    """Lateral dynamics of one step (Sec. 3.2); per-wheel arrays (B, 6), N."""

    demand: np.ndarray  # f_z = f_L + f_tau: lateral force each tire must hold (Eq. 3.27, 3.31, 3.34)
    capacity: np.ndarray  # lateral friction limit 0.75 mu f_c (assumption 21)
    free: np.ndarray  # f_f, signed, Eq. 3.35
    sticking: np.ndarray  # f_st >= 0, Eq. 3.36
    lateral_accel: np.ndarray  # A_z (B,), m/s^2 along level y, Eq. 3.38 (0 when the tires hold)
    yaw_accel: np.ndarray  # alpha_y (B,), rad/s^2, Eq. 3.37 (0 when the tires hold)


def lateral_slip(p: VehicleParams, ctrl: ControllerParams, kin: Kinematics, contact: TireContact,
                 f_t: np.ndarray, mu: np.ndarray, total_mass: float, yaw_inertia: np.ndarray,
                 curvature: np.ndarray, speed: np.ndarray) -> LateralSlip:
    """Lateral and yaw slip from the lateral forces the tires must hold (Eq. 3.26-3.38).

    Each tire's lateral load (level-frame y) is minus the lateral part of its contact and
    tractive forces plus a sixth of the roll's gravity component m_t g sin(theta_x) (Eq. 3.26,
    3.27) and of the centripetal force m_t V^2 kappa of the Ackerman path (Eq. 2.22). The yaw
    torque these loads and the tires' other forces leave (tau_y, Eq. 3.29, including the
    left/right difference of tractive forces, Eq. 3.58's M_y) is replaced by a linear force
    couple f_tau = q x_i with q = tau / sum x_i^2 (Eq. 3.31-3.33). A tire whose load exceeds
    0.75 mu f_c slips (free force, Eq. 3.35); the others keep a sticking reserve (Eq. 3.36).
    Where the free forces (or their yaw torque) exceed the reserves, the vehicle slips with
    A_z = -(f_f - f_st) / m_t (Eq. 3.38) and alpha_y = -(tau_f - tau_st) / I_yt (Eq. 3.37),
    the signs taken so that the slip is in the direction of the unheld load.
    """
    L = kin.level_frame
    y_l, z_l = L[..., :, 1], L[..., :, 2]
    T = f_t[..., None] * tangents(contact, kin)
    F = contact.force + T  # (B, 6, 3)
    roll = np.arctan2(L[..., 2, 1], L[..., 2, 2])
    g_share = total_mass * p.g * np.sin(roll) / 6.0
    c_share = total_mass * np.asarray(speed) ** 2 * np.asarray(curvature) / 6.0
    demand = -np.einsum("bwi,bi->bw", F, y_l) + (g_share + c_share)[..., None]
    # Yaw torque about the level frame's z axis through the centroid of the applied forces.
    rel_c = kin.wheel_centres - kin.position[:, None, :]
    rel_p = contact.point - kin.position[:, None, :]
    tau_app = (np.einsum("bwi,bi->bw", np.cross(rel_c, contact.force), z_l)
               + np.einsum("bwi,bi->bw", np.cross(rel_p, T), z_l)).sum(-1)
    x_i = np.einsum("bwi,bi->bw", rel_p, L[..., :, 0])
    tau_dem = (x_i * demand).sum(-1)
    q = -(tau_app + tau_dem) / np.maximum((x_i ** 2).sum(-1), 1e-12)  # Eq. 3.33
    demand = demand + q[..., None] * x_i  # Eq. 3.34
    cap = ctrl.lateral_friction_ratio * mu * contact.magnitude
    over = np.abs(demand) > cap
    free = np.where(over, np.sign(demand) * (np.abs(demand) - cap), 0.0)
    stick = np.where(over, 0.0, cap - np.abs(demand))
    F_f, F_st = free.sum(-1), stick.sum(-1)
    excess = np.where(np.abs(F_f) > F_st, np.sign(F_f) * (np.abs(F_f) - F_st), 0.0)
    t_f, t_st = (x_i * free).sum(-1), (np.abs(x_i) * stick).sum(-1)
    t_excess = np.where(np.abs(t_f) > t_st, np.sign(t_f) * (np.abs(t_f) - t_st), 0.0)
    return LateralSlip(demand, cap, free, stick, -excess / total_mass, -t_excess / yaw_inertia)


def linear_accelerations(kin: Kinematics, contact: TireContact, f_t: np.ndarray, total_mass: float, g: float):
    """Forward and vertical accelerations of the centroid (m/s^2, level-frame x and z).

    The thesis iterates Eq. 3.44 (bogie pivot forces), 3.54 (rocker pivot forces) and 3.57
    (A_x = -(f_xL + f_xR)/m_B, A_y = -(f_yL + f_yR)/m_B - g cos(theta_x)) with the links'
    accelerations equal to the body's (Eq. 4.37-4.38); its fixed point is m_t A = sum of the
    tire forces + m_t g, which is solved here directly. Returns (A_x, A_vert, net force (B, 3)).
    """
    T = f_t[..., None] * tangents(contact, kin)
    F = (contact.force + T).sum(-2) + np.array([0.0, 0.0, -total_mass * g])
    L = kin.level_frame
    return (np.einsum("bi,bi->b", F, L[..., :, 0]) / total_mass,
            np.einsum("bi,bi->b", F, L[..., :, 2]) / total_mass, F)


def vertical_stiffness(contact: TireContact, k_e, travel: float | None = None, k_rim: float = 0.0) -> np.ndarray:
    """How fast the tires' vertical force grows as the body sinks (N/m, (B,)): each contact's
    k_e, plus k_rim where its compression is past ``travel``, times cos^2 of its angle."""
    ke = np.asarray(k_e, float).reshape(-1, 1)
    out = np.zeros(contact.magnitude.shape[:-1])
    for comp, ang in ((contact.compression_back, contact.angle_back), (contact.compression_front, contact.angle_front)):
        k = np.where(comp > 0.0, ke, 0.0)
        if travel is not None and k_rim > 0.0:
            k = k + np.where(comp > travel, k_rim, 0.0)
        out = out + (k * np.cos(ang) ** 2).sum(-1)
    return out


def advance(cfg: Configuration, dt, speed, a_x, a_vert, curvature, turn_rate, pivot_x, a_lat, yaw_accel,
            k_vertical=None, total_mass: float | None = None):
    """Move the body with the joints locked over one step (Eq. 4.2-4.8 with Eq. 4.39).

    Uniform acceleration (assumption 31): the Ackerman pivot point (pivot_x, 0) of the level
    frame travels s = V dt + A_x dt^2 / 2 along its arc of curvature ``curvature`` (or the body
    turns in place at ``turn_rate``), so the body yaws by kappa s; lateral and yaw slip add
    A_z dt^2 / 2 and alpha_y dt^2 / 2, and the vertical motion is A_y dt^2 / 2: the initial
    vertical and lateral velocity terms are dropped as Eq. 4.39 says. A step that would
    reverse the forward motion ends at rest instead (no rebound, see the code). The arc is integrated
    exactly (the composition of homogeneous transforms in Eq. 4.7 to first order).
    Without the vertical velocity the vertical update is a fixed-point step on the body height,
    dz = (f_z - m_t g) dt^2 / (2 m_t), which overshoots the height where the tires carry the
    weight once their stiffness K exceeds 2 m_t / dt^2 (a rim bearing past its travel, 20 k_w:
    the vertical force then swung between 0.1 and 3 times the weight from step to step on flat
    ground). Given that stiffness ``k_vertical`` (N/m, from ``vertical_stiffness``) and ``total_mass``,
    the step is dz = (f_z - m_t g) / max(2 m_t / dt^2, K): unchanged below that stiffness, a
    Newton step on the vertical balance above it.
    Returns the advanced configuration, the new speed and the arc length.
    """
    dt = np.asarray(dt, float)
    s = speed * dt + 0.5 * a_x * dt * dt
    new_speed = speed + a_x * dt
    # No rebound: a step in which the forces would reverse the motion ends at rest (after
    # v^2 / 2|A| of travel). Tire-ground contacts have no damping in the thesis's model, and
    # with the forward velocity kept between steps (Eq. 4.2) a stiff contact such as a wall
    # would otherwise throw the rover back faster than it came, the energy growing each step
    # (the explicit update of a spring with omega dt ~ 0.5). From rest it moves either way.
    reverse = (speed != 0.0) & (np.sign(new_speed) != np.sign(speed))
    with np.errstate(divide="ignore", invalid="ignore"):
        s_stop = np.where(a_x != 0.0, -speed * speed / (2.0 * np.where(a_x != 0.0, a_x, 1.0)), 0.0)
    s = np.where(reverse, s_stop, s)
    new_speed = np.where(reverse, 0.0, new_speed)
    kappa = np.asarray(curvature, float)
    dpsi_path = np.where(np.asarray(turn_rate) != 0.0, turn_rate * dt, kappa * s)
    ks = kappa * s
    small = np.abs(ks) < 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        px_move = np.where(small, s, np.sin(ks) / np.where(small, 1.0, kappa))
        py_move = np.where(small, 0.5 * kappa * s * s, (1.0 - np.cos(ks)) / np.where(small, 1.0, kappa))
    in_place = np.asarray(turn_rate) != 0.0
    px_move = np.where(in_place, 0.0, px_move)
    py_move = np.where(in_place, 0.0, py_move)
    # Centroid = pivot point + rotated offset (the centroid sits at -pivot_x from the pivot).
    c, sn = np.cos(dpsi_path), np.sin(dpsi_path)
    off = -np.asarray(pivot_x, float)
    dx = px_move + off * c - off
    dy = py_move + off * sn
    dy = dy + 0.5 * a_lat * dt * dt
    dz = 0.5 * a_vert * dt * dt
    if k_vertical is not None:
        explicit = 2.0 * total_mass / (dt * dt)
        dz = dz * explicit / np.maximum(explicit, k_vertical)
    L = level_frame(cfg.yaw, cfg.roll)
    d_world = np.einsum("bij,bj->bi", L, np.stack([dx, dy, dz], -1))
    new = dataclasses.replace(cfg, x=cfg.x + d_world[:, 0], y=cfg.y + d_world[:, 1], z=cfg.z + d_world[:, 2],
                              yaw=cfg.yaw + dpsi_path + 0.5 * yaw_accel * dt * dt)
    return new, new_speed, s


# -- quasi-static adjustment of the joints and roll (Sec. 4.2-4.3) ----------------------------------

_ANGLES = ("roll", "pitch", "rocker", "bogie_left", "bogie_right")


@dataclass(frozen=True)
class Equilibrium:
    """Result of the quasi-static adjustment, batched (B,)."""

    config: Configuration
    kinematics: Kinematics
    contact: TireContact
    residual: np.ndarray  # (B, 5 or 6): roll, rocker L, rocker R, bogie L, bogie R moments (N m) [, vertical force (N)]
    converged: np.ndarray  # bool (B,): balanced, no rate bound holding
    at_stop: np.ndarray  # (B, 2) int: -1 at stop_min, +1 at stop_max, 0 free (left, right bogie)
    iterations: np.ndarray  # (B,)
    tractive: np.ndarray  # (B, 6) tractive forces used (re-limited by friction)
    rate_limited: np.ndarray  # bool (B,): balanced except for unknowns held at their ``max_change``
    # bound, pushed outwards: the balance lies farther than the joints may move in one step


def _with(cfg: Configuration, q: np.ndarray, names) -> Configuration:
    return dataclasses.replace(cfg, **{n: q[..., k] for k, n in enumerate(names)})


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (broadcasting), without np.cross's axis shuffling."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


# Which of the 16 applied loads enter which residual row: wheel forces 0-5 (at the wheel
# centres), tractive forces 6-11 (at the contact points), bogie weights 12-13, rocker weights
# 14-15 (left, right). Rows: roll, rocker L, rocker R, bogie L, bogie R.
_MASK = np.zeros((5, 16))
_MASK[0, :] = 1.0
for _s, _w in enumerate(((0, 1, 2), (3, 4, 5))):
    _MASK[1 + _s, list(_w) + [6 + w for w in _w] + [12 + _s, 14 + _s]] = 1.0
    _MASK[3 + _s, list(_w[:2]) + [6 + w for w in _w[:2]] + [12 + _s]] = 1.0


def _residuals(p: VehicleParams, mass: MassProperties, kin: Kinematics, force: np.ndarray, point: np.ndarray,
               tang: np.ndarray, f_t: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """Moments (N m) that must vanish, and the net vertical force (N): (B, 6).

    Rows: roll moment about the level x axis through the centroid (Eq. 4.29); left and right
    rocker subassembly moments about the rocker pivot axis, less the pivot damping (Eq. 3.56
    with M_L = 0, assumption 33); left and right bogie moments about the bogie pivot (Eq. 3.48
    with M_12 = 0); and the net vertical force sum f - m_t g (Eq. 3.57's A_y times m_t).
    The contact forces act through the wheel centres (they are radial); the tractive forces at
    the contact points, along the rim tangent; link weights at the link centroids. The moment
    of F at x about the axis a through o is (x - o) . (F x a).
    """
    L = kin.level_frame
    axis, fwd = L[..., :, 1], L[..., :, 0]
    T = f_t[..., None] * tang
    B = force.shape[0]
    wb, wr = mass.bogie.mass * p.g, mass.rocker.mass * p.g
    weights = np.zeros((B, 4, 3))
    weights[:, :2, 2] = -wb
    weights[:, 2:, 2] = -wr
    F = np.concatenate([force, T, weights], 1)  # (B, 16, 3)
    X = np.concatenate([kin.wheel_centres, point, kin.bogie_cgs, kin.rocker_cgs], 1)
    G_lat = _cross(F, axis[:, None, :])
    G_fwd = _cross(F, fwd[:, None, :])
    # Row origins: centroid, left/right rocker pivots, left/right bogie pivots.
    O = np.stack([kin.position, kin.rocker_pivots[:, 0], kin.rocker_pivots[:, 1],
                  kin.bogie_pivots[:, 0], kin.bogie_pivots[:, 1]], 1)  # (B, 5, 3)
    G = np.concatenate([G_fwd[:, None], np.broadcast_to(G_lat[:, None], (B, 4) + G_lat.shape[1:])], 1)  # (B,5,16,3)
    xg = np.einsum("bji,bkji->bkj", X, G)
    og = np.einsum("bki,bkji->bkj", O, G)
    out = np.empty((B, 6))
    out[:, :5] = np.einsum("kj,bkj->bk", _MASK, xg - og)
    out[:, 1:3] -= damping
    out[:, 5] = (force + T)[..., 2].sum(-1) - mass.total * p.g
    return out


def _frozen_forces(terrain: Terrain, kin: Kinematics, contact: TireContact, p: VehicleParams, k_e: np.ndarray):
    """Contact forces with each half's contact angle held (for the Jacobian; envelope theorem)."""
    lb, lf = contact.angle_back, contact.angle_front
    # A contact counts when it is within 5 mm of the ground, its force linear in the
    # penetration (negative while clear): the Jacobian then sees a hanging wheel's ground
    # coming, so a bogie or rocker with one wheel in the air is turned down onto it instead
    # of being balanced on its other wheel alone.
    active_b, active_f = contact.gap_back > -5e-3, contact.gap_front > -1e-6
    pts = rim_points(kin.wheel_centres, kin.wheel_heading, kin.wheel_up, p.r,
                     np.stack([lb, lf, contact.angle_valley], -1))
    ground, n_z = terrain.height_and_slope(pts[..., 0], pts[..., 1])
    pen = np.nan_to_num((ground - pts[..., 2]) * n_z)
    # The same split between the two contacts as the scan (contact.split_two_contacts).
    two_a, two_b = split_two_contacts(pen[..., 0], pen[..., 1], pen[..., 2])
    pb = np.where(active_b, np.where(active_f, two_a, pen[..., 0]), 0.0)
    pf = np.where(active_f, two_b, 0.0)
    ke = k_e[:, None]
    up, hd = kin.wheel_up, kin.wheel_heading
    nb = np.cos(lb)[..., None] * up - np.sin(lb)[..., None] * hd
    nf = np.cos(lf)[..., None] * up - np.sin(lf)[..., None] * hd
    fb, ff = tire_force(pb, ke, p.tire_travel, p.rim_k), tire_force(pf, ke, p.tire_travel, p.rim_k)
    return fb[..., None] * nb + ff[..., None] * nf


def _damping(d_p: float, cfg: Configuration, prev_rockers: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Rocker pivot damping torques d_p omega (N m, (B, 2)), omega from the previous step."""
    if d_p <= 0:
        return np.zeros((cfg.shape[0], 2))
    return d_p * (cfg.rocker_absolute() - prev_rockers) / dt[:, None]


def _unknowns_to_angles(u: np.ndarray) -> np.ndarray:
    """(roll, rocker_left, rocker_right, bogie_left, bogie_right[, z]) -> the Configuration's
    (roll, pitch, rocker, bogie_left, bogie_right[, z]): pitch is the mean of the two rockers'
    level-frame angles, the differential angle half their difference."""
    q = u.copy()
    q[..., 1] = 0.5 * (u[..., 1] + u[..., 2])
    q[..., 2] = 0.5 * (u[..., 1] - u[..., 2])
    return q


def _angles_to_unknowns(q: np.ndarray) -> np.ndarray:
    """The inverse of ``_unknowns_to_angles``."""
    u = q.copy()
    u[..., 1] = q[..., 1] + q[..., 2]
    u[..., 2] = q[..., 1] - q[..., 2]
    return u


def settle(p: VehicleParams, mass: MassProperties, terrain: Terrain, cfg: Configuration, k_e: np.ndarray,
           f_t: np.ndarray, mu: np.ndarray, f_r: np.ndarray, *, prev_rockers: np.ndarray | None = None,
           dt: np.ndarray | None = None, d_p: float = 0.0, with_height: bool = False,
           tol: float = 1e-6, max_iter: int = 8, rescues: int = 10, scan_step: float = np.radians(3.0),
           active: np.ndarray | None = None, trace: list | None = None,
           max_change: float | np.ndarray | None = None) -> Equilibrium:
    """Quasi-static adjustment: rockers, bogies and roll settle so that no moment acts on a
    passive hinge (except at a mechanical stop) and none about the roll axis (Sec. 4.2 with
    the Sec. 4.3 simplification, assumptions 33-34). With ``with_height`` the body height is
    also solved so that the vertical forces carry the weight (the rest state of Sec. 3.1).

    The thesis adjusts each joint in nested loops by half of a linearised step (Eq. 4.13-4.18,
    4.21-4.25, 4.31-4.33) to 0.1 / 0.01 N m. Here all five (six) unknowns are solved together by
    Newton's method on the moments, with the Jacobian of the contact forces taken with each
    contact's rim angle held (exact by the envelope theorem; difference quotients of the full
    scan where that fails to give descent, and kept between iterations while full steps
    succeed) and a backtracking line search. The unknowns are roll, the level-frame angles of
    the left and right rockers and the two bogie joint angles, each paired with the balance
    that turns it (a positive moment turns it positive; the net vertical force raises the
    body), so that every bound acts on one unknown and its own balance: an unknown at a bound
    stays there while its balance pushes it outwards (the bound then carries the moment) and
    is released when the balance reverses. The bounds are the bogies' mechanical stops (the
    stop carries M_12) and ``max_change`` (rad, per rover), how far each angle may move in
    this adjustment, so the links settle into the equilibrium next to where they were instead
    of jumping to a distant one (such as balancing on the rear wheels). The tractive forces are
    held during the adjustment and re-limited by friction with the new contact forces, as the
    thesis does.

    Solved means every free unknown's balance below ``tol`` N m (the vertical force within
    10 ``tol`` N) and every bound unknown pushed into its bound. ``converged`` is solved with
    no ``max_change`` bound holding; solved with one holding is ``rate_limited``: the balance
    lies farther than the joints may move in one step and is approached over the following
    steps. Rovers that Newton leaves unsolved after ``max_iter`` iterations get a sweep along
    each unknown's own axis to its bound or a root of its balance (``_axis_sweep``) and
    ``max_iter`` more iterations, up to ``rescues`` times (from the second time on also a sweep
    along an unstable mode, ``_mode_sweep``); in those iterations a full Newton
    step that does not lower the residual is replaced by a relaxation step
    (``_relaxation_step``), which follows a soft or unstable link the way its moment turns it
    instead of stalling at the smallest residual. Where the solve fails the best iterate
    (smallest largest balance) is returned with both False.
    """
    B = cfg.shape[0]
    names = _ANGLES + (("z",) if with_height else ())
    n = len(names)
    rows = [0, 1, 2, 3, 4] + ([5] if with_height else [])
    active = np.ones(B, bool) if active is None else np.asarray(active, bool)
    u = _angles_to_unknowns(np.stack([getattr(cfg, k) for k in names], -1).astype(float))
    if max_change is None:
        box = np.full((B, n), np.inf)
    else:
        box = np.broadcast_to(np.asarray(max_change, float)[..., None] if np.ndim(max_change) else
                              np.asarray(max_change, float), (B, n)).copy()
        if with_height:
            box[:, 5] = np.inf
    lower, upper = u - box, u + box
    # The bogie stops bound the bogie unknowns (3, 4) where they are the nearer bound.
    stop_lo = np.zeros((B, n), bool)
    stop_hi = np.zeros((B, n), bool)
    stop_lo[:, 3:5] = lower[:, 3:5] <= p.stop_min
    stop_hi[:, 3:5] = upper[:, 3:5] >= p.stop_max
    lower[:, 3:5] = np.maximum(lower[:, 3:5], p.stop_min)
    upper[:, 3:5] = np.minimum(upper[:, 3:5], p.stop_max)
    u = np.clip(u, lower, upper)
    dt_arr = np.ones(B) if dt is None else np.asarray(dt, float)
    prev = np.zeros((B, 2)) if prev_rockers is None else prev_rockers

    def evaluate(uv, sel=None):
        """Configuration, kinematics, contacts, tractive forces, tangents and residuals at
        the unknowns ``uv`` (for the rovers ``sel`` only, when given)."""
        base_cfg, ke, ft0, mu0, fr0, pv, dtv = cfg, k_e, f_t, mu, f_r, prev, dt_arr
        if sel is not None:
            base_cfg, ke, ft0, mu0, fr0, pv, dtv = (_take(a, sel) for a in (cfg, k_e, f_t, mu, f_r, prev, dt_arr))
        c = _with(base_cfg, _unknowns_to_angles(uv), names)
        kin = forward_kinematics(p, c, mass)
        con = tire_contact_forces(terrain, kin.wheel_centres, kin.wheel_heading, kin.wheel_up, p.r, ke[:, None],
                                  step=scan_step, travel=p.tire_travel, k_rim=p.rim_k)
        ft = np.clip(ft0, -(mu0 * con.magnitude + fr0), mu0 * con.magnitude - fr0)
        tang = tangents(con, kin)
        res = _residuals(p, mass, kin, con.force, con.point, tang, ft, _damping(d_p, c, pv, dtv))
        return c, kin, con, ft, tang, res[:, rows]

    def masked(res, uv, state, lo, hi):
        """The balances, with a bound unknown's replaced by its distance from the bound."""
        return np.where(state > 0, uv - hi, np.where(state < 0, uv - lo, res))

    def release(res, state):
        """Bound unknowns whose balance no longer pushes them outwards come free."""
        return np.where(((state > 0) & (res < 0)) | ((state < 0) & (res > 0)), 0, state)

    c, kin, con, ft, tang, res = evaluate(u)
    # Unknowns starting on a bound (a bogie left on its stop last step) hold there while
    # their balance pushes outwards.
    state = release(res, np.where(u >= upper, 1, np.where(u <= lower, -1, 0)))
    iters = np.zeros(B, int)
    # The vertical force row (N) is held to tol / 0.1 m: 0.1 N for the default 0.01 N m, half a
    # per cent of Rocky III's weight, as a 0.01 N m moment is about 3 % of a wheel's moment.
    scale = np.array([1.0] * 5 + [10.0])[rows]
    h = 1e-7
    needs_fd = np.zeros(B, bool)
    full_steps = np.zeros(B, bool)
    J_keep = np.zeros((B, n, n))
    eye = np.eye(n)
    going = active.copy()
    rescue = np.zeros(B, bool)
    shift = np.ones(B)  # the relaxation step's shift multiplier, per rover
    # The best iterate so far (smallest largest balance), returned where the solve fails: the
    # line search may accept a step that raises the residual, and a failed step must not
    # hand on a configuration worse than it started from.
    best_err, best_u, best_state = np.full(B, np.inf), u.copy(), state.copy()
    for it in range((1 + rescues) * max_iter):
        state = release(res, state)
        if it > 0 and it % max_iter == 0:
            # Newton heads for where its linearisation vanishes: a link whose moment keeps its
            # sign over its whole box (a bogie tipping on one wheel) draws it to the moment's
            # extremum instead, and at a kink (a wheel losing its last load) the line search
            # stalls. Rovers unsolved after max_iter iterations get one sweep along each
            # unknown's own axis (``_axis_sweep``) and max_iter more iterations, with
            # relaxation steps, up to ``rescues`` times; the others stop.
            r = masked(res, u, state, lower, upper)
            pend = np.flatnonzero(going & (np.abs(r / scale).max(-1) >= tol))
            going[:] = False
            if len(pend):
                u_p, state_p = _axis_sweep(evaluate, u[pend], state[pend], res[pend], lower[pend], upper[pend], pend)
                ev_p = None  # the evaluation at u_p, where it is already known
                if it // max_iter >= 2:
                    # From the second round on, also along an unstable mode (no single axis
                    # follows a linkage that tips as a whole).
                    ev_p = evaluate(u_p, pend)
                    u_m, state_m = _mode_sweep(evaluate, u_p, state_p, ev_p[5], lower[pend], upper[pend], pend,
                                               J_keep[pend])
                    mm = np.flatnonzero((u_m != u_p).any(-1) | (state_m != state_p).any(-1))
                    if len(mm):
                        ev_p = tuple(_put(a, mm, b) for a, b in zip(ev_p, evaluate(u_m[mm], pend[mm])))
                    u_p, state_p = u_m, state_m
                moved = (state_p != state[pend]).any(-1) | (u_p != u[pend]).any(-1)
                if moved.any():
                    mv = pend[moved]
                    u[mv], state[mv] = u_p[moved], state_p[moved]
                    ev_mv = (evaluate(u_p[moved], mv) if ev_p is None
                             else tuple(_take(a, np.flatnonzero(moved)) for a in ev_p))
                    c, kin, con, ft, tang, res = (_put(a, mv, b) for a, b in zip((c, kin, con, ft, tang, res), ev_mv))
                    state = release(res, state)
                    going[mv] = True
                    full_steps[mv] = needs_fd[mv] = False
            rescue[pend] = True
            going[pend] = True
        r = masked(res, u, state, lower, upper)
        err = np.abs(r / scale).max(-1)
        better = err < best_err
        best_err[better], best_u[better], best_state[better] = err[better], u[better], state[better]
        merit = np.sqrt(((r / scale) ** 2).sum(-1))  # line-search merit: the 2-norm
        solved = err < tol
        todo = going & ~solved
        if not todo.any():
            break
        iters += todo
        # Jacobian: the contact forces with each contact's rim angle frozen (envelope theorem),
        # kept from the last iteration (chord steps) while full Newton steps keep succeeding.
        # Where that fails to give descent (a contact on a terrain crease, where the frozen
        # point's terrain gradient is one-sided), the rover's Jacobian is taken by difference
        # quotients of the full scan instead.
        fresh = todo & ((it == 0) | needs_fd | ~full_steps)
        if fresh.any():
            idx = np.flatnonzero(fresh)
            cfg_s, kin_s, con_s = _take(cfg, idx), _take(kin, idx), _take(con, idx)
            u_s, ke_s, ft_s, tang_s, prev_s, dt_s = u[idx], k_e[idx], ft[idx], tang[idx], prev[idx], dt_arr[idx]
            damp0 = _damping(d_p, _take(c, idx), prev_s, dt_s)
            base_force = _frozen_forces(terrain, kin_s, con_s, p, ke_s)
            base_res = _residuals(p, mass, kin_s, base_force, kin_s.wheel_centres - p.r * con_s.normal, tang_s, ft_s,
                                  damp0)[:, rows]
            # Every unknown's perturbation of every rover in one batch of m n (rover-major).
            m = len(idx)
            rep = np.repeat(np.arange(m), n)
            lam = con_s.angle[rep][..., None]
            cj = _with(_take(cfg_s, rep), _unknowns_to_angles((u_s[:, None, :] + h * eye).reshape(m * n, n)), names)
            kj = forward_kinematics(p, cj, mass)
            fj = _frozen_forces(terrain, kj, _take(con_s, rep), p, ke_s[rep])
            nj = np.cos(lam) * kj.wheel_up - np.sin(lam) * kj.wheel_heading
            tj = np.cos(lam) * kj.wheel_heading + np.sin(lam) * kj.wheel_up
            rj = _residuals(p, mass, kj, fj, kj.wheel_centres - p.r * nj, tj, ft_s[rep],
                            _damping(d_p, cj, prev_s[rep], dt_s[rep]))[:, rows]
            J_keep[idx] = np.swapaxes((rj.reshape(m, n, n) - base_res[:, None, :]) / h, -1, -2)
            full = needs_fd[idx]
            if full.any():
                sel = idx[full]
                # One-sided towards the moment, the way the unknown will move: at a kink (a
                # wheel losing its last load) that is the slope that matters.
                h_fd = np.where(res[sel] < 0, -1e-6, 1e-6)  # (k, n): per rover and unknown
                u_fd = (u[sel][:, None, :] + h_fd[:, :, None] * eye).reshape(-1, n)
                r_fd = evaluate(u_fd, np.repeat(sel, n))[5].reshape(len(sel), n, n)
                J_keep[sel] = np.swapaxes((r_fd - res[sel][:, None, :]) / h_fd[:, :, None], -1, -2)
        # A bound unknown's row is its distance from the bound.
        J = np.where((state != 0)[:, :, None], eye, J_keep)
        lam_lm = 1e-12 * (1.0 + np.abs(J).max((-1, -2)))
        JT = np.swapaxes(J, -1, -2)
        step = -np.linalg.solve(JT @ J + lam_lm[:, None, None] * eye, (JT @ r[..., None]))[..., 0]
        step = np.where(todo[:, None], step, 0.0)
        # Keep steps physical: at most 0.2 rad and 2 cm per iteration.
        lim = np.array([0.2] * 5 + [0.02])[:n]

        def limited(st):
            return st * np.minimum(1.0, (lim / np.maximum(np.abs(st), 1e-300)).min(-1))[:, None]

        step = limited(step)
        # Rescued rovers whose full Newton step fails take a relaxation step instead (whole).
        relax = np.flatnonzero(todo & rescue)
        relax_step = np.zeros_like(step)
        if len(relax):
            relax_step[relax] = _relaxation_step(J_keep[relax] / scale[:, None], r[relax] / scale, state[relax] != 0,
                                                 10.0 * shift[relax])
            relax_step = limited(relax_step)
        forced = np.zeros(B, bool)
        state_old = state.copy()
        # Backtracking line search on the scaled residual.
        alpha = np.ones(B)
        accepted = ~todo
        new = (u, c, kin, con, ft, tang, res)
        for _ in range(8):
            if accepted.all():
                break
            # Only the rovers still searching are evaluated.
            pend = np.flatnonzero(~accepted)
            u_raw = u[pend] + alpha[pend, None] * step[pend]
            lo_p, hi_p = lower[pend], upper[pend]
            # Passing a bound engages it for this trial.
            state_try = np.where(u_raw > hi_p, 1, np.where(u_raw < lo_p, -1, state[pend]))
            u_try = np.clip(u_raw, lo_p, hi_p)
            ev = evaluate(u_try, pend)
            # A bound the trial engaged whose balance there pushes back inwards does not hold
            # it: its balance counts in the merit (else the search accepts a step that only
            # hides that balance, and the next iteration releases it and steps back: a cycle).
            state_try = np.where(state_try != state[pend], release(ev[5], state_try), state_try)
            r_try = masked(ev[5], u_try, state_try, lo_p, hi_p)
            e_try = np.sqrt(((r_try / scale) ** 2).sum(-1))
            good = (e_try < merit[pend]) | (alpha[pend] < 0.02) | forced[pend]
            gi = pend[good]
            # Newton that needs damping, or whose full step gains less than a fifth, is not
            # seeing the true slope: use difference quotients of the full scan for that rover
            # next time (Newton with the right slope gains far more than that near a root).
            needs_fd[gi] = (alpha[gi] < 1.0) | (e_try[good] > 0.8 * merit[gi])
            full_steps[gi] = (alpha[gi] >= 1.0) & (e_try[good] < 0.5 * merit[gi])
            new = tuple(_put(a_old, gi, _take(a_new, good)) for a_new, a_old in zip((u_try,) + ev, new))
            state[gi] = state_try[good]
            accepted[gi] = True
            # A relaxation step whose outcome the linearisation missed by more than half the
            # change it predicted (a kink crossed, a slope misjudged) makes the next one 4x
            # shorter; one it predicted lets the next grow back (a trust region on the shift).
            # Judging it by the residual instead would hold back a link falling away from an
            # unstable balance, whose residual grows as it should (1 -> 4 misses of 48 hard
            # problems).
            fg = gi[forced[gi]]
            if len(fg):
                fsel = forced[gi]
                du = u_try[good][fsel] - u[fg]
                pred = r[fg] + np.einsum("kij,kj->ki", J_keep[fg], du)
                both = (state_old[fg] == 0) & (state[fg] == 0)
                miss = np.where(both, np.abs(r_try[good][fsel] - pred) / scale, 0.0).max(-1)
                change = np.where(both, np.abs(pred - r[fg]) / scale, 0.0).max(-1)
                shift[fg] = np.where(miss > 0.5 * change + tol, 4.0 * shift[fg], np.maximum(1.0, 0.5 * shift[fg]))
            sw = pend[~good & rescue[pend]]
            step[sw], forced[sw] = relax_step[sw], True
            alpha = np.where(accepted | forced, alpha, 0.5 * alpha)
        u, c, kin, con, ft, tang, res = new
        if trace is not None:
            trace.append((it, err.copy(), alpha.copy(), r.copy()))
    state = release(res, state)
    err = np.abs(masked(res, u, state, lower, upper) / scale).max(-1)
    back = np.flatnonzero(active & (err >= tol) & (best_err < err))
    if len(back):
        u[back], state[back] = best_u[back], best_state[back]
        c, kin, con, ft, tang, res = (_put(a, back, b) for a, b in zip((c, kin, con, ft, tang, res),
                                                                        evaluate(u[back], back)))
        state = release(res, state)
    solved = np.abs(masked(res, u, state, lower, upper) / scale).max(-1) < tol
    at_stop_bound = ((state > 0) & stop_hi) | ((state < 0) & stop_lo)
    rate_bound = (state != 0) & ~at_stop_bound
    limited = solved & rate_bound.any(-1)
    converged = solved & ~limited
    # A bogie at a stop: held there, or left exactly on it (released there because the balance
    # came out at the stop's angle).
    b_joint = u[:, 3:5]
    on = np.where(b_joint >= p.stop_max - 1e-12, 1, np.where(b_joint <= p.stop_min + 1e-12, -1, 0))
    at_stop = np.where(at_stop_bound[:, 3:5], state[:, 3:5], on)
    return Equilibrium(c, kin, con, res, converged, at_stop, iters, ft, limited)


def _relaxation_step(J: np.ndarray, r: np.ndarray, bound: np.ndarray, gain: float | np.ndarray = 10.0) -> np.ndarray:
    """A shifted Newton step ``(sigma I - J) du = r`` (pseudo-transient continuation) for the
    free unknowns, zero for the ``bound`` ones. Where the mechanism is soft or unstable (a
    link about to tip: the Jacobian of its balances has an eigenvalue near or above zero)
    Newton's step is huge and least squares stalls at the smallest residual instead of a root;
    this step follows the links the way their moments turn them (a positive moment turns an
    unknown positive), by about r / sigma along a soft mode, onto the box if the root lies
    beyond it, and is Newton's step where the mechanism is stiff. The shift is the symmetric
    part's largest eigenvalue (if positive) plus ``gain`` times the largest balance (1/rad), so
    it vanishes as the balances do. ``J`` (m, n, n), ``r`` (m, n), ``bound`` (m, n) bool."""
    free = ~bound
    Jf, top, _ = _free_jacobian(J, free)
    rf = np.where(free, r, 0.0)
    sigma = np.maximum(top, 0.0) + np.asarray(gain) * np.abs(rf).max(-1) + 1e-9
    eye = np.eye(J.shape[-1])
    return np.where(free, np.linalg.solve(sigma[:, None, None] * eye - Jf, rf[..., None])[..., 0], 0.0)


def _free_jacobian(J: np.ndarray, free: np.ndarray):
    """The balances' Jacobian (m, n, n) with the bound unknowns (``free`` False) decoupled (-1
    on their diagonal, so that they stay put), and the largest eigenvalue (m,) of its
    symmetric part with its eigenvector (m, n; zero on the bound unknowns): positive where the
    free linkage has an unstable mode."""
    eye = np.eye(J.shape[-1])
    Jf = np.where(free[:, :, None] & free[:, None, :], J, -eye)
    w, V = np.linalg.eigh(0.5 * (Jf + np.swapaxes(Jf, -1, -2)))
    return Jf, w[:, -1], np.where(free, V[:, :, -1], 0.0)


def _axis_sweep(evaluate, u, state, res, lower, upper, rovers, bisections: int = 8, min_travel: float = 1e-3):
    """One nonlinear Gauss-Seidel sweep over the free unknowns of ``rovers``: each in turn moves
    along its own axis, the way its balance pushes it, onto its bound when the balance still
    pushes outwards there (the bound then holds it), else to a root of its balance between
    (``bisections`` halvings of that interval), the unknowns before it already moved.
    ``evaluate(u, rovers)[5]`` gives the balances at u; ``res`` are those at ``u``. Returns
    the new (unknowns, bound states).

    Where Newton stalls - a link whose moment keeps its sign over its whole box (a bogie
    tipping on one wheel), a kink where a wheel loses its last load - each balance along its
    own axis still has a sign change or none, which bisection finds whatever the kinks."""
    u_new, state_new, res_cur = u.copy(), state.copy(), res.copy()
    n = u.shape[1]
    for j in range(n):
        push = np.sign(res_cur[:, j])
        bound = np.where(push > 0, upper[:, j], lower[:, j])
        cand = np.flatnonzero((state_new[:, j] == 0) & (push != 0) & np.isfinite(bound)
                              & (np.abs(bound - u_new[:, j]) > min_travel))
        if not len(cand):
            continue

        def balance(k, x):
            uv = u_new[k].copy()
            uv[:, j] = x
            return evaluate(uv, rovers[k])[5][:, j]

        before = u_new[:, j].copy()

        outward = np.sign(balance(cand, bound[cand])) == push[cand]
        hold = cand[outward]
        u_new[hold, j], state_new[hold, j] = bound[hold], push[hold]
        k = cand[~outward]
        if len(k):
            a, b = u_new[k, j], bound[k]  # the balance pushes at a and has reversed at b
            for _ in range(bisections):
                m = 0.5 * (a + b)
                same = np.sign(balance(k, m)) == push[k]
                a, b = np.where(same, m, a), np.where(same, b, m)
            u_new[k, j] = 0.5 * (a + b)
        moved = np.flatnonzero(u_new[:, j] != before)  # the later unknowns see these balances
        if j + 1 < n and len(moved):
            res_cur[moved] = evaluate(u_new[moved], rovers[moved])[5]
    return u_new, state_new


def _mode_sweep(evaluate, u, state, res, lower, upper, rovers, J, bisections: int = 8, min_travel: float = 1e-3):
    """Along the unstable mode (the eigenvector of the largest eigenvalue of the symmetric part
    of the free unknowns' Jacobian ``J``, if positive) of each of ``rovers``: moved the way the
    moment along it pushes, onto the first bound on that line if the push still holds there
    (that bound engaged), else bisected (``bisections`` halvings) to where it vanishes.
    Returns the new (unknowns, bound states); rovers without an unstable mode are unchanged.

    A linkage with an unstable mode (rear wheels wedged against the two walls of terrain_V's
    slot; eigenvalues 0.9-1.6 N m/rad) tips as a whole: the sweep along each unknown's own axis
    cannot follow it, and the relaxation steps' trust region stops them where the linearised
    mode bends."""
    m = u.shape[0]
    free = state == 0
    _, top, v = _free_jacobian(J, free)
    g = (np.where(free, res, 0.0) * v).sum(-1)
    d = np.sign(g)[:, None] * v
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(d > 1e-12, (upper - u) / d, np.where(d < -1e-12, (lower - u) / d, np.inf))
    first = reach.argmin(-1)
    t_max = reach[np.arange(m), first]
    cand = np.flatnonzero((top > 0) & (g != 0) & np.isfinite(t_max) & (t_max > min_travel))
    u_new, state_new = u.copy(), state.copy()
    if not len(cand):
        return u_new, state_new

    def push(k, t):
        return (evaluate(u[k] + t[:, None] * d[k], rovers[k])[5] * d[k]).sum(-1)

    outward = push(cand, t_max[cand]) > 0
    hold = cand[outward]
    u_new[hold] = np.clip(u[hold] + t_max[hold, None] * d[hold], lower[hold], upper[hold])
    state_new[hold, first[hold]] = np.sign(d[hold, first[hold]]).astype(state.dtype)
    k = cand[~outward]
    if len(k):
        a, b = np.zeros(len(k)), t_max[k]
        for _ in range(bisections):
            mid = 0.5 * (a + b)
            same = push(k, mid) > 0
            a, b = np.where(same, mid, a), np.where(same, b, mid)
        u_new[k] = u[k] + (0.5 * (a + b))[:, None] * d[k]
    return u_new, state_new


def _take(obj, idx):
    """The rovers ``idx`` of a batched array or dataclass of arrays."""
    if obj is None:
        return None
    if isinstance(obj, np.ndarray):
        return obj[idx]
    if dataclasses.is_dataclass(obj):
        return type(obj)(**{f.name: _take(getattr(obj, f.name), idx) for f in dataclasses.fields(obj)})
    return obj


def _put(full, idx, part):
    """A copy of the batched ``full`` with the rovers ``idx`` replaced by ``part``."""
    if full is None:
        return None
    if isinstance(full, np.ndarray):
        out = full.copy()
        out[idx] = part
        return out
    if dataclasses.is_dataclass(full):
        return type(full)(**{f.name: _put(getattr(full, f.name), idx, getattr(part, f.name))
                             for f in dataclasses.fields(full)})
    return full


def _merge(mask: np.ndarray, new, old):
    """Per-rover choice between two batched dataclasses of arrays."""
    if isinstance(new, np.ndarray):
        return np.where(mask.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)
    kw = {}
    for f in dataclasses.fields(new):
        a, b = getattr(new, f.name), getattr(old, f.name)
        kw[f.name] = _merge(mask, a, b) if isinstance(a, np.ndarray) or dataclasses.is_dataclass(a) else a
    return type(new)(**kw)


def initial_stiffness(p: VehicleParams, static_normal_forces: np.ndarray, terrain: Terrain) -> np.ndarray:
    """The one effective tire-ground stiffness held for the run (assumption 35), N/m, (B,).

    The average of the six tires' effective stiffnesses (Eq. 3.23-3.24) at their initial static
    contact forces, computed as if all six were on sand (Sec. 4.3); the terrain's sand
    parameters are used, or Bekker's set 12 sand when the terrain has no deformable soil.
    """
    sand = next((s for s in terrain.soils if s.bekker is not None), SAND)
    k = effective_stiffness(np.maximum(static_normal_forces, 1e-6), p.r, p.w_t, p.k_w, sand.bekker)
    return k.mean(-1)
