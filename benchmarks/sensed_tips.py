"""Why the rover planning on its noisy sensed map tips at hidden_drop's crevasse: missions of
``config/campaigns/hidden_drop_sensed.yaml`` (by index) run in process, and for each one that
tips, how close the verdict it followed and the rover itself came to the crevasse, and what the
map held at the wall. Prints one JSON object (docs/perception.md, "Over twenty sensor seeds"):

    python benchmarks/sensed_tips.py --missions 0 1 2
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

import rocker_bogie_sim.model.mission as mission
import rocker_bogie_sim.sensors.elevation_map as elevation_map
from rocker_bogie_sim.resources import share_dir
from rocker_bogie_sim.studies import campaign as C

#: hidden_drop's crevasse (config/terrains/hidden_drop.yaml), m: x from 4.1 to 4.9, y 1.8 to 4.2.
CREVASSE = (4.1, 4.9, 1.8, 4.2)


def to_crevasse(x, y) -> np.ndarray:
    """Distance (m) from (x, y) to the crevasse's outline in plan (0 inside)."""
    x0, x1, y0, y1 = CREVASSE
    dx = np.maximum(np.maximum(x0 - np.asarray(x), np.asarray(x) - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - np.asarray(y), np.asarray(y) - y1), 0.0)
    return np.hypot(dx, dy)


def one(spec, i: int) -> dict:
    maps, promises, steps = [], [], []

    class Recorded(elevation_map.ElevationMap):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            maps.append(self)

    init = promises.Promise.__init__

    def recorded_promise(self, *a, **k):
        init(self, *a, **k)
        promises.append((len(steps), self))

    old_map, elevation_map.ElevationMap = elevation_map.ElevationMap, Recorded
    promises.Promise.__init__ = recorded_promise
    try:
        m = C.mission(spec, i)
        vehicle, terrain, start, goal, settings = C._build(m)

        def on_step(t, obs, act):
            steps.append((t, np.asarray(obs.cg, float), obs.state["contact"]["point"].copy()))

        out = mission.run_mission(
            vehicle,
            terrain,
            start,
            goal,
            max_time=float(m["max_time"]),
            threads=1,
            on_step=on_step,
            **settings,
        )
    finally:
        elevation_map.ElevationMap = old_map
        promises.Promise.__init__ = init
    row = {
        "mission": i,
        "sensor_seed": m["perception"]["sensor_seed"],
        "outcome": out["outcome"],
        "time_s": out["time_s"],
        "promises_broken": out["promises_broken"],
    }
    if out["outcome"] != "tipped" or not promises:
        return row
    t_end = steps[-1][0]
    k0, last = promises[-1]
    track = last.track
    cg = np.array([s[1] for s in steps[k0:]])
    wheels = [float(to_crevasse(s[2][:, 0], s[2][:, 1]).min()) for s in steps if s[0] > t_end - 5.0]
    emap = maps[0]
    x0, _, y0, _ = terrain.bounds
    j = int(round((float(steps[-1][1][1]) - y0) / terrain.resolution))
    wall = int(round((CREVASSE[0] - x0) / terrain.resolution))
    row.update(
        promise_from_s=float(track[0, 0]),
        promise_to_s=float(track[-1, 0]),
        tipped_inside_promise=bool(track[0, 0] <= t_end <= track[-1, 0]),
        track_cg_closest_m=float(to_crevasse(track[:, 1], track[:, 2]).min()),
        rover_cg_closest_m=float(to_crevasse(cg[:, 0], cg[:, 1]).min()),
        wheel_closest_last_5s_m=min(wheels),
        map_at_wall_x_final_y_m=float(emap.heights[wall, j]),
        truth_at_wall_x_final_y_m=float(
            terrain.height(np.array([CREVASSE[0]]), np.array([y0 + j * terrain.resolution]))[0]
        ),
        map_sigma_at_wall_x_final_y_m=math.sqrt(max(float(emap.variance[wall, j]), 0.0)),
    )
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(share_dir() / "config" / "campaigns" / "hidden_drop_sensed.yaml"))
    ap.add_argument("--missions", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args(argv)
    spec = C.load_spec(args.spec)
    rows = [one(spec, i) for i in args.missions]
    print(
        json.dumps(
            {"command": "python benchmarks/sensed_tips.py " + " ".join(sys.argv[1:]), "missions": rows},
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
