"""Lateral slip, accelerations and the joints-locked advance of one time step (thesis Sec. 3.2-3.3,
4.1: Eq. 3.26-3.38, 3.44, 3.54, 3.57, 4.2-4.8, 4.39).

Kernels per rover; ``LATERAL_T`` is one rover's lateral result.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel
from .kinematics import Q_ROLL, Q_X, Q_Y, Q_YAW, Q_Z, level_frame_into
from .traction import tangent_of

__all__ = [
    "clear_lateral",
    "LATERAL_T",
    "lateral_slip_into",
    "linear_accelerations_of",
    "vertical_stiffness_of",
    "travel_of",
    "stall_rest_of",
    "advance_into",
]

#: One rover's lateral dynamics: per wheel the lateral load each tire must hold f_z =
#: f_L + f_tau (N, Eq. 3.27, 3.31, 3.34), its friction limit 0.75 mu f_c (N, assumption 21), the
#: free force f_f (N, signed, Eq. 3.35) and the sticking reserve f_st (N, >= 0, Eq. 3.36); the
#: lateral acceleration A_z (m/s^2 along level y, Eq. 3.38) and the yaw acceleration alpha_y
#: (rad/s^2, Eq. 3.37), zero when the tires hold.
LATERAL_T = np.dtype(
    [
        ("demand", "f8", (6,)),
        ("capacity", "f8", (6,)),
        ("free", "f8", (6,)),
        ("sticking", "f8", (6,)),
        ("lateral_accel", "f8"),
        ("yaw_accel", "f8"),
    ]
)


@kernel
def clear_lateral(lat):
    """A ``LATERAL_T`` record back to zeros, as at a reset (every field)."""
    for w in range(6):
        lat.demand[w] = lat.capacity[w] = lat.free[w] = lat.sticking[w] = 0.0
    lat.lateral_accel = lat.yaw_accel = 0.0


@kernel
def _cross_dot(a0, a1, a2, b0, b1, b2, c0, c1, c2):
    """(a x b) . c"""
    return (a1 * b2 - a2 * b1) * c0 + (a2 * b0 - a0 * b2) * c1 + (a0 * b1 - a1 * b0) * c2


@kernel
def lateral_slip_into(m, kin, con, tr, yaw_inertia, curvature, speed, lat):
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
    ``yaw_inertia`` kg m^2, ``curvature`` 1/m, ``speed`` m/s; ``tr`` the step's traction.
    """
    L = kin.level
    roll = np.arctan2(L[2, 1], L[2, 2])
    share = (m.m_t * m.g * np.sin(roll) + m.m_t * speed * speed * curvature) / 6.0
    x_i = np.empty(6)
    tau_app = 0.0
    tau_dem = 0.0
    sum_x2 = 0.0
    for w in range(6):
        t0, t1, t2 = tangent_of(kin, con, w)
        ft = tr.tractive[w]
        T0, T1, T2 = ft * t0, ft * t1, ft * t2
        F0, F1, F2 = con.force[w, 0] + T0, con.force[w, 1] + T1, con.force[w, 2] + T2
        lat.demand[w] = -(F0 * L[0, 1] + F1 * L[1, 1] + F2 * L[2, 1]) + share
        c0, c1, c2 = (
            kin.centres[w, 0] - kin.position[0],
            kin.centres[w, 1] - kin.position[1],
            kin.centres[w, 2] - kin.position[2],
        )
        p0, p1, p2 = (
            con.point[w, 0] - kin.position[0],
            con.point[w, 1] - kin.position[1],
            con.point[w, 2] - kin.position[2],
        )
        tau_app += _cross_dot(
            c0, c1, c2, con.force[w, 0], con.force[w, 1], con.force[w, 2], L[0, 2], L[1, 2], L[2, 2]
        ) + _cross_dot(p0, p1, p2, T0, T1, T2, L[0, 2], L[1, 2], L[2, 2])
        x_i[w] = p0 * L[0, 0] + p1 * L[1, 0] + p2 * L[2, 0]
        tau_dem += x_i[w] * lat.demand[w]
        sum_x2 += x_i[w] * x_i[w]
    q = -(tau_app + tau_dem) / max(sum_x2, 1e-12)  # Eq. 3.33
    F_f = F_st = t_f = t_st = 0.0
    for w in range(6):
        d = lat.demand[w] + q * x_i[w]  # Eq. 3.34
        lat.demand[w] = d
        cap = m.lateral_friction_ratio * tr.mu[w] * con.magnitude[w]
        lat.capacity[w] = cap
        if abs(d) > cap:
            lat.free[w] = np.sign(d) * (abs(d) - cap)
            lat.sticking[w] = 0.0
        else:
            lat.free[w] = 0.0
            lat.sticking[w] = cap - abs(d)
        F_f += lat.free[w]
        F_st += lat.sticking[w]
        t_f += x_i[w] * lat.free[w]
        t_st += abs(x_i[w]) * lat.sticking[w]
    excess = np.sign(F_f) * (abs(F_f) - F_st) if abs(F_f) > F_st else 0.0
    t_excess = np.sign(t_f) * (abs(t_f) - t_st) if abs(t_f) > t_st else 0.0
    lat.lateral_accel = -excess / m.m_t
    lat.yaw_accel = -t_excess / yaw_inertia


