"""Terrain maps: a regular height grid with a soil class per node (thesis Sec. 2.1, 5.1).

REP-103 world frame: node (i, j) sits at x = x0 + i U, y = y0 + j U and has height
``heights[i, j]`` (z up, m). The thesis's global X is our x and its Z (lateral, wheel four at
Z_1 - W) our y; its Y (up) is our z.

Queries take arrays of points and broadcast; a point off the map gets NaN (height, slope) or
soil -1, so batched callers can flag it per element; ``require_on_map`` raises instead.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, TerrainError
from ..resources import preset_file, presets
from .features import (
    COMMON_FIELDS,
    FEATURE_TYPES,
    MESHES,
    THESIS_MESH,
    feature_extent,
    feature_height,
    floored,
)
from .params import read_yaml
from .soils import ROCK, SAND, SAND_BEKKER, SoilSpec
from .surface import TerrainArrays, gradients_into, heights_and_nz_into, heights_into, soil_indices_into

__all__ = [
    "Terrain",
    "random_terrain",
    "specified_terrain",
    "terrain_from_array",
    "height_map_from_file",
    "load_terrain",
    "terrain_presets",
    "MAX_RANDOM_L_OVER_U",
]

#: Eq. 2.1's guard: the thesis refuses L/U above 300.
MAX_RANDOM_L_OVER_U = 300.0
#: Largest grid accepted from any source (nodes), to fail clearly instead of exhausting memory.
MAX_NODES = 16_000_000


def _finite(
    name: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    where: str = "terrain",
) -> float:
    if isinstance(value, bool):
        raise TerrainError(f"{where}: '{name}' = {value!r} must be a number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TerrainError(f"{where}: '{name}' = {value!r} must be a number") from None
    bad = not math.isfinite(v)
    if lo is not None:
        bad |= (v <= lo) if lo_open else (v < lo)
    if hi is not None:
        bad |= v > hi
    if bad:
        rng = (
            f"{'(' if lo_open else '['}{'-inf' if lo is None else f'{lo:g}'}, "
            f"{'inf' if hi is None else f'{hi:g}'}]"
        )
        raise TerrainError(f"{where}: '{name}' = {value!r} must be finite and in {rng}")
    return v


def _minmod_slope(h: np.ndarray, spacing: float, axis: int) -> np.ndarray:
    """Node slopes of the grid ``h`` along ``axis`` (dz/dx, per m): the minmod of the forward
    and backward differences (the smaller in magnitude when both have the same sign, else 0),
    the one available at the grid's edge."""
    d = np.diff(h, axis=axis) / spacing
    n = h.shape[axis]
    take = lambda a, sl: np.take(a, sl, axis=axis)  # noqa: E731
    fwd = np.concatenate([d, take(d, [n - 2])], axis=axis)  # at node i: h[i+1] - h[i]
    bwd = np.concatenate([take(d, [0]), d], axis=axis)  # at node i: h[i] - h[i-1]
    return np.where(fwd * bwd > 0.0, np.sign(fwd) * np.minimum(np.abs(fwd), np.abs(bwd)), 0.0)


