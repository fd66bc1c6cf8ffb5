"""Lockstep missions: the same result at any real-time factor and machine load, and the wall
time of a mission as fast as the barrier allows. Prints one JSON object.

    python benchmarks/lockstep.py [--missions default mars_random fault] [--rtf 20 200 max]
        [--runs 3] [--loaded-run 2] [--bags] [--quick]

Each mission (``default``: hill_ahead; ``mars_random``; ``fault``: hill_ahead with the front
right wheel's drive free, no torque) runs ``--runs`` times at each real-time factor, the
``--loaded-run``-th of them (counting from 1) while both cores are busy with another
process. Every run's summary figures that depend on simulated time (outcome, planner status,
simulated time, energy, work, distance, attitude extremes, wheel one, the final pose) are
compared with the first run's, exactly (to the last bit); with ``--bags`` every run is
recorded and its bag compared with the first run's message by message (``bags.compare``).
Reported per run: the wall time of the run itself (from the goal to the outcome at rest,
nodes up: ``run_wall_s``), the start-up (``startup_wall_s``: processes started, kernels
loaded from the cache, everyone joined) and the whole command's. A warm-up mission runs
first so that the kernels are compiled. ``--quick``: the default mission, max only, 2 runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rocker_bogie_sim.nodes.mission import SIMULATED_FIGURES

MISSION = Path(sys.executable).parent / "mission"
FIGURES = SIMULATED_FIGURES
MISSIONS = {
    "default": ["--terrain", "hill_ahead"],
    "mars_random": ["--terrain", "mars_random"],
    "fault": ["--terrain", "hill_ahead", "--simulator-param", "faults:=front_right.drive=free"],
}


def run(args: list[str], out: Path, name: str, bag: bool, loaded: bool) -> dict:
    burner = None
    if loaded:  # both cores busy with another process
        burner = subprocess.Popen(
            [sys.executable, "-c", "import os\nos.fork()\nwhile True:\n    pass\n"], start_new_session=True
        )
    cmd = [
        str(MISSION),
        *args,
        "--namespace",
        name,
        "--log-dir",
        str(out / f"{name}_logs"),
        "--timeout",
        "600",
    ]
    if bag:
        cmd += ["--bag", str(out / name)]
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=700)
    finally:
        if burner is not None:
            os.killpg(burner.pid, signal.SIGKILL)
            burner.wait()
    rep = json.loads(p.stdout) if p.stdout.strip() else {"outcome": f"no summary: {p.stderr[-500:]}"}
    rep["command_wall_s"] = time.monotonic() - t0
    return rep


def compare_runs(runs: list[tuple[str, dict]], out: Path, bags: bool) -> dict:
    """One mission at one real-time factor: the first run's figures, and per run whether its
    simulated-time figures (and with ``bags`` its bag) are the first run's, with its wall times."""
    from rocker_bogie_sim.bags.compare import compare_bags

    first_name, first = runs[0]
    entry = {
        "outcome": first.get("outcome"),
        "sim_time_s": first.get("sim_time_s"),
        "energy_J": first.get("energy_J"),
        "runs": [],
    }
    for name, rep in runs:
        same = all(rep.get(f) == first.get(f) for f in FIGURES)
        row = {
            "loaded": rep["loaded"],
            "same_figures": same,
            "run_wall_s": rep.get("run_wall_s"),
            "startup_wall_s": rep.get("startup_wall_s"),
            "command_wall_s": round(rep["command_wall_s"], 3),
        }
        if bags and name != first_name:
            cmp = compare_bags(out / first_name, out / name, namespace_a=first_name, namespace_b=name)
            row["same_bag"] = cmp["identical"]
            if not cmp["identical"]:  # which topics, and from which message on
                row["bag_differs"] = {
                    t: v["first_difference"]
                    for t, v in cmp["topics"].items()
                    if v["first_difference"] is not None
                }
                row["bag_only_in_one"] = cmp["only_in_a"] + cmp["only_in_b"]
            row["bag_messages"] = sum(v["count_a"] for v in cmp["topics"].values())
        entry["runs"].append(row)
    entry["all_same"] = all(r["same_figures"] and r.get("same_bag", True) for r in entry["runs"])
    return entry


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--missions", nargs="+", default=list(MISSIONS), choices=list(MISSIONS))
    ap.add_argument("--rtf", nargs="+", default=["20", "200", "max"])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--loaded-run", type=int, default=2)
    ap.add_argument("--bags", action="store_true")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    if a.quick:
        a.missions, a.rtf, a.runs, a.loaded_run = ["default"], ["max"], 2, 0
    # imported here as before the split, so that a missing bag reader fails before any mission runs
    from rocker_bogie_sim.bags.compare import compare_bags  # noqa: F401

    env_ok = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
    if not env_ok:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 101))
    out = Path(tempfile.mkdtemp(prefix="lockstep_bench_"))
    run(
        ["--terrain", "flat", "--goal", "2.0", "2.5", "--real-time-factor", "max"],
        out,
        "warmup",
        False,
        False,
    )
    results = {}
    for m in a.missions:
        for rtf in a.rtf:
            key = f"{m}@{rtf}"
            runs = []
            for k in range(1, a.runs + 1):
                name = f"{m}_{rtf}_{k}".replace(".", "_")
                rep = run([*MISSIONS[m], "--real-time-factor", rtf], out, name, a.bags, k == a.loaded_run)
                rep["loaded"] = k == a.loaded_run
                runs.append((name, rep))
            results[key] = compare_runs(runs, out, a.bags)
    print(
        json.dumps(
            {
                "benchmark": "lockstep missions: identical results at any speed and load; wall time",
                "command": "python benchmarks/lockstep.py " + " ".join(sys.argv[1:]),
                "missions": {m: MISSIONS[m] for m in a.missions},
                "results": results,
                "machine": {
                    "cores": os.cpu_count(),
                    "python": platform.python_version(),
                    "platform": platform.platform(),
                },
                "output": str(out),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
