"""The compiled per-rover step (thesis Appendix A, the quasi-static program).

``step_rover`` advances one rover's state (``rover_state.ROVER_T``) by one (speed-dependent)
time step:

1. steering (Sec. 2.2, ``steering``): wheel one aimed at the goal, or a curvature, a yaw rate
   in place, or wheel one's angle held; the other wheels by quasi-Ackerman steering;
2. traction control and tire forces (Sec. 3.1, ``traction``);
3. body linear accelerations, lateral and yaw slip (Sec. 3.2-3.3, ``motion``);
4. the advance with the joints locked (Eq. 4.2-4.8 with Eq. 4.39, ``motion.advance_into``);
5. the quasi-static adjustment of rockers, bogies and roll, the new contacts from tire
   compression (Sec. 4.2-4.3, ``settle``);
6. bookkeeping: work and energy (Eq. 3.19, 3.22), the attitude extremes, the events (a side's
   wheels off the ground, a stop hit, no balance found, tipped over, stalled, arrived, off the
   map) and the rover's status.

``reset_rover`` places a rover at rest (Sec. 2.3, 3.1). The batch kernel ``step_parallel`` runs its
rovers on numba's thread pool (``Simulator`` shares batches out on a pool of its own); every
rover is independent of the others, so a batch gives exactly the results of its rovers run
alone, on any number of threads.
"""

from __future__ import annotations

import numpy as np

from .codes import (
    DESTINATION,
    EVENT_ARRIVED,
    EVENT_INTERFERENCE,
    EVENT_NOT_CONVERGED,
    EVENT_OFF_MAP,
    EVENT_RATE_LIMITED,
    EVENT_SIDE_LIFT,
    EVENT_STALLED,
    EVENT_STOP_HIT,
    EVENT_TIPPED,
    HALT_INTERFERENCE,
    HALT_NONE,
    HALT_PITCH_LIMIT,
    HALT_ROLL_LIMIT,
    HALT_SIDE_LIFT,
    HALT_SLIP_LIMIT,
    HALT_STOP_HIT,
    HALTED,
    NO_PLACEMENT,
    OFF_MAP,
    REACHED,
    RUNNING,
    STALLED,
    TIMEOUT,
    TIPPED,
    TURN_IN_PLACE,
    WHEEL_ONE,
)
from .contact import effective_stiffness_of, static_forces_into
from .interference import interference_into
from .jit import kernel, parallel_kernel, prange
from .kinematics import (
    Q_BOGIE_L,
    Q_BOGIE_R,
    Q_PITCH,
    Q_ROCKER,
    Q_ROLL,
    Q_SIZE,
    Q_STEER,
    Q_X,
    Q_Y,
    Q_YAW,
    Q_Z,
    body_rotation_into,
    forward_kinematics_into,
    level_xy,
    quaternion_into,
    rpy_of,
)
from .mass import centre_of_gravity, vehicle_inertia
from .motion import (
    advance_into,
    clear_lateral,
    lateral_slip_into,
    linear_accelerations_of,
    stall_rest_of,
    travel_of,
    vertical_stiffness_of,
)
from .params import DRIVE_LOCKED
from .placement import PLACE_ITERATIONS, PLACE_OFF_MAP, PLACE_OK, PLACE_TOLERANCE, place_into
from .settle import settle_into
from .steering import pivot_x_of, quasi_ackerman_into, wheel_one_angle, wheel_one_yaw_rate
from .traction import (
    clear_traction,
    motor_power_into,
    time_step_of,
    traction_control_of,
    traction_into,
)
from .window import N_WINDOW, WINDOW_BEFORE, track_window_of

__all__ = [
    "step_rover",
    "reset_rover",
    "record_into",
    "stability_margin_of",
]


#: The settle's Newton iterations at most: in a step (from the last step's configuration, a
#: few suffice) and at rest after a placement (the body's height free too, from farther) ...
STEP_SETTLE_ITERATIONS = 8
REST_SETTLE_ITERATIONS = 40
#: ... and its rescues at most: a sweep and ``max_iter`` more iterations each, for a problem
#: still unsolved (``settle.settle_into``).
SETTLE_RESCUES = 10

#: The turn in place (rad) that counts as progress for the stall clock, as ``stall_distance``
#: does for a drive.
TURN_PROGRESS = 0.05


# -- steering ---------------------------------------------------------------------------------------


