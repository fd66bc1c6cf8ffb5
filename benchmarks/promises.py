"""Verdicts as promises: missions over the thesis's random terrain (mars_random, Table 5.2's
Eq. 2.1 inputs) and other seeds of the same inputs, with the planner's autonomy loop in
process (``model.mission.run_mission``: the same Navigator the path_planner node wraps, the
simulator's controller, the look-ahead from the rover's own state at the traversability
node's 0.2 s steps). Prints a table and one JSON object.

    python benchmarks/promises.py [--seeds 36563 1 2 ... | --count 20 | --eligible 20]
        [--max-time 1200]

For each seed: whether a straight drive to the goal (the simulator alone, wheel one steered
at the goal, ``rocker_bogie drive``) arrives, and the mission's outcome, plans, promises
kept and broken (and why), and whether the rover ever stalled on a ray judged ok (a broken
promise whose rover stood still). The start and goal are mars_random's. ``--eligible N``: seeds
1, 2, ... are tried until N of them have a straight drive that arrives, and the mission runs on
mars_random and those (the others are listed as skipped). The acceptance: on
every seed where the straight drive arrives the mission arrives or stops with "no safe ray",
and at least 99 % of the followed ok verdicts were kept.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import numpy as np

from rocker_bogie_sim.model.mission import run_mission
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import REACHED, STATUS, Simulator
from rocker_bogie_sim.model.terrain import load_terrain, random_terrain

MARS = 36563


def straight_drive(vehicle, terrain, start, goal, max_time: float) -> str:
    sim = Simulator(vehicle, terrain, ControllerParams().replace(max_time=max_time), batch=1)
    sim.reset(*start)
    sim.set_destination(np.asarray(goal, float))
    sim.set_command(speed=0.05)
    sim.run()
    return "arrived" if int(sim.status[0]) == REACHED else STATUS[int(sim.status[0])]


def mission_row(
    vehicle, terrain, seed: int, straight: str, start, goal, max_time: float
) -> tuple[dict, float]:
    """The mission on ``terrain``: its row (outcome, plans, promises kept and broken and why,
    stalls on rays judged ok, ...) and its wall time."""
    w0 = time.monotonic()
    out = run_mission(vehicle, terrain, start, goal, max_time=max_time)
    wall = time.monotonic() - w0
    broken = [p for p in out["promises"] if p["outcome"] == "broken"]
    # a stall on a ray judged ok: a promise broken with the rover (nearly) still
    stall_ok = sum("behind" in p["why"] and p["max_deviation_m"] < 0.1 for p in broken)
    row = {
        "seed": seed,
        "straight_drive": straight,
        "outcome": out["outcome"],
        "plans": out["plans"],
        "promises_kept": out["promises_kept"],
        "promises_broken": out["promises_broken"],
        "broken": [{"where": p["where"], "why": p["why"]} for p in broken],
        "stalls_on_ok_rays": stall_ok,
        "sim_time_s": out["time_s"],
        "energy_J": out["energy_J"],
        "distance_m": out["distance_m"],
        "lookaheads": out["lookaheads"],
        "wall_s": round(wall, 2),
        "detail": out["detail"][:160],
    }
    return row, wall


def print_row(row: dict, wall: float) -> None:
    """A row of the table on stderr (``wall`` unrounded)."""
    print(
        f"{row['seed']:>6} {row['straight_drive']:>10} {row['outcome']:>9} {row['plans']:>5} "
        f"{row['promises_kept']:>4} {row['promises_broken']:>6} {row['stalls_on_ok_rays']:>8} "
        f"{row['sim_time_s']:>7.1f} {wall:>6.1f}  {row['detail'][:70]}",
        file=sys.stderr,
        flush=True,
    )


def summary(rows: list[dict], skipped: list[dict]) -> dict:
    """The JSON object: the rows, and against the acceptance the seeds whose straight drive
    arrives, how many of them arrived or stopped with "no safe ray", and the promises kept."""
    eligible = [r for r in rows if r["straight_drive"] == "arrived"]
    kept = sum(r["promises_kept"] for r in rows)
    followed = kept + sum(r["promises_broken"] for r in rows)
    good = [r for r in eligible if r["outcome"] == "arrived" or "no safe ray" in r["detail"]]
    return {
        "command": "python benchmarks/promises.py " + " ".join(sys.argv[1:]),
        "rows": rows,
        "skipped": skipped,
        "eligible_seeds": len(eligible),
        "eligible_arrived_or_no_safe_ray": len(good),
        "arrived": sum(r["outcome"] == "arrived" for r in rows),
        "promises_followed": followed,
        "promises_kept": kept,
        "kept_fraction": kept / followed if followed else None,
        "machine": {"python": platform.python_version()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="*", default=None)
    ap.add_argument("--count", type=int, default=20, help="other seeds besides mars_random's (1..count)")
    ap.add_argument(
        "--eligible", type=int, default=0, help="run seeds whose straight drive arrives, this many"
    )
    ap.add_argument("--max-time", type=float, default=1200.0, help="simulated s per mission")
    a = ap.parse_args()
    seeds = a.seeds if a.seeds else [MARS, *range(1, a.count + 1)]
    if a.eligible:
        seeds = [MARS, *range(1, 100_000)]
    mars = load_terrain("mars_random")
    sc = mars.scenario
    start = (sc["start"]["x"], sc["start"]["y"], sc["start"].get("yaw", 0.0))
    goal = (sc["goal"]["x"], sc["goal"]["y"])
    vehicle = load_vehicle("rocky3")
    rows = []
    print(
        f"{'seed':>6} {'straight':>10} {'outcome':>9} {'plans':>5} {'kept':>4} {'broken':>6} "
        f"{'stall_ok':>8} {'sim_s':>7} {'wall_s':>6}  detail",
        file=sys.stderr,
    )
    skipped = []
    for seed in seeds:
        if (
            a.eligible
            and sum(r["straight_drive"] == "arrived" and r["seed"] != MARS for r in rows) >= a.eligible
        ):
            break
        terrain = mars if seed == MARS else random_terrain(10.0, 0.1, 0.05, seed, name=f"random_{seed}")
        straight = straight_drive(vehicle, terrain, start, goal, a.max_time)
        if a.eligible and seed != MARS and straight != "arrived":
            skipped.append({"seed": seed, "straight_drive": straight})
            continue
        row, wall = mission_row(vehicle, terrain, seed, straight, start, goal, a.max_time)
        rows.append(row)
        print_row(row, wall)
    print(json.dumps(summary(rows, skipped), indent=2))


if __name__ == "__main__":
    main()
