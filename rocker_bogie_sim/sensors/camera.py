"""The mast camera as a range sensor: rays of a pinhole camera cast against the terrain map.

The thesis's camera (Sec. 4.4) sees over a view angle theta_a up to a horizon C_h with a
resolution C_r; it sits on the body on a platform that sets its pitch (``VehicleParams``:
``mast_x``, ``mast_height``, ``camera_tilt``). Here it is a stereo-like depth camera of
``width`` x ``height`` pixels whose horizontal field of view is theta_a (square pixels, so the
vertical one follows from the aspect ratio). Each pixel's ray leaves the optical centre and is
marched against the terrain's triangle planes (``model.surface.height_at``, Eq. 2.2-2.4) until
it passes below the surface; the crossing is then solved for on the surface. A ray therefore
stops at the first surface it meets: what lies behind a crest is not seen (occlusion). Rays
that meet nothing within the horizon (range C_h, m, along the ray), leave the map, or rise
above the highest terrain give no point.

Marching: the ray advances by at least C_r horizontally, and by more where it is high above
the ground: a ray at height ``gap`` above the terrain, closing on the ground at slope ``c``
(the terrain's steepest slope plus the ray's own descent per unit horizontal distance), cannot
meet it within ``gap / c`` (a Lipschitz bound), so that far is skipped. A feature narrower than
C_r along a ray can be stepped over: that is the camera's resolution, as the thesis warns.

Noise: a stereo camera's range error grows with the square of the range, sigma_r =
r^2 sigma_d / (f B) (f the focal length in pixels, B the stereo baseline, sigma_d the
disparity noise in pixels); each point is moved along its ray by a seeded normal draw of that
sigma. With noise off every point lies on the terrain surface.

Frames: rays are built in ``camera_link`` (REP-103: x forward along the optical axis, y left,
z up) and the points come back in that frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.jit import inline_kernel, kernel
from ..model.params import check_fields, spec
from ..model.surface import grid_values, plane_height, triangle_in
from ..model.terrain import Terrain

__all__ = ["CameraParams", "RangeCamera", "camera_mount", "cast_rays"]


_CAMERA_FIELDS = {
    "view_angle": spec("rad", "horizontal view angle theta_a", 0.01, math.radians(170.0)),
    "horizon": spec("m", "horizon C_h, the longest range", 0.1, 100.0),
    "resolution": spec("m", "resolution C_r, the shortest march step", 0.001, 1.0),
    "width": spec("pixels", "image width", 1, 4096),
    "height": spec("pixels", "image height", 1, 4096),
    "baseline": spec("m", "stereo baseline", 1e-3, 10.0),
    "disparity_noise": spec("pixels", "disparity noise, 1 sigma", 0.0, 10.0),
}


@dataclass(frozen=True)
class CameraParams:
    """The range camera's settings: ``view_angle`` (rad, horizontal, the thesis's theta_a),
    ``horizon`` (m, C_h: the longest range), ``resolution`` (m, C_r: the shortest march step,
    horizontal), ``width`` x ``height`` (pixels), ``baseline`` (m) and ``disparity_noise``
    (pixels, 1 sigma) of the stereo pair."""

    view_angle: float = math.radians(120.0)
    horizon: float = 2.0
    resolution: float = 0.02
    width: int = 320
    height: int = 240
    baseline: float = 0.10
    disparity_noise: float = 0.1

    def __post_init__(self) -> None:
        check_fields(self, _CAMERA_FIELDS, "camera")
        for name in ("width", "height"):
            v = getattr(self, name)
            if v != int(v):
                raise ParameterError(name, v, "a whole number of pixels", "camera")
            object.__setattr__(self, name, int(v))

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: (width / 2) / tan(view_angle / 2)."""
        return 0.5 * self.width / math.tan(0.5 * self.view_angle)

    def range_sigma(self, r):
        """The stereo range error (1 sigma, m) at range ``r`` (m): r^2 sigma_d / (f B)."""
        return np.square(r) * self.disparity_noise / (self.focal_px * self.baseline)


def camera_mount(vehicle) -> tuple[np.ndarray, np.ndarray]:
    """base_link -> camera_link: the optical centre (m, in base_link) and the rotation (3 x 3,
    camera axes in base_link): pitched down by ``camera_tilt`` about y."""
    c, s = math.cos(vehicle.camera_tilt), math.sin(vehicle.camera_tilt)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # R_y(+tilt): x axis dips down
    return np.array([vehicle.mast_x, 0.0, vehicle.mast_height]), rot


