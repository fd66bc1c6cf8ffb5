"""The rover's local elevation map: heights it has seen with the mast camera, fused over time.

What the planner and the look-ahead plan on when ``terrain_source`` is ``sensed`` (thesis Sec.
1.1: take a picture ahead, model that terrain onboard, simulate the rover over it). The map
lives in the ``map`` frame on the node lattice of the terrain the rover was given (its origin,
node spacing U and extent: the frame an orbital map fixes), and estimates the height of every
node from the camera's points alone. The soil classes come from that prior map (a camera
sees no bearing strength); its heights are never read.

Measurement model. The terrain between nodes is the thesis's triangle planes (Eq. 2.2-2.4 in
barycentric form, ``model.terrain``): a point (x, y, z) that falls in triangle (a, b, c) with
barycentric weights (w_a, w_b, w_c) measures z = w_a h_a + w_b h_b + w_c h_c. Every point adds
its equation, weighted by 1 / sigma_z^2, to the normal equations of all node heights (the
information form of a Kalman filter with no process noise: fusing over time is summing):
``D`` (the diagonal), one coupling per triangle edge (``Ex``, ``Ey``, ``Ed``: along x, along y,
the diagonal) and ``b``. So a point anywhere in a triangle counts for its three nodes at the
weights the map's own interpolation gives it, and with exact points the seen nodes carry the
true height (no binning error on slopes, as a cell-mean map has).

Solving. After each frame the heights are the weighted least-squares solution over the nodes
it touched, in overlapping square tiles (``tile`` nodes a side, the outer ``ring`` solved with
a tile but kept from the next) by a banded Cholesky factorization, the nodes around a tile
held at their heights: a block Gauss-Seidel step. With a prior of ``prior_sigma`` on every
node (a proximal step toward the last solution: a node its points do not yet fix stays where
it was) the system is always positive definite. A tile is solved again once a node of it has
gained a ``resolve_growth`` share of information, or a neighbour moved by more than half its
standard deviation when it was last solved (so the tiles settle on one solution over the
frames).

Variance. The diagonal of the inverse of a tile's normal matrix, from its Cholesky band
(Takahashi's recursion): the node's variance given its points and its neighbours'. It grows
without bound (to ``prior_sigma``^2) for a node its points do not fix (one point in a triangle
fixes none of its three nodes). It is multiplied by the node's variance factor where that is
above 1: the mean, over its points weighted as they count for it, of their squared residuals
against the solved map in units of their own variance (``add_residuals``), the a posteriori
factor of a least-squares fit. Points that do not fit the map's planes as their noise says (on
a vertical wall a range error moves a point along its ray to where the wall's height is quite
another) raise their nodes' variance instead of their height's confidence. A node is known
when its standard deviation is at most ``known_sigma``; known nodes above ``uncertain_sigma``
are uncertain.

Point noise: the stereo range error of the camera (``camera``), sigma_r = k r^2 at range r
(``range_k`` = sigma_d / (f B)), acts along the ray: it moves the point by sigma_r d_z in
height and sigma_r d_h across the ground (d_z, d_h the ray's vertical and horizontal
direction cosines), which on ground of slope s is an error of up to sigma_r (d_z + s d_h) in
the height of the place the point lands on. So sigma_z^2 = sigma_r^2 (d_z^2 + s^2 d_h^2) +
sigma_floor^2 with s = ``slope``, or the slope of the point's triangle on the map as solved so
far where that is steeper (a wall's points, whose range error is nearly all error in height,
count for little).

As elevation_mapping does (ANYbotics), a point is checked against the map first: where its
triangle's three nodes are known, a point farther than ``gate`` standard deviations from the
map's height there (the point's and the map's variance) is dropped and counted (0: no gate).
The map is built at the camera's true pose (the planner localizes by the ground truth), so no
height drift with motion is modelled. ``max_age`` (s, 0: kept for ever) forgets a node not seen
for that long: its information is dropped, its last height held fixed in its neighbours'
equations.

Units: m, s; positions in ``map``. Arrays are (nx, ny) over the lattice, x along the first
index (REP-103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..errors import ParameterError
from ..model.jit import inline_kernel, kernel
from ..model.params import check_fields, params_from_mapping, spec
from ..model.terrain import Terrain
from .imu import quaternion_matrix
from .sensed_patch import SensedPatch, fill_unknown, lattice_terrain

__all__ = ["MapParams", "MAP_FIELDS", "ElevationMap"]


#: The numeric fields of ``MapParams``: unit, what it does, allowed range.
MAP_FIELDS = {
    "known_sigma": spec("m", "a node with a larger height standard deviation is unknown", 1e-4, 10.0),
    "uncertain_sigma": spec("m", "a known node with a larger standard deviation is uncertain", 1e-4, 10.0),
    "range_k": spec(
        "1/m",
        "stereo range error per range squared, sigma_r = k r^2 (the camera's sigma_d / (f B))",
        0.0,
        1.0,
    ),
    "slope": spec("1", "steepest ground slope a point's range error is allowed for", 0.0, 10.0),
    "sigma_floor": spec("m", "least height standard deviation of a point", 1e-5, 1.0),
    "gate": spec("sigma", "Mahalanobis gate on a point against the map (0: off)", 0.0, 100.0),
    "max_age": spec("s", "forget a node not seen this long (0: keep)", 0.0, 1e9),
    "prior_sigma": spec(
        "m", "how far a solve may move a node its points do not fix from where it was", 1e-3, 1e3
    ),
    "tile": spec("nodes", "side of the square tiles a frame's nodes are solved in", 4.0, 1000.0),
    "ring": spec("nodes", "rings of a tile solved with it but not kept (the tiles overlap)", 0.0, 100.0),
    "solve_tolerance": spec("m", "tiles are solved again while a height moves more than this", 1e-12, 0.01),
    "solve_passes": spec("passes", "block Gauss-Seidel passes over the tiles per frame, at most", 1.0, 100.0),
    "resolve_growth": spec(
        "1", "a node is solved for again once its information has grown by this factor", 1.0, 100.0
    ),
    "solve_margin": spec(
        "nodes", "the solve covers the nodes a frame touched and this many around", 0.0, 100.0
    ),
}


@dataclass(frozen=True)
class MapParams:
    """The elevation map's settings (see the module doc). ``range_k`` defaults to the default
    camera's: 0.1 px / (92.4 px x 0.10 m)."""

    known_sigma: float = 0.05
    uncertain_sigma: float = 0.02
    range_k: float = 0.010825
    sigma_floor: float = 0.002
    slope: float = 0.6
    gate: float = 5.0
    max_age: float = 0.0
    prior_sigma: float = 10.0
    solve_margin: int = 2
    resolve_growth: float = 1.25
    solve_tolerance: float = 1e-5
    solve_passes: int = 1
    tile: int = 20
    ring: int = 3
    source: str | None = None

    def __post_init__(self) -> None:
        check_fields(self, MAP_FIELDS, self.source)
        for name in ("solve_margin", "tile", "ring", "solve_passes"):
            v = getattr(self, name)
            if v != int(v):
                raise ParameterError(name, v, "a whole number of nodes", self.source)
            object.__setattr__(self, name, int(v))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, source: str | None = None) -> "MapParams":
        return params_from_mapping(cls, data, tuple(MAP_FIELDS), "elevation map", source)


