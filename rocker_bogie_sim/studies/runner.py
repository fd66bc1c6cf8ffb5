"""Running the design studies (studies/trials.py): on all local cores, serially, or on a Dask
distributed cluster; with a progress bar; writing JSON, CSV, Markdown and PNG plots.

    rocker_bogie study climb    --vehicle V --terrain T --soil rock|sand [--gravity G] [--stops A] [--set k=v] --json
    rocker_bogie study crevasse --terrain terrain_V [--vary depth|width] ...
    rocker_bogie study tip      --terrain hill_one_side [--track W] [--hold-yaw] ...
    rocker_bogie study sweep    --study climb --grid b=0.08:0.14:0.02 --grid soil=rock,sand --out DIR
    rocker_bogie study compare  --vehicles rocky3 chottiner_1992_recommended --out DIR

Every trial is a pure function of its inputs, and searches ask for the same trials whatever
runs them, so serial, local-parallel and cluster runs give the same numbers.
"""
from __future__ import annotations

import csv
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Sequence

from ..errors import ParameterError, RockerBogieError
from ..model.params import VehicleParams, load_vehicle
from .trials import (SearchSpec, Trial, crevasse_stances, drive_all, parse_grid, run_trial, search, sweep_grid,
                            vehicle_with)

__all__ = ["Runner", "climb_like", "sweep", "compare", "STUDY_TERRAINS"]

#: The default terrain and what "size" means for each study.
STUDY_TERRAINS = {"climb": ("terrain_I", "height"), "crevasse": ("terrain_V", "depth"), "tip": ("hill_one_side", "height")}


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
            try:
                from distributed import Client
            except ImportError as exc:  # pragma: no cover - pinned in requirements.txt
                raise RockerBogieError(f"--scheduler needs dask distributed: {exc}") from None
            try:
                self._client = Client(self.scheduler, timeout=30)
            except (OSError, TimeoutError) as exc:
                raise RockerBogieError(f"cannot reach the Dask scheduler at {self.scheduler}: {exc}") from None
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
            sys.stderr.write(f"\r[{'#' * (pct // 4):<25s}] {self.done} trials done ({self.total} asked so far)")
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


