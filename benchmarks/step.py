"""Simulator throughput: microseconds per rover-step for B = 1, 16, 64, 256 rovers on terrain_I
and mars_random, and the real-time factor at dt = 0.05 s. Prints one JSON object.

    python benchmarks/step.py [STEPS]

Each configuration is run REPEATS (5) times from the same start: a new ``Simulator`` placed at
the same poses, 3 warm-up steps, then STEPS (default 200) timed steps, so every run does the
same work (the runs are checked to end in the same configurations). On terrain_I 200 steps take
the rovers from 0.3 m before the ramp until their front wheels are on it and the middle wheels
reach it. The figures are the median run; the best run is given beside it (on a shared machine
other load only ever adds time, so the best run is the least disturbed one) and every run's
wall time is in ``wall_s_runs``. Run by hand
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

#: Runs of ``steps`` steps per configuration, each from the same start; the figures are their median.
REPEATS = 5


def start_poses(terrain, B, rng):
    """(x, y, yaw) of B rovers: mars_random random poses; terrain_I 0.3 m before its ramp,
    spread across the plot."""
    if terrain.name == "mars_random":
        return rng.uniform(3.0, 7.0, B), rng.uniform(3.0, 7.0, B), rng.uniform(-0.3, 0.3, B)
    return np.full(B, 2.0), np.linspace(1.0, 4.0, B), np.zeros(B)


def one_run(p, terrain, pose, steps):
    """A new batch at ``pose``: 3 warm-up steps, then ``steps`` timed ones; (wall s, simulator)."""
    B = pose[0].size
    sim = Simulator(p, terrain, ControllerParams(dt=0.05, max_time=1e5, stall_time=1e4), batch=B)
    sim.reset(*pose)
    sim.set_command(speed=0.05, curvature=0.0)
    for _ in range(3):
        sim.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    return time.perf_counter() - t0, sim


def measure(p, terrain, B, steps, rng):
    pose = start_poses(terrain, B, rng)
    walls, finals = [], []
    for _ in range(REPEATS):
        wall, sim = one_run(p, terrain, pose, steps)
        walls.append(wall)
        finals.append(np.array(sim.state.q))
    wall, best = float(np.median(walls)), float(np.min(walls))
    rover_steps = steps * B
    sim_time = float(np.mean(sim.time))
    return {
        "B": B,
        "steps": steps,
        "repeats": REPEATS,
        "identical_runs": all(np.array_equal(f, finals[0]) for f in finals),
        "wall_s_runs": [round(w, 5) for w in walls],
        "us_per_rover_step": 1e6 * wall / rover_steps,
        "rover_steps_per_s": rover_steps / wall,
        "rover_steps_per_s_best": rover_steps / best,
        "ms_per_batch_step": 1e3 * wall / steps,
        "real_time_factor_per_rover": 0.05 * steps / wall if B == 1 else None,
        "real_time_factor_best": 0.05 * steps / best if B == 1 else None,
        "not_converged_steps": int(sim.totals.not_converged.sum()),
        "rate_limited_steps": int(sim.totals.rate_limited.sum()),
        "running": int((sim.status == 0).sum()),
        "mean_sim_time_s": sim_time,
    }


def main() -> None:
    p = load_vehicle("rocky3")
    rng = np.random.default_rng(0)
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 200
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
