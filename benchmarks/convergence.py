"""Where the quasi-static settle misses: B rovers driven straight on a terrain for N steps,
every rover-step whose joint balance did not converge classified, as JSON.

    python benchmarks/convergence.py [--terrain mars_random] [--rovers 128] [--steps 60] [--seed 5]

For each miss (event ``not_converged``; ``rate_limited`` steps are counted apart) it records the
support margin (``Simulator.stability_margin``: negative means the centre of gravity is outside
the support polygon, so no balance exists) and how many wheels carry no load. Misses with a
positive margin are the solver's, not the terrain's.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import EVENTS, Simulator
from rocker_bogie_sim.model.terrain import load_terrain


def straight_runs(p, t, B: int, seed: int) -> Simulator:
    """B rovers reset at seeded start points away from the map's edge, headings within
    0.3 rad of +x, commanded straight on at 0.05 m/s."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = t.bounds
    sim = Simulator(p, t, ControllerParams(dt=0.05, max_time=1e5, stall_time=1e4), batch=B)
    xs = rng.uniform(x0 + 0.3 * (x1 - x0), x0 + 0.7 * (x1 - x0), B)
    ys = rng.uniform(y0 + 0.3 * (y1 - y0), y0 + 0.7 * (y1 - y0), B)
    sim.reset(xs, ys, rng.uniform(-0.3, 0.3, B))
    sim.set_command(speed=0.05, curvature=0.0)
    return sim


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", default="mars_random")
    ap.add_argument("--vehicle", default="rocky3")
    ap.add_argument("--rovers", type=int, default=128)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--seed", type=int, default=5)
    a = ap.parse_args()
    p, t = load_vehicle(a.vehicle), load_terrain(a.terrain)
    B = a.rovers
    sim = straight_runs(p, t, B, a.seed)
    margins, unloaded, rovers = [], [], []
    limited = 0
    for _ in range(a.steps):
        sim.step()
        rec = sim.record()
        ev = rec["events"]
        miss = (ev & EVENTS["not_converged"]) != 0
        limited += int(((ev & EVENTS["rate_limited"]) != 0).sum())
        if miss.any():
            m = sim.stability_margin()
            for b in np.flatnonzero(miss):
                margins.append(float(m[b]))
                unloaded.append(int((rec["normal_force"][b] <= 0.0).sum()))
                rovers.append(int(b))
    margins = np.array(margins)
    out = {
        "benchmark": "settle convergence",
        "terrain": a.terrain,
        "vehicle": p.name,
        "rovers": B,
        "steps": a.steps,
        "rover_steps": B * a.steps,
        "not_converged": int(len(margins)),
        "rate_limited": limited,
        "not_converged_outside_support": int((margins < 0).sum()),
        "min_margin_of_misses_m": float(margins.min()) if len(margins) else None,
        "unloaded_wheels_histogram": np.bincount(unloaded, minlength=7).tolist() if unloaded else [0] * 7,
        "rovers_with_misses": len(set(rovers)),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
