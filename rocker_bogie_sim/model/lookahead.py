"""Traversability by look-ahead simulation (thesis Sec. 1.1: simulate the terrain ahead before
driving it).

``evaluate_candidates`` places K copies of the rover at its current pose on the terrain the
camera sees (the map cropped to the horizon plus a margin), drives each toward one candidate
point with the batched quasi-static simulator (wheel one aimed by Eq. 2.5-2.6, the others by
quasi-Ackerman steering) and reports for each whether it got there and, if not, why. With a
``Lead`` the candidates start from the state the rover will have when it takes one of them:
one rover first drives on along the ray it is on to the re-plan point, and every candidate
goes on from its state there, moving. The reasons a candidate fails: stalled,
tipped, one side's wheels off the ground, a mechanical stop hit, roll, pitch or lateral slip
beyond a limit, leaving the seen terrain, or out of time. ``cost_grid`` turns the runs into a
traversability cost grid (0 free .. 100 lethal, -1 unknown), as Nav2 costmaps are.
``ComputeLatency`` is the onboard computer's time to answer a look-ahead, in simulated time.

All positions m in the map frame, angles rad (REP-103), time s, energy J.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any, Mapping

import numpy as np

from ..errors import ParameterError
from .params import ControllerParams, VehicleParams, check_fields, params_from_mapping, spec
from .simulator import (
    HALT_REASONS,
    NO_PLACEMENT,
    OFF_MAP,
    REACHED,
    RUNNING,
    STALLED,
    STATUS,
    TIMEOUT,
    TIPPED,
    Simulator,
)
from .terrain import Terrain

__all__ = [
    "LookaheadParams",
    "Verdict",
    "LookaheadResult",
    "evaluate_candidates",
    "cost_grid",
    "REASONS",
    "NOT_EVALUATED",
    "ComputeLatency",
    "FLIGHT_COMPUTERS",
    "Lead",
    "UNKNOWN_CELLS",
    "footprint_extent",
    "bridged_hole",
    "edge_step",
]

#: Why a candidate is not traversable (``Verdict.reason``); "ok" when it is.
REASONS = (
    "ok",
    "stalled",
    "tipped",
    "side_lift",
    "stop_hit",
    "roll_limit",
    "pitch_limit",
    "slip_limit",
    "interference",
    "beyond_horizon",
    "timeout",
    "no_placement",
    "unknown_terrain",
    "not_evaluated",
)
#: The reason of a candidate a look-ahead in waves did not run (``evaluate_candidates``).
NOT_EVALUATED = "not_evaluated"

#: What the look-ahead does with terrain the camera has not seen (``evaluate_candidates``'s
#: ``sensed``): ``avoid`` fails a candidate whose footprint crosses it (``unknown_terrain``),
#: ``extrapolate`` judges it on the filled heights and reports how much it was.
UNKNOWN_CELLS = ("avoid", "extrapolate")

_FIELDS = {
    "max_time": spec("s", "simulated time per candidate", 1.0, 3600.0),
    "arrive_radius": spec("m", "wheel one this close to the candidate point: got there", 0.01, 5.0),
    "margin": spec("m", "terrain kept beyond the candidates", 0.0, 20.0),
    "max_roll": spec("rad", "largest body roll", 0.0, 1.6),
    "max_pitch": spec("rad", "largest body pitch", 0.0, 1.6),
    "max_slip": spec("m", "largest lateral slip over a run", 0.0, 100.0),
    "speed": spec("m/s", "forward-speed goal", 0.0, 5.0),
    "rest_stall_time": spec(
        "s", "at rest with the traction at its limit this long: stalled (0: off)", 0.0, 3600.0
    ),
    "refine_step": spec(
        "s", "a step that changed the run abruptly is retaken in steps of at most this (0: off)", 0.0, 10.0
    ),
    "refine_force": spec(
        "1", "abrupt: a wheel's contact force changed by this times the mean load m_t g / 6", 0.0, 100.0
    ),
    "stall_rests": spec(
        "rests", "stopped by the traction limit this many times without progress: stalled (0: off)", 0.0, 1e6
    ),
    "joint_tolerance": spec(
        "N m",
        "hinge and roll moment tolerance of the look-ahead rovers' quasi-static adjustment",
        0.001,
        1.0,
    ),
}


@dataclass(frozen=True)
class LookaheadParams:
    """Limits of a look-ahead run.

    max_time: simulated time per candidate (s); arrive_radius: wheel one this close to the
    candidate point ends the run as a success (m; the planner's 0.3 m re-plan distance);
    margin: terrain kept beyond the farthest candidate point (m); max_roll / max_pitch: body
    attitude limits (rad); max_slip: lateral slip of the centre of gravity over the run (m);
    allow_stop_hit / allow_side_lift / allow_interference: whether a stop hit, one side lifting
    off, or the body or a link touching the terrain (``interference``) is tolerated;
    speed: forward-speed goal (m/s); rest_stall_time: a rover at rest with its traction at its
    limit (no allocation moves it, ``traction.optimal_split_into``) for this long is stalled
    (s; 0: only the controller's stall_time without progress counts), which ends most stalled
    candidates seconds earlier; stall_rests: a rover stopped this many times by its traction
    limit (it came to a stalled rest, ``motion.stall_rest_of``: rolled back against its
    command or stopped) without the controller's stall_distance of progress in between is
    stalled (0: off). A rover that cannot climb an obstacle rocks against it, pushing up,
    rolling back and pushing again, and is otherwise judged only after the controller's
    stall_time (10 s); those bounces are also the look-ahead's most expensive steps.
    refine_step: with a base time step coarser than this (s; 0: off), a step that changed the
    run abruptly (its status or a limit, the settle failing, or a wheel's contact force by more
    than refine_force times the mean wheel load m_t g / 6: a wheel dropping over an edge or
    meeting a face) is retaken from its start in equal steps of at most refine_step, so coarse
    steps cross the smooth terrain and fine ones the events that decide a verdict. (The
    lateral slip summed over a run grows with the step, a dt^2 term per step: at 0.2 s steps
    it reads larger than at 0.05 s, 0.200 against 0.144 m on hill_one_side at 0.15 m.)
    joint_tolerance: the look-ahead rovers' settle tolerance (N m; the vertical force at rest
    within ten times this, N), the thesis's 0.1 N m for the quasi-static adjustment (Sec.
    4.3) where the simulator solves to the controller's 0.01 N m. A looser tolerance takes
    fewer settle iterations; benchmarks/lookahead.py measures the verdicts against fine steps
    at the simulator's tolerance (docs/performance.md).
    """

    max_time: float = 90.0
    arrive_radius: float = 0.3
    margin: float = 1.0
    max_roll: float = 0.5
    max_pitch: float = 0.6
    max_slip: float = 0.25
    speed: float = 0.05
    rest_stall_time: float = 1.0
    stall_rests: float = 2.0
    refine_step: float = 0.05
    refine_force: float = 1.0
    joint_tolerance: float = 0.1
    allow_stop_hit: bool = True
    allow_side_lift: bool = False
    allow_interference: bool = False
    source: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_fields(self, _FIELDS, self.source)
        for name in ("allow_stop_hit", "allow_side_lift", "allow_interference"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, getattr(self, name), "must be true or false", self.source)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, source: str | None = None) -> "LookaheadParams":
        return params_from_mapping(
            cls,
            data,
            (*_FIELDS, "allow_stop_hit", "allow_side_lift", "allow_interference"),
            "look-ahead",
            source,
        )


@dataclass(frozen=True)
class Lead:
    """The drive before the candidates: wheel one aimed at ``aim`` (x, y, m; the ray the rover
    is on) until wheel one's centre is within ``radius`` (m) of ``point`` (x, y, m; the same
    aim point, where the planner takes its next ray, Sec. 4.4: the criterion by which every
    candidate's run ends too, ``LookaheadParams.arrive_radius``). With ``period`` (s) > 0 that
    is looked at only where the planner looks, at its control steps: ``phase`` + k ``period``
    s after the state the look-ahead starts from (k = 0, 1, ...), the rover's state then being
    its state after the whole model steps that end by that time."""

    aim: tuple[float, float]
    point: tuple[float, float]
    radius: float
    period: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        if len(self.aim) != 2 or len(self.point) != 2:
            raise ParameterError("lead", self, "aim and point must be (x, y) in m")
        if not all(map(math.isfinite, (*self.aim, *self.point, self.radius, self.period, self.phase))):
            raise ParameterError("lead", self, "aim, point, radius, period and phase must be finite")
        if not 0.0 < self.radius <= 10.0:
            raise ParameterError("lead radius", self.radius, "must be in (0, 10] m")
        if not 0.0 <= self.period <= 60.0:
            raise ParameterError("lead period", self.period, "must be in [0, 60] s")
        if not 0.0 <= self.phase <= 60.0:
            raise ParameterError("lead phase", self.phase, "must be in [0, 60] s")


@dataclass(frozen=True)
class ComputeLatency:
    """How long the rover's onboard computer takes to answer a look-ahead, in simulated time:
    ``fixed`` s (taking the picture, building the terrain model, handing the answer over) plus
    ``per_rover_step`` s for every rover-step the look-ahead evaluates
    (``LookaheadResult.rover_steps``, which depends only on the request, so the latency is
    deterministic). Both 0: the answer takes effect at the instant of the request.
    ``FLIGHT_COMPUTERS`` has presets."""

    fixed: float = 0.0
    per_rover_step: float = 0.0

    def __post_init__(self) -> None:
        for name, hi in (("fixed", 3600.0), ("per_rover_step", 10.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v <= hi):
                raise ParameterError(f"latency {name}", v, f"must be a number of s in [0, {hi:g}]")

    def of(self, rover_steps: int) -> float:
        """The latency of a look-ahead of ``rover_steps`` rover-steps, s."""
        return self.fixed + self.per_rover_step * int(rover_steps)


#: Onboard computers (``ComputeLatency`` presets). ``instant``: no latency. ``rad750``: a
#: radiation-hardened 200 MHz PowerPC 750 of the kind Mars rovers fly, taken (an assumption,
#: not a measurement) as about a hundred times slower per rover-step than one core of the
#: 2-core machine of docs/performance.md (about 90 us a rover-step there: 22,000 rover-steps/s
#: on two cores on mars_random), so 10 ms a rover-step, plus 1 s to take and model the picture.
FLIGHT_COMPUTERS = {
    "instant": ComputeLatency(0.0, 0.0),
    "rad750": ComputeLatency(1.0, 0.01),
}


@dataclass(frozen=True)
class Verdict:
    """One candidate's outcome. ``steering_max`` (6,) the largest |steering angle| per wheel
    (rad); ``path`` (T, 2) the centre of gravity's track (m) and ``path_time`` (T,) the rover's
    time along it (s from the look-ahead's start; with a ``Lead`` the track begins where the
    lead ended, ``lead_time`` s after the start); ``fail_at`` (2,) where it failed;
    ``lead_failed``: the rover failed on the lead, before the candidate began;
    ``unknown_fraction`` and ``uncertain_fraction`` (0..1): how much of the run's footprint
    lay over terrain the camera had not seen, or had seen with a height uncertain by more
    than the map's ``uncertain_sigma`` (0 on a terrain given in full)."""

    ok: bool
    reason: str
    time: float
    energy: float
    distance: float
    max_roll: float
    max_pitch: float
    slip: float
    steering_max: np.ndarray
    final_distance: float
    path: np.ndarray
    attitude: np.ndarray  # (T,) max(|roll|/max_roll, |pitch|/max_pitch) along the path
    fail_at: np.ndarray | None = None
    path_time: np.ndarray | None = None
    lead_time: float = 0.0
    lead_failed: bool = False
    unknown_fraction: float = 0.0
    uncertain_fraction: float = 0.0

    @classmethod
    def unrun(cls, reason: str, target, unknown_fraction: float = 0.0) -> "Verdict":
        """The verdict of a candidate judged without a run (off the map, nothing seen), failed
        at its ``target`` (x, y) m."""
        return cls(
            False,
            reason,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            np.zeros(6),
            math.inf,
            np.zeros((0, 2)),
            np.zeros(0),
            np.asarray(target, float).copy(),
            unknown_fraction=unknown_fraction,
        )

    def summary(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "reason": self.reason,
            "time_s": self.time,
            "energy_J": self.energy,
            "distance_m": self.distance,
            "max_roll_rad": self.max_roll,
            "max_pitch_rad": self.max_pitch,
            "lateral_slip_m": self.slip,
            "final_distance_m": self.final_distance,
            "max_steering_rad": [float(v) for v in self.steering_max],
            "lead_time_s": self.lead_time,
            "unknown_fraction": self.unknown_fraction,
            "uncertain_fraction": self.uncertain_fraction,
        }

    def track(self, every: float = 1.0) -> list[tuple[float, float, float]]:
        """The predicted track, (time s from the look-ahead's start, x m, y m) about every
        ``every`` simulated seconds, with its first and last point."""
        if self.path_time is None or not self.path.size:
            return []
        out, next_t = [], -math.inf
        for k, (t, (x, y)) in enumerate(zip(self.path_time, self.path)):
            if t >= next_t or k == len(self.path) - 1:
                out.append((float(t), float(x), float(y)))
                next_t = t + every
        return out


