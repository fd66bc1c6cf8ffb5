"""mission: run the three nodes as separate processes (as ``ros2 run`` would start them), send
one goal, wait for the outcome and print a JSON summary. The README's run command.

    mission [--terrain hill_ahead] [--vehicle rocky3] [--goal X Y] [--real-time-factor 20|max]
            [--no-sync] [--timeout 900] [--planner-param NAME:=VALUE ...] [--traversability-param ...]
            [--live [[HOST:]PORT]]

In lockstep (the default; ros/sync.py) the simulator waits for the planner, the traversability
node and this client at every round, so the same mission gives the same summary (simulated
time, energy, distance, final pose) at any real-time factor and on any machine load;
``--real-time-factor max`` runs as fast as the barrier allows. ``--no-sync`` paces by the wall
clock alone, as for real-time use. ``--live`` also starts the live view (nodes/live_view.py):
the mission in the Foxglove app at ws://127.0.0.1:8765, at real time unless
``--real-time-factor`` says otherwise.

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

from ..lifetime import die_with_parent, skip_exit_collection
from ..ros import topics as T  # names only: no rclpy

__all__ = ["main", "Children", "node_command", "SIMULATED_FIGURES"]

#: The summary's figures that depend on simulated time alone: the same mission gives the same
#: values at any real-time factor and load (the lockstep test and benchmarks/lockstep.py).
SIMULATED_FIGURES = (
    "outcome",
    "planner_status",
    "rover_status",
    "sim_time_s",
    "outcome_time_s",
    "distance_m",
    "work_J",
    "energy_J",
    "max_roll_rad",
    "max_pitch_rad",
    "wheel_one",
    "final_pose",
)

NODES = ("simulator", "path_planner", "traversability")
RECORDER = "bag_recorder"
LIVE_VIEW = "live_view"
#: The live view's address when ``--live`` gives none.
LIVE_DEFAULT = ("127.0.0.1", 8765)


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
    """Child processes that are always stopped: SIGINT, then SIGKILL after ``grace`` s; and
    killed with this process when it is killed outright (``lifetime.die_with_parent``)."""

    def __init__(self, grace: float = 5.0):
        self.procs: list[subprocess.Popen] = []
        self.grace = grace
        self._how: dict[int, tuple] = {}  # pid -> (cmd, log, env): how to start it again

    def start(self, cmd: list[str], log: Path | None = None, env=None) -> subprocess.Popen:
        out = open(log, "ab") if log else subprocess.DEVNULL
        p = subprocess.Popen(
            die_with_parent(cmd), stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
        self.procs.append(p)
        self._how[p.pid] = (cmd, log, env)
        return p

    def restart(self, p: subprocess.Popen) -> subprocess.Popen:
        """Start an ended child again in its place (same command, log appended)."""
        cmd, log, env = self._how.pop(p.pid)
        k = self.procs.index(p)
        self.procs.pop(k)
        q = self.start(cmd, log, env)
        self.procs.insert(k, self.procs.pop())
        return q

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


def real_time_factor(text: str) -> float:
    """``--real-time-factor``: a number in [0.01, 1000], or ``max`` (0: as fast as the barrier
    allows)."""
    if str(text).strip().lower() == "max":
        return 0.0
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give a number in [0.01, 1000] or 'max'") from None
    if not (math.isfinite(v) and 0.01 <= v <= 1000):
        raise argparse.ArgumentTypeError(f"{text!r}: allowed [0.01, 1000] or 'max'")
    return v


def _parse(argv):
    ap = argparse.ArgumentParser(prog="mission", description=__doc__.split("\n\n")[0])
    ap.add_argument("--terrain", default="hill_ahead")
    ap.add_argument("--vehicle", default="rocky3")
    ap.add_argument(
        "--goal", nargs=2, type=float, metavar=("X", "Y"), help="wheel one's goal, m (default: the terrain's)"
    )
    ap.add_argument(
        "--real-time-factor",
        type=real_time_factor,
        default=None,
        metavar="R",
        help="simulated seconds per wall second, or 'max': as fast as the barrier allows (default 20; "
        "1 with --live)",
    )
    ap.add_argument(
        "--live",
        type=live_address,
        nargs="?",
        const=LIVE_DEFAULT,
        default=None,
        metavar="[HOST:]PORT",
        help="serve the mission live to the Foxglove app (live_view node; default 127.0.0.1:8765, "
        "this machine only)",
    )
    ap.add_argument(
        "--no-sync",
        dest="sync",
        action="store_false",
        help="pace the nodes by the wall clock alone instead of lockstep (the result then depends "
        "on how fast and how loaded the machine is)",
    )
    ap.add_argument("--timeout", type=float, default=900.0, help="wall seconds before giving up")
    ap.add_argument(
        "--restarts",
        type=int,
        default=3,
        help="start a node that ended this many times again, as a launch file's respawn (default 3; "
        "in lockstep it is dropped from the barrier meanwhile and rejoins)",
    )
    ap.add_argument(
        "--rest-time",
        type=float,
        default=10.0,
        help="simulated seconds to wait, after the outcome, for the rover to come to rest (default 10)",
    )
    ap.add_argument(
        "--terrain-source",
        choices=("truth", "sensed"),
        default="truth",
        help="what the planner and the look-ahead plan on: the simulator's terrain (truth) or an "
        "elevation map fused from the mast camera (sensed; the camera's horizon is then "
        f"{SENSED_CAMERA_HORIZON:g} m unless --simulator-param camera_horizon:=... says otherwise)",
    )
    ap.add_argument(
        "--unknown-cells",
        choices=("avoid", "extrapolate"),
        default="avoid",
        help="on a sensed map, terrain the camera has not seen: avoid it, or judge it on the nearest "
        "seen height carried on (default avoid)",
    )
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
    args = ap.parse_args(argv)
    if args.real_time_factor is None:
        args.real_time_factor = 1.0 if args.live else 20.0
    return args


def live_address(text: str) -> tuple[str, int]:
    """``--live`` [HOST:]PORT as (host, port); port in [1, 65535]."""
    host, _, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give [HOST:]PORT, port in [1, 65535]") from None
    if not 1 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: port allowed [1, 65535]")
    return host or LIVE_DEFAULT[0], number


def _require_free_port(host: str, port: int) -> None:
    """OSError naming ``--live`` when ``host:port`` cannot be listened on (in use, no such
    address): said before any node starts, not after the live view has failed."""
    import socket

    try:
        with socket.create_server((host, port)):
            pass
    except OSError as exc:
        why = os.strerror(exc.errno) if exc.errno else str(exc)
        raise OSError(f"--live {host}:{port}: cannot listen there ({why})") from None


#: The camera's horizon (m) of a sensed mission: beyond the planner's 2 m horizon by the rover's
#: length, so that a candidate's whole footprint can have been seen when it is judged.
SENSED_CAMERA_HORIZON = 3.0

#: The rover is at rest below this forward speed, m/s.
REST_SPEED = 0.002


class MissionWatch:
    """What the mission client decides, on simulated time (no ROS): send the goal (again
    when the planner restarted and lost it), see the outcome (the planner's final status or a
    run that ended: tipped, stalled...), then wait up to ``rest_time`` simulated seconds for
    the rover to come to rest, and be done."""

    def __init__(self, rest_time: float = 10.0):
        self.rest_time = float(rest_time)
        self.status = None  # the last PlannerStatus
        self.telemetry = None  # the last Telemetry
        self.odom = None  # the last nav_msgs/Odometry
        self.goal_sent = False
        self.goal_taken = False  # the planner said it plans for it
        self.outcome_time: float | None = None
        self.resends = 0
        self.done = False
        self.promises = None  # the last planner/promises (diagnostic_msgs/DiagnosticArray)

    def on_status(self, status) -> None:
        from ..ros.protocol import PlannerState

        self.status = status
        if status.state in (
            PlannerState.PLANNING,
            PlannerState.FOLLOWING,
            PlannerState.HOMING,
            PlannerState.RECOVERING,
        ):
            self.goal_taken = True
        elif status.state is PlannerState.IDLE and self.goal_taken and self.outcome_time is None:
            self.goal_sent = self.goal_taken = False  # the planner restarted: it needs the goal again
            self.resends += 1

    def ended(self) -> bool:
        """The planner is done with the goal, or the rover cannot drive on (tipped, off the map;
        a stall is the planner's to recover from)."""
        from ..ros.protocol import RoverStatus

        s, tel = self.status, self.telemetry
        rover_done = (
            tel is not None and tel.rover.status.failed and tel.rover.status is not RoverStatus.STALLED
        )
        return (s is not None and s.state.ends_goal) or rover_done

    def step(self, now: float) -> str | None:
        """What to do at simulated time ``now`` (s): 'send_goal' or None."""
        if self.done:
            return None
        if not self.goal_sent:
            self.goal_sent = True
            return "send_goal"
        if self.outcome_time is None and self.ended():
            self.outcome_time = now
        if self.outcome_time is not None:
            at_rest = self.odom is not None and abs(self.odom.twist.twist.linear.x) < REST_SPEED
            if at_rest or now >= self.outcome_time + self.rest_time:
                self.done = True
        return None

    def outcome(self) -> str:
        from ..ros.protocol import PlannerState

        if self.status is not None and self.status.state.ends_goal:
            return {PlannerState.ARRIVED: "arrived", PlannerState.REFUSED: "refused"}.get(
                self.status.state, "failed"
            )
        return "failed" if self.ended() else "timeout"


def run_mission(args) -> tuple[int, dict]:
    """Starts the nodes, sends the goal, watches the mission to its end; (exit code, summary)."""
    from ..model.terrain import load_terrain

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not (math.isfinite(args.rest_time) and 0.0 <= args.rest_time <= 3600.0):
        raise ValueError(f"--rest-time = {args.rest_time}: allowed [0, 3600] s")
    if not 0 <= args.restarts <= 100:
        raise ValueError(f"--restarts = {args.restarts}: allowed [0, 100]")
    terrain = load_terrain(args.terrain)
    goal = args.goal or [terrain.scenario.get("goal", {}).get("x"), terrain.scenario.get("goal", {}).get("y")]
    if goal[0] is None or goal[1] is None:
        raise ValueError(f"terrain '{args.terrain}' names no goal: give --goal X Y")
    terrain.require_on_map(goal[0], goal[1], "goal")
    names = list(NODES) + ([RECORDER] if args.bag is not None else [])
    names += [LIVE_VIEW] if args.live else []
    cmds = _node_arguments(args, names)
    summary: dict = {
        "terrain": args.terrain,
        "vehicle": args.vehicle,
        "goal": [float(goal[0]), float(goal[1])],
        "terrain_source": args.terrain_source,
        "sync": bool(args.sync),
        "real_time_factor": "max" if args.real_time_factor == 0 else args.real_time_factor,
    }
    if args.live:
        _require_free_port(*args.live)
        from ..ros.live import live_url

        summary["live"] = live_url(*args.live)
        print(
            f"live view at {summary['live']}: in the Foxglove app, Open connection -> Foxglove WebSocket "
            "(layout: config/foxglove/rocker_bogie.json)",
            file=sys.stderr,
            flush=True,
        )
    from ..ros.discovery import use_quick_discovery

    use_quick_discovery()  # before the first participant: the nodes find the mission's at once
    t_wall0 = time.monotonic()
    with Children() as kids:
        for name in names:
            log = args.log_dir / f"{name}.log" if args.log_dir else None
            if args.log_dir:
                args.log_dir.mkdir(parents=True, exist_ok=True)
            kids.start(node_command(name) + cmds[name], log)
        client = _MissionClient(args, goal, names, kids, summary, t_wall0)
        try:
            outcome = client.run()
        finally:
            client.close()
    summary["outcome"] = outcome
    if args.bag is not None:
        summary["bag"] = _merge_run_bag(args.bag.resolve())
    summary["wall_time_s"] = time.monotonic() - t_wall0
    if summary.get("sim_time_s") and summary["wall_time_s"] > 0:
        summary["mission_real_time_factor"] = summary["sim_time_s"] / summary["wall_time_s"]
    return (0 if outcome == "arrived" else 1), summary


class _MissionClient:
    """The ``mission`` node: listens to the planner's status, telemetry and promises, sends the
    goal, takes part in lockstep (or follows the telemetry's clock off it), restarts nodes that
    end, and says how the mission ended."""

    def __init__(self, args, goal, names: list[str], kids: Children, summary: dict, t_wall0: float):
        import rclpy

        from ..ros.params import harden_parameter_services
        from ..ros.runner import GuardedExecutor, LeanNode, answer_always
        from ..ros.sync import Participant

        self.args, self.goal, self.names, self.kids = args, goal, names, kids
        self.summary, self.t_wall0 = summary, t_wall0
        self.watch = MissionWatch(args.rest_time)
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, args=[])
        node = LeanNode("mission", context=self.ctx, namespace=args.namespace.strip("/") or None)
        harden_parameter_services(node)  # a malformed request to ~/set_parameters is answered, not raised
        answer_always(node)
        self.node = node
        self.ex = GuardedExecutor(context=self.ctx)
        self.ex.add_node(node)
        self.rtf = None
        self.truth_rate = None  # ground-truth messages per simulated s, from /diagnostics
        self.odom_sub = None
        self.restarts: dict[str, int] = {}
        self._subscribe()
        self.sync = (
            Participant(
                node,
                self.on_tick,
                wake=(T.PLANNER_STATUS,),
                join_when=self.ready,
                latest=(T.TELEMETRY, T.TRUTH),  # the newest is all the watch reads
            )
            if args.sync
            else None
        )
        self.deadline = t_wall0 + args.timeout

    def _subscribe(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import String

        from ..ros import qos
        from ..ros.protocol import PlannerStatus, ProtocolError

        node, watch = self.node, self.watch

        def on_status(msg) -> None:
            try:
                watch.on_status(PlannerStatus.from_msg(msg))
            except ProtocolError as exc:
                node.get_logger().warning(f"planner status ignored: {exc}", throttle_duration_sec=1.0)

        def on_telemetry(msg) -> None:
            try:
                watch.telemetry = _mission_telemetry(msg)
            except ProtocolError as exc:
                node.get_logger().warning(
                    f"telemetry ignored: not the simulator's: {exc}", throttle_duration_sec=1.0
                )

        def on_diagnostics(msg) -> None:  # the simulator's real-time factor (wall clock): reported only
            for st in msg.status:
                if st.name.endswith(": simulator"):
                    values = {kv.key: kv.value for kv in st.values}
                    self.rtf = values.get("real_time_factor")
                    try:
                        t, n = float(values.get("time_s", 0.0)), int(values.get("ground_truth_messages", -1))
                    except ValueError:
                        continue
                    if n >= 0 and t > 0.0:
                        self.truth_rate = n / t

        node.create_subscription(String, T.PLANNER_STATUS, on_status, qos.LATCHED)
        node.create_subscription(
            DiagnosticArray, T.PROMISES, lambda m: setattr(watch, "promises", m), qos.LATCHED
        )
        node.create_subscription(DiagnosticArray, T.TELEMETRY, on_telemetry, qos.STATE_LATEST)
        node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, on_diagnostics, qos.STATE_SUB)
        if not self.args.sync:
            self.read_odom()
        self.pub = node.create_publisher(PoseStamped, T.GOAL_POSE, qos.COMMAND)

    def read_odom(self) -> None:
        """The rover's pose is read only once it matters (in lockstep every reader of odom costs
        the simulator and the reader at every publication)."""
        from nav_msgs.msg import Odometry

        from ..ros import qos

        if self.odom_sub is None:
            self.odom_sub = self.node.create_subscription(
                Odometry, T.TRUTH, lambda msg: setattr(self.watch, "odom", msg), qos.STATE_LATEST
            )

    def send_goal(self, t: float) -> None:
        from geometry_msgs.msg import PoseStamped

        msg = PoseStamped()
        msg.header.frame_id = "map"
        msg.header.stamp = _stamp(t)
        msg.pose.position.x, msg.pose.position.y = float(self.goal[0]), float(self.goal[1])
        msg.pose.orientation.w = 1.0
        self.pub.publish(msg)
        self.summary.setdefault("run_wall0", time.monotonic())

    def on_tick(self, t_ns: int):
        from ..ros.barrier import ns_of
        from ..ros.sync import BUSY

        watch = self.watch
        t = t_ns * 1e-9
        if watch.step(t) == "send_goal":
            self.send_goal(t)
        if watch.outcome_time is not None:
            self.read_odom()
        if watch.done:  # hold the world here while the nodes are stopped: the run ends the same
            return BUSY
        # after the outcome: look for rest every 0.1 s; before it, once a simulated second
        # for a run that ended (tipped, stalled) with no word from the planner
        return t_ns + ns_of(0.1 if watch.outcome_time is not None else 1.0)

    def ready(self) -> bool:
        """The planner listens (its latched status says it is idle), the simulator is up and,
        when recording, the recorder hears every exchange. In lockstep the state comes in the
        first round; off it, the first telemetry is waited for too."""
        from ..ros.protocol import PlannerState

        node, s, args = self.node, self.watch.status, self.args
        # the recorder must hear every exchange between the nodes (a look-ahead can be
        # answered within a second)
        exchanges = (T.REQUEST, T.VERDICTS, T.CMD_AIM, T.CMD_STEERING)
        return (
            self.pub.get_subscription_count() >= 1 + (RECORDER in self.names)  # the planner's, the recorder's
            and node.count_publishers(T.TELEMETRY) > 0
            and (args.sync or self.watch.telemetry is not None)
            and s is not None
            and s.state is PlannerState.IDLE
            and (
                args.bag is None
                or all(node.count_publishers(t) == 0 or node.count_subscribers(t) >= 2 for t in exchanges)
            )
        )

    def spin_until(self, pred) -> bool:
        while time.monotonic() < self.deadline:
            if not self.respawn():
                return False
            self.ex.spin_once(timeout_sec=0.05 if self.sync is None else 0.01)
            if pred():
                return True
        return False

    def respawn(self) -> bool:
        """Start ended nodes again (at most ``--restarts`` times each); False when one ended
        once too often."""
        restarts, limit = self.restarts, self.args.restarts
        for name, p in zip(self.names, list(self.kids.procs)):
            if p.poll() is None:
                continue
            if restarts.get(name, 0) >= limit:
                return False
            restarts[name] = restarts.get(name, 0) + 1
            self.node.get_logger().warning(
                f"{name} ended (status {p.returncode}): starting it again ({restarts[name]} of {limit})"
            )
            self.kids.restart(p)
        return True

    def paced(self) -> bool:
        """Off lockstep: the watch runs on the telemetry's time."""
        tel = self.watch.telemetry
        if self.watch.step(tel.rover.time_s) == "send_goal":
            self.send_goal(tel.rover.time_s)
        return self.watch.done

    def run(self) -> str:
        """Runs the mission to its end or the deadline; how it ended (the summary filled in)."""
        watch, summary = self.watch, self.summary
        outcome = "timeout"
        if self.sync is not None:
            finished = self.spin_until(lambda: watch.done)
        elif self.spin_until(self.ready):
            summary["startup_wall_s"] = time.monotonic() - self.t_wall0
            finished = self.spin_until(self.paced)
        else:
            finished = False
        if finished or watch.outcome_time is not None:
            outcome = watch.outcome()
        else:
            dead = [n for n, p in zip(self.names, self.kids.procs) if p.poll() is not None]
            if dead:
                outcome = f"node exited: {', '.join(dead)}"
            elif watch.status is None or not watch.goal_sent:
                outcome = "nodes did not come up"
        summary.update(_summary_values(watch, self.goal))
        if self.restarts:
            summary["restarts"] = dict(self.restarts)
        if self.sync is not None:
            summary["sync_rounds"] = self.sync.rounds
        if "run_wall0" in summary:
            t0 = summary.pop("run_wall0")
            summary["startup_wall_s"] = t0 - self.t_wall0
            summary["run_wall_s"] = time.monotonic() - t0
        if self.rtf is not None:
            summary["simulator_real_time_factor"] = float(self.rtf)
        if self.truth_rate is not None:  # lockstep with no recorder: about once a round
            summary["ground_truth_messages_per_s"] = round(self.truth_rate, 3)
        return outcome

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def _stamp(t: float):
    from builtin_interfaces.msg import Time

    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _node_arguments(args, names: list[str]) -> dict[str, list[str]]:
    """Each node's command-line arguments (``--ros-args`` ...) for the mission's settings."""
    ns = ["-r", f"__ns:=/{args.namespace.strip('/')}"] if args.namespace.strip("/") else []
    common = ["-p", f"vehicle:={args.vehicle}"]
    params = lambda items: sum((["-p", s] for s in items), [])  # noqa: E731
    sim = [
        "-p",
        f"terrain:={args.terrain}",
        "-p",
        f"real_time_factor:={float(args.real_time_factor)}",
    ]
    if args.sync:
        waited = ["path_planner", "traversability", "mission"] + (
            ["bag_recorder"] if RECORDER in names else []
        )
        sim += ["-p", "sync:=true", "-p", f"sync_participants:=[{','.join(waited)}]"]
    planner = []
    if args.terrain_source == "sensed":
        if not any(s.split(":=")[0].strip() == "camera_horizon" for s in args.simulator_param):
            sim += ["-p", f"camera_horizon:={SENSED_CAMERA_HORIZON}"]
        planner = ["-p", "terrain_source:=sensed", "-p", f"unknown_cells:={args.unknown_cells}"]
    cmds = {
        "simulator": ["--ros-args", *ns, *common, *sim, *params(args.simulator_param)],
        "path_planner": [
            "--ros-args",
            *ns,
            *common,
            "-p",
            "use_sim_time:=true",
            *planner,
            *params(args.planner_param),
        ],
        "traversability": [
            "--ros-args",
            *ns,
            *common,
            "-p",
            "use_sim_time:=true",
            *params(args.traversability_param),
        ],
    }
    if args.bag is not None:
        bag = args.bag.resolve()
        for p in (bag, bag.with_name(bag.name + ".physics")):
            if p.exists():
                raise ValueError(f"--bag {p}: already exists; choose a new directory")
        cmds["simulator"] += ["-p", f"physics_bag:={bag.with_name(bag.name + '.physics')}"]
        cmds[RECORDER] = ["--ros-args", *ns, "-p", "use_sim_time:=true", "-p", f"output:={bag}"]
    if args.live:
        host, port = args.live
        cmds[LIVE_VIEW] = ["--ros-args", *ns, "-p", f"host:={host}", "-p", f"port:={port}"]
    return cmds


