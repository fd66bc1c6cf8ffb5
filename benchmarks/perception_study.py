"""What the rover's sight changes: missions planned on the true map and on the sensed map
(``model.mission.run_mission``), per terrain, policy for unseen ground and camera horizon:
outcome, plans, promises, verdicts overturned, plans changed by sight, time, energy, and
whether a wheel ever went below the terrain's lowest undisturbed level inside a feature.

Prints one JSON object (docs/figures/perception_study.json is one run). Run by hand, never in
the tests; the missions run two at a time::

    .venv/bin/python benchmarks/perception_study.py [--terrains hidden_drop hill_ahead mars_random]
        [--horizons 2.5 3 4] [--width 160 --height 120 --rate 2] [--noise]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor


def one(job: dict) -> dict:
    import numpy as np

    from rocker_bogie_sim.model.autonomy import AutonomyParams
    from rocker_bogie_sim.model.mission import run_mission
    from rocker_bogie_sim.model.params import load_vehicle
    from rocker_bogie_sim.model.terrain import load_terrain
    from rocker_bogie_sim.sensors import CameraParams

    terrain = load_terrain(job["terrain"])
    v = load_vehicle("rocky3")
    st, g = terrain.scenario["start"], terrain.scenario["goal"]
    deepest = [0.0]

    def on_step(t, obs, act):
        pts = obs.state["contact"]["point"]
        ground = terrain.height(pts[:, 0], pts[:, 1])
        deepest[0] = max(deepest[0], float(np.max(-np.minimum(ground, 0.0))))

    w0 = time.monotonic()
    out = run_mission(
        v,
        terrain,
        (st["x"], st["y"], st.get("yaw", 0.0)),
        (g["x"], g["y"]),
        params=AutonomyParams(unknown_cells=job["unknown_cells"]),
        terrain_source=job["source"],
        camera=CameraParams(horizon=job["horizon"], width=job["width"], height=job["height"]),
        camera_rate=job["rate"],
        sensor_noise=job["noise"],
        max_time=900.0,
        on_step=on_step,
    )
    keys = ("outcome", "plans", "promises_kept", "promises_broken", "time_s", "energy_J", "distance_m")
    row = {**job, **{k: out[k] for k in keys}}
    row["energy_J"] = round(row["energy_J"], 4)
    row["distance_m"] = round(row["distance_m"], 3)
    for k in ("verdicts_overturned", "plans_changed_by_sight", "followed_unknown_max"):
        if k in out:
            row[k] = out[k]
    if "map" in out:
        row["known_area_m2"] = round(out["map"]["known_area_m2"], 2)
    row["deepest_below_zero_m"] = round(deepest[0], 4)
    row["wall_s"] = round(time.monotonic() - w0, 1)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrains", nargs="+", default=["hidden_drop", "hill_ahead", "mars_random"])
    ap.add_argument("--horizons", nargs="+", type=float, default=[2.5, 3.0, 4.0])
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--rate", type=float, default=2.0)
    ap.add_argument("--noise", action="store_true", help="noisy sensors (default: exact)")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    base = {"width": a.width, "height": a.height, "rate": a.rate, "noise": a.noise}
    jobs = [
        {**base, "terrain": t, "source": "truth", "unknown_cells": "avoid", "horizon": 3.0}
        for t in a.terrains
    ]
    for t, u, h in itertools.product(a.terrains, ("avoid", "extrapolate"), a.horizons):
        jobs.append({**base, "terrain": t, "source": "sensed", "unknown_cells": u, "horizon": h})
    with ProcessPoolExecutor(a.workers) as pool:
        rows = list(pool.map(one, jobs))
    print(
        json.dumps(
            {
                "benchmark": "perception_study",
                "rows": rows,
                "machine": {"cores": os.cpu_count(), "python": platform.python_version()},
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