@dataclass(frozen=True)
class LookaheadResult:
    verdicts: list[Verdict]
    window: tuple[float, float, float, float]  # the terrain seen: x_min, x_max, y_min, y_max (m)
    steps: int
    rover_steps: int
    refined_steps: int = 0  # base steps retaken in refined steps (``LookaheadParams.refine_step``)


def _drive_lead(sim: Simulator, lead: Lead, limit: float) -> None:
    """Step rover 0 (aimed at ``lead.aim``) until wheel one's centre is within the lead's
    radius of its point (looked at after every step, or at the lead's control steps), it stops
    running, or ``limit`` s have passed (it is then halted)."""
    px, py = lead.point
    r2 = lead.radius**2
    k = 0
    st = sim.kernel_arrays["state"]  # plain: a field read costs a fraction of the recarray's
    steps0 = int(st["steps"][0])
    while st["status"][0] == RUNNING:
        # as the planner has it, from the pose and joints: the kernels' kinematics once they
        # have stepped (``kin_record``, bit for bit ``kin``), before that the state as given
        fresh = int(st["steps"][0]) != steps0
        x, y = (sim.kin_record[0]["centres"] if fresh else sim.kin.wheel_centres[0])[0, :2]
        if (x - px) ** 2 + (y - py) ** 2 <= r2:
            return
        if float(st["time"][0]) >= limit:
            sim.halt([0])
            return
        if lead.period > 0:
            sim.step_until(lead.phase + k * lead.period)
            k += 1
        else:
            sim.step()


