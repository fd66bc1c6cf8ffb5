"""Quasi-static adjustment of the rockers, bogies and roll (thesis Sec. 4.2-4.3, assumptions 33-34;
Eq. 3.48, 3.56, 4.13-4.33 with M_12a = M_La = M_Bxa = 0).

After the joints-locked advance, the links settle so that no moment acts on a passive hinge
(except at a mechanical stop) and none about the roll axis; at rest (``with_height``) the body
height is solved too, so that the vertical forces carry the weight (Sec. 3.1).

The thesis adjusts each joint in nested loops by half of a linearised step (Eq. 4.13-4.18,
4.21-4.25, 4.31-4.33) to 0.1 / 0.01 N m. Here all five (six) unknowns are solved together by
Newton's method on the moments (``settle_into``): roll, the level-frame angles of the left and
right rockers and the two bogie joint angles, each paired with the balance that turns it (a
positive moment turns it positive; the net vertical force raises the body), so every bound
acts on one unknown and its own balance. The bounds are the bogies' mechanical stops (the stop
carries M_12) and ``max_change``, how far each angle may move in one step; a bound unknown
stays while its balance pushes it outwards and is released when the balance reverses.

One settle problem is a ``PROBLEM_T`` record; its solution a ``RESULT_T`` record plus the final
contacts; ``WORK_T`` is the solver's scratch (nothing is allocated per iteration).
Their batched Python views (``settle``, ``settle_problems``, ...) are in ``views.py``.
"""

from __future__ import annotations

import numpy as np

from .contact import CONTACT_T, SCAN_T, copy_wheel_contact, split_two_contacts, tire_force, wheel_contact_into
from .jit import kernel
from .kinematics import (
    KIN_T,
    Q_BOGIE_L,
    Q_BOGIE_R,
    Q_PITCH,
    Q_ROCKER,
    Q_ROLL,
    Q_SIZE,
    Q_Z,
    forward_kinematics_into,
)
from .linalg import solve_in_place, symmetric_top_eigen
from .placement import stops_of
from .surface import height_and_nz

__all__ = [
    "PROBLEM_T",
    "RESULT_T",
    "WORK_T",
    "settle_into",
    "residuals_into",
    "frozen_angles_into",
    "frozen_forces_into",
    "relaxation_step_into",
    "mode_sweep_into",
    "axis_sweep_into",
]

#: One settle problem: the advanced configuration ``q``, the effective stiffness k_e (N/m), the
#: tractive forces held during the adjustment f_t (N), friction mu and resistance f_r (N) under
#: each tire, the rockers' level-frame angles of the last step (rad) and the step dt (s) for the
#: pivot damping d_p (N m s/rad), whether the body height is an unknown, the tolerance (N m),
#: Newton iterations per round, rescue rounds, and the most an angle may move (rad; inf: no box).
PROBLEM_T = np.dtype(
    [
        ("q", "f8", (Q_SIZE,)),
        ("k_e", "f8"),
        ("f_t", "f8", (6,)),
        ("mu", "f8", (6,)),
        ("f_r", "f8", (6,)),
        ("prev_rockers", "f8", (2,)),
        ("dt", "f8"),
        ("d_p", "f8"),
        ("with_height", "i8"),
        ("tol", "f8"),
        ("max_iter", "i8"),
        ("rescues", "i8"),
        ("max_change", "f8"),
        ("active", "i8"),
    ]
)

#: The solution: configuration, balances (roll, rocker L, R, bogie L, R moments N m; vertical force
#: N), whether balanced with no rate bound holding (converged) or with one (rate_limited: the
#: balance lies farther than the joints may move in one step), Newton iterations, the bogies at a
#: stop (-1 stop_min, +1 stop_max, 0 free; left, right) and the tractive forces re-limited by
#: friction with the new contact forces (N).
RESULT_T = np.dtype(
    [
        ("q", "f8", (Q_SIZE,)),
        ("residual", "f8", (6,)),
        ("converged", "i8"),
        ("rate_limited", "i8"),
        ("iterations", "i8"),
        ("at_stop", "i8", (2,)),
        ("tractive", "f8", (6,)),
    ]
)

