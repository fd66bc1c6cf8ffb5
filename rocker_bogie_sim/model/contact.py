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


# -- Bekker sand: sinkage and rolling resistance, Eq. 3.17 (corrected), and stiffness, Eq. 3.23-3.24 --

_N_PER_LB = 4.4482216152605
_M_PER_IN = 0.0254


def bekker_sinkage_resistance(load, r: float, w_t: float, bekker: tuple[float, float, float]):
    """Wheel sinkage y_s (m) and rolling resistance f_r (N) on Bekker soil, Eq. 3.17 as corrected.

    In Bekker's units (W wheel load in lb, b = w_t tire width and D = 2r diameter in inches,
    k_c, k_phi the soil moduli in lb/in^(n+1) and lb/in^(n+2), n the sinkage exponent; thesis
    ref. [9] pp. 240, 437-439; modeling-notes.md Sec. 2):

        y_s = (3 W / ((3 - n)(k_c + b k_phi) sqrt(D)))^(2 / (2n + 1))
        R   = (3 W)^((2n+2)/(2n+1)) / ((3 - n)^((2n+2)/(2n+1)) (n + 1) (k_c + b k_phi)^(1/(2n+1)) D^((n+1)/(2n+1)))

    For n = 1.1, k_c = 0.1, k_phi = 3.9 these are the thesis's printed constants 1.313, 4.877,
    0.656 and 0.3125. Inputs and outputs are SI; the conversion happens here only. ``load``
    broadcasts; a load <= 0 gives no sinkage and no resistance.
    """
    n, k_c, k_phi = bekker
    W = np.maximum(np.asarray(load, float), 0.0) / _N_PER_LB
    b = w_t / _M_PER_IN
    D = 2.0 * r / _M_PER_IN
    k = k_c + b * k_phi
    y_s_in = (3.0 * W / ((3.0 - n) * k * np.sqrt(D))) ** (2.0 / (2.0 * n + 1.0))
    e = (2.0 * n + 2.0) / (2.0 * n + 1.0)
    R_lb = (3.0 * W) ** e / ((3.0 - n) ** e * (n + 1.0) * k ** (1.0 / (2.0 * n + 1.0)) * D ** ((n + 1.0) / (2.0 * n + 1.0)))
    return y_s_in * _M_PER_IN, R_lb * _N_PER_LB


def effective_stiffness(load, r: float, w_t: float, k_w: float, bekker: tuple[float, float, float] | None):
    """Effective tire-ground stiffness (N/m), Eq. 3.23-3.24: tire and soil springs in series.

    Rock is rigid (assumption 15): k_e = k_w. On sand the soil stiffness is the secant
    k_s = f_c / y_s of Bekker's sinkage at the load, and k_e = k_s k_w / (k_s + k_w).
    """
    load = np.asarray(load, float)
    if bekker is None:
        return np.full(load.shape, float(k_w))
    y_s, _ = bekker_sinkage_resistance(load, r, w_t, bekker)
    with np.errstate(divide="ignore", invalid="ignore"):
        k_s = np.where(y_s > 0, load / np.where(y_s > 0, y_s, 1.0), np.inf)
    return np.where(np.isfinite(k_s), k_s * k_w / (k_s + k_w), float(k_w))


# -- contact forces from tire compression, Eq. 4.9-4.11 -------------------------------------------

@dataclass(frozen=True)
class TireContact:
    """Contact of each tire from its compression into the terrain; arrays (..., 6) unless noted.

    ``force`` is the combined contact force on the wheel (..., 6, 3), N, along the radius
    through the wheel centre; ``point`` is where its line meets the rim (..., 6, 3).
    """

    force: np.ndarray
    magnitude: np.ndarray  # f_c, N
    angle: np.ndarray  # lambda, rad (Eq. 4.11)
    point: np.ndarray
    normal: np.ndarray  # unit, contact -> centre
    compression: np.ndarray  # m: the larger of the back and front Delta Y_max (>= 0)
    compression_back: np.ndarray
    compression_front: np.ndarray
    angle_back: np.ndarray
    angle_front: np.ndarray
    off_map: np.ndarray  # bool
    gap_back: np.ndarray  # m: raw largest penetration of the back half (negative = clear of the ground)
    gap_front: np.ndarray
    angle_valley: np.ndarray  # rad: lowest rim point between the two contacts

    @property
    def in_contact(self) -> np.ndarray:
        return self.magnitude > 0.0


