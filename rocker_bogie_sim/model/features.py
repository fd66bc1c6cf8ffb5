"""The features of a specified terrain (thesis Sec. 5.1): their kinds and fields, the height
each adds to the plot, the thesis mesh's rounding of their lengths, and their extent along the
path. ``terrain.specified_terrain`` validates a terrain's features and adds them up.

Lengths and heights in m; x along the path, y across it (REP-103).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from ..errors import TerrainError

__all__ = [
    "FEATURE_TYPES",
    "COMMON_FIELDS",
    "MESHES",
    "THESIS_MESH",
    "feature_height",
    "floored",
    "feature_extent",
]


#: Feature type -> (required fields, optional fields with defaults). Heights/depths in m.
FEATURE_TYPES: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "up_ramp": (("x", "base", "height"), {}),
    "down_ramp": (("x", "base", "height"), {}),
    "plateau": (("x", "height"), {"up_base": 0.2, "length": None, "down_base": 0.2}),
    "peak": (("x", "height"), {"up_base": 0.2, "down_base": 0.2}),
    "step": (("x", "height"), {}),
    "crevasse": (("x", "width", "depth"), {"wall_base": 0.0}),
    "tilt": ((), {"slope_x_deg": 0.0, "slope_y_deg": 0.0, "x0": 0.0, "y0": 0.0}),
    "mound": (("x", "y", "radius", "height"), {}),
}


#: Fields every feature may have: its lateral extent (m) and its own soil.
COMMON_FIELDS = {"y_min": None, "y_max": None, "soil": None}


def _rise(X: np.ndarray, x: float, base: float) -> np.ndarray:
    """0 before x, 1 after x + base, linear between (a vertical edge when base is 0)."""
    if base <= 0.0:
        return (X >= x).astype(float)
    return np.clip((X - x) / base, 0.0, 1.0)


def feature_height(kind: str, f: Mapping[str, Any], X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    if kind == "up_ramp":
        return f["height"] * _rise(X, f["x"], f["base"])
    if kind == "down_ramp":
        return -f["height"] * _rise(X, f["x"], f["base"])
    if kind == "step":
        return f["height"] * _rise(X, f["x"], 0.0)
    if kind == "plateau":
        up = _rise(X, f["x"], f["up_base"])
        if f["length"] is None:
            return f["height"] * up
        top_end = f["x"] + f["up_base"] + f["length"]
        return f["height"] * (up - _rise(X, top_end, f["down_base"]))
    if kind == "peak":
        top = f["x"] + f["up_base"]
        return f["height"] * (_rise(X, f["x"], f["up_base"]) - _rise(X, top, f["down_base"]))
    if kind == "crevasse":
        wb, w = f["wall_base"], f["width"]
        return -f["depth"] * (_rise(X, f["x"], wb) - _rise(X, f["x"] + w - wb, wb))
    if kind == "mound":
        # A round hill (the obstacle of the thesis's Fig. 4.17): raised cosine of the distance
        # from its centre (x, y), zero beyond ``radius``; steepest slope pi h / (2 radius).
        rho = np.hypot(X - f["x"], Y - f["y"]) / f["radius"]
        return f["height"] * np.where(rho < 1.0, 0.5 * (1.0 + np.cos(np.pi * np.minimum(rho, 1.0))), 0.0)
    if kind == "tilt":
        return np.tan(np.radians(f["slope_x_deg"])) * (X - f["x0"]) + np.tan(np.radians(f["slope_y_deg"])) * (
            Y - f["y0"]
        )
    raise AssertionError(kind)


#: Specified-terrain meshes: "fine" (the given resolution, lengths as given) and "thesis".
MESHES = ("fine", "thesis")


#: The thesis's specified-terrain mesh (m, Sec. 5.1).
THESIS_MESH = 0.1


_LENGTHS = (
    "x",
    "base",
    "up_base",
    "down_base",
    "length",
    "width",
    "wall_base",
    "y_min",
    "y_max",
    "y",
    "radius",
    "x0",
    "y0",
)


def floored(k: int, feature: Any, where: str) -> Any:
    """A feature with its lengths rounded down to the decimetre (the thesis's program, Sec. 5.1)."""
    if not isinstance(feature, Mapping):
        return feature  # refused by _check_feature
    out = dict(feature)
    for key in _LENGTHS:
        v = out.get(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out[key] = round(math.floor(v / THESIS_MESH + 1e-9) * THESIS_MESH, 10)
    return out


def feature_extent(feature: Mapping[str, Any]) -> tuple[float, float]:
    """(x where a feature starts, x where the ground beyond it is reached), m: a rover whose
    six wheels are past the second has crossed it. A plateau without a length ends at its
    top edge."""
    kind, x = feature.get("type"), float(feature.get("x", 0.0))
    g = lambda k, d=0.0: float(feature.get(k) if feature.get(k) is not None else d)  # noqa: E731
    if kind in ("up_ramp", "down_ramp"):
        return x, x + g("base")
    if kind == "step":
        return x, x
    if kind == "plateau":
        up = g("up_base", 0.2)
        return x, x + up + (g("length") + g("down_base", 0.2) if feature.get("length") is not None else 0.0)
    if kind == "peak":
        return x, x + g("up_base", 0.2) + g("down_base", 0.2)
    if kind == "crevasse":
        return x, x + g("width")
    if kind == "mound":
        return x - g("radius"), x + g("radius")
    raise TerrainError(f"a {kind} feature has no extent along x")
