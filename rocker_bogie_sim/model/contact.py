"""Tire-terrain contact: the rim scans (Eq. 2.9-2.10, 4.9), contact forces from tire compression
(Eq. 4.10-4.11), static ground reactions (Sec. 3.1, Eq. 3.8-3.11), Bekker sand (Eq. 3.17,
3.23-3.24).

A tire is a circle of radius r in its wheel plane (tire width neglected, assumption 2), rigid
for kinematics (assumption 1). Its rim point at angle beta (rad, 0 at the bottom, positive
towards the wheel's heading) is ``c + r (sin(beta) h - cos(beta) u)`` with h the heading and u
the wheel's "up" (the vehicle's level-frame z after roll). A contact's angle is the contact
angle lambda of Fig. 2.3 (positive when the contact is ahead of the bottom, i.e. on an
up-slope).

The kernels work on one wheel or one rover's six; ``CONTACT_T`` holds a rover's six contacts.
Their batched Python views (any leading shape), for tests and the CLI, are in ``views.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .jit import inline_kernel, kernel
from .linalg import solve_in_place
from .surface import grid_values, height_at, plane_height, plane_nz, triangle_in

if TYPE_CHECKING:  # pragma: no cover
    pass

__all__ = [
    "CONTACT_T",
    "SCAN_T",
    "BETA",
    "N_SCAN",
    "ContactScan",
    "TireContact",
    "tire_force",
    "split_two_contacts",
    "refine_peak",
    "wheel_contact_into",
    "copy_wheel_contact",
    "static_forces_into",
    "bekker",
    "effective_stiffness_of",
    "rim_scan_into",
    "sin_cos_table",
]

#: The contact-force scan (Eq. 4.9): every 3 degrees (the thesis's step) over +/- 135 degrees.
SCAN_STEP = np.radians(3.0)
N_SCAN = 2 * int(round(np.radians(135.0) / SCAN_STEP)) + 1
BETA = np.linspace(-(N_SCAN // 2) * SCAN_STEP, (N_SCAN // 2) * SCAN_STEP, N_SCAN)
SIN_BETA, COS_BETA = np.sin(BETA), np.cos(BETA)

#: One rover's six contacts (arrays over the wheels, N and m unless noted). ``force`` acts on
#: the wheel along the radius through its centre; ``point`` is where that line meets the rim;
#: ``normal`` points from it to the centre. ``compression_back``/``angle_back`` are the primary
#: contact's, ``..._front`` the secondary's (with three or more lobes the resultant of all but
#: the primary, its compression that force over k_e); ``gap_back``/``gap_front`` the raw
#: largest penetrations (negative or -inf: clear); ``angle_valley`` the lowest rim point
#: between the two contacts (rad).
CONTACT_T = np.dtype(
    [
        ("force", "f8", (6, 3)),
        ("magnitude", "f8", (6,)),
        ("angle", "f8", (6,)),
        ("point", "f8", (6, 3)),
        ("normal", "f8", (6, 3)),
        ("compression", "f8", (6,)),
        ("compression_back", "f8", (6,)),
        ("compression_front", "f8", (6,)),
        ("angle_back", "f8", (6,)),
        ("angle_front", "f8", (6,)),
        ("off_map", "i8", (6,)),
        ("gap_back", "f8", (6,)),
        ("gap_front", "f8", (6,)),
        ("angle_valley", "f8", (6,)),
    ]
)

#: Scratch of one wheel's scan (so that a scan allocates nothing).
SCAN_T = np.dtype(
    [
        ("pen", "f8", (N_SCAN,)),
        ("ref", "f8", (N_SCAN,)),
        ("q", "f8", (N_SCAN,)),
        ("ang", "f8", (N_SCAN,)),
        ("ks", "i8", (N_SCAN,)),
        ("kmap", "i8", (N_SCAN,)),
        ("credit_k", "i8", (N_SCAN,)),
        ("credit", "f8", (N_SCAN,)),
        ("stack", "f8", (2 * N_SCAN, 4)),
        ("runs", "i8", (N_SCAN, 2)),
        ("sizes", "f8", (N_SCAN,)),
    ]
)


@kernel
def copy_wheel_contact(src, dst, w):
    """Wheel w's fields of the ``CONTACT_T`` record ``src`` into ``dst``."""
    for i in range(3):
        dst.force[w, i] = src.force[w, i]
        dst.point[w, i] = src.point[w, i]
        dst.normal[w, i] = src.normal[w, i]
    dst.magnitude[w] = src.magnitude[w]
    dst.angle[w] = src.angle[w]
    dst.compression[w] = src.compression[w]
    dst.compression_back[w] = src.compression_back[w]
    dst.compression_front[w] = src.compression_front[w]
    dst.angle_back[w] = src.angle_back[w]
    dst.angle_front[w] = src.angle_front[w]
    dst.off_map[w] = src.off_map[w]
    dst.gap_back[w] = src.gap_back[w]
    dst.gap_front[w] = src.gap_front[w]
    dst.angle_valley[w] = src.angle_valley[w]


