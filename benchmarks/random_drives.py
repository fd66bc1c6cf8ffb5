"""Drives over the thesis's random terrain (Eq. 2.1 with Table 5.2's L = 10 m, U = 0.1 m,
P_max = 0.05 m) for several seeds, with both traction laws. Prints one JSON object.

    python benchmarks/random_drives.py [--seeds 1 2 ... 10] [--laws optimal thesis] [--vehicle rocky3]
        [--rock-fraction 0.333] [--sand-mu 0.3] [--sand-resistance bekker|none]

Every drive starts as ``rocker_bogie drive --terrain mars_random`` does (the body at
(1.617, 2.5), yaw 0, in the flat 3 m start corner) and aims wheel one at (4.9, 2.625), 3 m
straight ahead; reported per seed and law: the outcome, simulated time, distance, the
attitude extremes, the steps the settle held a joint at its rate box, the interference events
and, for a stall, where it stalled and what limit bound the traction.
"""

from __future__ import annotations

import argparse
import json
import os
import platform

import numpy as np

from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.soils import ROCK, SAND, SoilSpec
from rocker_bogie_sim.model.terrain import random_terrain

START, GOAL = (1.617, 2.5, 0.0), (4.9, 2.625)


def drive(vehicle, seed: int, law: str, rock_fraction: float = 1.0 / 3.0, sand: SoilSpec = SAND) -> dict:
    t = random_terrain(
        10.0, 0.1, 0.05, seed, rock_fraction=rock_fraction, soils=(ROCK, sand), name=f"random_{seed}"
    )
    sim = Simulator(vehicle, t, ControllerParams(max_time=300.0, traction_law=law))
    sim.reset(*START, goal=GOAL)
    sim.run(record=False)
    s = sim.summary()[0]
    out = {
        k: s[k]
        for k in (
            "outcome",
            "sim_time_s",
            "distance_m",
            "max_roll_rad",
            "max_pitch_rad",
            "rate_limited_steps",
            "not_converged_steps",
        )
    }
    out.update({k: s[k] for k in ("interference_steps", "traction_limit") if k in s})
    if s["outcome"] != "reached":
        out["at"] = [round(float(sim.config.x[0]), 3), round(float(sim.config.y[0]), 3)]
        tr = sim.state.traction[0]
        out["wheel_soils"] = [
            t.soil_name(int(k)) for k in t.soil_at(sim.contact.point[0, :, 0], sim.contact.point[0, :, 1])
        ]
        out["contact_angles_deg"] = [round(float(a), 1) for a in np.degrees(sim.contact.angle[0])]
        out["traction_limited_by"] = {0: "none", 1: "friction", 2: "motor", 3: "friction and motor"}[
            int(tr.limit)
        ]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(1, 11)))
    ap.add_argument("--laws", nargs="+", default=["optimal", "thesis"])
    ap.add_argument("--vehicle", default="rocky3")
    ap.add_argument(
        "--rock-fraction", type=float, default=1.0 / 3.0, help="share of rock nodes (Eq. 2.1's terrain: 1/3)"
    )
    ap.add_argument("--sand-mu", type=float, default=SAND.mu, help="the sand's friction (the thesis: 0.3)")
    ap.add_argument(
        "--sand-resistance",
        choices=["bekker", "none"],
        default="bekker",
        help="the sand's rolling resistance: Bekker's (Eq. 3.17, the thesis) or none",
    )
    a = ap.parse_args()
    p = load_vehicle(a.vehicle)
    sand = SoilSpec("sand", a.sand_mu, SAND.bekker if a.sand_resistance == "bekker" else None)
    res = {law: {str(seed): drive(p, seed, law, a.rock_fraction, sand) for seed in a.seeds} for law in a.laws}
    out = {
        "benchmark": "random-terrain drives",
        "vehicle": p.name,
        "terrain": "Eq. 2.1, L 10 m, U 0.1 m, P_max 0.05 m",
        "rock_fraction": a.rock_fraction,
        "sand": {"mu": sand.mu, "bekker": sand.bekker},
        "start": START,
        "goal": GOAL,
        "results": res,
        "reached": {law: sum(r["outcome"] == "reached" for r in res[law].values()) for law in a.laws},
        "machine": {"cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