def _summary_values(watch: MissionWatch, goal) -> dict:
    """The summary's figures from the last telemetry and odometry (simulated time alone:
    the same mission gives the same figures)."""
    out: dict = {}
    tel = watch.telemetry
    if tel is not None:
        rover, w1 = tel.rover, tel.wheel_one
        x1, y1 = w1.contact_x_m, w1.contact_y_m
        out.update(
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
            }
        )
        if "sync_drops" in rover.values:  # lockstep: participants dropped from the barrier
            out["sync_drops"] = int(rover.values["sync_drops"])
        if "window" in rover.values:  # the terrain's main feature: the run over it
            out["feature_window"] = _window_figures(rover.values)
    if watch.outcome_time is not None:
        out["outcome_time_s"] = watch.outcome_time
    if watch.odom is not None:
        p = watch.odom.pose.pose
        out["final_pose"] = {
            "time_s": watch.odom.header.stamp.sec + 1e-9 * watch.odom.header.stamp.nanosec,
            "x": p.position.x,
            "y": p.position.y,
            "z": p.position.z,
            "qx": p.orientation.x,
            "qy": p.orientation.y,
            "qz": p.orientation.z,
            "qw": p.orientation.w,
        }
    if watch.promises is not None:
        out.update(_promise_figures(watch.promises))
    if watch.resends:
        out["goal_resent"] = watch.resends
    out["planner_status"] = watch.status.text if watch.status is not None else ""
    return out