# -- the rim and the tire ----------------------------------------------------------------------


@kernel
def tire_force(compression, k_e, travel, k_rim):
    """Contact force (N) of a tire compressed by ``compression`` (m): k_e Delta Y (Eq. 4.10),
    plus ``k_rim`` (N/m) times the compression beyond ``travel`` (m), where the rim bears
    (``travel`` inf: the thesis's linear tire over its whole radius).

    The linear tire lets two edges a width w apart, closer than the tire's diameter, carry at
    most 2 k_e max over d of (r - d) sqrt(1 - (w / 2d)^2), d the edge's distance from the axle
    (7.5 N for k_e = 600 N/m, r = 0.0587 m and w = 0.08 m), and a heavier wheel is pushed
    through the slot. With a travel the force stays continuous and piecewise linear; a
    negative compression (the Jacobian of a wheel about to touch) gives k_e times it.
    """
    f = k_e * compression
    if k_rim > 0.0 and compression > travel:
        f += k_rim * (compression - travel)
    return f


# -- peaks of a rim's penetration profile ---------------------------------------------------------


@kernel
def _parabola_vertex(f_minus, f_0, f_plus, valid, reach):
    """Vertex (value, offset s in samples) of the parabola through three consecutive samples,
    its offset clipped to ``reach`` samples (the value is the parabola's there); the middle
    sample itself where there is no concave parabola (not ``valid``: an end of the scan; a
    flat or convex triple)."""
    denom = f_minus - 2.0 * f_0 + f_plus
    if valid and denom < -1e-15 and np.isfinite(denom):
        s = min(max(0.5 * (f_minus - f_plus) / denom, -reach), reach)
        return f_0 + 0.5 * s * (f_plus - f_minus + s * denom), s
    return f_0, 0.0


@kernel
def refine_peak(values, k, beta, max_excess):
    """Peak value and angle (rad) at sample k (a local maximum of ``values`` over the angles
    ``beta``), refined by parabolas.

    The parabola through k and its neighbours puts the vertex s samples from k (|s| <= 1/2).
    Alone it jumps when the best sample passes to a neighbour of an asymmetric profile, as the
    two triples then give two different vertices. The estimate is therefore a blend of the
    vertex at k and that of the neighbour on the vertex's side, weighted 1 - |s| and |s|: at
    the hand-over (|s| = 1/2) both samples give the same mean of the same two vertices, and
    where the side changes (s = 0) the neighbour's weight is zero, so value and angle are
    continuous as the profile moves. The value may rise above the best sample by at most
    ``max_excess`` (clipped): at a terrain edge the profile has a kink, where a parabola would
    invent a peak; a smooth peak between two samples never rises more than the rim's own sag
    over a sample step.
    """
    n = values.shape[0]
    f0 = values[max(k - 2, 0)]
    f1 = values[max(k - 1, 0)]
    fk = values[k]
    f3 = values[min(k + 1, n - 1)]
    f4 = values[min(k + 2, n - 1)]
    p_k, s = _parabola_vertex(f1, fk, f3, k >= 1 and k <= n - 2, 0.5)
    up = s >= 0.0
    side = min(max(k + 1 if up else k - 1, 0), n - 1)
    if up:
        p_s, s_s = _parabola_vertex(fk, f3, f4, side >= 1 and side <= n - 2, 1.0)
    else:
        p_s, s_s = _parabola_vertex(f0, f1, fk, side >= 1 and side <= n - 2, 1.0)
    t = abs(s) if np.isfinite(p_s) else 0.0
    if not t > 0.0:
        p_s = 0.0
    db = beta[1] - beta[0]
    angle = (1.0 - t) * (beta[k] + s * db) + t * (beta[side] + s_s * db)
    if not np.isfinite(fk):
        return fk, angle
    peak = (1.0 - t) * p_k + t * p_s
    lim = fk + max_excess
    if np.isnan(peak) or np.isnan(lim):
        return np.nan, angle
    return min(peak, lim), angle


@kernel
def split_two_contacts(p_a, p_b, valley):
    """Penetrations (m) credited to two rim contacts A and B with the lowest penetration
    ``valley`` between them; symmetric in A and B and continuous.

    With the rim clear of the ground between them (valley <= 0) they are two separate
    contacts and each keeps its own penetration, as the thesis's Fig. 4.4. With a shallow
    valley they are two lobes of one contact patch: each keeps its prominence over the
    valley, and the valley depth is shared in proportion to the prominences. When B merges
    into A (p_b -> valley) B's share goes to zero and A carries the whole penetration.
    """
    v = min(max(valley, 0.0), min(p_a, p_b))
    pa, pb = max(p_a - v, 0.0), max(p_b - v, 0.0)
    tot = pa + pb
    share = pa / tot if tot > 0.0 else 1.0
    return pa + v * share, pb + v * (1.0 - share)