def _parabola_vertex(f_minus, f_0, f_plus, valid, reach: float):
    """Vertex (value, offset s in samples) of the parabola through three consecutive samples,
    its offset clipped to ``reach`` samples (the value is the parabola's there); the middle
    sample itself where there is no concave parabola (not ``valid``: an end of the scan; a
    flat or convex triple)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        denom = f_minus - 2.0 * f_0 + f_plus
        ok = valid & (denom < -1e-15) & np.isfinite(denom)
        s = np.where(ok, np.clip(0.5 * (f_minus - f_plus) / np.where(ok, denom, -1.0), -reach, reach), 0.0)
        excess = np.where(ok, 0.5 * s * (f_plus - f_minus + s * denom), 0.0)
    return f_0 + excess, s


def _rim_sag(r: float, beta: np.ndarray) -> float:
    """How far (m) a rim of radius r rises above the chord over two sample steps of ``beta``:
    the most a smooth peak between samples exceeds the best sample (unbounded for r = 0)."""
    return 2.0 * r * (1.0 - np.cos(beta[1] - beta[0])) if r > 0 else np.inf


def _refine_peak(values: np.ndarray, k: np.ndarray, beta: np.ndarray, max_excess: float = np.inf):
    """Peak value and angle at sample k (a local maximum), refined by parabolas.

    The parabola through k and its neighbours puts the vertex s samples from k (|s| <= 1/2).
    Alone it jumps when the best sample passes to a neighbour of an asymmetric profile, as
    the two triples then give two different vertices. The estimate is therefore a blend of
    the vertex at k and that of the neighbour on the vertex's side, weighted 1 - |s| and |s|:
    at the hand-over (|s| = 1/2) both samples give the same mean of the same two vertices,
    and where the side changes (s = 0) the neighbour's weight is zero, so value and angle are
    continuous as the profile moves. The value may rise above the best sample by at most
    ``max_excess`` (clipped): at a terrain edge the profile has a kink, where a parabola
    would invent a peak (by several millimetres at a drop); a smooth peak between two samples
    never rises more than the rim's own sag over a sample step.
    """
    n = values.shape[-1]
    f = np.take_along_axis(values, np.clip(k[..., None] + np.arange(-2, 3), 0, n - 1), -1)  # samples k-2 .. k+2
    fk = f[..., 2]
    p_k, s = _parabola_vertex(f[..., 1], fk, f[..., 3], (k >= 1) & (k <= n - 2), 0.5)
    up = s >= 0
    side = np.clip(np.where(up, k + 1, k - 1), 0, n - 1)
    p_s, s_s = _parabola_vertex(np.where(up, fk, f[..., 0]), np.where(up, f[..., 3], f[..., 1]),
                                np.where(up, f[..., 4], fk), (side >= 1) & (side <= n - 2), 1.0)
    t = np.where(np.isfinite(p_s), np.abs(s), 0.0)
    p_s = np.where(t > 0, p_s, 0.0)
    with np.errstate(invalid="ignore"):
        peak = np.minimum((1.0 - t) * p_k + t * p_s, fk + max_excess)
    peak = np.where(np.isfinite(fk), peak, fk)
    db = beta[1] - beta[0]
    return peak, (1.0 - t) * (beta[k] + s * db) + t * (beta[side] + s_s * db)


def split_two_contacts(p_a, p_b, valley):
    """Penetrations (m) credited to two rim contacts A and B with the lowest penetration
    ``valley`` between them; symmetric in A and B and continuous.

    With the rim clear of the ground between them (valley <= 0) they are two separate
    contacts and each keeps its own penetration, as the thesis's Fig. 4.4. With a shallow
    valley they are two lobes of one contact patch: each keeps its prominence over the
    valley, and the valley depth is shared in proportion to the prominences. When B merges
    into A (p_b -> valley) B's share goes to zero and A carries the whole penetration.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.minimum(np.maximum(valley, 0.0), np.minimum(p_a, p_b))
        pa, pb = np.maximum(p_a - v, 0.0), np.maximum(p_b - v, 0.0)
        tot = pa + pb
        share = np.where(tot > 0, pa / np.where(tot > 0, tot, 1.0), 1.0)
        return pa + v * share, pb + v * (1.0 - share)


