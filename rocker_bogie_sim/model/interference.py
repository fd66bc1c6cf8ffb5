"""Body and link interference: the chassis box and the rocker and bogie links against the terrain
(the thesis limits terrains III and IV by it, Sec. 5.1: "interference").

The model carries the rover on its six tires only; nothing else touches the ground in its
equations. This check says when something else would: each step it samples the bottom of the
body box (``body_length`` x ``body_width`` x ``body_height``, centred on the body centroid and
turned with the body) and the bottoms of the links' horizontal square-stock members (side
``s``: the rocker's from its rear member to the bogie pivot, the bogie's between its two
vertical members, as ``mass.mass_properties`` and the URDF place them) and reports every part
whose sampled points (along the bottom face's edges and centre lines and each member's
bottom edge, half a terrain mesh apart) lie on or below the terrain, with the deepest point. The vertical
members end at the axles, inside the tires, and are not checked.

Kernel ``interference_into``; ``PARTS`` names the bits of its part mask.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel
from .kinematics import Q_BOGIE_L, Q_BOGIE_R, Q_PITCH, Q_ROCKER
from .surface import height_at

__all__ = [
    "PARTS",
    "BODY",
    "ROCKER_LEFT",
    "ROCKER_RIGHT",
    "BOGIE_LEFT",
    "BOGIE_RIGHT",
    "interference_into",
    "part_names",
]

#: Part bits of an interference mask.
PARTS = {"body": 1, "rocker_left": 2, "rocker_right": 4, "bogie_left": 8, "bogie_right": 16}
BODY, ROCKER_LEFT, ROCKER_RIGHT, BOGIE_LEFT, BOGIE_RIGHT = 1, 2, 4, 8, 16


def part_names(mask: int) -> list[str]:
    """The names of the parts set in an interference ``mask``."""
    return [name for name, bit in PARTS.items() if int(mask) & bit]


@kernel
def _below(ter, kin, lx, ly, lz, deepest, where):
    """Whether the level-frame point (lx, ly, lz) from the centroid is on or below the terrain;
    the deepest such point so far (depth m, world x, y, z) in ``deepest``/``where``."""
    L = kin.level
    x = kin.position[0] + L[0, 0] * lx + L[0, 1] * ly + L[0, 2] * lz
    y = kin.position[1] + L[1, 0] * lx + L[1, 1] * ly + L[1, 2] * lz
    z = kin.position[2] + L[2, 0] * lx + L[2, 1] * ly + L[2, 2] * lz
    h = height_at(ter, x, y)
    if np.isnan(h) or h < z:
        return False
    if h - z > deepest[0]:
        deepest[0] = h - z
        where[0], where[1], where[2] = x, y, z
    return True


@kernel
def _line_touches(ter, kin, ax, ay, az, bx, by, bz, deepest, where):
    """Whether the level-frame segment from a to b touches the terrain. Sampled at half the
    terrain's mesh (at most 1 cm apart): terrain minus segment height is piecewise linear
    along it, its peaks where the segment crosses a triangle's edge, so samples half a mesh
    apart miss a touch by at most a quarter mesh times the slope."""
    length = np.sqrt((bx - ax) ** 2 + (by - ay) ** 2 + (bz - az) ** 2)
    per_m = min(2.0 * ter.grid[2], 100.0)
    n = min(max(int(np.ceil(length * per_m)) + 1, 3), 512)
    hit = False
    for k in range(n):
        t = k / (n - 1)
        hit = (
            _below(ter, kin, ax + t * (bx - ax), ay + t * (by - ay), az + t * (bz - az), deepest, where)
            or hit
        )
    return hit


@kernel
def _member_touches(ter, kin, cx, cz, c, s, x0, x1, y, depth, deepest, where):
    """A link member's bottom edge along its own x from x0 to x1, ``depth`` below its pivot,
    the pivot at (cx, y, cz) in the level frame, the link turned by (c, s) = cos, sin of its
    absolute angle about y."""
    return _line_touches(
        ter,
        kin,
        cx + c * x0 - s * depth,
        y,
        cz - s * x0 - c * depth,
        cx + c * x1 - s * depth,
        y,
        cz - s * x1 - c * depth,
        deepest,
        where,
    )


@kernel
def interference_into(m, ter, q, kin, deepest, where):
    """The parts of the rover in configuration ``q`` (kinematics ``kin``) that touch the
    terrain, as a ``PARTS`` mask; the deepest touching point's depth below the terrain (m) into
    ``deepest[0]`` (0 if none) and its world position into ``where`` (3,)."""
    deepest[0] = 0.0
    where[0] = where[1] = where[2] = np.nan
    mask = 0
    pitch = q[Q_PITCH]
    cp, sp = np.cos(pitch), np.sin(pitch)
    hl, hw, hb = 0.5 * m.body_length, 0.5 * m.body_width, -0.5 * m.body_height
    # the bottom face's edges and its centre lines (body frame, turned by the pitch)
    body = False
    for j in range(3):
        by = -hw + hw * j
        body = (
            _line_touches(
                ter,
                kin,
                -cp * hl + sp * hb,
                by,
                sp * hl + cp * hb,
                cp * hl + sp * hb,
                by,
                -sp * hl + cp * hb,
                deepest,
                where,
            )
            or body
        )
    for i in range(3):
        bx = -hl + hl * i
        body = (
            _line_touches(
                ter,
                kin,
                cp * bx + sp * hb,
                -hw,
                -sp * bx + cp * hb,
                cp * bx + sp * hb,
                hw,
                -sp * bx + cp * hb,
                deepest,
                where,
            )
            or body
        )
    if body:
        mask |= BODY
    s = m.s
    for side in range(2):
        r_abs = pitch + q[Q_ROCKER] if side == 0 else pitch - q[Q_ROCKER]
        b_abs = r_abs + (q[Q_BOGIE_L] if side == 0 else q[Q_BOGIE_R])
        cr, sr = np.cos(r_abs), np.sin(r_abs)
        cb, sb = np.cos(b_abs), np.sin(b_abs)
        y = m.half_track if side == 0 else -m.half_track
        if _member_touches(ter, kin, 0.0, 0.0, cr, sr, -m.d2 + 0.5 * s, m.d1 - 0.5 * s, y, s, deepest, where):
            mask |= ROCKER_LEFT if side == 0 else ROCKER_RIGHT
        bx, bz = cr * m.d1, -sr * m.d1
        if _member_touches(ter, kin, bx, bz, cb, sb, -m.b + s, m.a - s, y, s, deepest, where):
            mask |= BOGIE_LEFT if side == 0 else BOGIE_RIGHT
    return mask
