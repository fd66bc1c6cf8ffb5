"""Placement of the six wheels on the terrain (thesis Sec. 2.3), and steering iterated with it
(Sec. 2.2).

``place_into`` is the kernel (one rover); ``place_batch``, ``place`` and ``steer_and_place`` its
Python view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, PlacementError
from .contact import ContactScan, rim_scan_into, sin_cos_table
from .jit import kernel
from .kinematics import (
    KIN_T,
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
    Configuration,
    Kinematics,
    contact_xy_level,
    forward_kinematics_into,
)
from .linalg import solve_in_place
from .mass import MassProperties, mass_properties
from .params import VehicleParams
from .records import model_record
from .steering import SteeringSolution, ackerman_pivot_x, quasi_ackerman
from .surface import gradient_at, height_at
from .terrain import Terrain

__all__ = [
    "Placement",
    "place",
    "place_batch",
    "steer_and_place",
    "PLACE_T",
    "place_into",
    "PLACE_OK",
    "PLACE_OFF_MAP",
    "PLACE_NO_CONVERGENCE",
    "PLACE_STOP",
    "PLACE_BETA",
    "PLACE_TOLERANCE",
    "PLACE_ITERATIONS",
]

PLACE_OK, PLACE_OFF_MAP, PLACE_NO_CONVERGENCE, PLACE_STOP = range(4)
_REASONS = ("", "off_map", "no_convergence", "stop")
#: m: a placement has converged when every tire's clearance is below this (``place_into``'s tol).
PLACE_TOLERANCE = 1e-9
#: Levenberg-Marquardt iterations a placement may take (``place_into``'s max_iter).
PLACE_ITERATIONS = 60
#: The placement scan: every degree over the lower half of the rim.
PLACE_BETA = np.linspace(-np.pi / 2, np.pi / 2, int(np.ceil(np.pi / np.radians(1.0))) + 1)
#: sin and cos of PLACE_BETA, for every scan.
PLACE_SIN_COS = sin_cos_table(PLACE_BETA)

#: A placement's scratch and result: the configuration ``q``, its kinematics, per wheel the scan
#: (clearance m, contact angle rad, contact point x, y, z m, off map) and the terrain normal.
PLACE_T = np.dtype(
    [
        ("q", "f8", (Q_SIZE,)),
        ("kin", KIN_T),
        ("scan", "f8", (6, 6)),
        ("normal", "f8", (6, 3)),
        ("q_try", "f8", (Q_SIZE,)),
        ("scan_try", "f8", (6, 6)),
        ("normal_try", "f8", (6, 3)),
        ("kin_j", KIN_T),
        ("J", "f8", (6, 6)),
        ("A", "f8", (6, 6)),
        ("b", "f8", (6,)),
        ("g", "f8", (6,)),
        ("reason", "i8"),
        ("residual", "f8"),
        ("iterations", "i8"),
    ]
)

_UNKNOWNS = (Q_Z, Q_ROLL, Q_PITCH, Q_ROCKER, Q_BOGIE_L, Q_BOGIE_R)


@kernel
def stops_of(m, side):
    """The bogie joint's stops (rad) on ``side`` (0 left, 1 right): the vehicle's, or +/- pi
    (none) where the fault ``<bogie>.stop=broken`` has broken them."""
    if m.stop_broken[side]:
        return -np.pi, np.pi
    return m.stop_min, m.stop_max


@kernel
def _set_unknowns(q, v):
    q[Q_Z], q[Q_ROLL], q[Q_PITCH], q[Q_ROCKER], q[Q_BOGIE_L], q[Q_BOGIE_R] = (
        v[0],
        v[1],
        v[2],
        v[3],
        v[4],
        v[5],
    )


@kernel
def _scan_all(m, ter, q, kin, scan, normal):
    """Kinematics at q and each tire's lowest rim point (``rim_scan_into``) with the terrain's
    normal there; returns (any tire off the map, max |clearance| with NaN as inf)."""
    forward_kinematics_into(m, q, kin)
    off = False
    worst = 0.0
    for w in range(6):
        rim_scan_into(
            ter, kin.centres[w], kin.heading[w], kin.up[w], m.r, PLACE_BETA, PLACE_SIN_COS, 30, scan[w]
        )
        gx, gy = gradient_at(ter, scan[w, 2], scan[w, 3])
        nrm = np.sqrt(gx * gx + gy * gy + 1.0)
        normal[w, 0], normal[w, 1], normal[w, 2] = -gx / nrm, -gy / nrm, 1.0 / nrm
        off = off or scan[w, 5] > 0.5
        c = scan[w, 0]
        worst = max(worst, np.inf if np.isnan(c) else abs(c))
    return off, worst


#: m: the step of the clearances' difference quotients in ``_clearance_jacobian_into``.
_FD_STEP = 1e-7
#: Backtracking halvings of the damped Newton step before it gives up on descent ...
_BACKTRACKS = 12
#: ... and then this fraction of the step is taken anyway, so a kink does not freeze it.
_KINK_STEP = 0.05


@kernel
def _initial_guess(m, ter, ws):
    """The first guess of the unknowns in ``ws.q``: the nominal footprint levelled on the
    terrain heights under the six axles (the links straight). True when a height is off the map
    (the guess is then level at z 0)."""
    q = ws.q
    forward_kinematics_into(m, q, ws.kin)
    h = ws.g
    for w in range(6):
        h[w] = height_at(ter, ws.kin.centres[w, 0], ws.kin.centres[w, 1])
    front, rear = (h[0] + h[3]) / 2.0, (h[2] + h[5]) / 2.0
    v = ws.b
    v[0] = (h[0] + h[1] + h[2] + h[3] + h[4] + h[5]) / 6.0 + m.ride_height
    v[1] = np.arctan2((h[0] + h[1] + h[2]) / 3.0 - (h[3] + h[4] + h[5]) / 3.0, m.track)
    v[2] = -np.arctan2(front - rear, m.axles_x[0] - m.axles_x[2])
    v[3] = v[4] = v[5] = 0.0
    off0 = not (np.isfinite(v[0]) and np.isfinite(v[1]) and np.isfinite(v[2]))
    if off0:
        v[0] = v[1] = v[2] = 0.0
    _set_unknowns(q, v)
    return off0


@kernel
def _clearance_jacobian_into(m, ws):
    """``ws.J`` (6, 6): each contact point's clearance by each unknown, the rim angle held
    (envelope theorem: dp_z - grad(h) . dp_xy), by forward differences of ``_FD_STEP``."""
    q, qt, hh = ws.q, ws.q_try, _FD_STEP
    for j in range(6):
        for k in range(Q_SIZE):
            qt[k] = q[k]
        qt[_UNKNOWNS[j]] += hh
        forward_kinematics_into(m, qt, ws.kin_j)
        kj = ws.kin_j
        for w in range(6):
            sb, cb = np.sin(ws.scan[w, 1]), np.cos(ws.scan[w, 1])
            dx = (kj.centres[w, 0] + m.r * (sb * kj.heading[w, 0] - cb * kj.up[w, 0]) - ws.scan[w, 2]) / hh
            dy = (kj.centres[w, 1] + m.r * (sb * kj.heading[w, 1] - cb * kj.up[w, 1]) - ws.scan[w, 3]) / hh
            dz = (kj.centres[w, 2] + m.r * (sb * kj.heading[w, 2] - cb * kj.up[w, 2]) - ws.scan[w, 4]) / hh
            gx, gy = -ws.normal[w, 0] / ws.normal[w, 2], -ws.normal[w, 1] / ws.normal[w, 2]
            ws.J[w, j] = dz - (gx * dx + gy * dy)


@kernel
def _damped_step_into(ws, norm, step):
    """The Levenberg-Marquardt step (6,) into ``step``: (J^T J + lambda I) step = -J^T c, lambda
    growing with the largest clearance ``norm`` (m) up to 1 mm."""
    lam = 1e-12 + 1e-6 * min(norm, 1e-3)
    for i in range(6):
        s = 0.0
        for k in range(6):
            c = ws.scan[k, 0]
            s += ws.J[k, i] * (0.0 if np.isnan(c) else c)
        ws.b[i] = -s
        for j in range(6):
            s = 0.0
            for k in range(6):
                s += ws.J[k, i] * ws.J[k, j]
            ws.A[i, j] = s + (lam if i == j else 0.0)
    solve_in_place(ws.A, ws.b, 6)
    for k in range(6):
        step[k] = ws.b[k]


@kernel
def _backtrack(m, ter, ws, step, norm):
    """Backtracking: the largest of 1, 1/2, 1/4, ... of ``step`` that lowers the largest
    clearance below ``norm`` becomes the iterate (``ws.q``, its scan and normals). Returns
    (accepted, part of a tire off the map there)."""
    q, qt = ws.q, ws.q_try
    alpha = 1.0
    for _ in range(_BACKTRACKS):
        for k in range(Q_SIZE):
            qt[k] = q[k]
        for k in range(6):
            qt[_UNKNOWNS[k]] = q[_UNKNOWNS[k]] + alpha * step[k]
        off_t, n_try = _scan_all(m, ter, qt, ws.kin_j, ws.scan_try, ws.normal_try)
        if n_try < norm:
            for k in range(Q_SIZE):
                q[k] = qt[k]
            for w in range(6):
                for k in range(6):
                    ws.scan[w, k] = ws.scan_try[w, k]
                for k in range(3):
                    ws.normal[w, k] = ws.normal_try[w, k]
            return True, off_t
        alpha *= 0.5
    return False, False


@kernel
def _place_result(m, ws, tol, off0, it):
    """``ws.residual`` (the largest clearance, m), ``ws.iterations`` and ``ws.reason``: off the
    map, not converged, a bogie beyond a mechanical stop, or PLACE_OK."""
    q = ws.q
    res = 0.0
    off = off0
    for w in range(6):
        c = ws.scan[w, 0]
        res = np.inf if (np.isnan(c) or res == np.inf) else max(res, abs(c))
        off = off or ws.scan[w, 5] > 0.5
    ws.residual, ws.iterations = res, it
    if off:
        ws.reason = PLACE_OFF_MAP
    elif res > max(tol * 10, 1e-7):
        ws.reason = PLACE_NO_CONVERGENCE
    elif (
        q[Q_BOGIE_L] < stops_of(m, 0)[0] - 1e-12
        or q[Q_BOGIE_L] > stops_of(m, 0)[1] + 1e-12
        or q[Q_BOGIE_R] < stops_of(m, 1)[0] - 1e-12
        or q[Q_BOGIE_R] > stops_of(m, 1)[1] + 1e-12
    ):
        ws.reason = PLACE_STOP
    else:
        ws.reason = PLACE_OK


@kernel
def place_into(m, ter, x, y, yaw, steering, tol, max_iter, ws):
    """Place one rover at the planar pose (x, y, yaw) (m, rad) with the given steering (6,): find
    z, roll, body pitch, the rocker and both bogie angles so that all six tires touch the
    terrain (Sec. 2.3). Result in ``ws`` (``PLACE_T``): ``q``, ``kin``, ``scan``, and
    ``reason`` (PLACE_OK, or why there is no placement), ``residual`` (max |clearance|, m).

    Six unknowns, six contact conditions: the lowest point of each tire (``rim_scan_into``,
    Eq. 2.9-2.10) must lie on the terrain. Solved by damped Newton (Levenberg-Marquardt) with
    an envelope-theorem Jacobian: moving a tire's contact point by dp changes its clearance by
    dp_z - grad(h) . dp_xy. This replaces the thesis's five nested loops (wheel two's contact
    angle, theta_12, wheel three, wheel four's shift, roll), which stop at 0.01 rad and
    0.01-0.015 m tolerances and can oscillate; here every clearance is below ``tol`` (1e-9 m)
    at convergence and the differential, the equal roll of all links and the pose hold exactly
    by construction. Like the thesis, it does not return a placement with a wheel in the air:
    where the bogie angle it needs lies beyond a mechanical stop, or part of a tire lies off
    the map, ``reason`` says so.
    """
    q = ws.q
    for k in range(Q_SIZE):
        q[k] = 0.0
    q[Q_X], q[Q_Y], q[Q_YAW] = x, y, yaw
    for w in range(6):
        q[Q_STEER + w] = steering[w]
    off0 = _initial_guess(m, ter, ws)
    off, norm = _scan_all(m, ter, q, ws.kin, ws.scan, ws.normal)
    bad = off0 or off
    it = 0
    step = np.empty(6)
    for it in range(1, max_iter + 1):
        norm = 0.0
        if not bad:
            for w in range(6):
                c = ws.scan[w, 0]
                norm = max(norm, 0.0 if np.isnan(c) else abs(c))
        if bad or not norm > tol:
            break
        _clearance_jacobian_into(m, ws)
        _damped_step_into(ws, norm, step)
        accepted, off_t = _backtrack(m, ter, ws, step, norm)
        if accepted:
            bad = bad or off_t
        else:
            # No descent: take a plain small Newton step so a kink does not freeze it.
            for k in range(6):
                q[_UNKNOWNS[k]] += _KINK_STEP * step[k]
            off_s, _ = _scan_all(m, ter, q, ws.kin, ws.scan, ws.normal)
            bad = bad or off_s
    forward_kinematics_into(m, q, ws.kin)
    _place_result(m, ws, tol, off0, it)


# -- the batched Python view ----------------------------------------------------------------------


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


@kernel
def _place_batch(m, ter, x, y, yaw, steering, tol, max_iter, ws):
    for b in range(x.shape[0]):
        place_into(m, ter, x[b], y[b], yaw[b], steering[b], tol, max_iter, ws[b])


def place_batch(
    p: VehicleParams,
    terrain: Terrain,
    x,
    y,
    yaw,
    *,
    steering=None,
    tol: float = PLACE_TOLERANCE,
    max_iter: int = PLACE_ITERATIONS,
    mass: MassProperties | None = None,
) -> Placement:
    """Place B rovers (kernel ``place_into``); x, y, yaw (m, rad) and steering (..., 6) broadcast."""
    mass = mass or mass_properties(p)
    shape = np.broadcast_shapes(
        np.shape(x), np.shape(y), np.shape(yaw), () if steering is None else np.shape(steering)[:-1]
    )
    n = int(np.prod(shape, dtype=int))
    flat = lambda a: np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), shape).reshape(n))  # noqa: E731
    st = (
        np.zeros((n, 6))
        if steering is None
        else np.ascontiguousarray(np.broadcast_to(np.asarray(steering, float), shape + (6,)).reshape(n, 6))
    )
    ws = np.zeros(n, PLACE_T).view(np.recarray)
    _place_batch(
        model_record(p, mass), terrain.arrays, flat(x), flat(y), flat(yaw), st, float(tol), int(max_iter), ws
    )
    cfg = Configuration.from_array(ws.q.reshape(shape + (Q_SIZE,)))
    scan = ws.scan.reshape(shape + (6, 6))
    contact = ContactScan(
        scan[..., 0].copy(),
        scan[..., 1].copy(),
        scan[..., 2:5].copy(),
        ws.normal.reshape(shape + (6, 3)).copy(),
        scan[..., 5] > 0.5,
    )
    kin = Kinematics.from_records(ws.kin, shape, contact_points=contact.point, contact_angles=contact.angle)
    reason = np.array([_REASONS[int(k)] for k in ws.reason], dtype=object).reshape(shape)
    residual = ws.residual.reshape(shape).copy()
    return Placement(cfg, kin, contact, reason == "", reason, residual, int(ws.iterations.max(initial=0)))


def place(
    p: VehicleParams, terrain: Terrain, x: float, y: float, yaw: float = 0.0, *, steering=None, **kw
) -> Placement:
    """Place one rover; raise PlacementError (naming the reason) where no placement exists."""
    for name, v in (("x", x), ("y", y), ("yaw", yaw)):
        if not np.isfinite(v):
            raise ParameterError(name, v, "must be a finite number")
    res = place_batch(p, terrain, x, y, yaw, steering=steering, **kw)
    if not res.ok:
        why = str(res.reason)
        x0, x1, y0, y1 = terrain.bounds
        if why == "off_map":
            msg = (
                f"no placement at (x={x:g}, y={y:g}, yaw={yaw:g}): part of a tire lies off the map "
                f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]"
            )
        elif why == "stop":
            c = res.config
            detail = ", ".join(f"{n} = {float(getattr(c, n)):.4f} rad" for n in ("bogie_left", "bogie_right"))
            msg = (
                f"no placement at (x={x:g}, y={y:g}, yaw={yaw:g}) with all six wheels on the ground: "
                f"it needs {detail}, beyond the mechanical stops [{p.stop_min:g}, {p.stop_max:g}] rad"
            )
        else:
            msg = (
                f"no placement at (x={x:g}, y={y:g}, yaw={yaw:g}): solver did not converge "
                f"(max clearance error {float(res.residual):.3g} m after {res.iterations} iterations)"
            )
        raise PlacementError(msg)
    return res


def steer_and_place(
    p: VehicleParams,
    terrain: Terrain,
    x: float,
    y: float,
    yaw: float,
    *,
    speed: float = 0.0,
    yaw_rate: float = 0.0,
    passes: int | None = None,
    angle_tol: float = 1e-7,
    **kw,
) -> tuple[Placement, SteeringSolution]:
    """Quasi-Ackerman steering and placement together, as the thesis iterates them (Sec. 2.2).

    Steering angles are first found from the axle positions (the 2-D analysis), the rover is
    placed with them, and the steering is recomputed from the actual contact points and
    contact angles, and so on. The thesis stops after two placements (``passes=2``); by
    default this iterates until no steering angle moves by more than ``angle_tol`` rad (at
    most 20 placements), so the returned angles are those of the returned contacts.
    """
    from .kinematics import forward_kinematics

    mass = kw.pop("mass", None) or mass_properties(p)
    kin0 = forward_kinematics(p, Configuration.make(x, y, 0.0, yaw), mass)
    xy = contact_xy_level(kin0)
    sol = quasi_ackerman(xy, speed, yaw_rate, wheel_radius=p.r, pivot_x=ackerman_pivot_x(p, xy[..., 0]))
    res = place(p, terrain, x, y, yaw, steering=sol.angles, mass=mass, **kw)
    limit = 20 if passes is None else passes
    for _ in range(max(limit - 1, 0)):
        xy = contact_xy_level(res.kinematics, res.contact.point)
        new = quasi_ackerman(
            xy,
            speed,
            yaw_rate,
            wheel_radius=p.r,
            pivot_x=ackerman_pivot_x(p, xy[..., 0]),
            contact_angles=res.contact.angle,
        )
        moved = float(np.abs(new.angles - sol.angles).max())
        if passes is None and moved <= angle_tol:
            return res, sol
        sol = new
        res = place(p, terrain, x, y, yaw, steering=sol.angles, mass=mass, **kw)
    return res, sol