def rim_peaks(pen: np.ndarray, beta: np.ndarray, r: float = 0.0):
    """The two contacts of a rim penetration profile (..., n) and their credited penetrations.

    Contact A is the largest penetration; contact B the most prominent other peak, where
    the prominence of sample j is min(pen_j, pen_j - valley_j) with valley_j the lowest
    penetration between A and j (the tail of A has none). The penetrations credited to the
    two follow ``split_two_contacts``, so the force neither jumps when two contacts merge,
    part or swap rank, nor counts the tail of one contact as a second one.
    Peaks are refined by a parabola, but never above the best sample by more than the rim's
    sag over two sample steps (``r`` = rim radius, m), so kinks at terrain edges add nothing.
    Returns (p_a, angle_a, p_b, angle_b, valley angle); p_b is 0 with no second contact.
    """
    n = pen.shape[-1]
    sag = _rim_sag(r, beta)
    k1 = np.argmax(pen, -1)
    q1, a1 = _refine_peak(pen, k1, beta, sag)
    idx = np.arange(n)
    after = idx >= k1[..., None]
    fwd = np.minimum.accumulate(np.where(after, pen, np.inf), axis=-1)
    bwd = np.minimum.accumulate(np.where(idx <= k1[..., None], pen, np.inf)[..., ::-1], axis=-1)[..., ::-1]
    valley = np.where(after, fwd, bwd)
    with np.errstate(invalid="ignore"):
        prom = np.minimum(pen, pen - valley)
    prom = np.where(np.isfinite(prom), prom, -np.inf)
    k2 = np.argmax(prom, -1)
    has_b = np.take_along_axis(prom, k2[..., None], -1)[..., 0] > 0
    lo_i, hi_i = np.minimum(k1, k2)[..., None], np.maximum(k1, k2)[..., None]
    between = (idx >= lo_i) & (idx <= hi_i)
    kv = np.argmin(np.where(between, pen, np.inf), -1)
    v = np.take_along_axis(pen, kv[..., None], -1)[..., 0]
    q2, a2 = _refine_peak(pen, k2, beta, sag)
    pa, pb = split_two_contacts(q1, np.where(has_b, q2, 0.0), np.where(has_b, v, 0.0))
    pa = np.where(has_b, pa, q1)
    pb = np.where(has_b, pb, 0.0)
    return pa, a1, pb, a2, beta[kv]


