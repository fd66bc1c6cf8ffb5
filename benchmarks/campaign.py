"""Campaign throughput and reproducibility: N missions of the mars_like campaign (10 m on
Eq. 2.1 random terrain) on local processes, then (``--dask``) the same missions through a
Dask LocalCluster (``--kill-worker``: one worker killed mid-campaign), then a re-run that must
skip them all. Prints one JSON object (figures in docs/campaigns.md):

    python benchmarks/campaign.py --missions 200 --jobs 2 --dask --kill-worker

``--paired A B``: the CPU seconds a mission of two source trees (each a checkout, e.g. a git
worktree, imported through PYTHONPATH), one worker process each, the missions run one at a
time and in turn (A then B, then B then A, ...) so that the machine's drift falls on both
alike; and whether every row is the same but for the machine's fields:

    python benchmarks/campaign.py --spec config/campaigns/mars_like_waves.yaml --missions 40 \
        --paired /tmp/before /tmp/after
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from rocker_bogie_sim.resources import share_dir
from rocker_bogie_sim.studies import campaign as C


def comparable(rows):
    return {r["mission"]: {k: v for k, v in r.items() if k not in C.MACHINE_FIELDS} for r in rows}


def _command() -> str:
    return "python benchmarks/" + Path(__file__).name + " " + " ".join(sys.argv[1:])


def serve(spec_path: str) -> int:
    """A ``--paired`` worker: the kernels loaded, then one row (JSON line) per mission index
    read from stdin."""
    spec = C.load_spec(spec_path)
    C.run_one(dict(C.mission(spec, 0), max_time=2.0))
    print("ready", flush=True)
    for line in sys.stdin:
        print(json.dumps(C.run_one(C.mission(spec, int(line))), sort_keys=True), flush=True)
    return 0


def paired(spec_path: str, count: int, trees: list[str]) -> dict:
    """Missions 0..count-1 on the trees in turn (``--paired``): CPU s a mission of each, B / A,
    and whether the rows are the same."""
    workers = []
    for tree in trees:
        env = dict(os.environ, PYTHONPATH=str(Path(tree).resolve()))
        w = subprocess.Popen(
            [sys.executable, __file__, "--serve", spec_path],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
        )  # fmt: skip
        if w.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the worker of {tree} did not start")
        workers.append(w)
    rows: list[list[dict]] = [[], []]
    try:
        for i in range(count):
            for w in (0, 1) if i % 2 == 0 else (1, 0):
                workers[w].stdin.write(f"{i}\n")
                workers[w].stdin.flush()
                rows[w].append(json.loads(workers[w].stdout.readline()))
    finally:
        for w in workers:
            w.stdin.close()
            w.wait()
    cpu = [[r["cpu_s"] for r in side] for side in rows]
    # as JSON text: to the last digit, and NaN equal to NaN
    a, b = ({i: json.dumps(r, sort_keys=True) for i, r in comparable(side).items()} for side in rows)
    return {
        "trees": trees,
        "missions": count,
        "cpu_s_per_mission": {k: C._stats(c) for k, c in zip("AB", cpu)},
        "B_over_A": round(sum(cpu[1]) / sum(cpu[0]), 4),
        "B_over_A_median_of_missions": round(statistics.median(y / x for x, y in zip(*cpu)), 4),
        "rows_identical": a == b,
        "differing_missions": sorted(i for i in a if a[i] != b.get(i)),
    }


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(share_dir() / "config" / "campaigns" / "mars_like.yaml"))
    ap.add_argument("--missions", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--dask", action="store_true", help="also through a Dask LocalCluster of --jobs workers")
    ap.add_argument("--kill-worker", action="store_true", help="kill one Dask worker mid-campaign")
    ap.add_argument("--out", type=Path, default=None, help="keep the results here (default: a temporary dir)")
    ap.add_argument(
        "--paired", nargs=2, metavar=("A", "B"), help="CPU a mission of two source trees, in turn"
    )
    ap.add_argument("--serve", metavar="SPEC", help=argparse.SUPPRESS)  # a --paired worker
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.serve:
        return serve(args.serve)
    if args.paired:
        res = {"command": _command(), "spec": args.spec, "cores": os.cpu_count()}
        print(json.dumps({**res, **paired(args.spec, args.missions, args.paired)}, indent=1))
        return 0
    spec = C.load_spec(args.spec, args.missions)
    base = args.out or Path(tempfile.mkdtemp(prefix="campaign_bench_"))
    res: dict = {
        "command": _command(),
        "spec": spec.name,
        "missions": spec.count,
        "jobs": args.jobs,
        "cores": os.cpu_count(),
    }
    warm = dict(C.mission(spec, 0), max_time=2.0)
    C.run_one(warm)  # the kernels compiled or loaded once (each worker then loads them)
    local = C.run_campaign(spec, base / "local", jobs=args.jobs, progress=True)
    rows = C.read_rows(base / "local" / "missions.jsonl", spec.digest)
    rep = C.report(rows)
    res["local"] = {
        "wall_s": local["wall_s"],
        "missions_per_s": round(spec.count / local["wall_s"], 4),
        "minutes_for_1000": round(1000 / (spec.count / local["wall_s"]) / 60, 2),
        "cpu_s_per_mission": rep["cpu_s_per_mission"],
        "success_rate": rep["success_rate"],
        "success_ci95": rep["success_ci95"],
        "failure_reasons": rep["failure_reasons"],
    }
    again = C.run_campaign(spec, base / "local", jobs=args.jobs)
    res["rerun_skipped"], res["rerun_ran"] = again["skipped"], again["ran"]
    if args.dask:
        from distributed import Client, LocalCluster

        with (
            LocalCluster(
                n_workers=args.jobs,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address="127.0.0.1:0",
            ) as cluster,
            Client(cluster) as client,
        ):
            client.run(C.run_one, warm)  # every worker loads the kernels before the clock starts
            killed = []
            if args.kill_worker:

                def killer():
                    path = base / "dask" / "missions.jsonl"
                    while not path.exists() or len(path.read_text().splitlines()) < max(2, spec.count // 4):
                        time.sleep(0.2)
                    pids = client.run(os.getpid)
                    addr, pid = sorted(pids.items())[0]
                    killed.append(
                        {"worker": addr, "pid": pid, "after_rows": len(path.read_text().splitlines())}
                    )
                    os.kill(pid, 9)

                threading.Thread(target=killer, daemon=True).start()
            d = C.run_campaign(spec, base / "dask", scheduler=client, progress=True)
        drows = C.read_rows(base / "dask" / "missions.jsonl", spec.digest)
        res["dask"] = {
            "wall_s": d["wall_s"],
            "missions": len(drows),
            "distinct_missions": len({r["mission"] for r in drows}),
            "killed": killed,
            "identical_to_local": comparable(drows) == comparable(rows),
        }
    res["projection_1e5_missions_100_workers_h"] = round(
        1e5 * rep["cpu_s_per_mission"]["mean"] / 100 / 3600, 2
    )
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
