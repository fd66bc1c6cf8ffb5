"""Load: N simulator nodes as N processes (as ``ros2 run`` starts them) in namespaces of their
own, each commanded at a steady rate from this process; do they hold their real-time factor,
and does any command get lost? Prints one JSON object. Run by hand, never inside the tests.

    python benchmarks/many_simulators.py [--simulators 16] [--real-time-factor 2]
        [--command-rate 10] [--seconds 60]

Per simulator: the real-time factor it reports (simulated over wall time across its last
second), the commands this process sent after its first telemetry, and the received,
rejected and dropped counts of its telemetry once the counts have settled.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--simulators", type=int, default=16)
    ap.add_argument("--real-time-factor", type=float, default=2.0)
    ap.add_argument("--command-rate", type=float, default=10.0, help="commands per wall second per simulator")
    ap.add_argument("--seconds", type=float, default=60.0, help="wall seconds of commanding")
    args = ap.parse_args(argv)
    from domain_coordinator import domain_id

    with domain_id() as did:
        os.environ["ROS_DOMAIN_ID"] = str(did)
        return run(args)


def start_simulators(args, names: list[str]) -> list[subprocess.Popen]:
    """A simulator node per namespace of ``names``, each as its own process on flat ground."""
    return [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "rocker_bogie_sim.nodes.simulator",
                "--ros-args",
                "-r",
                f"__ns:=/{ns}",
                "-p",
                "terrain:=flat",
                "-p",
                f"real_time_factor:={args.real_time_factor}",
                "-p",
                "telemetry_rate:=2.0",
                "-p",
                "publish_rate:=5.0",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for ns in names
    ]


def command(args, ex, pubs: dict, names: list[str]) -> dict[str, int]:
    """A circle command to every simulator at ``args.command_rate`` for ``args.seconds`` wall
    seconds, spinning in between: the commands sent to each."""
    from geometry_msgs.msg import Twist

    sent = {ns: 0 for ns in names}
    period = 1.0 / args.command_rate
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < args.seconds:
        due = t0 + k * period
        while time.monotonic() < due:
            ex.spin_once(timeout_sec=max(0.0, min(0.01, due - time.monotonic())))
        msg = Twist()
        msg.linear.x, msg.angular.z = 0.05, 0.2  # a circle of 0.25 m: it stays on the map
        for ns in names:
            pubs[ns].publish(msg)
            sent[ns] += 1
        k += 1
    return sent


def simulator_rows(names, tel, rtf, sent, before, procs) -> list[dict]:
    """Per simulator: its real-time factor while loaded, the commands sent to it and its
    telemetry's received (since the first telemetry), rejected and dropped counts."""
    rows = []
    for ns in names:
        r = tel[ns].rover
        rows.append(
            {
                "namespace": ns,
                "real_time_factor": rtf[ns],
                "sent": sent[ns],
                "received": (r.received_commands or 0) - before[ns],
                "rejected": r.rejected_commands,
                "dropped": r.dropped_commands,
                "alive": procs[names.index(ns)].poll() is None,
            }
        )
    return rows


def summarise(out: dict, rows: list[dict]) -> None:
    """The rows, the real-time factors' least and mean, the commands lost and dropped, and the
    machine, into ``out``."""
    out["rows"] = rows
    rtfs = [r["real_time_factor"] for r in rows if r["real_time_factor"] is not None]
    out["real_time_factor_min"] = min(rtfs) if rtfs else None
    out["real_time_factor_mean"] = sum(rtfs) / len(rtfs) if rtfs else None
    out["commands_lost"] = sum(r["sent"] - r["received"] for r in rows)
    out["commands_dropped"] = sum(r["dropped"] or 0 for r in rows)
    out["load_average"] = os.getloadavg()
    out["machine"] = {"cores": os.cpu_count(), "python": platform.python_version()}


def stop_simulators(procs: list[subprocess.Popen]) -> None:
    """Terminate every simulator; kill those still up 10 s later."""
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def run(args) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from rclpy.executors import SingleThreadedExecutor

    from rocker_bogie_sim.ros import qos
    from rocker_bogie_sim.ros.protocol import Telemetry

    n = args.simulators
    names = [f"load{os.getpid()}_{k}" for k in range(n)]
    procs = start_simulators(args, names)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    node = rclpy.create_node("load", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    tel: dict[str, Telemetry] = {}

    def on_tel(ns):
        def cb(msg):
            tel[ns] = Telemetry.from_msg(msg)

        return cb

    subs = [
        node.create_subscription(DiagnosticArray, f"/{ns}/telemetry", on_tel(ns), qos.STATE_SUB)
        for ns in names
    ]
    pubs = {ns: node.create_publisher(Twist, f"/{ns}/cmd_vel", qos.COMMAND) for ns in names}
    out: dict = {
        "benchmark": "many_simulators",
        "simulators": n,
        "real_time_factor_asked": args.real_time_factor,
        "command_rate_hz": args.command_rate,
        "seconds": args.seconds,
    }
    try:
        t_start = time.monotonic()
        while time.monotonic() - t_start < 300.0 and not (
            len(tel) == n and all(p.get_subscription_count() for p in pubs.values())
        ):
            ex.spin_once(timeout_sec=0.05)
        out["start_wall_s"] = round(time.monotonic() - t_start, 1)
        if len(tel) < n:
            out["error"] = f"only {len(tel)} of {n} simulators came up"
            return 1
        before = {ns: tel[ns].rover.received_commands or 0 for ns in names}
        sent = command(args, ex, pubs, names)
        rtf = {ns: tel[ns].rover.real_time_factor for ns in names}  # while loaded
        settle_end = time.monotonic() + 5.0
        while time.monotonic() < settle_end:
            ex.spin_once(timeout_sec=0.05)
        summarise(out, simulator_rows(names, tel, rtf, sent, before, procs))
        return 0
    finally:
        print(json.dumps(out, indent=1))
        for s in subs:
            node.destroy_subscription(s)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        stop_simulators(procs)


if __name__ == "__main__":
    sys.exit(main())