@kernel
def _sag(r):
    """How far (m) a rim of radius r rises above the chord over two scan steps: the most a smooth
    peak between samples exceeds the best sample (unbounded for r = 0)."""
    return 2.0 * r * (1.0 - np.cos(BETA[1] - BETA[0])) if r > 0.0 else np.inf


@kernel
def rim_peaks(pen, r, sc):
    """The two contacts of a rim penetration profile ``pen`` (N_SCAN,) and their credited
    penetrations: (p_a, angle_a, p_b, angle_b, valley angle), m and rad.

    Contact A is the largest penetration; contact B the most prominent other peak, where the
    prominence of sample j is min(pen_j, pen_j - valley_j) with valley_j the lowest penetration
    between A and j (the tail of A has none). The penetrations credited to the two follow
    ``split_two_contacts``, so the force neither jumps when two contacts merge, part or swap
    rank, nor counts the tail of one contact as a second one. Peaks are refined by a parabola,
    but never above the best sample by more than the rim's sag over two sample steps, so kinks
    at terrain edges add nothing. p_b is 0 with no second contact. ``sc``: a ``SCAN_T`` scratch.
    """
    n = pen.shape[0]
    sag = _sag(r)
    k1 = 0
    for j in range(1, n):
        if pen[j] > pen[k1]:
            k1 = j
    q1, a1 = refine_peak(pen, k1, BETA, sag)
    # k2: the first sample of the largest prominence, found as the prominences are swept out
    # from A: ahead of A the first of equals, behind it the last one met (the lowest index).
    valley = pen[k1]
    k_ahead, best_ahead = k1, -np.inf
    for j in range(k1, n):
        valley = min(valley, pen[j])
        d = pen[j] - valley
        pm = pen[j] if pen[j] <= d else d
        pm = pm if np.isfinite(pm) else -np.inf
        if pm > best_ahead:
            k_ahead, best_ahead = j, pm
    valley = pen[k1]
    k_behind, best_behind = k1, -np.inf
    for j in range(k1, -1, -1):
        valley = min(valley, pen[j])
        d = pen[j] - valley
        pm = pen[j] if pen[j] <= d else d
        pm = pm if np.isfinite(pm) else -np.inf
        if pm >= best_behind:
            k_behind, best_behind = j, pm
    k2, best = (k_behind, best_behind) if best_behind >= best_ahead else (k_ahead, best_ahead)
    has_b = best > 0.0
    lo, hi = min(k1, k2), max(k1, k2)
    kv = lo
    for j in range(lo + 1, hi + 1):
        if pen[j] < pen[kv]:
            kv = j
    q2, a2 = refine_peak(pen, k2, BETA, sag)
    if has_b:
        pa, pb = split_two_contacts(q1, q2, pen[kv])
        return pa, a1, pb, a2, BETA[kv]
    return q1, a1, 0.0, a2, BETA[kv]


@kernel
def _runs_above(pen, lo, hi, level, runs):
    """The maximal runs of ``pen[lo..hi]`` above ``level`` into ``runs`` (k, 2: first, last
    index); returns k."""
    k = 0
    inside = False
    for i in range(lo, hi + 1):
        above = pen[i] > level
        if above and not inside:
            runs[k, 0] = i
            inside = True
        elif not above and inside:
            runs[k, 1] = i - 1
            k += 1
            inside = False
    if inside:
        runs[k, 1] = hi
        k += 1
    return k


@kernel
def _rises(pen, a, b, level):
    """Integral over t > level of the number of runs of ``pen[a..b]`` above t (m): the sum of
    each sample's rise over the higher of its left neighbour and ``level``."""
    total = 0.0
    for i in range(a, b + 1):
        prev = pen[i - 1] if i > a else -np.inf
        total += max(pen[i] - max(prev, level), 0.0)
    return total


