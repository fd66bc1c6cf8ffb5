"""The terrain surface as the kernels read it: height, upward normal, slope and soil class at a
point of the triangulated height grid (thesis Sec. 2.1, Eq. 2.2-2.4).

A ``Terrain`` (model/terrain.py) hands the kernels its ``TerrainArrays``; every query here takes
them and a point (x, y) in m in the REP-103 world frame, and answers NaN (or soil -1) off the map.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .jit import inline_kernel, kernel

__all__ = [
    "TerrainArrays",
    "grid_values",
    "triangle_in",
    "triangle_at",
    "plane_height",
    "plane_nz",
    "height_at",
    "height_and_nz",
    "gradient_at",
    "soil_index_at",
    "heights_into",
    "heights_and_nz_into",
    "gradients_into",
    "soil_indices_into",
]


class TerrainArrays(NamedTuple):
    """A terrain as the kernels take it (``Terrain.arrays``).

    planes: (2 (nx-1)(ny-1), 6) per triangle, z and n_z at the cell origin and their change per
    unit u and v (``Terrain._plane_table``); grid: [x0, y0, 1/U, nx, ny, U, i0, j0] (m, 1/m,
    nodes, m, nodes): (x0, y0) the origin of the map this one was cropped from (``Terrain.crop``;
    its own otherwise) and (i0, j0) the index there of this one's node (0, 0), so that a point's
    cell and position in it come out bit for bit as on the whole map;
    soil: (nx, ny) int8 soil class per node; soils: (k, 4) per class mu, Bekker n, k_c, k_phi
    (lb, in; n NaN for rigid soil).
    """

    planes: np.ndarray
    grid: np.ndarray
    soil: np.ndarray
    soils: np.ndarray


@inline_kernel
def grid_values(g):
    """x0, y0 (m), inv_u (1/m), nx, ny (nodes, ints), i0, j0 (nodes) of a ``TerrainArrays.grid``,
    as ``triangle_in`` takes them."""
    return g[0], g[1], g[2], int(g[3]), int(g[4]), g[6], g[7]


@inline_kernel
def triangle_in(x, y, x0, y0, inv_u, nx, ny, i0, j0):
    """``triangle_at`` with the grid's values passed unpacked (``TerrainArrays.grid``: x0, y0
    m, inv_u 1/m, nx, ny, i0, j0 nodes), for a loop over many points of one terrain. (Taking
    the whole number i0 from the position on the whole map is exact.)"""
    fx = (x - x0) * inv_u - i0
    fy = (y - y0) * inv_u - j0
    if not (fx >= 0.0 and fx <= nx - 1 and fy >= 0.0 and fy <= ny - 1):
        return -1, 0.0, 0.0
    i = int(min(fx, nx - 1.000001))
    j = int(min(fy, ny - 1.000001))
    u, v = fx - i, fy - j
    return (i * (ny - 1) + j) * 2 + (1 if u < v else 0), u, v


@kernel
def triangle_at(ter, x, y):
    """(row of ``ter.planes``, u, v) of the triangle under (x, y), m; row -1 off the map.

    Cell (i, j) is split along its (i, j)-(i+1, j+1) diagonal; u, v are the position in the
    cell in units of U; the lower triangle (u >= v) comes first."""
    x0, y0, inv_u, nx, ny, i0, j0 = grid_values(ter.grid)
    return triangle_in(x, y, x0, y0, inv_u, nx, ny, i0, j0)


@inline_kernel
def plane_height(pl, k, u, v):
    """Height z (m) at (u, v) of triangle ``k`` of the plane table ``pl`` (``ter.planes``; k
    from ``triangle_at``, >= 0): Eq. 2.2-2.4 in barycentric form."""
    return pl[k, 0] + u * pl[k, 1] + v * pl[k, 2]


@inline_kernel
def plane_nz(pl, k, u, v):
    """n_z of the upward unit normal at (u, v) of triangle ``k`` of ``pl``, interpolated from
    the nodes (``Terrain._plane_table``)."""
    return pl[k, 3] + u * pl[k, 4] + v * pl[k, 5]


@kernel
def height_at(ter, x, y):
    """Terrain height z (m) at (x, y), NaN off the map: the plane of the triangle under the
    point (Eq. 2.2-2.4 in barycentric form, exact on any plane, continuous across edges)."""
    k, u, v = triangle_at(ter, x, y)
    if k < 0:
        return np.nan
    return plane_height(ter.planes, k, u, v)


@kernel
def height_and_nz(ter, x, y):
    """Height z (m) and the z component n_z of the upward unit normal at (x, y); NaN off the
    map. The height is the triangle's plane; n_z is interpolated from the nodes
    (``Terrain._plane_table``): a triangle's own n_z jumps at every crease, and a depth that
    jumps as a rim point crosses a crease leaves the joint balance without a root."""
    k, u, v = triangle_at(ter, x, y)
    if k < 0:
        return np.nan, np.nan
    return plane_height(ter.planes, k, u, v), plane_nz(ter.planes, k, u, v)


@kernel
def gradient_at(ter, x, y):
    """(dz/dx, dz/dy) of the triangle under (x, y), NaN off the map (Eq. 2.3's plane)."""
    k, u, v = triangle_at(ter, x, y)
    if k < 0:
        return np.nan, np.nan
    return ter.planes[k, 1] / ter.grid[5], ter.planes[k, 2] / ter.grid[5]


@kernel
def soil_index_at(ter, x, y):
    """Soil class of the nearest node (Sec. 2.1), -1 off the map."""
    g = ter.grid
    nx, ny = int(g[3]), int(g[4])
    fx = (x - g[0]) / g[5] - g[6]
    fy = (y - g[1]) / g[5] - g[7]
    if not (fx >= 0.0 and fx <= nx - 1 and fy >= 0.0 and fy <= ny - 1):
        return -1
    return int(ter.soil[int(np.rint(fx)), int(np.rint(fy))])


@kernel
def heights_into(ter, xs, ys, out):
    for k in range(xs.size):
        out[0, k] = height_at(ter, xs[k], ys[k])


@kernel
def heights_and_nz_into(ter, xs, ys, out):
    for k in range(xs.size):
        out[0, k], out[1, k] = height_and_nz(ter, xs[k], ys[k])


@kernel
def gradients_into(ter, xs, ys, out):
    for k in range(xs.size):
        out[0, k], out[1, k] = gradient_at(ter, xs[k], ys[k])


@kernel
def soil_indices_into(ter, xs, ys, out):
    for k in range(xs.size):
        out[0, k] = soil_index_at(ter, xs[k], ys[k])