def _limit_to_radial_depth(terrain: Terrain, pts: np.ndarray, centre: np.ndarray, pen: np.ndarray, r: float,
                           iters: int = 14) -> np.ndarray:
    """Cap each penetration at the depth along the rim's radius.

    The depth normal to the local triangle is right while a rim point is within a grid cell
    of the surface it entered; a point pushed deeper into a near-vertical face lies under the
    top of the block and would read the block's full height. The depth is therefore the
    smaller of that and the distance from the point towards the wheel centre to where it
    leaves the terrain (bisection, then a secant between the last two bounds). On a plane the
    radial distance is never the smaller, so planes read as before. The cap applies to every
    penetrating point that the radial test flags, with no depth threshold, so the depth stays
    continuous as the wheel moves (a threshold made it jump by a millimetre at 0.25 grid
    spacings, and the joint balance then had no root).
    """
    cand = pen > 0.0
    if not np.any(cand):
        return pen
    cen = np.broadcast_to(centre[..., None, :], pts.shape)[cand]
    p0 = pts[cand]
    d = cen - p0
    d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    # A point moved inwards by its depth lands on (or under) the surface when the normal depth
    # is the smaller (as on any plane): only points that land above it need the search.
    depth = np.minimum(pen[cand], r)
    q = p0 + depth[:, None] * d
    clear = q[:, 2] - terrain.height(q[:, 0], q[:, 1])
    suspect = clear > 0.0
    if not np.any(suspect):
        return pen
    idx = np.flatnonzero(cand)[suspect]
    p0, d = p0[suspect], d[suspect]

    def clearance(t):
        q = p0 + t[:, None] * d
        return q[:, 2] - terrain.height(q[:, 0], q[:, 1])

    lo = np.zeros(len(p0))
    hi = depth[suspect]  # outside the terrain there (the test above)
    c_lo, c_hi = clearance(lo), clear[suspect]
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        c = clearance(mid)
        o = c >= 0.0
        hi, c_hi = np.where(o, mid, hi), np.where(o, c, c_hi)
        lo, c_lo = np.where(o, lo, mid), np.where(o, c_lo, c)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(c_hi - c_lo > 0, -c_lo / (c_hi - c_lo), 1.0)
    radial = lo + np.clip(np.nan_to_num(w, nan=1.0), 0.0, 1.0) * (hi - lo)
    out = pen.copy()
    flat = out.reshape(-1)
    flat[idx] = np.minimum(flat[idx], radial)
    return out


def tire_force(compression, k_e, travel: float | None = None, k_rim: float = 0.0):
    """Contact force (N) of a tire compressed by ``compression`` (m): k_e Delta Y (Eq. 4.10),
    plus ``k_rim`` (N/m) times the compression beyond ``travel`` (m), where the rim bears.

    The thesis's tire is linear over its whole radius (``travel`` None): two edges a width w
    apart, closer than the tire's diameter, then carry at most
    2 k_e max over d of (r - d) sqrt(1 - (w / 2d)^2), d the edge's distance from the axle
    (7.5 N for k_e = 600 N/m, r = 0.0587 m and w = 0.08 m; 4.6 N for w = 0.09 m), and a
    heavier wheel is pushed through the slot. With a travel the force stays continuous and
    piecewise linear; negative compressions (used for the Jacobian of a wheel about to touch)
    are returned as k_e times them.
    """
    c = np.asarray(compression, float)
    f = np.asarray(k_e, float) * c
    if travel is not None and k_rim > 0.0:
        f = f + k_rim * np.maximum(c - travel, 0.0)
    return f


def _rises(x: np.ndarray, level: float) -> float:
    """Integral over t > level of the number of runs of ``x`` above t (m): the sum of each
    sample's rise over the higher of its left neighbour and ``level``."""
    prev = np.concatenate([[-np.inf], x[:-1]])
    return float(np.maximum(x - np.maximum(prev, level), 0.0).sum())


