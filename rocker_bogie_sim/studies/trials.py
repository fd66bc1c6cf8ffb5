"""Design studies (thesis Ch. V): how high the rover climbs, how deep a crevasse it crosses,
how high a hill under one side it takes before tipping, and sweeps of these over geometry.

A *trial* is one simulation: the vehicle driven from the terrain's start toward a point past
the terrain's main feature; it *passes* when all six wheels are past the feature (their
contacts beyond the feature's far edge) without tipping over, within the time limit, and
without the body or a link touching the terrain on the way (``interference``; tolerated when
the trial allows it, as the thesis's model, which has no body shape, implicitly did). A
*search* finds the largest feature size that passes: a coarse grid first (all at once), then
the interval between the last pass and the first failure at the study's resolution. Searches
are generators that yield lists of trials and receive their results, so any number of them
run together and the driver can farm every round out to processes or a cluster; the result
does not depend on how the trials were run.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any, Callable, Generator, Iterable, Mapping, Sequence

import numpy as np

from ..errors import ParameterError
from ..model.kinematics import Configuration, forward_kinematics
from ..model.mass import mass_properties
from ..model.params import ControllerParams, VehicleParams
from ..model.simulator import RUNNING, Simulator
from ..model.terrain import load_terrain

__all__ = [
    "Trial",
    "run_trial",
    "SearchSpec",
    "search",
    "first_failure",
    "drive_all",
    "SWEEPABLE",
    "sweep_grid",
    "parse_grid",
    "vehicle_with",
    "crevasse_stances",
]

#: Parameters a sweep may vary: VehicleParams fields, plus ``stops`` (symmetric +/- rad) and
#: ``soil`` (rock | sand).
SWEEPABLE = (
    "a",
    "b",
    "d1",
    "d2",
    "e",
    "r",
    "w_t",
    "track",
    "m_B",
    "m_w",
    "g",
    "k_w",
    "tire_travel",
    "stops",
    "soil",
)


@dataclass(frozen=True)
class Trial:
    """One simulation of a study. ``size`` is the feature's height (climb, tip) or depth
    (crevasse), m; ``width`` a crevasse's width override, m; ``traction_law``: the
    controller's force split, "optimal" (equal traction ratio, ``model.traction``) or "thesis"
    (the thesis's Eq. 3.26 split); ``allow_interference``: a pass may touch the terrain with
    the body or a link."""

    vehicle: VehicleParams
    terrain: str
    size: float | None
    soil: str | None = None
    width: float | None = None
    hold_yaw: bool = False
    max_time: float = 150.0
    speed: float = 0.05
    traction_law: str = "optimal"
    allow_interference: bool = False
    tag: tuple = ()


def vehicle_with(base: VehicleParams, changes: Mapping[str, Any]) -> tuple[VehicleParams, str | None]:
    """``base`` with sweep ``changes`` (``stops`` sets stop_min = -v, stop_max = v; ``soil`` is
    returned apart). ParameterError names an unknown or out-of-range parameter."""
    ch = dict(changes)
    soil = ch.pop("soil", None)
    if soil is not None and soil not in ("rock", "sand"):
        raise ParameterError("soil", soil, "must be rock or sand")
    for k in ch:
        if k not in SWEEPABLE:
            raise ParameterError(k, ch[k], f"cannot be swept; allowed: {', '.join(SWEEPABLE)}")
    if "stops" in ch:
        v = float(ch.pop("stops"))
        if not (math.isfinite(v) and 0 < v <= math.pi):
            raise ParameterError("stops", v, "must be a stop angle in (0, pi] rad (stops at -v and +v)")
        ch["stop_min"], ch["stop_max"] = -v, v
    return (base.replace(**ch) if ch else base), soil


def _stance_geometry(p: VehicleParams, mass, pitch: float, bogie: float):
    """The centres of the left wheels (front, middle, rear; x, y, z in m) and the centre of
    gravity (m) of the rover with its centroid at the origin, body pitch ``pitch`` (rad, both
    rockers at it) and both bogies at ``bogie`` (rad)."""
    kin = forward_kinematics(
        p, Configuration.make(x=np.zeros(1), pitch=pitch, bogie_left=bogie, bogie_right=bogie), mass
    )
    cg = mass.centre_of_gravity(kin)[0]
    return kin.wheel_centres[0, :3], cg  # left side; the sides are symmetric


def _level_pitch(p: VehicleParams, mass, i: int, j: int, bogie: float) -> float | None:
    """Body pitch (rad) at which axles i and j stand level with both bogies at ``bogie``
    (rad), by bisection; None if none."""

    def f(pitch):
        w = _stance_geometry(p, mass, pitch, bogie)[0]
        return w[i, 2] - w[j, 2]

    lo, hi = -1.5, 1.5
    f_lo, f_hi = f(lo), f(hi)
    if not (np.isfinite(f_lo) and np.isfinite(f_hi)) or f_lo * f_hi > 0:
        return None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        if f_lo * f_mid <= 0:
            hi = mid
        else:
            lo, f_lo = mid, f_mid
    return 0.5 * (lo + hi)


def crevasse_stances(p: VehicleParams) -> dict[str, Any]:
    """Whether the rover can stand on two wheel pairs while the third hangs over a crevasse.

    Over a crevasse wider than the tire one wheel pair after another hangs over the gap. A
    hanging wheel pulls its bogie round until the mechanical stop holds it (front or middle
    wheel: the bogie turns about the other bogie wheel; rear wheel: the rocker turns about
    the bogie pivot), and the rover then stands on the other two pairs with its links rigid
    in that deformed shape. It stands statically only while its centre of gravity lies
    between those two axles; otherwise it pitches about the nearer one until a wall contact
    or the bottom catches the hanging wheel. A crossing at every depth therefore needs a
    positive margin in all three stances; a crevasse shallower than a stance's ``drop_m``
    lets the hanging wheel reach the bottom first.

    Geometry (REP-103, symmetric sides, flat ground): for each hanging wheel the bogie angle
    is set to the stop that lowers it, and the body pitch (rad, nose down positive; both
    rockers at it, Eq. 3.49) is solved so that the two supporting axles are level. Returns,
    per hanging wheel (``front``, ``middle``, ``rear``): the supporting pair, ``bogie_rad``,
    ``pitch_rad``, ``drop_m`` (how far the hanging axle lies below the supporting ones),
    ``cg_x_m`` and ``axles_x_m`` (from the body centroid along the heading), ``margin_m`` (the
    centre of gravity's distance inside the pair, negative outside) and ``stands``; ``None``
    when no stop lowers that wheel (stops too small for a hanging configuration). Also the
    centre of gravity and axles at rest (``rest``) and ``every_depth`` (all three stand).
    """
    mass = mass_properties(p)
    names = ("front", "middle", "rear")

    out: dict[str, Any] = {}
    for h, hang in enumerate(names):
        i, j = (k for k in range(3) if k != h)
        best = None
        for bogie in (p.stop_min, p.stop_max):
            pitch = _level_pitch(p, mass, i, j, bogie)
            if pitch is None:
                continue
            w, cg = _stance_geometry(p, mass, pitch, bogie)
            drop = float(w[i, 2] - w[h, 2])
            if drop <= 0.0 or (best is not None and drop <= best["drop_m"]):
                continue  # the other stop raises this wheel (or lowers it less)
            ax = (float(w[i, 0]), float(w[j, 0]))
            margin = min(max(ax) - float(cg[0]), float(cg[0]) - min(ax))
            best = {
                "stands_on": f"{names[i]}+{names[j]}",
                "bogie_rad": float(bogie),
                "pitch_rad": float(pitch),
                "drop_m": drop,
                "cg_x_m": float(cg[0]),
                "axles_x_m": list(ax),
                "margin_m": float(margin),
                "stands": bool(margin > 0.0),
            }
        out[hang] = best
    w0, cg0 = _stance_geometry(p, mass, 0.0, 0.0)
    out["rest"] = {"cg_x_m": float(cg0[0]), "axles_x_m": dict(zip(names, (float(x) for x in w0[:, 0])))}
    out["every_depth"] = all(out[n] is not None and out[n]["stands"] for n in names)
    return out


def run_trial(trial: Trial) -> dict[str, Any]:
    """Drive one trial; the outcome and its figures (JSON-ready)."""
    terrain = load_terrain(trial.terrain, height=trial.size, soil=trial.soil, width=trial.width)
    extent = terrain.scenario.get("main_feature_extent")
    start = dict(terrain.scenario.get("start", {}))
    if extent is None or "x" not in start:
        raise ParameterError(
            "terrain", trial.terrain, "a study needs a specified terrain with a main feature and a start"
        )
    x_end = float(extent[1])
    p = trial.vehicle
    ax = p.nominal_axles_x
    wheelbase = max(ax) - min(ax)
    x0, x1, y0, y1 = terrain.bounds
    goal = (min(x1 - 0.05, x_end + wheelbase + 0.4), float(start["y"]))
    ctrl = ControllerParams(max_time=trial.max_time, traction_law=trial.traction_law)
    sim = Simulator(p, terrain, ctrl, batch=1, hold_yaw=trial.hold_yaw)
    sim.reset(start["x"], start["y"], start.get("yaw", 0.0), goal=None if trial.hold_yaw else goal)
    sim.set_command(speed=trial.speed, **({"curvature": 0.0} if trial.hold_yaw else {}))
    passed = False
    while sim.status[0] == RUNNING:
        sim.step()
        if np.all(sim.contact.point[0, :, 0] > x_end + 0.01) and sim.status[0] in (RUNNING, 1):
            passed = True
            sim.halt([0])
            break
    s = sim.summary()[0]
    touched = s["interference"]["steps"] > 0
    if passed and touched and not trial.allow_interference:
        passed, outcome = False, "interference"
    else:
        outcome = (
            "passed"
            if passed
            else (s["outcome"] if s["outcome"] not in ("reached", "halted") else "not_past")
        )
    t = s["sim_time_s"]
    return {
        "size": trial.size,
        "width": trial.width,
        "soil": trial.soil or terrain.soils[int(terrain.soil_index[0, 0])].name,
        "passed": passed,
        "outcome": outcome,
        "sim_time_s": t,
        "distance_m": s["distance_m"],
        "work_J": s["work_J"],
        "energy_J": s["energy_J"],
        "height_gain_m": s["height_gain_m"],
        "efficiency": s["efficiency"],
        "average_power_W": s["energy_J"] / t if t > 0 else None,
        "max_roll_rad": s["max_roll_rad"],
        "max_pitch_rad": s["max_pitch_rad"],
        "stop_hit_steps": s["stop_hits"]["steps"],
        "not_converged_steps": s["not_converged_steps"],
        "rate_limited_steps": s["rate_limited_steps"],
        "traction_law": trial.traction_law,
        "traction_limit": s["traction_limit"],
        "stall_rests": s["stall_rests"],
        "traction_limited_steps": s["traction_limited_steps"],
        "resistance_work_J": s["resistance_work_J"],
        "efficiency_with_soil_work": s["efficiency_with_soil_work"],
        "interference": s["interference"],
        "window": s["feature_window"],
        "tag": list(trial.tag),
    }


@dataclass(frozen=True)
class SearchSpec:
    """What a search varies: feature sizes from ``start`` to ``stop`` (m) in ``step``, then
    refined to ``resolution`` (m)."""

    start: float = 0.02
    stop: float = 0.30
    step: float = 0.04
    resolution: float = 0.01

    def __post_init__(self) -> None:
        for name in ("start", "stop", "step", "resolution"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ParameterError(name, v, "must be a finite number of m")
        if not 0 < self.start <= self.stop:
            raise ParameterError("start", self.start, f"must be > 0 and <= stop = {self.stop:g} m")
        if not 0 < self.resolution <= self.step:
            raise ParameterError("resolution", self.resolution, f"must be > 0 and <= step = {self.step:g} m")
        if self.stop > 5.0:
            raise ParameterError("stop", self.stop, "must be at most 5 m")

    def grid(self) -> list[float]:
        n = int(math.floor((self.stop - self.start) / self.step + 1e-9))
        return [round(self.start + k * self.step, 6) for k in range(n + 1)]


def search(base: Trial, spec: SearchSpec) -> Generator[list[Trial], list[dict], dict[str, Any]]:
    """The largest size that passes (to ``spec.resolution``); a generator (see module doc).
    The result holds ``max`` (None when even the smallest size fails), every trial tried in
    size order, and ``monotone`` (False if a larger size passed after a smaller one failed)."""
    grid = spec.grid()
    results = yield [dataclasses.replace(base, size=h) for h in grid]
    tried = dict(zip(grid, results))
    first_fail = next((h for h in grid if not tried[h]["passed"]), None)
    if first_fail is None:
        best, note = grid[-1], f"every size up to {grid[-1]:g} m passed; raise the search's stop"
    else:
        lo = max([h for h in grid if h < first_fail], default=0.0)
        n = int(round((first_fail - lo) / spec.resolution))
        fine = [round(lo + k * spec.resolution, 6) for k in range(1, n)]
        fine = [h for h in fine if h > 0 and h not in tried]
        if fine:
            more = yield [dataclasses.replace(base, size=h) for h in fine]
            tried.update(zip(fine, more))
        cand = sorted(tried)
        first_fail = next(h for h in cand if not tried[h]["passed"])
        passing = [h for h in cand if h < first_fail and tried[h]["passed"]]
        best = max(passing) if passing else None
        note = ""
    sizes = sorted(tried)
    ff = next((h for h in sizes if not tried[h]["passed"]), math.inf)
    monotone = not any(tried[h]["passed"] for h in sizes if h > ff)
    return {"max": best, "monotone": monotone, "note": note, "trials": [tried[h] for h in sizes]}


def first_failure(result: Mapping[str, Any]) -> dict | None:
    """The smallest size that failed in a ``search`` result (its trial), or None."""
    return next((t for t in result["trials"] if not t["passed"]), None)


def drive_all(searches: Sequence[Generator], mapper: Callable[[list[Trial]], list[dict]]) -> list[dict]:
    """Run searches together: each round, every search's pending trials go to ``mapper`` in
    one list (``mapper`` returns results in order)."""
    pending: dict[int, list[Trial]] = {}
    done: dict[int, dict] = {}
    for k, g in enumerate(searches):
        try:
            pending[k] = next(g)
        except StopIteration as stop:
            done[k] = stop.value
    while pending:
        keys = sorted(pending)
        flat = [t for k in keys for t in pending[k]]
        res = mapper(flat)
        if len(res) != len(flat):
            raise RuntimeError(f"mapper returned {len(res)} results for {len(flat)} trials")
        pos, nxt = 0, {}
        for k in keys:
            n = len(pending[k])
            part, pos = res[pos : pos + n], pos + n
            try:
                nxt[k] = searches[k].send(part)
            except StopIteration as stop:
                done[k] = stop.value
        pending = nxt
    return [done[k] for k in range(len(searches))]


def parse_grid(items: Iterable[str]) -> dict[str, list[Any]]:
    """``name=v1,v2,...`` or ``name=start:stop:step`` (inclusive) per item; ParameterError for
    an unknown name, an empty list or an impossible range."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        name, sep, spec = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError("grid", item, "expects name=v1,v2 or name=start:stop:step")
        if name not in SWEEPABLE:
            raise ParameterError(name, spec, f"cannot be swept; allowed: {', '.join(SWEEPABLE)}")
        if name == "soil":
            vals = [v.strip() for v in spec.split(",") if v.strip()]
            bad = [v for v in vals if v not in ("rock", "sand")]
            if bad:
                raise ParameterError("soil", bad[0], "must be rock or sand")
        elif ":" in spec:
            try:
                a, b, c = (float(x) for x in spec.split(":"))
            except ValueError:
                raise ParameterError(name, spec, "a range is start:stop:step with three numbers") from None
            if not all(math.isfinite(x) for x in (a, b, c)) or c <= 0 or b < a:
                raise ParameterError(name, spec, "a range needs start <= stop and step > 0")
            n = int(math.floor((b - a) / c + 1e-9))
            if n > 1000:
                raise ParameterError(name, spec, "more than 1000 values")
            vals = [round(a + k * c, 9) for k in range(n + 1)]
        else:
            try:
                vals = [float(v) for v in spec.split(",") if v.strip()]
            except ValueError:
                raise ParameterError(name, spec, "values must be numbers") from None
        if not vals:
            raise ParameterError(name, spec, "the grid is empty")
        grid[name] = vals
    if not grid:
        raise ParameterError("grid", [], "give at least one --grid name=values")
    return grid


def sweep_grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values (the first name varies slowest)."""
    names = list(grid)
    return [dict(zip(names, combo)) for combo in itertools.product(*(grid[n] for n in names))]
