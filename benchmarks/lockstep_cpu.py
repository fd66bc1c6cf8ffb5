"""Where a lockstep mission's time goes: the CPU seconds each process spent during the run.
Prints one JSON object.

    python benchmarks/lockstep_cpu.py [--runs 3] [-- MISSION ARGS...]

Runs ``mission`` (default: ``--terrain hill_ahead --real-time-factor max``) ``--runs`` times
after a warm-up mission, and samples every node process's CPU time (user + system, from
/proc, every 0.1 wall s). Per run: the run's wall time from the summary (``run_wall_s``: goal
to outcome at rest), the lockstep rounds the mission took part in, the outcome and energy
(equal in every run: lockstep), and each process's CPU seconds between the end of the
start-up and the last sample with every node alive (``cpu_s``), with their sum. The processes
compete for the cores, so a run's wall time is at least its busiest process's CPU time and
about the sum over the cores when they are all busy. Linux only (/proc).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

MISSION = Path(sys.executable).parent / "mission"
NODES = ("simulator", "path_planner", "traversability", "mission")
DEFAULT = ["--terrain", "hill_ahead", "--real-time-factor", "max"]


def _cpu_s(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def _node_pids(parent: int) -> dict[str, int]:
    """The mission's node processes (its children), by the console script they run."""
    out = {}
    try:
        children = Path(f"/proc/{parent}/task/{parent}/children").read_text().split()
    except OSError:
        return out
    for pid in map(int, children):
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for name in NODES:
            if any(a.endswith(f"/{name}".encode()) for a in argv[:2]):
                out[name] = pid
    return out


def run(args: list[str], env: dict) -> dict:
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [str(MISSION), *args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, text=True
    )
    samples = []  # (wall s since start, {process: CPU s})
    while proc.poll() is None:
        pids = {"mission": proc.pid, **_node_pids(proc.pid)}
        samples.append((time.monotonic() - t0, {n: _cpu_s(p) for n, p in pids.items()}))
        time.sleep(0.1)
    summary = json.loads(proc.stdout.read() or "{}")
    if "run_wall_s" not in summary:
        return {"outcome": summary.get("outcome", "no summary")}
    start = summary["startup_wall_s"]
    end = start + summary["run_wall_s"]
    alive = [(t, c) for t, c in samples if all(c.get(n) is not None for n in NODES)]
    first = min(alive, key=lambda s: abs(s[0] - start))[1]
    last = [c for t, c in alive if t <= end + 0.2][-1]
    cpu = {n: round(last[n] - first[n], 2) for n in NODES}
    return {
        "outcome": summary["outcome"],
        "energy_J": summary.get("energy_J"),
        "sync_rounds": summary.get("sync_rounds"),
        "run_wall_s": round(summary["run_wall_s"], 2),
        "cpu_s": cpu,
        "cpu_total_s": round(sum(cpu.values()), 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("mission_args", nargs="*", help="after --: the mission's arguments")
    a = ap.parse_args()
    args = a.mission_args or DEFAULT
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 101))
    run(["--terrain", "flat", "--goal", "2.0", "2.5", "--real-time-factor", "max"], env)  # kernels loaded
    runs = [run(args, env) for _ in range(a.runs)]
    print(
        json.dumps(
            {
                "mission": args,
                "machine": {"cores": os.cpu_count(), "python": platform.python_version()},
                "runs": runs,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