# -- kernels -----------------------------------------------------------------------------------
@kernel
def fuse_points(pts, rot, pos, grid, prm, t, D, Ex, Ey, Ed, b, W, h, fresh, seen, box, counts, used):
    """Add the points ``pts`` (N, 3, camera frame, m; NaN rows skipped) seen from ``pos`` (3,
    m, map) with the camera's axes ``rot`` (3 x 3, camera to map) to the normal equations.

    grid: [x0, y0, 1/U, nx, ny] of the lattice; prm: [range_k, sigma_floor, gate, known
    variance, slope]; ``D`` (nx, ny) the information on each node, ``Ex``/``Ey``/``Ed`` the
    coupling of node (i, j) to (i+1, j), (i, j+1), (i+1, j+1); ``b`` and ``W`` the sums of
    s w z and s w (s = 1 / sigma_z^2); ``h`` the current solution (``fresh``: not solved for
    yet), ``seen`` (s) when each node last got a point. ``box`` [i0, i1, j0, j1]
    grows to the nodes touched; ``counts`` [used, gated, off the map] are added to; ``used``
    (N, 6) gets each point's cell i, j, its u, v in it, its height z and variance (i = -1: not
    used), for ``add_residuals``.
    """
    x0, y0, inv_u = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    k_r, floor, gate, known_var, slope2 = prm[0], prm[1], prm[2], prm[3], prm[4] * prm[4]
    for n in range(pts.shape[0]):
        used[n, 0] = -1.0
        cx, cy, cz = float(pts[n, 0]), float(pts[n, 1]), float(pts[n, 2])
        if not (cx == cx and cy == cy and cz == cz):
            continue
        r = math.sqrt(cx * cx + cy * cy + cz * cz)
        if r <= 0.0:
            continue
        wx = rot[0, 0] * cx + rot[0, 1] * cy + rot[0, 2] * cz + pos[0]
        wy = rot[1, 0] * cx + rot[1, 1] * cy + rot[1, 2] * cz + pos[1]
        wz = rot[2, 0] * cx + rot[2, 1] * cy + rot[2, 2] * cz + pos[2]
        fx = (wx - x0) * inv_u
        fy = (wy - y0) * inv_u
        if not (fx >= 0.0 and fx <= nx - 1 and fy >= 0.0 and fy <= ny - 1):
            counts[2] += 1
            continue
        i = int(min(fx, nx - 1.000001))
        j = int(min(fy, ny - 1.000001))
        u, v = fx - i, fy - j
        # the triangle's nodes and barycentric weights, as model.terrain.triangle_in splits a cell
        if u >= v:  # lower: (i, j), (i+1, j), (i+1, j+1)
            ia, ja, ib, jb = i, j, i + 1, j
            wa, wb, wc = 1.0 - u, u - v, v
        else:  # upper: (i, j), (i, j+1), (i+1, j+1)
            ia, ja, ib, jb = i, j, i, j + 1
            wa, wb, wc = 1.0 - v, v - u, u
        ic, jc = i + 1, j + 1
        dz = (wz - pos[2]) / r
        sr = k_r * r * r
        s2 = slope2
        if not (fresh[ia, ja] or fresh[ib, jb] or fresh[ic, jc]):
            # the ground's own slope where the map has it: steeper than ``slope``, the point's
            # range error is that much more an error in height (a wall's points are weak)
            if u >= v:
                gu, gv = h[ib, jb] - h[ia, ja], h[ic, jc] - h[ib, jb]
            else:
                gu, gv = h[ic, jc] - h[ib, jb], h[ib, jb] - h[ia, ja]
            g2 = (gu * gu + gv * gv) * inv_u * inv_u
            if g2 > s2:
                s2 = g2
        var = sr * sr * (dz * dz + s2 * (1.0 - dz * dz)) + floor * floor
        if gate > 0.0:
            va, vb, vc = D[ia, ja], D[ib, jb], D[ic, jc]
            if (
                va * known_var >= 1.0
                and vb * known_var >= 1.0
                and vc * known_var >= 1.0
                and not (fresh[ia, ja] or fresh[ib, jb] or fresh[ic, jc])
            ):
                pred = wa * h[ia, ja] + wb * h[ib, jb] + wc * h[ic, jc]
                pv = wa * wa / va + wb * wb / vb + wc * wc / vc
                e = wz - pred
                if e * e > gate * gate * (var + pv):
                    counts[1] += 1
                    continue
        s = 1.0 / var
        D[ia, ja] += s * wa * wa
        D[ib, jb] += s * wb * wb
        D[ic, jc] += s * wc * wc
        b[ia, ja] += s * wa * wz
        b[ib, jb] += s * wb * wz
        b[ic, jc] += s * wc * wz
        W[ia, ja] += s * wa
        W[ib, jb] += s * wb
        W[ic, jc] += s * wc
        Ed[i, j] += s * wa * wc  # (i, j)-(i+1, j+1)
        if u >= v:
            Ex[i, j] += s * wa * wb  # (i, j)-(i+1, j)
            Ey[i + 1, j] += s * wb * wc  # (i+1, j)-(i+1, j+1)
        else:
            Ey[i, j] += s * wa * wb  # (i, j)-(i, j+1)
            Ex[i, j + 1] += s * wb * wc  # (i, j+1)-(i+1, j+1)
        seen[ia, ja] = t
        seen[ib, jb] = t
        seen[ic, jc] = t
        if i < box[0]:
            box[0] = i
        if i + 1 > box[1]:
            box[1] = i + 1
        if j < box[2]:
            box[2] = j
        if j + 1 > box[3]:
            box[3] = j + 1
        counts[0] += 1
        used[n, 0], used[n, 1], used[n, 2], used[n, 3], used[n, 4], used[n, 5] = i, j, u, v, wz, var


