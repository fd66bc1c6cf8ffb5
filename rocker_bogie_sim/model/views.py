"""Batched Python views of the contact and settle kernels, for tests, benchmarks and the CLI.

Each view takes arrays with any leading shape (wheels, rovers or poses), loops the one-rover
kernel of ``contact.py`` or ``settle.py`` over them in a small compiled batch function, and
hands back arrays of that shape. The simulator and the look-ahead never call them: they run the
kernels on their own records.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from .contact import (
    CONTACT_T,
    SCAN_T,
    ContactScan,
    TireContact,
    bekker,
    effective_stiffness_of,
    lobe_credits_into,
    refine_peak,
    rim_scan_into,
    sin_cos_table,
    static_forces_into,
    wheel_contact_into,
)
from .jit import kernel
from .kinematics import Configuration
from .mass import MassProperties
from .params import VehicleParams
from .records import model_record
from .settle import PROBLEM_T, RESULT_T, WORK_T, free_jacobian_top, relaxation_step_into, settle_into
from .surface import gradient_at
from .terrain import Terrain

if TYPE_CHECKING:  # pragma: no cover
    from .kinematics import Kinematics

__all__ = [
    "rim_points",
    "scan_contacts",
    "StaticForces",
    "static_contact_forces",
    "tire_contact_forces",
    "bekker_sinkage_resistance",
    "effective_stiffness",
    "lobe_credits",
    "refine_peaks",
    "settle_problems",
    "Equilibrium",
    "settle",
    "relaxation_step",
    "unstable_mode",
]


# -- contact ------------------------------------------------------------------------------------


def rim_points(
    centre: np.ndarray, heading: np.ndarray, up: np.ndarray, r: float, beta: np.ndarray
) -> np.ndarray:
    """World points on the rim, Eq. 2.10 in the wheel plane (m): centre + r (sin(beta) h -
    cos(beta) u). centre, heading, up: (..., 3); beta: (..., k) or (k,) rad. Returns (..., k, 3)."""
    sb, cb = np.sin(beta)[..., None], np.cos(beta)[..., None]
    return centre[..., None, :] + r * (sb * heading[..., None, :] - cb * up[..., None, :])


@kernel
def _scan_batch(ter, centres, headings, ups, r, beta, sin_cos, refine, out, normals):
    for k in range(centres.shape[0]):
        rim_scan_into(ter, centres[k], headings[k], ups[k], r, beta, sin_cos, refine, out[k])
        gx, gy = gradient_at(ter, out[k, 2], out[k, 3])
        nrm = np.sqrt(gx * gx + gy * gy + 1.0)
        normals[k, 0], normals[k, 1], normals[k, 2] = -gx / nrm, -gy / nrm, 1.0 / nrm


def scan_contacts(
    terrain: Terrain,
    centre: np.ndarray,
    heading: np.ndarray,
    up: np.ndarray,
    r: float,
    step: float = np.radians(1.0),
    half_range: float = np.pi / 2,
    refine: int = 30,
) -> ContactScan:
    """Each tire's lowest rim point against the terrain (kernel ``rim_scan_into``), batched over
    the wheels' leading shape (...): samples every ``step`` over +/- ``half_range``, refined."""
    centre = np.asarray(centre, float)
    shape = centre.shape[:-1]
    n = int(np.ceil(2 * half_range / step)) + 1
    beta = np.linspace(-half_range, half_range, n)
    flat = [
        np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), centre.shape).reshape(-1, 3))
        for a in (centre, heading, up)
    ]
    out = np.empty((flat[0].shape[0], 6))
    normals = np.empty((flat[0].shape[0], 3))
    _scan_batch(terrain.arrays, *flat, float(r), beta, sin_cos_table(beta), int(refine), out, normals)
    return ContactScan(
        out[:, 0].reshape(shape),
        out[:, 1].reshape(shape),
        out[:, 2:5].reshape(shape + (3,)),
        normals.reshape(shape + (3,)),
        out[:, 5].reshape(shape) > 0.5,
    )


@dataclass(frozen=True)
class StaticForces:
    """Ground reactions of the vehicle at rest, brakes on (Sec. 3.1); arrays (..., 6), N."""

    vertical_load: np.ndarray  # vertical component of each wheel's ground reaction
    normal_force: np.ndarray  # f_c: component along the contact normal (contact -> wheel centre)
    tractive_force: np.ndarray  # f_s: along the tire's rolling direction (Eq. 3.11 generalised)
    lateral_force: np.ndarray  # along the axle (left positive)
    weight: float  # m_t g

    @property
    def stable(self) -> np.ndarray:
        """True where no wheel would have to pull on the ground (every vertical load >= 0)."""
        return np.all(self.vertical_load >= -1e-9 * self.weight, -1)