@kernel
def linear_accelerations_of(m, kin, con, tr):
    """Forward and vertical accelerations of the centroid (m/s^2, level-frame x and z).

    The thesis iterates Eq. 3.44 (bogie pivot forces), 3.54 (rocker pivot forces) and 3.57
    (A_x = -(f_xL + f_xR)/m_B, A_y = -(f_yL + f_yR)/m_B - g cos(theta_x)) with the links'
    accelerations equal to the body's (Eq. 4.37-4.38); its fixed point is m_t A = sum of the
    tire forces + m_t g, which is solved here directly."""
    F0 = F1 = F2 = 0.0
    for w in range(6):
        t0, t1, t2 = tangent_of(kin, con, w)
        ft = tr.tractive[w]
        F0 += con.force[w, 0] + ft * t0
        F1 += con.force[w, 1] + ft * t1
        F2 += con.force[w, 2] + ft * t2
    F2 -= m.m_t * m.g
    L = kin.level
    return (
        (F0 * L[0, 0] + F1 * L[1, 0] + F2 * L[2, 0]) / m.m_t,
        (F0 * L[0, 2] + F1 * L[1, 2] + F2 * L[2, 2]) / m.m_t,
    )


@kernel
def vertical_stiffness_of(m, con, k_e):
    """How fast the tires' vertical force grows as the body sinks (N/m): each contact's k_e, plus
    the rim's stiffness where its compression is past the tire travel, times cos^2 of its
    angle."""
    out = 0.0
    for w in range(6):
        for comp, ang in (
            (con.compression_back[w], con.angle_back[w]),
            (con.compression_front[w], con.angle_front[w]),
        ):
            k = k_e if comp > 0.0 else 0.0
            if m.rim_k > 0.0 and comp > m.tire_travel:
                k += m.rim_k
            out += k * np.cos(ang) ** 2
    return out


@kernel
def travel_of(speed, a_x, dt):
    """Distance (m) the Ackerman pivot travels in a step and the new forward speed (m/s) under
    uniform acceleration ``a_x`` (assumption 31): s = V dt + A_x dt^2 / 2, V + A_x dt.

    No rebound: a step in which the forces would reverse the motion ends at rest (after
    v^2 / 2|A| of travel). Tire-ground contacts have no damping in the thesis's model, and with
    the forward velocity kept between steps (Eq. 4.2) a stiff contact such as a wall would
    otherwise throw the rover back faster than it came, the energy growing each step (the
    explicit update of a spring with omega dt ~ 0.5). From rest it moves either way, unless
    its acceleration is below 1e-9 m/s^2: forces that balance to within their rounding (a
    traction allocation solved by bisection) leave a rover at rest where it is.
    """
    if speed == 0.0 and abs(a_x) < 1e-9:
        return 0.0, 0.0
    s = speed * dt + 0.5 * a_x * dt * dt
    new_speed = speed + a_x * dt
    if speed != 0.0 and np.sign(new_speed) != np.sign(speed):
        s = -speed * speed / (2.0 * a_x) if a_x != 0.0 else 0.0
        new_speed = 0.0
    return s, new_speed


