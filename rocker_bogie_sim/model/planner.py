"""The horizon-slope-scan path planner (thesis Sec. 4.4, Eq. 4.40-4.45).

Wheel one is to reach a final destination. While the centre of gravity is more than
``home_distance`` (0.5 m) from it, the planner looks along rays from the centre of gravity to
the camera's horizon, every 5 degrees across the view angle centred on the direct line to the
destination (plus the direct line itself), scores each ray by its average absolute slope
sampled every camera resolution, plus the central-tendency penalty C_t |theta_f - xi|
(Eq. 4.42-4.44), and picks the intermediate point on the horizon of the best ray. Wheel one is
steered by the proportional law (Eq. 2.5-2.6) at a point offset from it by Eq. 4.45 (as
corrected in docs/model.md Sec. 17) so that the centre of gravity, not wheel one, passes through
the intermediate point. Within ``replan_distance`` (0.3 m) of the intermediate point it plans
again; within ``home_distance`` of the destination wheel one homes in on the destination;
within ``arrive_distance`` (0.1 m) it has arrived. A view angle under 5 degrees turns the scan
off: wheel one is steered straight at the destination.

Departures, each a choice where the thesis is silent or stops:
* A ray whose samples leave the map is not a candidate (the thesis stops the program when
  the chosen point is off the map); only if every ray leaves the map does the planner stop.
* A candidate can be vetoed (the traversability look-ahead judged it unsafe); the best ray
  not vetoed is taken, and with none left the planner stops and says why.
* ``replan_every`` (m, 0 = off) re-plans after that much travel as well, the thesis's own
  suggestion (2 m horizon, re-plan every 0.5 m).

Angles are REP-103 (counter-clockwise from +x, rad); positions m in the map frame.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import ParameterError
from .params import check_fields, params_from_mapping, spec
from .terrain import Terrain

__all__ = ["PlannerParams", "RayScan", "scan_rays", "aim_point", "HorizonPlanner", "Decision"]

#: The scan's yaw increment, Sec. 4.4 ("the camera's yaw is incremented by 5 degrees").
SCAN_INCREMENT = math.radians(5.0)

_FIELDS = {
    "view_angle": spec("rad", "camera view angle theta_a", 0.0, 2 * math.pi),
    "horizon": spec("m", "camera horizon C_h", 0.2, 50.0),
    "resolution": spec("m", "camera resolution C_r", 0.005, 5.0),
    "central_tendency": spec("per rad", "central tendency factor C_t", 0.0, 100.0),
    "replan_distance": spec("m", "re-plan distance to the intermediate point", 0.0, 10.0),
    "home_distance": spec("m", "home on the goal within", 0.0, 10.0),
    "arrive_distance": spec("m", "arrived within", 0.01, 5.0),
    "replan_every": spec("m", "re-plan interval, 0 = off", 0.0, 50.0),
    "speed": spec("m/s", "forward-speed goal", 0.0, 5.0),
    "max_steer": spec("rad", "wheel one's steering limit", 0.0, 1.5),
    "approach_distance": spec("m", "slow down when wheel one is this close to the goal, 0 = off", 0.0, 10.0),
}


@dataclass(frozen=True)
class PlannerParams:
    """Camera and planner settings (Sec. 4.4, SI units).

    view_angle theta_a (rad; under 5 degrees the scan is off), horizon C_h (m), resolution C_r
    (m, the ray sample spacing), central_tendency C_t (added slope per rad away from the direct
    line, Eq. 4.44), the 0.3 / 0.5 / 0.1 m re-plan, home and arrive distances, the optional
    re-plan interval (m of travel, 0 = off), the speed goal (m/s), wheel one's steering limit,
    and ``approach_distance`` (m): closer than this to the goal, wheel one slows in proportion
    to the distance (to a fifth of the speed goal), so that it stops near the goal instead of
    coasting past it (the thesis's program simply ended there).
    """

    view_angle: float = math.radians(90.0)
    horizon: float = 2.0
    resolution: float = 0.1
    central_tendency: float = 0.1
    replan_distance: float = 0.3
    home_distance: float = 0.5
    arrive_distance: float = 0.1
    replan_every: float = 0.0
    speed: float = 0.05
    max_steer: float = 1.2
    approach_distance: float = 0.3
    source: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_fields(self, _FIELDS, self.source)
        if self.resolution > self.horizon:
            raise ParameterError(
                "resolution", self.resolution, f"must not exceed the horizon {self.horizon:g} m", self.source
            )

    @property
    def scanning(self) -> bool:
        """False when the view angle is under 5 degrees: steer straight at the goal."""
        return self.view_angle >= SCAN_INCREMENT - 1e-12

    def replace(self, **changes: Any) -> "PlannerParams":
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, source: str | None = None) -> "PlannerParams":
        """From a mapping in which view_angle may be given as ``view_angle_deg``."""
        data = dict(data or {})
        if "view_angle_deg" in data:
            data["view_angle"] = math.radians(float(data.pop("view_angle_deg")))
        return params_from_mapping(cls, data, tuple(_FIELDS), "planner", source)


@dataclass(frozen=True)
class RayScan:
    """The rays of one scan (K rays).

    heading (K,) rad; cost (K,) the Eq. 4.44 average (inf off the map); roughness (K,) the
    Eq. 4.43 average absolute slope alone; point (K, 2) the intermediate point on the horizon;
    aim (K, 2) wheel one's aim point (Eq. 4.45); on_map (K,); direct: index of the ray at
    theta_f; samples (K, n+1, 2) the sampled ray points (m).
    """

    origin: np.ndarray
    goal: np.ndarray
    heading: np.ndarray
    cost: np.ndarray
    roughness: np.ndarray
    point: np.ndarray
    aim: np.ndarray
    on_map: np.ndarray
    direct: int
    samples: np.ndarray

    def best(self, allowed: np.ndarray | None = None) -> int | None:
        """Index of the least-cost ray on the map (and ``allowed``), or None."""
        ok = self.on_map.copy()
        if allowed is not None:
            ok &= np.asarray(allowed, bool)
        if not ok.any():
            return None
        return int(np.argmin(np.where(ok, self.cost, np.inf)))


def scan_headings(theta_f: float, view_angle: float) -> tuple[np.ndarray, int]:
    """Ray headings (rad): theta_1 = theta_f - theta_a/2 up to theta_2 = theta_f + theta_a/2 in
    5 degree steps (Eq. 4.41), plus theta_f if the steps missed it. Returns the sorted headings
    and the index of theta_f."""
    n = int(math.floor(view_angle / SCAN_INCREMENT + 1e-9))
    h = theta_f - 0.5 * view_angle + SCAN_INCREMENT * np.arange(n + 1)
    k = int(np.argmin(np.abs(h - theta_f)))
    if abs(h[k] - theta_f) > 1e-9:
        h = np.sort(np.append(h, theta_f))
        k = int(np.argmin(np.abs(h - theta_f)))
    else:
        h[k] = theta_f
    return h, k


def aim_point(origin, point, width: float) -> np.ndarray:
    """Wheel one's aim point for a centre-of-gravity target (Eq. 4.45, corrected).

    theta_p is the bearing of ``point`` from ``origin`` (the centre of gravity, m) and D its
    distance (the horizon C_h); theta_i = asin(W / (4 D)) with W the vehicle width (m). The aim
    point lies at distance D, bearing theta_p + 2 theta_i: turned toward wheel one's side (the
    left; the thesis's "slightly below" in its frame), so that wheel one, W/2 left of the
    centre line, leads the centre of gravity through ``point``. Shapes (..., 2).
    """
    o = np.asarray(origin, float)
    p = np.asarray(point, float)
    d = p - o
    D = np.hypot(d[..., 0], d[..., 1])
    theta_p = np.arctan2(d[..., 1], d[..., 0])
    theta_i = np.arcsin(np.clip(width / (4.0 * np.maximum(D, 1e-9)), -1.0, 1.0))
    ang = theta_p + 2.0 * theta_i
    return o + np.stack([D * np.cos(ang), D * np.sin(ang)], -1)


def scan_rays(terrain: Terrain, origin, goal, params: PlannerParams, width: float) -> RayScan:
    """One horizon-slope scan from the centre of gravity ``origin`` (x, y) m toward ``goal``.

    theta_f = atan2 of the goal from the origin (Eq. 4.40); headings per ``scan_headings``;
    along each ray the terrain is sampled every C_r from the origin to the horizon C_h, each
    segment scored |h_k - h_(k+1)| / C_r + C_t |theta_f - xi| (Eq. 4.43-4.44), the ray by the
    segments' mean. ``width`` is W of Eq. 4.45 (m).
    """
    o = np.asarray(origin, float).reshape(2)
    g = np.asarray(goal, float).reshape(2)
    theta_f = math.atan2(g[1] - o[1], g[0] - o[0])
    heading, direct = scan_headings(theta_f, params.view_angle if params.scanning else 0.0)
    n = max(1, int(math.floor(params.horizon / params.resolution + 1e-9)))
    s = params.resolution * np.arange(n + 1)
    s[-1] = params.horizon if n * params.resolution < params.horizon - 1e-9 else s[-1]
    u = np.stack([np.cos(heading), np.sin(heading)], -1)  # (K, 2)
    samples = o + s[None, :, None] * u[:, None, :]  # (K, n+1, 2)
    on_map = terrain.contains(samples[..., 0], samples[..., 1]).all(-1)
    xs = np.where(on_map[:, None], samples[..., 0], o[0])
    ys = np.where(on_map[:, None], samples[..., 1], o[1])
    h = terrain.height(xs, ys)
    seg = np.abs(np.diff(h, axis=-1)) / np.diff(s)[None, :]
    roughness = seg.mean(-1)
    cost = roughness + params.central_tendency * np.abs(np.angle(np.exp(1j * (theta_f - heading))))
    cost = np.where(on_map, cost, np.inf)
    point = samples[:, -1]
    return RayScan(
        o,
        g,
        heading,
        cost,
        np.where(on_map, roughness, np.nan),
        point,
        aim_point(o, point, width),
        on_map,
        direct,
        samples,
    )


@dataclass(frozen=True)
class Decision:
    """What the planner wants now.

    mode: 'idle' (no goal), 'plan' (scan and choose before driving on), 'follow' (drive wheel
    one at ``aim``), 'home' (wheel one at the destination), 'arrived', 'stopped' (no safe or
    on-map ray; ``reason`` says why).
    """

    mode: str
    aim: np.ndarray | None = None
    reason: str = ""
    ray: int | None = None  # the scan's ray taken by ``choose``


class HorizonPlanner:
    """The planner's state between scans; no ROS. Call ``update`` with the rover's position
    at each control step; when it answers 'plan', call ``scan`` and then ``choose``."""

    def __init__(self, terrain: Terrain, params: PlannerParams, width: float):
        if not (math.isfinite(width) and width > 0):
            raise ParameterError("width", width, "vehicle width must be a positive finite number of m")
        self.terrain = terrain
        self.params = params
        self.width = float(width)
        self.goal: np.ndarray | None = None
        self.point: np.ndarray | None = None  # intermediate point (X_i)
        self.aim: np.ndarray | None = None  # wheel one's aim (X'_i)
        self.plan_origin: np.ndarray | None = None
        self.stopped_reason = ""
        self.arrived = False
        self.arrived_at: np.ndarray | None = None

    def set_goal(self, goal) -> None:
        """A new final destination for wheel one (x, y) m; refused off the map or not finite."""
        g = np.asarray(goal, float).reshape(-1)
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise ParameterError("goal", goal, "must be a finite (x, y) in m")
        x0, x1, y0, y1 = self.terrain.bounds
        if not self.terrain.contains(g[0], g[1]):
            raise ParameterError(
                "goal",
                (float(g[0]), float(g[1])),
                f"is off the map: x must be in [{x0:g}, {x1:g}] m and y in [{y0:g}, {y1:g}] m",
            )
        self.goal = g
        self.point = self.aim = self.plan_origin = None
        self.stopped_reason = ""
        self.arrived = False

    def cancel(self) -> None:
        self.goal = self.point = self.aim = self.plan_origin = None
        self.arrived = False

    def update(self, cg_xy, wheel_one_xy) -> Decision:
        """Decide from the centre of gravity and wheel one's (contact) position, m."""
        if self.goal is None:
            return Decision("arrived" if self.arrived else "idle")
        cg = np.asarray(cg_xy, float)
        w1 = np.asarray(wheel_one_xy, float)
        prm = self.params
        if np.hypot(*(w1 - self.goal)) < prm.arrive_distance:
            self.arrived = True
            self.arrived_at = w1.copy()  # wheel one when it arrived, m
            self.goal = None
            return Decision("arrived")
        if self.stopped_reason:
            return Decision("stopped", reason=self.stopped_reason)
        if not prm.scanning or np.hypot(*(cg - self.goal)) < prm.home_distance:
            return Decision("home", aim=self.goal.copy())  # D_3 < 0.5 m, or the scan is off
        if (
            self.point is None
            or np.hypot(*(cg - self.point)) < prm.replan_distance
            or (prm.replan_every > 0 and np.hypot(*(cg - self.plan_origin)) >= prm.replan_every)
        ):
            return Decision("plan")
        return Decision("follow", aim=self.aim.copy())

    def speed_goal(self, wheel_one_xy) -> float:
        """Forward-speed goal (m/s) for wheel one at ``wheel_one_xy``: the set speed, slowed
        within ``approach_distance`` of the goal."""
        prm = self.params
        if self.goal is None:
            return 0.0
        d = float(np.hypot(*(np.asarray(wheel_one_xy, float) - self.goal)))
        if prm.approach_distance <= 0.0 or d >= prm.approach_distance:
            return prm.speed
        return prm.speed * max(0.2, d / prm.approach_distance)

    def scan(self, cg_xy) -> RayScan:
        if self.goal is None:
            raise RuntimeError("scan() needs a goal")
        return scan_rays(self.terrain, cg_xy, self.goal, self.params, self.width)

    def choose(
        self, scan: RayScan, safe: np.ndarray | None = None, reasons: list[str] | None = None
    ) -> Decision:
        """Take the least-cost ray that is on the map and not vetoed (``safe`` False); stop
        with a reason if there is none."""
        k = scan.best(safe)
        if k is None:
            if not scan.on_map.any():
                why = (
                    "every ray of the scan leaves the map "
                    "(reduce the view angle or horizon, or move the goal inward)"
                )
            else:
                bad = [
                    f"{math.degrees(h):.0f} deg: {r}"
                    for h, r, m in zip(scan.heading, reasons or [""] * len(scan.heading), scan.on_map)
                    if m
                ]
                why = "no safe ray: " + "; ".join(bad)
            self.stopped_reason = why
            return Decision("stopped", reason=why)
        self.point = scan.point[k].copy()
        self.aim = scan.aim[k].copy()
        self.plan_origin = scan.origin.copy()
        self.stopped_reason = ""
        return Decision("follow", aim=self.aim.copy(), ray=k)

    def retry(self) -> None:
        """Forget a stop so the next update plans again (e.g. after the terrain changed)."""
        self.stopped_reason = ""
        self.point = None