_N_SLOTS = 3  # the current iterate, a trial, scratch
WORK_T = np.dtype(
    [
        ("kin", KIN_T, (_N_SLOTS,)),
        ("con", CONTACT_T, (_N_SLOTS,)),
        ("q", "f8", (_N_SLOTS, Q_SIZE)),
        ("ft", "f8", (_N_SLOTS, 6)),
        ("res", "f8", (_N_SLOTS, 6)),
        ("scan", SCAN_T),
        # the Jacobian by finite differences: the perturbed pose, its forces and balances
        ("kin_j", KIN_T),
        ("q_j", "f8", (Q_SIZE,)),
        ("force_j", "f8", (6, 3)),
        ("trig_j", "f8", (6, 6)),  # sin, cos of the contacts' frozen rim angles (frozen_angles_into)
        ("res_j", "f8", (6,)),
        ("res_base", "f8", (6,)),  # the balances it is differenced against
        # a second 6 x 6 scratch: the Newton step's Jacobian with the bound unknowns' rows
        # decoupled, the top test's symmetric part
        ("square_work", "f8", (6, 6)),
        ("jacobian", "f8", (6, 6)),  # d balances / d unknowns at the current iterate
        ("lhs", "f8", (6, 6)),  # the damped Newton step's matrix; the top test's free Jacobian
        ("eigen_work", "f8", (6, 6)),  # symmetric_top_eigen's scratch
        ("top_vector", "f8", (6,)),  # the eigenvector of the free Jacobian's largest eigenvalue
        ("direction", "f8", (6,)),  # the search direction along it
        # the unknowns (roll, the rockers' and bogies' angles [, the body height]), their bounds
        ("unknowns", "f8", (6,)),
        ("unknowns_try", "f8", (6,)),  # a line search's trial
        ("unknowns_sweep", "f8", (6,)),  # a Gauss-Seidel sweep's result
        ("lower", "f8", (6,)),
        ("upper", "f8", (6,)),
        # each unknown's bound: 0 free, -1 at its lower bound, +1 at its upper
        ("bound", "i8", (6,)),
        ("bound_try", "i8", (6,)),
        ("bound_old", "i8", (6,)),
        ("bound_sweep", "i8", (6,)),
        ("best_unknowns", "f8", (6,)),  # the best iterate seen, its bounds
        ("best_bound", "i8", (6,)),
        ("newton_step", "f8", (6,)),  # the damped Newton step
        ("relax_step", "f8", (6,)),  # the relaxation step
        ("masked_res", "f8", (6,)),  # the balances, a bound unknown's its distance from the bound
        ("masked_res_try", "f8", (6,)),  # the same at the line search's trial
        ("res_now", "f8", (6,)),  # the balances at the current iterate
        ("stop_lo", "i8", (6,)),
        ("stop_hi", "i8", (6,)),
        ("slot", "i8"),  # which of the _N_SLOTS kin/con/q/ft/res holds the current iterate
        ("slot_fresh", "i8", (_N_SLOTS,)),
        ("wheels_before", "f8", (3, 6, 3)),
    ]
)

# The vertical force row (N) is held to 10 tol: 0.1 N for the default 0.01 N m, half a per cent
# of Rocky III's weight, as a 0.01 N m moment is about 3 % of a wheel's moment.
_SCALE = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 10.0])
# Steps are kept physical: at most 0.2 rad and 2 cm per iteration.
_STEP_LIMIT = np.array([0.2, 0.2, 0.2, 0.2, 0.2, 0.02])


# -- the balances ------------------------------------------------------------------------------------


@kernel
def _moment(x0, x1, x2, f0, f1, f2, a0, a1, a2, o0, o1, o2):
    """Moment of the force F at X about the axis a through O: (X - O) . (F x a), as the thesis's
    sums X . G - O . G with G = F x a."""
    g0, g1, g2 = f1 * a2 - f2 * a1, f2 * a0 - f0 * a2, f0 * a1 - f1 * a0
    return (x0 * g0 + x1 * g1 + x2 * g2) - (o0 * g0 + o1 * g1 + o2 * g2)


@kernel
def residuals_into(m, kin, force, lam, f_t, damp_left, damp_right, out):
    """Moments (N m) that must vanish, and the net vertical force (N), into ``out`` (6,).

    Rows: roll moment about the level x axis through the centroid (Eq. 4.29); left and right
    rocker subassembly moments about the rocker pivot axis, less the pivot damping (Eq. 3.56
    with M_L = 0, assumption 33); left and right bogie moments about the bogie pivot (Eq. 3.48
    with M_12 = 0); and the net vertical force sum f - m_t g (Eq. 3.57's A_y times m_t). The
    contact forces ``force`` (6, 3) act through the wheel centres (they are radial); the
    tractive forces f_t at the contact points (the rim points at the contact angles ``lam``),
    along the rim tangent; link weights at the link centroids.
    """
    L = kin.level
    ax0, ax1, ax2 = L[0, 1], L[1, 1], L[2, 1]
    fx0, fx1, fx2 = L[0, 0], L[1, 0], L[2, 0]
    wb, wr = m.mass.bogie_mass * m.g, m.mass.rocker_mass * m.g
    r = m.r
    for k in range(5):
        out[k] = 0.0
    fz = 0.0
    P = kin.position
    for w in range(6):
        s = 0 if w < 3 else 1
        c = kin.centres[w]
        cl, sl = np.cos(lam[w]), np.sin(lam[w])
        hd, up = kin.heading[w], kin.up[w]
        p0 = c[0] - r * (cl * up[0] - sl * hd[0])
        p1 = c[1] - r * (cl * up[1] - sl * hd[1])
        p2 = c[2] - r * (cl * up[2] - sl * hd[2])
        t0, t1, t2 = (
            f_t[w] * (cl * hd[0] + sl * up[0]),
            f_t[w] * (cl * hd[1] + sl * up[1]),
            f_t[w] * (cl * hd[2] + sl * up[2]),
        )
        F0, F1, F2 = force[w, 0], force[w, 1], force[w, 2]
        out[0] += _moment(c[0], c[1], c[2], F0, F1, F2, fx0, fx1, fx2, P[0], P[1], P[2]) + _moment(
            p0, p1, p2, t0, t1, t2, fx0, fx1, fx2, P[0], P[1], P[2]
        )
        R = kin.rocker_pivots[s]
        out[1 + s] += _moment(c[0], c[1], c[2], F0, F1, F2, ax0, ax1, ax2, R[0], R[1], R[2]) + _moment(
            p0, p1, p2, t0, t1, t2, ax0, ax1, ax2, R[0], R[1], R[2]
        )
        if w % 3 != 2:  # the bogie carries the front and middle wheels
            Q = kin.bogie_pivots[s]
            out[3 + s] += _moment(c[0], c[1], c[2], F0, F1, F2, ax0, ax1, ax2, Q[0], Q[1], Q[2]) + _moment(
                p0, p1, p2, t0, t1, t2, ax0, ax1, ax2, Q[0], Q[1], Q[2]
            )
        fz += F2 + t2
    for s in range(2):
        bc, rc = kin.bogie_cgs[s], kin.rocker_cgs[s]
        R, Q = kin.rocker_pivots[s], kin.bogie_pivots[s]
        out[0] += _moment(bc[0], bc[1], bc[2], 0.0, 0.0, -wb, fx0, fx1, fx2, P[0], P[1], P[2]) + _moment(
            rc[0], rc[1], rc[2], 0.0, 0.0, -wr, fx0, fx1, fx2, P[0], P[1], P[2]
        )
        out[1 + s] += _moment(bc[0], bc[1], bc[2], 0.0, 0.0, -wb, ax0, ax1, ax2, R[0], R[1], R[2]) + _moment(
            rc[0], rc[1], rc[2], 0.0, 0.0, -wr, ax0, ax1, ax2, R[0], R[1], R[2]
        )
        out[3 + s] += _moment(bc[0], bc[1], bc[2], 0.0, 0.0, -wb, ax0, ax1, ax2, Q[0], Q[1], Q[2])
    out[1] -= damp_left
    out[2] -= damp_right
    out[5] = fz - m.m_t * m.g


