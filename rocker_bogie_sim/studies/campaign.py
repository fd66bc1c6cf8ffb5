"""Mission campaigns: N autonomous missions (``model.mission.run_mission``, no ROS) over
terrains, vehicles, faults and settings drawn from a spec, each deterministic given its seed;
on local processes or a Dask distributed scheduler; one JSON line a mission, appended as
missions finish, so a killed campaign resumes where it stopped; a report and a comparison.

    rocker_bogie campaign run SPEC.yaml --out DIR [--missions N] [--jobs J | --scheduler tcp://..]
    rocker_bogie campaign report DIR
    rocker_bogie campaign compare DIR_A DIR_B

The spec, its checks and the missions drawn from it: ``studies.campaign_spec`` (and
docs/campaigns.md).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, ParameterError
from .campaign_spec import SETTINGS, CampaignSpec, _build, load_spec, mission, missions

__all__ = [
    "CampaignSpec",
    "load_spec",
    "missions",
    "run_one",
    "run_campaign",
    "read_rows",
    "report",
    "compare",
    "wilson_interval",
    "fisher_exact",
    "mcnemar_exact",
    "reason_of",
    "WORLD_KEYS",
]

#: What makes a mission's world (its terrain, rover and task): two campaigns that share these
#: mission by mission are paired (``compare``).
WORLD_KEYS = ("terrain", "start", "goal", "vehicle", "vehicle_overrides", "faults")
#: The figures of a sensed mission's perception kept in its row (``Navigator.perception_counts``).
PERCEPTION_FIGURES = ("verdicts_overturned", "plans_changed_by_sight", "followed_unknown_max")
#: Fields of a row that depend on the machine, not on the mission: left out of comparisons.
MACHINE_FIELDS = ("wall_s", "cpu_s", "worker")
#: The detail text kept in a row (the planner's reasons can run to kilobytes).
DETAIL_CHARS = 240


# -- one mission --------------------------------------------------------------------------------


def reason_of(outcome: str, detail: str) -> str:
    """The failure reason of a mission (``arrived`` when it did): the rover's end (tipped,
    off_map, ...), or why the planner stopped (``no_safe_ray``, ``scan_off_map``,
    ``no_answer``), ``timeout``, ``no_start`` (the rover cannot be placed)."""
    if outcome == "stopped":
        if detail.startswith("no safe ray"):
            return "no_safe_ray"
        if detail.startswith("every ray of the scan leaves the map"):
            return "scan_off_map"
        if detail.startswith("no answer"):
            return "no_answer"
        return "stopped_other"
    return outcome


def run_one(m: Mapping[str, Any], threads: int = 1) -> dict[str, Any]:
    """Run mission ``m`` (``mission``) in this process and return its row: the mission, and
    what came of it (outcome, reason, time s, distance m, energy J, final pose, plans,
    promises, stalls, largest roll and pitch rad, progress toward the goal) with the wall and
    CPU seconds it took here. A mission whose start cannot be placed ends ``no_start``."""
    from ..model.mission import run_mission

    w0, c0 = time.perf_counter(), time.process_time()
    vehicle, terrain, start, goal, settings = _build(m)
    d0 = math.hypot(goal[0] - start[0], goal[1] - start[1])
    try:
        out = run_mission(
            vehicle,
            terrain,
            start,
            goal,
            control_rate=float(m["control_rate"]),
            max_time=float(m["max_time"]),
            threads=threads,
            **settings,
        )
    except ParameterError as exc:
        if exc.field != "start":
            raise
        out = {"outcome": "no_start", "detail": str(exc), "final": list(start), "time_s": 0.0,
               "distance_m": 0.0, "energy_J": 0.0, "plans": 0}  # fmt: skip
    final = out["final"]
    w1 = out.get("wheel_one", final[:2])  # the goal is wheel one's (the planner's rule)
    left = math.hypot(goal[0] - w1[0], goal[1] - w1[1])
    row = dict(m)
    row.update(
        outcome=out["outcome"],
        reason=reason_of(out["outcome"], out.get("detail", "")),
        detail=out.get("detail", "")[:DETAIL_CHARS],
        start_pose=list(start),
        goal_xy=list(goal),
        goal_distance_m=d0,
        time_s=out["time_s"],
        distance_m=out["distance_m"],
        energy_J=out["energy_J"],
        final=final,
        wheel_one=list(w1),
        goal_left_m=left,
        progress=1.0 - left / d0 if d0 > 0 else 1.0,
        **{
            k: out.get(k)
            for k in (
                "plans",
                "promises_kept",
                "promises_broken",
                "lookaheads",
                "lookahead_rover_steps",
                "stalls",
                "max_roll_rad",
                "max_pitch_rad",
                "rover_status",
            )
        },  # fmt: skip
        **{k: out[k] for k in PERCEPTION_FIGURES if k in out},
        map_known_area_m2=(out.get("map") or {}).get("known_area_m2"),
        wall_s=round(time.perf_counter() - w0, 3),
        cpu_s=round(time.process_time() - c0, 3),
        worker=os.getpid(),
    )
    return row


# -- running a campaign -----------------------------------------------------------------------------


def read_rows(path: Path, digest: str | None = None, repair: bool = False) -> list[dict[str, Any]]:
    """The rows of a results file (JSON lines); a last line cut short (a kill, or a campaign
    still writing it) is left out, and with ``repair`` (the campaign about to append) cut from
    the file. ``digest``: refuse rows of another campaign spec."""
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        if repair:
            with path.open("r+b") as fh:
                fh.truncate(end)
        data = data[:end]
    rows = []
    for k, line in enumerate(data.splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            raise ConfigError(f"{path}:{k}: not a JSON line") from None
        if digest is not None and row.get("campaign") != digest:
            raise ConfigError(
                f"{path}:{k}: a row of campaign {row.get('campaign')}, not of this spec ({digest}); "
                "write to another --out"
            )
        rows.append(row)
    return rows


def _progress(done: int, total: int, t0: float) -> None:
    pct = int(100 * done / max(total, 1))
    rate = done / max(time.monotonic() - t0, 1e-9)
    sys.stderr.write(f"\r[{'#' * (pct // 4):<25s}] {done}/{total} missions ({rate:.2f}/s)")
    sys.stderr.flush()


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    jobs: int | None = None,
    scheduler: str | Any | None = None,
    progress: bool = False,
    on_row: Callable[[dict], None] | None = None,
) -> dict[str, Any]:
    """Run every mission of ``spec`` not yet in ``out``/missions.jsonl (a re-run skips the
    finished ones) on ``jobs`` local processes (1: in this process) or on the Dask scheduler
    at ``scheduler`` (an address, or a ``distributed.Client``; a worker lost mid-mission has
    its mission run again elsewhere), appending each row as it finishes. Returns counts."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "campaign.json").write_text(
        json.dumps({"digest": spec.digest, "spec": spec.raw}, indent=1, default=str)
    )
    path = out / "missions.jsonl"
    done = {r["mission"] for r in read_rows(path, spec.digest, repair=True)}
    todo = [i for i in range(spec.count) if i not in done]
    t0 = time.monotonic()
    finished = 0

    def keep(row: dict) -> None:
        nonlocal finished
        with path.open("a") as fh:
            fh.write(json.dumps(row, sort_keys=True) + "\n")
            fh.flush()
        finished += 1
        if on_row is not None:
            on_row(row)
        if progress:
            _progress(len(done) + finished, spec.count, t0)

    jobs = jobs or os.cpu_count() or 1
    if scheduler is not None:
        from distributed import as_completed

        from .runner import dask_client

        client = dask_client(scheduler) if isinstance(scheduler, str) else scheduler
        try:
            futures = [
                client.submit(run_one, mission(spec, i), key=f"mission-{spec.digest}-{i}", retries=3)
                for i in todo
            ]
            for fut in as_completed(futures):
                keep(fut.result())
        finally:
            if client is not scheduler:
                client.close()
    elif jobs > 1 and len(todo) > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed as done_as_completed

        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futs = [pool.submit(run_one, mission(spec, i)) for i in todo]
            try:
                for f in done_as_completed(futs):
                    keep(f.result())
            except BaseException:
                for f in futs:
                    f.cancel()
                raise
    else:
        for i in todo:
            keep(run_one(mission(spec, i)))
    if progress:
        sys.stderr.write("\n")
    return {
        "campaign": spec.name,
        "digest": spec.digest,
        "missions": spec.count,
        "skipped": len(done),
        "ran": finished,
        "wall_s": round(time.monotonic() - t0, 3),
        "results": str(path),
    }