def _seen_terrain(terrain: Terrain, start: np.ndarray, targets: np.ndarray, margin: float) -> Terrain:
    pts = np.vstack([start[None, :], targets])
    lo = pts.min(0) - margin
    hi = pts.max(0) + margin
    return terrain.crop(lo[0], hi[0], lo[1], hi[1])


def evaluate_candidates(
    vehicle: VehicleParams,
    terrain: Terrain,
    start,
    targets,
    params: LookaheadParams | None = None,
    controller: ControllerParams | None = None,
    threads: int | None = None,
    record_every: int = 1,
    lead: Lead | None = None,
    initial: np.ndarray | None = None,
    sensed=None,
    unknown_cells: str = "avoid",
    wave: int = 0,
    order=None,
) -> LookaheadResult:
    """Simulate the rover from rest at ``start`` (x, y, yaw: m, m, rad) toward each of the K
    ``targets`` (K, 2) m at once, and judge each run (see the module doc). With ``lead`` one
    rover first drives the lead (the ray it is on, to the re-plan point: from rest, with the
    start-up acceleration of Eq. 3.12, so it is moving at its speed by then) and every
    candidate starts from its state there; a failure on the lead fails every candidate
    (``Verdict.lead_failed``), and each verdict's time and energy count the lead too.
    ``initial``: the rover's own state (one ``rover_state.ROVER_T`` record, as the simulator's
    ``state[0]``) to start from instead of rest at ``start``: moving as it is, with its
    tire-ground stiffness and stall clock (``Simulator.start_from``; a stall is lifted, the
    look-ahead judges what the rover does next); ``start`` is then only where the seen
    terrain is centred and must be the state's pose.

    A target off the map gets ``beyond_horizon`` without a run. The run of a candidate ends
    when wheel one comes within ``arrive_radius`` of its target (success), or at the first
    failure; the limits are checked in the compiled step after every step, so a candidate
    costs no Python between its steps. ``controller``: the look-ahead's own time step and
    controller (a coarser step than the simulator's is cheaper; see benchmarks/lookahead.py
    for how far its verdicts agree with fine steps), its arrive_radius, max_time and
    joint_tolerance replaced by ``params``'. ``threads``: the batch's threads.
    ``record_every``: keep every n-th state of a track (paths and the cost grid).

    ``sensed``: the terrain is what the camera saw (a ``sensors.sensed_patch.SensedPatch``,
    ``terrain`` being its ``terrain()``): every verdict then says how much of its footprint
    (the centre of gravity's track, a band of the track width, on to the front wheels at its
    end; where the rover stands at the start not counted; unseen gaps narrower than a wheel's
    radius, ``bridged_hole``, bridged; with ``avoid`` the ground within a node of a height step
    over ``edge_step`` counted as unseen) ran over unknown or uncertain nodes, and with
    ``unknown_cells`` ``avoid`` a run that crossed unknown ones is not safe (``unknown_terrain``,
    failed where it first did; a run that failed for another reason keeps it).

    ``wave``: 0 runs every candidate at once. n > 0 runs them n at a time in ``order`` (the
    candidates' indices, the planner's order of preference; None: as given) and stops after
    the first group that holds a safe verdict: the candidates not run are ``not_evaluated``
    (after a failed lead all are run at once: none takes a step of its own). A candidate's
    verdict does not depend on the group it ran in (every rover of a batch steps on its own, on
    the same seen terrain), so each verdict given is the one a run of all would give, and the
    first safe candidate in ``order`` is the same. The verdicts are in the candidates' order,
    whatever ``order``.
    """
    prm, ctrl = _checked_settings(params, controller, unknown_cells, wave)
    start, targets = _checked_start_and_targets(terrain, start, targets)
    K = targets.shape[0]
    valid = terrain.contains(targets[:, 0], targets[:, 1])
    idx = _candidate_indices(order, K)
    idx = idx[valid[idx]]
    verdicts: list[Verdict | None] = [None] * K
    for k in np.flatnonzero(~valid):
        verdicts[k] = Verdict.unrun("beyond_horizon", targets[k])
    steps = rover_steps = refined = 0
    extra = np.array([lead.aim, lead.point]) if lead is not None else np.zeros((0, 2))
    seen = terrain
    if idx.size:
        seen = _seen_terrain(terrain, start[:2], np.vstack([targets[idx], extra]), prm.margin)
        steps, rover_steps, refined = _run_candidates(
            vehicle, seen, ctrl, prm, start, targets, idx, verdicts,
            lead=lead, initial=initial, wave=wave, threads=threads, record_every=record_every,
            sensed=sensed, unknown_cells=unknown_cells,
        )  # fmt: skip
    if sensed is not None:
        for k in np.flatnonzero(~valid):
            verdicts[k] = _exposed(verdicts[k], sensed, vehicle, start, unknown_cells)
    return LookaheadResult(list(verdicts), seen.bounds, steps, rover_steps, refined)