@kernel
def _damping(pb, q):
    """Rocker pivot damping torques d_p omega (N m; left, right), omega from the last step."""
    if pb.d_p <= 0.0:
        return 0.0, 0.0
    pitch, rocker = q[Q_PITCH], q[Q_ROCKER]
    return (
        pb.d_p * (pitch + rocker - pb.prev_rockers[0]) / pb.dt,
        pb.d_p * (pitch - rocker - pb.prev_rockers[1]) / pb.dt,
    )


@kernel
def frozen_angles_into(con, out):
    """sin, cos of each contact's rim angles back, front, valley into ``out`` (6, 6), once for
    all columns of a Jacobian (``frozen_forces_into``)."""
    for w in range(6):
        lb, lf, lv = con.angle_back[w], con.angle_front[w], con.angle_valley[w]
        out[w, 0], out[w, 1] = np.sin(lb), np.cos(lb)
        out[w, 2], out[w, 3] = np.sin(lf), np.cos(lf)
        out[w, 4], out[w, 5] = np.sin(lv), np.cos(lv)


@kernel
def frozen_forces_into(ter, m, kin, con, trig, k_e, out):
    """Contact forces (6, 3) with each contact's rim angle held, for the Jacobian (envelope
    theorem). A contact counts when it is within 5 mm of the ground, its force linear in the
    penetration (negative while clear): the Jacobian then sees a hanging wheel's ground coming,
    so a bogie or rocker with one wheel in the air is turned down onto it instead of being
    balanced on its other wheel alone. The two contacts share as in the scan
    (``split_two_contacts``). ``trig``: the angles' sin and cos (``frozen_angles_into``)."""
    r = m.r
    for w in range(6):
        active_b, active_f = con.gap_back[w] > -5e-3, con.gap_front[w] > -1e-6
        c, hd, up = kin.centres[w], kin.heading[w], kin.up[w]
        sb, cb, sf, cf = trig[w, 0], trig[w, 1], trig[w, 2], trig[w, 3]
        pen0 = _depth_at(ter, c, hd, up, r, sb, cb)
        pen1 = _depth_at(ter, c, hd, up, r, sf, cf)
        pen2 = _depth_at(ter, c, hd, up, r, trig[w, 4], trig[w, 5])
        two_a, two_b = split_two_contacts(pen0, pen1, pen2)
        pb = (two_a if active_f else pen0) if active_b else 0.0
        pf = two_b if active_f else 0.0
        fb, ff = tire_force(pb, k_e, m.tire_travel, m.rim_k), tire_force(pf, k_e, m.tire_travel, m.rim_k)
        for i in range(3):
            out[w, i] = fb * (cb * up[i] - sb * hd[i]) + ff * (cf * up[i] - sf * hd[i])


@kernel
def _depth_at(ter, c, hd, up, r, sb, cb):
    """The terrain's depth at the rim point of sin and cos ``sb``, ``cb`` of its angle, normal
    to the terrain (m; 0 off the map)."""
    pz = c[2] + r * (sb * hd[2] - cb * up[2])
    ground, n_z = height_and_nz(
        ter, c[0] + r * (sb * hd[0] - cb * up[0]), c[1] + r * (sb * hd[1] - cb * up[1])
    )
    d = (ground - pz) * n_z
    return 0.0 if np.isnan(d) else d


@kernel
def _config_of(pb, n, u, q):
    """The configuration of the unknowns u (roll, rocker L, rocker R, bogie L, bogie R[, z]) on the
    problem's base configuration: pitch is the mean of the two rockers' level-frame angles,
    the differential angle half their difference."""
    for k in range(Q_SIZE):
        q[k] = pb.q[k]
    q[Q_ROLL] = u[0]
    q[Q_PITCH] = 0.5 * (u[1] + u[2])
    q[Q_ROCKER] = 0.5 * (u[1] - u[2])
    q[Q_BOGIE_L] = u[3]
    q[Q_BOGIE_R] = u[4]
    if n == 6:
        q[Q_Z] = u[5]


@kernel
def _same_wheel(kin, w, centre, heading, up):
    """Whether wheel w of ``kin`` sits exactly at ``centre`` with ``heading`` and ``up`` (every
    coordinate equal; 0.0 and -0.0 count as equal)."""
    for i in range(3):
        if kin.centres[w, i] != centre[i] or kin.heading[w, i] != heading[i] or kin.up[w, i] != up[i]:
            return False
    return True