# -- statistics ----------------------------------------------------------------------------------


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a success rate k/n (default 95 %)."""
    if n <= 0:
        return (0.0, 1.0)
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def _log_comb(n: int, k: int) -> float:
    return math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1)


def fisher_exact(a: int, b: int, c: int, d: int) -> float:
    """Two-sided p of Fisher's exact test of the 2 x 2 table [[a, b], [c, d]] (rows: the two
    campaigns, columns: arrived, failed): the probability, with the margins fixed, of a table
    at most as likely as this one."""
    r1, c1, n = a + b, a + c, a + b + c + d
    lo, hi = max(0, c1 - (n - r1)), min(r1, c1)

    def logp(x: int) -> float:
        return _log_comb(r1, x) + _log_comb(n - r1, c1 - x) - _log_comb(n, c1)

    p0 = logp(a)
    total = sum(math.exp(lp) for x in range(lo, hi + 1) if (lp := logp(x)) <= p0 + 1e-7)
    return min(1.0, total)


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided p of the exact McNemar test: of the missions where exactly one campaign
    arrived, ``b`` where only A did and ``c`` where only B did (binomial, p = 1/2)."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.exp(_log_comb(n, x) - n * math.log(2)) for x in range(k + 1))
    return min(1.0, 2 * tail)


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    v = np.asarray([x for x in values if x is not None], float)
    if v.size == 0:
        return {"n": 0, "mean": None, "median": None, "p10": None, "p90": None, "min": None, "max": None}
    return {
        "n": int(v.size),
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p10": float(np.percentile(v, 10)),
        "p90": float(np.percentile(v, 90)),
        "min": float(v.min()),
        "max": float(v.max()),
    }


def _frame(row: Mapping[str, Any]) -> tuple[float, float]:
    """Where a mission ended in its start -> goal frame: (along, across), the along distance
    as a fraction of the start-goal distance, the across in m (left positive)."""
    (sx, sy), (gx, gy) = row["start_pose"][:2], row["goal_xy"]
    fx, fy = row["final"][:2]
    d = math.hypot(gx - sx, gy - sy) or 1.0
    ux, uy = (gx - sx) / d, (gy - sy) / d
    return ((fx - sx) * ux + (fy - sy) * uy) / d, -(fx - sx) * uy + (fy - sy) * ux


def report(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success rate with its 95 % Wilson interval; outcome and failure-reason counts; time,
    energy and distance distributions (of the arrived missions, and of all); stalls, tips,
    broken promises; where the failures ended; the success rate against each drawn number."""
    rows = sorted(rows, key=lambda r: r["mission"])
    n = len(rows)
    ok = [r for r in rows if r["outcome"] == "arrived"]
    failed = [r for r in rows if r["outcome"] != "arrived"]
    reasons: dict[str, int] = {}
    for r in failed:
        reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    where = {}
    for reason in reasons:
        pts = [_frame(r) for r in failed if r["reason"] == reason]
        where[reason] = {
            "along_fraction": _stats([p[0] for p in pts]),
            "across_m": _stats([p[1] for p in pts]),
        }
    by_draw = {}
    for path in _drawn_numbers(rows):
        vals = np.array([_get(r, path) for r in rows], float)
        edges = np.unique(np.percentile(vals, [0, 25, 50, 75, 100]))
        bins = []
        for k in range(len(edges) - 1):
            lo, hi = edges[k], edges[k + 1]
            sel = [r for r, v in zip(rows, vals) if lo <= v <= hi and (k == len(edges) - 2 or v < hi)]
            a = sum(r["outcome"] == "arrived" for r in sel)
            bins.append({"from": float(lo), "to": float(hi), "missions": len(sel), "arrived": a,
                         "success_rate": a / len(sel) if sel else None,
                         "ci95": list(wilson_interval(a, len(sel)))})  # fmt: skip
        by_draw[path] = bins
    lo, hi = wilson_interval(len(ok), n)
    return {
        "missions": n,
        "arrived": len(ok),
        "success_rate": len(ok) / n if n else None,
        "success_ci95": [lo, hi],
        "outcomes": dict(sorted(outcomes.items())),
        "failure_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
        "tipped": outcomes.get("tipped", 0),
        "missions_with_stalls": sum(1 for r in rows if (r.get("stalls") or 0) > 0),
        "promises_broken": sum(int(r.get("promises_broken") or 0) for r in rows),
        "arrived_time_s": _stats([r["time_s"] for r in ok]),
        "arrived_energy_J": _stats([r["energy_J"] for r in ok]),
        "arrived_distance_m": _stats([r["distance_m"] for r in ok]),
        "all_time_s": _stats([r["time_s"] for r in rows]),
        "all_energy_J": _stats([r["energy_J"] for r in rows]),
        "progress": _stats([r["progress"] for r in rows]),
        "failures_where": where,
        "success_by_draw": by_draw,
        "cpu_s_per_mission": _stats([r.get("cpu_s") for r in rows]),
    }