@kernel
def add_residuals(used, h, R, Rw):
    """For every point ``fuse_points`` used (``used``), its squared residual against the
    solved heights ``h`` in units of its variance, q = (z - sum w h)^2 / sigma_z^2, summed into
    its three nodes at their weights: ``R`` += w q, ``Rw`` += w. R / Rw is a node's variance
    factor: near 1 (a little under) where the points fit the map's planes as their noise says,
    far above where they do not (a wall's points, moved along their rays by the range error)."""
    for n in range(used.shape[0]):
        if used[n, 0] < 0.0:
            continue
        i, j = int(used[n, 0]), int(used[n, 1])
        u, v, z, var = used[n, 2], used[n, 3], used[n, 4], used[n, 5]
        if u >= v:
            ia, ja, ib, jb = i, j, i + 1, j
            wa, wb, wc = 1.0 - u, u - v, v
        else:
            ia, ja, ib, jb = i, j, i, j + 1
            wa, wb, wc = 1.0 - v, v - u, u
        e = z - (wa * h[ia, ja] + wb * h[ib, jb] + wc * h[i + 1, j + 1])
        q = e * e / var
        R[ia, ja] += wa * q
        R[ib, jb] += wb * q
        R[i + 1, j + 1] += wc * q
        Rw[ia, ja] += wa
        Rw[ib, jb] += wb
        Rw[i + 1, j + 1] += wc