def _window_figures(values) -> dict:
    """The feature window's figures from telemetry's ``window*`` values (``conversions.window_values``):
    where the rover is (before, on or after the feature) and over it so far time, work, energy,
    efficiency and average power (None where not defined)."""
    out: dict = {"window": values["window"]}
    for key in ("time_s", "work_J", "energy_J", "efficiency", "average_power_W"):
        v = _number(values.get(f"window_{key}", "nan"))
        out[key] = None if v is None or (isinstance(v, float) and math.isnan(v)) else v
    return out


def _promise_figures(msg) -> dict:
    """Promises kept and broken (planner/promises), with where and why each broke."""
    kept = broken = 0
    where = []
    for st in msg.status:
        if not st.name.startswith("promise/"):
            continue
        outcome = st.message.split(":")[0]
        if outcome == "kept":
            kept += 1
        elif outcome == "broken":
            broken += 1
            v = {kv.key: kv.value for kv in st.values}
            at = [float(v["end_x_m"]), float(v["end_y_m"])] if "end_x_m" in v else None
            why = st.message.split(": ", 1)[1] if ": " in st.message else ""
            where.append({"promise": st.name, "at": at, "why": why})
    out = {"promises_kept": kept, "promises_broken": broken, "broken_promises": where}
    for st in msg.status:
        if st.name == "perception":  # a sensed map's counts (model.autonomy.perception_counts)
            out["perception"] = {kv.key: _number(kv.value) for kv in st.values}
    return out


def _number(text: str):
    try:
        v = float(text)
    except ValueError:
        return text
    return int(v) if v.is_integer() and "." not in text and "e" not in text else v


#: What the summary reads from the rover's telemetry beyond the values every telemetry has.
_SUMMARY_VALUES = ("max_roll_rad", "max_pitch_rad")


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
    skip_exit_collection()  # the summary is out and the bag merged: exit without the last collection
    return code


if __name__ == "__main__":
    raise SystemExit(main())
