"""mission: run the three nodes as separate processes (as ``ros2 run`` would start them), send
one goal, wait for the outcome and print a JSON summary. The README's run command.

    mission [--terrain hill_ahead] [--vehicle rocky3] [--goal X Y] [--real-time-factor 20]
            [--timeout 600] [--planner-param NAME:=VALUE ...] [--traversability-param ...]

The node executables are looked up beside this one (lib/rocker_bogie_sim in a colcon install,
the venv's bin/ otherwise). Every child is stopped on exit, also on errors and Ctrl-C. Exit
status 0 when wheel one arrived, 1 when the mission failed, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["main", "Children", "node_command"]

NODES = ("simulator", "path_planner", "traversability")
RECORDER = "bag_recorder"


def node_command(name: str) -> list[str]:
    """The command that starts node ``name``: the executable beside this script when there is
    one (what ``ros2 run rocker_bogie_sim <name>`` runs), else ``python -m``."""
    here = Path(sys.argv[0]).resolve().parent
    exe = here / name
    if exe.is_file() and os.access(exe, os.X_OK):
        return [str(exe)]
    found = shutil.which(name)
    if found:
        return [found]
    return [sys.executable, "-m", f"rocker_bogie_sim.nodes.{name}"]


class Children:
    """Child processes that are always stopped: SIGINT, then SIGKILL after ``grace`` s."""

    def __init__(self, grace: float = 5.0):
        self.procs: list[subprocess.Popen] = []
        self.grace = grace

    def start(self, cmd: list[str], log: Path | None = None, env=None) -> subprocess.Popen:
        out = open(log, "wb") if log else subprocess.DEVNULL
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        self.procs.append(p)
        return p

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + self.grace
        for p in self.procs:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False


def _parse(argv):
    ap = argparse.ArgumentParser(prog="mission", description=__doc__.split("\n\n")[0])
    ap.add_argument("--terrain", default="hill_ahead")
    ap.add_argument("--vehicle", default="rocky3")
    ap.add_argument(
        "--goal", nargs=2, type=float, metavar=("X", "Y"), help="wheel one's goal, m (default: the terrain's)"
    )
    ap.add_argument("--real-time-factor", type=float, default=20.0)
    ap.add_argument("--timeout", type=float, default=900.0, help="wall seconds before giving up")
    ap.add_argument("--namespace", default="", help="ROS namespace for all three nodes")
    ap.add_argument("--simulator-param", action="append", default=[], metavar="NAME:=VALUE")
    ap.add_argument("--planner-param", action="append", default=[], metavar="NAME:=VALUE")
    ap.add_argument("--traversability-param", action="append", default=[], metavar="NAME:=VALUE")
    ap.add_argument("--log-dir", type=Path, default=None, help="write each node's output to DIR/<node>.log")
    ap.add_argument(
        "--bag",
        type=Path,
        default=None,
        help="record the run into this new bag directory: every topic of the three nodes (bag_recorder, "
        "simulated time) and the simulator's full-rate physics record, merged when the mission ends",
    )
    ap.add_argument(
        "--json", action="store_true", help="print the summary as one JSON object (default: also)"
    )
    return ap.parse_args(argv)


def run_mission(args) -> tuple[int, dict]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import String

    from ..model.terrain import load_terrain
    from ..ros import qos
    from ..ros.params import harden_parameter_services
    from ..ros.protocol import PlannerState, PlannerStatus, ProtocolError
    from ..ros.runner import GuardedExecutor, answer_always

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not (math.isfinite(args.real_time_factor) and 0.01 <= args.real_time_factor <= 1000):
        raise ValueError(f"--real-time-factor = {args.real_time_factor}: allowed [0.01, 1000]")
    terrain = load_terrain(args.terrain)
    goal = args.goal or [terrain.scenario.get("goal", {}).get("x"), terrain.scenario.get("goal", {}).get("y")]
    if goal[0] is None or goal[1] is None:
        raise ValueError(f"terrain '{args.terrain}' names no goal: give --goal X Y")
    terrain.require_on_map(goal[0], goal[1], "goal")
    ns = ["-r", f"__ns:=/{args.namespace.strip('/')}"] if args.namespace.strip("/") else []
    common = ["-p", f"vehicle:={args.vehicle}"]
    cmds = {
        "simulator": [
            "--ros-args",
            *ns,
            *common,
            "-p",
            f"terrain:={args.terrain}",
            "-p",
            f"real_time_factor:={float(args.real_time_factor)}",
            *sum((["-p", s] for s in args.simulator_param), []),
        ],
        "path_planner": [
            "--ros-args",
            *ns,
            *common,
            "-p",
            "use_sim_time:=true",
            *sum((["-p", s] for s in args.planner_param), []),
        ],
        "traversability": [
            "--ros-args",
            *ns,
            *common,
            "-p",
            "use_sim_time:=true",
            *sum((["-p", s] for s in args.traversability_param), []),
        ],
    }
    names = list(NODES)
    if args.bag is not None:
        bag = args.bag.resolve()
        for p in (bag, bag.with_name(bag.name + ".physics")):
            if p.exists():
                raise ValueError(f"--bag {p}: already exists; choose a new directory")
        cmds["simulator"] += ["-p", f"physics_bag:={bag.with_name(bag.name + '.physics')}"]
        cmds[RECORDER] = ["--ros-args", *ns, "-p", "use_sim_time:=true", "-p", f"output:={bag}"]
        names.append(RECORDER)
    summary: dict = {
        "terrain": args.terrain,
        "vehicle": args.vehicle,
        "goal": [float(goal[0]), float(goal[1])],
    }
    t_wall0 = time.monotonic()
    with Children() as kids:
        for name in names:
            log = args.log_dir / f"{name}.log" if args.log_dir else None
            if args.log_dir:
                args.log_dir.mkdir(parents=True, exist_ok=True)
            kids.start(node_command(name) + cmds[name], log)
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=[])
        node = rclpy.create_node("mission", context=ctx, namespace=args.namespace.strip("/") or None)
        harden_parameter_services(node)  # a malformed request to ~/set_parameters is answered, not raised
        answer_always(node)
        ex = GuardedExecutor(context=ctx)
        ex.add_node(node)
        state: dict = {"status": None, "telemetry": None}  # the last PlannerStatus and Telemetry

        def on_status(msg) -> None:
            try:
                state.update(status=PlannerStatus.from_msg(msg))
            except ProtocolError as exc:
                node.get_logger().warning(f"planner status ignored: {exc}", throttle_duration_sec=1.0)

        def on_telemetry(msg) -> None:
            try:
                state.update(telemetry=_mission_telemetry(msg))
            except ProtocolError as exc:
                node.get_logger().warning(
                    f"telemetry ignored: not the simulator's: {exc}", throttle_duration_sec=1.0
                )

        node.create_subscription(String, "planner/status", on_status, qos.LATCHED)
        node.create_subscription(DiagnosticArray, "telemetry", on_telemetry, qos.STATE_SUB)
        pub = node.create_publisher(PoseStamped, "goal_pose", qos.COMMAND)
        deadline = t_wall0 + args.timeout
        outcome = "timeout"
        try:

            def spin_until(pred):
                while time.monotonic() < deadline:
                    if any(p.poll() is not None for p in kids.procs):
                        return False
                    ex.spin_once(timeout_sec=0.05)
                    if pred():
                        return True
                return False

            # the planner (and the recorder, when recording) must hear the goal, and the recorder
            # every exchange between the nodes (a look-ahead can be answered within a second)
            exchanges = ("traversability/candidates", "traversability/verdicts", "cmd_steering")
            ready = spin_until(
                lambda: (
                    pub.get_subscription_count() >= len(names) - 2
                    and state["telemetry"] is not None
                    and state["status"] is not None
                    and state["status"].state is PlannerState.IDLE
                    and (args.bag is None or all(node.count_subscribers(t) >= 2 for t in exchanges))
                )
            )
            if not ready:
                dead = [n for n, p in zip(names, kids.procs) if p.poll() is not None]
                outcome = f"node exited: {', '.join(dead)}" if dead else "nodes did not come up"
            else:
                msg = PoseStamped()
                msg.header.frame_id = "map"
                msg.pose.position.x, msg.pose.position.y = float(goal[0]), float(goal[1])
                msg.pose.orientation.w = 1.0
                pub.publish(msg)

                def finished():
                    s, tel = state["status"], state["telemetry"]
                    return (s is not None and s.state.ends_goal) or (
                        tel is not None and tel.rover.status.failed
                    )

                if spin_until(finished):
                    s = state["status"].state
                    outcome = {PlannerState.ARRIVED: "arrived", PlannerState.REFUSED: "refused"}.get(
                        s, "failed"
                    )
                    # report where the rover came to rest: telemetry after the stop, bounded
                    last = state["telemetry"]
                    settle_deadline = min(deadline, time.monotonic() + 10.0)
                    while time.monotonic() < settle_deadline:
                        ex.spin_once(timeout_sec=0.05)
                        tel = state["telemetry"]
                        if tel is not last and tel.rover.speed_mps < 0.002:
                            break
                else:
                    dead = [n for n, p in zip(names, kids.procs) if p.poll() is not None]
                    if dead:
                        outcome = f"node exited: {', '.join(dead)}"
            tel = state["telemetry"]
            if tel is not None:
                rover, w1 = tel.rover, tel.wheel_one
                x1, y1 = w1.contact_x_m, w1.contact_y_m
                summary.update(
                    {
                        "rover_status": rover.status.value,
                        "sim_time_s": rover.time_s,
                        "distance_m": rover.distance_m,
                        "work_J": rover.work_J,
                        "energy_J": rover.energy_J,
                        "max_roll_rad": rover.max_roll_rad,
                        "max_pitch_rad": rover.max_pitch_rad,
                        "wheel_one": [x1, y1],
                        "wheel_one_to_goal_m": math.hypot(x1 - goal[0], y1 - goal[1]),
                        "simulator_real_time_factor": rover.real_time_factor,
                    }
                )
            summary["planner_status"] = state["status"].text if state["status"] is not None else ""
        finally:
            ex.shutdown()
            node.destroy_node()
            ctx.try_shutdown()
    summary["outcome"] = outcome
    if args.bag is not None:
        summary["bag"] = _merge_run_bag(args.bag.resolve())
    summary["wall_time_s"] = time.monotonic() - t_wall0
    if "sim_time_s" in summary and summary["wall_time_s"] > 0:
        summary["mission_real_time_factor"] = summary["sim_time_s"] / summary["wall_time_s"]
    return (0 if outcome == "arrived" else 1), summary


#: What the summary reads from the rover's telemetry beyond the values every telemetry has.
_SUMMARY_VALUES = ("max_roll_rad", "max_pitch_rad", "real_time_factor")


def _mission_telemetry(msg):
    """The simulator's telemetry with every number the summary reads, finite; ProtocolError
    naming what is missing otherwise."""
    from ..ros.protocol import ProtocolError, Telemetry

    tel = Telemetry.from_msg(msg)
    for key in _SUMMARY_VALUES:
        v = getattr(tel.rover, key)
        if v is None or not math.isfinite(v):
            raise ProtocolError(
                f"telemetry status 'rover': '{key}' = {tel.rover.values.get(key)!r}, needs a finite number"
            )
    w1 = tel.wheel_one
    if not (math.isfinite(w1.contact_x_m) and math.isfinite(w1.contact_y_m)):
        raise ProtocolError(
            f"telemetry status 'wheel/{w1.name}': contact ({w1.contact_x_m}, {w1.contact_y_m}) not finite"
        )
    return tel


def _merge_run_bag(bag: Path) -> dict:
    """Fold the simulator's physics bag into the recorded bag (log-time order)."""
    from ..bags.merge import merge_bags

    physics = bag.with_name(bag.name + ".physics")
    parts = [p for p in (bag, physics) if (p / "metadata.yaml").is_file()]
    if not parts:
        return {"error": "no bag was written"}
    tmp = bag.with_name(bag.name + ".merging")
    rep = merge_bags(tmp, parts, basename=bag.name)  # files named after the final bag
    for p in parts:
        shutil.rmtree(p)
    tmp.rename(bag)
    return {"path": str(bag), "message_count": rep["message_count"], "topics": len(rep["messages"])}


def main(argv=None) -> int:
    try:
        args = _parse(sys.argv[1:] if argv is None else argv)
        signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
        code, summary = run_mission(args)
    except KeyboardInterrupt:
        return 130
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return code


if __name__ == "__main__":
    raise SystemExit(main())