def lobe_credits(pen: np.ndarray) -> list[tuple[int, float]]:
    """Penetration (m) credited to every lobe of one rim's penetration profile ``pen`` (n,),
    as (sample index of its peak, credit): ``split_two_contacts`` for any number of lobes.

    Each run of the profile above the ground (pen > 0) is one contact patch or a set of
    separate ones. A run splits at its lowest valley between peaks into runs above that level;
    the layer below the split (and whatever the run inherited from below) is shared between
    them in proportion to their size above the split, the integral over levels of how many
    runs each has (``_rises``); a run with one peak credits all it holds to that peak. For two
    lobes this is ``split_two_contacts``; with three or more the credits stay continuous when
    lobes swap rank, merge or part, where keeping only the two largest made the second contact
    jump between lobes and the joint balance lose its root.
    """
    out: list[tuple[int, float]] = []
    n = len(pen)

    def runs(lo: int, hi: int, level: float):
        above = pen[lo:hi + 1] > level
        edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(np.int8), [0]])))
        return [(lo + a, lo + b - 1) for a, b in zip(edges[::2], edges[1::2])]

    def split(lo: int, hi: int, base: float, inherited: float) -> None:
        seg = pen[lo:hi + 1]
        left = np.concatenate([[-np.inf], seg[:-1]])
        right = np.concatenate([seg[1:], [-np.inf]])
        peaks = np.flatnonzero((seg > left) & (seg >= right))
        if len(peaks) <= 1:
            k = lo + int(np.argmax(seg))
            out.append((k, inherited + float(pen[k]) - base))
            return
        level = float(seg[peaks[0]:peaks[-1] + 1].min())
        children = runs(lo, hi, level)
        sizes = np.array([_rises(pen[a:b + 1], level) for a, b in children])
        layer = inherited + level - base
        total = sizes.sum()
        for (a, b), sz in zip(children, sizes):
            split(a, b, level, layer * (sz / total if total > 0 else 1.0 / len(children)))

    for a, b in runs(0, n - 1, 0.0):
        split(a, b, 0.0, 0.0)
    return out


def _three_or_more_lobes(pen, beta, r, k_e, travel, k_rim, f_up, f_fw, pb, pf, lb, lf):
    """The combined force of wheels whose profile has three or more lobes, every lobe counted
    with its ``lobe_credits`` (the peaks refined as ``rim_peaks`` does); the secondary fields
    then hold the resultant of all lobes but the primary."""
    n = pen.shape[-1]
    # Peaks as ``lobe_credits`` finds them (above the left neighbour, not below the right).
    peak = np.zeros(pen.shape, bool)
    peak[..., 1:-1] = (pen[..., 1:-1] > pen[..., :-2]) & (pen[..., 1:-1] >= pen[..., 2:])
    peak[..., 0] = pen[..., 0] >= pen[..., 1]
    peak[..., -1] = pen[..., -1] > pen[..., -2]
    many = (peak & (pen > 0)).sum(-1) >= 3
    if not many.any():
        return f_up, f_fw, pb, pf, lf
    f_up, f_fw, pb, pf, lf = (a.copy() for a in (f_up, f_fw, pb, pf, lf))
    sag = _rim_sag(r, beta)
    for w in zip(*np.nonzero(many)):
        prof = pen[w]
        ks = np.flatnonzero(peak[w] & (prof > 0))
        q, ang = _refine_peak(np.broadcast_to(prof, (len(ks), n)), ks, beta, sag)
        ref = prof.copy()
        ref[ks] = q
        credits = lobe_credits(ref)
        k_prim = int(np.argmax(prof))
        up = fw = 0.0
        sec_up = sec_fw = 0.0
        for k, c in credits:
            a = float(ang[np.searchsorted(ks, k)]) if k in ks else float(beta[k])
            f = float(tire_force(c, k_e[w], travel, k_rim))
            up += f * np.cos(a)
            fw -= f * np.sin(a)
            if k == k_prim:
                pb[w] = c
            else:
                sec_up += f * np.cos(a)
                sec_fw -= f * np.sin(a)
        f_up[w], f_fw[w] = up, fw
        if sec_up or sec_fw:
            lf[w] = np.arctan2(-sec_fw, sec_up)
            pf[w] = np.hypot(sec_up, sec_fw) / max(float(k_e[w]), 1e-12)
    return f_up, f_fw, pb, pf, lf


