"""A part of the rover's elevation map as the look-ahead judges on it (``SensedPatch``): its
heights and variances on the prior map's lattice, what of it is known, unseen or a wall, and how
much of a rover's footprint ran over unknown or uncertain ground. The ``ElevationMap``
(``elevation_map``) cuts patches; the path_planner sends them with a look-ahead request.

Units: m, m^2; positions in ``map``; arrays (nx, ny) over the lattice, x along the first index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TerrainError
from ..model.jit import kernel
from ..model.terrain import Terrain

__all__ = ["SensedPatch", "fill_unknown", "lattice_terrain", "EDGE_SLOPE"]


#: Steeper than this between neighbouring nodes (56 degrees) and higher than ``edges``'s step:
#: a wall, not ground (``SensedPatch.edges``).
EDGE_SLOPE = 1.5


@kernel
def fill_unknown(heights, known, out, order):
    """``out``: ``heights`` where ``known``, elsewhere a guess: first the height of the
    nearest known node (8-connected steps; ties to the first found in a sweep from node
    (0, 0)), a breadth-first wave from every known node at once; then, on the filled nodes
    within two steps of a known one, ten Jacobi sweeps of the mean of their eight neighbours
    (a hole between seen nodes gets their mean, not one side's height; farther out the nearest
    height is carried on). With no known node at all, 0. ``order`` (nx * ny, int64) is
    scratch. Returns how many nodes were filled."""
    nx, ny = heights.shape
    done = np.zeros((nx, ny), np.bool_)
    steps = np.zeros((nx, ny), np.int64)
    head = 0
    tail = 0
    for i in range(nx):
        for j in range(ny):
            if known[i, j]:
                out[i, j] = heights[i, j]
                done[i, j] = True
                order[tail] = i * ny + j
                tail += 1
    if tail == 0:
        out[:, :] = 0.0
        return nx * ny
    filled = 0
    while head < tail:
        c = order[head]
        head += 1
        i, j = c // ny, c % ny
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                m, k = i + di, j + dj
                if m < 0 or m >= nx or k < 0 or k >= ny or done[m, k]:
                    continue
                done[m, k] = True
                out[m, k] = out[i, j]
                steps[m, k] = steps[i, j] + 1
                order[tail] = m * ny + k
                tail += 1
                filled += 1
    near = np.empty(nx * ny, np.int64)
    n_near = 0
    for c in range(tail):
        i, j = order[c] // ny, order[c] % ny
        if 0 < steps[i, j] <= 2:
            near[n_near] = order[c]
            n_near += 1
    for _ in range(10):
        for c in range(n_near):
            i, j = near[c] // ny, near[c] % ny
            s = 0.0
            n = 0
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    m, k = i + di, j + dj
                    if (di or dj) and 0 <= m < nx and 0 <= k < ny:
                        s += out[m, k]
                        n += 1
            out[i, j] = s / n
    return filled


def lattice_terrain(prior: Terrain, heights: np.ndarray, i0: int, j0: int, name: str) -> Terrain:
    """A terrain of ``heights`` (filled) on ``prior``'s lattice from node (i0, j0) of it, with
    its soil classes: located as ``Terrain.crop`` locates a part, so a point reads the same
    cell and position in it as on the whole map."""
    nx, ny = heights.shape
    x0, y0 = prior.origin
    U = prior.resolution
    part = Terrain(
        heights,
        U,
        (x0 + i0 * U, y0 + j0 * U),
        prior.soil_index[i0 : i0 + nx, j0 : j0 + ny],
        prior.soils,
        name,
        prior.scenario,
        parent_lattice=(prior.lattice[0], prior.lattice[1], prior.lattice[2] + i0, prior.lattice[3] + j0),
    )
    return part


@dataclass(frozen=True)
class SensedPatch:
    """A rectangle of the elevation map as the look-ahead takes it: nodes (i0, j0) .. (i0 + nx
    - 1, j0 + ny - 1) of the lattice whose node (0, 0) is at ``origin`` (m, map) with spacing
    ``resolution`` (m); ``heights`` (nx, ny, m, NaN where unknown) and ``variance`` (m^2, inf
    where unknown); ``uncertain_sigma`` (m) marks the uncertain nodes."""

    i0: int
    j0: int
    heights: np.ndarray
    variance: np.ndarray
    origin: tuple[float, float]
    resolution: float
    uncertain_sigma: float

    def __post_init__(self) -> None:
        h, v = np.asarray(self.heights, float), np.asarray(self.variance, float)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2 or v.shape != h.shape:
            raise TerrainError(
                f"sensed patch: heights {h.shape} and variance {v.shape} must be one grid of at least 2 x 2"
            )
        if self.i0 < 0 or self.j0 < 0:
            raise TerrainError(f"sensed patch: first node ({self.i0}, {self.j0}) must not be negative")
        if np.any(np.isinf(h)) or np.any(np.isnan(v) | (v < 0)):
            raise TerrainError("sensed patch: heights must be finite or NaN, variances >= 0 or inf")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise TerrainError(f"sensed patch: resolution {self.resolution!r} must be a positive length, m")
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "variance", v)

    @property
    def known(self) -> np.ndarray:
        return np.isfinite(self.heights)

    @property
    def uncertain(self) -> np.ndarray:
        return self.known & (self.variance > self.uncertain_sigma**2)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the patch, m."""
        nx, ny = self.heights.shape
        U = self.resolution
        x0, y0 = self.origin[0] + self.i0 * U, self.origin[1] + self.j0 * U
        return x0, x0 + (nx - 1) * U, y0, y0 + (ny - 1) * U

    def terrain(self, prior: Terrain) -> Terrain:
        """The patch as a terrain on ``prior``'s lattice (its soils), unknown nodes filled
        (``fill_unknown``). TerrainError if the patch does not lie on ``prior``."""
        nx, ny = self.heights.shape
        if (
            self.i0 + nx > prior.shape[0]
            or self.j0 + ny > prior.shape[1]
            or abs(self.resolution - prior.resolution) > 1e-12
            or np.hypot(self.origin[0] - prior.origin[0], self.origin[1] - prior.origin[1]) > 1e-9
        ):
            raise TerrainError(
                f"sensed patch of {nx} x {ny} nodes from ({self.i0}, {self.j0}) at {self.resolution:g} m "
                f"does not lie on the {prior.shape[0]} x {prior.shape[1]} map '{prior.name}' "
                f"at {prior.resolution:g} m"
            )
        filled = np.empty_like(self.heights)
        fill_unknown(self.heights, self.known, filled, np.empty(nx * ny, np.int64))
        return lattice_terrain(prior, filled, self.i0, self.j0, f"{prior.name} (sensed)")

    def _grown(self, mask: np.ndarray, radius: float, outside: bool) -> np.ndarray:
        """``mask`` grown by ``radius`` (m): a node is set if one within that distance is (the
        nodes beyond the patch taken as ``outside``)."""
        k = int(math.ceil(radius / self.resolution - 1e-9))
        if k <= 0:
            return mask.copy()
        nx, ny = mask.shape
        pad = np.full((nx + 2 * k, ny + 2 * k), outside)
        pad[k : k + nx, k : k + ny] = mask
        out = mask.copy()
        r2 = (radius / self.resolution) ** 2 + 1e-9
        for di in range(-k, k + 1):
            for dj in range(-k, k + 1):
                if (di or dj) and di * di + dj * dj <= r2:
                    out |= pad[k + di : k + di + nx, k + dj : k + dj + ny]
        return out

    def edges(self, step: float, slope: float = EDGE_SLOPE) -> np.ndarray:
        """Known nodes next to a known neighbour (of eight, at distance d) higher or lower by
        more than ``step`` (m) and ``slope`` times d, and those neighbours: a wall or an edge
        the map cannot place better than a node or two (a range error moves its points across
        it, and the map smears it over the nodes between)."""
        h = np.where(self.known, self.heights, np.nan)
        nx, ny = h.shape
        out = np.zeros((nx, ny), bool)
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a = h[max(0, -di) : nx - max(0, di), max(0, -dj) : ny - max(0, dj)]
            b = h[max(0, di) : nx - max(0, -di), max(0, dj) : ny - max(0, -dj)]
            d = self.resolution * math.hypot(di, dj)
            jump = np.abs(a - b) > max(step, slope * d)  # NaN compares false: both known
            out[max(0, -di) : nx - max(0, di), max(0, -dj) : ny - max(0, dj)] |= jump
            out[max(0, di) : nx - max(0, -di), max(0, dj) : ny - max(0, -dj)] |= jump
        return out

    def unseen(self, hole: float, radius: float, edge_step: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The unknown nodes that matter to a rover of footprint half-width ``radius`` (m):
        unknown regions narrower than ``hole`` (m; a gap between points that a wheel bridges)
        taken out (a morphological opening), with ``edge_step`` > 0 the ``edges`` of that step
        and the nodes next to them added, what is left grown by ``radius``; and the uncertain
        nodes grown by ``radius``."""
        key = (round(hole, 9), round(radius, 9), round(edge_step, 9))
        cache = self.__dict__.setdefault("_cache", {})
        if key not in cache:
            unknown = ~self.known
            if hole > 0:  # opening: shrink (beyond the patch is unknown), then grow back
                core = ~self._grown(~unknown, hole, False)
                unknown = self._grown(core, hole, False) & unknown
            if edge_step > 0:
                unknown = unknown | self._grown(self.edges(edge_step), 2.0 * self.resolution, False)
            cache[key] = (self._grown(unknown, radius, True), self._grown(self.uncertain, radius, False))
        return cache[key]

    def exposure(
        self,
        path,
        start,
        half_width: float,
        front: float,
        exempt: float,
        hole: float = 0.0,
        edge_step: float = 0.0,
    ):
        """How much of a run's track lay over what the camera had not seen, or had seen poorly.

        ``path`` (T, 2): the centre of gravity's track (m); the rover covers a band
        ``half_width`` (m) either side of it and reaches ``front`` (m) ahead of its last point
        (along its last heading); within ``exempt`` (m) of ``start`` (x, y) is where it stands
        (its own wheels are on that ground), not counted; unknown regions narrower than ``hole``
        (m) are bridged and the ground within a node of an edge over ``edge_step`` (m; 0: none)
        counts as unseen (``unseen``). Returns (unknown fraction,
        uncertain fraction) of the band's length (0..1, off the patch counts as unknown) and
        the first unknown place (x, y) or None."""
        P = np.asarray(path, float).reshape(-1, 2)
        if len(P) == 0:
            return 0.0, 0.0, None
        U = self.resolution
        if len(P) >= 2:
            d = P[-1] - P[-2]
            k = len(P) - 2
            while k > 0 and np.hypot(*d) < 1e-6:
                k -= 1
                d = P[-1] - P[k]
            n = np.hypot(*d)
            if n > 1e-6 and front > 0:
                P = np.vstack([P, P[-1] + front * d / n])
        seg = np.diff(P, axis=0)
        length = np.hypot(seg[:, 0], seg[:, 1])
        total = float(length.sum())
        if total <= 0.0:
            return 0.0, 0.0, None
        # every half node along the band's centre line (by arc length), each for its share
        cum = np.concatenate([[0.0], np.cumsum(length)])
        n = max(1, int(math.ceil(total / (0.5 * U))))
        at = (np.arange(n) + 0.5) * (total / n)
        S = np.column_stack([np.interp(at, cum, P[:, 0]), np.interp(at, cum, P[:, 1])])
        w = np.full(n, total / n)
        unknown, uncertain = self.unseen(hole, half_width, edge_step)
        nx, ny = unknown.shape
        i = np.rint((S[:, 0] - self.origin[0]) / U).astype(int) - self.i0
        j = np.rint((S[:, 1] - self.origin[1]) / U).astype(int) - self.j0
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        ic, jc = np.clip(i, 0, nx - 1), np.clip(j, 0, ny - 1)
        unk = ~inside | unknown[ic, jc]
        unc = inside & uncertain[ic, jc]
        counted = np.hypot(S[:, 0] - start[0], S[:, 1] - start[1]) > exempt
        unk &= counted
        unc &= counted
        first = None
        if unk.any():
            k = int(np.argmax(unk))
            first = (float(S[k, 0]), float(S[k, 1]))
        return float(w[unk].sum() / total), float(w[unc].sum() / total), first
