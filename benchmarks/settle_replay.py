"""The quasi-static settle on a fixed set of problems, so that two versions of it can be
compared on the same inputs (a drive's trajectory, and with it the problems it meets, changes
with any solver detail). Prints JSON.

    python benchmarks/settle_replay.py capture --out FILE.npz [--terrain mars_random] [--rovers 128]
                                       [--steps 60] [--seed 5]
    python benchmarks/settle_replay.py run FILE.npz [FILE.npz ...]
    python benchmarks/settle_replay.py            # both, on a temporary file (``make bench``)

``capture`` drives B rovers straight for N steps as ``benchmarks/convergence.py`` does and
stores every rest and step settle problem (``model.settle.PROBLEM_T``, from each rover's step
scratch) with the outcome the capturing version gave; ``run`` solves them all again with the
current code and counts how many converged, were rate limited (solved with a joint held at its
per-step box) or failed, and how many changed class against the capture. The test fixture
``test/fixtures/settle_problems.npz`` has the same layout.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from convergence import straight_runs  # benchmarks/ is the script's own directory
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.records import model_record
from rocker_bogie_sim.model.simulator import RUNNING
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.model.views import settle_problems


def capture(a) -> dict:
    p, t = load_vehicle(a.vehicle), load_terrain(a.terrain)
    sim = straight_runs(p, t, a.rovers, a.seed)
    problems, results = [sim.work.problem.copy()], [sim.work.result.copy()]
    for _ in range(a.steps):
        running = sim.status == RUNNING
        sim.step()
        problems.append(sim.work.problem[running].copy())
        results.append(sim.work.result[running].copy())
    pb, res = np.concatenate(problems), np.concatenate(results)
    np.savez_compressed(
        a.out,
        problems=pb,
        terrain=np.zeros(len(pb), np.int8),
        terrain_names=np.array([t.name]),
        vehicle=np.array([p.name]),
        converged=res["converged"],
        rate_limited=res["rate_limited"],
        iterations=res["iterations"],
        q=res["q"],
    )
    return {
        "captured": a.out,
        "terrain": a.terrain,
        "vehicle": p.name,
        "rovers": a.rovers,
        "steps": a.steps,
        "seed": a.seed,
        "problems": len(pb),
    }


def run(files) -> dict:
    out = {
        "problems": 0,
        "converged": 0,
        "rate_limited": 0,
        "failed": 0,
        "class_changed": 0,
        "newly_failed": 0,
        "iterations": 0,
    }
    t0 = time.perf_counter()
    for name in files:
        f = np.load(name)
        problems = f["problems"].view(np.recarray)
        vehicle = load_vehicle(str(f["vehicle"][0]))
        for k, terrain in enumerate(f["terrain_names"]):
            sel = f["terrain"] == k
            res, _ = settle_problems(model_record(vehicle), load_terrain(str(terrain)), problems[sel])
            failed = ~res.converged & ~res.rate_limited
            out["problems"] += int(sel.sum())
            out["converged"] += int(res.converged.sum())
            out["rate_limited"] += int(res.rate_limited.sum())
            out["failed"] += int(failed.sum())
            out["class_changed"] += int(
                ((res.converged != f["converged"][sel]) | (res.rate_limited != f["rate_limited"][sel])).sum()
            )
            out["newly_failed"] += int((failed & (f["converged"][sel] | f["rate_limited"][sel])).sum())
            out["iterations"] += int(res.iterations.sum())
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    return {"benchmark": "settle replay", "files": [str(f) for f in files], **out}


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
            a = c.parse_args(["--out", str(Path(tmp) / "problems.npz")])
            fixture = Path(__file__).resolve().parents[1] / "test" / "fixtures" / "settle_problems.npz"
            print(
                json.dumps({"capture": capture(a), "run": run([a.out]), "fixture": run([fixture])}, indent=2)
            )
    else:
        print(json.dumps(capture(a) if a.cmd == "capture" else run(a.files), indent=2))


if __name__ == "__main__":
    main()
