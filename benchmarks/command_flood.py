"""Command flood: N commands at a fixed rate on cmd_vel / cmd_steering, most of them invalid,
from this process to a simulator node running as its own process (as ``ros2 run`` starts it).

Prints one JSON object: what was sent (valid / invalid per kind), what the simulator's
telemetry counted (received, rejected, dropped before the node took them), whether the node
stayed up, and the machine. Run by hand (``make bench``), never inside the tests.

    python benchmarks/command_flood.py [--count 10000] [--rate 1000] [--invalid 0.75]
                                       [--real-time-factor 10] [--terrain flat]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

#: Invalid kinds, cycled: (topic, speed or None, second value, array length for cmd_steering).
INVALID = [
    ("cmd_vel", math.nan, 0.0),
    ("cmd_vel", math.inf, 0.0),
    ("cmd_vel", -0.05, 0.0),
    ("cmd_vel", 1e308, 0.0),
    ("cmd_vel", 0.05, math.nan),
    ("cmd_vel", 0.05, 1e308),
    ("cmd_steering", [math.nan, 0.0]),
    ("cmd_steering", [0.05, math.inf]),
    ("cmd_steering", [-0.05, 0.0]),
    ("cmd_steering", [1e308, 0.0]),
    ("cmd_steering", []),
    ("cmd_steering", [0.05]),
    ("cmd_steering", [0.05, 0.1, 0.2]),
]
#: Valid kinds, cycled (5e-324 is a subnormal yaw rate: in range, so valid).
#: They turn (radius 0.25 m and wheel one at 0.3 rad), so the rover stays on the map.
VALID = [
    ("cmd_vel", 0.05, 0.2),
    ("cmd_vel", 0.05, 5e-324),
    ("cmd_steering", [0.05, 0.3]),
    ("cmd_steering", [5e-324, 0.3]),
]


def rover_values(tel):
    from rocker_bogie_sim.ros.protocol import Telemetry

    return Telemetry.from_msg(tel).rover


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=10000)
    ap.add_argument(
        "--rate", type=float, default=1000.0, help="commands per wall second (both topics together)"
    )
    ap.add_argument("--invalid", type=float, default=0.75, help="fraction of invalid commands")
    ap.add_argument("--real-time-factor", type=float, default=10.0)
    ap.add_argument("--terrain", default="flat")
    ap.add_argument("--timeout", type=float, default=120.0, help="wall seconds for the whole run")
    args = ap.parse_args(argv)

    from domain_coordinator import domain_id

    with domain_id() as did:
        os.environ["ROS_DOMAIN_ID"] = str(did)
        return run(args)


#: The telemetry's command counts, taken before the flood and once the node has taken everything.
COUNTS = ("received_commands", "rejected_commands", "dropped_commands")


def start_simulator(args, ns: str) -> subprocess.Popen:
    """The simulator node as its own process in namespace ``ns`` (as ``ros2 run`` starts it)."""
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rocker_bogie_sim.nodes.simulator",
            "--ros-args",
            "-r",
            f"__ns:=/{ns}",
            "-p",
            f"terrain:={args.terrain}",
            "-p",
            f"real_time_factor:={args.real_time_factor}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def settings(args) -> dict:
    """The head of the JSON object: what the flood is asked to do, and the publishers' QoS."""
    from rocker_bogie_sim.ros import qos

    return {
        "benchmark": "command_flood",
        "count": args.count,
        "rate_hz": args.rate,
        "invalid_fraction": args.invalid,
        "real_time_factor": args.real_time_factor,
        "terrain": args.terrain,
        "publisher_qos": {
            k: v for k, v in qos.to_bag_qos(qos.COMMAND).items() if k in ("history", "depth", "reliability")
        },
    }