@kernel
def _static_batch(mr, g, kins, points, angles, out):
    for b in range(kins.shape[0]):
        static_forces_into(mr, g, kins[b], points[b], angles[b], out[b])


def _kin_records(kin: "Kinematics"):
    from .kinematics import KIN_T

    shape = kin.position.shape[:-1]
    n = int(np.prod(shape, dtype=int))
    recs = np.zeros(n, KIN_T).view(np.recarray)
    for name, arr in (
        ("position", kin.position),
        ("level", kin.level_frame),
        ("body", kin.body_frame),
        ("rocker_pivots", kin.rocker_pivots),
        ("bogie_pivots", kin.bogie_pivots),
        ("rocker_cgs", kin.rocker_cgs),
        ("bogie_cgs", kin.bogie_cgs),
        ("centres", kin.wheel_centres),
        ("heading", kin.wheel_heading),
        ("up", kin.wheel_up),
        ("axle", kin.wheel_axle),
    ):
        recs[name] = np.asarray(arr).reshape((n,) + recs[name].shape[1:])
    return recs, shape


def static_contact_forces(kin: "Kinematics", mass: "MassProperties", g: float) -> StaticForces:
    """Exact static ground reactions at rest (kernel ``static_forces_into``) of a placement's
    kinematics (its ``contact_points`` and ``contact_angles`` set), batched."""
    recs, shape = _kin_records(kin)
    n = recs.shape[0]
    out = np.empty((n, 4, 6))
    _static_batch(
        mass.record,
        float(g),
        recs,
        np.ascontiguousarray(np.asarray(kin.contact_points).reshape(n, 6, 3)),
        np.ascontiguousarray(np.asarray(kin.contact_angles, float).reshape(n, 6)),
        out,
    )
    out = out.reshape(shape + (4, 6))
    return StaticForces(out[..., 0, :], out[..., 1, :], out[..., 2, :], out[..., 3, :], mass.total * g)


