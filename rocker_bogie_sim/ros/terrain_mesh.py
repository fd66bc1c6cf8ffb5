"""The terrain as a surface for RViz and Foxglove: one visualization_msgs/Marker TRIANGLE_LIST
in ``map``, coloured per vertex by height (and soil), decimated for large grids.

The exact terrain stays on ``terrain`` (PointCloud2, every node); this is for looking at. A
grid of more than ``max_cells`` cells along its longer side keeps every k-th node in both
directions (k the smallest stride that fits, so the cells stay square) plus the last row and
column, so the mesh spans the whole map; features narrower than k cells (a vertical step's
edge, a narrow crevasse) are drawn that much softer.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from ..model.terrain import Terrain
from . import conversions as cv

__all__ = ["mesh_stride", "mesh_nodes", "mesh_triangles", "terrain_mesh_marker", "ROCK_RAMP", "SAND_RAMP"]

#: Colour (r, g, b) at the lowest and the highest node: rock greys, sand yellows.
ROCK_RAMP = ((0.33, 0.31, 0.29), (0.86, 0.83, 0.78))
SAND_RAMP = ((0.70, 0.55, 0.30), (0.98, 0.90, 0.62))


def mesh_stride(shape: tuple[int, int], max_cells: int) -> int:
    """The smallest stride k (nodes) that leaves at most ``max_cells`` cells along the longer
    side of a grid of ``shape`` nodes."""
    if max_cells < 1:
        raise ValueError(f"max_cells = {max_cells}: must be at least 1")
    return max(1, -(-(max(shape) - 1) // max_cells))


def mesh_nodes(n: int, stride: int) -> np.ndarray:
    """Indices of the nodes kept along a side of ``n`` nodes: every ``stride``-th and the last."""
    idx = np.arange(0, n, stride)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def mesh_triangles(terrain: Terrain, max_cells: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (T, 3, 3) m in ``map`` of the decimated grid's triangles, two per cell and
    counter-clockwise seen from above (normals up), and each vertex's colour (T, 3, 4)."""
    k = mesh_stride(terrain.shape, max_cells)
    ix, iy = mesh_nodes(terrain.shape[0], k), mesh_nodes(terrain.shape[1], k)
    X, Y = terrain.node_xy()
    P = np.stack([X[np.ix_(ix, iy)], Y[np.ix_(ix, iy)], terrain.heights[np.ix_(ix, iy)]], -1)  # (mx, my, 3)
    h = P[..., 2]
    span = float(h.max() - h.min())
    f = np.full(h.shape, 0.5) if span <= 0 else (h - h.min()) / span
    sand = np.array([s.name == "sand" for s in terrain.soils])[terrain.soil_index[np.ix_(ix, iy)]]
    lo = np.where(sand[..., None], SAND_RAMP[0], ROCK_RAMP[0])
    hi = np.where(sand[..., None], SAND_RAMP[1], ROCK_RAMP[1])
    C = np.concatenate([lo + f[..., None] * (hi - lo), np.ones(h.shape + (1,))], -1)  # (mx, my, 4)
    a, b, c, d = (
        (slice(None, -1), slice(None, -1)),
        (slice(1, None), slice(None, -1)),
        (slice(1, None), slice(1, None)),
        (slice(None, -1), slice(1, None)),
    )
    tri = [(a, b, c), (a, c, d)]
    verts = np.concatenate([np.stack([P[i], P[j], P[k]], -2).reshape(-1, 3, 3) for i, j, k in tri])
    cols = np.concatenate([np.stack([C[i], C[j], C[k]], -2).reshape(-1, 3, 4) for i, j, k in tri])
    return verts, cols


def terrain_mesh_marker(terrain: Terrain, t: float = 0.0, max_cells: int = 100) -> Marker:
    """The terrain surface as one TRIANGLE_LIST Marker (ns ``terrain``, id 0) in ``map``."""
    verts, cols = mesh_triangles(terrain, max_cells)
    m = Marker(
        header=cv.header(t),
        ns="terrain",
        id=0,
        type=Marker.TRIANGLE_LIST,
        action=Marker.ADD,
        pose=Pose(orientation=Quaternion(w=1.0)),
        scale=Vector3(x=1.0, y=1.0, z=1.0),
        color=ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0),
    )
    m.points = [Point(x=x, y=y, z=z) for x, y, z in verts.reshape(-1, 3).tolist()]
    m.colors = [ColorRGBA(r=r, g=g, b=b, a=a) for r, g, b, a in cols.reshape(-1, 4).tolist()]
    return m
