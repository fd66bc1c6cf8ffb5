"""Simulator throughput: microseconds per rover-step for B = 1, 16, 64, 256 rovers on terrain_I
and mars_random, and the real-time factor at dt = 0.05 s. Prints one JSON object.

    python benchmarks/step.py [STEPS]

Each configuration runs 3 warm-up steps, then 5 consecutive runs of STEPS (default 60) steps;
the figures are the median run (every run's wall time is in ``wall_s_runs``). Run by hand
(``make bench``), never inside the tests. Targets on the 2-core reference machine: B = 1 at
least 500x faster than real time on terrain_I and 200x on mars_random; B = 256 at least 30,000
rover-steps per second on terrain_I and 10,000 on mars_random.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time

import numpy as np

from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain

#: Consecutive runs of ``steps`` steps per configuration; the figures are their median.
REPEATS = 5


def measure(p, terrain, B, steps, rng):
    sim = Simulator(p, terrain, ControllerParams(dt=0.05, max_time=1e5, stall_time=1e4), batch=B)
    if terrain.name == "mars_random":
        xs, ys = rng.uniform(3.0, 7.0, B), rng.uniform(3.0, 7.0, B)
    else:  # approach terrain I's ramp from 0.3 m before it, spread across the plot
        xs, ys = np.full(B, 2.0), np.linspace(1.0, 4.0, B)
    sim.reset(xs, ys, rng.uniform(-0.3, 0.3, B) if terrain.name == "mars_random" else 0.0)
    sim.set_command(speed=0.05, curvature=0.0)
    for _ in range(3):
        sim.step()
    walls = []
    for _ in range(REPEATS):  # a shared machine's hiccups: the median of consecutive runs
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.step()
        walls.append(time.perf_counter() - t0)
    wall = float(np.median(walls))
    rover_steps = steps * B
    sim_time = float(np.mean(sim.time))
    return {
        "B": B,
        "steps": steps,
        "repeats": REPEATS,
        "wall_s_runs": [round(w, 5) for w in walls],
        "us_per_rover_step": 1e6 * wall / rover_steps,
        "rover_steps_per_s": rover_steps / wall,
        "ms_per_batch_step": 1e3 * wall / steps,
        "real_time_factor_per_rover": 0.05 * steps / wall if B == 1 else None,
        "not_converged_steps": int(sim.totals.not_converged.sum()),
        "rate_limited_steps": int(sim.totals.rate_limited.sum()),
        "running": int((sim.status == 0).sum()),
        "mean_sim_time_s": sim_time,
    }


def main() -> None:
    p = load_vehicle("rocky3")
    rng = np.random.default_rng(0)
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    out = {
        "benchmark": "Simulator.step",
        "vehicle": p.name,
        "dt_s": 0.05,
        "results": {},
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "processor": platform.machine(),
        },
    }
    for name in ("terrain_I", "mars_random"):
        t = load_terrain(name)
        out["results"][name] = [measure(p, t, B, steps, rng) for B in (1, 16, 64, 256)]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