def _ray_directions(p: CameraParams) -> np.ndarray:
    """Unit ray directions (height * width, 3) in camera_link, row-major from the top-left
    pixel: x along the optical axis, y left, z up."""
    f = p.focal_px
    u = np.arange(p.width) + 0.5 - 0.5 * p.width
    v = np.arange(p.height) + 0.5 - 0.5 * p.height
    uu, vv = np.meshgrid(u, v)
    d = np.stack([np.full(uu.shape, f), -uu, -vv], axis=-1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@inline_kernel
def _height(planes, x, y, x0, y0, inv_u, nx, ny, i0, j0):
    """``model.surface.height_at`` with the grid unpacked (inlined into the march)."""
    k, u, v = triangle_in(x, y, x0, y0, inv_u, nx, ny, i0, j0)
    if k < 0:
        return np.nan
    return plane_height(planes, k, u, v)


@kernel
def cast_rays(ter, origin, rotation, dirs, horizon, step, max_slope, z_top, out):
    """March every ray ``rotation @ dirs[k]`` (``dirs`` unit, in the camera frame; ``rotation``
    3 x 3, camera to world) from ``origin`` (m, world) against the terrain
    ``ter`` (``Terrain.arrays``); ``out[k]`` the range (m) to the first surface met, NaN for
    none within ``horizon`` (m). ``step`` (m): the shortest horizontal step; ``max_slope``: the
    terrain's steepest slope (dz per horizontal m); ``z_top``: its highest point (m).

    A crossing, bracketed between two samples, is found by false position on the ray's height
    above the ground, which is linear along the ray within one triangle: exact in one
    iteration there, and a few more where the bracket spans a crease."""
    x0, y0, inv_u, nx, ny, i0, j0 = grid_values(ter.grid)
    planes = ter.planes
    ox, oy, oz = origin[0], origin[1], origin[2]
    h0 = _height(planes, ox, oy, x0, y0, inv_u, nx, ny, i0, j0)
    r00, r01, r02 = rotation[0, 0], rotation[0, 1], rotation[0, 2]
    r10, r11, r12 = rotation[1, 0], rotation[1, 1], rotation[1, 2]
    r20, r21, r22 = rotation[2, 0], rotation[2, 1], rotation[2, 2]
    for k in range(dirs.shape[0]):
        out[k] = np.nan
        if not oz > h0:  # under the ground, or off the map (NaN)
            continue
        cx, cy, cz = dirs[k, 0], dirs[k, 1], dirs[k, 2]
        dx = r00 * cx + r01 * cy + r02 * cz
        dy = r10 * cx + r11 * cy + r12 * cz
        dz = r20 * cx + r21 * cy + r22 * cz
        horiz = math.sqrt(dx * dx + dy * dy)
        close = max_slope * horiz - dz  # the most the gap to the ground closes per unit t
        if close <= 0.0:
            continue  # it climbs faster than any slope: it never meets the ground
        inv_close = 1.0 / close
        min_dt = step / max(horiz, 1e-6)
        t_end = horizon
        if dz > 0.0:  # above everything from here on: nothing to meet
            t_end = min(t_end, (z_top - oz) / dz)
        t, g_prev = 0.0, oz - h0
        while t < t_end:
            t_new = min(t + max(min_dt, g_prev * inv_close), t_end)
            tri, u, v = triangle_in(ox + t_new * dx, oy + t_new * dy, x0, y0, inv_u, nx, ny, i0, j0)
            if tri < 0:
                break  # off the map
            g = oz + t_new * dz - plane_height(planes, tri, u, v)
            if g <= 0.0:  # crossed in (t, t_new]: false position on the gap g(t)
                lo, g_lo, hi, g_hi = t, g_prev, t_new, g
                for _ in range(60):
                    mid = lo + (hi - lo) * g_lo / (g_lo - g_hi)
                    if not (lo < mid < hi):
                        mid = 0.5 * (lo + hi)
                    gm = (
                        oz
                        + mid * dz
                        - _height(planes, ox + mid * dx, oy + mid * dy, x0, y0, inv_u, nx, ny, i0, j0)
                    )
                    if abs(gm) < 1e-9 or hi - lo < 1e-12:
                        hi = mid
                        break
                    if gm > 0.0:
                        lo, g_lo = mid, gm
                        g_hi *= 0.5  # Illinois: the end that stays is weighted down
                    else:
                        hi, g_hi = mid, gm
                        g_lo *= 0.5
                out[k] = hi
                break
            t, g_prev = t_new, g
    return out


class RangeCamera:
    """The mast camera of one vehicle on one terrain: ``frame(camera_pose)`` casts its rays.

    ``noise``: apply the stereo range error; ``seed``: of its generator (one per camera)."""

    def __init__(self, terrain: Terrain, params: CameraParams | None = None, *, noise=True, seed=0):
        self.terrain = terrain
        self.params = params or CameraParams()
        self.noise = bool(noise)
        self.rng = np.random.default_rng(seed)
        self.dirs_cam = np.ascontiguousarray(_ray_directions(self.params))
        planes = terrain.arrays.planes
        inv_u = 1.0 / terrain.resolution
        # steepest triangle: |grad z| = |(dz/du, dz/dv)| / U (u, v along x and y)
        self.max_slope = float(np.max(np.hypot(planes[:, 1], planes[:, 2])) * inv_u) + 1e-9
        self.z_top = float(np.max(terrain.heights))
        self._ranges = np.empty(self.dirs_cam.shape[0])

    def ranges(self, position, rotation) -> np.ndarray:
        """Ranges (m, NaN: nothing seen) of every pixel (row-major) for the camera at
        ``position`` (m, world) with axes ``rotation`` (3 x 3, camera_link in world); no noise."""
        p = self.params
        return cast_rays(
            self.terrain.arrays,
            np.asarray(position, float),
            np.ascontiguousarray(rotation, dtype=float),
            self.dirs_cam,
            p.horizon,
            p.resolution,
            self.max_slope,
            self.z_top,
            self._ranges,
        )

    def frame(self, position, rotation) -> np.ndarray:
        """One frame: points (height, width, 3) float64 in camera_link (m), NaN where nothing
        is seen, with the stereo range noise when ``noise``."""
        r = self.ranges(position, rotation).copy()
        if self.noise and self.params.disparity_noise > 0.0:  # a draw per ray (NaN stays NaN)
            r += self.rng.standard_normal(r.size) * self.params.range_sigma(r)
        pts = self.dirs_cam * r[:, None]
        return pts.reshape(self.params.height, self.params.width, 3)