@kernel
def _contacts_into(m, ter, pb, ws, slot):
    """The six contacts (``contact.wheel_contact_into``) for the kinematics in ``ws.kin[slot]``
    into ``ws.con[slot]``, each wheel's scanned only if it moved: a wheel exactly where it was
    in this slot's last evaluation, or where it is in the current iterate's, has that contact
    already (within one settle the terrain, tire and k_e are fixed, and a contact depends on
    nothing else). A column of the Jacobian's difference quotients or a sweep along one bogie
    moves two or three wheels of six. (``ws.slot_fresh[slot]``: the slot holds an evaluation of this
    settle; the wheels it had are in ``ws.wheels_before``.)"""
    kin, con, c = ws.kin[slot], ws.con[slot], ws.slot
    before = ws.wheels_before
    for w in range(6):
        if ws.slot_fresh[slot] and _same_wheel(kin, w, before[0, w], before[1, w], before[2, w]):
            continue
        kc = ws.kin[c]
        if c != slot and ws.slot_fresh[c] and _same_wheel(kin, w, kc.centres[w], kc.heading[w], kc.up[w]):
            copy_wheel_contact(ws.con[c], con, w)
            continue
        wheel_contact_into(
            ter,
            kin.centres[w],
            kin.heading[w],
            kin.up[w],
            m.r,
            pb.k_e,
            m.tire_travel,
            m.rim_k,
            ws.scan,
            con,
            w,
        )
    ws.slot_fresh[slot] = 1


@kernel
def _evaluate(m, ter, pb, n, ws, slot, u):
    """Configuration, kinematics, contacts, re-limited tractive forces and balances at the
    unknowns u, into the work slot ``slot``."""
    q = ws.q[slot]
    _config_of(pb, n, u, q)
    kin, con, ft = ws.kin[slot], ws.con[slot], ws.ft[slot]
    for w in range(6):
        for i in range(3):
            ws.wheels_before[0, w, i] = kin.centres[w, i]
            ws.wheels_before[1, w, i] = kin.heading[w, i]
            ws.wheels_before[2, w, i] = kin.up[w, i]
    forward_kinematics_into(m, q, kin)
    _contacts_into(m, ter, pb, ws, slot)
    for w in range(6):
        fc = con.magnitude[w]
        ft[w] = min(max(pb.f_t[w], -(pb.mu[w] * fc + pb.f_r[w])), pb.mu[w] * fc - pb.f_r[w])
    d0, d1 = _damping(pb, q)
    residuals_into(m, kin, con.force, con.angle, ft, d0, d1, ws.res[slot])


@kernel
def _masked_into(res, u, state, lower, upper, n, out):
    """The balances, with a bound unknown's replaced by its distance from the bound."""
    for k in range(n):
        out[k] = u[k] - upper[k] if state[k] > 0 else (u[k] - lower[k] if state[k] < 0 else res[k])


@kernel
def _release(res, state, n):
    """Bound unknowns whose balance no longer pushes them outwards come free."""
    for k in range(n):
        if (state[k] > 0 and res[k] < 0.0) or (state[k] < 0 and res[k] > 0.0):
            state[k] = 0


@kernel
def _err_max(r, n):
    e = 0.0
    for k in range(n):
        e = max(e, abs(r[k] / _SCALE[k]))
    return e


@kernel
def _err_norm(r, n):
    e = 0.0
    for k in range(n):
        e += (r[k] / _SCALE[k]) ** 2
    return np.sqrt(e)


@kernel
def _limit(step, n):
    """Scale a step so that no unknown moves more than its ``_STEP_LIMIT``."""
    f = 1.0
    for k in range(n):
        f = min(f, _STEP_LIMIT[k] / max(abs(step[k]), 1e-300))
    for k in range(n):
        step[k] *= f


# -- the rescue: relaxation steps and sweeps ------------------------------------------------------


@kernel
def free_jacobian_top(ws, J, state, n, row_scale):
    """The balances' Jacobian ``J`` (rows divided by ``_SCALE`` when ``row_scale``) with the bound
    unknowns decoupled (-1 on their diagonal) into ``ws.lhs``, and the largest eigenvalue of its
    symmetric part, its eigenvector (zero on the bound unknowns) into ``ws.top_vector``: positive where
    the free linkage has an unstable mode."""
    A, S = ws.lhs, ws.square_work
    for i in range(n):
        for j in range(n):
            if state[i] == 0 and state[j] == 0:
                A[i, j] = J[i, j] / _SCALE[i] if row_scale else J[i, j]
            else:
                A[i, j] = -1.0 if i == j else 0.0
    for i in range(n):
        for j in range(n):
            S[i, j] = 0.5 * (A[i, j] + A[j, i])
    top = symmetric_top_eigen(S, n, ws.top_vector, ws.eigen_work)
    for i in range(n):
        if state[i] != 0:
            ws.top_vector[i] = 0.0
    return top


