"""What the planner falls back on when the straight way fails: the places where the rover or a
look-ahead rover failed (``FailureMemory``) and a coarse route over the known map around them
(``coarse_route``), on which the horizon scan is then centred (``autonomy.Navigator``).

Positions m in the map frame.
"""

from __future__ import annotations

import heapq
import math
from typing import Sequence

import numpy as np

from .planner import RayScan
from .terrain import Terrain

__all__ = ["FailureMemory", "coarse_route", "route_point"]


class FailureMemory:
    """Places where the rover or a look-ahead rover failed (x, y m, with why): a ray passing
    within ``radius`` of one, beyond ``radius`` from its own start, is not taken."""

    def __init__(self, radius: float):
        self.radius = float(radius)
        self.points: list[tuple[float, float, str]] = []

    def __len__(self) -> int:
        return len(self.points)

    def add(self, xy, why: str) -> None:
        if self.radius <= 0 or xy is None or not all(map(math.isfinite, xy)):
            return
        x, y = float(xy[0]), float(xy[1])
        if any(math.hypot(x - px, y - py) < 0.25 * self.radius for px, py, _ in self.points):
            return  # already known
        self.points.append((x, y, why))

    def veto(self, scan: RayScan) -> list[str]:
        """Per ray of ``scan``: '' or why memory vetoes it."""
        out = [""] * len(scan.heading)
        if not self.points or self.radius <= 0:
            return out
        P = np.array([(x, y) for x, y, _ in self.points])
        for k in range(len(scan.heading)):
            s = scan.samples[k]
            far = np.hypot(*(s - scan.origin).T) > self.radius
            if not far.any():
                continue
            d = np.hypot(s[far, None, 0] - P[None, :, 0], s[far, None, 1] - P[None, :, 1])
            hit = np.argwhere(d < self.radius)
            if hit.size:
                x, y, why = self.points[int(hit[0, 1])]
                out[k] = f"remembered {why} at ({x:.2f}, {y:.2f})"
        return out


def coarse_route(
    terrain: Terrain,
    start,
    goal,
    resolution: float,
    slope_weight: float,
    blocked: Sequence[tuple[float, float]] = (),
    blocked_radius: float = 0.0,
) -> np.ndarray | None:
    """A coarse route from ``start`` to ``goal`` (x, y m) over the known map: Dijkstra on a grid
    of ``resolution`` m cells (8-connected), each step costing its length times (1 +
    ``slope_weight`` x the larger terrain slope of its two cells), cells within
    ``blocked_radius`` of a ``blocked`` point impassable. Returns the cell centres (N, 2) from
    start to goal, or None when no route exists."""
    xs, ys, X, Y, slopes = _route_grid(terrain, resolution)
    nx, ny = X.shape
    x0, _, y0, _ = terrain.bounds
    free = np.ones((nx, ny), bool)
    for bx, by in blocked:
        # only the cells within the radius in x and in y can be within it (hypot(dx, dy) >= |dx|)
        i = np.flatnonzero(np.abs(xs - bx) <= blocked_radius)
        j = np.flatnonzero(np.abs(ys - by) <= blocked_radius)
        if i.size and j.size:
            box = (slice(i[0], i[-1] + 1), slice(j[0], j[-1] + 1))
            free[box] &= np.hypot(X[box] - bx, Y[box] - by) > blocked_radius

    def cell(p):
        return (
            int(np.clip(round((p[0] - x0) / (xs[1] - xs[0])), 0, nx - 1)),
            int(np.clip(round((p[1] - y0) / (ys[1] - ys[0])), 0, ny - 1)),
        )

    s, g = cell(start), cell(goal)
    free[s] = free[g] = True
    # Dijkstra over flat Python lists with a border of blocked cells (cell (i, j) at
    # (i + 1) * (ny + 2) + j + 1, so the heap's ties fall as on (i, j)): the same sums in the
    # same order as over the arrays, at a fraction of numpy's cost per element read
    w = ny + 2
    ok = np.pad(free, 1).ravel().tolist()
    dist = [math.inf] * ((nx + 2) * w)
    prev = [-1] * ((nx + 2) * w)
    src, dst = (s[0] + 1) * w + s[1] + 1, (g[0] + 1) * w + g[1] + 1
    dist[src] = 0.0
    heap = [(0.0, src)]
    steps = [
        (di * w + dj, math.hypot(di * (xs[1] - xs[0]), dj * (ys[1] - ys[0])))
        for di in (-1, 0, 1)
        for dj in (-1, 0, 1)
        if di or dj
    ]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        d, c = pop(heap)
        if d > dist[c]:
            continue
        if c == dst:
            break
        here = slopes[c]
        for dn, L in steps:
            n = c + dn
            if ok[n]:
                nd = d + L * (1.0 + slope_weight * max(here, slopes[n]))
                if nd < dist[n]:
                    dist[n] = nd
                    prev[n] = c
                    push(heap, (nd, n))
    if not math.isfinite(dist[dst]):
        return None
    path = [dst]
    while path[-1] != src:
        path.append(prev[path[-1]])
    return np.array([(xs[c // w - 1], ys[c % w - 1]) for c in reversed(path)])


#: The last route grid (``_route_grid``): (terrain, resolution, grid), replaced as one.
_GRID: tuple = (None, None, None)


def _route_grid(terrain: Terrain, resolution: float):
    """``coarse_route``'s grid over ``terrain``: the cell centres' xs (nx,) and ys (ny,), X and
    Y (nx, ny), and each cell's slope (10 off the map) as a flat list of the grid with a border
    of one cell; kept for the last terrain (a planner asks again on the same map at every plan)."""
    global _GRID
    last, res, grid = _GRID
    if last is terrain and res == resolution:
        return grid
    x0, x1, y0, y1 = terrain.bounds
    nx = max(2, int(math.floor((x1 - x0) / resolution)) + 1)
    ny = max(2, int(math.floor((y1 - y0) / resolution)) + 1)
    xs = np.linspace(x0, x1, nx)
    ys = np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    _, slope = terrain.height_and_slope(X.ravel(), Y.ravel())
    slope = np.asarray(slope, float).reshape(nx, ny)
    slope = np.where(np.isfinite(slope), slope, 10.0)
    for a in (xs, ys, X, Y):
        a.setflags(write=False)
    grid = (xs, ys, X, Y, np.pad(slope, 1).ravel().tolist())
    _GRID = (terrain, resolution, grid)
    return grid


def route_point(route: np.ndarray, origin, distance: float) -> np.ndarray:
    """The point of ``route`` about ``distance`` m along it from its point nearest ``origin``."""
    o = np.asarray(origin, float)
    k = int(np.argmin(np.hypot(*(route - o).T)))
    for j in range(k, len(route)):
        if np.hypot(*(route[j] - o)) >= distance:
            return route[j]
    return route[-1]