@kernel
def contacts_batch(ter, centres, headings, ups, r, k_e, travel, k_rim, sc, con):
    for k in range(centres.shape[0]):
        wheel_contact_into(
            ter, centres[k], headings[k], ups[k], r, k_e[k], travel, k_rim, sc, con[k // 6], k % 6
        )


def tire_contact_forces(
    terrain: Terrain,
    centre: np.ndarray,
    heading: np.ndarray,
    up: np.ndarray,
    r: float,
    k_e,
    travel: float | None = None,
    k_rim: float = 0.0,
) -> TireContact:
    """Contact force of each tire from its compression (kernel ``wheel_contact_into``, Eq.
    4.9-4.11), batched over the wheels' leading shape (...). ``k_e`` (N/m) broadcasts to it;
    ``travel`` and ``k_rim``: the rim bearing past the tire's travel (``tire_force``)."""
    centre = np.asarray(centre, float)
    shape = centre.shape[:-1]
    flat = [
        np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), centre.shape).reshape(-1, 3))
        for a in (centre, heading, up)
    ]
    n = flat[0].shape[0]
    ke = np.ascontiguousarray(np.broadcast_to(np.asarray(k_e, float), shape).reshape(-1))
    con = np.zeros((n + 5) // 6, CONTACT_T).view(np.recarray)
    sc = np.zeros(1, SCAN_T).view(np.recarray)[0]
    contacts_batch(
        terrain.arrays,
        *flat,
        float(r),
        ke,
        np.inf if travel is None else float(travel),
        float(k_rim),
        sc,
        con,
    )
    out = {}
    for name in CONTACT_T.names:
        a = np.asarray(con[name])
        a = a.reshape((-1,) + a.shape[2:])[:n]
        out[name] = a.reshape(shape + a.shape[1:])
    out["off_map"] = out["off_map"] != 0
    return TireContact(**out)


def bekker_sinkage_resistance(load, r: float, w_t: float, bekker_params: tuple[float, float, float]):
    """Sinkage y_s (m) and rolling resistance f_r (N) for wheel loads ``load`` (N, any shape) on
    Bekker soil (n, k_c, k_phi in lb, in): kernel ``bekker``."""
    load = np.asarray(load, float)
    out = np.empty((2, load.size))
    _bekker_batch(
        np.ascontiguousarray(load.reshape(-1)), float(r), float(w_t), *map(float, bekker_params), out
    )
    return out[0].reshape(load.shape), out[1].reshape(load.shape)


@kernel
def _bekker_batch(load, r, w_t, n, k_c, k_phi, out):
    for k in range(load.size):
        out[0, k], out[1, k] = bekker(load[k], r, w_t, n, k_c, k_phi)


@kernel
def _stiffness_batch(load, r, w_t, k_w, n, k_c, k_phi, out):
    for k in range(load.size):
        out[k] = effective_stiffness_of(load[k], r, w_t, k_w, n, k_c, k_phi)


def effective_stiffness(
    load, r: float, w_t: float, k_w: float, bekker_params: tuple[float, float, float] | None
):
    """Effective tire-ground stiffness (N/m) at wheel loads ``load`` (N): kernel
    ``effective_stiffness_of``; ``bekker_params`` None for rock."""
    load = np.asarray(load, float)
    n, k_c, k_phi = (np.nan, 0.0, 0.0) if bekker_params is None else bekker_params
    out = np.empty(load.size)
    _stiffness_batch(
        np.ascontiguousarray(load.reshape(-1)),
        float(r),
        float(w_t),
        float(k_w),
        float(n),
        float(k_c),
        float(k_phi),
        out,
    )
    return out.reshape(load.shape)


@kernel
def _credits(pen, sc):
    return lobe_credits_into(pen, sc)


def lobe_credits(pen: np.ndarray) -> list[tuple[int, float]]:
    """Penetration (m) credited to every lobe of one rim's profile ``pen`` (n <= N_SCAN,), as
    (sample index of its peak, credit): kernel ``lobe_credits_into``."""
    pen = np.ascontiguousarray(np.asarray(pen, float))
    sc = np.zeros(1, SCAN_T).view(np.recarray)[0]
    count = _credits(pen, sc)
    return [(int(sc.credit_k[i]), float(sc.credit[i])) for i in range(count)]


@kernel
def _refine_batch(values, k, beta, max_excess, out):
    for i in range(values.shape[0]):
        out[0, i], out[1, i] = refine_peak(values[i], k[i], beta, max_excess)


def refine_peaks(values: np.ndarray, k: np.ndarray, beta: np.ndarray, max_excess: float = np.inf):
    """Refined peak values and angles (kernel ``refine_peak``) of profiles ``values`` (N, n) at
    their samples ``k`` (N,) over the angles ``beta`` (n,) rad."""
    values = np.ascontiguousarray(np.asarray(values, float).reshape(-1, np.shape(values)[-1]))
    out = np.empty((2, values.shape[0]))
    _refine_batch(
        values,
        np.ascontiguousarray(np.asarray(k, np.int64).reshape(-1)),
        np.ascontiguousarray(np.asarray(beta, float)),
        float(max_excess),
        out,
    )
    return out[0], out[1]


# -- settle -------------------------------------------------------------------------------------


@kernel
def _settle_batch(m, ter, problems, results, contacts, work):
    for b in range(problems.shape[0]):
        ws = work[b % work.shape[0]]
        settle_into(m, ter, problems[b], ws, results[b])
        contacts[b] = ws.con[ws.slot]


def settle_problems(model, terrain, problems: np.ndarray):
    """Solve settle problems (an array with ``PROBLEM_T``'s fields) for the ``MODEL_T`` record
    ``model`` on ``terrain``; returns (the solutions: ``RESULT_T``'s fields as arrays, the
    flags bool; the ``CONTACT_T`` array of the final contacts)."""
    pb = np.zeros(len(problems), PROBLEM_T).view(np.recarray)
    for name in PROBLEM_T.names:
        pb[name] = problems[name]
    results = np.zeros(pb.shape[0], RESULT_T).view(np.recarray)
    contacts = np.zeros(pb.shape[0], CONTACT_T).view(np.recarray)
    work = np.zeros(1, WORK_T).view(np.recarray)
    _settle_batch(model, terrain.arrays, pb, results, contacts, work)
    out = {name: np.array(results[name]) for name in RESULT_T.names}
    out["converged"], out["rate_limited"] = out["converged"] != 0, out["rate_limited"] != 0
    return SimpleNamespace(**out), contacts


@dataclass(frozen=True)
class Equilibrium:
    """Result of the quasi-static adjustment, batched (B,)."""

    config: Configuration
    contact: TireContact
    residual: (
        np.ndarray
    )  # (B, 5 or 6): roll, rocker L, rocker R, bogie L, bogie R moments (N m) [, vertical force (N)]
    converged: np.ndarray  # bool (B,): balanced, no rate bound holding
    at_stop: np.ndarray  # (B, 2) int: -1 at stop_min, +1 at stop_max, 0 free (left, right bogie)
    iterations: np.ndarray  # (B,)
    tractive: np.ndarray  # (B, 6) tractive forces used (re-limited by friction)
    rate_limited: np.ndarray  # bool (B,): balanced except for unknowns held at their ``max_change`` bound


def settle(
    p: VehicleParams,
    mass: MassProperties,
    terrain: Terrain,
    cfg: Configuration,
    k_e,
    f_t,
    mu,
    f_r,
    *,
    prev_rockers=None,
    dt=None,
    d_p: float = 0.0,
    with_height: bool = False,
    tol: float = 1e-6,
    max_iter: int = 8,
    rescues: int = 10,
    active=None,
    max_change=None,
) -> Equilibrium:
    """The quasi-static adjustment (kernel ``settle_into``) of B configurations ``cfg`` (B,) with
    the effective stiffness ``k_e`` (B,) N/m, tractive forces ``f_t``, friction ``mu`` and
    resistance ``f_r`` (B, 6); the rockers' level-frame angles of the last step
    ``prev_rockers`` (B, 2) rad and its ``dt`` (B,) s for the pivot damping ``d_p``;
    ``max_change`` (rad, scalar or (B,)) how far an angle may move (None: no box)."""
    B = cfg.shape[0]
    pb = np.zeros(B, PROBLEM_T).view(np.recarray)
    pb.q = cfg.to_array()
    pb.k_e = np.broadcast_to(np.asarray(k_e, float), (B,))
    pb.f_t, pb.mu, pb.f_r = (np.broadcast_to(np.asarray(a, float), (B, 6)) for a in (f_t, mu, f_r))
    pb.prev_rockers = (
        0.0 if prev_rockers is None else np.broadcast_to(np.asarray(prev_rockers, float), (B, 2))
    )
    pb.dt = 1.0 if dt is None else np.broadcast_to(np.asarray(dt, float), (B,))
    pb.d_p, pb.with_height, pb.tol, pb.max_iter, pb.rescues = d_p, with_height, tol, max_iter, rescues
    pb.max_change = np.inf if max_change is None else np.broadcast_to(np.asarray(max_change, float), (B,))
    pb.active = 1 if active is None else np.broadcast_to(np.asarray(active, bool), (B,))
    res, con = settle_problems(model_record(p, mass), terrain, pb)
    n = 6 if with_height else 5
    return Equilibrium(
        Configuration.from_array(res.q),
        TireContact.from_records(con),
        np.array(res.residual[:, :n]),
        np.array(res.converged),
        np.array(res.at_stop),
        np.array(res.iterations),
        np.array(res.tractive),
        np.array(res.rate_limited),
    )


@kernel
def _relax_one(J, r, state, n, gain, ws, out):
    relaxation_step_into(ws, J, r, state, n, gain, out)


def relaxation_step(J: np.ndarray, r: np.ndarray, bound: np.ndarray, gain: float = 10.0) -> np.ndarray:
    """The relaxation step (kernel ``relaxation_step_into``) for one (n, n) Jacobian of balances
    (rows already scaled), balances ``r`` (n,) and the ``bound`` unknowns (n,) bool."""
    n = len(r)
    J6, r6, out = np.zeros((6, 6)), np.zeros(6), np.zeros(6)
    J6[:n, :n], r6[:n] = J, r
    state = np.zeros(6, np.int64)
    state[:n] = np.asarray(bound, bool)
    ws = np.zeros(1, WORK_T).view(np.recarray)[0]
    _relax_one(J6, r6, state, n, float(gain), ws, out)
    return out[:n]


@kernel
def _top_one(J, state, n, ws):
    top = free_jacobian_top(ws, J, state, n, False)
    return top, ws.top_vector.copy()


def unstable_mode(J: np.ndarray, bound: np.ndarray) -> tuple[float, np.ndarray]:
    """The largest eigenvalue of the symmetric part of the free unknowns' Jacobian (the bound
    ones decoupled) and its unit eigenvector (zero on the bound unknowns): what
    ``mode_sweep_into`` follows where the eigenvalue is positive."""
    n = J.shape[0]
    J6 = np.zeros((6, 6))
    J6[:n, :n] = J
    state = np.zeros(6, np.int64)
    state[:n] = np.asarray(bound, bool)
    ws = np.zeros(1, WORK_T).view(np.recarray)[0]
    top, vec = _top_one(J6, state, n, ws)
    return float(top), vec[:n]