@kernel
def relaxation_step_into(ws, J, r, state, n, gain, out):
    """A shifted Newton step ``(sigma I - J) du = r`` (pseudo-transient continuation) for the free
    unknowns into ``out``, zero for the bound ones (the rows of ``J`` divided by ``_SCALE`` here,
    ``r`` already scaled). Where the
    mechanism is soft or unstable (a link about to tip: the Jacobian of its balances has an
    eigenvalue near or above zero) Newton's step is huge and least squares stalls at the
    smallest residual instead of a root; this step follows the links the way their moments turn
    them (a positive moment turns an unknown positive), by about r / sigma along a soft mode,
    onto the box if the root lies beyond it, and is Newton's step where the mechanism is stiff.
    The shift is the symmetric part's largest eigenvalue (if positive) plus ``gain`` times the
    largest balance (1/rad), so it vanishes as the balances do."""
    top = free_jacobian_top(ws, J, state, n, True)
    big = 0.0
    for i in range(n):
        out[i] = r[i] if state[i] == 0 else 0.0
        big = max(big, abs(out[i]))
    sigma = max(top, 0.0) + gain * big + 1e-9
    A = ws.lhs
    for i in range(n):
        for j in range(n):
            A[i, j] = (sigma if i == j else 0.0) - A[i, j]
    solve_in_place(A, out, n)
    for i in range(n):
        if state[i] != 0:
            out[i] = 0.0


@kernel
def _balance_along(m, ter, pb, n, ws, u, j, x):
    """Balance j at the unknowns u with unknown j set to x (scratch slot)."""
    old = u[j]
    u[j] = x
    _evaluate(m, ter, pb, n, ws, 2, u)
    u[j] = old
    return ws.res[2, j]


@kernel
def axis_sweep_into(m, ter, pb, n, ws, bisections=8, min_travel=1e-3):
    """One nonlinear Gauss-Seidel sweep over the free unknowns (``ws.unknowns``, ``ws.bound``, balances
    ``ws.res_now``) into ``ws.unknowns_sweep`` / ``ws.bound_sweep``: each in turn moves along its own axis,
    the way its balance pushes it, onto its bound when the balance still pushes outwards there
    (the bound then holds it), else to a root of its balance between (``bisections`` halvings),
    the unknowns before it already moved.

    Where Newton stalls - a link whose moment keeps its sign over its whole box (a bogie
    tipping on one wheel), a kink where a wheel loses its last load - each balance along its
    own axis still has a sign change or none, which bisection finds whatever the kinks."""
    u, st, res = ws.unknowns_sweep, ws.bound_sweep, ws.res_now
    for k in range(n):
        u[k], st[k] = ws.unknowns[k], ws.bound[k]
    for j in range(n):
        push = np.sign(res[j])
        bound = ws.upper[j] if push > 0 else ws.lower[j]
        if not (st[j] == 0 and push != 0 and np.isfinite(bound) and abs(bound - u[j]) > min_travel):
            continue
        before = u[j]
        if np.sign(_balance_along(m, ter, pb, n, ws, u, j, bound)) == push:
            u[j], st[j] = bound, int(push)
        else:
            a, b = u[j], bound  # the balance pushes at a and has reversed at b
            for _ in range(bisections):
                mid = 0.5 * (a + b)
                if np.sign(_balance_along(m, ter, pb, n, ws, u, j, mid)) == push:
                    a = mid
                else:
                    b = mid
            u[j] = 0.5 * (a + b)
        if u[j] != before and j + 1 < n:  # the later unknowns see these balances
            _evaluate(m, ter, pb, n, ws, 2, u)
            for k in range(n):
                res[k] = ws.res[2, k]


@kernel
def _push_along(m, ter, pb, n, ws, t):
    """The moment along the direction ``ws.direction`` at ``ws.unknowns_sweep`` + t d (scratch slot)."""
    u = ws.unknowns_try
    for k in range(n):
        u[k] = ws.unknowns_sweep[k] + t * ws.direction[k]
    _evaluate(m, ter, pb, n, ws, 2, u)
    s = 0.0
    for k in range(n):
        s += ws.res[2, k] * ws.direction[k]
    return s


@kernel
def mode_sweep_into(m, ter, pb, n, ws, res, bisections=8, min_travel=1e-3):
    """Along the unstable mode (the eigenvector of the largest eigenvalue of the symmetric part of
    the free unknowns' Jacobian ``ws.jacobian``, if positive) at ``ws.unknowns_sweep`` with balances ``res``:
    moved the way the moment along it pushes, onto the first bound on that line if the push
    still holds there (that bound engaged), else bisected (``bisections`` halvings) to where it
    vanishes; in place in ``ws.unknowns_sweep`` / ``ws.bound_sweep``. Returns True if it moved.

    A linkage with an unstable mode (rear wheels wedged against the two walls of terrain_V's
    slot; eigenvalues 0.9-1.6 N m/rad) tips as a whole: the sweep along each unknown's own axis
    cannot follow it, and the relaxation steps' trust region stops them where the linearised
    mode bends."""
    st = ws.bound_sweep
    top = free_jacobian_top(ws, ws.jacobian, st, n, False)
    g = 0.0
    for k in range(n):
        g += (res[k] if st[k] == 0 else 0.0) * ws.top_vector[k]
    first, t_max = -1, np.inf
    for k in range(n):
        dk = np.sign(g) * ws.top_vector[k]
        ws.direction[k] = dk
        if dk > 1e-12:
            reach = (ws.upper[k] - ws.unknowns_sweep[k]) / dk
        elif dk < -1e-12:
            reach = (ws.lower[k] - ws.unknowns_sweep[k]) / dk
        else:
            reach = np.inf
        if first < 0 or reach < t_max:
            first, t_max = k, reach
    if not (top > 0.0 and g != 0.0 and np.isfinite(t_max) and t_max > min_travel):
        return False
    if _push_along(m, ter, pb, n, ws, t_max) > 0.0:
        for k in range(n):
            ws.unknowns_sweep[k] = min(
                max(ws.unknowns_sweep[k] + t_max * ws.direction[k], ws.lower[k]), ws.upper[k]
            )
        st[first] = int(np.sign(ws.direction[first]))
    else:
        a, b = 0.0, t_max
        for _ in range(bisections):
            mid = 0.5 * (a + b)
            if _push_along(m, ter, pb, n, ws, mid) > 0.0:
                a = mid
            else:
                b = mid
        for k in range(n):
            ws.unknowns_sweep[k] = ws.unknowns_sweep[k] + 0.5 * (a + b) * ws.direction[k]
    return True


