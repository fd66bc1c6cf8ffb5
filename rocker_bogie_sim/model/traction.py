"""Traction control and tire forces (thesis Sec. 3.1: Eq. 3.11-3.22, Fig. 3.8), the time step
(Fig. 5.1).

Kernels per rover: ``time_step_of``, ``traction_control_of`` (the controller's dynamic
tractive force), ``traction_into`` (the tractive force of each wheel by the vehicle's traction
law: the thesis's C_p split with its braking rules, ``thesis_split_into``, or the allocation
that minimises the largest ratio of tractive to normal force, ``optimal_split_into``; both
held within friction and the motors' torque), ``motor_power_into``. ``TRACTION_T`` is one
rover's result. ``time_step`` and ``traction_control`` are their batched Python view.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .contact import bekker
from .jit import kernel
from .params import DRIVE_FREE, DRIVE_LOCKED, DRIVE_TORQUE_LIMIT, ControllerParams
from .records import TRACTION_OPTIMAL
from .surface import soil_index_at

__all__ = [
    "clear_traction",
    "TRACTION_T",
    "time_step",
    "traction_control",
    "time_step_of",
    "traction_control_of",
    "traction_into",
    "motor_power_into",
    "tangent_of",
    "thesis_split_into",
    "optimal_split_into",
    "wheel_bounds_into",
    "LIMIT_FRICTION",
    "LIMIT_MOTOR",
    "TRACTION_LIMITS",
    "split_into",
    "allocate",
]

#: One rover's tire forces and motor figures (arrays over the wheels): tractive f_t (N, along the
#: rolling direction), Bekker resistance f_r (N) and sinkage y_s (m), friction mu, torque
#: Gamma = (f_t + f_r) r (N m), spin omega (rad/s), power (W, >= 0), braking (f_t + f_r < 0);
#: the static and dynamic totals f_s, f_d (N).
TRACTION_T = np.dtype(
    [
        ("tractive", "f8", (6,)),
        ("resistance", "f8", (6,)),
        ("sinkage", "f8", (6,)),
        ("mu", "f8", (6,)),
        ("torque", "f8", (6,)),
        ("spin", "f8", (6,)),
        ("power", "f8", (6,)),
        ("braking", "i8", (6,)),
        ("static_total", "f8"),
        ("dynamic_total", "f8"),
        # the optimal law: the common ratio of tractive to normal force (-), the forward force asked
        # for and the one given (N), and what bound it where it fell short (LIMIT_FRICTION | LIMIT_MOTOR)
        ("ratio", "f8"),
        ("force_asked", "f8"),
        ("force_given", "f8"),
        ("limit", "i8"),
    ]
)


@kernel
def clear_traction(tr):
    """A ``TRACTION_T`` record back to zeros, as at a reset (every field; test_determinism
    checks that a reset leaves nothing of the run before)."""
    for w in range(6):
        tr.tractive[w] = tr.resistance[w] = tr.sinkage[w] = tr.mu[w] = 0.0
        tr.torque[w] = tr.spin[w] = tr.power[w] = 0.0
        tr.braking[w] = 0
    tr.static_total = tr.dynamic_total = tr.ratio = tr.force_asked = tr.force_given = 0.0
    tr.limit = 0


#: What held a rover's tractive forces below what its controller asked (``TRACTION_T.limit``).
LIMIT_FRICTION, LIMIT_MOTOR = 1, 2
#: Their names, by the value of ``TRACTION_T.limit``.
TRACTION_LIMITS = ("none", "friction", "motor", "friction and motor")

# The C_p split (Eq. 3.14-3.15) and the braking rule (the front wheels never brake, the four
# others share the braking force equally), as the wheel order FL, ML, RL, FR, MR, RR.
_REAR = (2, 5)
_FRONT = (0, 3)


@kernel
def time_step_of(m, speed):
    """Time step (s) for a forward speed (m/s) (Fig. 5.1 was lost): dt stays at its set value up
    to ``dt_knee_speed`` (0.07 m/s) and then shrinks linearly with speed, reaching
    ``dt_min_fraction`` (10 %) of it at twice the knee speed and staying there:
    dt = dt0 max(f_min, 1 - (1 - f_min)(|v| - v_k) / v_k) for |v| > v_k."""
    v = abs(speed)
    vk, fmin = m.dt_knee_speed, m.dt_min_fraction
    frac = 1.0 if v <= vk else max(fmin, 1.0 - (1.0 - fmin) * (v - vk) / vk)
    return m.dt * frac


@kernel
def traction_control_of(m, previous, speed, elapsed, dt, lo, hi):
    """Total dynamic tractive force f_d (N) of the traction controller (Eq. 3.12, Fig. 3.8).

    For the first ``startup_time`` (1 s) f_d = m_t a_0 with a_0 = 0.05 m/s^2 (Eq. 3.12). After
    that (Fig. 3.8 was lost; the text's description) f_d is zero while the forward speed is
    inside the goal band [lo, hi]; below it f_d grows exponentially in time with rate C_a
    (1/s), above it it falls exponentially, to braking, with rate C_d:

        v < lo:  f_d <- max(f_d, F_0 min(1, (lo - v) / lo)) exp(C_a dt)
        v > hi:  f_d <- min(f_d, -F_0 min(1, (v - hi) / lo)) exp(C_d dt)

    with F_0 = m_t a_0, bounded by 2 m_t g (the tires' friction limits it sooner). The seed
    makes the response proportional to the speed error at first; the growth makes it
    persistent, so a rover held back (a step edge, a bump, deep sand) pushes harder until it
    moves, and a large C_a overshoots into braking, as the thesis describes. A band of zero
    speed (lo = hi = 0) means "stop": only the braking branch acts. ``previous`` is the last
    step's f_d (zero at rest).
    """
    f0 = m.m_t * m.startup_accel
    scale = max(lo, 0.01)
    if speed < lo:
        f = max(previous, f0 * min(max((lo - speed) / scale, 0.0), 1.0)) * np.exp(m.C_a * dt)
    elif speed > hi:
        f = min(previous, -f0 * min(max((speed - hi) / scale, 0.0), 1.0)) * np.exp(m.C_d * dt)
    else:
        f = 0.0
    cap = 2.0 * m.m_t * 9.81
    f = min(max(f, -cap), cap)
    if elapsed < m.startup_time and lo > 0.0 and speed < hi:
        return f0
    return f


@kernel
def tangent_of(kin, con, w):
    """Rolling direction of tire ``w`` at its contact: cos(l) h + sin(l) u, as (x, y, z)."""
    cl, sl = np.cos(con.angle[w]), np.sin(con.angle[w])
    return (
        cl * kin.heading[w, 0] + sl * kin.up[w, 0],
        cl * kin.heading[w, 1] + sl * kin.up[w, 1],
        cl * kin.heading[w, 2] + sl * kin.up[w, 2],
    )


@kernel
def soil_terms_into(ter, m, con, tr):
    """Friction mu, Bekker sinkage y_s (m) and resistance f_r (N) under each tire, from the soil
    class of the node nearest its contact (none off the map), or the soil a ``<wheel>.soil``
    fault forces under it (``m.wheel_soil``)."""
    for w in range(6):
        k = soil_index_at(ter, con.point[w, 0], con.point[w, 1])
        tr.mu[w], tr.sinkage[w], tr.resistance[w] = 0.0, 0.0, 0.0
        if k < 0:
            continue
        if not np.isnan(m.wheel_soil[w, 0]):
            tr.mu[w] = m.wheel_soil[w, 0]
            if not np.isnan(m.wheel_soil[w, 1]):
                tr.sinkage[w], tr.resistance[w] = bekker(
                    con.magnitude[w], m.r, m.w_t, m.wheel_soil[w, 1], m.wheel_soil[w, 2], m.wheel_soil[w, 3]
                )
            continue
        tr.mu[w] = ter.soils[k, 0]
        if not np.isnan(ter.soils[k, 1]):
            tr.sinkage[w], tr.resistance[w] = bekker(
                con.magnitude[w], m.r, m.w_t, ter.soils[k, 1], ter.soils[k, 2], ter.soils[k, 3]
            )


@kernel
def _hold_within_friction(f, lower, upper, share):
    """Clip each wheel's tractive force (6,) to its friction limits (Eq. 3.16, 3.20-3.21), in
    place, and hand what a saturated wheel cannot transmit to the wheels that still can, in
    proportion to their shares (four rounds): "those that are in contact have to brake harder"
    (Sec. 3.1). The rover's total is kept whenever the tires together can hold it."""
    want = 0.0
    for w in range(6):
        want += f[w]
    for w in range(6):
        f[w] = min(max(f[w], lower[w]), upper[w])
    add = np.empty(6)
    for _ in range(4):
        short = want
        for w in range(6):
            short -= f[w]
        wsum = 0.0
        for w in range(6):
            room = upper[w] - f[w] if short > 0.0 else f[w] - lower[w]
            add[w] = share[w] if room > 1e-12 else 0.0
            wsum += add[w]
        for w in range(6):
            a = short * add[w] / wsum if wsum > 0.0 else 0.0
            f[w] = min(max(f[w] + a, lower[w]), upper[w])


@kernel
def wheel_bounds_into(m, con, tr, rolling_speeds, lower, upper, motor_lo, motor_hi):
    """Each wheel's tractive force bounds (N): friction, -(mu f_c + f_r) .. mu f_c - f_r
    (Eq. 3.16, 3.20-3.21: the motor must also overcome the resistance), and the drive motor,
    -(Gamma_s / r + f_r) .. Gamma(omega) / r - f_r with Gamma(omega) = Gamma_s (1 - omega /
    omega_0) (a DC motor through its gears; Gamma_s the stall torque, omega_0 the no-load
    speed) at the spin omega = v / r of the wheel rolling at its speed along the ground
    (``rolling_speeds``, m/s, Eq. 2.11). Not the spin of Eq. 2.20, v / (r cos(lambda)): that
    grows without bound as a wheel meets a wall, where the wheel climbs no faster than the
    rover drives; nor the wheel centre's speed over the last step, which the quasi-static
    joint adjustment makes jump when a wheel's contact moves from an edge to the face below
    it. ``lower``/``upper`` the tighter of the two, ``motor_lo``/``motor_hi`` the motor's
    alone.

    Drive faults (``params.DRIVE_FAULTS``, ``m.drive_fault``): a ``free`` wheel transmits no
    torque, only the soil's resistance -f_r; a ``locked`` wheel is dragged, kinetic friction
    mu f_c (+ f_r) against its motion, and at rest holds up to that without pushing; a
    ``torque_limit`` wheel's motor gives at most ``m.fault_torque`` (N m)."""
    for w in range(6):
        fc, mu, fr = con.magnitude[w], tr.mu[w], tr.resistance[w]
        fault = m.drive_fault[w]
        if fault == DRIVE_FREE:  # no torque: the soil's resistance alone
            lower[w] = upper[w] = motor_lo[w] = motor_hi[w] = -fr
            continue
        if fault == DRIVE_LOCKED:  # dragged: kinetic friction against the motion; at rest it only holds
            if rolling_speeds[w] > 1e-9:
                lower[w] = upper[w] = -(mu * fc + fr)
            elif rolling_speeds[w] < -1e-9:
                lower[w] = upper[w] = mu * fc - fr
            else:
                lower[w], upper[w] = -(mu * fc + fr), 0.0
            motor_lo[w], motor_hi[w] = lower[w], upper[w]
            continue
        stall = m.motor_torque if fault != DRIVE_TORQUE_LIMIT else min(m.motor_torque, m.fault_torque[w])
        spin = abs(rolling_speeds[w]) / m.r
        drive = stall * max(0.0, 1.0 - spin / m.motor_speed)
        motor_hi[w] = drive / m.r - fr
        motor_lo[w] = -stall / m.r - fr
        lower[w] = max(-(mu * fc + fr), motor_lo[w])
        upper[w] = max(min(mu * fc - fr, motor_hi[w]), lower[w])


@kernel
def thesis_split_into(m, kin, con, f_d, tr, lower, upper):
    """Tractive forces by the thesis's law (Sec. 3.1) into ``tr.tractive``.

    f_t = f_s + f_d (Eq. 3.13), split by C_p: C_p/2 to each rear wheel, (1 - C_p)/4 to each
    other wheel (Eq. 3.14-3.15); the front wheels never brake (braking them lifts the middle
    wheels), so a braking total is shared equally by the four other wheels. The static part
    f_s cancels the forward component of the contact forces (Eq. 3.11: "a horizontal magnitude
    which cancels the horizontal component of the contact force"). Eq. 3.11 sums
    f_c tan(lambda) over the wheels, which cancels exactly only when every wheel sees the same
    slope; once split by C_p a single wheel on a step edge then over-brakes the rover, and one
    against a wall (lambda near 90 degrees) asks for an unbounded force. Here each wheel's
    static force is proportional to its C_p share and to how horizontally its tire can push
    (t_i . x, its rolling direction's forward part), scaled so that the static forces cancel
    the contact forces' forward component exactly; with equal contact angles this is Eq. 3.11
    split by Eq. 3.14-3.15. Each wheel is then held within its bounds (``lower``, ``upper``:
    friction and motor), what a saturated wheel cannot transmit going to the others
    (``_hold_within_friction``).
    """
    L = kin.level
    drive = np.empty(6)
    brake = np.empty(6)
    tx = np.empty(6)
    push = 0.0
    for w in range(6):
        drive[w] = (1.0 - m.C_p) / 4.0
        brake[w] = 0.25
        push += con.force[w, 0] * L[0, 0] + con.force[w, 1] * L[1, 0] + con.force[w, 2] * L[2, 0]
        t0, t1, t2 = tangent_of(kin, con, w)
        tx[w] = t0 * L[0, 0] + t1 * L[1, 0] + t2 * L[2, 0]
    for w in _REAR:
        drive[w] = m.C_p / 2.0
    for w in _FRONT:
        brake[w] = 0.0
    fs_drive = np.empty(6)
    fs_brake = np.empty(6)
    for share, out in ((drive, fs_drive), (brake, fs_brake)):
        den = 0.0
        for w in range(6):
            den += share[w] * max(tx[w], 0.0) * tx[w]
        for w in range(6):
            out[w] = -push * share[w] * max(tx[w], 0.0) / den if den > 1e-9 else 0.0
    total_drive = 0.0
    for w in range(6):
        total_drive += fs_drive[w]
    use_drive = total_drive + f_d >= 0.0
    split = drive if use_drive else brake
    f_s = 0.0
    for w in range(6):
        fs = fs_drive[w] if use_drive else fs_brake[w]
        f_s += fs
        tr.tractive[w] = fs + f_d * split[w]
        if w == 0 or w == 3:  # the front wheels do not brake
            lower[w] = max(lower[w], 0.0)
            upper[w] = max(upper[w], lower[w])
    _hold_within_friction(tr.tractive, lower, upper, split)
    tr.static_total = f_s


@kernel
def _push_at(ratio, sign, con, lower, upper, c):
    """The forward force (N) the tractive forces give at the common ``ratio`` (each wheel at
    ``sign`` ratio f_c along its rolling direction, held within its bounds)."""
    s = 0.0
    for w in range(6):
        s += min(max(sign * ratio * con.magnitude[w], lower[w]), upper[w]) * c[w]
    return s


@kernel
def optimal_split_into(m, kin, con, f_d, tr, lower, upper, motor_lo, motor_hi):
    """Tractive forces by the allocation that minimises the largest ratio of tractive to normal
    force (Iagnemma and Dubowsky's optimal rough-terrain traction control) into
    ``tr.tractive``.

    The rover's forward force (level x) is the contact forces' forward parts plus the tractive
    forces', sum_i (f_c,i n_i + f_t,i t_i) . x; the controller asks for f_d (Eq. 3.12 /
    Fig. 3.8), so the tractive forces must give R = f_d - sum_i f_c,i n_i . x, every wheel
    within its friction and motor bounds. Among the forces that do, the largest ratio
    |f_t,i| / f_c,i is smallest when every wheel in contact pushes along its rolling direction
    t_i at one common ratio rho (a wheel on a wall, whose t_i has no forward part, then climbs it
    with rho f_c as the others press it on), a wheel that reaches a bound staying there:
    rho solves sum_i clip(rho f_c,i, lo_i, hi_i) (t_i . x) = R (bisection), with the sign of R
    (pushing, or braking with every wheel). The normal forces are those of the last settle,
    which keeps each link's moments in balance (the quasi-static adjustment, Sec. 4.2); the
    thesis's rigid formulation would solve them with the tractive forces. Where no ratio gives
    R (every wheel at a bound), the rover gets the most its tires can give and
    ``tr.limit`` says what bound it: LIMIT_FRICTION, LIMIT_MOTOR or both.
    """
    L = kin.level
    c = np.empty(6)
    push = 0.0
    for w in range(6):
        push += con.force[w, 0] * L[0, 0] + con.force[w, 1] * L[1, 0] + con.force[w, 2] * L[2, 0]
        t0, t1, t2 = tangent_of(kin, con, w)
        c[w] = t0 * L[0, 0] + t1 * L[1, 0] + t2 * L[2, 0]
    want = f_d - push
    sign = 1.0 if want >= 0.0 else -1.0
    top = 0.0  # the ratio beyond which every wheel in contact is at a bound
    for w in range(6):
        fc = con.magnitude[w]
        if fc > 0.0:
            top = max(top, max(upper[w], -lower[w]) / fc)
    hi = top
    if sign * (_push_at(hi, sign, con, lower, upper, c) - want) >= 0.0:
        lo = 0.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if sign * (_push_at(mid, sign, con, lower, upper, c) - want) >= 0.0:
                hi = mid
            else:
                lo = mid
        tr.limit = 0
    else:
        limit = 0
        for w in range(6):
            if con.magnitude[w] > 0.0:
                t_w = sign * hi * con.magnitude[w]
                if t_w >= upper[w]:
                    limit |= LIMIT_MOTOR if upper[w] >= motor_hi[w] - 1e-12 else LIMIT_FRICTION
                elif t_w <= lower[w]:
                    limit |= LIMIT_MOTOR if lower[w] <= motor_lo[w] + 1e-12 else LIMIT_FRICTION
        tr.limit = limit
    given = 0.0
    for w in range(6):
        tr.tractive[w] = min(max(sign * hi * con.magnitude[w], lower[w]), upper[w])
        given += tr.tractive[w] * c[w]
    tr.ratio = hi
    tr.force_given = given + push
    tr.static_total = -push


@kernel
def forward_force_of(kin, con, tractive):
    """The rover's forward force (N, level x) from its contact and tractive forces."""
    L = kin.level
    f = 0.0
    for w in range(6):
        t0, t1, t2 = tangent_of(kin, con, w)
        f += (
            (con.force[w, 0] + tractive[w] * t0) * L[0, 0]
            + (con.force[w, 1] + tractive[w] * t1) * L[1, 0]
            + (con.force[w, 2] + tractive[w] * t2) * L[2, 0]
        )
    return f


@kernel
def split_into(m, kin, con, f_d, rolling_speeds, tr):
    """Each wheel's tractive force by the vehicle's traction law (``thesis_split_into`` or
    ``optimal_split_into``) within its bounds (``wheel_bounds_into``), what bound it
    (``tr.limit``), and the motor torque Gamma = (f_t + f_r) r (Eq. 3.18); friction and
    resistance already in ``tr`` (``soil_terms_into``)."""
    lower, upper, motor_lo, motor_hi = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    wheel_bounds_into(m, con, tr, rolling_speeds, lower, upper, motor_lo, motor_hi)
    tr.limit, tr.ratio, tr.force_asked = 0, np.nan, f_d
    if m.traction_law == TRACTION_OPTIMAL:
        optimal_split_into(m, kin, con, f_d, tr, lower, upper, motor_lo, motor_hi)
    else:
        thesis_split_into(m, kin, con, f_d, tr, lower, upper)
        tr.force_given = forward_force_of(kin, con, tr.tractive)
        if abs(tr.force_given - f_d) > 1e-9 * (1.0 + abs(f_d)):
            for w in range(6):
                if tr.tractive[w] >= upper[w] - 1e-12 or tr.tractive[w] <= lower[w] + 1e-12:
                    at_motor = tr.tractive[w] >= motor_hi[w] - 1e-12 or tr.tractive[w] <= motor_lo[w] + 1e-12
                    tr.limit |= LIMIT_MOTOR if at_motor else LIMIT_FRICTION
    for w in range(6):
        tr.torque[w] = (tr.tractive[w] + tr.resistance[w]) * m.r
        tr.braking[w] = 1 if tr.tractive[w] + tr.resistance[w] < 0.0 else 0
        if m.drive_fault[w] == DRIVE_FREE or m.drive_fault[w] == DRIVE_LOCKED:
            tr.torque[w], tr.braking[w] = 0.0, 0  # its motor gives nothing, spends nothing
    tr.dynamic_total = f_d


@kernel
def traction_into(ter, m, kin, con, f_d, rolling_speeds, tr):
    """Tractive forces, resistance and torque of each wheel (Sec. 3.1) into the ``TRACTION_T``
    record ``tr`` (spin and power: ``motor_power_into``): the soil under each tire
    (``soil_terms_into``), then the traction law (``split_into``). ``rolling_speeds``: the
    wheels' speeds along the ground (m/s) for their motors' torque."""
    soil_terms_into(ter, m, con, tr)
    split_into(m, kin, con, f_d, rolling_speeds, tr)


@kernel
def _allocate(m, kin, con, f_d, rolling_speeds, tr):
    split_into(m, kin[0], con[0], f_d, rolling_speeds, tr[0])


@kernel
def motor_power_into(m, con, wheel_speeds, tr):
    """Spin (Eq. 2.20) and motor power (Eq. 3.19, braking Eq. 3.22) for the wheels' horizontal
    speeds (m/s): omega = v / (r cos(lambda)), power Gamma omega, or when braking (|f_t| - f_r)
    times the wheel's speed (distance per step over the step). Use the mid-step speeds, so that
    power times the step is the step's work under uniform acceleration (assumption 31)."""
    for w in range(6):
        cos_l = max(np.cos(con.angle[w]), 0.05)
        tr.spin[w] = wheel_speeds[w] / (m.r * cos_l) if m.drive_fault[w] != DRIVE_LOCKED else 0.0
        if tr.braking[w]:
            p = (abs(tr.tractive[w]) - tr.resistance[w]) * abs(wheel_speeds[w])
        else:
            p = abs(tr.torque[w] * tr.spin[w])
        tr.power[w] = max(p, 0.0)


# -- the batched Python view ----------------------------------------------------------------------


def _ctrl_record(ctrl: ControllerParams, total_mass: float = 1.0):
    from .records import MODEL_T

    rec = np.zeros(1, MODEL_T).view(np.recarray)[0]
    for name in ("dt", "dt_knee_speed", "dt_min_fraction", "startup_accel", "startup_time", "C_a", "C_d"):
        rec[name] = getattr(ctrl, name)
    rec.m_t = total_mass
    return rec


def time_step(ctrl: ControllerParams, speed) -> np.ndarray:
    """Time step (s) for forward speeds (m/s): kernel ``time_step_of``, batched."""
    rec = _ctrl_record(ctrl)
    return np.vectorize(lambda v: time_step_of(rec, v), otypes=[float])(np.asarray(speed, float))


def traction_control(
    ctrl: ControllerParams, previous, speed, elapsed, dt, total_mass: float, speed_min=None, speed_max=None
) -> np.ndarray:
    """Dynamic tractive force f_d (N): kernel ``traction_control_of``, batched."""
    rec = _ctrl_record(ctrl, total_mass)
    lo = ctrl.speed_min if speed_min is None else speed_min
    hi = ctrl.speed_max if speed_max is None else speed_max
    args = np.broadcast_arrays(*(np.asarray(a, float) for a in (previous, speed, elapsed, dt, lo, hi)))
    return np.vectorize(lambda *a: traction_control_of(rec, *a), otypes=[float])(*args)


def allocate(
    vehicle,
    normal_force,
    contact_angle,
    mu,
    force_demand: float = 0.0,
    *,
    law: str = "optimal",
    resistance=None,
    rolling_speeds=None,
) -> SimpleNamespace:
    """Tractive forces of a rover standing level and heading along x, each tire pressed on with
    ``normal_force`` (N, (6,)) at ``contact_angle`` (rad, (6,); positive: the contact ahead of
    the wheel's bottom, a rise in front of it), under friction ``mu`` and resistance
    ``resistance`` (N, default 0), the controller asking a forward force ``force_demand`` (N)
    of contact and tractive forces together (0: hold the rover where it is), the wheels
    rolling at ``rolling_speeds`` (m/s, default 0: their motors' stall torque). Kernel
    ``split_into``; for checking a traction law by hand.

    Returns ``tractive`` (N, (6,)), ``ratio`` (the optimal law's common f_t / f_c), ``limit``
    (``TRACTION_LIMITS`` name), ``force_given`` (N) and ``torque`` (N m, (6,))."""
    from .contact import CONTACT_T
    from .kinematics import KIN_T
    from .records import model_record

    f_c = np.broadcast_to(np.asarray(normal_force, float), (6,))
    lam = np.broadcast_to(np.asarray(contact_angle, float), (6,))
    kin = np.zeros(1, KIN_T)
    kin[0]["level"] = np.eye(3)
    kin[0]["body"] = np.eye(3)
    kin[0]["heading"][:] = (1.0, 0.0, 0.0)
    kin[0]["up"][:] = (0.0, 0.0, 1.0)
    kin[0]["axle"][:] = (0.0, 1.0, 0.0)
    con = np.zeros(1, CONTACT_T)
    con[0]["magnitude"] = f_c
    con[0]["angle"] = lam
    con[0]["normal"] = np.stack([-np.sin(lam), np.zeros(6), np.cos(lam)], axis=1)
    con[0]["force"] = f_c[:, None] * con[0]["normal"]
    tr = np.zeros(1, TRACTION_T)
    tr[0]["mu"] = np.broadcast_to(np.asarray(mu, float), (6,))
    tr[0]["resistance"] = 0.0 if resistance is None else np.broadcast_to(np.asarray(resistance, float), (6,))
    speeds = np.zeros(6) if rolling_speeds is None else np.array(np.broadcast_to(rolling_speeds, (6,)), float)
    m = model_record(vehicle, ctrl=ControllerParams(traction_law=law))
    _allocate(m, kin, con, float(force_demand), speeds, tr)
    t = tr[0]
    return SimpleNamespace(
        tractive=t["tractive"].copy(),
        ratio=float(t["ratio"]),
        limit=TRACTION_LIMITS[int(t["limit"])],
        force_given=float(t["force_given"]),
        torque=t["torque"].copy(),
    )