@kernel
def _steer(m, st, kin, xy, speed, ws):
    """Curvature (1/m), in-place yaw rate (rad/s) and Ackerman pivot x (m) of the rover's command;
    the steering angles, the wheels' speeds (m/s) and their speeds per unit forward speed into
    ``ws.angles``, ``ws.speeds``, ``ws.unit_speeds``: into the step's scratch, as every kernel of
    a step hands its (6,) arrays on (a returned array would be allocated at every step)."""
    px = pivot_x_of(m.steering_mode, xy)
    yaw = np.arctan2(kin.level[1, 0], kin.level[0, 0])
    if st.mode == DESTINATION:
        delta = wheel_one_angle(
            st.contact.point[0, 0], st.contact.point[0, 1], yaw, st.goal[0], st.goal[1], m.max_steer
        )
    else:
        delta = st.wheel_one
    delta = min(max(delta, -m.max_steer), m.max_steer)
    stuck_one = not np.isnan(m.steer_stuck[0])  # wheel one held: the rover turns as it points
    if stuck_one:
        kappa = wheel_one_yaw_rate(m.steer_stuck[0], 1.0, xy[0, 0], xy[0, 1], px)
    elif st.mode == DESTINATION or st.mode == WHEEL_ONE:
        kappa = wheel_one_yaw_rate(delta, 1.0, xy[0, 0], xy[0, 1], px)
    else:
        kappa = st.curvature
    turn = st.cmd_yaw_rate if st.mode == TURN_IN_PLACE and not stuck_one else 0.0
    if turn != 0.0:
        quasi_ackerman_into(xy, 0.0, turn, m.r, px, ws.zeros, ws.angles, ws.unit_speeds, ws.spins)
    else:
        quasi_ackerman_into(xy, 1.0, kappa, m.r, px, ws.zeros, ws.angles, ws.unit_speeds, ws.spins)
    for w in range(6):  # stuck steering: the wheel keeps its angle (no scrub in the kinematic model)
        if not np.isnan(m.steer_stuck[w]):
            ws.angles[w] = m.steer_stuck[w]
    # Wheel speeds are linear in the forward speed for a given curvature; in place, in the rate.
    for w in range(6):
        ws.speeds[w] = ws.unit_speeds[w] * (1.0 if turn != 0.0 else speed)
    return kappa, turn, px


@kernel
def _contact_xy(kin, con, xy):
    for w in range(6):
        xy[w, 0], xy[w, 1] = level_xy(kin, con.point[w])


# -- bookkeeping ------------------------------------------------------------------------------------


@kernel
def _first_on(magnitude, a, b, c):
    """The first of wheels a, b, c in contact (a force > 0), else c."""
    return a if magnitude[a] > 0.0 else (b if magnitude[b] > 0.0 else c)


@kernel
def stability_margin_of(m, kin, con):
    """Distance (m) from the vehicle's centre of gravity, projected along gravity, to the nearest
    edge of its support polygon; negative when outside, i.e. tipping over.

    The polygon joins, on each side, the foremost and rearmost tires in contact (the front
    wheel, or the middle one when the front is lifted, and the rear wheel, or the middle one),
    in the horizontal plane. A side with no tire in contact gives -1."""
    cg = centre_of_gravity(m.mass, kin.position, kin.bogie_cgs, kin.rocker_cgs)
    mag = con.magnitude
    left_on = mag[0] > 0.0 or mag[1] > 0.0 or mag[2] > 0.0
    right_on = mag[3] > 0.0 or mag[4] > 0.0 or mag[5] > 0.0
    if not left_on or not right_on:
        return -1.0
    # the corners fl, rl, rr, fr (tuples: this runs every step, and arrays were heap allocations)
    fl, rl = _first_on(mag, 0, 1, 2), _first_on(mag, 2, 1, 0)
    rr, fr = _first_on(mag, 5, 4, 3), _first_on(mag, 3, 4, 5)
    px = (con.point[fl, 0], con.point[rl, 0], con.point[rr, 0], con.point[fr, 0])
    py = (con.point[fl, 1], con.point[rl, 1], con.point[rr, 1], con.point[fr, 1])
    margin = np.inf
    for k in range(4):
        a0, a1 = px[k], py[k]
        b0, b1 = px[(k + 1) % 4], py[(k + 1) % 4]
        e0, e1 = b0 - a0, b1 - a1
        ln = max(np.sqrt(e0 * e0 + e1 * e1), 1e-9)
        margin = min(margin, (e0 * (cg[1] - a1) - e1 * (cg[0] - a0)) / ln)
    return margin


