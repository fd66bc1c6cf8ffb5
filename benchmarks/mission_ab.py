"""Two versions of the code, one mission, runs interleaved: the wall times of ``mission``, phase by
phase. Prints one JSON object.

    python benchmarks/mission_ab.py TREE_A TREE_B [--pairs 5] [-- MISSION ARGS]

TREE_A and TREE_B are checkouts of the repository (e.g. ``git worktree add /tmp/a HEAD~1``);
each run is ``mission`` with PYTHONPATH set to the tree, so that its code (and its nodes',
which inherit the variable) is imported instead of the installed package. The mission's
arguments default to ``--terrain hill_ahead --real-time-factor max``. After a warm-up run of
each tree, the pairs run A B, B A, A B, ...: this machine's speed drifts by up to 1.5x from one
minute to the next, and only runs close in time compare. Reported per run and as medians:
``startup`` (the mission's ``startup_wall_s``: nodes started to everyone joined), ``run``
(``run_wall_s``: goal to the outcome at rest), ``rest`` (the rest of the command: the mission
process's own start before it starts the nodes, stopping them, its exit) and ``command`` (the
whole command), seconds; and whether every run's simulated-time figures are the first run's.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

from rocker_bogie_sim.nodes.mission import SIMULATED_FIGURES

MISSION = Path(sys.executable).parent / "mission"
DEFAULT = ["--terrain", "hill_ahead", "--real-time-factor", "max"]
PHASES = ("startup", "run", "rest", "command")


def run(tree: str, args: list[str], env: dict[str, str]) -> dict:
    t0 = time.monotonic()
    p = subprocess.run([str(MISSION), *args], env=dict(env, PYTHONPATH=tree), capture_output=True, text=True)
    command = time.monotonic() - t0
    if not p.stdout.strip():
        raise RuntimeError(f"mission printed no summary ({p.returncode}): {p.stderr[-2000:]}")
    s = json.loads(p.stdout)
    return {
        "outcome": s["outcome"],
        "figures": {f: s.get(f) for f in SIMULATED_FIGURES},
        "startup": round(s["startup_wall_s"], 3),
        "run": round(s["run_wall_s"], 3),
        "rest": round(command - s["startup_wall_s"] - s["run_wall_s"], 3),
        "command": round(command, 3),
    }


def _commit(tree: str) -> str:
    """The tree's commit, "+" when it has changes of its own."""
    git = ["git", "-C", tree]
    head = subprocess.run(
        [*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(
        [*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True
    )
    return head + ("+" if dirty.stdout.strip() else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tree_a")
    ap.add_argument("tree_b")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("mission_args", nargs="*", help="after --: the mission's arguments")
    a = ap.parse_args()
    args = a.mission_args or DEFAULT
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 101))
    trees = {"A": str(Path(a.tree_a).resolve()), "B": str(Path(a.tree_b).resolve())}
    for tree in trees.values():
        run(tree, args, env)  # warm-up: kernels compiled or loaded into the page cache
    runs: dict[str, list[dict]] = {"A": [], "B": []}
    for i in range(a.pairs):
        for k in ("A", "B") if i % 2 == 0 else ("B", "A"):
            runs[k].append(run(trees[k], args, env))
    first = runs["A"][0]["figures"]
    out = {
        "benchmark": "mission wall times, two trees interleaved",
        "command": "python benchmarks/mission_ab.py " + " ".join(sys.argv[1:]),
        "mission": args,
        "trees": {k: {"path": t, "commit": _commit(t)} for k, t in trees.items()},
        "same_figures": all(r["figures"] == first for k in runs for r in runs[k]),
        "median_s": {k: {ph: statistics.median(r[ph] for r in runs[k]) for ph in PHASES} for k in runs},
        "runs": {k: [{f: r[f] for f in ("outcome", *PHASES)} for r in v] for k, v in runs.items()},
        "machine": {"cores": os.cpu_count(), "python": platform.python_version()},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