def _checked_settings(params, controller, unknown_cells, wave) -> tuple[LookaheadParams, ControllerParams]:
    """``evaluate_candidates``' look-ahead parameters and controller (its arrive_radius,
    max_time and joint_tolerance the parameters'); ParameterError for an unknown
    ``unknown_cells`` or a ``wave`` that is no whole number in [0, 10000]."""
    if unknown_cells not in UNKNOWN_CELLS:
        raise ParameterError("unknown_cells", unknown_cells, f"one of {', '.join(UNKNOWN_CELLS)}")
    if isinstance(wave, bool) or not isinstance(wave, (int, np.integer)) or not 0 <= wave <= 10_000:
        raise ParameterError("wave", wave, "must be a whole number of candidates in [0, 10000] (0: all)")
    prm = params or LookaheadParams()
    ctrl = (controller or ControllerParams()).replace(
        arrive_radius=prm.arrive_radius, max_time=prm.max_time, joint_tolerance=prm.joint_tolerance
    )
    return prm, ctrl


def _run_candidates(
    vehicle, seen, ctrl, prm, start, targets, idx, verdicts, *, lead, initial, wave, threads, record_every,
    sensed, unknown_cells,
) -> tuple[int, int, int]:  # fmt: skip
    """Run the lead, then the candidates ``idx`` (all at once, or ``wave`` at a time until a
    group holds a safe one) on the seen terrain ``seen``, their verdicts into ``verdicts``;
    returns the most steps of a run, the rover-steps taken and those refined
    (``evaluate_candidates``)."""
    ahead, lead_run = _lead_rover(vehicle, seen, ctrl, prm, start, lead, initial)
    steps, rover_steps, refined = 0, lead_run[1], 0  # the lead's steps are taken once, whatever the groups
    # after a failed lead every candidate fails where it did, at no step of its own: all are
    # run, in one group, so each says where and why (the planner remembers it)
    size = idx.size if not wave or lead_run[2] else int(wave)
    for g in range(0, idx.size, size):
        group = idx[g : g + size]
        sim = _start_candidates(vehicle, seen, ctrl, prm, start, targets[group], ahead, threads)
        sim.set_command(speed=prm.speed)
        rec = sim.run(record=True, record_every=record_every, fields=("time", "x", "y", "roll", "pitch"))
        run = _judge_runs(sim, rec, group, targets, prm, record_every, lead_run, verdicts)
        steps, rover_steps, refined = max(steps, run[0]), rover_steps + run[1], refined + run[2]
        if sensed is not None:
            for k in group:
                verdicts[k] = _exposed(verdicts[k], sensed, vehicle, start, unknown_cells)
        if wave and any(verdicts[k].ok for k in group):
            for k in idx[g + size :]:
                verdicts[k] = Verdict.unrun(NOT_EVALUATED, targets[k])
            break
    return steps, rover_steps, refined