@kernel
def record_into(m, st, kin, R, rec):
    """The rover's current state as one step's record ``rec`` (``RECORD_T``); ``kin`` its
    kinematics, ``R`` (3, 3) scratch."""
    q = st.q
    body_rotation_into(kin.level, q[Q_PITCH], R)
    roll, pitch, yaw = rpy_of(R)
    quaternion_into(R, rec.quaternion)
    rec.time, rec.x, rec.y, rec.z = st.time, q[Q_X], q[Q_Y], q[Q_Z]
    rec.roll, rec.pitch, rec.yaw = roll, pitch, yaw
    rec.level_yaw, rec.level_roll, rec.body_pitch = q[Q_YAW], q[Q_ROLL], q[Q_PITCH]
    rec.speed, rec.lateral_velocity, rec.vertical_velocity, rec.yaw_rate = (
        st.speed,
        st.lat_vel,
        st.vert_vel,
        st.yaw_rate,
    )
    rec.rocker_left, rec.rocker_right = q[Q_ROCKER], -q[Q_ROCKER]
    rec.bogie_left, rec.bogie_right = q[Q_BOGIE_L], q[Q_BOGIE_R]
    tr, lat = st.traction, st.lateral
    for w in range(6):
        rec.steering[w] = q[Q_STEER + w]
        rec.normal_force[w] = st.contact.magnitude[w]
        rec.contact_angle[w] = st.contact.angle[w]
        rec.wheel_rate[w] = st.wheel_rate[w]
        rec.wheel_angle[w] = st.wheel_angle[w]
        if st.has_traction:
            rec.tractive_force[w], rec.sinkage[w], rec.resistance[w] = (
                tr.tractive[w],
                tr.sinkage[w],
                tr.resistance[w],
            )
            rec.torque[w], rec.power[w] = tr.torque[w], tr.power[w]
            x_i, _ = level_xy(kin, st.contact.point[w])
            rec.slip[w] = (lat.lateral_accel + lat.yaw_accel * x_i) * st.last_dt
        else:
            rec.tractive_force[w] = rec.sinkage[w] = rec.resistance[w] = 0.0
            rec.torque[w] = rec.power[w] = rec.slip[w] = 0.0
    rec.distance, rec.work, rec.energy = st.distance, st.work_drive, st.work_drive + st.work_brake
    rec.events, rec.status, rec.interference = st.events, st.status, st.interference