@dataclass(frozen=True, eq=False)
class Terrain:
    """A height grid (m) with soil classes, and the thesis's triangle-plane interpolation.

    heights: (nx, ny) node heights; resolution: node spacing U (m), same along x and y;
    origin: (x0, y0) of node (0, 0); soil_index: (nx, ny) int index into ``soils``.
    ``scenario`` carries optional hints from the terrain file (start pose, goal).
    A part of a larger map (``crop``) also has ``parent_lattice``, that map's origin (m) and the
    index there of this one's node (0, 0), and ``parent_node_nz``, that map's node n_z over
    this part; the derived tables (``arrays``) are built once, on first use.
    """

    heights: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    soil_index: np.ndarray | None = None
    soils: tuple[SoilSpec, ...] = (ROCK, SAND)
    name: str = "terrain"
    scenario: Mapping[str, Any] = field(default_factory=dict)
    parent_lattice: tuple[float, float, int, int] | None = field(default=None, repr=False)
    parent_node_nz: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        h = np.asarray(self.heights, dtype=float)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise TerrainError(
                f"terrain '{self.name}': heights must be a 2-D grid of at least 2 x 2 nodes, "
                f"got shape {h.shape}"
            )
        if h.size > MAX_NODES:
            raise TerrainError(f"terrain '{self.name}': {h.size} nodes exceed the limit of {MAX_NODES}")
        bad = np.argwhere(~np.isfinite(h))
        if bad.size:
            i, j = bad[0]
            raise TerrainError(
                f"terrain '{self.name}': height at node ({i}, {j}) is {h[i, j]!r}; "
                "every height must be finite"
            )
        _finite("resolution", self.resolution, 0.0, 100.0, lo_open=True, where=f"terrain '{self.name}'")
        ox, oy = (
            _finite(n, v, where=f"terrain '{self.name}'")
            for n, v in zip(("origin x", "origin y"), self.origin)
        )
        soil = np.zeros(h.shape, np.int8) if self.soil_index is None else np.asarray(self.soil_index)
        if soil.shape != h.shape:
            raise TerrainError(
                f"terrain '{self.name}': soil grid shape {soil.shape} differs from heights {h.shape}"
            )
        if soil.size and (soil.min() < 0 or soil.max() >= len(self.soils)):
            raise TerrainError(f"terrain '{self.name}': soil indices must be in [0, {len(self.soils) - 1}]")
        h.setflags(write=False)
        soil = soil.astype(np.int8)
        soil.setflags(write=False)
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "soil_index", soil)
        object.__setattr__(self, "origin", (ox, oy))
        object.__setattr__(self, "resolution", float(self.resolution))

    # -- extent -----------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the map, m."""
        nx, ny = self.shape
        x0, y0 = self.origin
        return x0, x0 + (nx - 1) * self.resolution, y0, y0 + (ny - 1) * self.resolution

    def contains(self, x, y) -> np.ndarray:
        """True where (x, y) lies on the map (edges included)."""
        x0, x1, y0, y1 = self.bounds
        x, y = np.asarray(x, float), np.asarray(y, float)
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)

    def require_on_map(self, x, y, what: str = "point") -> None:
        """Raise TerrainError naming the first (x, y) off the map."""
        inside = self.contains(x, y)
        if not np.all(inside):
            xb, yb = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
            k = np.argwhere(~np.broadcast_to(inside, xb.shape))[0]
            x0, x1, y0, y1 = self.bounds
            raise TerrainError(
                f"{what} ({xb[tuple(k)]:.3f}, {yb[tuple(k)]:.3f}) m is off the map "
                f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]"
            )

    # -- triangle-plane interpolation, Eq. 2.2-2.4 ------------------------------------
    @cached_property
    def _plane_table(self) -> np.ndarray:
        """Per triangle (cell-major, lower then upper): z at the cell origin, dz per unit u and
        per unit v, then n_z at the cell origin and its change per unit u and v, so that a
        lookup is one gather.

        Each cell (i, j) is split along its (i, j)-(i+1, j+1) diagonal; u, v are the position
        in the cell in units of U. Lower triangle (u >= v): z = z00 + u (z10 - z00) +
        v (z11 - z10); upper: z = z00 + u (z11 - z01) + v (z01 - z00). Each is the plane
        through its three nodes (Eq. 2.2-2.4 written in barycentric form): exact on any plane
        and continuous across edges. n_z is interpolated the same way from the nodes' n_z,
        which come from the node's slope along x and y limited by minmod (the smaller of the
        two one-sided differences when they agree in sign, zero when they do not; one-sided
        at the map's edge): on any plane it is the plane's own n_z, and it is continuous
        across triangle edges, where the triangles' own n_z jump. The limiter keeps a cliff
        out of the nodes at its top and bottom: a central difference there gave the flat
        ground next to a crevasse's edge an n_z of about U / (2 depth), which scaled the
        tire's compression on the edge down the deeper the crevasse (a 1 m deep slot held a
        wheel less than a 0.5 m one). On the cliff face itself n_z is then near one and the
        rim's depth comes from the radial cap (``contact._radial_depth``). Built on first use.
        """
        h = self.heights
        node_nz = self._node_nz
        nx, ny = h.shape
        out = np.empty((nx - 1, ny - 1, 2, 6))  # cell, lower/upper, (z, dz/du, dz/dv, n_z, ...)
        for c, f in ((0, h), (3, node_nz)):
            f00, f10, f01, f11 = f[:-1, :-1], f[1:, :-1], f[:-1, 1:], f[1:, 1:]
            out[:, :, 0, c], out[:, :, 1, c] = f00, f00
            np.subtract(f10, f00, out=out[:, :, 0, c + 1])
            np.subtract(f11, f10, out=out[:, :, 0, c + 2])
            np.subtract(f11, f01, out=out[:, :, 1, c + 1])
            np.subtract(f01, f00, out=out[:, :, 1, c + 2])
        return out.reshape(-1, 6)

    @cached_property
    def _node_nz(self) -> np.ndarray:
        """n_z at every node (``_plane_table``); a crop has its map's, edge nodes too."""
        if self.parent_node_nz is not None:
            return self.parent_node_nz
        gx, gy = (_minmod_slope(self.heights, self.resolution, ax) for ax in (0, 1))
        return 1.0 / np.sqrt(1.0 + gx * gx + gy * gy)

    @property
    def lattice(self) -> tuple[float, float, int, int]:
        """(x0, y0, i0, j0): the origin (m) of the map this one was cropped from (``crop``; its
        own if it was not) and the index there of this one's node (0, 0)."""
        if self.parent_lattice is not None:
            return self.parent_lattice
        return (self.origin[0], self.origin[1], 0, 0)

    @cached_property
    def arrays(self) -> "TerrainArrays":
        """The terrain as the compiled kernels take it (built once)."""
        nx, ny = self.shape
        x0, y0, i0, j0 = self.lattice
        grid = np.array([x0, y0, 1.0 / self.resolution, nx, ny, self.resolution, i0, j0])
        soils = np.array(
            [[s.mu, *(s.bekker if s.bekker is not None else (np.nan, 0.0, 0.0))] for s in self.soils]
        )
        # Read-only whatever the source: numba types a read-only array apart from a writeable
        # one, and a terrain of the other kind (one built from a message) would compile every
        # kernel again at its first use.
        soil = np.array(self.soil_index, np.int8, order="C")
        soil.setflags(write=False)
        return TerrainArrays(np.ascontiguousarray(self._plane_table), grid, soil, soils)

    def _batched(self, fn, x, y, n_out: int):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        xs, ys = np.ascontiguousarray(x).reshape(-1), np.ascontiguousarray(y).reshape(-1)
        out = np.empty((n_out, xs.size))
        fn(self.arrays, xs, ys, out)
        return tuple(o.reshape(x.shape) for o in out)

    def height(self, x, y) -> np.ndarray:
        """Terrain height z (m) at (x, y), NaN off the map: the plane of the triangle under
        the point (Eq. 2.2-2.4, see ``_plane_table``); the kernel is ``height_at``."""
        return self._batched(heights_into, x, y, 1)[0]

    def height_and_slope(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Height z (m) and the z component n_z of the upward unit normal at (x, y), in one
        pass; NaN off the map (kernel ``height_and_nz``)."""
        return self._batched(heights_and_nz_into, x, y, 2)

    def gradient(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(dz/dx, dz/dy) of the triangle under (x, y) (dimensionless), NaN off the map.

        This is the plane of Eq. 2.3; Eq. 2.7's q_x and q_z are atan of these two slopes.
        """
        return self._batched(gradients_into, x, y, 2)

    def normal(self, x, y) -> np.ndarray:
        """Upward unit surface normal (..., 3) at (x, y): (-dz/dx, -dz/dy, 1) normalised."""
        gx, gy = self.gradient(x, y)
        n = np.stack([-gx, -gy, np.ones_like(gx)], -1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def slope_along(self, x, y, heading) -> np.ndarray:
        """Slope angle (rad) met when travelling along ``heading`` (rad, CCW from +x).

        Eq. 2.7-2.8 generalised: the thesis interpolates q_x and q_z linearly in the heading;
        the exact directional slope of the plane is atan(dz/dx cos(heading) + dz/dy sin(heading)),
        which equals the thesis's value along the axes and is exact in between. Positive going
        uphill, as the thesis's contact angle (Fig. 2.3).
        """
        gx, gy = self.gradient(x, y)
        hd = np.asarray(heading, float)
        return np.arctan(gx * np.cos(hd) + gy * np.sin(hd))

    def soil_at(self, x, y) -> np.ndarray:
        """Soil index of the nearest node (Sec. 2.1), -1 off the map (kernel ``soil_index_at``)."""
        return self._batched(soil_indices_into, x, y, 1)[0].astype(np.int8)

    def friction_at(self, x, y) -> np.ndarray:
        """Coulomb friction coefficient mu of the soil under (x, y), NaN off the map."""
        mus = np.array([s.mu for s in self.soils] + [np.nan])
        return mus[self.soil_at(x, y)]

    def crop(self, x_min: float, x_max: float, y_min: float, y_max: float) -> "Terrain":
        """The part of the map within [x_min, x_max] x [y_min, y_max] m (widened to whole
        cells, clipped to the map): what a rover sees within its horizon. The same nodes and
        node normals, located on the map's own lattice (``lattice``), so that everything inside
        the window reads bit for bit as on the whole map and a run in the window is the run on
        the map until it leaves the window. (With a shifted origin a point's position in its
        cell differs in the last bit, and a marginal run parts from the map's over it.)"""
        x0, y0 = self.origin
        nx, ny = self.shape
        U = self.resolution
        i0 = int(np.clip(np.floor((x_min - x0) / U + 1e-9), 0, nx - 2))
        i1 = int(np.clip(np.ceil((x_max - x0) / U - 1e-9), i0 + 1, nx - 1))
        j0 = int(np.clip(np.floor((y_min - y0) / U + 1e-9), 0, ny - 2))
        j1 = int(np.clip(np.ceil((y_max - y0) / U - 1e-9), j0 + 1, ny - 1))
        part = Terrain(
            self.heights[i0 : i1 + 1, j0 : j1 + 1],
            U,
            (x0 + i0 * U, y0 + j0 * U),
            self.soil_index[i0 : i1 + 1, j0 : j1 + 1],
            self.soils,
            self.name,
            self.scenario,
            parent_lattice=(self.lattice[0], self.lattice[1], self.lattice[2] + i0, self.lattice[3] + j0),
            parent_node_nz=self._node_nz[i0 : i1 + 1, j0 : j1 + 1],
        )
        return part

    def soil_name(self, index: int) -> str:
        return "off_map" if index < 0 else self.soils[int(index)].name

    def node_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Node coordinates X, Y (nx, ny), m."""
        nx, ny = self.shape
        xs = self.origin[0] + self.resolution * np.arange(nx)
        ys = self.origin[1] + self.resolution * np.arange(ny)
        return np.meshgrid(xs, ys, indexing="ij")

    def rock_fraction(self) -> float:
        rock = [k for k, s in enumerate(self.soils) if not s.deformable]
        return float(np.isin(self.soil_index, rock).mean())


# -- random terrain, Eq. 2.1 -----------------------------------------------------------------


def random_terrain(
    L: float,
    U: float,
    P_max: float,
    seed: int,
    *,
    rock_fraction: float = 1.0 / 3.0,
    border_height: float = 1.0,
    flat_corner: float = 3.0,
    soils: tuple[SoilSpec, SoilSpec] = (ROCK, SAND),
    name: str = "random",
) -> Terrain:
    """Random terrain exactly as Eq. 2.1, seeded.

    P_ij = | P_max R + (P_{i-1,j} + P_{i,j-1} + P_{i-1,j-1}) / 3 |, R uniform in [-1, 1];
    the border rows i = 0 and j = 0 and every node in the ``flat_corner`` x ``flat_corner`` m
    square at the origin stay at ``border_height`` (1.0 m). A ``rock_fraction`` of the nodes
    (one third) are rock, chosen at random, the rest sand. L/U above 300 is refused, as the
    thesis does. The same (L, U, P_max, seed) always gives the same terrain.
    """
    L = _finite("L", L, 0.0, 1.0e4, lo_open=True, where="random terrain")
    U = _finite("U", U, 0.0, L, lo_open=True, where="random terrain")
    P_max = _finite("P_max", P_max, 0.0, 100.0, where="random terrain")
    rock_fraction = _finite("rock_fraction", rock_fraction, 0.0, 1.0, where="random terrain")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TerrainError(f"random terrain: 'seed' = {seed!r} must be an integer")
    if L / U > MAX_RANDOM_L_OVER_U:
        raise TerrainError(
            f"random terrain: L/U = {L:g}/{U:g} = {L / U:g} exceeds {MAX_RANDOM_L_OVER_U:g}; "
            "choose a smaller plot L or a larger mesh U (thesis Sec. 2.1)"
        )
    n = int(round(L / U)) + 1
    rng = np.random.default_rng(int(seed))
    R = rng.uniform(-1.0, 1.0, size=(n, n))
    P = np.empty((n, n))
    coord = U * np.arange(n)
    fixed = (coord[:, None] <= flat_corner + 1e-9) & (coord[None, :] <= flat_corner + 1e-9)
    fixed[0, :] = True
    fixed[:, 0] = True
    P[fixed] = border_height
    # Eq. 2.1 is a recurrence: node (i, j) needs (i-1, j), (i, j-1), (i-1, j-1). Sweep the
    # anti-diagonals i + j = k, each of which depends only on earlier ones.
    for k in range(2, 2 * n - 1):
        i = np.arange(max(1, k - n + 1), min(n - 1, k - 1) + 1)
        j = k - i
        free = ~fixed[i, j]
        i, j = i[free], j[free]
        if i.size:
            P[i, j] = np.abs(P_max * R[i, j] + (P[i - 1, j] + P[i, j - 1] + P[i - 1, j - 1]) / 3.0)
    soil = np.ones((n, n), np.int8)  # sand
    n_rock = int(round(rock_fraction * n * n))
    soil.reshape(-1)[rng.permutation(n * n)[:n_rock]] = 0
    return Terrain(P, U, (0.0, 0.0), soil, tuple(soils), name)


# -- specified terrains: features across the path ---------------------------------------------


def _check_feature(k: int, raw: Any, where: str) -> tuple[str, dict[str, Any]]:
    if not isinstance(raw, Mapping):
        raise TerrainError(f"{where}: features[{k}] must be a mapping, got {raw!r}")
    kind = raw.get("type")
    if kind not in FEATURE_TYPES:
        raise TerrainError(f"{where}: features[{k}].type = {kind!r}; allowed: {', '.join(FEATURE_TYPES)}")
    required, optional = FEATURE_TYPES[kind]
    allowed = set(required) | set(optional) | set(COMMON_FIELDS) | {"type"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise TerrainError(
            f"{where}: features[{k}] ({kind}) has unknown field '{unknown[0]}'; "
            f"allowed: {', '.join(sorted(allowed - {'type'}))}"
        )
    f: dict[str, Any] = {**COMMON_FIELDS, **optional}
    for name in required:
        if name not in raw:
            raise TerrainError(f"{where}: features[{k}] ({kind}) needs '{name}'")
    for name, value in raw.items():
        if name in ("type", "soil"):
            f[name] = value
            continue
        if value is None and name in ("length", "y_min", "y_max"):
            f[name] = None
            continue
        lo = (
            0.0
            if name in ("base", "up_base", "down_base", "wall_base", "width", "length", "depth", "radius")
            else None
        )
        if name in ("slope_x_deg", "slope_y_deg"):
            f[name] = _finite(f"features[{k}].{name}", value, -80.0, 80.0, where=where)
        else:
            f[name] = _finite(
                f"features[{k}].{name}", value, lo, None, lo_open=name in ("width", "radius"), where=where
            )
    if kind == "crevasse" and 2 * f["wall_base"] > f["width"]:
        raise TerrainError(
            f"{where}: features[{k}].wall_base = {f['wall_base']:g} "
            f"must be at most width/2 = {f['width'] / 2:g}"
        )
    return kind, f


def specified_terrain(
    spec: Mapping[str, Any], *, name: str = "specified", soils: tuple[SoilSpec, ...] = (ROCK, SAND)
) -> Terrain:
    """A terrain built from a readable list of features across the path (thesis Sec. 5.1).

    ``spec`` keys: ``size`` [x, y] m (default 5 x 5, the thesis's plot), ``resolution`` m
    (default 0.01, so steps and crevasse walls are 1 cm wide), ``base_height`` m, ``soil``
    (rock | sand, the whole plot as in the thesis), ``features``: a list of mappings, each with
    a ``type`` from FEATURE_TYPES, its position ``x`` (m, start of the feature along x),
    lengths, ``height`` or ``depth`` (m), optional lateral extent ``y_min``/``y_max`` (m) so a
    feature can lie under one side only, and optional ``soil`` for the feature's own nodes.
    Features add up.

    ``mesh: thesis`` builds the terrain as the thesis's program did (Sec. 5.1): a 0.1 m mesh
    with every length of the features (positions, bases, lengths, widths) rounded down to the
    decimetre; heights and depths are kept. A step or a crevasse wall then spans one mesh cell
    (it slopes over 0.1 m instead of standing vertical), and a crevasse of width w has its
    nodes x <= X < x + w at depth: w wide at half depth, w + 0.1 m at the top. The default,
    ``mesh: fine``, keeps ``resolution`` and the lengths as given.
    """
    where = f"terrain '{name}'"
    _check_keys(
        spec, {"size", "resolution", "base_height", "soil", "features", "origin", "mesh"}, "specified", where
    )
    spec = _meshed(spec, where)
    res, nx, ny, ox, oy = _plot_grid(spec, where)
    base = _finite("base_height", spec.get("base_height", 0.0), where=where)
    codes = {s.name: k for k, s in enumerate(soils)}

    def soil_code(value: Any, field_name: str) -> int:
        if value not in codes:
            raise TerrainError(f"{where}: '{field_name}' = {value!r}; allowed soils: {', '.join(codes)}")
        return codes[value]

    ground = soil_code(spec.get("soil", "rock"), "soil")
    X = ox + res * np.arange(nx)[:, None] + np.zeros((1, ny))
    Y = oy + res * np.arange(ny)[None, :] + np.zeros((nx, 1))
    H = np.full((nx, ny), base)
    soil = np.full((nx, ny), ground, np.int8)
    features = spec.get("features", []) or []
    if not isinstance(features, Sequence) or isinstance(features, (str, bytes)):
        raise TerrainError(f"{where}: 'features' must be a list")
    for k, raw in enumerate(features):
        kind, f = _check_feature(k, raw, where)
        mask = np.ones((nx, ny), bool)
        if f["y_min"] is not None:
            mask &= Y >= f["y_min"] - 1e-9
        if f["y_max"] is not None:
            mask &= Y <= f["y_max"] + 1e-9
        dh = feature_height(kind, f, X, Y)
        H += np.where(mask, dh, 0.0)
        if f["soil"] is not None:
            soil[mask & (np.abs(dh) > 0)] = soil_code(f["soil"], f"features[{k}].soil")
    return Terrain(H, res, (ox, oy), soil, tuple(soils), name)


def _meshed(spec: Mapping[str, Any], where: str) -> Mapping[str, Any]:
    """``spec`` on its mesh: with ``mesh: thesis`` the 0.1 m mesh and every feature's lengths
    rounded down to the decimetre (Sec. 5.1); as given with ``mesh: fine``."""
    mesh = spec.get("mesh", "fine")
    if mesh not in MESHES:
        raise TerrainError(f"{where}: 'mesh' = {mesh!r}; allowed: {', '.join(MESHES)}")
    if mesh != "thesis":
        return spec
    if "resolution" in spec and abs(float(spec["resolution"]) - THESIS_MESH) > 1e-12:
        raise TerrainError(
            f"{where}: 'mesh: thesis' is a {THESIS_MESH:g} m mesh; "
            f"'resolution' = {spec['resolution']!r} contradicts it (leave it out)"
        )
    return {
        **spec,
        "resolution": THESIS_MESH,
        "features": [floored(k, f, where) for k, f in enumerate(spec.get("features", []) or [])],
    }


def _plot_grid(spec: Mapping[str, Any], where: str) -> tuple[float, int, int, float, float]:
    """(resolution m, nodes along x and y, origin x and y m) of a specified terrain's plot."""
    size = spec.get("size", [5.0, 5.0])
    if not (isinstance(size, Sequence) and len(size) == 2):
        raise TerrainError(f"{where}: 'size' = {size!r} must be [length_x, width_y] in m")
    sx = _finite("size[0]", size[0], 0.0, 1.0e4, lo_open=True, where=where)
    sy = _finite("size[1]", size[1], 0.0, 1.0e4, lo_open=True, where=where)
    res = _finite("resolution", spec.get("resolution", 0.01), 0.0, min(sx, sy), lo_open=True, where=where)
    nx, ny = int(round(sx / res)) + 1, int(round(sy / res)) + 1
    if nx * ny > MAX_NODES:
        raise TerrainError(
            f"{where}: {nx} x {ny} nodes exceed the limit of {MAX_NODES}; use a coarser resolution"
        )
    origin = spec.get("origin", [0.0, 0.0])
    ox, oy = (_finite(f"origin[{k}]", v, where=where) for k, v in enumerate(origin))
    return res, nx, ny, ox, oy


# -- height maps from files ---------------------------------------------------------------------


def terrain_from_array(
    heights: np.ndarray,
    resolution: float,
    *,
    origin=(0.0, 0.0),
    soil: str = "rock",
    soils: tuple[SoilSpec, ...] = (ROCK, SAND),
    name: str = "array",
) -> Terrain:
    """A terrain from a (nx, ny) height array (m): heights[i, j] at (x0 + i U, y0 + j U)."""
    codes = {s.name: k for k, s in enumerate(soils)}
    if soil not in codes:
        raise TerrainError(f"terrain '{name}': soil = {soil!r}; allowed: {', '.join(codes)}")
    h = np.asarray(heights, float)
    return Terrain(h, resolution, tuple(origin), np.full(h.shape, codes[soil], np.int8), tuple(soils), name)


def height_map_from_file(
    path: str | Path,
    resolution: float,
    *,
    origin=(0.0, 0.0),
    soil: str = "rock",
    height_scale: float = 1.0,
    height_offset: float = 0.0,
    soils: tuple[SoilSpec, ...] = (ROCK, SAND),
) -> Terrain:
    """Import a height map: .npy or .csv (metres), or a grayscale PNG (8 or 16 bit).

    .npy/.csv: ``array[i, j]`` is the height (m, times ``height_scale`` plus ``height_offset``)
    at (x0 + i U, y0 + j U): rows along x, columns along y. PNG, as Gazebo's heightmaps: column
    along x, the top row at the largest y, pixel value v of maximum V gives
    height_offset + height_scale * v / V (so ``height_scale`` is the full height range, m).
    """
    path = Path(path)
    name = path.stem
    if not path.is_file():
        raise TerrainError(f"height map {path}: no such file")
    ext = path.suffix.lower()
    try:
        if ext == ".npy":
            arr = np.load(path, allow_pickle=False)
        elif ext == ".csv":
            arr = np.loadtxt(path, delimiter=",", ndmin=2)
        elif ext == ".png":
            from PIL import Image  # only needed for PNG height maps

            with Image.open(path) as img:
                if img.mode in ("I;16", "I;16B", "I;16L", "I"):
                    pix = np.asarray(img, dtype=np.float64)
                    vmax = 65535.0
                elif img.mode in ("L", "LA", "RGB", "RGBA", "P"):
                    pix = np.asarray(img.convert("L"), dtype=np.float64)
                    vmax = 255.0
                else:
                    raise TerrainError(
                        f"height map {path}: PNG mode {img.mode!r} is not a grayscale height map"
                    )
            arr = (pix[::-1, :] / vmax).T  # rows top->bottom become y high->low; columns are x
        else:
            raise TerrainError(f"height map {path}: unknown format '{ext}'; allowed: .npy, .csv, .png")
    except TerrainError:
        raise
    except Exception as exc:  # numpy/PIL parse errors: name the file
        raise TerrainError(f"height map {path}: cannot read: {exc}") from None
    arr = np.asarray(arr, dtype=float)
    if arr.ndim != 2:
        raise TerrainError(f"height map {path}: expected a 2-D array, got shape {arr.shape}")
    scale = _finite("height_scale", height_scale, where=f"height map {path}")
    offset = _finite("height_offset", height_offset, where=f"height map {path}")
    return terrain_from_array(
        arr * scale + offset, resolution, origin=origin, soil=soil, soils=soils, name=name
    )


# -- loading by preset name or file ----------------------------------------------------------


def terrain_presets() -> dict[str, Path]:
    """Preset name -> file, from ``config/terrains``."""
    return presets("terrains")


def _soils_from(raw: Any, where: str) -> tuple[SoilSpec, SoilSpec]:
    out = {"rock": ROCK, "sand": SAND}
    if raw is None:
        return out["rock"], out["sand"]
    if not isinstance(raw, Mapping):
        raise TerrainError(f"{where}: 'soils' must map rock/sand to their parameters")
    for key, val in raw.items():
        if key not in out:
            raise TerrainError(f"{where}: soils.{key}: unknown soil; allowed: rock, sand")
        if not isinstance(val, Mapping) or not set(val) <= {"mu", "bekker"}:
            raise TerrainError(f"{where}: soils.{key} takes 'mu' and 'bekker' {{n, k_c, k_phi}}")
        mu = _finite(f"soils.{key}.mu", val.get("mu", out[key].mu), where=where)
        bek = out[key].bekker
        if "bekker" in val:
            b = val["bekker"]
            if b is None:
                bek = None
            elif isinstance(b, Mapping) and set(b) <= {"n", "k_c", "k_phi"}:
                base = bek or SAND_BEKKER
                bek = tuple(
                    _finite(f"soils.{key}.bekker.{n}", b.get(n, d), where=where)
                    for n, d in zip(("n", "k_c", "k_phi"), base)
                )  # type: ignore[assignment]
            else:
                raise TerrainError(f"{where}: soils.{key}.bekker takes n, k_c, k_phi (lb, in)")
        out[key] = SoilSpec(key, mu, bek)
    return out["rock"], out["sand"]


def _override_main(
    spec: dict[str, Any], main: Any, where: str, height: float | None = None, width: float | None = None
) -> None:
    feats = spec.get("features") or []
    if main is None or not isinstance(main, int) or not 0 <= main < len(feats):
        raise TerrainError(f"{where}: has no main feature whose height, depth or width can be overridden")
    feat = dict(feats[main])
    kind = feat.get("type")
    required, optional = FEATURE_TYPES.get(kind, ((), {}))
    if height is not None:
        key = "depth" if kind == "crevasse" else "height"
        if key not in required:
            raise TerrainError(f"{where}: main feature ({kind}) has no height or depth")
        feat[key] = height
    if width is not None:
        if "width" not in required:
            raise TerrainError(f"{where}: main feature ({kind}) has no width (only a crevasse has one)")
        feat["width"] = width
    feats = list(feats)
    feats[main] = feat
    spec["features"] = feats


def load_terrain(
    spec: str | Path | Terrain = "flat",
    *,
    height: float | None = None,
    soil: str | None = None,
    width: float | None = None,
) -> Terrain:
    """A terrain from a preset name, a terrain YAML, or a height-map file (.npy/.csv/.png).

    ``height`` overrides the preset's main feature height (or crevasse depth), m; ``width`` a
    crevasse's width, m; ``soil`` (rock | sand) overrides the ground soil of a specified
    terrain or a height map. A specified terrain with a main feature records its extent along
    x in ``scenario["main_feature_extent"]``.
    A height-map file given directly uses 0.1 m resolution; use a YAML ``kind: file`` entry
    for any other.
    """
    if isinstance(spec, Terrain):
        if height is not None or soil is not None or width is not None:
            raise TerrainError(
                "height/soil overrides apply to terrain presets or files, not to a built Terrain"
            )
        return spec
    path = _terrain_path(spec)
    if path.suffix.lower() in (".npy", ".csv", ".png"):
        if height is not None or width is not None:
            raise TerrainError(f"terrain file {path}: a height map has no main feature to override")
        return height_map_from_file(path, 0.1, soil=soil or "rock")
    where = f"terrain '{path.stem}' ({path})"
    raw = _terrain_yaml(path, where)
    name = str(raw.pop("name", path.stem))
    kind = raw.pop("kind", "specified")
    main = raw.pop("main_feature", None)
    soils = _soils_from(raw.pop("soils", None), where)
    scenario = {k: raw.pop(k) for k in ("start", "goal", "description") if k in raw}
    if kind == "specified":
        terrain = _specified_from_yaml(raw, main, name, soils, where, scenario, height, soil, width)
    elif kind == "random":
        if height is not None or soil is not None or width is not None:
            raise TerrainError(f"{where}: a random terrain has no main feature or single soil to override")
        terrain = _random_from_yaml(raw, name, soils, where)
    elif kind == "file":
        if height is not None or width is not None:
            raise TerrainError(f"{where}: a height map has no main feature to override")
        terrain = _file_from_yaml(raw, path, name, soils, where, soil)
    else:
        raise TerrainError(f"{where}: kind = {kind!r}; allowed: specified, random, file")
    if scenario:
        terrain = dataclasses.replace(terrain, scenario=scenario)
    return terrain


def _terrain_path(spec: str | Path) -> Path:
    """The file of a preset name, or ``spec`` itself when it is a readable file."""
    named = terrain_presets()
    path = preset_file(spec, named)
    if path is None:
        raise TerrainError(f"unknown terrain '{spec}': not a preset ({', '.join(named)}) nor a readable file")
    return path


def _terrain_yaml(path: Path, where: str) -> dict[str, Any]:
    """The terrain mapping of a terrain YAML (optionally under a single ``terrain`` key)."""
    try:
        raw = read_yaml(path)
    except ConfigError as exc:
        raise TerrainError(str(exc)) from None
    if isinstance(raw, Mapping) and "terrain" in raw and len(raw) == 1:
        raw = raw["terrain"]
    if not isinstance(raw, Mapping):
        raise TerrainError(f"{where}: a terrain file holds a mapping, got {type(raw).__name__}")
    return dict(raw)


def _check_keys(raw: Mapping[str, Any], allowed: set[str], what: str, where: str) -> None:
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise TerrainError(
            f"{where}: unknown key '{unknown[0]}' for a {what} terrain; allowed: {', '.join(sorted(allowed))}"
        )


def _specified_from_yaml(raw, main, name, soils, where, scenario, height, soil, width) -> Terrain:
    """A ``kind: specified`` terrain YAML's terrain, the main feature's overrides applied and its
    extent along x recorded in ``scenario``."""
    if height is not None or width is not None:
        _override_main(
            raw,
            main,
            where,
            height=None if height is None else _finite("height", height, where=where),
            width=None if width is None else _finite("width", width, 0.0, None, lo_open=True, where=where),
        )
    if soil is not None:
        raw["soil"] = soil
    terrain = specified_terrain(raw, name=name, soils=soils)
    feats = _meshed(raw, where).get("features") or []  # as built: on the thesis mesh, floored
    if isinstance(main, int) and 0 <= main < len(feats) and feats[main].get("type") != "tilt":
        scenario["main_feature_extent"] = feature_extent(feats[main])
    return terrain


def _random_from_yaml(raw, name, soils, where) -> Terrain:
    """A ``kind: random`` terrain YAML's Eq. 2.1 terrain."""
    _check_keys(raw, {"L", "U", "P_max", "seed", "rock_fraction"}, "random", where)
    missing = [k for k in ("L", "U", "P_max", "seed") if k not in raw]
    if missing:
        raise TerrainError(f"{where}: a random terrain needs '{missing[0]}'")
    return random_terrain(
        raw["L"],
        raw["U"],
        raw["P_max"],
        raw["seed"],
        rock_fraction=raw.get("rock_fraction", 1.0 / 3.0),
        soils=soils,
        name=name,
    )


def _file_from_yaml(raw, path: Path, name, soils, where, soil) -> Terrain:
    """A ``kind: file`` terrain YAML's height map (its ``path`` relative to the YAML's folder)."""
    _check_keys(raw, {"path", "resolution", "origin", "soil", "height_scale", "height_offset"}, "file", where)
    if "path" not in raw or "resolution" not in raw:
        raise TerrainError(f"{where}: a file terrain needs 'path' and 'resolution'")
    file = Path(raw["path"])
    if not file.is_absolute():
        file = path.parent / file
    terrain = height_map_from_file(
        file,
        raw["resolution"],
        origin=tuple(raw.get("origin", (0.0, 0.0))),
        soil=soil or raw.get("soil", "rock"),
        height_scale=raw.get("height_scale", 1.0),
        height_offset=raw.get("height_offset", 0.0),
        soils=soils,
    )
    return Terrain(
        terrain.heights, terrain.resolution, terrain.origin, terrain.soil_index, terrain.soils, name
    )
