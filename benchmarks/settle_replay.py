"""The quasi-static settle on a fixed set of problems, so that two versions of it can be
compared on the same inputs (a drive's trajectory, and with it the problems it meets, changes
with any solver detail). Prints JSON.

    python benchmarks/settle_replay.py capture --out FILE [--terrain mars_random] [--rovers 128]
                                       [--steps 60] [--seed 5]
    python benchmarks/settle_replay.py run FILE [FILE ...]
    python benchmarks/settle_replay.py            # both, on a temporary file (``make bench``)

``capture`` drives B rovers straight for N steps as ``benchmarks/convergence.py`` does and
stores the arguments of every step's settle (pickle: a local scratch file, to be read only by
this script); ``run`` solves them all again with the current code and counts, over the rovers
that were running, how many converged, were rate limited (solved with a joint held at its
per-step box) or failed.
"""
from __future__ import annotations

import argparse
import json
import pickle
import tempfile
import time
from pathlib import Path

import numpy as np

from convergence import straight_runs  # benchmarks/ is the script's own directory

from rocker_bogie_sim.model import dynamics, simulator
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.terrain import load_terrain


def capture(a) -> dict:
    p, t = load_vehicle(a.vehicle), load_terrain(a.terrain)
    B = a.rovers
    sim = straight_runs(p, t, B, a.seed)
    calls = []
    solve = simulator.settle

    def recording(*args, **kw):
        calls.append((args, kw))
        return solve(*args, **kw)

    simulator.settle = recording
    try:
        for _ in range(a.steps):
            sim.step()
    finally:
        simulator.settle = solve
    with open(a.out, "wb") as f:
        pickle.dump(calls, f)
    return {"captured": a.out, "terrain": a.terrain, "vehicle": p.name, "rovers": B, "steps": a.steps,
            "seed": a.seed, "problems": int(sum(int(np.sum(kw["active"])) for _, kw in calls))}


def run(files) -> dict:
    out = {"converged": 0, "rate_limited": 0, "failed": 0, "iterations": 0}
    t0 = time.perf_counter()
    for name in files:
        with open(name, "rb") as f:
            calls = pickle.load(f)
        for args, kw in calls:
            eq = dynamics.settle(*args, **kw)
            act = np.asarray(kw["active"], bool)
            out["converged"] += int((eq.converged & act).sum())
            out["rate_limited"] += int((eq.rate_limited & act).sum())
            out["failed"] += int((~eq.converged & ~eq.rate_limited & act).sum())
            out["iterations"] += int(eq.iterations[act].sum())
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return {"benchmark": "settle replay", "files": list(files), **out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd")
    c = sub.add_parser("capture")
    c.add_argument("--out", required=True)
    c.add_argument("--terrain", default="mars_random")
    c.add_argument("--vehicle", default="rocky3")
    c.add_argument("--rovers", type=int, default=128)
    c.add_argument("--steps", type=int, default=60)
    c.add_argument("--seed", type=int, default=5)
    r = sub.add_parser("run")
    r.add_argument("files", nargs="+")
    a = ap.parse_args()
    if a.cmd is None:
        with tempfile.TemporaryDirectory() as tmp:
            a = c.parse_args(["--out", str(Path(tmp) / "problems.pkl")])
            print(json.dumps({"capture": capture(a), "run": run([a.out])}, indent=2))
    else:
        print(json.dumps(capture(a) if a.cmd == "capture" else run(a.files), indent=2))


if __name__ == "__main__":
    main()