@kernel
def _commit(m, st, ws, dt, new_speed, x0, y0, z0, yaw0):
    """Bookkeeping after a step: speeds, totals, events and the status (the settled
    configuration and contacts are already in ``st``; ``ws.kin`` holds their kinematics and
    ``ws.speeds`` the wheels' mid-step speeds, m/s, that the step's traction used)."""
    q = st.q
    res = ws.result
    xn, yn = q[Q_X], q[Q_Y]
    st.vert_vel = (q[Q_Z] - z0) / dt
    st.lat_vel = st.lateral.lateral_accel * dt
    d = q[Q_YAW] - yaw0
    st.yaw_rate = np.arctan2(np.sin(d), np.cos(d)) / dt
    st.speed = new_speed
    st.time += dt
    st.last_dt = dt
    st.steps += 1
    st.distance += np.sqrt((xn - x0) ** 2 + (yn - y0) ** 2)
    drive = brake = 0.0
    for w in range(6):
        if st.traction.braking[w]:
            brake += st.traction.power[w]
        else:
            drive += st.traction.power[w]
    st.work_drive += drive * dt
    st.work_brake += brake * dt
    # against the soil's rolling resistance: f_r times each wheel's travel at its mid-step speed
    for w in range(6):
        st.work_resistance += st.traction.resistance[w] * abs(ws.speeds[w]) * dt
    body_rotation_into(ws.kin.level, q[Q_PITCH], ws.R)
    roll, pitch, _ = rpy_of(ws.R)
    st.max_roll = max(st.max_roll, abs(roll))
    st.max_pitch = max(st.max_pitch, abs(pitch))
    fc = st.contact.magnitude
    lifted_l = fc[0] <= 0.0 and fc[1] <= 0.0 and fc[2] <= 0.0
    lifted_r = fc[3] <= 0.0 and fc[4] <= 0.0 and fc[5] <= 0.0
    fmin, smax = np.inf, 0.0
    for w in range(6):
        fmin = min(fmin, fc[w])
        smax = max(smax, st.traction.sinkage[w])
    st.min_normal = min(st.min_normal, fmin)
    st.max_sinkage = max(st.max_sinkage, smax)
    ev = 0
    lifted = lifted_l or lifted_r
    if lifted:
        ev |= EVENT_SIDE_LIFT
        st.side_lift_steps += 1
    stop = st.at_stop[0] != 0 or st.at_stop[1] != 0
    if st.interference != 0:
        ev |= EVENT_INTERFERENCE
    if stop:
        ev |= EVENT_STOP_HIT
        st.stop_steps += 1
        if np.isnan(st.first_stop_time):
            st.first_stop_time = st.time
    # Not converged: no balance found. Rate limited: the balance lies farther than the joints
    # may move in one step (max_joint_rate dt); it is approached over the next steps.
    if res.rate_limited:
        st.rate_limited += 1
        ev |= EVENT_RATE_LIMITED
    elif not res.converged:
        st.not_converged += 1
        ev |= EVENT_NOT_CONVERGED
    # Tip-over: roll or pitch beyond the limits, or the centre of gravity outside the support
    # polygon for longer than tip_time. A rover pitching onto its front wheels over a step finds
    # support again within a few steps and is not counted. The support test does not ask
    # whether the settle balanced the moments: at a large roll the tires' forces, radial in
    # their tilted wheel planes (tire width neglected, assumption 2), push sideways and can
    # balance a rover whose centre of gravity is already outside its wheels (hill_one_side at
    # 0.2 m: 0.89 rad of roll, 8 mm outside, all six wheels loaded), where real tires would bear
    # on their edges and it would fall over.
    if stability_margin_of(m, ws.kin, st.contact) < 0.0:
        st.unsupported_time += dt
    else:
        st.unsupported_time = 0.0
    tipped = abs(roll) > m.tip_roll or abs(pitch) > m.tip_pitch or st.unsupported_time > m.tip_time
    off = False
    for w in range(6):
        off = off or st.contact.off_map[w] != 0
    gx, gy = st.contact.point[0, 0] - st.goal[0], st.contact.point[0, 1] - st.goal[1]
    arrived = st.mode == DESTINATION and np.sqrt(gx * gx + gy * gy) < m.arrive_radius
    # Progress: the rover has advanced (along its heading at the reference point) by more than
    # stall_distance, or turned by TURN_PROGRESS in place. Rocking back and forth against an
    # obstacle is no progress. The stall clock runs only while motion is commanded. The yaw is
    # integrated, never wrapped (``motion.advance_into``), so the difference is the angle turned.
    ahead = (xn - st.ref_xy[0]) * np.cos(st.ref_yaw) + (yn - st.ref_xy[1]) * np.sin(st.ref_yaw)
    turned = st.mode == TURN_IN_PLACE and abs(q[Q_YAW] - st.ref_yaw) > TURN_PROGRESS
    wants_motion = st.speed_min > 0.0 or st.mode == TURN_IN_PLACE
    if ahead > m.stall_distance or turned or not wants_motion:
        st.ref_xy[0], st.ref_xy[1], st.ref_yaw, st.ref_time = xn, yn, q[Q_YAW], st.time
        st.rests_since_progress = 0
    stalled = wants_motion and st.time - st.ref_time > m.stall_time
    # at rest with the traction at its limit for a look-ahead's rest_stall_time: stalled
    if m.limits and m.rest_stall_time > 0.0 and wants_motion and st.rest_time >= m.rest_stall_time:
        stalled = True
    # stopped by the traction limit a look-ahead's stall_rests times without progress: stalled
    if m.limits and m.stall_rests > 0.0 and wants_motion and st.rests_since_progress >= m.stall_rests:
        stalled = True
    timeout = st.time >= m.max_time
    if tipped:
        ev |= EVENT_TIPPED
    if off:
        ev |= EVENT_OFF_MAP
    if arrived:
        ev |= EVENT_ARRIVED
    if stalled:
        ev |= EVENT_STALLED
    st.events = ev
    if tipped:
        st.status = TIPPED
    elif off:
        st.status = OFF_MAP
    elif arrived:
        st.status = REACHED
    elif stalled:
        st.status = STALLED
    elif timeout:
        st.status = TIMEOUT
    track_window_of(st)
    if m.limits:
        _check_limits(m, st, roll, pitch, lifted, stop)


@kernel
def _touch(m, ter, st, ws, dt):
    """This step's interference (``interference.interference_into``) into the run's totals;
    ``dt`` the step (0 at rest), the time of the first touch ``st.time + dt``."""
    mask = interference_into(m, ter, st.q, ws.kin, ws.depth, ws.where)
    st.interference = mask
    if mask == 0:
        return
    st.interference_parts |= mask
    st.interference_steps += 1
    if np.isnan(st.first_interference_time):
        st.first_interference_time = st.time + dt
    if ws.depth[0] > st.interference_depth:
        st.interference_depth = ws.depth[0]
        for i in range(3):
            st.interference_point[i] = ws.where[i]


