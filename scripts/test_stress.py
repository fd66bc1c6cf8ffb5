"""Run the test suite again and again, alone and with both cores busy, and list every test that
ever failed (``make test-stress``). Prints one JSON object.

    python scripts/test_stress.py [--runs 5] [--loaded 2 4] [PYTEST_ARGS ...]

Run k (counting from 1) of ``--runs`` is made while another process keeps both cores busy when k
is in ``--loaded``. Each run is ``python -m pytest -p no:cacheprovider -q -rf`` plus the
arguments after the options (the suite ``make test`` runs by default), in a ROS domain of its
own; its wall time, outcome counts and failing tests are reported.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BURN = "import os\nos.fork()\nwhile True:\n    pass\n"


def one_run(k: int, loaded: bool, extra: list[str]) -> dict:
    burner = subprocess.Popen([sys.executable, "-c", BURN], start_new_session=True) if loaded else None
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env["ROS_DOMAIN_ID"] = str((os.getpid() + k) % 100 + 101)
    t0 = time.monotonic()
    try:
        p = subprocess.run(
            [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "-rf", *extra],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
        )
    finally:
        if burner is not None:
            os.killpg(burner.pid, signal.SIGKILL)
            burner.wait()
    wall = time.monotonic() - t0
    tail = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ""
    counts = {m[1]: int(m[0]) for m in re.findall(r"(\d+) (passed|failed|errors?|skipped)", tail)}
    failed = sorted(set(re.findall(r"^(?:FAILED|ERROR) (\S+)", p.stdout, re.M)))
    # the short summary's line of each failure: the test and the first line of why
    why = sorted(set(re.findall(r"^(?:FAILED|ERROR) \S+ - .*$", p.stdout, re.M)))
    if p.returncode != 0:  # the whole output of a failed run, for the tracebacks
        log = ROOT / "build" / f"test_stress_run{k}.log"
        log.parent.mkdir(exist_ok=True)
        log.write_text(p.stdout + p.stderr)
    return {
        "run": k,
        "loaded": loaded,
        "exit_status": p.returncode,
        "wall_s": round(wall, 1),
        "counts": counts,
        "failed": failed,
        "why": why,
        **({"log": str(log.relative_to(ROOT))} if p.returncode != 0 else {}),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--loaded", type=int, nargs="*", default=[2, 4])
    a, extra = ap.parse_known_args()
    runs = []
    for k in range(1, a.runs + 1):
        r = one_run(k, k in a.loaded, extra)
        runs.append(r)
        print(json.dumps(r), file=sys.stderr, flush=True)
    ever = sorted({t for r in runs for t in r["failed"]})
    print(
        json.dumps(
            {
                "command": "python scripts/test_stress.py " + " ".join(sys.argv[1:]),
                "runs": runs,
                "all_passed": all(r["exit_status"] == 0 for r in runs),
                "ever_failed": {t: [r["run"] for r in runs if t in r["failed"]] for t in ever},
                "machine": {"cores": os.cpu_count(), "python": platform.python_version()},
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
