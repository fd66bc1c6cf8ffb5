"""What the live view (nodes/live_view.py) costs: the CPU of its process, in cores, while a
simulator runs beside it and clients watch. Prints one JSON object.

    python benchmarks/live_view.py [--rtf 1 10] [--seconds 20] [--quick]

For each real-time factor (1: watching at real time, what ``mission --live`` runs; 10: the
simulator's default) the simulator runs with its default publish rates (odom, pose,
joint_states, /tf 20 per simulated second; telemetry and markers 5; the IMU 20; the camera 5)
and the live view beside it, and for each case the live view's CPU time (user + system, from
/proc/PID/stat) is read over ``--seconds`` wall seconds:

* ``idle``: no client;
* ``layout``: one client subscribed to the topics the Foxglove layout
  (config/foxglove/rocker_bogie.json) shows (its plots' topics, /tf and /tf_static included;
  those it only publishes to left out), the mast camera's cloud left out;
* ``layout_camera``: the same with the camera's cloud (320 x 240 points, 5 a simulated second);
* ``all``: one client subscribed to every topic but the camera's cloud and the per-step physics;
* ``four_clients``: four clients as ``layout``.

The clients (rocker_bogie_sim.testing.foxglove_client) run in this process and read all the
while; the simulator's own CPU is reported beside, and the messages the first client received.
The issue's target: a tenth of a core at the default publish rates.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import tempfile
import threading
import time
from pathlib import Path

from rocker_bogie_sim.testing.foxglove_client import FoxgloveClient, live_view_address
from rocker_bogie_sim.testing.process import NodeProcess, node_executable

NS = "/bench"
LAYOUT = Path(__file__).resolve().parents[1] / "config" / "foxglove" / "rocker_bogie.json"
CAMERA = f"{NS}/camera/points"
PHYSICS = f"{NS}/physics"


def layout_topics() -> list[str]:
    """The topics the layout's panels show, in this benchmark's namespace: each topic it names
    (a plot's path ``/joint_states.position[0]`` names /joint_states) but those the app only
    publishes to, and /tf and /tf_static, which its 3D panel follows. The tf topics are
    absolute."""
    layout = json.loads(LAYOUT.read_text())
    published = {layout["configById"]["Publish!cmd_vel"]["topicName"]}
    publish = next(v["publish"] for k, v in layout["configById"].items() if k.startswith("3D!"))
    published |= {publish[k] for k in ("poseTopic", "pointTopic", "poseEstimateTopic")}
    names = set(re.findall(r'"(/[a-z_/]+)', LAYOUT.read_text())) - published
    return sorted({"/tf", "/tf_static"} | {NS + n for n in names if n not in ("/tf", "/tf_static")})


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Reader:
    """Clients reading in a thread each, as an app would."""

    def __init__(self, url: str, n: int, pick):
        self.clients = [FoxgloveClient(url) for _ in range(n)]
        for c in self.clients:
            c.pump_until(lambda c=c: f"{NS}/odom" in c.got.channels and len(c.got.channels) > 15, 30)
            c.pump(1.0)
            c.subscribe(*[t for t in c.got.channels if pick(t)])
        self.stop = False
        self.counts = [0] * n
        self.threads = [threading.Thread(target=self._read, args=(k,), daemon=True) for k in range(n)]
        for t in self.threads:
            t.start()

    def _read(self, k: int) -> None:
        c = self.clients[k]
        while not self.stop:
            c.pump(0.2)
            for msgs in c.got.messages.values():  # counted, not kept
                self.counts[k] += len(msgs)
                msgs.clear()

    def close(self) -> int:
        """Stop reading; the messages the first client received."""
        self.stop = True
        for t in self.threads:
            t.join()
        for c in self.clients:
            c.close()
        return self.counts[0]


def run_case(rtf: float, case: str, seconds: float, tmp: Path) -> dict:
    ros = ["--ros-args", "-r", f"__ns:={NS}"]
    sim = NodeProcess(
        node_executable("simulator"), [*ros, "-p", f"real_time_factor:={rtf}"], tmp / f"sim_{case}.log"
    )
    view = NodeProcess(node_executable("live_view"), [*ros, "-p", "port:=0"], tmp / f"view_{case}.log")
    try:
        url = live_view_address(view)
        if url is None:
            raise RuntimeError(view.exit_report())
        shown = set(layout_topics())
        pick = {
            "idle": None,
            "layout": lambda t: t in shown and t != CAMERA,
            "layout_camera": lambda t: t in shown,
            "all": lambda t: t not in (CAMERA, PHYSICS),
            "four_clients": lambda t: t in shown and t != CAMERA,
        }[case]
        reader = Reader(url, 4 if case == "four_clients" else 1, pick) if pick else None
        time.sleep(2.0)  # subscriptions made, the first latched copies sent
        v0, s0, t0 = cpu_seconds(view.pid), cpu_seconds(sim.pid), time.monotonic()
        time.sleep(seconds)
        v1, s1, t1 = cpu_seconds(view.pid), cpu_seconds(sim.pid), time.monotonic()
        received = reader.close() if reader else 0
        wall = t1 - t0
        return {
            "real_time_factor": rtf,
            "case": case,
            "wall_s": round(wall, 2),
            "live_view_cores": round((v1 - v0) / wall, 4),
            "simulator_cores": round((s1 - s0) / wall, 4),
            "messages_received_per_s": round(received / wall, 1),
        }
    finally:
        view.stop()
        sim.stop()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rtf", type=float, nargs="+", default=[1.0, 10.0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--quick", action="store_true", help="5 s a case, rtf 1, idle and layout only")
    a = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    cases = ["idle", "layout", "layout_camera", "all", "four_clients"]
    if a.quick:
        a.rtf, a.seconds, cases = [1.0], 5.0, ["idle", "layout"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for rtf in a.rtf:
            for case in cases:
                rows.append(run_case(rtf, case, a.seconds, Path(tmp)))
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(
        json.dumps(
            {
                "benchmark": "live_view",
                "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
                "command": "python benchmarks/live_view.py "
                + " ".join(sys.argv[1:] if argv is None else argv),
                "target_cores": 0.1,
                "rows": rows,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