@kernel
def _check_limits(m, st, roll, pitch, lifted, stop):
    """Look-ahead limits (``MODEL_T.limits``): the first crossed halts the run (status HALTED)
    and is recorded with where it happened; crossed on the step that got there, it still
    counts."""
    st.slip += abs(st.lat_vel) * st.last_dt
    for w in range(6):
        st.steer_max[w] = max(st.steer_max[w], abs(st.q[Q_STEER + w]))
    if st.halt_reason != HALT_NONE:
        return
    why = HALT_NONE
    if lifted and not m.allow_side_lift:
        why = HALT_SIDE_LIFT
    elif stop and not m.allow_stop_hit:
        why = HALT_STOP_HIT
    elif abs(roll) > m.max_roll:
        why = HALT_ROLL_LIMIT
    elif abs(pitch) > m.max_pitch:
        why = HALT_PITCH_LIMIT
    elif st.slip > m.max_slip:
        why = HALT_SLIP_LIMIT
    elif st.interference != 0 and not m.allow_interference:
        why = HALT_INTERFERENCE
    if why != HALT_NONE:
        st.halt_reason = why
        st.fail_xy[0], st.fail_xy[1] = st.q[Q_X], st.q[Q_Y]
        if st.status == RUNNING:
            st.status = HALTED


# -- the step ---------------------------------------------------------------------------------------


@kernel
def step_rover(m, ter, st, ws, scale=1.0):
    """Advance one running rover by one (speed-dependent) time step (see the module doc), or by
    ``scale`` of one (a look-ahead's refined step, ``_step_refined``)."""
    q = st.q
    dt = time_step_of(m, st.speed) * scale
    kin = ws.kin
    forward_kinematics_into(m, q, kin)
    _contact_xy(kin, st.contact, ws.xy)
    kappa, turn, px = _steer(m, st, kin, ws.xy, st.speed, ws)
    in_place = turn != 0.0
    f_d = (
        0.0
        if in_place
        else traction_control_of(
            m, st.f_d, st.speed, st.time - st.drive_time0, dt, st.speed_min, st.speed_max
        )
    )
    tr = st.traction
    traction_into(ter, m, kin, st.contact, f_d, ws.speeds, tr)
    # Anti-windup: where the tires could not give what the controller asked, its force grows on
    # from what they gave, not from what it asked (which rose exponentially while the rover was
    # held back and made it lurch, or rock back and forth, once a tire found grip again).
    st.f_d = tr.force_given if (tr.limit != 0 and abs(tr.force_given) < abs(f_d)) else f_d
    a_x, a_vert = linear_accelerations_of(m, kin, st.contact, tr)
    if in_place:
        a_x = 0.0
    # Power over the step at the mid-step speed (uniform acceleration, assumption 31).
    mid = st.speed + 0.5 * a_x * dt
    for w in range(6):
        ws.speeds[w] = ws.speeds[w] if in_place else ws.unit_speeds[w] * mid
    motor_power_into(m, st.contact, ws.speeds, tr)
    st.has_traction = 1
    vehicle_inertia(
        m.mass,
        m.d1,
        m.half_track,
        q[Q_PITCH],
        q[Q_PITCH] + q[Q_ROCKER],
        q[Q_PITCH] - q[Q_ROCKER],
        q[Q_PITCH] + q[Q_ROCKER] + q[Q_BOGIE_L],
        q[Q_PITCH] - q[Q_ROCKER] + q[Q_BOGIE_R],
        ws.inertia,
    )
    lateral_slip_into(m, kin, st.contact, tr, ws.inertia[2, 2], kappa, st.speed, st.lateral)
    k_vert = vertical_stiffness_of(m, st.contact, st.k_e)
    x0, y0, z0, yaw0 = q[Q_X], q[Q_Y], q[Q_Z], q[Q_YAW]
    s, new_speed = travel_of(st.speed, a_x, dt)
    # A stalled rover comes to rest where its traction balances (motion.stall_rest_of): its tires
    # at their limit now or a step ago, the forward force changed sign over the last step, and it
    # rolls back against its command or has come to rest since its tires reached their limit.
    heading = 1.0 if st.speed_min > 0.0 else (-1.0 if st.speed_max < 0.0 else 0.0)
    saturated = tr.limit != 0 or st.limit_prev != 0
    if not saturated:
        st.resting = 0
    if (
        not in_place
        and heading != 0.0
        and saturated
        and st.accel_prev * a_x < 0.0
        and (st.speed * heading <= 0.0 or st.resting != 0)
    ):
        s, new_speed = stall_rest_of(st.travel_prev, st.accel_prev, a_x), 0.0
        st.stall_rests += 1
        st.rests_since_progress += 1
        st.stall_limit = tr.limit | st.limit_prev
    if saturated and new_speed == 0.0:
        st.resting = 1
        st.rest_time += dt
    else:
        st.rest_time = 0.0
    st.accel_prev, st.travel_prev, st.limit_prev = a_x, s, tr.limit
    if tr.limit != 0:
        st.limited_steps += 1
    pb = ws.problem
    for k in range(Q_SIZE):
        pb.q[k] = q[k]
    advance_into(
        m, pb.q, dt, s, a_vert, kappa, turn, px, st.lateral.lateral_accel, st.lateral.yaw_accel, k_vert
    )
    for w in range(6):
        pb.q[Q_STEER + w] = ws.angles[w]
        pb.f_t[w], pb.mu[w], pb.f_r[w] = tr.tractive[w], tr.mu[w], tr.resistance[w]
    if m.hold_yaw:
        pb.q[Q_YAW] = yaw0
    pb.k_e = st.k_e
    pb.prev_rockers[0], pb.prev_rockers[1] = q[Q_PITCH] + q[Q_ROCKER], q[Q_PITCH] - q[Q_ROCKER]
    pb.dt, pb.d_p, pb.tol = dt, m.d_p, m.joint_tolerance
    pb.with_height, pb.max_iter, pb.rescues, pb.active = 0, STEP_SETTLE_ITERATIONS, SETTLE_RESCUES, 1
    pb.max_change = m.max_joint_rate * dt
    settle_into(m, ter, pb, ws.settle, ws.result)
    for k in range(Q_SIZE):
        q[k] = ws.result.q[k]
    st.contact = ws.settle.con[ws.settle.slot]
    st.at_stop[0], st.at_stop[1] = ws.result.at_stop[0], ws.result.at_stop[1]
    for w in range(6):
        st.wheel_rate[w] = ws.speeds[w] / m.r if m.drive_fault[w] != DRIVE_LOCKED else 0.0
        st.wheel_angle[w] += st.wheel_rate[w] * dt
    forward_kinematics_into(m, q, kin)
    _touch(m, ter, st, ws, dt)
    _commit(m, st, ws, dt, new_speed, x0, y0, z0, yaw0)


