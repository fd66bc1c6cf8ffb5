"""Placement throughput: microseconds per rover placed, batched, on flat, terrain_I and mars_random.

Prints one JSON object. Run by hand (``make bench``), never inside the tests.
"""

from __future__ import annotations

import json
import os
import platform
import time

import numpy as np

from rocker_bogie_sim.model.mass import mass_properties
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.placement import place_batch
from rocker_bogie_sim.model.terrain import load_terrain


def bench(p, mass, terrain, B, rng, repeats=3):
    x0, x1, y0, y1 = terrain.bounds
    xs = rng.uniform(x0 + 1.0, x1 - 1.0, B)
    ys = rng.uniform(y0 + 1.0, y1 - 1.0, B)
    yaws = rng.uniform(-np.pi, np.pi, B)
    best, ok = np.inf, 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = place_batch(p, terrain, xs, ys, yaws, mass=mass)
        best = min(best, time.perf_counter() - t0)
        ok = int(res.ok.sum())
    return {
        "B": B,
        "seconds_per_batch": best,
        "us_per_rover": 1e6 * best / B,
        "placed": ok,
        "iterations": res.iterations,
    }


def main() -> None:
    p = load_vehicle("rocky3")
    mass = mass_properties(p)
    rng = np.random.default_rng(0)
    out = {
        "benchmark": "place_batch",
        "vehicle": p.name,
        "results": {},
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "processor": platform.machine(),
        },
    }
    for name in ("flat", "terrain_I", "mars_random"):
        t = load_terrain(name)
        out["results"][name] = [bench(p, mass, t, B, rng) for B in (1, 16, 64, 256)]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