@kernel
def lobe_credits_into(pen, sc):
    """Penetration (m) credited to every lobe of one rim's profile ``pen``: for lobe i,
    ``sc.credit_k[i]`` the sample index of its peak and ``sc.credit[i]`` its credit; returns
    the number of lobes. ``split_two_contacts`` for any number of lobes.

    Each run of the profile above the ground (pen > 0) is one contact patch or a set of
    separate ones. A run splits at its lowest valley between peaks into runs above that level;
    the layer below the split (and whatever the run inherited from below) is shared between
    them in proportion to their size above the split, the integral over levels of how many
    runs each has (``_rises``); a run with one peak credits all it holds to that peak. For two
    lobes this is ``split_two_contacts``; with three or more the credits stay continuous when
    lobes swap rank, merge or part. (Depth first, in order: the splits' explicit stack.)
    """
    n = pen.shape[0]
    stack, runs, sizes = sc.stack, sc.runs, sc.sizes
    count = 0
    sp = 0
    k = _runs_above(pen, 0, n - 1, 0.0, runs)
    for i in range(k - 1, -1, -1):
        stack[sp, 0], stack[sp, 1], stack[sp, 2], stack[sp, 3] = runs[i, 0], runs[i, 1], 0.0, 0.0
        sp += 1
    while sp > 0:
        sp -= 1
        lo, hi, base, inherited = int(stack[sp, 0]), int(stack[sp, 1]), stack[sp, 2], stack[sp, 3]
        n_peaks, first, last, best = 0, -1, -1, lo
        for i in range(lo, hi + 1):
            left = pen[i - 1] if i > lo else -np.inf
            right = pen[i + 1] if i < hi else -np.inf
            if pen[i] > left and pen[i] >= right:
                n_peaks += 1
                if first < 0:
                    first = i
                last = i
            if pen[i] > pen[best]:
                best = i
        if n_peaks <= 1:
            sc.credit_k[count] = best
            sc.credit[count] = inherited + pen[best] - base
            count += 1
            continue
        level = pen[first]
        for i in range(first, last + 1):
            level = min(level, pen[i])
        k = _runs_above(pen, lo, hi, level, runs)
        total = 0.0
        for i in range(k):
            sizes[i] = _rises(pen, runs[i, 0], runs[i, 1], level)
            total += sizes[i]
        layer = inherited + level - base
        for i in range(k - 1, -1, -1):
            share = sizes[i] / total if total > 0.0 else 1.0 / k
            stack[sp, 0], stack[sp, 1], stack[sp, 2], stack[sp, 3] = (
                runs[i, 0],
                runs[i, 1],
                level,
                layer * share,
            )
            sp += 1
    return count


@kernel
def _three_or_more_lobes(pen, r, k_e, travel, k_rim, sc, f_up, f_fw, pb, pf, lf):
    """The combined force of a wheel whose profile has three or more lobes, every lobe counted
    with its ``lobe_credits`` (peaks refined as ``rim_peaks`` does); returns (f_up, f_fw, pb,
    pf, lf) with the secondary fields then the resultant of all lobes but the primary. With
    fewer lobes the arguments come back unchanged."""
    n = pen.shape[0]
    n_peaks = 0
    for j in range(n):
        if j == 0:
            peak = pen[0] >= pen[1]
        elif j == n - 1:
            peak = pen[n - 1] > pen[n - 2]
        else:
            peak = pen[j] > pen[j - 1] and pen[j] >= pen[j + 1]
        sc.kmap[j] = -1
        if peak and pen[j] > 0.0:
            sc.ks[n_peaks] = j
            sc.kmap[j] = n_peaks
            n_peaks += 1
    if n_peaks < 3:
        return f_up, f_fw, pb, pf, lf
    sag = _sag(r)
    ref = sc.ref
    for j in range(n):
        ref[j] = pen[j]
    for i in range(n_peaks):
        sc.q[i], sc.ang[i] = refine_peak(pen, sc.ks[i], BETA, sag)
    for i in range(n_peaks):
        ref[sc.ks[i]] = sc.q[i]
    count = lobe_credits_into(ref, sc)
    k_prim = 0
    for j in range(1, n):
        if pen[j] > pen[k_prim]:
            k_prim = j
    up = fw = sec_up = sec_fw = 0.0
    for i in range(count):
        k, c = sc.credit_k[i], sc.credit[i]
        a = sc.ang[sc.kmap[k]] if sc.kmap[k] >= 0 else BETA[k]
        f = tire_force(c, k_e, travel, k_rim)
        up += f * np.cos(a)
        fw -= f * np.sin(a)
        if k == k_prim:
            pb = c
        else:
            sec_up += f * np.cos(a)
            sec_fw -= f * np.sin(a)
    if sec_up != 0.0 or sec_fw != 0.0:
        lf = np.arctan2(-sec_fw, sec_up)
        pf = np.hypot(sec_up, sec_fw) / max(k_e, 1e-12)
    return up, fw, pb, pf, lf


@inline_kernel
def _secant_root(lo, hi, c_lo, c_hi):
    """Where the clearance, linear from ``c_lo`` at ``lo`` to ``c_hi`` at ``hi`` (m), is zero (m);
    ``hi`` when no clearance is known below (``c_hi - c_lo`` not > 0, NaN too)."""
    if not c_hi - c_lo > 0.0:
        return hi
    return lo - c_lo * (hi - lo) / (c_hi - c_lo)


