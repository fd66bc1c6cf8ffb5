"""The rover's autonomy loop without ROS: the horizon-slope scan (``planner``) whose rays the
look-ahead (``lookahead``) judges, each verdict it follows held as a promise, and what it does
when a promise breaks or no ray is safe. The path_planner node wraps ``Navigator`` (its
requests become ``traversability/request`` messages, the verdicts come back as ``Judgement``);
``mission.run_mission`` runs the same loop in process with the simulator and the look-ahead.
The promises live in ``promises``, the failure memory and the coarse route in ``recovery``.

The cycle, Sec. 4.4 with the look-ahead in it:

* Plan at rest: the rover is brought to rest, the rays are scanned from where it is and the
  look-ahead judges them from its state (``Request.blocking``; the rover is held meanwhile).
* Follow: wheel one is steered at the chosen ray's aim point exactly as the look-ahead drove
  it (the same point, the same speed goal, the simulator's own Eq. 2.5-2.6 steering). Within
  ``replan_distance`` + ``lookahead_lead`` of the intermediate point the next scan is taken
  from the re-plan point (the intermediate point less ``replan_distance`` toward the rover)
  and sent with a ``lookahead.Lead``: the look-ahead drives its rover on along the current ray
  from the rover's state now to the re-plan point and starts every candidate from its state
  there, moving. At the re-plan the best safe ray of that answer is taken without stopping.
* Promise: a verdict followed carries its predicted track (time, x, y). The rover is held to
  it at every control step: more than ``promise_deviation`` off the track, or more than
  ``promise_lag`` s behind the time the track passed its place, breaks the promise; reaching
  the next re-plan (or the goal's home radius) keeps it. A broken promise stops the rover and
  it plans again at rest, from where it is (Sec. 4.4: re-scan from the rover itself).
* Recovery: when no ray of a scan is safe, the scan is widened (``recovery_views_deg``: rays
  that turn away, then all around, which the look-ahead drives as turns toward points behind)
  before the planner gives up. Every failure the look-ahead or a broken promise found is
  remembered (``memory_radius``): a later ray that passes a remembered failure beyond the
  rover's own place is not taken, and once anything is remembered the scan is centred on a
  coarse route over the known map (``coarse_route``, around remembered failures) instead of
  the straight line to the goal, which steers the greedy horizon scan out of dead ends. The
  rover cannot drive backward (the model's speed goal is >= 0), so backing off is a turn away.
  After ``search_budget`` plans without a promise kept the planner stops and says why.
* On what the rover sees (``Navigator(sensed=...)``, an ``ElevationMap``): the scans and the
  coarse route run on the map as fused so far, each request carries the patch of it the
  look-ahead judges on, under ``unknown_cells`` ``avoid`` the rays end where seen ground ends,
  and a followed verdict that the map, seen closer, contradicts (``sight_tolerance``) is
  overturned: the rover stops and plans again (docs/perception.md).

Times are simulated seconds; positions m in the map frame; angles rad, REP-103.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import ParameterError
from .decisions import Action, Judgement, Observation, Request
from .lookahead import UNKNOWN_CELLS, Lead
from .params import check_fields, params_from_mapping, spec
from .planner import HorizonPlanner, PlannerParams, RayScan, aim_point, scan_rays
from .promises import Promise, PromiseRecord
from .recovery import FailureMemory, coarse_route, route_point
from .terrain import Terrain

__all__ = [
    "AutonomyParams",
    "Navigator",
    "AUTONOMY_FIELDS",
]

#: The numeric fields of ``AutonomyParams``: unit, what it does, allowed range.
AUTONOMY_FIELDS = {
    "lookahead_lead": spec("m", "send the next scan this far before the re-plan point", 0.0, 10.0),
    "promise_deviation": spec("m", "off the predicted track by more: the promise is broken", 0.01, 10.0),
    "promise_lag": spec("s", "behind the predicted track by more: the promise is broken", 0.1, 3600.0),
    "rest_speed": spec("m/s", "at rest below this forward speed (a plan at rest)", 0.0, 1.0),
    "memory_radius": spec("m", "a ray passing this close to a remembered failure is not taken", 0.0, 10.0),
    "search_budget": spec("plans", "plans without a promise kept before the planner stops", 1.0, 1000.0),
    "route_resolution": spec("m", "cell size of the coarse route", 0.02, 10.0),
    "route_slope_weight": spec("1", "route cost per unit slope, times the length", 0.0, 1000.0),
    "answer_timeout": spec("s", "no answer to a look-ahead within this: stop", 0.1, 36000.0),
    "direct_goal_distance": spec(
        "m", "the goal this close: the straight drive at it is judged with the rays (0: off)", 0.0, 100.0
    ),
    "map_margin": spec(
        "m", "the sensed map sent with a look-ahead reaches this far beyond its points", 0.0, 20.0
    ),
    "sight_tolerance": spec(
        "m", "the map under the leg ahead, seen closer, this far off what it was judged on: stop", 0.001, 10.0
    ),
    "lookahead_wave": spec(
        "candidates",
        "judged this many at a time, the planner's choice first, until a group holds a safe one (0: all)",
        0.0,
        10000.0,
    ),
}

#: m: on a sensed map with ``avoid``, a ray with less seen ground than this is not a candidate
#: (``Navigator._clip_to_seen``): the re-plan distance and the lead, and a little to drive.
MIN_SEEN_LEG = 0.7

#: m: each candidate's run goes on this far past the re-plan (its arrive radius is the
#: re-plan distance less this), so a verdict covers its whole leg.
LEG_OVERLAP = 0.05

#: Verdict reasons that say the terrain (not the horizon, the clock or the map) stopped a run:
#: where they happened is remembered.
_TERRAIN_REASONS = frozenset(
    ("stalled", "tipped", "side_lift", "stop_hit", "roll_limit", "pitch_limit", "slip_limit", "interference")
)


@dataclass(frozen=True)
class AutonomyParams:
    """How the planner uses the look-ahead (see the module doc; SI units, simulated s).

    lookahead: judge rays before taking one (off: the thesis's planner alone); lookahead_lead
    (m): the next scan goes out this far before the re-plan point (0: every re-plan is a plan
    at rest); promise_deviation (m) and promise_lag (s): the tolerances a followed verdict's
    track is held to; rest_speed (m/s): a plan at rest waits for the rover to go slower than
    this; recovery_views_deg: the wider scans tried, in turn, when no ray is safe (deg, each
    above the planner's view angle; 360 scans all around); memory_radius (m): remembered
    failures veto rays passing this close (0: no memory); route: centre the scan on a coarse
    route once a failure is remembered, cells of route_resolution (m), each cell's cost its
    length times (1 + route_slope_weight x its slope); search_budget: plans without a promise
    kept before it stops; answer_timeout (s): a look-ahead unanswered this long stops it;
    direct_goal_distance (m): with the goal this close to where a scan is taken, the straight
    drive at the goal (wheel one steered at it) is one more candidate, taken when judged safe.
    lookahead_wave: the look-ahead judges the candidates this many at a time in the order the
    planner would take them (the straight drive at the goal, then the rays by their Eq. 4.43
    cost, then the rays it cannot take: vetoed or off the map) and stops after the first group
    that holds a safe one (``lookahead.evaluate_candidates``'s ``wave``). The ray taken is the
    one judging every candidate gives; what is not learnt is the verdicts of the candidates
    after it: their failures are not remembered (``memory_radius``) and ``plans_changed_by_sight``
    counts only changes the judged rays show. 0 (the default) judges every candidate.
    On a sensed map (``Navigator``'s ``sensed``): unknown_cells, what a look-ahead does with
    terrain the camera has not seen (``lookahead.UNKNOWN_CELLS``: avoid, extrapolate), and
    map_margin (m), how far beyond the candidates' points the map sent with it reaches (at
    least the look-ahead's own margin); sight_tolerance (m): while a verdict is followed, the
    map under the rest of its footprint is compared, frame by frame, with the map it was
    judged on; a node now known whose height is off by more than this (plus three standard
    deviations where it was known then) overturns the verdict: the rover stops and plans again.
    """

    lookahead: bool = True
    lookahead_lead: float = 0.3
    promise_deviation: float = 0.1
    promise_lag: float = 5.0
    rest_speed: float = 0.002
    recovery_views_deg: tuple[float, ...] = (180.0, 360.0)
    memory_radius: float = 0.25
    route: bool = True
    route_resolution: float = 0.2
    route_slope_weight: float = 5.0
    search_budget: float = 12.0
    answer_timeout: float = 120.0
    direct_goal_distance: float = 4.0
    unknown_cells: str = "avoid"
    map_margin: float = 1.5
    sight_tolerance: float = 0.1
    lookahead_wave: float = 0
    source: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_fields(self, AUTONOMY_FIELDS, self.source)
        if self.lookahead_wave != int(self.lookahead_wave):
            raise ParameterError(
                "lookahead_wave", self.lookahead_wave, "must be a whole number of candidates", self.source
            )
        for name in ("lookahead", "route"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, getattr(self, name), "must be true or false", self.source)
        views = tuple(self.recovery_views_deg)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) and 5.0 <= v <= 360.0 for v in views):
            raise ParameterError(
                "recovery_views_deg",
                self.recovery_views_deg,
                "each view must be in [5, 360] deg",
                self.source,
            )
        object.__setattr__(self, "recovery_views_deg", tuple(float(v) for v in views))
        if self.unknown_cells not in UNKNOWN_CELLS:
            raise ParameterError(
                "unknown_cells", self.unknown_cells, f"one of {', '.join(UNKNOWN_CELLS)}", self.source
            )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, source: str | None = None) -> "AutonomyParams":
        names = (*AUTONOMY_FIELDS, "lookahead", "route", "recovery_views_deg", "unknown_cells")
        return params_from_mapping(cls, data, names, "autonomy", source)


class Navigator:
    """The planner's decisions (see the module doc): ``set_goal``, then ``update`` with every
    observation (at the control rate), ``answer`` with each look-ahead's judgements."""

    def __init__(
        self,
        terrain: Terrain,
        planner: PlannerParams,
        width: float,
        params: AutonomyParams | None = None,
        control_period: float = 0.1,
        sensed=None,
        footprint: tuple[float, float, float] = (0.2, 0.3, 0.4),
        hole: float = 0.06,
        edge: float = 0.24,
    ):
        self.planner = HorizonPlanner(terrain, planner, width)
        self.footprint = footprint  # half width, front, exempt (m): lookahead.footprint_extent
        self.hole = hole  # m: unseen gaps a wheel bridges (lookahead.bridged_hole)
        self.edge = edge  # m: height steps kept a node off under avoid (lookahead.edge_step)
        # what the rover has seen (a sensors.elevation_map.ElevationMap): scans run on its
        # view, look-aheads on a patch of it; None: the terrain as given
        self.sensed = sensed
        self.overturned = 0  # verdicts followed that a later look, on a map seen better, failed
        self.plans_changed = 0  # plans whose ray the map as seen at the plan before would not take
        self._plan_view: Terrain | None = None  # the map a plan was last taken on
        self._leg_view = None  # (terrain, variance) the verdict followed was judged on
        self._checked = -1  # the map revision the leg was last checked against
        self.control_period = float(control_period)  # s between updates: where a lead is looked at
        self.params = params or AutonomyParams()
        self.memory = FailureMemory(self.params.memory_radius)
        self.promises: list[PromiseRecord] = []
        self.plans = 0
        self._keys = 0
        self._reset_goal()
        self.status: tuple[str, str, bool] | None = None

    # -- goal --------------------------------------------------------------------------------
    def _reset_goal(self) -> None:
        self.phase = "idle"  # idle, rest (plan at rest), wait (its answer), follow, home, done
        self.open: Request | None = None  # the look-ahead asked for and not answered yet
        self.open_scan: RayScan | None = None
        self.open_veto: list[str] = []
        self.ahead: tuple[Request, RayScan, list[str], list[Judgement]] | None = (
            None  # answered, for the re-plan
        )
        self.promise: Promise | None = None
        self.record: PromiseRecord | None = None
        self.view_step = 0  # 0: the planner's view; k: recovery_views_deg[k - 1]
        self.since_kept = 0
        self.last_aim: tuple[float, float] | None = None
        self.recovering = ""
        self.route: np.ndarray | None = None
        self.direct = False  # following the straight drive at the goal
        self.home_best = (math.inf, 0.0)  # homing: wheel one's least distance to the goal (m), since (s)
        self.skip_home = False  # homing stalled: no homing until a leg's promise is kept

    @property
    def goal(self) -> np.ndarray | None:
        return self.planner.goal

    def set_goal(self, goal) -> None:
        """A new destination for wheel one (x, y) m; ParameterError off the map."""
        self.planner.set_goal(goal)
        self._close("broken", None, "a new goal replaced it") if self.record else None
        self._reset_goal()
        self.phase = "rest"

    def cancel(self) -> None:
        self.planner.cancel()
        self._reset_goal()

    # -- look-ahead answers ------------------------------------------------------------------
    def answer(self, key: int, judgements: Sequence[Judgement]) -> None:
        """The look-ahead's judgements of request ``key``, in its candidates' order (an answer
        to a request no longer open is ignored)."""
        if self.open is None or key != self.open.key:
            return
        req, scan, veto = self.open, self.open_scan, self.open_veto
        self.open = self.open_scan = None
        js = list(judgements)
        if len(js) != len(req.targets):
            js = [
                Judgement(False, f"the look-ahead answered {len(judgements)} verdicts for {len(req.targets)}")
            ] * len(req.targets)
        for j in js:
            if not j.ok and j.reason in _TERRAIN_REASONS and not j.lead_failed:
                if not self._on_unseen(req, j.fail_at):
                    self.memory.add(j.fail_at, j.reason)
        self.ahead = (req, scan, veto, js)

    def _on_unseen(self, req: Request, xy) -> bool:
        """Whether ``xy`` lay, for the look-ahead of ``req``, within the rover's half-width of
        ground the camera had not seen (a failure there may be the fill's, not the terrain's:
        it is not remembered)."""
        patch = req.seen
        if patch is None or xy is None:
            return False
        unknown, _ = patch.unseen(0.0, self.footprint[0])
        nx, ny = unknown.shape
        i = int(round((xy[0] - patch.origin[0]) / patch.resolution)) - patch.i0
        j = int(round((xy[1] - patch.origin[1]) / patch.resolution)) - patch.j0
        return not (0 <= i < nx and 0 <= j < ny) or bool(unknown[i, j])

    # -- the control step --------------------------------------------------------------------
    def _say(self, state: str, detail: str, error: bool = False) -> tuple[str, str, bool] | None:
        s = (state, detail, error)
        if s == self.status:
            return None
        self.status = s
        return s

    def _close(self, outcome: str, obs: Observation | None, why: str) -> None:
        rec = self.record
        if rec is None:
            return
        rec.outcome, rec.why = outcome, why
        if obs is not None:
            rec.end_t, rec.where = obs.t, (float(obs.cg[0]), float(obs.cg[1]))
        if outcome == "kept" and why != "home radius reached":  # homing itself is not yet progress
            self.since_kept = 0
            self.view_step = 0
            self.recovering = ""
        self.record = self.promise = None

    def _scan(self, origin, view_step: int) -> tuple[RayScan, list[str]]:
        """The scan from ``origin``: the planner's view (or a recovery view), centred on the goal
        or, with failures remembered, on the coarse route; and memory's vetoes of its rays."""
        p = self.params
        prm = self.planner.params
        if self.sensed is not None:
            self.planner.terrain = self.sensed.view()
        if view_step:
            prm = prm.replace(view_angle=math.radians(p.recovery_views_deg[view_step - 1]))
        toward = self.planner.goal
        if p.route and len(self.memory):
            self.route = coarse_route(
                self.planner.terrain,
                origin,
                self.planner.goal,
                p.route_resolution,
                p.route_slope_weight,
                [(x, y) for x, y, _ in self.memory.points],
                self.memory.radius,
            )
            if self.route is not None:
                toward = route_point(self.route, origin, prm.horizon)
        scan = scan_rays(self.planner.terrain, origin, toward, prm, self.planner.width)
        if self.sensed is not None and p.unknown_cells == "avoid":
            scan = self._clip_to_seen(scan)
        return scan, self.memory.veto(scan)

    def _clip_to_seen(self, scan: RayScan) -> RayScan:
        """On a sensed map with ``avoid``: each ray ends where the rover's footprint along it
        would first meet unseen ground (as the look-ahead judges it: ``SensedPatch.unseen``),
        two samples short, so that the rover drives to the edge of what it has seen and looks
        again; its point, aim and Eq. 4.43 roughness are those of that part. A ray with less
        than ``MIN_SEEN_LEG`` of seen ground is not a candidate."""
        half_width, front, exempt = self.footprint
        o = scan.origin
        S = scan.samples  # (K, n+1, 2)
        patch = self.sensed.patch(S.reshape(-1, 2), half_width + 0.1)
        unknown, _ = patch.unseen(max(self.hole, patch.resolution), half_width, self.edge)
        U = patch.resolution
        nx, ny = unknown.shape
        i = np.rint((S[..., 0] - patch.origin[0]) / U).astype(int) - patch.i0
        j = np.rint((S[..., 1] - patch.origin[1]) / U).astype(int) - patch.j0
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        unseen = ~inside | unknown[np.clip(i, 0, nx - 1), np.clip(j, 0, ny - 1)]
        s = np.hypot(S[..., 0] - o[0], S[..., 1] - o[1])
        unseen &= s > exempt
        horizon = s[:, -1]
        first = np.where(unseen.any(-1), np.argmax(unseen, -1), S.shape[1])
        # the last sample that keeps the front wheels on seen ground, two short of it
        reach = np.array([s[k, m - 1] if m > 0 else 0.0 for k, m in enumerate(first)]) - front
        full = first >= S.shape[1]
        length = np.where(full, horizon, np.maximum(reach - 2.0 * (s[:, 1] - s[:, 0]), 0.0))
        ok = scan.on_map & (full | (length >= MIN_SEEN_LEG))
        if full.all():
            return scan
        u = np.stack([np.cos(scan.heading), np.sin(scan.heading)], -1)
        point = np.where(full[:, None], scan.point, o + length[:, None] * u)
        aim = np.where(full[:, None], scan.aim, aim_point(o, point, self.planner.width))
        h = self.planner.terrain.height(S[..., 0], S[..., 1]) if ok.any() else np.zeros(s.shape)
        seg = np.abs(np.diff(h, axis=-1)) / np.maximum(np.diff(s, axis=-1), 1e-12)
        within = s[:, 1:] <= length[:, None] + 1e-9
        rough = np.where(within.any(-1), (seg * within).sum(-1) / np.maximum(within.sum(-1), 1), 0.0)
        rough = np.where(full, scan.roughness, rough)
        cost = np.where(ok, scan.cost - np.nan_to_num(scan.roughness) + rough, np.inf)
        return dataclasses.replace(
            scan, point=point, aim=aim, cost=cost, roughness=np.where(ok, rough, np.nan), on_map=ok
        )

    def _request(self, obs: Observation, scan: RayScan, veto, lead: Lead | None, blocking: bool) -> Request:
        """A look-ahead of the scan's rays (and, with the goal within direct_goal_distance of
        the scan's origin, of the straight drive at the goal: one more candidate, last)."""
        self._keys += 1
        targets, headings = scan.aim.copy(), scan.heading.copy()
        goal = self.planner.goal
        to_goal = goal - scan.origin
        prm = self.planner.params
        # a straight drive that would end where it starts (wheel one already within the
        # candidates' arrive radius) promises nothing: not asked
        w1_far = float(np.hypot(*(goal - np.asarray(obs.wheel_one, float)))) > prm.replan_distance + 0.05
        if prm.home_distance < float(np.hypot(*to_goal)) <= self.params.direct_goal_distance and (
            lead is not None or w1_far
        ):
            targets = np.vstack([targets, goal[None, :]])
            headings = np.append(headings, math.atan2(to_goal[1], to_goal[0]))
        wave = int(self.params.lookahead_wave)
        req = Request(
            self._keys,
            obs.t,
            obs.state,
            (float(obs.cg[0]), float(obs.cg[1]), float(obs.yaw)),
            targets,
            headings,
            lead,
            float(self.planner.params.speed),
            blocking,
            # a candidate's run ends a little past where the planner will re-plan: wheel one's
            # contact (the run's end) lies up to r sin(slope) from its centre (the planner's)
            max(0.01, float(self.planner.params.replan_distance) - LEG_OVERLAP),
            self._seen_for(obs, targets, lead),
            self.params.unknown_cells,
            None if self.sensed is None else (self.planner.terrain, self.sensed.variance.copy()),
            wave,
            self._judging_order(scan, veto, len(targets)) if wave else None,
        )
        self.open, self.open_scan, self.open_veto = req, scan, list(veto)
        return req

    @staticmethod
    def _judging_order(scan: RayScan, veto, count: int) -> tuple[int, ...]:
        """The candidates' indices in the order the planner would take them (``_take``): the
        straight drive at the goal (index ``count - 1`` when there is one), the rays it may take
        by cost (ties by index, as ``RayScan.best``), then the vetoed and off-map rays."""
        K = len(scan.heading)
        takeable = scan.on_map & ~np.array([bool(v) for v in veto], bool)
        cost = np.where(takeable, np.nan_to_num(scan.cost, nan=np.inf), np.inf)
        rays = np.lexsort((np.arange(K), cost, ~takeable))
        return (*range(K, count), *(int(k) for k in rays))

    def _seen_for(self, obs: Observation, targets: np.ndarray, lead: Lead | None):
        """The patch of the sensed map a look-ahead from the rover to ``targets`` reads (None on
        the terrain as given)."""
        if self.sensed is None:
            return None
        pts = [np.asarray(obs.cg, float)[None, :], np.asarray(targets, float).reshape(-1, 2)]
        if lead is not None:
            pts.append(np.array([lead.aim, lead.point], float))
        return self.sensed.patch(np.vstack(pts), self.params.map_margin)

    def _sight_contradicts(self, obs: Observation) -> str:
        """On a sensed map, once per new frame: does the map now contradict, under the rest of
        the followed verdict's footprint, the map it was judged on (``sight_tolerance``)?
        Returns why, or ''."""
        if self.sensed is None or self._leg_view is None or self.sensed.revision == self._checked:
            return ""
        self._checked = self.sensed.revision
        old, old_var = self._leg_view
        half_width, front, exempt = self.footprint
        P = np.vstack([np.asarray(obs.cg, float)[None, :], self.promise.track[self.promise.k :, 1:]])
        seg = np.diff(P, axis=0)
        L = np.hypot(seg[:, 0], seg[:, 1])
        total = float(L.sum())
        if total <= 1e-9:
            return ""
        U = old.resolution
        # the band's centre line every half node (by arc length), on to the front wheels at the
        # end, and four lines beside it across the band
        cum = np.concatenate([[0.0], np.cumsum(L)])
        at = np.linspace(0.0, total, max(2, int(math.ceil(total / (0.5 * U))) + 1))
        C = np.column_stack([np.interp(at, cum, P[:, 0]), np.interp(at, cum, P[:, 1])])
        d = np.gradient(C, axis=0)
        d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
        ahead = np.linspace(0.0, front, 8)[1:]
        C = np.vstack([C, C[-1] + ahead[:, None] * d[-1][None, :]])
        d = np.vstack([d, np.repeat(d[-1][None, :], len(ahead), 0)])
        normal = np.column_stack([-d[:, 1], d[:, 0]])
        across = np.linspace(-half_width, half_width, 5)
        S = (C[:, None, :] + across[None, :, None] * normal[:, None, :]).reshape(-1, 2)
        S = S[np.hypot(S[:, 0] - obs.cg[0], S[:, 1] - obs.cg[1]) > exempt]
        if not len(S):
            return ""
        new = self.sensed.view()
        x0, y0 = new.lattice[:2]
        known = self.sensed.known
        nx, ny = known.shape
        i = np.clip(np.rint((S[:, 0] - x0) / U).astype(int), 0, nx - 1)
        j = np.clip(np.rint((S[:, 1] - y0) / U).astype(int), 0, ny - 1)
        was = old_var[i, j]
        tol = self.params.sight_tolerance + 3.0 * np.sqrt(np.where(np.isfinite(was), was, 0.0))
        dh = np.abs(new.height(S[:, 0], S[:, 1]) - old.height(S[:, 0], S[:, 1]))
        bad = known[i, j] & (dh > tol)
        if not bad.any():
            return ""
        k = int(np.argmax(np.where(bad, dh, -1.0)))
        return (
            f"the terrain ahead, seen closer, is {dh[k]:.2f} m off the map its verdict was judged on "
            f"at ({S[k, 0]:.2f}, {S[k, 1]:.2f})"
        )

    def _count_sight(self, scan: RayScan, safe: np.ndarray, k: int | None) -> None:
        """On a sensed map: was the ray taken (``k``) one the scan would not have taken on the map
        as it was at the plan before (the same rays, the same verdicts)? Counted in
        ``plans_changed``."""
        if self.sensed is None:
            return
        before, self._plan_view = self._plan_view, self.planner.terrain
        if before is None or before is self.planner.terrain or k is None:
            return
        # the same rays' Eq. 4.43 roughness on the map as it was; the central tendency term kept
        xs, ys = scan.samples[..., 0], scan.samples[..., 1]
        h = before.height(
            np.where(scan.on_map[:, None], xs, scan.origin[0]),
            np.where(scan.on_map[:, None], ys, scan.origin[1]),
        )
        step = np.maximum(np.hypot(*np.diff(scan.samples, axis=1).transpose(2, 0, 1)), 1e-12)
        old = np.abs(np.diff(h, axis=-1) / step).mean(-1)
        cost = np.where(safe & scan.on_map, scan.cost - scan.roughness + old, np.inf)
        if np.isfinite(cost).any() and int(np.argmin(cost)) != k:
            self.plans_changed += 1

    def _take(self, obs: Observation, req: Request, scan: RayScan, veto, js: list[Judgement]) -> Action:
        """Choose from an answered scan (or stop/recover); the rover is at the scan's start."""
        p = self.params
        direct = None
        if len(js) == len(scan.heading) + 1:  # the straight drive at the goal, judged last
            direct, js = js[-1], js[:-1]
        safe = np.array([j.ok and not v for j, v in zip(js, veto)], bool) & scan.on_map
        reasons = [v or j.reason for j, v in zip(js, veto)]
        k = scan.best(safe)
        self.plans += 1
        self.since_kept += 1
        self._count_sight(scan, safe, k)
        if direct is not None and direct.ok and direct.track is not None:
            return self._take_direct(obs, req, scan, safe, direct)
        if k is None:
            if js and all(j.lead_failed for j in js):
                why = next((j.reason for j in js), "failed")
                self.memory.add(obs.cg, f"{why} on the way to the re-plan point")
            if self.since_kept >= p.search_budget:
                return self._stop(
                    obs, scan, safe, reasons, f"within the search budget of {p.search_budget:g} plans"
                )
            if req.blocking and self.view_step >= len(p.recovery_views_deg):
                return self._stop(obs, scan, safe, reasons, "in every view")
            if req.blocking:
                self.view_step += 1
                self.recovering = (
                    f"no safe ray in the {math.degrees(scan.heading[-1] - scan.heading[0]):.0f} deg view: "
                    f"scanning {p.recovery_views_deg[self.view_step - 1]:g} deg"
                )
            else:
                self.recovering = "no safe ray from the re-plan point: planning again at rest"
            self.phase = "rest"
            return Action(aim=None, status=self._say("recovering", self.recovering), taken=(scan, None, safe))
        detail = (
            f"ray {math.degrees(scan.heading[k]):.0f} deg to "
            f"({scan.point[k][0]:.2f}, {scan.point[k][1]:.2f}), plan {self.plans}"
        )
        return self._follow(
            obs, req, scan, safe, js[k], scan.point[k], scan.aim[k], scan.heading[k], k, detail
        )

    def _take_direct(self, obs: Observation, req: Request, scan: RayScan, safe, j: Judgement) -> Action:
        """Follow the straight drive at the goal the look-ahead judged safe (homing takes over
        within home_distance)."""
        goal = self.planner.goal
        detail = f"the straight drive to the goal ({goal[0]:.2f}, {goal[1]:.2f}), plan {self.plans}"
        return self._follow(obs, req, scan, safe, j, goal, goal, req.headings[-1], None, detail)

    def _follow(self, obs, req, scan, safe, j: Judgement, point, aim, heading, k, detail) -> Action:
        """Follow the candidate judged ``j``: wheel one steered at ``aim`` toward ``point`` (a
        ray's, or the goal's for the straight drive, ``k`` None), its track held as a promise."""
        p, pl = self.params, self.planner
        self.direct = k is None
        self._leg_view, self._checked = req.view, -1
        pl.point, pl.aim = np.array(point, float), np.array(aim, float)
        pl.plan_origin = scan.origin.copy()
        pl.stopped_reason = ""
        delay = obs.t - req.t if req.blocking else 0.0
        self.promise = self.record = None
        if j.track is not None:  # no track (the thesis's planner alone): nothing promised
            self.promise = Promise(j.track, p.promise_deviation, p.promise_lag, delay)
            self.record = PromiseRecord(
                self.plans,
                float(heading),
                obs.t,
                (float(obs.cg[0]), float(obs.cg[1])),
                unknown_fraction=j.unknown_fraction,
                uncertain_fraction=j.uncertain_fraction,
            )
            self.promises.append(self.record)
        self.phase = "follow"
        if self.direct:
            self.home_best = (math.inf, obs.t)
        self.last_aim = (float(pl.aim[0]), float(pl.aim[1]))
        if self.recovering:
            detail += f" ({self.recovering})"
        return Action(
            pl.speed_goal(obs.wheel_one),
            self.last_aim,
            status=self._say("following", detail),
            taken=(scan, k, safe),
        )

    def _stop(self, obs, scan, safe, reasons, budget: str) -> Action:
        if not scan.on_map.any():
            why = (
                "every ray of the scan leaves the map (reduce the view angle or horizon, or move the "
                "goal inward)"
            )
        else:
            bad = [
                f"{math.degrees(h):.0f} deg: {r}" for h, r, m in zip(scan.heading, reasons, scan.on_map) if m
            ]
            why = f"no safe ray {budget} from ({obs.cg[0]:.2f}, {obs.cg[1]:.2f}): " + "; ".join(bad)
        self.planner.stopped_reason = why
        self.phase = "done"
        return Action(aim=None, status=self._say("stopped", why, True), taken=(scan, None, safe))

    def update(self, obs: Observation) -> Action:
        """The decision at one control step (see the module doc): arrived, a promise broken,
        homing, planning at rest, waiting for an answer, or following the ray."""
        pl = self.planner
        if pl.goal is None:
            if pl.arrived:
                return Action(status=self._say("arrived", self._arrived_text()))
            return Action(status=self._say("idle", ""))
        cg = np.asarray(obs.cg, float)
        w1 = np.asarray(obs.wheel_one, float)
        act = self._arrival(obs, w1)
        if act is None:
            act = self._broken(obs, cg)
        if act is None:
            act = self._homing(obs, cg, w1)
        if act is not None:
            return act
        if self.phase == "rest":
            return self._plan_at_rest(obs)
        if self.phase == "wait":
            if self.ahead is not None:
                req, scan, veto, js = self.ahead
                self.ahead = None
                return self._take(obs, req, scan, veto, js)
            return Action(aim=None)
        return self._following(obs, cg, w1)

    def _arrival(self, obs: Observation, w1: np.ndarray) -> Action | None:
        """Wheel one within the arrive distance of the goal: arrived (the promise kept)."""
        pl = self.planner
        if np.hypot(*(w1 - pl.goal)) < pl.params.arrive_distance:
            self._close("kept", obs, "arrived")
            pl.arrived, pl.arrived_at, pl.goal = True, w1.copy(), None
            self.phase = "done"
            return Action(status=self._say("arrived", self._arrived_text()))
        if self.phase == "done":
            return Action(status=None)
        return None

    def _broken(self, obs: Observation, cg: np.ndarray) -> Action | None:
        """No answer in time, or the promise followed broken (off its track or behind it,
        overturned by what the rover sees, or the next leg's look-ahead failed on the way to
        the re-plan point): stop, and plan again at rest."""
        pl, p = self.planner, self.params
        if self.open is not None and obs.t - self.open.t > p.answer_timeout:
            self.open = None
            pl.stopped_reason = "no answer from the traversability node"
            self.phase = "done"
            return Action(
                status=self._say(
                    "stopped", f"no answer from the traversability node within {p.answer_timeout:g} s", True
                )
            )
        if self.phase == "follow" and self.promise is not None:
            why, dist, lag = self.promise.check(obs.t, cg)
            rec = self.record
            if not self.promise.done:  # past the track's end the next leg's look-ahead holds
                rec.deviation, rec.lag = max(rec.deviation, dist), max(rec.lag, lag)
            if why:
                self._close("broken", obs, why)
                self.memory.add(obs.cg, "broken promise")
                self.recovering = f"promise of plan {rec.plan} broken at ({cg[0]:.2f}, {cg[1]:.2f}): {why}"
                self.phase = "rest"
                self.ahead = None
                self.open = None
                return Action(aim=None, status=self._say("recovering", self.recovering, True))
        if self.phase == "follow" and self.promise is not None:
            why = self._sight_contradicts(obs)
            if why:
                rec = self.record
                self._close("broken", obs, why)
                self.overturned += 1
                self.recovering = f"verdict of plan {rec.plan if rec else self.plans} overturned: {why}"
                self.phase, self.ahead, self.open = "rest", None, None
                return Action(aim=None, status=self._say("recovering", self.recovering, True))
        if self.phase == "follow" and self.ahead is not None and not self.ahead[0].blocking:
            js = self.ahead[3]
            if js and all(j.lead_failed for j in js):
                # the look-ahead drove on along this ray and failed before the re-plan point
                why = f"the look-ahead of the next leg {js[0].reason} on the way to the re-plan point"
                if self.sensed is not None:
                    self.overturned += 1
                self.memory.add(js[0].fail_at, js[0].reason)
                rec = self.record
                self._close("broken", obs, why)
                self.recovering = f"promise of plan {rec.plan if rec else self.plans} broken: {why}"
                self.phase, self.ahead = "rest", None
                return Action(aim=None, status=self._say("recovering", self.recovering, True))
        return None

    def _homing(self, obs: Observation, cg: np.ndarray, w1: np.ndarray) -> Action | None:
        """Within the home radius of the goal (or not scanning): wheel one driven at the goal."""
        pl = self.planner
        near = not pl.params.scanning or np.hypot(*(cg - pl.goal)) < pl.params.home_distance
        if self.phase == "home" or (self.phase == "follow" and near and not self.skip_home):
            if self.phase == "follow":
                self._close("kept", obs, "home radius reached")
                self.home_best = (math.inf, obs.t)
            self.phase = "home"
            self.last_aim = (float(pl.goal[0]), float(pl.goal[1]))
            stalled = self._no_progress(obs, w1, "homing")
            if stalled is not None:
                return stalled
            return Action(
                pl.speed_goal(w1),
                self.last_aim,
                status=self._say("homing", f"wheel one on the goal ({pl.goal[0]:.2f}, {pl.goal[1]:.2f})"),
            )
        return None

    def _following(self, obs: Observation, cg: np.ndarray, w1: np.ndarray) -> Action:
        """Following the ray: on to the re-plan point, the next scan sent ahead of it."""
        pl, p = self.planner, self.params
        if not p.lookahead:
            if np.hypot(*(cg - pl.point)) < pl.params.replan_distance:
                return self._plan_at_rest(obs)
            return Action(pl.speed_goal(w1), self.last_aim)
        # the re-plan: wheel one within replan_distance of its aim point, where each candidate's
        # look-ahead run ended (its arrive_radius), so the verdict covered the whole leg
        if self.direct:  # the straight drive at the goal: on until homing (or a broken promise)
            if self.promise is None or self.promise.done:  # past its track: held to progress
                stalled = self._no_progress(obs, w1, "the straight drive to the goal")
                if stalled is not None:
                    return stalled
            return Action(pl.speed_goal(w1), self.last_aim)
        to_point = float(np.hypot(*(w1 - pl.aim)))
        if pl.params.replan_every > 0 and np.hypot(*(cg - pl.plan_origin)) >= pl.params.replan_every:
            self._close("kept", obs, "re-plan interval")
            self.phase = "rest"
            return Action(aim=None)
        if to_point < pl.params.replan_distance:
            if self.ahead is not None:
                req, scan, veto, js = self.ahead
                self.ahead = None
                start = next((j.track[0, 1:] for j in js if j.track is not None), None)
                if start is None or np.hypot(*(start - cg)) <= p.promise_deviation:
                    self._close("kept", obs, "re-plan point reached")
                    self.skip_home = False
                    return self._take(obs, req, scan, veto, js)
                self._close(
                    "broken", obs, f"re-plan point {np.hypot(*(start - cg)):.3f} m from the predicted one"
                )
            else:
                self._close("kept", obs, "re-plan point reached (no look-ahead of the next leg in time)")
                self.skip_home = False
            self.open = None
            self.phase = "rest"
            return Action(aim=None, status=self._say("planning", "waiting for the rover to come to rest"))
        return Action(pl.speed_goal(w1), self.last_aim, request=self._lead_request(obs, cg, w1))

    def _lead_request(self, obs: Observation, cg: np.ndarray, w1: np.ndarray) -> Request | None:
        """The next scan, sent ``lookahead_lead`` before the re-plan point, or None."""
        pl, p = self.planner, self.params
        request = None
        to_point = float(np.hypot(*(w1 - pl.aim)))
        if (
            p.lookahead_lead > 0
            and self.open is None
            and self.ahead is None
            and to_point < pl.params.replan_distance + p.lookahead_lead
        ):
            # the next scan from where the centre of gravity will be at the re-plan: wheel one
            # replan_distance short of its aim, the centre of gravity as far behind as now
            d = pl.aim - w1
            u = d / max(float(np.hypot(*d)), 1e-9)
            replan_at = cg + (float(np.hypot(*d)) - pl.params.replan_distance) * u
            scan, veto = self._scan(replan_at, 0)
            if scan.on_map.any():
                phase = 0.0 if obs.state_t is None else min(max(obs.t - obs.state_t, 0.0), 60.0)
                lead = Lead(
                    (float(pl.aim[0]), float(pl.aim[1])),
                    (float(pl.aim[0]), float(pl.aim[1])),
                    float(pl.params.replan_distance),
                    self.control_period,  # looked at where this planner looks: at its updates
                    phase,
                )
                request = self._request(obs, scan, veto, lead, blocking=False)
        return request

    def _no_progress(self, obs: Observation, w1: np.ndarray, what: str) -> Action | None:
        """Beyond a promise (homing, the end of the straight drive) the rover is held to
        progress: wheel one 1 cm nearer the goal within promise_lag, else it plans again at rest
        (the place remembered, no homing until a leg's promise is kept)."""
        p = self.params
        to_goal = float(np.hypot(*(w1 - self.planner.goal)))
        best, since = self.home_best
        if to_goal < best - 0.01:
            self.home_best = (to_goal, obs.t)
            return None
        if obs.t - since <= p.promise_lag:
            return None
        self._close("broken", obs, f"{what} made no progress for {p.promise_lag:g} s")
        self.memory.add(obs.cg, "stalled")
        self.skip_home, self.direct = True, False
        self.home_best = (math.inf, obs.t)
        self.recovering = (
            f"{what} made no progress for {p.promise_lag:g} s at ({obs.cg[0]:.2f}, {obs.cg[1]:.2f})"
        )
        self.phase, self.since_kept = "rest", self.since_kept + 1
        return Action(aim=None, status=self._say("recovering", self.recovering, True))

    def give_up(self, why: str) -> None:
        """Stop pursuing the goal (the caller says why on its status): the open promise is
        broken, nothing more is asked."""
        self._close("broken", None, why)
        self.planner.stopped_reason = why
        self.open = self.ahead = None
        self.phase = "done"

    def _plan_at_rest(self, obs: Observation) -> Action:
        """Hold the rover until it is at rest, then scan from where it is and ask."""
        p = self.params
        if p.lookahead and abs(obs.speed) > p.rest_speed:
            return Action(aim=None, status=None)
        scan, veto = self._scan(obs.cg, self.view_step)
        if not scan.on_map.any() or not p.lookahead:
            js = [Judgement(True, "ok")] * len(scan.heading)
            req = Request(0, obs.t, None, (*obs.cg, obs.yaw), scan.aim, scan.heading, None, 0.0, True)
            return self._take(obs, req, scan, veto, js)
        req = self._request(obs, scan, veto, None, blocking=True)
        self.phase = "wait"
        state = "recovering" if self.recovering else "planning"
        detail = self.recovering or f"{len(scan.heading)} rays sent to the look-ahead"
        return Action(aim=None, request=req, status=self._say(state, detail))

    def _arrived_text(self) -> str:
        at = self.planner.arrived_at
        return f"wheel one at ({at[0]:.3f}, {at[1]:.3f}) after {self.plans} plans"

    # -- figures -------------------------------------------------------------------------------
    def promise_counts(self) -> dict[str, Any]:
        kept = sum(r.outcome == "kept" for r in self.promises)
        broken = [r for r in self.promises if r.outcome == "broken"]
        out = {
            "promises_kept": kept,
            "promises_broken": len(broken),
            "promises_open": sum(r.outcome == "open" for r in self.promises),
            "broken": [r.as_dict() for r in broken],
        }
        if self.sensed is not None:
            out.update(self.perception_counts())
        return out

    def perception_counts(self) -> dict[str, Any]:
        """On a sensed map: verdicts overturned by a closer look, plans the new sight changed,
        and the followed verdicts' largest and mean unknown and uncertain fractions."""
        unk = [r.unknown_fraction for r in self.promises]
        unc = [r.uncertain_fraction for r in self.promises]
        return {
            "verdicts_overturned": self.overturned,
            "plans_changed_by_sight": self.plans_changed,
            "followed_unknown_max": round(max(unk, default=0.0), 4),
            "followed_unknown_mean": round(float(np.mean(unk)) if unk else 0.0, 4),
            "followed_uncertain_max": round(max(unc, default=0.0), 4),
        }

    def quiet_time(self, obs: Observation, speed_bound: float) -> float:
        """Simulated seconds during which no decision can change while the rover moves at most
        ``speed_bound`` m/s (0 while anything is waited for or the speed goal changes)."""
        pl, p = self.planner, self.params
        if self.phase != "follow" or self.open is not None or pl.point is None or pl.goal is None:
            return 0.0
        cg = np.asarray(obs.cg, float)
        w1 = np.asarray(obs.wheel_one, float)
        prm = pl.params
        to_point = float(np.hypot(*((w1 - pl.aim) if p.lookahead else (cg - pl.point))))
        w1_to_goal = float(np.hypot(*(w1 - pl.goal)))
        margins = [
            to_point - prm.replan_distance,
            float(np.hypot(*(cg - pl.goal))) - prm.home_distance,
            w1_to_goal - max(prm.arrive_distance, prm.approach_distance),
        ]
        if p.lookahead and p.lookahead_lead > 0 and self.ahead is None:
            margins.append(to_point - prm.replan_distance - p.lookahead_lead)
        if prm.replan_every > 0 and pl.plan_origin is not None:
            margins.append(prm.replan_every - float(np.hypot(*(cg - pl.plan_origin))))
        seconds = min(margins) / max(speed_bound, 1e-9)
        if self.promise is not None and not self.promise.done:
            dist, lag = self.promise.measure(obs.t, cg)
            off, behind = self.promise.margin(dist, lag)
            # the distance off the track grows at most at the speed bound, the lag at 1 s a second
            seconds = min(seconds, off / max(speed_bound, 1e-9), behind)
        if self.direct:  # past its promise's track the straight drive is held to progress
            pr, (best, since), v = self.promise, self.home_best, max(speed_bound, 1e-9)
            if pr is not None and not pr.done:  # until it can pass the track's end
                return max(0.0, min(seconds, pr.to_end(cg) / v))
            gain = w1_to_goal - (best - 0.01)  # _no_progress: 1 cm nearer
            seconds = min(seconds, gain / v, since + p.promise_lag - obs.t)  # or promise_lag on
        return max(0.0, seconds)
