"""docs/figures/live_view_hill_ahead.png: what a Foxglove client receives over the live view
during ``mission --live``, drawn from the received messages alone (CDR decoded with rclpy).

    python scripts/live_view_figure.py [--out docs/figures/live_view_hill_ahead.png] [--port 8765]

It runs the default mission (hill_ahead) with ``--live`` at 5x real time, connects the
independent client (rocker_bogie_sim.testing.foxglove_client) as the app would, subscribes to the
topics the layout's 3D panel shows, and draws the terrain (the latched cloud), the planner's rays
and plan, the look-ahead's simulated tracks and the rover's true track (ground_truth/odom) from
what arrived. It is not a screenshot of the app (there is none on a machine without a browser);
it shows that the app's 3D panel gets everything it draws. Prints the message counts (JSON).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from nav_msgs.msg import Odometry, Path as PathMsg
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from rocker_bogie_sim.ros.live import live_url
from rocker_bogie_sim.testing.foxglove_client import connect_when_up

REPO = Path(__file__).resolve().parents[1]
TOPICS = ("terrain", "planner/rays", "plan", "traversability/paths", "ground_truth/odom", "markers")


#: PointField datatypes: FLOAT32 and FLOAT64.
FLOATS = {7: np.float32, 8: np.float64}


def cloud_xyz(msg: PointCloud2) -> np.ndarray:
    """(n, 3) x, y, z of a PointCloud2 (float32 or float64 fields, little-endian)."""
    fields = {f.name: f for f in msg.fields}
    raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(-1, msg.point_step)

    def column(name: str) -> np.ndarray:
        f = fields[name]
        kind = np.dtype(FLOATS[f.datatype])
        return raw[:, f.offset : f.offset + kind.itemsize].copy().view(kind)[:, 0]

    return np.stack([column(k) for k in "xyz"], axis=1)


def lines(array: MarkerArray) -> list[np.ndarray]:
    return [np.array([[p.x, p.y] for p in m.points]) for m in array.markers if len(m.points) >= 2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "figures" / "live_view_hill_ahead.png")
    ap.add_argument("--port", type=int, default=8765)
    a = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    mission = Path(sys.executable).parent / "mission"
    cmd = [str(mission), "--live", str(a.port), "--real-time-factor", "5", "--namespace", "fig"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        client = connect_when_up(live_url("127.0.0.1", a.port), alive=lambda: proc.poll() is None)
        if client is None:
            raise SystemExit("no live view to connect to")
        want = [f"/fig/{t}" for t in TOPICS]
        client.pump_until(lambda: all(t in client.got.channels for t in want[:2]), 30)
        subscribed: set[str] = set()
        while proc.poll() is None:
            new = [t for t in want if t in client.got.channels and t not in subscribed]
            if new:
                client.subscribe(*new)
                subscribed.update(new)
            try:
                client.pump(0.2)
            except Exception:  # noqa: BLE001 - the mission ended and took the server with it
                break
        summary = json.loads(proc.communicate(timeout=120)[0])
    finally:
        if proc.poll() is None:
            proc.kill()
    got = client.got.messages
    last = lambda t, cls: deserialize_message(got[f"/fig/{t}"][-1][1], cls)  # noqa: E731
    terrain = cloud_xyz(last("terrain", PointCloud2))
    track = np.array(
        [
            [o.pose.pose.position.x, o.pose.pose.position.y]
            for o in (deserialize_message(b, Odometry) for _, b in got["/fig/ground_truth/odom"])
        ]
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.2), dpi=110)
    sc = ax.scatter(terrain[:, 0], terrain[:, 1], c=terrain[:, 2], s=4, cmap="terrain", marker="s")
    fig.colorbar(sc, ax=ax, label="terrain height z, m (/terrain, latched)")
    for _, b in got.get("/fig/traversability/paths", []):
        for xy in lines(deserialize_message(b, MarkerArray)):
            ax.plot(xy[:, 0], xy[:, 1], color="0.35", lw=0.5, alpha=0.5)
    for _, b in got.get("/fig/planner/rays", [])[-1:]:
        for xy in lines(deserialize_message(b, MarkerArray)):
            ax.plot(xy[:, 0], xy[:, 1], color="tab:orange", lw=0.8, alpha=0.8)
    plan = last("plan", PathMsg)
    ax.plot([p.pose.position.x for p in plan.poses], [p.pose.position.y for p in plan.poses], "g-", lw=2)
    ax.plot(track[:, 0], track[:, 1], "r-", lw=1.5, label="ground_truth/odom (base_link)")
    ax.plot(*summary["goal"], "k*", ms=12, label="goal (wheel one)")
    ax.set(xlabel="x, m (map)", ylabel="y, m (map)", aspect="equal")
    ax.set_title(
        "Received over the live view (ws://127.0.0.1, foxglove.sdk.v1) during mission --live\n"
        "grey: look-ahead tracks, orange: last rays, green: last plan",
        fontsize=9,
    )
    ax.legend(loc="lower right", fontsize=8)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, bbox_inches="tight")
    counts = {t: len(got.get(f"/fig/{t}", [])) for t in TOPICS}
    print(json.dumps({"figure": str(a.out), "outcome": summary["outcome"], "messages": counts}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