#: Node (i, j)'s neighbours in the triangulation: along x, along y and along the diagonal that
#: splits each cell (``model.terrain.triangle_in``).
NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1))


@inline_kernel
def _edge(Ex, Ey, Ed, i, j, m, k):
    """The coupling array and its index for the edge between node (i, j) and its neighbour
    (m, k): ``Ex`` along x, ``Ey`` along y, ``Ed`` along the diagonal, each held at the lower
    node."""
    if i == m:
        return Ey, i, min(j, k)
    if j == k:
        return Ex, min(i, m), j
    return Ed, min(i, m), min(j, k)


@kernel
def _row(i, j, i0, j0, mi, mj, along_j):
    """The box's number of node (i, j)."""
    return (i - i0) * mj + (j - j0) if along_j else (j - j0) * mi + (i - i0)


@kernel
def solve_box(D, Ex, Ey, Ed, b, W, h, var, fresh, box, inner, prior, work, moved, tol):
    """Solve for the heights of the nodes in ``box`` [i0, i1, j0, j1] (inclusive, clipped to
    the map), the nodes around it held at theirs: (A + diag(p)) h = b + diag(p) h_old with
    p = ``prior`` (1/m^2) on every node that has information (a proximal step toward the last
    solution: a node its points do not yet fix stays where it was; one they fix moves to the
    least-squares height over the frames; a node's first estimate, ``fresh``, is the
    weighted mean of its points' heights, b / W).
    Banded Cholesky factorization G G^T, the box's nodes numbered along its shorter side so
    that the band is that side plus one; ``var`` gets the diagonal of (A + diag(p))^-1 over
    the box (Takahashi's recursion on the band), inf where a node has no information. Only
    the nodes in ``inner`` [i0, i1, j0, j1] take the results: the ring around them is solved
    with them so that none of them is judged with a neighbour held; ``moved`` marks those whose
    height changed by more than ``tol`` (m) plus half its standard deviation.
    ``work``: scratch of at least (2 nodes, band + 1) floats. Returns the nodes solved for
    (0 when none in the box has information)."""
    nx, ny = D.shape
    i0, i1, j0, j1 = max(box[0], 0), min(box[1], nx - 1), max(box[2], 0), min(box[3], ny - 1)
    mi, mj = i1 - i0 + 1, j1 - j0 + 1
    if mi <= 0 or mj <= 0:
        return 0
    informed = False
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if D[i, j] > 0.0:
                informed = True
    if not informed:
        return 0
    along_j = mj <= mi  # number the nodes j fastest when the box is narrower in j
    n = mi * mj
    bw = (mj if along_j else mi) + 1
    G = work[:n, : bw + 1]  # G[r, q] = G(r, r - q), the lower band
    Z = work[n : 2 * n, : bw + 1]  # the inverse's band, the same way
    G[:, :] = 0.0
    rhs = np.empty(n)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if fresh[i, j] and W[i, j] > 0.0:
                h[i, j] = b[i, j] / W[i, j]
                fresh[i, j] = False
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            r = _row(i, j, i0, j0, mi, mj, along_j)
            d = D[i, j]
            if d <= 0.0:
                G[r, 0] = 1.0
                rhs[r] = h[i, j]
                continue
            G[r, 0] = d + prior
            acc = b[i, j] + prior * h[i, j]
            for di, dj in NEIGHBOURS:
                m, k = i + di, j + dj
                if m < 0 or m >= nx or k < 0 or k >= ny:
                    continue
                E, p, q = _edge(Ex, Ey, Ed, i, j, m, k)
                a = E[p, q]
                if a == 0.0:
                    continue
                if m < i0 or m > i1 or k < j0 or k > j1:
                    acc -= a * h[m, k]  # held: into the right-hand side
                    continue
                c = _row(m, k, i0, j0, mi, mj, along_j)
                if c < r:
                    G[r, r - c] = a
            rhs[r] = acc
    for r in range(n):  # Cholesky on the band, in place
        lo = max(0, r - bw)
        for c in range(lo, r + 1):
            s = G[r, r - c]
            for k in range(max(lo, c - bw), c):
                s -= G[r, r - k] * G[c, c - k]
            if c == r:
                G[r, 0] = math.sqrt(s) if s > 0.0 else 1e-150
            else:
                G[r, r - c] = s / G[c, 0]
    for r in range(n):  # G y = rhs
        s = rhs[r]
        for k in range(max(0, r - bw), r):
            s -= G[r, r - k] * rhs[k]
        rhs[r] = s / G[r, 0]
    for r in range(n - 1, -1, -1):  # G^T h = y
        s = rhs[r]
        for k in range(r + 1, min(n, r + bw + 1)):
            s -= G[k, k - r] * rhs[k]
        rhs[r] = s / G[r, 0]
    # Takahashi: Z = (G G^T)^-1 on the band, from the last row up;
    # Z(i, j) = (delta_ij / G_jj - sum_{k = j+1}^{j+bw} G(k, j) Z(i, k)) / G_jj for i >= j
    for j in range(n - 1, -1, -1):
        top = min(n - 1, j + bw)
        for i in range(top, j - 1, -1):
            s = 1.0 / G[j, 0] if i == j else 0.0
            for k in range(j + 1, top + 1):
                hi, lo = (i, k) if i >= k else (k, i)
                s -= G[k, k - j] * Z[hi, hi - lo]
            Z[i, i - j] = s / G[j, 0]
    for i in range(max(i0, inner[0]), min(i1, inner[1]) + 1):
        for j in range(max(j0, inner[2]), min(j1, inner[3]) + 1):
            r = _row(i, j, i0, j0, mi, mj, along_j)
            if D[i, j] > 0.0:
                moved[i, j] = abs(rhs[r] - h[i, j]) > tol + 0.5 * math.sqrt(max(Z[r, 0], 0.0))
                h[i, j] = rhs[r]
                var[i, j] = Z[r, 0]
            else:
                var[i, j] = np.inf
    return n