# -- the solve ------------------------------------------------------------------------------------


@kernel
def _jacobian_into(m, ter, pb, n, ws, needs_fd, h=1e-7):
    """``ws.jacobian``: the balances' Jacobian at the current iterate, from the contact forces with
    each contact's rim angle frozen (envelope theorem, forward differences of ``h``); with
    ``needs_fd`` from one-sided difference quotients of the full scan instead, towards each
    moment (the way the unknown will move: at a kink, a wheel losing its last load, that is the
    slope that matters)."""
    c = ws.slot
    kin, con, ft = ws.kin[c], ws.con[c], ws.ft[c]
    frozen_angles_into(con, ws.trig_j)
    frozen_forces_into(ter, m, kin, con, ws.trig_j, pb.k_e, ws.force_j)
    d0, d1 = _damping(pb, ws.q[c])
    residuals_into(m, kin, ws.force_j, con.angle, ft, d0, d1, ws.res_base)
    u = ws.unknowns_try
    for j in range(n):
        for k in range(n):
            u[k] = ws.unknowns[k]
        u[j] += h
        _config_of(pb, n, u, ws.q_j)
        forward_kinematics_into(m, ws.q_j, ws.kin_j)
        frozen_forces_into(ter, m, ws.kin_j, con, ws.trig_j, pb.k_e, ws.force_j)
        d0, d1 = _damping(pb, ws.q_j)
        residuals_into(m, ws.kin_j, ws.force_j, con.angle, ft, d0, d1, ws.res_j)
        for i in range(n):
            ws.jacobian[i, j] = (ws.res_j[i] - ws.res_base[i]) / h
    if needs_fd:
        res = ws.res[c]
        for j in range(n):
            h_fd = -1e-6 if res[j] < 0.0 else 1e-6
            for k in range(n):
                u[k] = ws.unknowns[k]
            u[j] += h_fd
            _evaluate(m, ter, pb, n, ws, 2, u)
            for i in range(n):
                ws.jacobian[i, j] = (ws.res[2, i] - res[i]) / h_fd


@kernel
def _newton_step_into(ws, n):
    """The damped Newton (Levenberg-Marquardt) step at the current iterate into ``ws.newton_step``: a
    bound unknown's row of the Jacobian is its distance from the bound."""
    J, A, b, r = ws.square_work, ws.lhs, ws.newton_step, ws.masked_res
    big = 0.0
    for i in range(n):
        for j in range(n):
            J[i, j] = (1.0 if i == j else 0.0) if ws.bound[i] != 0 else ws.jacobian[i, j]
            big = max(big, abs(J[i, j]))
    lam = 1e-12 * (1.0 + big)
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += J[k, i] * r[k]
        b[i] = -s
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += J[k, i] * J[k, j]
            A[i, j] = s + (lam if i == j else 0.0)
    solve_in_place(A, b, n)
    _limit(b, n)


#: The line search: at most this many trials, halving the step each time ...
_LINE_SEARCH_TRIES = 8
#: ... and below this fraction of the Newton step the trial is taken whatever its norm.
_MIN_ALPHA = 0.02
#: A full step that leaves more than this share of the merit: Newton does not see the true
#: slope (difference quotients next time).
_SLOPE_SEEN = 0.8
#: A full step that leaves less than this share: keep its Jacobian (chord steps).
_CHORD_GAIN = 0.5


@kernel
def _finish_into(m, ter, pb, n, ws, out, best_err, iters):
    """The solution into ``out``: the last iterate, or the best one (smallest largest balance)
    where the solve failed; converged or held at a rate bound; the bogies at their stops."""
    u, lower, upper, state, r = ws.unknowns, ws.lower, ws.upper, ws.bound, ws.masked_res
    tol = pb.tol
    c = ws.slot
    _release(ws.res[c], state, n)
    _masked_into(ws.res[c], u, state, lower, upper, n, r)
    if pb.active and _err_max(r, n) >= tol and best_err < _err_max(r, n):
        for k in range(n):
            u[k], state[k] = ws.best_unknowns[k], ws.best_bound[k]
        t = 1 - c
        _evaluate(m, ter, pb, n, ws, t, u)
        ws.slot = c = t
        _release(ws.res[c], state, n)
        _masked_into(ws.res[c], u, state, lower, upper, n, r)
    solved = _err_max(r, n) < tol
    rate_bound = False
    for k in range(n):
        at_stop = (state[k] > 0 and ws.stop_hi[k]) or (state[k] < 0 and ws.stop_lo[k])
        rate_bound = rate_bound or (state[k] != 0 and not at_stop)
    out.rate_limited = 1 if (solved and rate_bound) else 0
    out.converged = 1 if (solved and not rate_bound) else 0
    out.iterations = iters
    for k in range(Q_SIZE):
        out.q[k] = ws.q[c, k]
    for k in range(6):
        out.residual[k] = ws.res[c, k] if k < n else np.nan
        out.tractive[k] = ws.ft[c, k]
    # A bogie at a stop: held there, or left exactly on it (released there because the balance
    # came out at the stop's angle).
    for s in range(2):
        k = 3 + s
        if (state[k] > 0 and ws.stop_hi[k]) or (state[k] < 0 and ws.stop_lo[k]):
            out.at_stop[s] = state[k]
        elif u[k] >= stops_of(m, s)[1] - 1e-12:
            out.at_stop[s] = 1
        elif u[k] <= stops_of(m, s)[0] + 1e-12:
            out.at_stop[s] = -1
        else:
            out.at_stop[s] = 0


