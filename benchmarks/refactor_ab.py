"""A/B timing of the compiled kernels for a refactor: the best of repeated runs of a batch
placement (256 poses on mars_random, ``place_batch``) and of a 64-rover drive (100 steps on
mars_random, one thread), for whichever tree is imported. Prints one JSON object.

To compare a change against a commit, check the commit out beside it and alternate::

    git worktree add /tmp/A <commit>
    for i in 1 2 3 4 5; do
        (cd /tmp/A && PYTHONPATH=/tmp/A python benchmarks/refactor_ab.py) >> A.jsonl
        python benchmarks/refactor_ab.py >> B.jsonl
    done

and compare the minima (each tree compiles into its own cache folder on its first run).
"""

from __future__ import annotations

import json
import time

import numpy as np

from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.placement import place_batch
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain


def best_of(f, repeats: int) -> float:
    """The shortest wall time (s) of ``repeats`` calls of ``f``."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    rover = load_vehicle("rocky3")
    terrain = load_terrain("mars_random")
    rng = np.random.default_rng(1)
    n = 256
    x = rng.uniform(1.0, terrain.bounds[1] - 1.0, n)
    y = rng.uniform(1.0, terrain.bounds[3] - 1.0, n)
    yaw = rng.uniform(-3.0, 3.0, n)

    def place() -> None:
        place_batch(rover, terrain, x, y, yaw)

    def drive() -> None:
        sim = Simulator(rover, terrain, ControllerParams(), batch=64, threads=1)
        sim.reset(x[:64], y[:64], yaw[:64])
        sim.set_command(speed=0.05)
        sim.step(100)

    place()
    drive()  # compiled (or loaded) and warm
    print(
        json.dumps(
            {
                "benchmark": "refactor A/B",
                "place_us_per_rover": 1e6 * best_of(place, 15) / n,
                "drive_64_rovers_100_steps_s": best_of(drive, 5),
            }
        )
    )


if __name__ == "__main__":
    main()