@kernel
def _radial_depth(pl, x0, y0, inv_u, nx, ny, i0, j0, px, py, pz, ground, d0, d1, d2, pen, depth, clear):
    """The penetration ``pen`` (m) of the rim point (px, py, pz) over terrain of height
    ``ground`` (m) there, capped at its depth along the rim's radius: d is the unit vector
    towards the wheel centre, and the point moved in by ``depth`` = min(pen, r) is ``clear`` m
    above the terrain (``wheel_contact_into`` calls this only then, and only where the point
    and the point moved in lie on different terrain triangles: on one triangle the first
    secant, ``_secant_root``, is the root). ``pl``, x0 .. j0: the terrain's plane table and
    grid (``TerrainArrays``), passed apart: a call with the terrain tuple cost an atomic
    reference count per array on entry and exit, a sixth of a look-ahead's time.

    The depth normal to the local triangle is right while a rim point is within a grid cell of
    the surface it entered; a point pushed deeper into a near-vertical face lies under the top
    of the block and would read the block's full height. The depth is therefore the smaller of
    that and the distance from the point towards the wheel centre to where it leaves the
    terrain. Along that line the clearance (the point's height over the terrain's) is
    piecewise linear, one piece per triangle crossed, so a secant between a bound below and one
    above the surface is exact within one triangle; across a crease the secant is repeated
    (regula falsi, Illinois variant: the bound that stayed put twice has its clearance halved)
    until the clearance is within 1e-13 m or the bounds 1e-12 m apart. On a plane the radial
    distance is never the smaller, so planes read as before; there is no depth threshold, so
    the depth stays continuous as the wheel moves."""
    lo, hi = 0.0, depth
    c_lo, c_hi = pz - ground, clear
    s = hi
    side = 0
    for _ in range(40):
        if not c_hi - c_lo > 0.0:  # NaN: no clearance known below
            s = hi
            break
        s = _secant_root(lo, hi, c_lo, c_hi)
        t, u, v = triangle_in(px + s * d0, py + s * d1, x0, y0, inv_u, nx, ny, i0, j0)  # height_at
        c = pz + s * d2 - (plane_height(pl, t, u, v) if t >= 0 else np.nan)
        if c >= 0.0:
            hi, c_hi = s, c
            if side > 0:
                c_lo *= 0.5
            side = 1
        elif c < 0.0:
            lo, c_lo = s, c
            if side < 0:
                c_hi *= 0.5
            side = -1
        else:  # off the map between the bounds: the last clear bound
            s = hi
            break
        if abs(c) <= 1e-13 or hi - lo <= 1e-12:
            break
    return min(pen, s)


@kernel
def wheel_contact_into(ter, centre, heading, up, r, k_e, travel, k_rim, sc, con, w):
    """Contact force of one tire from its compression (Eq. 4.9-4.11) into wheel ``w`` of the
    ``CONTACT_T`` record ``con``.

    The rim is scanned every 3 degrees (as the thesis) for the penetration into the terrain
    (Eq. 4.9). Two changes make steep faces behave: the penetration is measured normal to the
    terrain, (terrain height - rim height) times n_z, which on a plane is the true depth (the
    thesis's vertical Delta Y makes a contact on a slope alpha stiffer by 1/cos(alpha): 12 % on
    terrain I's ramp, ten times on a near-vertical step face); and the scan covers beta in
    [-135, 135] degrees instead of the lower half, so a wall taller than the axle pushes the
    wheel back instead of passing through its upper half. The thesis takes the largest Delta Y
    of the back half and of the front half as two contacts (Fig. 4.4), each giving
    k_e Delta Y_max along its radius (Eq. 4.10), added into one force and contact angle (Eq.
    4.11 with the x-component's sin). Taken literally, a single contact ahead of the bottom is
    also found by the back half at beta = 0 (the tail of the same contact), which doubles the
    force and tilts it towards vertical: on a 10 degree slope the normal forces then do net
    work on the rover. Here the two contacts are the primary peak and a second, separate peak
    (``rim_peaks``), and a profile with three or more lobes counts every lobe (``lobe_credits``).
    """
    pen = sc.pen
    off = False
    c0, c1, c2 = centre[0], centre[1], centre[2]
    pl = ter.planes
    x0, y0, inv_u, nx, ny, i0, j0 = grid_values(ter.grid)
    for k in range(N_SCAN):
        sb, cb = SIN_BETA[k], COS_BETA[k]
        px = centre[0] + r * (sb * heading[0] - cb * up[0])
        py = centre[1] + r * (sb * heading[1] - cb * up[1])
        pz = centre[2] + r * (sb * heading[2] - cb * up[2])
        t, u, v = triangle_in(px, py, x0, y0, inv_u, nx, ny, i0, j0)  # height_and_nz
        if t < 0:
            ground = p = np.nan
        else:
            ground = plane_height(pl, t, u, v)
            p = (ground - pz) * plane_nz(pl, t, u, v)
        if p > 0.0:  # capped at the depth along the radius (``_radial_depth``)
            d0, d1, d2 = c0 - px, c1 - py, c2 - pz
            nrm = max(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2), 1e-12)
            d0, d1, d2 = d0 / nrm, d1 / nrm, d2 / nrm
            depth = min(p, r)
            t_in, u, v = triangle_in(px + depth * d0, py + depth * d1, x0, y0, inv_u, nx, ny, i0, j0)
            inner = plane_height(pl, t_in, u, v) if t_in >= 0 else np.nan  # height_at
            clear = pz + depth * d2 - inner
            if clear > 0.0 and t_in == t:  # one triangle: the clearance is linear in between
                p = min(p, _secant_root(0.0, depth, pz - ground, clear))
            elif clear > 0.0:
                p = _radial_depth(
                    pl, x0, y0, inv_u, nx, ny, i0, j0, px, py, pz, ground, d0, d1, d2, p, depth, clear
                )
        if np.isnan(p):
            off = True
            p = -np.inf
        pen[k] = p
    p1, l1, p2, l2, lv = rim_peaks(pen, r, sc)
    lb, lf = l1, l2
    pb, pf = max(p1, 0.0), p2
    fb, ff = tire_force(pb, k_e, travel, k_rim), tire_force(pf, k_e, travel, k_rim)
    f_up = fb * np.cos(lb) + ff * np.cos(lf)  # along the wheel's up
    f_fw = -fb * np.sin(lb) - ff * np.sin(lf)  # along its heading (Eq. 4.11, corrected)
    f_up, f_fw, pb, pf, lf = _three_or_more_lobes(pen, r, k_e, travel, k_rim, sc, f_up, f_fw, pb, pf, lf)
    mag = np.hypot(f_up, f_fw)
    if mag > 0.0:
        lam = np.arctan2(-f_fw, f_up)
    else:
        lam = lb if pb >= pf else lf
    cl, sl = np.cos(lam), np.sin(lam)
    for i in range(3):
        nrm = cl * up[i] - sl * heading[i]
        con.normal[w, i] = nrm
        con.force[w, i] = mag * nrm
        con.point[w, i] = centre[i] - r * nrm
    con.magnitude[w] = mag
    con.angle[w] = lam
    con.compression[w] = max(pb, pf)
    con.compression_back[w] = pb
    con.compression_front[w] = pf
    con.angle_back[w] = lb
    con.angle_front[w] = lf
    con.off_map[w] = 1 if off else 0
    con.gap_back[w] = p1
    con.gap_front[w] = p2 if p2 > 0.0 else -np.inf
    con.angle_valley[w] = lv


