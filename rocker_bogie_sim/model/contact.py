"""Tire-terrain contact: the circumference scan (Eq. 2.9-2.10) and static contact forces (Sec. 3.1).

A tire is a circle of radius r in its wheel plane (tire width neglected, assumption 2),
rigid for kinematics (assumption 1). Its rim point at angle beta (rad, 0 at the bottom,
positive towards the wheel's heading) is ``c + r (sin(beta) h - cos(beta) u)`` with h the
heading and u the wheel's "up" (the vehicle's level-frame z after roll). The contact is the
rim point that penetrates the terrain most (Eq. 2.10's Delta Y_max), found by a scan over
the lower half of the rim and refined by a parabola through the three best samples; its
beta is the contact angle lambda of Fig. 2.3 (positive when the contact is ahead of the
bottom, i.e. on an up-slope).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .terrain import Terrain

if TYPE_CHECKING:  # pragma: no cover
    from .kinematics import Kinematics
    from .mass import MassProperties

__all__ = ["ContactScan", "scan_contacts", "rim_points", "StaticForces", "static_contact_forces"]


def rim_points(centre: np.ndarray, heading: np.ndarray, up: np.ndarray, r: float, beta: np.ndarray) -> np.ndarray:
    """World points on the rim, Eq. 2.10 in the wheel plane (m).

    centre, heading, up: (..., 3); beta: (..., k) or (k,) rad. Returns (..., k, 3).
    """
    sb, cb = np.sin(beta)[..., None], np.cos(beta)[..., None]
    return centre[..., None, :] + r * (sb * heading[..., None, :] - cb * up[..., None, :])


@dataclass(frozen=True)
class ContactScan:
    """Per-wheel result of a rim scan; every array has the wheels' leading shape (...)."""

    clearance: np.ndarray  # m: lowest rim point height above the terrain (negative = penetration)
    angle: np.ndarray  # rad: contact angle lambda (beta of that point)
    point: np.ndarray  # (..., 3) m: the rim point (the contact point when clearance is 0)
    terrain_normal: np.ndarray  # (..., 3): upward terrain normal under the contact
    off_map: np.ndarray  # bool: part of the scanned rim lies off the map


def scan_contacts(terrain: Terrain, centre: np.ndarray, heading: np.ndarray, up: np.ndarray, r: float,
                  step: float = np.radians(1.0), half_range: float = np.pi / 2, refine: int = 30) -> ContactScan:
    """Find each tire's contact by scanning its rim (Eq. 2.9-2.10), vectorised over (...).

    The thesis scans the lower half in 15 steps of pi/15. Here the rim is sampled every
    ``step`` (1 degree) and the best sample is refined by ``refine`` golden-section steps
    within one sample either side, so a contact on a crease of the triangulated terrain (where
    the clearance has a kink a parabola would miss) is found to micrometres or better.
    """
    n = int(np.ceil(2 * half_range / step)) + 1
    beta = np.linspace(-half_range, half_range, n)
    pts = rim_points(centre, heading, up, r, beta)  # (..., n, 3)
    clear = pts[..., 2] - terrain.height(pts[..., 0], pts[..., 1])  # (..., n)
    off = np.isnan(clear).any(-1)
    clear_f = np.where(np.isnan(clear), np.inf, clear)
    k = np.argmin(clear_f, -1)
    best_b = beta[k]
    best_c = np.take_along_axis(clear_f, k[..., None], -1)[..., 0]

    def clearance_at(b):
        pt = rim_points(centre, heading, up, r, b[..., None])[..., 0, :]
        return pt[..., 2] - terrain.height(pt[..., 0], pt[..., 1])

    if refine > 0:
        db = beta[1] - beta[0]
        lo = np.maximum(best_b - db, -half_range)
        hi = np.minimum(best_b + db, half_range)
        gr = 0.5 * (np.sqrt(5.0) - 1.0)
        b1, b2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
        f1, f2 = clearance_at(b1), clearance_at(b2)
        with np.errstate(invalid="ignore"):
            for _ in range(refine):
                left = f1 < f2  # the minimum lies in [lo, b2]; else in [b1, hi]
                hi = np.where(left, b2, hi)
                lo = np.where(left, lo, b1)
                nb1 = np.where(left, hi - gr * (hi - lo), b2)
                nb2 = np.where(left, b1, lo + gr * (hi - lo))
                fp = clearance_at(np.where(left, nb1, nb2))
                f1, f2 = np.where(left, fp, f2), np.where(left, f1, fp)
                b1, b2 = nb1, nb2
        # (the loop above keeps f1 = clearance(b1), f2 = clearance(b2))
        bm = np.where(f1 < f2, b1, b2)
        fm = np.minimum(f1, f2)
        better = np.isfinite(fm) & (fm < best_c)
        best_b = np.where(better, bm, best_b)
        best_c = np.where(better, fm, best_c)
    point = rim_points(centre, heading, up, r, best_b[..., None])[..., 0, :]
    clearance = np.where(off, np.nan, best_c)
    normal = terrain.normal(point[..., 0], point[..., 1])
    return ContactScan(clearance, best_b, point, normal, off)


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