@kernel
def reset_rover(m, ter, st, x, y, yaw, ws):
    """Place the rover at the body pose (x, y, yaw) (m, rad) and settle it at rest (Sec. 2.3,
    3.1): the steering set for its command at zero speed (steering and placement iterate
    twice, Sec. 2.2), released from rest with the brakes on (static forces, Eq. 3.8-3.11), the
    tires compressed so that they carry the weight, and the effective tire-ground stiffness
    fixed for the run (assumption 35: the average of the six tires' stiffnesses at their static
    loads, as if on sand). A rover that cannot be placed (off the map, beyond the stops) gets
    ``no_placement`` / ``off_map`` and never moves."""
    pw = ws.place
    for w in range(6):
        ws.angles[w] = 0.0
        ws.zeros[w] = 0.0
    for _ in range(2):  # steering and placement iterate (Sec. 2.2)
        place_into(m, ter, x, y, yaw, ws.angles, PLACE_TOLERANCE, PLACE_ITERATIONS, pw)
        for w in range(6):
            st.contact.point[w, 0], st.contact.point[w, 1], st.contact.point[w, 2] = (
                pw.scan[w, 2],
                pw.scan[w, 3],
                pw.scan[w, 4],
            )
        _contact_xy(pw.kin, st.contact, ws.xy)
        _steer(m, st, pw.kin, ws.xy, 0.0, ws)  # the steering for the next placement: ws.angles
    ok = pw.reason == PLACE_OK
    angles, points, static = ws.spins, ws.kin.centres, ws.statics
    for w in range(6):
        angles[w] = pw.scan[w, 1]
        points[w, 0], points[w, 1], points[w, 2] = pw.scan[w, 2], pw.scan[w, 3], pw.scan[w, 4]
    static_forces_into(m.mass, m.g, pw.kin, points, angles, static)
    bek = m.stiffness_bekker
    k_e = 0.0
    for w in range(6):
        k_e += effective_stiffness_of(max(static[1, w], 1e-6), m.r, m.w_t, m.k_w, bek[0], bek[1], bek[2])
    st.k_e = k_e / 6.0
    st.status = RUNNING if ok else (OFF_MAP if pw.reason == PLACE_OFF_MAP else NO_PLACEMENT)
    pb = ws.problem
    for k in range(Q_SIZE):
        pb.q[k] = pw.q[k]
    for w in range(6):
        pb.f_t[w] = static[2, w] if ok else 0.0
        pb.mu[w] = 10.0  # brakes on: friction does not limit the rest state
        pb.f_r[w] = 0.0
    pb.k_e = st.k_e
    pb.prev_rockers[0] = pb.prev_rockers[1] = 0.0
    pb.dt, pb.d_p, pb.tol = 1.0, 0.0, m.joint_tolerance
    pb.with_height, pb.max_iter, pb.rescues = 1, REST_SETTLE_ITERATIONS, SETTLE_RESCUES
    pb.active, pb.max_change = 1 if ok else 0, np.inf
    settle_into(m, ter, pb, ws.settle, ws.result)
    for k in range(Q_SIZE):
        st.q[k] = ws.result.q[k]
    st.contact = ws.settle.con[ws.settle.slot]
    st.at_stop[0], st.at_stop[1] = ws.result.at_stop[0], ws.result.at_stop[1]
    st.rest_converged = 1 if (ws.result.converged or not ok) else 0
    st.start_z = st.q[Q_Z]
    st.start_xy[0], st.start_xy[1] = st.q[Q_X], st.q[Q_Y]
    st.ref_xy[0], st.ref_xy[1], st.ref_yaw, st.ref_time = st.q[Q_X], st.q[Q_Y], st.q[Q_YAW], 0.0
    st.speed = st.f_d = st.time = st.lat_vel = st.vert_vel = st.yaw_rate = 0.0
    st.drive_time0 = 0.0
    st.accel_prev = st.travel_prev = 0.0
    st.limit_prev = st.stall_rests = st.stall_limit = st.limited_steps = st.resting = 0
    st.rests_since_progress = st.refined_steps = st.refined_extra = 0
    st.rest_time = 0.0
    st.interference_parts = st.interference_steps = 0
    st.first_interference_time = np.nan
    st.interference_depth = 0.0
    for i in range(3):
        st.interference_point[i] = np.nan
    forward_kinematics_into(m, st.q, ws.kin)
    _touch(m, ter, st, ws, 0.0)
    st.events = EVENT_INTERFERENCE if st.interference != 0 else 0
    st.unsupported_time = st.last_dt = 0.0
    st.has_traction = 0  # the traction and lateral slip of the run before are gone
    clear_traction(st.traction)
    clear_lateral(st.lateral)
    for w in range(6):
        st.wheel_rate[w] = st.wheel_angle[w] = 0.0
        st.steer_max[w] = 0.0
    st.distance = st.work_drive = st.work_brake = st.work_resistance = st.max_roll = st.max_pitch = 0.0
    st.max_sinkage = 0.0
    st.min_normal = np.inf
    st.first_stop_time = np.nan
    st.stop_steps = st.side_lift_steps = st.not_converged = st.rate_limited = st.steps = 0
    st.slip = 0.0
    st.halt_reason = 0
    st.fail_xy[0] = st.fail_xy[1] = np.nan
    st.window_phase = WINDOW_BEFORE
    for k in range(N_WINDOW):
        st.window_open[k] = st.window_close[k] = np.nan
    track_window_of(st)