@kernel
def _line_search(m, ter, pb, n, ws, merit, rescue, shift, needs_fd, full_steps):
    """The backtracking line search on ``ws.newton_step`` from the iterate in slot ``ws.slot`` whose
    balances' scaled 2-norm is ``merit``: halved up to ``_LINE_SEARCH_TRIES`` times until the
    norm falls (taken anyway below ``_MIN_ALPHA``); in a rescue a failed full step is replaced
    by the relaxation step ``ws.relax_step`` (whose ``shift`` it adapts). The accepted trial becomes
    the iterate (``ws.slot`` its slot). Returns (needs_fd, full_steps, shift) for the next
    iteration, unchanged when no trial was accepted."""
    u, lower, upper, state = ws.unknowns, ws.lower, ws.upper, ws.bound
    r_try, step = ws.masked_res_try, ws.newton_step
    tol = pb.tol
    forced = False
    for k in range(n):
        ws.bound_old[k] = state[k]
    alpha = 1.0
    t = 1 - ws.slot
    for _ in range(_LINE_SEARCH_TRIES):
        for k in range(n):
            raw = u[k] + alpha * step[k]
            ws.bound_try[k] = 1 if raw > upper[k] else (-1 if raw < lower[k] else state[k])
            ws.unknowns_try[k] = min(max(raw, lower[k]), upper[k])
        _evaluate(m, ter, pb, n, ws, t, ws.unknowns_try)
        res_t = ws.res[t]
        for k in range(n):  # a bound the trial engaged whose balance pushes back inwards does not hold it
            if ws.bound_try[k] != state[k]:
                if (ws.bound_try[k] > 0 and res_t[k] < 0.0) or (ws.bound_try[k] < 0 and res_t[k] > 0.0):
                    ws.bound_try[k] = 0
        _masked_into(res_t, ws.unknowns_try, ws.bound_try, lower, upper, n, r_try)
        e_try = _err_norm(r_try, n)
        if e_try < merit or alpha < _MIN_ALPHA or forced:
            # Newton that needs damping, or whose full step gains less than a fifth, is not
            # seeing the true slope: use difference quotients of the full scan next time.
            needs_fd = alpha < 1.0 or e_try > _SLOPE_SEEN * merit
            full_steps = alpha >= 1.0 and e_try < _CHORD_GAIN * merit
            if forced:
                shift = _relaxation_shift(ws, n, shift, tol)
            for k in range(n):
                u[k], state[k] = ws.unknowns_try[k], ws.bound_try[k]
            ws.slot = t
            return needs_fd, full_steps, shift
        if rescue:
            for k in range(n):
                step[k] = ws.relax_step[k]
            forced = True
        else:
            alpha *= 0.5
    return needs_fd, full_steps, shift


@kernel
def _relaxation_shift(ws, n, shift, tol):
    """The next relaxation step's shift multiplier after the trial ``ws.unknowns_try`` of one: a step
    whose outcome the linearisation missed by more than half the change it predicted makes the
    next one 4x shorter; one it predicted lets the next grow back (a trust region on the
    shift)."""
    u, r, r_try = ws.unknowns, ws.masked_res, ws.masked_res_try
    miss = change = 0.0
    for i in range(n):
        if ws.bound_old[i] == 0 and ws.bound_try[i] == 0:
            pred = r[i]
            for j in range(n):
                pred += ws.jacobian[i, j] * (ws.unknowns_try[j] - u[j])
            miss = max(miss, abs(r_try[i] - pred) / _SCALE[i])
            change = max(change, abs(pred - r[i]) / _SCALE[i])
    return 4.0 * shift if miss > 0.5 * change + tol else max(1.0, 0.5 * shift)


@kernel
def _rescue_sweeps(m, ter, pb, n, ws, along_mode):
    """A rescue of an unsolved problem: a sweep along each unknown's axis (``axis_sweep_into``)
    and, with ``along_mode``, along an unstable mode (``mode_sweep_into``: no axis follows a
    linkage tipping as a whole). True when the sweeps moved the iterate (then evaluated into
    the other slot, ``ws.slot``, its bounds released)."""
    u, state, c = ws.unknowns, ws.bound, ws.slot
    for k in range(n):
        ws.res_now[k] = ws.res[c, k]
    axis_sweep_into(m, ter, pb, n, ws)
    if along_mode:
        _evaluate(m, ter, pb, n, ws, 2, ws.unknowns_sweep)
        for k in range(n):
            ws.res_now[k] = ws.res[2, k]
        mode_sweep_into(m, ter, pb, n, ws, ws.res_now)
    moved = False
    for k in range(n):
        moved = moved or ws.unknowns_sweep[k] != u[k] or ws.bound_sweep[k] != state[k]
    if moved:
        for k in range(n):
            u[k], state[k] = ws.unknowns_sweep[k], ws.bound_sweep[k]
        t = 1 - c
        _evaluate(m, ter, pb, n, ws, t, u)
        ws.slot = t
        _release(ws.res[t], state, n)
    return moved