@kernel
def stall_rest_of(s_prev, a_prev, a_x):
    """Where a stalled rover comes to rest (m, from where it is, along its path): the point
    between the last step's start and here at which the forward force changes sign, by linear
    interpolation of the accelerations a_prev (there) and a_x (here), which have opposite signs:
    s = s_prev a_x / (a_prev - a_x), between -s_prev and 0.

    Used when the tires are at their limit (the traction cannot be raised to hold the rover
    where it is) and the rover has come to rest or rolls back against its command: the forces
    that push it on and pull it back then depend on where it is only, and without damping in the
    model it would swing about that point for ever, forwards and backwards (a limit cycle). A
    real tire's traction grows with its slip, which grows as the rover rolls back under a
    spinning wheel: that damps the swing, and the rover stops where its traction balances.
    """
    return s_prev * a_x / (a_prev - a_x)


@kernel
def advance_into(m, q, dt, s, a_vert, curvature, turn_rate, pivot_x, a_lat, yaw_accel, k_vertical):
    """Move the body with the joints locked over one step (Eq. 4.2-4.8 with Eq. 4.39), in place
    in the configuration ``q``.

    The Ackerman pivot point (pivot_x, 0) of the level frame travels ``s`` (m, ``travel_of``)
    along its arc of curvature ``curvature`` (or the body turns in place at ``turn_rate``), so
    the body yaws by kappa s; lateral and yaw slip add A_z dt^2 / 2 and alpha_y dt^2 / 2, and
    the vertical motion is A_y dt^2 / 2: the initial vertical and lateral velocity terms are
    dropped as Eq. 4.39 says. The arc is integrated exactly (the composition of homogeneous
    transforms in Eq. 4.7 to first order).

    Without the vertical velocity the vertical update is a fixed-point step on the body height,
    dz = (f_z - m_t g) dt^2 / (2 m_t), which overshoots the height where the tires carry the
    weight once their stiffness K (``k_vertical``, N/m) exceeds 2 m_t / dt^2 (a rim bearing
    past its travel). The step is therefore dz = (f_z - m_t g) / max(2 m_t / dt^2, K):
    unchanged below that stiffness, a Newton step on the vertical balance above it.
    """
    in_place = turn_rate != 0.0
    ks = curvature * s
    dpsi = turn_rate * dt if in_place else ks
    if in_place:
        px_move = py_move = 0.0
    elif abs(ks) < 1e-9:
        px_move, py_move = s, 0.5 * curvature * s * s
    else:
        px_move, py_move = np.sin(ks) / curvature, (1.0 - np.cos(ks)) / curvature
    c, sn = np.cos(dpsi), np.sin(dpsi)
    off = -pivot_x  # the centroid sits at -pivot_x from the pivot point
    dx = px_move + off * c - off
    dy = py_move + off * sn + 0.5 * a_lat * dt * dt
    explicit = 2.0 * m.m_t / (dt * dt)
    dz = 0.5 * a_vert * dt * dt * explicit / max(explicit, k_vertical)
    L = np.empty((3, 3))
    level_frame_into(q[Q_YAW], q[Q_ROLL], L)
    q[Q_X] += L[0, 0] * dx + L[0, 1] * dy + L[0, 2] * dz
    q[Q_Y] += L[1, 0] * dx + L[1, 1] * dy + L[1, 2] * dz
    q[Q_Z] += L[2, 0] * dx + L[2, 1] * dy + L[2, 2] * dz
    q[Q_YAW] += dpsi + 0.5 * yaw_accel * dt * dt