# -- batches ----------------------------------------------------------------------------------------


@kernel
def _abrupt(m, before, after):
    """Whether a step changed the run abruptly: its status or halt reason, the settle's success,
    or some wheel's contact force by more than ``m.refine_force`` times the mean wheel load
    m_t g / 6."""
    if after.status != before.status or after.halt_reason != before.halt_reason:
        return True
    if after.events & EVENT_NOT_CONVERGED:
        return True
    share = m.m_t * m.g / 6.0
    for w in range(6):
        if abs(after.contact.magnitude[w] - before.contact.magnitude[w]) > m.refine_force * share:
            return True
    return False


@kernel
def _step_refined(m, ter, state, b, ws):
    """One look-ahead step of rover b at its (speed-dependent) base step, retaken from its start
    as n steps of 1/n of it (n = that step / ``m.refine_step``, rounded up) when it changed the
    run abruptly (``_abrupt``): a wheel dropping over an edge or meeting a face, the settle
    failing, a limit or the verdict itself are resolved at the fine step, the rest of the run
    at the coarse one. A base step no longer than ``m.refine_step`` is taken as it is."""
    st = state[b]
    n = int(np.ceil(time_step_of(m, st.speed) / m.refine_step - 1e-9))
    if n <= 1:
        step_rover(m, ter, st, ws)
        return
    ws.saved = st
    step_rover(m, ter, st, ws)
    if not _abrupt(m, ws.saved, st):
        return
    state[b] = ws.saved
    taken = 0
    for _ in range(n):
        if st.status != RUNNING:
            break
        step_rover(m, ter, st, ws, 1.0 / n)
        taken += 1
    st.refined_steps += 1
    st.refined_extra += taken - 1


