"""Running the design studies (studies/trials.py): on all local cores, serially, or on a Dask
distributed cluster, with a progress bar (the files they write: studies/report.py).

    rocker_bogie study climb    --vehicle V --terrain T --soil rock|sand [--gravity G] [--stops A]
                                [--set k=v] [--traction optimal|thesis] [--allow-interference] --json
    rocker_bogie study crevasse --terrain terrain_V [--vary depth|width] ...
    rocker_bogie study tip      --terrain hill_one_side [--track W] [--hold-yaw] ...
    rocker_bogie study sweep    --study climb --grid b=0.08:0.14:0.02 --grid soil=rock,sand --out DIR
    rocker_bogie study compare  --vehicles rocky3 chottiner_1992_recommended --out DIR

Every trial is a pure function of its inputs, and searches ask for the same trials whatever
runs them, so serial, local-parallel and cluster runs give the same numbers.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Sequence

from ..errors import ParameterError, RockerBogieError
from ..model.params import WHEEL_NAMES, VehicleParams, load_vehicle
from .trials import (
    SearchSpec,
    Trial,
    crevasse_stances,
    drive_all,
    first_failure,
    parse_grid,
    run_trial,
    search,
    sweep_grid,
    vehicle_with,
)

__all__ = [
    "Runner",
    "dask_client",
    "climb_like",
    "sweep",
    "compare",
    "fault_study",
    "half_figure",
    "compare_cases",
    "STUDY_TERRAINS",
    "COMPARE_CASES",
    "HALF_FIGURE",
]

#: The default terrain and what "size" means for each study.
STUDY_TERRAINS = {
    "climb": ("terrain_I", "height"),
    "crevasse": ("terrain_V", "depth"),
    "tip": ("hill_one_side", "height"),
}


def dask_client(scheduler: str):
    """A ``distributed.Client`` of the Dask scheduler at ``scheduler`` (tcp://HOST:PORT), or a
    RockerBogieError saying why not."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - pinned in requirements.txt
        raise RockerBogieError(f"--scheduler needs dask distributed: {exc}") from None
    try:
        return Client(scheduler, timeout=30)
    except (OSError, TimeoutError) as exc:
        raise RockerBogieError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


class Runner:
    """Maps trials to results: ``jobs`` local processes (1 = serial in this process), or a
    Dask distributed scheduler at ``scheduler`` (tcp://HOST:PORT). Shows a progress bar on
    stderr when ``progress``."""

    def __init__(self, jobs: int | None = None, scheduler: str | None = None, progress: bool = False):
        if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
            raise ParameterError("jobs", jobs, "must be a whole number >= 1")
        self.jobs = jobs or os.cpu_count() or 1
        self.scheduler = scheduler
        self.progress = progress
        self.done = 0
        self.total = 0
        self._pool = None
        self._client = None

    def __enter__(self) -> "Runner":
        if self.scheduler:
            self._client = dask_client(self.scheduler)
        elif self.jobs > 1:
            self._pool = ProcessPoolExecutor(max_workers=self.jobs)
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        if self._client is not None:
            self._client.close()
        if self.progress and self.total:
            sys.stderr.write("\n")

    def _tick(self) -> None:
        self.done += 1
        if self.progress:
            pct = int(100 * self.done / max(self.total, 1))
            sys.stderr.write(
                f"\r[{'#' * (pct // 4):<25s}] {self.done} trials done ({self.total} asked so far)"
            )
            sys.stderr.flush()

    def map(self, trials: list[Trial]) -> list[dict]:
        self.total += len(trials)
        if self._client is not None:
            from distributed import as_completed

            futures = self._client.map(run_trial, trials, pure=True)
            for _ in as_completed(futures):
                self._tick()
            return self._client.gather(futures)
        if self._pool is not None:
            futs = [self._pool.submit(run_trial, t) for t in trials]
            out = []
            for f in futs:
                out.append(f.result())
                self._tick()
            return out
        out = []
        for t in trials:
            out.append(run_trial(t))
            self._tick()
        return out


def _vehicle(
    name: str, sets: dict[str, Any], gravity: float | None, stops: float | None, track: float | None
) -> VehicleParams:
    over = dict(sets)
    if gravity is not None:
        over["g"] = gravity
    if track is not None:
        over["track"] = track
    v = load_vehicle(name, over)
    if stops is not None:
        v, _ = vehicle_with(v, {"stops": stops})
    return v


def climb_like(
    study: str,
    *,
    vehicle: str = "rocky3",
    terrain: str | None = None,
    soil: str | None = None,
    gravity: float | None = None,
    stops: float | None = None,
    track: float | None = None,
    sets: dict[str, Any] | None = None,
    spec: SearchSpec | None = None,
    vary: str = "depth",
    width: float | None = None,
    depth: float | None = None,
    hold_yaw: bool = False,
    max_time: float = 150.0,
    traction_law: str = "optimal",
    allow_interference: bool = False,
    runner: Runner | None = None,
) -> dict[str, Any]:
    """One search (climb, crevasse or tip): the largest feature size that passes, to the
    search's resolution, with every trial's outcome, time, work and efficiency
    (``traction_law`` and ``allow_interference``: see ``trials.Trial``)."""
    if study not in STUDY_TERRAINS:
        raise ParameterError("study", study, f"allowed: {', '.join(STUDY_TERRAINS)}")
    v = _vehicle(vehicle, sets or {}, gravity, stops, track)
    terrain = terrain or STUDY_TERRAINS[study][0]
    measure = STUDY_TERRAINS[study][1]
    base = Trial(
        v,
        terrain,
        None,
        soil=soil,
        width=width,
        hold_yaw=hold_yaw,
        max_time=max_time,
        traction_law=traction_law,
        allow_interference=allow_interference,
    )
    spec = spec or SearchSpec()
    if study == "crevasse" and vary == "width":
        # The width is searched through the trial's ``width``; the depth stays fixed.
        gen = _width_search(base, spec, depth)
        measure = "width"
    elif study == "crevasse" and vary != "depth":
        raise ParameterError("vary", vary, "allowed: depth, width")
    else:
        gen = search(base, spec)
    runner = runner or Runner(jobs=1)
    (res,) = drive_all([gen], runner.map)
    out = {
        "study": study,
        "vehicle": v.name,
        "terrain": terrain,
        "soil": soil,
        "measure": measure,
        f"max_{measure}_m": res["max"],
        "resolution_m": spec.resolution,
        "monotone": res["monotone"],
        "note": res["note"],
        "hold_yaw": hold_yaw,
        "traction_law": traction_law,
        "allow_interference": allow_interference,
        "gravity": v.g,
        "stops": [v.stop_min, v.stop_max],
        "track": v.track,
        "trials": res["trials"],
    }
    if study == "crevasse":
        # Whether the rover can stand on two wheel pairs, links at their stops, while the third
        # hangs over a gap wider than the tire (decides crossing at depths below the drops).
        out["stance"] = crevasse_stances(v)
    return out


def _width_search(base: Trial, spec: SearchSpec, depth: float | None):
    """``search`` over the crevasse width at a fixed depth: sizes become widths."""
    import dataclasses

    inner = search(dataclasses.replace(base, size=depth), spec)
    trials = next(inner)
    try:
        while True:
            widths = [dataclasses.replace(t, width=t.size, size=depth) for t in trials]
            res = yield widths
            for r, t in zip(res, trials):
                r["size"] = t.size
            trials = inner.send(res)
    except StopIteration as stop:
        return stop.value


def sweep(
    study: str,
    grid_items: Sequence[str],
    *,
    vehicle: str = "rocky3",
    terrain: str | None = None,
    soil: str | None = None,
    spec: SearchSpec | None = None,
    hold_yaw: bool = False,
    max_time: float = 150.0,
    traction_law: str = "optimal",
    allow_interference: bool = False,
    runner: Runner | None = None,
) -> list[dict[str, Any]]:
    """The study at every point of the grid; one row per point: the swept values, the max
    size and the efficiency / average power at every size tried."""
    if study not in STUDY_TERRAINS:
        raise ParameterError("study", study, f"allowed: {', '.join(STUDY_TERRAINS)}")
    grid = parse_grid(grid_items)
    base_v = load_vehicle(vehicle)
    points = sweep_grid(grid)
    gens, meta = [], []
    for pt in points:
        v, s = vehicle_with(base_v, pt)
        t = Trial(
            v,
            terrain or STUDY_TERRAINS[study][0],
            None,
            soil=s or soil,
            hold_yaw=hold_yaw,
            max_time=max_time,
            traction_law=traction_law,
            allow_interference=allow_interference,
            tag=tuple(sorted(pt.items())),
        )
        gens.append(search(t, spec or SearchSpec()))
        meta.append(pt)
    runner = runner or Runner(jobs=1)
    results = drive_all(gens, runner.map)
    rows = []
    for pt, res in zip(meta, results):
        rows.append({**pt, "max_m": res["max"], "monotone": res["monotone"], "trials": res["trials"]})
    return rows


def fault_study(
    study: str,
    *,
    vehicle: str = "rocky3",
    terrain: str | None = None,
    soil: str | None = None,
    faults: Sequence[str] | None = None,
    spec: SearchSpec | None = None,
    max_time: float = 150.0,
    traction_law: str = "optimal",
    allow_interference: bool = False,
    runner: Runner | None = None,
) -> dict[str, Any]:
    """The study (climb, crevasse or tip) without faults and with each fault alone
    (``<wheel>.drive=<fault>``; default: every wheel free, then locked): the largest size
    passed with each, its change against no fault (m) and the first failure's outcome."""
    if study not in STUDY_TERRAINS:
        raise ParameterError("study", study, f"allowed: {', '.join(STUDY_TERRAINS)}")
    faults = list(faults) if faults else [f"{w}.drive={f}" for f in ("free", "locked") for w in WHEEL_NAMES]
    base = load_vehicle(vehicle)
    cases = [("none", base)] + [(f, base.replace(faults=[f])) for f in faults]
    terrain = terrain or STUDY_TERRAINS[study][0]
    gens = [
        search(
            Trial(
                v,
                terrain,
                None,
                soil=soil,
                max_time=max_time,
                traction_law=traction_law,
                allow_interference=allow_interference,
                tag=(name,),
            ),
            spec or SearchSpec(),
        )
        for name, v in cases
    ]
    runner = runner or Runner(jobs=1)
    results = drive_all(gens, runner.map)
    healthy = results[0]["max"]
    rows = []
    for (name, _), res in zip(cases, results):
        fail = first_failure(res)
        change = None if res["max"] is None or healthy is None else round(res["max"] - healthy, 6)
        rows.append(
            {
                "fault": name,
                "max_m": res["max"],
                "change_m": change,
                "monotone": res["monotone"],
                "first_failure": None
                if fail is None
                else {"size_m": fail["size"], "outcome": fail["outcome"]},
            }
        )
    return {
        "study": study,
        "vehicle": base.name,
        "terrain": terrain,
        "soil": soil,
        "measure": STUDY_TERRAINS[study][1],
        "traction_law": traction_law,
        "allow_interference": allow_interference,
        "fault_rows": rows,
    }


COMPARE_CASES = [
    ("terrain_I", "climb"),
    ("terrain_II", "climb"),
    ("terrain_III", "climb"),
    ("terrain_IV", "climb"),
    ("terrain_V", "crevasse"),
    ("terrain_VI", "crevasse"),
]
#: What compare reports at half the smaller maximum, over the feature window (``model.window``:
#: from wheel one on the feature's first node to every wheel past its last), as the thesis
#: compares designs: the efficiency m_t g (height gained) / energy where the rover ends higher
#: (the ramps I and II), with the figure that also counts the sand's rolling-resistance work
#: beside it; where it comes back down (III, IV) or crosses a crevasse (V, VI) the height gained
#: is ~0 and the average power (energy / time) says more. The same for the ``_thesis`` presets.
HALF_FIGURE = {"terrain_I": "efficiency", "terrain_II": "efficiency"}


def half_figure(terrain: str) -> str:
    """The figure ``compare`` gives at half the smaller maximum on ``terrain`` (see ``HALF_FIGURE``)."""
    return HALF_FIGURE.get(terrain.removesuffix("_thesis"), "average_power_W")


def compare_cases(terrains: Sequence[str] | None) -> list[tuple[str, str]]:
    """The (terrain, study) cases of ``compare`` for ``terrains`` (None: terrains I-VI): each of
    terrains I-VI or its ``_thesis`` preset (the thesis's mesh), in the order I-VI."""
    if terrains is None:
        return list(COMPARE_CASES)
    allowed = [t for base, _ in COMPARE_CASES for t in (base, f"{base}_thesis")]
    unknown = [t for t in terrains if t not in allowed]
    if unknown or not terrains:
        raise ParameterError("terrains", list(terrains), f"allowed: {', '.join(allowed)}")
    return [(t, study) for base, study in COMPARE_CASES for t in (base, f"{base}_thesis") if t in terrains]


def _compare_maxima(
    vs: list[VehicleParams],
    cases: list[tuple[str, str]],
    soils: Sequence[str],
    spec: SearchSpec | None,
    rules: dict[str, Any],
    runner: Runner,
) -> dict[tuple[str, str, str, str], dict[str, Any]]:
    """The search of every design over every (terrain, study) case and soil, run together:
    (terrain, study, soil, vehicle name) -> the search's result (``max`` in m)."""
    gens, keys = [], []
    for terr, study in cases:
        for soil in soils:
            for v in vs:
                gens.append(search(Trial(v, terr, None, soil=soil, **rules), spec or SearchSpec()))
                keys.append((terr, study, soil, v.name))
    return dict(zip(keys, drive_all(gens, runner.map)))


def _compare_halves(
    vs: list[VehicleParams],
    cases: list[tuple[str, str]],
    soils: Sequence[str],
    res: dict[tuple[str, str, str, str], dict[str, Any]],
    rules: dict[str, Any],
    runner: Runner,
) -> dict[tuple[str, str, str, str, float], dict[str, Any]]:
    """Both designs at half the smaller maximum of each case and soil where both have one:
    (terrain, study, soil, vehicle name, size m) -> the trial's result."""
    half_trials, half_keys = [], []
    for terr, study in cases:
        for soil in soils:
            ms = [res[(terr, study, soil, v.name)]["max"] for v in vs]
            if all(m is not None for m in ms):
                h = round(0.5 * min(ms), 4)
                for v in vs:
                    half_trials.append(Trial(v, terr, h, soil=soil, **rules))
                    half_keys.append((terr, study, soil, v.name, h))
    return dict(zip(half_keys, runner.map(half_trials))) if half_trials else {}


def _compare_row(
    vs: list[VehicleParams],
    case: tuple[str, str, str],
    res: dict[tuple[str, str, str, str], dict[str, Any]],
    half: dict[tuple[str, str, str, str, float], dict[str, Any]],
) -> dict[str, Any]:
    """The row of ``compare`` for ``case`` (terrain, study, soil): both designs' max (m), the
    change (%), and each design's figure at half the smaller maximum."""
    terr, study, soil = case
    a, b = (res[(terr, study, soil, v.name)]["max"] for v in vs)
    row = {
        "terrain": terr,
        "study": study,
        "soil": soil,
        "measure": STUDY_TERRAINS[study][1],
        f"max_{vs[0].name}": a,
        f"max_{vs[1].name}": b,
        "change_percent": (100.0 * (b - a) / a) if a and b is not None else None,
    }
    for k, v in half.items():
        if k[:3] == (terr, study, soil):
            key = half_figure(terr)
            w = v.get("window") or {}
            cell = {
                "size": k[4],
                "passed": v["passed"],
                "over": "feature window",
                key: w.get(key),
                "window_time_s": w.get("time_s"),
                "window_energy_J": w.get("energy_J"),
                "whole_run": {key: v[key], "sim_time_s": v["sim_time_s"], "energy_J": v["energy_J"]},
            }
            if key == "efficiency":  # and with the sand's rolling-resistance work counted
                cell["efficiency_with_soil_work"] = w.get("efficiency_with_soil_work")
            row[f"at_half_{k[3]}"] = cell
    return row


def compare(
    vehicles: Sequence[str],
    *,
    terrains: Sequence[str] | None = None,
    soils: Sequence[str] = ("rock", "sand"),
    spec: SearchSpec | None = None,
    max_time: float = 150.0,
    traction_law: str = "optimal",
    allow_interference: bool = False,
    runner: Runner | None = None,
) -> dict[str, Any]:
    """Two designs over terrains I-VI (or their ``_thesis`` presets) on rock and sand: the max
    height or depth of each, the change in percent, and the efficiency (ramps I, II) or average
    power (III-VI, see ``HALF_FIGURE``) of both at half the smaller maximum, over the feature
    window (the whole run's beside it)."""
    if len(vehicles) != 2:
        raise ParameterError("vehicles", list(vehicles), "compare takes exactly two vehicles")
    cases = compare_cases(terrains)
    vs = [load_vehicle(v) for v in vehicles]
    runner = runner or Runner(jobs=1)
    # every trial's limits and rules
    rules = dict(max_time=max_time, traction_law=traction_law, allow_interference=allow_interference)
    res = _compare_maxima(vs, cases, soils, spec, rules, runner)
    # both designs at half the smaller maximum
    half = _compare_halves(vs, cases, soils, res, rules, runner)
    rows = [_compare_row(vs, (terr, study, soil), res, half) for terr, study in cases for soil in soils]
    return {
        "vehicles": [v.name for v in vs],
        "traction_law": traction_law,
        "allow_interference": allow_interference,
        "rows": rows,
        "searches": {"/".join(k): r for k, r in res.items()},
    }
