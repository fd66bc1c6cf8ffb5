"""The senses' cost: CPU per mast-camera frame (320 x 240 rays by default) and its share of a
core at the camera's rate, and per odometry update and IMU sample, on hill_ahead from the
start and on mars_random.

Prints one JSON object. Run by hand (``make bench``), never inside the tests::

    .venv/bin/python benchmarks/sensors.py [--width 320 --height 240 --rate 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.sensors import CameraParams, RoverSensors


def cpu_per_call(fn, repeats: int) -> float:
    """Best of three runs of ``repeats`` calls: process CPU seconds per call."""
    fn()  # compiled or loaded before the clock starts
    best = np.inf
    for _ in range(3):
        t0 = time.process_time()
        for _ in range(repeats):
            fn()
        best = min(best, (time.process_time() - t0) / repeats)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--rate", type=float, default=5.0, help="camera frames per second")
    args = ap.parse_args()
    v = load_vehicle("rocky3")
    out = {
        "benchmark": "sensors",
        "vehicle": v.name,
        "camera": {"width": args.width, "height": args.height, "rate_hz": args.rate},
        "results": [],
        "machine": {"cores": os.cpu_count(), "python": platform.python_version()},
    }
    for name in ("hill_ahead", "mars_random"):
        terrain = load_terrain(name)
        sim = Simulator(v, terrain, ControllerParams(max_time=1e6, arrive_radius=0.0), batch=1)
        st = terrain.scenario.get("start", {"x": 1.0, "y": 2.5, "yaw": 0.0})
        sim.reset(st["x"], st["y"], st.get("yaw", 0.0))
        for horizon in (2.0, 5.0):
            cam = CameraParams(horizon=horizon, width=args.width, height=args.height)
            sensors = RoverSensors(sim, noise=True, camera=cam)
            sensors.reset()
            frame = sensors.camera_frame()
            per_frame = cpu_per_call(sensors.camera_frame, 10)
            out["results"].append(
                {
                    "terrain": name,
                    "horizon_m": horizon,
                    "cpu_ms_per_frame": round(1e3 * per_frame, 3),
                    "core_share_at_rate": round(per_frame * args.rate, 4),
                    "points_seen": int(np.isfinite(frame[..., 0]).sum()),
                    "rays": args.width * args.height,
                }
            )
        sensors = RoverSensors(sim, noise=True)
        sensors.reset()
        sim.set_command(speed=0.05, curvature=0.0)
        sim.step()
        out["results"].append(
            {
                "terrain": name,
                "cpu_us_per_odometry_update": round(1e6 * cpu_per_call(sensors.update_odometry, 2000), 1),
                "cpu_us_per_imu_sample": round(
                    1e6
                    * cpu_per_call(
                        lambda: sensors.imu_sample(float(sim.time[0]) + time.process_time()), 2000
                    ),
                    1,
                ),
            }
        )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