# -- the placement scan: each tire's lowest rim point, Eq. 2.9-2.10 -----------------------------


@kernel
def rim_scan_into(ter, centre, heading, up, r, beta, sin_cos, refine, out):
    """The rim point of one tire that lies lowest against the terrain (Eq. 2.10's Delta Y_max):
    ``out`` = (clearance m, negative = penetration; beta rad; x, y, z of the point; off_map),
    clearance NaN when part of the rim lies off the map.

    The thesis scans the lower half in 15 steps of pi/15. Here the rim is sampled at ``beta``
    (every degree) and the best sample refined by ``refine`` golden-section steps within one
    sample either side, so a contact on a crease of the triangulated terrain (where the
    clearance has a kink a parabola would miss) is found to micrometres or better.
    ``sin_cos`` (k, 2): sin and cos of ``beta`` (``sin_cos_table``), computed once per table."""
    n = beta.shape[0]
    half = beta[n - 1]
    off = False
    best_k, best_c = 0, np.inf
    pl = ter.planes
    x0, y0, inv_u, nx, ny, i0, j0 = grid_values(ter.grid)
    for k in range(n):
        sb, cb = sin_cos[k, 0], sin_cos[k, 1]
        px = centre[0] + r * (sb * heading[0] - cb * up[0])
        py = centre[1] + r * (sb * heading[1] - cb * up[1])
        pz = centre[2] + r * (sb * heading[2] - cb * up[2])
        t, u, v = triangle_in(px, py, x0, y0, inv_u, nx, ny, i0, j0)  # height_at
        c = pz - (plane_height(pl, t, u, v) if t >= 0 else np.nan)
        if np.isnan(c):
            off = True
            c = np.inf
        if c < best_c:
            best_k, best_c = k, c
    best_b = beta[best_k]
    if refine > 0:
        db = beta[1] - beta[0]
        lo = max(best_b - db, -half)
        hi = min(best_b + db, half)
        gr = 0.5 * (np.sqrt(5.0) - 1.0)
        b1, b2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
        f1 = _rim_clearance(ter, centre, heading, up, r, b1)
        f2 = _rim_clearance(ter, centre, heading, up, r, b2)
        for _ in range(refine):
            if f1 < f2:  # the minimum lies in [lo, b2]
                hi = b2
                b2, f2 = b1, f1
                b1 = hi - gr * (hi - lo)
                f1 = _rim_clearance(ter, centre, heading, up, r, b1)
            else:  # in [b1, hi]
                lo = b1
                b1, f1 = b2, f2
                b2 = lo + gr * (hi - lo)
                f2 = _rim_clearance(ter, centre, heading, up, r, b2)
        bm = b1 if f1 < f2 else b2
        fm = np.nan if (np.isnan(f1) or np.isnan(f2)) else min(f1, f2)
        if np.isfinite(fm) and fm < best_c:
            best_b, best_c = bm, fm
    sb, cb = np.sin(best_b), np.cos(best_b)
    out[0] = np.nan if off else best_c
    out[1] = best_b
    for i in range(3):
        out[2 + i] = centre[i] + r * (sb * heading[i] - cb * up[i])
    out[5] = 1.0 if off else 0.0