@kernel
def _step_one(models, ter, state, work, b, wi, n_steps, rec, rec_every):
    """``n_steps`` steps of rover b (work slot wi), recording every ``rec_every``-th state; returns
    the last step it took (0: none). A rover that has finished does not change: a row with no
    step since the row before is a copy of it (all but the buffer's first)."""
    m, st, ws = models[0], state[b], work[wi]
    taken = 0
    moved = False  # a step taken since the last row
    for k in range(n_steps):
        if st.status == RUNNING:
            moved = True
            if st.time >= st.time_limit:
                st.status = TIMEOUT
            elif m.limits and m.refine_step > 0.0:
                _step_refined(m, ter, state, b, ws)
                taken = k + 1
            else:
                step_rover(m, ter, st, ws)
                taken = k + 1
        if rec.shape[0] > 0 and (k + 1) % rec_every == 0:
            row = (k + 1) // rec_every - 1
            if moved or row == 0:
                forward_kinematics_into(m, st.q, ws.kin)
                record_into(m, st, ws.kin, ws.R, rec[row, b])
            else:
                rec[row, b] = rec[row - 1, b]
            moved = False
    return taken


@kernel
def step_serial(models, ter, state, work, n_steps, rec, rec_every, taken):
    """``n_steps`` steps of every running rover of ``state`` (B,), one after the other; with a
    record buffer ``rec`` (n_steps // rec_every, B) of ``RECORD_T`` (or an empty one) every
    ``rec_every``-th state is recorded. ``taken[b]``: the last step rover b took (0: none).
    ``models``: the ``MODEL_T`` record as a one-element array."""
    for b in range(state.shape[0]):
        taken[b] = _step_one(models, ter, state, work, b, b % work.shape[0], n_steps, rec, rec_every)


@parallel_kernel
def step_parallel(models, ter, state, work, n_steps, rec, rec_every, taken):
    """``step_serial`` with the rovers spread over the thread pool (``work`` one per rover)."""
    for b in prange(state.shape[0]):
        taken[b] = _step_one(models, ter, state, work, b, b, n_steps, rec, rec_every)


@kernel
def step_until_serial(models, ter, state, work, t_end, min_steps, max_steps, taken):
    """Steps of every running rover while its next step ends by ``t_end`` (s, its own time; at
    least ``min_steps``, at most ``max_steps``); ``taken[b]``: the steps rover b took. (The
    simulator's real-time stepping: a look-ahead's refined steps, ``_step_refined``, are not
    taken here.)"""
    m = models[0]
    for b in range(state.shape[0]):
        st, ws = state[b], work[b % work.shape[0]]
        n = 0
        while st.status == RUNNING and n < max_steps:
            if n >= min_steps and st.time + time_step_of(m, st.speed) > t_end + 1e-9:
                break
            step_rover(m, ter, st, ws)
            n += 1
        taken[b] = n


@kernel
def _reset_one(models, ter, state, work, b, wi, x, y, yaw):
    reset_rover(models[0], ter, state[b], x, y, yaw, work[wi])


@kernel
def reset_serial(models, ter, state, work, x, y, yaw):
    """Place and settle every rover of ``state`` at its pose (``reset_rover``)."""
    for b in range(state.shape[0]):
        _reset_one(models, ter, state, work, b, b % work.shape[0], x[b], y[b], yaw[b])


@kernel
def records_of(models, state, work, rec):
    """The current record of every rover into ``rec`` (B,)."""
    m = models[0]
    for b in range(state.shape[0]):
        ws = work[b % work.shape[0]]
        forward_kinematics_into(m, state[b].q, ws.kin)
        record_into(m, state[b], ws.kin, ws.R, rec[b])


@kernel
def margins_of(models, state, work, out):
    """The stability margin (m) of every rover into ``out``."""
    m = models[0]
    for b in range(state.shape[0]):
        ws = work[b % work.shape[0]]
        forward_kinematics_into(m, state[b].q, ws.kin)
        out[b] = stability_margin_of(m, ws.kin, state[b].contact)