def _get(row: Mapping[str, Any], path: str) -> Any:
    d: Any = row
    for p in path.split("."):
        d = d[p]
    return d


def _drawn_numbers(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Paths of the numbers that vary between the missions (terrain, goal, settings)."""
    if not rows:
        return []
    out = []
    for section in ("terrain", "goal", *SETTINGS):
        for k, v in rows[0].get(section, {}).items():
            if section == "terrain" and k == "seed":
                continue
            if section == "goal" and k in ("x", "y") and "heading" in rows[0]["goal"]:
                continue  # a goal drawn by heading: its x and y follow from it
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                path = f"{section}.{k}"
                if len({_get(r, path) for r in rows}) > 1:
                    out.append(path)
    return out


def world(row: Mapping[str, Any]) -> str:
    """The mission's world (``WORLD_KEYS``) as canonical JSON: equal for paired missions."""
    return json.dumps({k: row.get(k) for k in WORLD_KEYS}, sort_keys=True)


def compare(
    rows_a: Sequence[Mapping[str, Any]], rows_b: Sequence[Mapping[str, Any]], alpha: float = 0.05
) -> dict[str, Any]:
    """Does setting B change the success rate of setting A beyond chance? Paired when the two
    campaigns ran the same worlds mission by mission (exact McNemar test on the missions
    where only one arrived), else Fisher's exact test on the 2 x 2 table; two-sided, at
    ``alpha``."""
    ka, na = sum(r["outcome"] == "arrived" for r in rows_a), len(rows_a)
    kb, nb = sum(r["outcome"] == "arrived" for r in rows_b), len(rows_b)
    by_a = {r["mission"]: r for r in rows_a}
    by_b = {r["mission"]: r for r in rows_b}
    paired = set(by_a) == set(by_b) and all(world(by_a[i]) == world(by_b[i]) for i in by_a)
    out: dict[str, Any] = {
        "a": {
            "missions": na,
            "arrived": ka,
            "success_rate": ka / na if na else None,
            "ci95": list(wilson_interval(ka, na)),
        },
        "b": {
            "missions": nb,
            "arrived": kb,
            "success_rate": kb / nb if nb else None,
            "ci95": list(wilson_interval(kb, nb)),
        },
        "difference": (kb / nb if nb else 0.0) - (ka / na if na else 0.0),
        "alpha": alpha,
    }
    if paired:
        only_a = sum(by_a[i]["outcome"] == "arrived" and by_b[i]["outcome"] != "arrived" for i in by_a)
        only_b = sum(by_b[i]["outcome"] == "arrived" and by_a[i]["outcome"] != "arrived" for i in by_a)
        p = mcnemar_exact(only_a, only_b)
        out.update(
            test="exact McNemar (paired: the same worlds)",
            only_a_arrived=only_a,
            only_b_arrived=only_b,
            p_value=p,
        )
    else:
        p = fisher_exact(ka, na - ka, kb, nb - kb)
        out.update(test="Fisher exact (unpaired)", p_value=p)
    out["significant"] = p < alpha
    out["verdict"] = (
        f"the success rate differs beyond chance (p = {p:.3g} < {alpha:g})"
        if p < alpha
        else f"no difference beyond chance shown (p = {p:.3g} >= {alpha:g})"
    )
    return out


# -- files -----------------------------------------------------------------------------------------


def _bars(rate: float, lo: float, hi: float) -> np.ndarray:
    """Error bars (2, 1) below and above ``rate`` to its interval [lo, hi]: never negative (at
    0/n or n/n the Wilson bound lands a rounding error on the wrong side of the rate, which
    matplotlib refuses)."""
    return np.array([[max(0.0, rate - lo)], [max(0.0, hi - rate)]])


def write_report(rows: Sequence[Mapping[str, Any]], out: Path) -> dict[str, str]:
    """report.json and the plots (report.png: time, energy and distance of the arrived
    missions, the success rate against each drawn number, where the failures ended)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rep = report(rows)
    (out / "report.json").write_text(json.dumps(rep, indent=1))
    ok = [r for r in rows if r["outcome"] == "arrived"]
    draws = list(rep["success_by_draw"])
    ncol = 3
    nrow = 2 + (len(draws) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(12, 3.4 * nrow), squeeze=False)
    for ax, key, label in zip(
        axes[0], ("time_s", "energy_J", "distance_m"), ("time (s)", "energy (J)", "distance (m)")
    ):
        ax.hist([r[key] for r in ok], bins=20, color="tab:blue")
        ax.set_xlabel(f"{label}, arrived missions")
        ax.set_ylabel("missions")
    ax = axes[1][0]
    reasons = list(rep["failure_reasons"])
    for reason in reasons:
        pts = np.array([_frame(r) for r in rows if r["outcome"] != "arrived" and r["reason"] == reason])
        ax.scatter(pts[:, 0], pts[:, 1], s=10, label=reason)
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.axvline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel("where it ended, along start -> goal (fraction)")
    ax.set_ylabel("across (m, left +)")
    if reasons:
        ax.legend(fontsize=7)
    ax = axes[1][1]
    ax.bar(range(len(reasons)), [rep["failure_reasons"][k] for k in reasons], color="tab:red")
    ax.set_xticks(range(len(reasons)), reasons, rotation=30, fontsize=7)
    ax.set_ylabel("failed missions")
    ax = axes[1][2]
    lo, hi = rep["success_ci95"]
    ax.bar(
        [0],
        [rep["success_rate"] or 0.0],
        yerr=_bars(rep["success_rate"] or 0.0, lo, hi),
    )
    ax.set_xticks([0], [f"{rep['arrived']}/{rep['missions']} arrived"])
    ax.set_ylim(0, 1)
    ax.set_ylabel("success rate (95 % Wilson)")
    for k, path in enumerate(draws):
        ax = axes[2 + k // ncol][k % ncol]
        bins = rep["success_by_draw"][path]
        mid = [(b["from"] + b["to"]) / 2 for b in bins]
        rate = [b["success_rate"] or 0.0 for b in bins]
        err = np.hstack([_bars(r, *b["ci95"]) for r, b in zip(rate, bins)])
        ax.errorbar(mid, rate, yerr=err, marker="o", capsize=3)
        ax.set_ylim(0, 1)
        ax.set_xlabel(path)
        ax.set_ylabel("success rate")
    for k in range(len(draws), (nrow - 2) * ncol):
        axes[2 + k // ncol][k % ncol].axis("off")
    fig.tight_layout()
    fig.savefig(out / "report.png", dpi=90)
    plt.close(fig)
    return {"json": str(out / "report.json"), "plot": str(out / "report.png")}