@kernel
def _rim_clearance(ter, centre, heading, up, r, beta):
    sb, cb = np.sin(beta), np.cos(beta)
    return (
        centre[2]
        + r * (sb * heading[2] - cb * up[2])
        - height_at(
            ter,
            centre[0] + r * (sb * heading[0] - cb * up[0]),
            centre[1] + r * (sb * heading[1] - cb * up[1]),
        )
    )


# -- static ground reactions, Sec. 3.1 --------------------------------------------------------------


@kernel
def _moment_arm(p, o, ax, ay, az):
    """(p - o) . (e_z x a) for a = (ax, ay, az): the moment about the axis a through o of a unit
    vertical force at p."""
    return (p[0] - o[0]) * (-ay) + (p[1] - o[1]) * ax


@kernel
def static_forces_into(mr, g, kin, points, angles, out):
    """Exact static solve of the six ground reactions at rest (replaces Eq. 3.8-3.10) into
    ``out`` (4, 6): vertical load, normal force f_c, tractive force f_s and lateral force, N.

    As the thesis assumes (assumption 10, Fig. 3.6), each wheel's ground reaction is vertical:
    the braked tire's friction cancels the horizontal part of the normal force, so the static
    tractive force is f_s = f_c tan(lambda) (Eq. 3.11). The six vertical loads V_i then follow
    exactly from six equilibrium equations: on each side, no moment about the bogie pivot
    (bogie wheels and bogie weight) and none about the rocker pivot (all three wheels, rocker
    and bogie weights): the hinges are frictionless (assumption 27) and the differential
    transmits no torque because the body's centre of gravity lies on the pivot axis
    (assumption 19); plus vertical force balance (sum V_i = m_t g) and no moment about the
    level frame's forward axis (roll). On flat ground this equals Eq. 3.8-3.10. The normal
    force is the reaction's component along the contact normal (contact to wheel centre); the
    tractive and lateral forces its components along the rim tangent and the axle.
    """
    L = kin.level
    ax0, ax1, ax2 = L[0, 1], L[1, 1], L[2, 1]  # pivot axis: level y
    fx0, fx1, fx2 = L[0, 0], L[1, 0], L[2, 0]  # forward: level x
    A = np.zeros((6, 6))
    rhs = np.zeros(6)
    m_b, m_r = mr.bogie_mass, mr.rocker_mass
    for s in range(2):
        f, md, rr = 3 * s, 3 * s + 1, 3 * s + 2
        P, Q = kin.rocker_pivots[s], kin.bogie_pivots[s]
        cg_b, cg_r = kin.bogie_cgs[s], kin.rocker_cgs[s]
        for wh in (f, md):
            A[2 * s, wh] = _moment_arm(points[wh], Q, ax0, ax1, ax2)
        rhs[2 * s] = m_b * g * _moment_arm(cg_b, Q, ax0, ax1, ax2)
        for wh in (f, md, rr):
            A[2 * s + 1, wh] = _moment_arm(points[wh], P, ax0, ax1, ax2)
        rhs[2 * s + 1] = g * (
            m_b * _moment_arm(cg_b, P, ax0, ax1, ax2) + m_r * _moment_arm(cg_r, P, ax0, ax1, ax2)
        )
    for wh in range(6):
        A[4, wh] = 1.0
        A[5, wh] = _moment_arm(points[wh], kin.position, fx0, fx1, fx2)
    rhs[4] = mr.total * g
    rhs[5] = g * (
        m_b
        * (
            _moment_arm(kin.bogie_cgs[0], kin.position, fx0, fx1, fx2)
            + _moment_arm(kin.bogie_cgs[1], kin.position, fx0, fx1, fx2)
        )
        + m_r
        * (
            _moment_arm(kin.rocker_cgs[0], kin.position, fx0, fx1, fx2)
            + _moment_arm(kin.rocker_cgs[1], kin.position, fx0, fx1, fx2)
        )
    )
    solve_in_place(A, rhs, 6)
    for wh in range(6):
        V = rhs[wh]
        d0, d1, d2 = (
            kin.centres[wh, 0] - points[wh, 0],
            kin.centres[wh, 1] - points[wh, 1],
            kin.centres[wh, 2] - points[wh, 2],
        )
        n_z = d2 / np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        cl, sl = np.cos(angles[wh]), np.sin(angles[wh])
        out[0, wh] = V
        out[1, wh] = V * n_z
        out[2, wh] = V * (cl * kin.heading[wh, 2] + sl * kin.up[wh, 2])
        out[3, wh] = V * kin.axle[wh, 2]


# -- Bekker sand: sinkage and rolling resistance, Eq. 3.17 (corrected), and stiffness, Eq. 3.23-3.24 --

N_PER_LB = 4.4482216152605
M_PER_IN = 0.0254