def flood(args, pubs) -> tuple[dict, float, float, float]:
    """``args.count`` commands at ``args.rate``, the ``args.invalid`` fraction of them invalid
    (evenly spread), each kind cycled: (sent per validity and topic, monotonic start, send wall
    time, worst lateness against the schedule)."""
    from geometry_msgs.msg import Twist
    from std_msgs.msg import Float64MultiArray

    sent = {"valid": 0, "invalid": 0, "cmd_vel": 0, "cmd_steering": 0}
    period = 1.0 / args.rate
    t0 = time.monotonic()
    vi = ii = 0
    late = 0.0
    for k in range(args.count):
        due = t0 + k * period
        now = time.monotonic()
        if due > now + 0.002:
            time.sleep(due - now - 0.001)
        while time.monotonic() < due:
            pass
        late = max(late, time.monotonic() - due)
        bad = math.floor((k + 1) * args.invalid) > math.floor(k * args.invalid)  # evenly spread
        kind = INVALID[ii % len(INVALID)] if bad else VALID[vi % len(VALID)]
        if bad:
            ii += 1
        else:
            vi += 1
        topic = kind[0]
        if topic == "cmd_vel":
            msg = Twist()
            msg.linear.x, msg.angular.z = float(kind[1]), float(kind[2])
        else:
            msg = Float64MultiArray(data=[float(v) for v in kind[1]])
        pubs[topic].publish(msg)
        sent["invalid" if bad else "valid"] += 1
        sent[topic] += 1
    return sent, t0, time.monotonic() - t0, late


def wait_settled(spin_until, state) -> float:
    """Spin until the telemetry's COUNTS have been unchanged for a wall second (the node has
    taken everything): the monotonic time they last changed."""
    seen = {"v": None, "since": time.monotonic()}

    def settled():
        now = tuple(getattr(rover_values(state["tel"]), k) for k in COUNTS)
        if now != seen["v"]:
            seen.update(v=now, since=time.monotonic())
        return time.monotonic() - seen["since"] > 1.0

    spin_until(settled)
    return seen["since"]


def count_changes(before, after) -> dict:
    """Each of COUNTS from ``before`` to ``after`` (None if ``after`` has none)."""

    def delta(key):
        if getattr(after, key) is None:
            return None
        return getattr(after, key) - (getattr(before, key) or 0)

    return {k: delta(k) for k in COUNTS}


def stop_simulator(sim: subprocess.Popen, out: dict) -> None:
    """Interrupt the simulator if it is still up (killed after 10 s); its exit code and, if it
    printed one, the end of its traceback into ``out``."""
    if sim.poll() is None:
        os.killpg(sim.pid, 2)
        try:
            sim.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(sim.pid, 9)
            sim.wait()
    err = sim.stderr.read().decode(errors="replace")
    out["simulator_exit"] = sim.returncode
    if "Traceback" in err:
        out["simulator_traceback"] = err[-2000:]


def machine() -> dict:
    import numpy as np

    return {
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "processor": platform.machine(),
    }


def run(args) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    from rocker_bogie_sim.ros import qos

    ns = f"flood{os.getpid()}"
    sim = start_simulator(args, ns)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    node = rclpy.create_node("flood", namespace=ns, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    state = {"tel": None, "n_tel": 0}

    def on_tel(msg):
        state["tel"], state["n_tel"] = msg, state["n_tel"] + 1

    node.create_subscription(DiagnosticArray, "telemetry", on_tel, qos.STATE_SUB)
    pubs = {
        "cmd_vel": node.create_publisher(Twist, "cmd_vel", qos.COMMAND),
        "cmd_steering": node.create_publisher(Float64MultiArray, "cmd_steering", qos.COMMAND),
    }
    deadline = time.monotonic() + args.timeout
    out: dict = settings(args)

    def spin_until(pred) -> bool:
        while time.monotonic() < deadline and sim.poll() is None:
            ex.spin_once(timeout_sec=0.02)
            if pred():
                return True
        return False

    try:
        ready = spin_until(
            lambda: all(p.get_subscription_count() for p in pubs.values()) and state["tel"] is not None
        )
        if not ready:
            out["error"] = "simulator did not come up"
            return 1
        before = rover_values(state["tel"])
        sent, t0, wall, late = flood(args, pubs)
        out["sent"] = sent
        out["send_wall_s"] = wall
        out["achieved_rate_hz"] = args.count / wall
        out["max_send_lateness_s"] = late
        out["drain_wall_s"] = wait_settled(spin_until, state) - t0 - wall
        after = rover_values(state["tel"])
        out["simulator_real_time_factor"] = after.real_time_factor
        out["simulator_alive"] = sim.poll() is None
        out["telemetry"] = count_changes(before, after)
        got = out["telemetry"]
        if got["received_commands"] is not None:
            out["never_reached_node"] = args.count - got["received_commands"]
        out["status_after"] = after.status.value
    finally:
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
        stop_simulator(sim, out)
        out["machine"] = machine()
        print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