@kernel
def _start_unknowns(m, pb, n, ws):
    """The unknowns ``ws.unknowns`` (roll, the left and right rockers' level-frame angles, the bogie
    angles [, the body height]) from the problem's configuration, and their bounds
    ``ws.lower``/``ws.upper``: ``max_change`` either side, the bogies' mechanical stops where
    they are the nearer bound (``ws.stop_lo``/``ws.stop_hi`` say which)."""
    u, lower, upper = ws.unknowns, ws.lower, ws.upper
    q0 = pb.q
    u[0], u[1], u[2], u[3], u[4] = (
        q0[Q_ROLL],
        q0[Q_PITCH] + q0[Q_ROCKER],
        q0[Q_PITCH] - q0[Q_ROCKER],
        q0[Q_BOGIE_L],
        q0[Q_BOGIE_R],
    )
    if n == 6:
        u[5] = q0[Q_Z]
    for k in range(n):
        box = pb.max_change if k < 5 else np.inf
        lower[k], upper[k] = u[k] - box, u[k] + box
        ws.stop_lo[k], ws.stop_hi[k] = 0, 0
    for k in (3, 4):  # the bogie stops bound the bogie unknowns where they are the nearer bound
        lo_stop, hi_stop = stops_of(m, k - 3)
        ws.stop_lo[k] = 1 if lower[k] <= lo_stop else 0
        ws.stop_hi[k] = 1 if upper[k] >= hi_stop else 0
        lower[k] = max(lower[k], lo_stop)
        upper[k] = min(upper[k], hi_stop)
    for k in range(n):
        u[k] = min(max(u[k], lower[k]), upper[k])


@kernel
def settle_into(m, ter, pb, ws, out):
    """Solve one settle problem ``pb`` (``PROBLEM_T``) into ``out`` (``RESULT_T``); the final
    contacts are ``ws.con[ws.slot]``.

    Newton's method on the balances with a backtracking line search on their scaled 2-norm;
    the Jacobian from the frozen-angle contact forces (``_jacobian_into``), kept from the last
    iteration (chord steps) while full Newton steps keep succeeding, and taken by difference
    quotients of the full scan where the frozen one fails to give descent (a contact on a
    terrain crease). Solved means every free unknown's balance below ``tol`` N m (the vertical
    force within 10 ``tol`` N) and every bound unknown pushed into its bound.

    Newton heads for where its linearisation vanishes: a link whose moment keeps its sign over
    its whole box (a bogie tipping on one wheel) draws it to the moment's extremum instead, and
    at a kink the line search stalls. A problem unsolved after ``max_iter`` iterations gets a
    sweep along each unknown's own axis (``axis_sweep_into``) and ``max_iter`` more iterations,
    up to ``rescues`` times (from the second time on also a sweep along an unstable mode,
    ``mode_sweep_into``); in those iterations a full Newton step that does not lower the
    residual is replaced by a relaxation step (``relaxation_step_into``). A bound engaged during
    the line search whose balance pushes back inwards there is released at once (else it hides
    its balance from the merit and the next iteration steps back: a cycle). Where the solve
    fails, the best iterate (smallest largest balance) is returned, not the last.
    """
    n = 6 if pb.with_height else 5
    max_iter = pb.max_iter
    tol = pb.tol
    u, lower, upper, state = ws.unknowns, ws.lower, ws.upper, ws.bound
    _start_unknowns(m, pb, n, ws)
    ws.slot = 0
    for k in range(_N_SLOTS):
        ws.slot_fresh[k] = 0
    _evaluate(m, ter, pb, n, ws, 0, u)
    # Unknowns starting on a bound (a bogie left on its stop last step) hold there while their
    # balance pushes outwards.
    for k in range(n):
        state[k] = 1 if u[k] >= upper[k] else (-1 if u[k] <= lower[k] else 0)
    _release(ws.res[0], state, n)
    iters = 0
    needs_fd = False
    full_steps = False
    rescue = False
    shift = 1.0  # the relaxation step's shift multiplier
    best_err = np.inf
    for k in range(n):
        ws.best_unknowns[k], ws.best_bound[k] = u[k], state[k]
    going = bool(pb.active)
    r, r_try = ws.masked_res, ws.masked_res_try
    for it in range((1 + pb.rescues) * max_iter):
        if not going:
            break
        c = ws.slot
        _release(ws.res[c], state, n)
        if it > 0 and it % max_iter == 0:
            _masked_into(ws.res[c], u, state, lower, upper, n, r)
            if _err_max(r, n) < tol:
                break
            if _rescue_sweeps(m, ter, pb, n, ws, it // max_iter >= 2):
                c = ws.slot
                full_steps = needs_fd = False
            rescue = True
        _masked_into(ws.res[c], u, state, lower, upper, n, r)
        err = _err_max(r, n)
        if err < best_err:
            best_err = err
            for k in range(n):
                ws.best_unknowns[k], ws.best_bound[k] = u[k], state[k]
        merit = _err_norm(r, n)
        if err < tol:
            break
        iters += 1
        if it == 0 or needs_fd or not full_steps:
            _jacobian_into(m, ter, pb, n, ws, needs_fd)
        _newton_step_into(ws, n)
        if rescue:
            for k in range(n):
                r_try[k] = r[k] / _SCALE[k]
            relaxation_step_into(ws, ws.jacobian, r_try, state, n, 10.0 * shift, ws.relax_step)
            _limit(ws.relax_step, n)
        needs_fd, full_steps, shift = _line_search(
            m, ter, pb, n, ws, merit, rescue, shift, needs_fd, full_steps
        )
    _finish_into(m, ter, pb, n, ws, out, best_err, iters)