@kernel
def solve_heights(
    D, Ex, Ey, Ed, b, W, h, var, fresh, D_solved, growth, box, prior, tile, ring, tol, passes, work, moved
):
    """``solve_box`` over ``box`` in square tiles: each solves ``tile`` x ``tile`` nodes and
    keeps the results of all but the outer ``ring`` of them (the tiles overlap by two rings),
    so that every node is solved with at least ``ring`` rings of free neighbours around it:
    the tiles keep the band, and the cost, small. A tile is solved where a node of the part it
    keeps has gained information since it was last solved for, more than ``growth`` times
    ``D_solved`` (its information then; updated here): a patch seen frame after frame is
    solved again every few frames; and every tile with a node that moved by more than ``tol``
    m (``solve_box``) when it was last solved, in the pass before or the frame before
    (``moved``, kept between frames): block Gauss-Seidel, a pass a frame by default (at most
    ``passes`` a frame), so that the tiles settle on one solution over the frames. ``work``:
    at least (2 tile^2, tile + 2); ``moved``: (nx, ny). Returns the nodes solved for."""
    nx, ny = D.shape
    i0, i1, j0, j1 = max(box[0], 0), min(box[1], nx - 1), max(box[2], 0), min(box[3], ny - 1)
    step = tile - 2 * ring
    solved = 0
    t = np.empty(4, np.int64)
    keep = np.empty(4, np.int64)
    before = np.zeros((nx, ny), np.bool_)
    for npass in range(passes):
        for i in range(nx):
            for j in range(ny):
                before[i, j] = moved[i, j]
                moved[i, j] = False
        any_solved = False
        a0 = i0
        while a0 <= i1:
            c0 = j0
            while c0 <= j1:
                keep[0], keep[1] = a0, min(a0 + step - 1, i1)
                keep[2], keep[3] = c0, min(c0 + step - 1, j1)
                t[0], t[1] = max(keep[0] - ring, 0), min(keep[1] + ring, nx - 1)
                t[2], t[3] = max(keep[2] - ring, 0), min(keep[3] + ring, ny - 1)
                hit = False
                if npass == 0:
                    for i in range(keep[0], keep[1] + 1):
                        for j in range(keep[2], keep[3] + 1):
                            if D[i, j] > growth * D_solved[i, j]:
                                hit = True
                for i in range(t[0], t[1] + 1):
                    for j in range(t[2], t[3] + 1):
                        if before[i, j]:
                            hit = True
                if hit:
                    any_solved = True
                    solved += solve_box(D, Ex, Ey, Ed, b, W, h, var, fresh, t, keep, prior, work, moved, tol)
                    for i in range(keep[0], keep[1] + 1):
                        for j in range(keep[2], keep[3] + 1):
                            D_solved[i, j] = D[i, j]
                c0 += step
            a0 += step
        if not any_solved:
            break
    return solved


