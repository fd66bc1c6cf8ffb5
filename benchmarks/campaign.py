"""Campaign throughput and reproducibility: N missions of the mars_like campaign (10 m on
Eq. 2.1 random terrain) on local processes, then (``--dask``) the same missions through a
Dask LocalCluster (``--kill-worker``: one worker killed mid-campaign), then a re-run that must
skip them all. Prints one JSON object (figures in docs/campaigns.md):

    python benchmarks/campaign.py --missions 200 --jobs 2 --dask --kill-worker
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from rocker_bogie_sim.resources import share_dir
from rocker_bogie_sim.studies import campaign as C


def comparable(rows):
    return {r["mission"]: {k: v for k, v in r.items() if k not in C.MACHINE_FIELDS} for r in rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(share_dir() / "config" / "campaigns" / "mars_like.yaml"))
    ap.add_argument("--missions", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--dask", action="store_true", help="also through a Dask LocalCluster of --jobs workers")
    ap.add_argument("--kill-worker", action="store_true", help="kill one Dask worker mid-campaign")
    ap.add_argument("--out", type=Path, default=None, help="keep the results here (default: a temporary dir)")
    args = ap.parse_args(argv)
    spec = C.load_spec(args.spec, args.missions)
    base = args.out or Path(tempfile.mkdtemp(prefix="campaign_bench_"))
    res: dict = {
        "command": "python benchmarks/" + Path(__file__).name + " " + " ".join(sys.argv[1:]),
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
