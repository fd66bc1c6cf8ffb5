"""Cost of one tire contact (``contact.wheel_contact_into``, Eq. 4.9-4.11): the rim scan, its
radial depth cap, peaks and lobes, which take most of a compiled step. Prints one JSON object.

    python benchmarks/contact.py [--rovers 64] [--steps 200] [--repeats 7]

The wheel states are those of a drive, not random ones: ``--rovers`` rovers at random poses
on mars_random drive straight at 0.05 m/s for ``--steps`` steps of 0.05 s, and every 5th step's
wheel centres, headings and up vectors are kept. Then all kept wheels' contacts are computed
in one compiled loop (one thread), ``--repeats`` times; reported: microseconds per wheel
contact (median and best run), the share of scan points that penetrate the terrain and the sum
of the contact force magnitudes (N, the same on every machine for the same code: a change that
should not alter results must leave it equal). Run by hand, never inside the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from rocker_bogie_sim.model import contact, views
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain


def wheel_states(rovers: int, steps: int):
    """(centres, headings, ups, k_e) of the kept wheels, each (n, 3) or (n,), and the model record."""
    p, t = load_vehicle("rocky3"), load_terrain("mars_random")
    rng = np.random.default_rng(7)
    sim = Simulator(p, t, ControllerParams(dt=0.05, max_time=1e5, stall_time=1e4), batch=rovers)
    sim.reset(rng.uniform(3.0, 7.0, rovers), rng.uniform(3.0, 7.0, rovers), rng.uniform(-3.1, 3.1, rovers))
    sim.set_command(speed=0.05, curvature=0.0)
    kept = []
    for k in range(steps):
        sim.step()
        if k % 5 == 0:
            kin = sim.kin
            ke = np.broadcast_to(np.asarray(sim.k_e, float)[:, None], (rovers, 6))
            kept.append((kin.wheel_centres, kin.wheel_heading, kin.wheel_up, ke))
    flat = [
        np.ascontiguousarray(np.concatenate([s[i].reshape(-1, *s[i].shape[2:]) for s in kept]))
        for i in range(4)
    ]
    return flat, sim._models[0], t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rovers", type=int, default=64)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    (centres, headings, ups, ke), m, terrain = wheel_states(a.rovers, a.steps)
    n = centres.shape[0]
    con = np.zeros((n + 5) // 6, contact.CONTACT_T)
    sc = np.zeros(1, contact.SCAN_T)[0]
    args = (
        terrain.arrays,
        centres,
        headings,
        ups,
        float(m["r"]),
        ke,
        float(m["tire_travel"]),
        float(m["rim_k"]),
        sc,
        con,
    )
    views.contacts_batch(*args)  # compiled and warm
    walls = []
    for _ in range(max(1, a.repeats)):
        t0 = time.perf_counter()
        views.contacts_batch(*args)
        walls.append(time.perf_counter() - t0)
    # Share of penetrating scan points, from the per-wheel scan profile of a second pass.
    pens = 0
    for k in range(0, n, max(1, n // 500)):
        one = np.zeros(1, contact.CONTACT_T)
        views.contacts_batch(
            terrain.arrays,
            centres[k : k + 1],
            headings[k : k + 1],
            ups[k : k + 1],
            float(m["r"]),
            ke[k : k + 1],
            float(m["tire_travel"]),
            float(m["rim_k"]),
            sc,
            one,
        )
        pens += int(np.sum(np.asarray(sc["pen"]) > 0.0))
    sampled = len(range(0, n, max(1, n // 500)))
    out = {
        "command": "python benchmarks/contact.py",
        "wheel_contacts": n,
        "scan_points_per_wheel": int(contact.N_SCAN),
        "penetrating_points_per_wheel": round(pens / sampled, 2),
        "us_per_contact": round(float(np.median(walls)) / n * 1e6, 3),
        "us_per_contact_best": round(min(walls) / n * 1e6, 3),
        "repeats": len(walls),
        "force_sum_N": float(np.sum(con["magnitude"])),
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "processor": platform.machine(),
        },
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