@kernel
def bekker(load, r, w_t, n, k_c, k_phi):
    """Wheel sinkage y_s (m) and rolling resistance f_r (N) on Bekker soil, Eq. 3.17 as corrected.

    In Bekker's units (W wheel load in lb, b = w_t tire width and D = 2r diameter in inches,
    k_c, k_phi the soil moduli in lb/in^(n+1) and lb/in^(n+2), n the sinkage exponent; thesis
    ref. [9] pp. 240, 437-439):

        y_s = (3 W / ((3 - n)(k_c + b k_phi) sqrt(D)))^(2 / (2n + 1))
        R   = (3 W)^((2n+2)/(2n+1))
              / ((3 - n)^((2n+2)/(2n+1)) (n + 1) (k_c + b k_phi)^(1/(2n+1)) D^((n+1)/(2n+1)))

    For n = 1.1, k_c = 0.1, k_phi = 3.9 these are the thesis's printed constants 1.313, 4.877,
    0.656 and 0.3125 (its sinkage formula lost the exponent in print). Inputs and outputs are
    SI; the conversion happens here only. A load <= 0 gives no sinkage and no resistance.
    """
    W = max(load, 0.0) / N_PER_LB
    b = w_t / M_PER_IN
    D = 2.0 * r / M_PER_IN
    k = k_c + b * k_phi
    y_s_in = (3.0 * W / ((3.0 - n) * k * np.sqrt(D))) ** (2.0 / (2.0 * n + 1.0))
    e = (2.0 * n + 2.0) / (2.0 * n + 1.0)
    R_lb = (3.0 * W) ** e / (
        (3.0 - n) ** e * (n + 1.0) * k ** (1.0 / (2.0 * n + 1.0)) * D ** ((n + 1.0) / (2.0 * n + 1.0))
    )
    return y_s_in * M_PER_IN, R_lb * N_PER_LB


@kernel
def effective_stiffness_of(load, r, w_t, k_w, n, k_c, k_phi):
    """Effective tire-ground stiffness (N/m), Eq. 3.23-3.24: tire and soil springs in series.

    Rock is rigid (assumption 15; ``n`` NaN): k_e = k_w. On sand the soil stiffness is the
    secant k_s = f_c / y_s of Bekker's sinkage at the load, and k_e = k_s k_w / (k_s + k_w)."""
    if np.isnan(n):
        return k_w
    y_s, _ = bekker(load, r, w_t, n, k_c, k_phi)
    k_s = load / y_s if y_s > 0.0 else np.inf
    return k_s * k_w / (k_s + k_w) if np.isfinite(k_s) else k_w


# -- the records' batched views ------------------------------------------------------------------


@dataclass(frozen=True)
class ContactScan:
    """Per-wheel result of a placement rim scan; every array has the wheels' leading shape (...)."""

    clearance: np.ndarray  # m: lowest rim point height above the terrain (negative = penetration)
    angle: np.ndarray  # rad: contact angle lambda (beta of that point)
    point: np.ndarray  # (..., 3) m: the rim point (the contact point when clearance is 0)
    terrain_normal: np.ndarray  # (..., 3): upward terrain normal under the contact
    off_map: np.ndarray  # bool: part of the scanned rim lies off the map


def sin_cos_table(beta) -> np.ndarray:
    """(k, 2): sin and cos of the angles ``beta`` (k,) rad for ``rim_scan_into``, libm's (the
    functions the kernels call)."""
    return np.array([[math.sin(b), math.cos(b)] for b in np.asarray(beta, float)]).reshape(-1, 2)


@dataclass(frozen=True)
class TireContact:
    """Contacts of tires from their compression (``CONTACT_T``'s fields), arrays (..., ) per
    wheel unless noted; ``force`` and ``point``, ``normal`` (..., 3)."""

    force: np.ndarray
    magnitude: np.ndarray  # f_c, N
    angle: np.ndarray  # lambda, rad (Eq. 4.11)
    point: np.ndarray
    normal: np.ndarray  # unit, contact -> centre
    compression: np.ndarray  # m: the larger of the primary and secondary compression (>= 0)
    compression_back: np.ndarray
    compression_front: np.ndarray
    angle_back: np.ndarray
    angle_front: np.ndarray
    off_map: np.ndarray  # bool
    gap_back: np.ndarray  # m: raw largest penetration (negative = clear of the ground)
    gap_front: np.ndarray
    angle_valley: np.ndarray  # rad: lowest rim point between the two contacts

    @property
    def in_contact(self) -> np.ndarray:
        return self.magnitude > 0.0

    @classmethod
    def from_records(cls, con, shape=None) -> "TireContact":
        """The batched view of ``CONTACT_T`` records (B,) as (B, 6) arrays (or ``shape``)."""
        shape = tuple(con.shape if shape is None else shape)
        out = {
            name: np.array(con[name]).reshape(shape + np.asarray(con[name]).shape[len(con.shape) :])
            for name in CONTACT_T.names
        }
        out["off_map"] = out["off_map"] != 0
        return cls(**out)