@kernel
def age_out(seen, t, max_age, D, Ex, Ey, Ed, b, W, h, var, fresh, D_solved, R, Rw):
    """Forget every node last seen more than ``max_age`` s before ``t``: its information goes
    (its variance is inf), its height is held fixed in its neighbours' equations (moved into
    their ``b``). Returns how many were forgotten."""
    nx, ny = D.shape
    gone = 0
    for i in range(nx):
        for j in range(ny):
            if D[i, j] <= 0.0 or t - seen[i, j] <= max_age:
                continue
            for di, dj in NEIGHBOURS:
                m, k = i + di, j + dj
                if m < 0 or m >= nx or k < 0 or k >= ny:
                    continue
                E, p, q = _edge(Ex, Ey, Ed, i, j, m, k)
                b[m, k] -= E[p, q] * h[i, j]
                E[p, q] = 0.0
            D[i, j] = 0.0
            b[i, j] = 0.0
            W[i, j] = 0.0
            var[i, j] = np.inf
            D_solved[i, j] = 0.0
            R[i, j] = 0.0
            Rw[i, j] = 0.0
            fresh[i, j] = True
            gone += 1
    return gone


# -- the map -----------------------------------------------------------------------------------


def _camera_pose(position, quaternion) -> tuple[np.ndarray, np.ndarray]:
    """The camera's position (3,) m and rotation matrix (3, 3) from ``position`` and the unit
    ``quaternion`` (x, y, z, w), refused when not finite or not of unit length."""
    pos = np.asarray(position, float).reshape(3)
    q = np.asarray(quaternion, float).reshape(4)
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
        raise ParameterError("camera pose", (*pos, *q), "position and quaternion must be finite")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise ParameterError("camera quaternion", tuple(q), "must be a unit quaternion (x, y, z, w)")
    return pos, quaternion_matrix(q / norm)