def static_contact_forces(kin: "Kinematics", mass: "MassProperties", g: float) -> StaticForces:
    """Exact static solve of the six ground reactions at rest (replaces Eq. 3.8-3.10).

    As the thesis assumes (assumption 10, Fig. 3.6), each wheel's ground reaction is vertical:
    the braked tire's friction cancels the horizontal part of the normal force, so the static
    tractive force is f_s = f_c tan(lambda) (Eq. 3.11). The six vertical loads V_i then follow
    exactly from six equilibrium equations: on each side, no moment about the bogie pivot
    (bogie wheels and bogie weight) and none about the rocker pivot (all three wheels, rocker
    and bogie weights): the hinges are frictionless (assumption 27) and the differential
    transmits no torque because the body's centre of gravity lies on the pivot axis
    (assumption 19); plus vertical force balance (sum V_i = m_t g) and no moment about the
    level frame's forward axis (roll). The thesis's Eq. 3.8-3.10 solve the same balance in
    the side plane with f_yL = m_B g / (2 cos theta_x) and drop small terms; on flat ground
    both give the same loads.

    The reported normal force is the reaction's component along the contact normal (from
    the contact to the wheel centre), f_c = V (z . n_c); tractive and lateral forces are its
    components along the rim tangent and the axle.
    """
    centres, points = kin.wheel_centres, kin.contact_points
    shape = centres.shape[:-2]
    ez = np.array([0.0, 0.0, 1.0])
    axis = kin.level_frame[..., :, 1]  # pivot axis (level frame y), (..., 3)
    fwd = kin.level_frame[..., :, 0]
    origin = kin.position
    # For a vertical force F ez at p, its moment about an axis a through o is ((p - o) x ez) . a
    # = (p - o) . (ez x a).
    ez_x_axis = np.cross(ez, axis)
    ez_x_fwd = np.cross(ez, fwd)
    A = np.zeros(shape + (6, 6))
    rhs = np.zeros(shape + (6,))
    m_b, m_r = mass.bogie.mass, mass.rocker.mass
    for s, (f, m, rr) in enumerate(((0, 1, 2), (3, 4, 5))):
        P = kin.rocker_pivots[..., s, :]
        Q = kin.bogie_pivots[..., s, :]
        cg_b = kin.bogie_cgs[..., s, :]
        cg_r = kin.rocker_cgs[..., s, :]
        row_b, row_r = 2 * s, 2 * s + 1
        for w in (f, m):
            A[..., row_b, w] = np.einsum("...i,...i->...", points[..., w, :] - Q, ez_x_axis)
        rhs[..., row_b] = m_b * g * np.einsum("...i,...i->...", cg_b - Q, ez_x_axis)
        for w in (f, m, rr):
            A[..., row_r, w] = np.einsum("...i,...i->...", points[..., w, :] - P, ez_x_axis)
        rhs[..., row_r] = g * (m_b * np.einsum("...i,...i->...", cg_b - P, ez_x_axis)
                               + m_r * np.einsum("...i,...i->...", cg_r - P, ez_x_axis))
    A[..., 4, :] = 1.0
    rhs[..., 4] = mass.total * g
    A[..., 5, :] = np.einsum("...wi,...i->...w", points - origin[..., None, :], ez_x_fwd)
    link_cgs = np.concatenate([kin.bogie_cgs, kin.rocker_cgs], -2)
    link_m = np.array([m_b, m_b, m_r, m_r])
    rhs[..., 5] = g * np.einsum("...ki,...i,k->...", link_cgs - origin[..., None, :], ez_x_fwd, link_m)
    V = np.linalg.solve(A, rhs[..., None])[..., 0]
    n_c = (centres - points) / np.linalg.norm(centres - points, axis=-1, keepdims=True)
    # Rim tangent in the rolling direction at the contact: rotate the contact normal by +90
    # degrees in the wheel plane: t = cos(l) h + sin(l) u for contact angle l.
    lam = kin.contact_angles[..., None]
    tangent = np.cos(lam) * kin.wheel_heading + np.sin(lam) * kin.wheel_up
    return StaticForces(
        vertical_load=V,
        normal_force=V * n_c[..., 2],
        tractive_force=V * tangent[..., 2],
        lateral_force=V * kin.wheel_axle[..., 2],
        weight=mass.total * g,
    )
