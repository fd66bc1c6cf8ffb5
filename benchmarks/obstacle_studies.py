"""Obstacle negotiation of Rocky III: the largest obstacle of each study terrain it gets over,
with both traction splits, on the fine and on the thesis's 0.1 m mesh, with the body or a
link touching the terrain counted as a failure and tolerated. Prints one JSON object;
``--markdown`` prints the table of docs/obstacles.md instead.

    python benchmarks/obstacle_studies.py [--vehicle rocky3] [--soil rock] [--jobs 2] [--markdown]

Cases: the climbs over terrains I-IV and the vertical step, the crevasses V and VI (depth)
and the hill under one side (tip; heading held, as the thesis drove it). Every search runs
from 0.02 m to 0.30 m in 0.04 m steps, refined to 0.01 m (``rocker_bogie study`` defaults).
Each row gives the largest size that passes and the outcome of the first size that fails,
with the parts that touched where the failure is interference.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.studies.runner import Runner
from rocker_bogie_sim.studies.trials import SearchSpec, Trial, drive_all, first_failure, search

#: (study, terrain on the fine mesh, its thesis-mesh preset or None, hold the heading)
CASES = [
    ("climb", "terrain_I", "terrain_I_thesis", False),
    ("climb", "terrain_II", "terrain_II_thesis", False),
    ("climb", "terrain_III", "terrain_III_thesis", False),
    ("climb", "terrain_IV", "terrain_IV_thesis", False),
    ("climb", "step", None, False),
    ("crevasse", "terrain_V", "terrain_V_thesis", False),
    ("crevasse", "terrain_VI", "terrain_VI_thesis", False),
    ("tip", "hill_one_side", None, True),
]
LAWS = ("optimal", "thesis")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="rocky3")
    ap.add_argument("--soil", choices=("rock", "sand"), default="rock")
    ap.add_argument("--jobs", type=int, default=os.cpu_count())
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    v = load_vehicle(a.vehicle)
    spec = SearchSpec()
    keys, gens = [], []
    for study, fine, coarse, hold in CASES:
        for mesh, terrain in (("fine", fine), ("thesis", coarse)):
            if terrain is None:
                continue
            for law in LAWS:
                for allow in (False, True):
                    base = Trial(
                        v,
                        terrain,
                        None,
                        soil=a.soil,
                        hold_yaw=hold,
                        traction_law=law,
                        allow_interference=allow,
                    )
                    keys.append((study, fine, mesh, law, allow))
                    gens.append(search(base, spec))
    t0 = time.perf_counter()
    with Runner(jobs=a.jobs) as runner:
        results = drive_all(gens, runner.map)
    wall = time.perf_counter() - t0
    rows = []
    for (study, terrain, mesh, law, allow), res in zip(keys, results):
        fail = first_failure(res)
        rows.append(
            {
                "study": study,
                "terrain": terrain,
                "mesh": mesh,
                "traction_law": law,
                "allow_interference": allow,
                "max_m": res["max"],
                "monotone": res["monotone"],
                "first_failure": None
                if fail is None
                else {
                    "size_m": fail["size"],
                    "outcome": fail["outcome"],
                    "traction_limit": fail["traction_limit"],
                    "interference_parts": fail["interference"]["parts"],
                },
                "trials": len(res["trials"]),
            }
        )
    if a.markdown:
        print_markdown(rows, v.name, a.soil)
        return
    print(
        json.dumps(
            {
                "benchmark": "obstacle-studies",
                "vehicle": v.name,
                "soil": a.soil,
                "search": vars(spec),
                "wall_s": round(wall, 1),
                "jobs": a.jobs,
                "rows": rows,
                "machine": {"cores": os.cpu_count(), "python": platform.python_version()},
            },
            indent=1,
        )
    )


def print_markdown(rows: list[dict], vehicle: str, soil: str) -> None:
    def cell(r):
        m = "none" if r["max_m"] is None else f"{r['max_m']:.2f}"
        f = r["first_failure"]
        if f is None:
            return f"{m} (all passed)"
        why = f["outcome"]
        if why == "interference":
            why += ": " + ", ".join(
                p.replace("rocker_", "rocker ").replace("bogie_", "bogie ") for p in f["interference_parts"]
            )
        elif why == "stalled" and f["traction_limit"] not in (None, "none"):
            why += f" ({f['traction_limit']})"
        return f"{m}; {f['size_m']:.2f} {why}"

    by = {(r["study"], r["terrain"], r["mesh"], r["traction_law"], r["allow_interference"]): r for r in rows}
    print(f"{vehicle} on {soil}: largest size passed (m); the first size failed and why.\n")
    print(
        "| study | terrain | mesh | optimal split | thesis split "
        "| optimal, touching allowed | thesis, touching allowed |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for study, terrain, coarse, _ in CASES:
        for mesh in ("fine", "thesis"):
            if mesh == "thesis" and coarse is None:
                continue
            cells = [cell(by[(study, terrain, mesh, law, allow)]) for allow in (False, True) for law in LAWS]
            print(f"| {study} | {terrain} | {mesh} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    sys.exit(main())