class ElevationMap:
    """The elevation map on ``prior``'s lattice (see the module doc): ``fuse`` each camera
    frame, then read ``heights`` / ``variance`` / ``known``, ``view()`` (the whole map as a
    terrain, unknown filled) or ``patch(points, margin)`` (a rectangle for the look-ahead)."""

    def __init__(self, prior: Terrain, params: MapParams | None = None):
        self.prior = prior
        self.params = params or MapParams()
        nx, ny = prior.shape
        x0, y0 = prior.origin
        self.grid = np.array([x0, y0, 1.0 / prior.resolution, nx, ny], float)
        self.reset()

    def reset(self) -> None:
        """Forget everything seen."""
        nx, ny = self.prior.shape
        z = lambda: np.zeros((nx, ny))  # noqa: E731
        self._eqs = self.D, self.Ex, self.Ey, self.Ed, self.b, self.W = z(), z(), z(), z(), z(), z()
        self.h = z()
        self.var = np.full((nx, ny), np.inf)
        self.R, self.Rw = z(), z()  # the points' residuals (``add_residuals``)
        self.seen = np.full((nx, ny), -np.inf)
        self.fresh = np.ones((nx, ny), np.bool_)
        self.D_solved = np.zeros((nx, ny))  # each node's information when it was last solved for
        self._moved = np.zeros((nx, ny), np.bool_)
        self._used = np.empty((0, 6))
        self.revision = 0
        self.frames = 0
        self.points = self.gated = self.off_map = self.forgotten = 0
        self.solved = 0  # nodes solved for, over all frames
        tile = self.params.tile
        self._work = np.empty((2 * tile * tile, tile + 2))
        self._cache: dict[str, Any] = {}

    # -- fusion -----------------------------------------------------------------------------
    def fuse(self, points, position, quaternion, t: float) -> dict[str, int]:
        """Fuse one frame: ``points`` (..., 3) in camera_link (m, NaN: nothing seen), the camera
        at ``position`` (3, m, map) with attitude ``quaternion`` (x, y, z, w: camera_link in
        map), taken at ``t`` (s). The points are taken as float32, as ``camera/points``
        carries them, so a frame fused in process and one fused from its message give the
        same map. Returns the frame's counts: points used, gated, off the map; nodes solved for."""
        pts = np.ascontiguousarray(np.asarray(points).reshape(-1, 3), dtype=np.float32)
        pos, rot = _camera_pose(position, quaternion)
        p = self.params
        if p.max_age > 0.0:
            self.forgotten += int(
                age_out(
                    self.seen,
                    float(t),
                    p.max_age,
                    *self._eqs,
                    self.h,
                    self.var,
                    self.fresh,
                    self.D_solved,
                    self.R,
                    self.Rw,
                )
            )
        nx, ny = self.prior.shape
        box = np.array([nx, -1, ny, -1], np.int64)
        counts = np.zeros(3, np.int64)
        prm = np.array([p.range_k, p.sigma_floor, p.gate, p.known_sigma**2, p.slope])
        if self._used.shape[0] < len(pts):  # per point: cell, place in it, z, variance
            self._used = np.empty((len(pts), 6))
        used = self._used[: len(pts)]
        fuse_points(
            pts,
            rot,
            pos,
            self.grid,
            prm,
            float(t),
            *self._eqs,
            self.h,
            self.fresh,
            self.seen,
            box,
            counts,
            used,
        )
        solved = self._solve(box) if box[1] >= box[0] else 0
        add_residuals(used, self.h, self.R, self.Rw)
        self.frames += 1
        self.points += int(counts[0])
        self.gated += int(counts[1])
        self.off_map += int(counts[2])
        self.solved += solved
        self.revision += 1
        self._cache.clear()
        return {"used": int(counts[0]), "gated": int(counts[1]), "off_map": int(counts[2]), "solved": solved}

    def _solve(self, box: np.ndarray) -> int:
        """Solves the heights of the nodes in ``box`` (i0, i1, j0, j1, grown by the solve
        margin) by tiles; how many nodes were solved for."""
        p = self.params
        box += np.array([-1, 1, -1, 1]) * p.solve_margin
        prior = p.prior_sigma**-2
        return int(
            solve_heights(
                *self._eqs,
                self.h,
                self.var,
                self.fresh,
                self.D_solved,
                p.resolve_growth,
                box,
                prior,
                p.tile,
                p.ring,
                p.solve_tolerance,
                p.solve_passes,
                self._work,
                self._moved,
            )
        )

    # -- reading ----------------------------------------------------------------------------
    def _cached(self, key: str, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def variance(self) -> np.ndarray:
        """(nx, ny) height variance of each node, m^2 (inf: unknown): the solve's, times the
        node's variance factor where its points fit worse than their noise says (the a
        posteriori factor of a least-squares fit, ``add_residuals``)."""

        def make():
            factor = np.where(self.Rw > 0.0, self.R / np.maximum(self.Rw, 1e-300), 1.0)
            return self.var * np.maximum(factor, 1.0)

        return self._cached("variance", make)

    @property
    def known(self) -> np.ndarray:
        """(nx, ny) True where the node's standard deviation is at most ``known_sigma``."""
        return self._cached("known", lambda: self.variance <= self.params.known_sigma**2)

    @property
    def heights(self) -> np.ndarray:
        """(nx, ny) heights, m; NaN where unknown."""
        return self._cached("heights", lambda: np.where(self.known, self.h, np.nan))

    @property
    def uncertain(self) -> np.ndarray:
        return self.known & (self.variance > self.params.uncertain_sigma**2)

    def view(self) -> Terrain:
        """The whole map as a terrain (the planner's scan reads it), unknown nodes filled."""

        def make():
            nx, ny = self.prior.shape
            filled = np.empty((nx, ny))
            fill_unknown(self.heights, self.known, filled, np.empty(nx * ny, np.int64))
            return lattice_terrain(self.prior, filled, 0, 0, f"{self.prior.name} (sensed)")

        return self._cached("view", make)

    def patch(self, points, margin: float) -> SensedPatch:
        """The rectangle around ``points`` (k, 2, m) widened by ``margin`` (m), clipped to the
        map: what a look-ahead from there to there reads."""
        pts = np.asarray(points, float).reshape(-1, 2)
        x0, y0 = self.prior.origin
        U = self.prior.resolution
        nx, ny = self.prior.shape
        lo = pts.min(0) - margin
        hi = pts.max(0) + margin
        i0 = int(np.clip(np.floor((lo[0] - x0) / U), 0, nx - 2))
        i1 = int(np.clip(np.ceil((hi[0] - x0) / U), i0 + 1, nx - 1))
        j0 = int(np.clip(np.floor((lo[1] - y0) / U), 0, ny - 2))
        j1 = int(np.clip(np.ceil((hi[1] - y0) / U), j0 + 1, ny - 1))
        sl = (slice(i0, i1 + 1), slice(j0, j1 + 1))
        return SensedPatch(
            i0,
            j0,
            self.heights[sl].copy(),
            self.variance[sl].copy(),
            self.prior.origin,
            U,
            self.params.uncertain_sigma,
        )

    def summary(self) -> dict[str, Any]:
        known = self.known
        return {
            "frames": self.frames,
            "points": self.points,
            "gated": self.gated,
            "off_map": self.off_map,
            "forgotten": self.forgotten,
            "known_nodes": int(known.sum()),
            "uncertain_nodes": int(self.uncertain.sum()),
            "known_area_m2": float(known.sum() * self.prior.resolution**2),
        }