def _vehicle(name: str, sets: dict[str, Any], gravity: float | None, stops: float | None, track: float | None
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


def climb_like(study: str, *, vehicle: str = "rocky3", terrain: str | None = None, soil: str | None = None,
               gravity: float | None = None, stops: float | None = None, track: float | None = None,
               sets: dict[str, Any] | None = None, spec: SearchSpec | None = None, vary: str = "depth",
               width: float | None = None, depth: float | None = None, hold_yaw: bool = False,
               max_time: float = 150.0, runner: Runner | None = None) -> dict[str, Any]:
    """One search (climb, crevasse or tip): the largest feature size that passes, to the
    search's resolution, with every trial's outcome, time, work and efficiency."""
    if study not in STUDY_TERRAINS:
        raise ParameterError("study", study, f"allowed: {', '.join(STUDY_TERRAINS)}")
    v = _vehicle(vehicle, sets or {}, gravity, stops, track)
    terrain = terrain or STUDY_TERRAINS[study][0]
    measure = STUDY_TERRAINS[study][1]
    base = Trial(v, terrain, None, soil=soil, width=width, hold_yaw=hold_yaw, max_time=max_time)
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
    out = {"study": study, "vehicle": v.name, "terrain": terrain, "soil": soil, "measure": measure,
           f"max_{measure}_m": res["max"], "resolution_m": spec.resolution, "monotone": res["monotone"],
           "note": res["note"], "hold_yaw": hold_yaw, "gravity": v.g, "stops": [v.stop_min, v.stop_max],
           "track": v.track, "trials": res["trials"]}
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


def sweep(study: str, grid_items: Sequence[str], *, vehicle: str = "rocky3", terrain: str | None = None,
          soil: str | None = None, spec: SearchSpec | None = None, hold_yaw: bool = False, max_time: float = 150.0,
          runner: Runner | None = None) -> list[dict[str, Any]]:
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
        t = Trial(v, terrain or STUDY_TERRAINS[study][0], None, soil=s or soil, hold_yaw=hold_yaw, max_time=max_time,
                  tag=tuple(sorted(pt.items())))
        gens.append(search(t, spec or SearchSpec()))
        meta.append(pt)
    runner = runner or Runner(jobs=1)
    results = drive_all(gens, runner.map)
    rows = []
    for pt, res in zip(meta, results):
        rows.append({**pt, "max_m": res["max"], "monotone": res["monotone"], "trials": res["trials"]})
    return rows


def write_sweep(rows: list[dict], out: Path, study: str) -> dict[str, str]:
    """sweep.csv (one row per grid point and size tried), sweep.json, and the plots: max size
    against each swept parameter, efficiency against feature size."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    names = [k for k in rows[0] if k not in ("max_m", "monotone", "trials")]
    files = {}
    with (out / "sweep.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names + ["max_m", "size_m", "outcome", "passed", "sim_time_s", "work_J", "energy_J", "efficiency",
                            "average_power_W", "max_roll_rad", "max_pitch_rad"])
        for r in rows:
            for t in r["trials"]:
                w.writerow([r[n] for n in names] + [r["max_m"], t["size"], t["outcome"], t["passed"], t["sim_time_s"],
                                                    t["work_J"], t["energy_J"], t["efficiency"], t["average_power_W"],
                                                    t["max_roll_rad"], t["max_pitch_rad"]])
    files["csv"] = str(out / "sweep.csv")
    (out / "sweep.json").write_text(json.dumps(rows, indent=2))
    files["json"] = str(out / "sweep.json")
    for n in names:
        fig, ax = plt.subplots(figsize=(5, 3.5))
        others = [m for m in names if m != n]
        groups: dict[tuple, list] = {}
        for r in rows:
            groups.setdefault(tuple(r[m] for m in others), []).append(r)
        for key, rs in groups.items():
            rs = sorted(rs, key=lambda r: r[n])
            ax.plot([r[n] for r in rs], [r["max_m"] if r["max_m"] is not None else math.nan for r in rs], "o-",
                    label=", ".join(f"{m}={v}" for m, v in zip(others, key)) or None)
        ax.set_xlabel(n)
        ax.set_ylabel(f"max {STUDY_TERRAINS[study][1]} (m)")
        ax.set_title(f"{study}: max {STUDY_TERRAINS[study][1]} against {n}")
        if others:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / f"max_vs_{n}.png", dpi=110)
        plt.close(fig)
        files[f"max_vs_{n}"] = str(out / f"max_vs_{n}.png")
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for r in rows:
        pts = [(t["size"], t["efficiency"]) for t in r["trials"] if t["passed"] and t["efficiency"] is not None]
        if pts:
            ax.plot(*zip(*sorted(pts)), "o-", label=", ".join(f"{m}={r[m]}" for m in names))
    ax.set_xlabel(f"{STUDY_TERRAINS[study][1]} (m)")
    ax.set_ylabel("efficiency (m g h / energy)")
    ax.set_title("efficiency against feature size (runs that got over)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "efficiency_vs_size.png", dpi=110)
    plt.close(fig)
    files["efficiency_vs_size"] = str(out / "efficiency_vs_size.png")
    return files


def plot_search(result: dict, path: Path) -> Path:
    """Outcome and efficiency at every size tried by one search."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result["trials"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ok = [t for t in tr if t["passed"]]
    bad = [t for t in tr if not t["passed"]]
    ax.plot([t["size"] for t in ok], [t["efficiency"] if t["efficiency"] is not None else 0 for t in ok], "go",
            label="got over: efficiency")
    ax.plot([t["size"] for t in bad], [0.0] * len(bad), "rx", label="failed (" + ", ".join(sorted({t['outcome'] for t in bad})) + ")")
    m = result.get(f"max_{result['measure']}_m")
    if m is not None:
        ax.axvline(m, color="k", ls="--", lw=1, label=f"max {m:.2f} m")
    ax.set_xlabel(f"{result['measure']} (m)")
    ax.set_ylabel("efficiency")
    ax.set_title(f"{result['study']}: {result['vehicle']} on {result['terrain']} ({result['soil'] or 'its soil'})")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


COMPARE_CASES = [("terrain_I", "climb"), ("terrain_II", "climb"), ("terrain_III", "climb"), ("terrain_IV", "climb"),
                 ("terrain_V", "crevasse"), ("terrain_VI", "crevasse")]
#: What compare reports at half the smaller maximum: the efficiency m_t g (height gained) /
#: energy where the rover ends higher (the ramps I and II); where it comes back down (III, IV)
#: or crosses a crevasse (V, VI) the height gained is ~0 and the average power (energy / time) says more.
HALF_FIGURE = {"terrain_I": "efficiency", "terrain_II": "efficiency"}


def _half_figure(terrain: str) -> str:
    return HALF_FIGURE.get(terrain, "average_power_W")


def compare(vehicles: Sequence[str], *, terrains: Sequence[str] | None = None, soils: Sequence[str] = ("rock", "sand"),
            spec: SearchSpec | None = None, max_time: float = 150.0, runner: Runner | None = None) -> dict[str, Any]:
    """Two designs over terrains I-VI on rock and sand: the max height or depth of each, the
    change in percent, and the efficiency (ramps I, II) or average power (III-VI, see
    ``HALF_FIGURE``) of both at half the smaller maximum."""
    if len(vehicles) != 2:
        raise ParameterError("vehicles", list(vehicles), "compare takes exactly two vehicles")
    cases = [(t, s) for t, s in COMPARE_CASES if terrains is None or t in terrains]
    if not cases:
        raise ParameterError("terrains", terrains, f"allowed: {', '.join(t for t, _ in COMPARE_CASES)}")
    vs = [load_vehicle(v) for v in vehicles]
    runner = runner or Runner(jobs=1)
    gens, keys = [], []
    for terr, study in cases:
        for soil in soils:
            for v in vs:
                gens.append(search(Trial(v, terr, None, soil=soil, max_time=max_time), spec or SearchSpec()))
                keys.append((terr, study, soil, v.name))
    res = dict(zip(keys, drive_all(gens, runner.map)))
    # both designs at half the smaller maximum
    half_trials, half_keys = [], []
    for terr, study in cases:
        for soil in soils:
            ms = [res[(terr, study, soil, v.name)]["max"] for v in vs]
            if all(m is not None for m in ms):
                h = round(0.5 * min(ms), 4)
                for v in vs:
                    half_trials.append(Trial(v, terr, h, soil=soil, max_time=max_time))
                    half_keys.append((terr, study, soil, v.name, h))
    half = dict(zip(half_keys, runner.map(half_trials))) if half_trials else {}
    rows = []
    for terr, study in cases:
        for soil in soils:
            a, b = (res[(terr, study, soil, v.name)]["max"] for v in vs)
            row = {"terrain": terr, "study": study, "soil": soil, "measure": STUDY_TERRAINS[study][1],
                   f"max_{vs[0].name}": a, f"max_{vs[1].name}": b,
                   "change_percent": (100.0 * (b - a) / a) if a and b is not None else None}
            for k, v in half.items():
                if k[:3] == (terr, study, soil):
                    key = _half_figure(terr)
                    row[f"at_half_{k[3]}"] = {"size": k[4], "passed": v["passed"], key: v[key]}
            rows.append(row)
    return {"vehicles": [v.name for v in vs], "rows": rows,
            "searches": {"/".join(k): r for k, r in res.items()}}


def write_compare(result: dict, out: Path) -> dict[str, str]:
    """compare.md (the table, with the plots beside it), compare.json and two PNGs."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    a, b = result["vehicles"]
    rows = result["rows"]
    fmt = lambda v, d=2: "-" if v is None else (f"{v:.{d}f}" if isinstance(v, float) else str(v))  # noqa: E731
    lines = [f"# {a} against {b}", "", "![maximum sizes](compare_max.png) ![at half the smaller maximum](compare_half.png)", "",
             f"| terrain | soil | measure | {a} max (m) | {b} max (m) | change (%) | at half the smaller max: {a} | {b} |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        def half(name):
            h = r.get(f"at_half_{name}")
            if not h:
                return "-"
            key = _half_figure(r["terrain"])
            unit = "" if key == "efficiency" else " W"
            return f"{fmt(h[key], 3)}{unit} at {h['size']:.3f} m" + ("" if h["passed"] else " (failed)")
        lines.append(f"| {r['terrain']} | {r['soil']} | {r['measure']} | {fmt(r['max_' + a])} | {fmt(r['max_' + b])} | "
                     f"{fmt(r['change_percent'], 1)} | {half(a)} | {half(b)} |")
    lines += ["", "Efficiency = m_t g (height gained) / energy (terrains I, II); average power = energy / time "
              "(III and IV, which the rover comes back down, and the crevasses V and VI).",
              "Generated by `rocker_bogie study compare`."]
    (out / "compare.md").write_text("\n".join(lines) + "\n")
    (out / "compare.json").write_text(json.dumps(result, indent=2))
    labels = [f"{r['terrain'].replace('terrain_', '')}\n{r['soil']}" for r in rows]
    x = list(range(len(rows)))
    def half_figure(r, name):
        h = r.get(f"at_half_{name}") or {}
        return h.get(_half_figure(r["terrain"]))

    def bars(path, value, ylabel):  # the two designs side by side, one group per terrain and soil
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for name, off in ((a, -0.2), (b, 0.2)):
            ax.bar([i + off for i in x], [value(r, name) or 0 for r in rows], width=0.4, label=name)
        ax.set_xticks(x, labels)
        ax.set_ylabel(ylabel)
        ax.legend()
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)

    bars(out / "compare_max.png", lambda r, name: r[f"max_{name}"], "max height / depth (m)")
    bars(out / "compare_half.png", half_figure, "efficiency (I, II) / average power W (III-VI)")
    return {"markdown": str(out / "compare.md"), "json": str(out / "compare.json"),
            "max_plot": str(out / "compare_max.png"), "half_plot": str(out / "compare_half.png")}