def _candidate_indices(order, count: int) -> np.ndarray:
    """``order`` as an index array: a permutation of the ``count`` candidates (None: 0, 1, ...);
    ParameterError when it is not one."""
    if order is None:
        return np.arange(count)
    idx = np.asarray(order).reshape(-1)
    if (
        idx.shape != (count,)
        or not np.issubdtype(idx.dtype, np.integer)
        or not np.array_equal(np.sort(idx), np.arange(count))
    ):
        raise ParameterError("order", order, f"must hold each candidate's index 0..{count - 1} once")
    return idx.astype(np.intp)


def _checked_start_and_targets(terrain: Terrain, start, targets) -> tuple[np.ndarray, np.ndarray]:
    """``start`` (3,) and ``targets`` (K, 2) as arrays, refused naming the field when not finite,
    empty or (the start) off the map."""
    start = np.asarray(start, float).reshape(-1)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ParameterError("start", start, "must be a finite (x, y, yaw) in m, m, rad")
    targets = np.asarray(targets, float).reshape(-1, 2)
    if targets.shape[0] == 0:
        raise ParameterError("targets", targets, "give at least one candidate point")
    if not np.all(np.isfinite(targets)):
        raise ParameterError("targets", targets, "candidate points must be finite (x, y) in m")
    if not terrain.contains(start[0], start[1]):
        x0, x1, y0, y1 = terrain.bounds
        raise ParameterError(
            "start", tuple(start[:2]), f"is off the map x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}] m"
        )
    return start, targets