def tire_contact_forces(terrain: Terrain, centre: np.ndarray, heading: np.ndarray, up: np.ndarray, r: float,
                        k_e, step: float = np.radians(3.0), half_range: float = np.radians(135.0),
                        travel: float | None = None, k_rim: float = 0.0) -> TireContact:
    """Contact force of each tire from its compression (Eq. 4.9-4.11), vectorised over (...).

    Each rim is scanned in ``step`` increments (3 degrees, as the thesis) for the penetration
    into the terrain (Eq. 4.9). Two changes make steep faces behave: the penetration is
    measured normal to the terrain, (terrain height - rim height) times n_z, which on a plane
    is the true depth (the thesis's vertical Delta Y makes a contact on a slope alpha stiffer
    by 1/cos(alpha): 12 % on terrain I's ramp, ten times on a near-vertical step face); and the
    scan covers beta in [-135, 135] degrees instead of the lower half, so a wall taller than
    the axle pushes the wheel back instead of passing through its upper half. The thesis takes the largest Delta Y of the back half and of the front
    half as two contacts (Fig. 4.4), each giving k_e Delta Y_max along its radius (Eq. 4.10),
    added into one force and contact angle (Eq. 4.11 with the x-component's sin,
    modeling-notes.md Sec. 2). Taken literally, a single contact ahead of the bottom is also
    found by the back half at beta = 0 (the tail of the same contact), which doubles the force
    and tilts it towards vertical: on a 10 degree slope the normal forces then do net work on
    the rover. Here the two contacts are the primary peak and a second, separate peak
    (``rim_peaks``, ``split_two_contacts``), which is what Fig. 4.4 means and keeps the
    force continuous; a profile with three or more lobes counts every lobe
    (``lobe_credits``).
    ``k_e`` (N/m) broadcasts to (..., 6); the thesis holds it constant (assumption 35).
    ``travel`` and ``k_rim``: the rim bearing past the tire's travel (``tire_force``).
    The "back"/"front" fields hold the primary/secondary contact (with three or more lobes the
    secondary is the resultant of all but the primary, its compression that force over k_e).
    """
    n_half = int(round(half_range / step))
    beta = np.linspace(-n_half * step, n_half * step, 2 * n_half + 1)
    pts = rim_points(centre, heading, up, r, beta)
    ground, n_z = terrain.height_and_slope(pts[..., 0], pts[..., 1])
    pen = (ground - pts[..., 2]) * n_z  # Delta Y of Eq. 4.9, measured normal to the terrain
    pen = _limit_to_radial_depth(terrain, pts, centre, pen, r)
    off = np.isnan(pen).any(-1)
    pen = np.nan_to_num(pen, nan=-np.inf)
    p1, l1, p2, l2, lv = rim_peaks(pen, beta, r)
    raw_b, raw_f, lb, lf = p1, np.where(p2 > 0, p2, -np.inf), l1, l2
    pb, pf = np.maximum(p1, 0.0), p2
    k_e = np.broadcast_to(np.asarray(k_e, float), pb.shape)
    fb, ff = tire_force(pb, k_e, travel, k_rim), tire_force(pf, k_e, travel, k_rim)
    f_up = fb * np.cos(lb) + ff * np.cos(lf)  # along the wheel's up
    f_fw = -fb * np.sin(lb) - ff * np.sin(lf)  # along its heading (Eq. 4.11, corrected)
    f_up, f_fw, pb, pf, lf = _three_or_more_lobes(pen, beta, r, k_e, travel, k_rim, f_up, f_fw, pb, pf, lb, lf)
    mag = np.hypot(f_up, f_fw)
    lam = np.where(mag > 0, np.arctan2(-f_fw, f_up), np.where(pb >= pf, lb, lf))
    normal = np.cos(lam)[..., None] * up - np.sin(lam)[..., None] * heading
    force = mag[..., None] * normal
    point = centre - r * normal
    return TireContact(force, mag, lam, point, normal, np.maximum(pb, pf), pb, pf, lb, lf, off, raw_b, raw_f, lv)
