"""The elevation map's cost and the look-ahead on it: CPU per camera frame fused into the map
(``sensors.elevation_map``), beside the frame's own ray cast, along a drive toward the goal on
hill_ahead, hidden_drop and mars_random; then one look-ahead of a planner's scan from where the
drive ended, judged on the true terrain and on the sensed map (the same rays, the same state),
with its CPU time, rover-steps and how far the verdicts agree.

Prints one JSON object. Run by hand (``make bench``), never inside the tests::

    .venv/bin/python benchmarks/elevation_map.py [--width 320 --height 240 --rate 5 --drive 20]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from rocker_bogie_sim.model.lookahead import LookaheadParams, evaluate_candidates
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.planner import PlannerParams, scan_rays
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.sensors import CameraParams, RoverSensors, matrix_quaternion
from rocker_bogie_sim.sensors.elevation_map import ElevationMap


def best_cpu(fn, repeats: int = 3):
    """(result, least process CPU seconds of ``repeats`` calls)."""
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return out, best


def ms(a) -> float:
    return round(1e3 * float(a), 2)


def drive(v, terrain, cam, args):
    """Drive toward the goal for ``args.drive`` simulated s, a camera frame cast and fused into
    the map every 1 / ``args.rate`` s: (the simulator, the map, CPU s of each cast, of each
    fuse, points fused per frame, frames - 1)."""
    sc = terrain.scenario
    sim = Simulator(v, terrain, ControllerParams(max_time=1e6, arrive_radius=0.0), batch=1)
    sim.reset(sc["start"]["x"], sc["start"]["y"], sc["start"].get("yaw", 0.0))
    sim.set_destination(np.array([sc["goal"]["x"], sc["goal"]["y"]]))
    sim.set_command(speed=0.05)
    sensors = RoverSensors(sim, noise=True, camera=cam)
    sensors.reset()
    emap = ElevationMap(terrain)
    sensors.camera_frame()  # compiled or loaded before the clock starts
    emap.fuse(np.zeros((1, 3)), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), 0.0)
    emap.reset()
    cast, fuse, points = [], [], []
    n = int(args.drive * args.rate)
    for k in range(n + 1):
        if k:
            sim.step_until(k / args.rate)
        pos, rot = sensors.camera_pose()
        t0 = time.process_time()
        frame = sensors.camera_frame()
        t1 = time.process_time()
        c = emap.fuse(frame, pos, matrix_quaternion(rot), k / args.rate)
        t2 = time.process_time()
        cast.append(t1 - t0)
        fuse.append(t2 - t1)
        points.append(c["used"])
    return sim, emap, cast, fuse, points, n


def lookahead_on_map(v, terrain, sim, emap) -> dict:
    """One look-ahead of a planner's scan (on the map) from where the drive ended, judged on
    the true terrain and on the sensed map from the same state: CPU, rover-steps, agreement."""
    sc = terrain.scenario
    rec = sim.record(as_dict=True)
    start = np.array([rec["x"][0], rec["y"][0], rec["yaw"][0]])
    goal = np.array([sc["goal"]["x"], sc["goal"]["y"]])
    scan = scan_rays(emap.view(), start[:2], goal, PlannerParams(), v.track)
    targets = scan.aim[scan.on_map]
    patch = emap.patch(np.vstack([start[:2], targets]), 1.5)
    sensed_terrain = patch.terrain(terrain)
    state = sim.state[0].copy()
    prm = LookaheadParams()
    truth, t_truth = best_cpu(lambda: evaluate_candidates(v, terrain, start, targets, prm, initial=state))
    seen, t_seen = best_cpu(
        lambda: evaluate_candidates(v, sensed_terrain, start, targets, prm, initial=state, sensed=patch)
    )
    agree = sum(a.ok == b.ok for a, b in zip(truth.verdicts, seen.verdicts))
    return {
        "candidates": int(len(targets)),
        "truth_cpu_s": round(t_truth, 3),
        "sensed_cpu_s": round(t_seen, 3),
        "sensed_over_truth": round(t_seen / max(t_truth, 1e-9), 3),
        "truth_rover_steps": truth.rover_steps,
        "sensed_rover_steps": seen.rover_steps,
        "verdicts_agree": f"{agree}/{len(targets)}",
        "sensed_unknown_fraction_mean": round(float(np.mean([x.unknown_fraction for x in seen.verdicts])), 4),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--horizon", type=float, default=3.0, help="camera horizon, m (a sensed mission's)")
    ap.add_argument("--rate", type=float, default=5.0, help="camera frames per simulated second")
    ap.add_argument("--drive", type=float, default=20.0, help="simulated seconds driven toward the goal")
    args = ap.parse_args()
    v = load_vehicle("rocky3")
    cam = CameraParams(horizon=args.horizon, width=args.width, height=args.height)
    out = {
        "benchmark": "elevation_map",
        "vehicle": v.name,
        "camera": {
            "width": args.width,
            "height": args.height,
            "horizon_m": args.horizon,
            "rate_hz": args.rate,
        },
        "drive_s": args.drive,
        "results": [],
        "machine": {"cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__},
    }
    for name in ("hill_ahead", "hidden_drop", "mars_random"):
        terrain = load_terrain(name)
        sim, emap, cast, fuse, points, n = drive(v, terrain, cam, args)
        look = lookahead_on_map(v, terrain, sim, emap)
        out["results"].append(
            {
                "terrain": name,
                "frames": n + 1,
                "points_per_frame_median": int(np.median(points)),
                "cast_ms_median": ms(np.median(cast)),
                "fuse_ms_median": ms(np.median(fuse)),
                "fuse_ms_p90": ms(np.percentile(fuse, 90)),
                "fuse_core_share_at_rate": round(float(np.median(fuse)) * args.rate, 4),
                "map": emap.summary(),
                "lookahead": look,
            }
        )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