def _lead_rover(vehicle, seen, ctrl, prm, start, lead, initial) -> tuple[Simulator | None, tuple]:
    """The rover every candidate starts from (None: each from rest at ``start``), one that
    started from ``initial`` (or rest) and drove the ``lead``, and the lead's (time s, steps,
    failed)."""
    if lead is None and initial is None:
        return None, (0.0, 0, False)
    lead_time, lead_steps = 0.0, 0
    # the lead ends by its own radius, never by wheel one near the lead's aim
    ahead = Simulator(vehicle, seen, ctrl.replace(arrive_radius=0.0), batch=1, limits=prm)
    if initial is None:
        ahead.reset(start[0], start[1], start[2])
    else:
        ahead.start_from(initial)
        ahead.unstall()  # a stalled rover is judged on what it does next
    if lead is not None:
        ahead.set_destination(np.asarray(lead.aim, float))
        ahead.set_command(speed=prm.speed)
        _drive_lead(ahead, lead, prm.max_time)
        lead_time, lead_steps = float(ahead.time[0]), int(ahead.state.steps[0])
    return ahead, (lead_time, lead_steps, int(ahead.status[0]) != RUNNING)


def _start_candidates(vehicle, seen, ctrl, prm, start, targets, ahead, threads) -> Simulator:
    """The candidates' batch (one rover per target (B, 2) m) ready to run: from rest at
    ``start``, or each from the state of the rover ``ahead`` (``_lead_rover``)."""
    sim = Simulator(vehicle, seen, ctrl, batch=targets.shape[0], threads=threads, limits=prm)
    if ahead is None:
        sim.reset(start[0], start[1], start[2], goal=targets)
    else:
        sim.adopt(ahead)
        sim.set_destination(targets)
    return sim


