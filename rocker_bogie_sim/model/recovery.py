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
    x0, x1, y0, y1 = terrain.bounds
    nx = max(2, int(math.floor((x1 - x0) / resolution)) + 1)
    ny = max(2, int(math.floor((y1 - y0) / resolution)) + 1)
    xs = np.linspace(x0, x1, nx)
    ys = np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    _, slope = terrain.height_and_slope(X.ravel(), Y.ravel())
    slope = np.asarray(slope, float).reshape(nx, ny)
    slope = np.where(np.isfinite(slope), slope, 10.0)
    free = np.ones((nx, ny), bool)
    for bx, by in blocked:
        free &= np.hypot(X - bx, Y - by) > blocked_radius

    def cell(p):
        return (
            int(np.clip(round((p[0] - x0) / (xs[1] - xs[0])), 0, nx - 1)),
            int(np.clip(round((p[1] - y0) / (ys[1] - ys[0])), 0, ny - 1)),
        )

    s, g = cell(start), cell(goal)
    free[s] = free[g] = True
    dist = np.full((nx, ny), np.inf)
    prev = -np.ones((nx, ny, 2), int)
    dist[s] = 0.0
    heap = [(0.0, s)]
    steps = [
        (di, dj, math.hypot(di * (xs[1] - xs[0]), dj * (ys[1] - ys[0])))
        for di in (-1, 0, 1)
        for dj in (-1, 0, 1)
    ]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        if (i, j) == g:
            break
        for di, dj, L in steps:
            a, b = i + di, j + dj
            if (di or dj) and 0 <= a < nx and 0 <= b < ny and free[a, b]:
                nd = d + L * (1.0 + slope_weight * max(slope[i, j], slope[a, b]))
                if nd < dist[a, b]:
                    dist[a, b] = nd
                    prev[a, b] = (i, j)
                    heapq.heappush(heap, (nd, (a, b)))
    if not math.isfinite(dist[g]):
        return None
    path = [g]
    while path[-1] != s:
        path.append(tuple(prev[path[-1]]))
    return np.array([(xs[i], ys[j]) for i, j in reversed(path)])


def route_point(route: np.ndarray, origin, distance: float) -> np.ndarray:
    """The point of ``route`` about ``distance`` m along it from its point nearest ``origin``."""
    o = np.asarray(origin, float)
    k = int(np.argmin(np.hypot(*(route - o).T)))
    for j in range(k, len(route)):
        if np.hypot(*(route[j] - o)) >= distance:
            return route[j]
    return route[-1]
