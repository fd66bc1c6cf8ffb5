"""Look-ahead speed and the agreement of coarse time steps with fine ones. Prints one JSON object.

    python benchmarks/lookahead.py [--steps 0.05 0.1 0.2 0.4] [--rest-stall-time 1.0]
        [--stall-rests 2] [--refine-step 0.05] [--refine-force 1.0] [--joint-tolerance 0.1]
        [--candidates 64] [--threads 2] [--repeats 3] [--quick]

For every start pose of the set (mars_random at five poses, hill_ahead at three, the six
specified terrains, side_slope and hill_one_side at their start), 64 candidate points 2 m away
at headings within +/- 60 deg of the rover's are judged by ``evaluate_candidates`` with each
base time step, the look-ahead's early stalls (at rest at the traction limit for
``--rest-stall-time`` s, or stopped by it ``--stall-rests`` times without progress) and its
refined steps (a step that changed the run abruptly retaken at ``--refine-step`` s; 0: off)
and its settle tolerance (``--joint-tolerance`` N m); the verdicts of every step are compared
with those of a reference run at the finest step without the early stalls and at the
simulator's settle tolerance (the controller's joint_tolerance), whose stalls are the
simulator's own (no progress for the controller's stall_time; the same reason counts as
agreement). Reported per step: the agreement over all
candidates (same reason; and same ok / not ok), the disagreements (reference -> this step),
the wall time per 64-candidate evaluation (mean and worst over the poses, cold compile
excluded: a warm-up runs first) and the rover-steps per second. Each evaluation is timed
``--repeats`` times (the same work each time: the runs are checked to give the same verdicts);
a pose's wall time is the median of its runs, and the best run is given beside it.
``--quick``: mars_random at (5, 5) only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections import Counter

import numpy as np

from rocker_bogie_sim.model.lookahead import LookaheadParams, evaluate_candidates
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.terrain import load_terrain

POSES = [
    ("mars_random", 5.0, 5.0, 0.0),
    ("mars_random", 4.0, 6.0, 0.5),
    ("mars_random", 6.5, 4.0, -0.4),
    ("mars_random", 5.5, 7.0, 1.2),
    ("mars_random", 7.0, 6.5, 2.5),
    ("hill_ahead", None, None, None),
    ("hill_ahead", 2.5, 1.8, 0.4),
    ("hill_ahead", 3.0, 3.3, -0.5),
    ("terrain_I", None, None, None),
    ("terrain_II", None, None, None),
    ("terrain_III", None, None, None),
    ("terrain_IV", None, None, None),
    ("terrain_V", None, None, None),
    ("terrain_VI", None, None, None),
    ("side_slope", None, None, None),
    ("hill_one_side", None, None, None),
]


def fan(x, y, yaw, k, reach=2.0, half=np.radians(60.0)):
    hd = yaw + np.linspace(-half, half, k)
    return np.array([x, y]) + reach * np.stack([np.cos(hd), np.sin(hd)], -1)


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.4])
    ap.add_argument("--candidates", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rest-stall-time", type=float, default=LookaheadParams().rest_stall_time)
    ap.add_argument("--stall-rests", type=float, default=LookaheadParams().stall_rests)
    ap.add_argument("--refine-step", type=float, default=LookaheadParams().refine_step)
    ap.add_argument("--refine-force", type=float, default=LookaheadParams().refine_force)
    ap.add_argument("--joint-tolerance", type=float, default=LookaheadParams().joint_tolerance)
    a = ap.parse_args()
    a.repeats = max(1, a.repeats)
    return a


def time_step(p, t, start, pts, prm, dt: float, a) -> tuple[dict, list[str], bool, float, float]:
    """The candidates ``pts`` from ``start`` judged at base step ``dt``, ``a.repeats`` times:
    the pose's cell for that step, the first run's reasons, whether every run gave them, the
    median wall time and the (last run's) rover-steps per second of it."""
    runs, reasons = [], []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        r = evaluate_candidates(p, t, start, pts, prm, ControllerParams(dt=dt), threads=a.threads)
        runs.append(time.perf_counter() - t0)
        reasons.append([v.reason for v in r.verdicts])
    wall = float(np.median(runs))
    cell = {
        "wall_s": round(wall, 3),
        "wall_s_best": round(min(runs), 3),
        "wall_s_runs": [round(w, 3) for w in runs],
        "ok": sum(v.ok for v in r.verdicts),
        "rover_steps": r.rover_steps,
        "refined_steps": r.refined_steps,
    }
    return cell, reasons[0], all(rs == reasons[0] for rs in reasons), wall, r.rover_steps / wall


def step_results(a, verdicts, fine, walls, rates, identical) -> dict:
    """Per base step, over every pose: agreement with the reference's reasons ``fine``, the
    disagreements, the accepted fraction, the wall times and the rover-steps per second."""
    results = {}
    for dt in a.steps:
        v = verdicts[dt]
        results[f"dt={dt:g}"] = {
            "agreement_with_reference": round(float(np.mean([x == y for x, y in zip(v, fine)])), 4),
            "ok_agreement_with_reference": round(
                float(np.mean([(x == "ok") == (y == "ok") for x, y in zip(v, fine)])), 4
            ),
            "disagreements": dict(sorted(Counter(f"{y} -> {x}" for x, y in zip(v, fine) if x != y).items())),
            "ok_fraction": round(float(np.mean([x == "ok" for x in v])), 4),
            "wall_s_mean": round(float(np.mean(walls[dt])), 3),
            "wall_s_max": round(float(np.max(walls[dt])), 3),
            "identical_runs": identical[dt],
            "rover_steps_per_s": int(np.mean(rates[dt])),
        }
    return results


def main() -> None:
    a = parse_args()
    p = load_vehicle("rocky3")
    poses = POSES[:1] if a.quick else POSES
    prm = LookaheadParams(
        rest_stall_time=a.rest_stall_time,
        stall_rests=a.stall_rests,
        refine_step=a.refine_step,
        refine_force=a.refine_force,
        joint_tolerance=a.joint_tolerance,
    )
    fine_tolerance = ControllerParams().joint_tolerance
    reference = LookaheadParams(
        rest_stall_time=0.0, stall_rests=0.0, refine_step=0.0, joint_tolerance=fine_tolerance
    )
    t = load_terrain("mars_random")
    evaluate_candidates(p, t, (5.0, 5.0, 0.0), fan(5.0, 5.0, 0.0, 2), prm, threads=a.threads)  # warm-up
    verdicts = {dt: [] for dt in a.steps}
    fine = []
    walls = {dt: [] for dt in a.steps}
    rates = {dt: [] for dt in a.steps}
    identical = {dt: True for dt in a.steps}
    per_pose = []
    for name, x, y, yaw in poses:
        t = load_terrain(name)
        if x is None:
            s = t.scenario["start"]
            x, y, yaw = s["x"], s["y"], s.get("yaw", 0.0)
        pts = fan(x, y, yaw, a.candidates)
        row = {"terrain": name, "start": [x, y, yaw]}
        fine += [
            v.reason
            for v in evaluate_candidates(
                p, t, (x, y, yaw), pts, reference, ControllerParams(dt=min(a.steps)), threads=a.threads
            ).verdicts
        ]
        for dt in a.steps:
            cell, first, same, wall, rate = time_step(p, t, (x, y, yaw), pts, prm, dt, a)
            row[f"dt={dt:g}"] = cell
            verdicts[dt] += first
            identical[dt] = identical[dt] and same
            walls[dt].append(wall)
            rates[dt].append(rate)
        per_pose.append(row)
    out = {
        "benchmark": "look-ahead",
        "candidates": a.candidates,
        "reach_m": 2.0,
        "threads": a.threads,
        "repeats": a.repeats,
        "rest_stall_time_s": a.rest_stall_time,
        "stall_rests": a.stall_rests,
        "refine": {"step_s": a.refine_step, "force": a.refine_force},
        "joint_tolerance_N_m": a.joint_tolerance,
        "reference": f"dt={min(a.steps):g} s, no early stall, joint_tolerance {fine_tolerance:g} N m",
        "poses": len(poses),
        "results": step_results(a, verdicts, fine, walls, rates, identical),
        "per_pose": per_pose,
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "processor": platform.machine(),
        },
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