#: A candidate's verdict reason by its rover's final status (any other: the status's name).
_REASON_OF_STATUS = {
    REACHED: "ok",
    STALLED: "stalled",
    TIPPED: "tipped",
    TIMEOUT: "timeout",
    OFF_MAP: "beyond_horizon",
    NO_PLACEMENT: "no_placement",
}


def _judge_runs(sim, rec, idx, targets, prm, record_every, lead_run, verdicts) -> tuple[int, int, int]:
    """Each run candidate's ``Verdict`` into ``verdicts[k]`` (``idx``: the targets run, in batch
    order) from the batch's final state and its record ``rec``; returns (the longest run's
    steps, the lead's included; the candidates' own rover-steps; the refined steps)."""
    lead_time, lead_steps, lead_failed = lead_run
    # The state's fields as plain arrays: a recarray attribute read costs ~5 us, per rover.
    plain = sim.state.view(np.ndarray)
    st = SimpleNamespace(**{name: plain[name] for name in plain.dtype.names})
    energy = sim.energy
    steps = int(st.steps.max(initial=0))
    # the candidates' own steps (each rover's count includes the lead's, taken once)
    rover_steps = int(st.steps.sum()) - idx.size * lead_steps
    refined = int(st.refined_steps.sum())
    P = np.stack([rec["x"], rec["y"]], -1).swapaxes(0, 1)  # (B, T, 2)
    PT = rec["time"].T  # (B, T)
    A = np.maximum(
        np.abs(rec["roll"]) / max(prm.max_roll, 1e-9), np.abs(rec["pitch"]) / max(prm.max_pitch, 1e-9)
    ).T
    A[:, 0] = 0.0  # at rest
    c1 = st.contact["point"][:, 0, :2]  # wheel one's contact point
    for b, k in enumerate(idx):
        status = int(st.status[b])
        # A limit crossed on the way counts even on the step that got there.
        why = HALT_REASONS[int(st.halt_reason[b])] or _REASON_OF_STATUS.get(status, STATUS[status])
        base_steps = int(st.steps[b]) - int(st.refined_extra[b]) - lead_steps  # the recorded ones
        n = min(-(-base_steps // max(1, record_every)) + 1, P.shape[1])
        if st.halt_reason[b]:
            fa = st.fail_xy[b].copy()
        else:
            fa = P[b, n - 1].copy() if why != "ok" else None
        verdicts[k] = Verdict(
            ok=why == "ok",
            reason=why,
            time=float(st.time[b]),
            energy=float(energy[b]),
            distance=float(st.distance[b]),
            max_roll=float(st.max_roll[b]),
            max_pitch=float(st.max_pitch[b]),
            slip=float(st.slip[b]),
            steering_max=st.steer_max[b].copy(),
            final_distance=float(np.hypot(*(c1[b] - targets[k]))),
            path=P[b, :n].copy(),
            attitude=A[b, :n].copy(),
            fail_at=fa,
            path_time=PT[b, :n].copy(),
            lead_time=lead_time,
            lead_failed=lead_failed,
        )
    return steps, rover_steps, refined


def footprint_extent(vehicle: VehicleParams) -> tuple[float, float, float]:
    """(half width, front, exempt) of the rover's footprint, m: half the track plus half a
    wheel's width; from the body centroid to the front wheels' leading edge (d1 + a + r); the
    half-diagonal of the wheels' rectangle (where the rover stands)."""
    half_width = 0.5 * (vehicle.track + vehicle.w_t)
    front = vehicle.d1 + vehicle.a + vehicle.r
    rear = vehicle.d2 + vehicle.r
    return half_width, front, math.hypot(max(front, rear), half_width)


def edge_step(vehicle: VehicleParams) -> float:
    """A height step (m) between neighbouring nodes of a sensed map, steeper than
    ``EDGE_SLOPE``, that ``avoid`` keeps two nodes away from: a wheel's diameter. A range error
    moves a point across a wall, so the map puts a wall or an edge only to within a node or two
    and smears it over them (``SensedPatch.edges``)."""
    return 2.0 * vehicle.r


def bridged_hole(vehicle: VehicleParams, resolution: float) -> float:
    """The widest unseen gap (m) a look-ahead on a sensed map of node spacing ``resolution``
    takes as bridged: a wheel's radius, and at least one node (a node the camera's points
    missed between seen ones)."""
    return max(vehicle.r, resolution)


def _exposed(v: Verdict, seen, vehicle: VehicleParams, start: np.ndarray, policy: str) -> Verdict:
    """``v`` with its footprint's unknown and uncertain fractions (``evaluate_candidates``)."""
    if not v.path.size:
        return v
    half_width, front, exempt = footprint_extent(vehicle)
    hole = bridged_hole(vehicle, seen.resolution)
    edge = edge_step(vehicle) if policy == "avoid" else 0.0
    unknown, uncertain, first = seen.exposure(v.path, start[:2], half_width, front, exempt, hole, edge)
    changes: dict[str, Any] = {"unknown_fraction": unknown, "uncertain_fraction": uncertain}
    if policy == "avoid" and v.ok and first is not None:
        changes.update(ok=False, reason="unknown_terrain", fail_at=np.array(first))
    return dataclasses.replace(v, **changes)


def cost_grid(
    result: LookaheadResult, resolution: float, footprint: float
) -> tuple[np.ndarray, tuple[float, float]]:
    """Rasterise look-ahead runs into a cost grid over the seen window.

    Returns (grid, origin): grid (ny, nx) int8, row-major from the origin (x_min, y_min) m like
    nav_msgs/OccupancyGrid; -1 where no run passed, else 0..99 in proportion to the body's
    attitude against its limits along safe tracks, and 100 within ``footprint`` (m, the rover's
    half-width) of each failure point and along a failed run's last ``footprint``.
    Candidates ``not_evaluated`` (a ``wave``) paint nothing.
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise ParameterError("resolution", resolution, "must be a positive number of m")
    x0, x1, y0, y1 = result.window
    nx = max(1, int(math.ceil((x1 - x0) / resolution)))
    ny = max(1, int(math.ceil((y1 - y0) / resolution)))
    grid = np.full((ny, nx), -1, np.int16)
    cx = x0 + (np.arange(nx) + 0.5) * resolution
    cy = y0 + (np.arange(ny) + 0.5) * resolution
    CX, CY = np.meshgrid(cx, cy)

    def paint(points: np.ndarray, values: np.ndarray) -> None:
        nonlocal grid
        for (px, py), v in zip(points, values):
            i0, i1 = np.searchsorted(cx, px - footprint), np.searchsorted(cx, px + footprint)
            j0, j1 = np.searchsorted(cy, py - footprint), np.searchsorted(cy, py + footprint)
            if i1 <= i0 or j1 <= j0:
                continue
            sub = (CX[j0:j1, i0:i1] - px) ** 2 + (CY[j0:j1, i0:i1] - py) ** 2 <= footprint**2
            block = grid[j0:j1, i0:i1]
            block[sub] = np.maximum(block[sub], v)

    for v in result.verdicts:
        if v.reason == NOT_EVALUATED:  # not run: nothing known there
            continue
        if v.path.size:
            stride = max(1, int(len(v.path) / max(1.0, v.distance / (0.5 * resolution) + 1)))
            pts, att = v.path[::stride], v.attitude[::stride]
            paint(pts, np.clip(np.round(99 * att), 0, 99).astype(np.int16))
        if not v.ok and v.fail_at is not None and np.all(np.isfinite(v.fail_at)):
            paint(v.fail_at[None, :], np.array([100], np.int16))
    return grid.astype(np.int8), (x0, y0)
