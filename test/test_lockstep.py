"""Lockstep end to end (ros/sync.py): the real node processes, started by ``mission``.

* The same mission gives the same run at any speed and machine load: the summaries' figures
  and the recorded bags' messages, message by message, at the fastest the barrier allows and
  paced at 200x real time with both cores busy with another process (benchmarks/lockstep.py
  covers 20x, 200x and max for three missions).
* Nothing hangs the world: a traversability node frozen mid-mission is dropped from the
  barrier after ``sync_timeout`` (the simulator says so and counts it), killed, started again
  by the mission, it rejoins, and the rover arrives; then the same for the path planner.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rocker_bogie_sim.bags import BagReader
from rocker_bogie_sim.bags.compare import compare_bags
from rocker_bogie_sim.nodes.mission import SIMULATED_FIGURES

pytestmark = pytest.mark.slow

MISSION = Path(sys.executable).parent / "mission"
SIMULATED = SIMULATED_FIGURES
SHORT = ["--terrain", "flat", "--goal", "3.2", "2.3", "--simulator-param", "start_x:=1.5"]


def mission(
    tmp_path: Path, name: str, *args: str, timeout: float = 240.0, during=None, env: dict | None = None
) -> dict:
    """Run ``mission`` (its own namespace, logs in tmp_path/name, ``env`` added to the
    environment) and return its summary; ``during(proc, logs)`` is called while it runs
    (wall-clock polling of the logs, never a decision of the rover's)."""
    logs = tmp_path / f"{name}_logs"
    cmd = [str(MISSION), *args, "--namespace", name, "--log-dir", str(logs), "--timeout", str(timeout)]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, **(env or {})}
    )
    try:
        if during is not None:
            try:
                during(proc, logs)
            except AssertionError as exc:  # with every node's log, for the reader of a CI run
                raise AssertionError(f"{exc}\n{_logs(logs)}") from None
        out, err = proc.communicate(timeout=timeout + 30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.strip(), f"no summary from {' '.join(cmd)}:\n{err[-3000:]}\n{_logs(logs)}"
    rep = json.loads(out)
    rep["_logs"] = logs
    return rep


def _logs(logs: Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()[-2500:]}" for p in sorted(logs.glob("*.log")))


class Burner:
    """A core busy with another process for the duration of a ``with`` block (the suite's
    other worker keeps the second one busy; ``make test-stress`` and benchmarks/lockstep.py
    load both)."""

    CODE = "while True:\n    pass\n"

    def __enter__(self):
        self.proc = subprocess.Popen([sys.executable, "-c", self.CODE], start_new_session=True)
        return self

    def __exit__(self, *exc):
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()
        return False


#: Topics published before the world's first round (latched) and /clock.
BEFORE_THE_FIRST_ROUND = {
    "/clock",
    "/terrain",
    "/terrain/map",
    "/terrain/mesh",
    "/robot_description",
    "/faults",
    "/tf_static",
}


def test_a_mission_is_the_same_at_any_speed_and_load(tmp_path):
    fast = mission(tmp_path, "fast", *SHORT, "--real-time-factor", "max", "--bag", str(tmp_path / "fast"))
    with Burner():  # paced (at most 200x real time) and the machine busy
        paced = mission(
            tmp_path, "paced", *SHORT, "--real-time-factor", "200", "--bag", str(tmp_path / "paced")
        )
    # with no recorder, the state only the planner and the mission read goes out once a round
    # (docs/lockstep.md, Costs); what they see is the same, and so is the mission
    unrecorded = mission(tmp_path, "unrecorded", *SHORT, "--real-time-factor", "max")
    assert fast["outcome"] == "arrived", _logs(fast["_logs"])
    assert {k: fast.get(k) for k in SIMULATED} == {k: paced.get(k) for k in SIMULATED}
    assert {k: fast.get(k) for k in SIMULATED} == {k: unrecorded.get(k) for k in SIMULATED}
    # and the state did go out once a round without the recorder, at 20 Hz with it
    assert unrecorded["ground_truth_messages_per_s"] < 10.0 < fast["ground_truth_messages_per_s"]
    assert (
        fast["final_pose"]["x"] == paced["final_pose"]["x"] == unrecorded["final_pose"]["x"]
    )  # to the last bit
    assert paced["real_time_factor"] == 200.0 and fast["real_time_factor"] == "max"
    rep = compare_bags(tmp_path / "fast", tmp_path / "paced", namespace_a="fast", namespace_b="paced")
    differ = {t: v for t, v in rep["topics"].items() if v["first_difference"] is not None}
    assert rep["identical"], (differ, rep["only_in_a"], rep["only_in_b"])
    for topic in ("/odom", "/joint_states", "/cmd_aim", "/telemetry", "/physics", "/traversability/verdicts"):
        assert rep["topics"][topic]["count_a"] > 0, topic
    assert rep["topics"]["/odom"]["count_a"] > 500
    counts = BagReader(tmp_path / "fast").verify()  # every chunk's CRC, the v9 metadata
    assert counts["/physics"] > 100 and counts["/fast/odom"] == rep["topics"]["/odom"]["count_a"]
    # each message was logged at the simulated time of its round (/clock, untracked, on arrival;
    # and the latched topics sent once before the first round, terrain, URDF, faults and the
    # static transforms, which reach the recorder whenever discovery matches it: their log time
    # is the wall clock's business, their payloads are compared above)
    timed = compare_bags(
        tmp_path / "fast",
        tmp_path / "paced",
        [t for t in rep["topics"] if t not in BEFORE_THE_FIRST_ROUND],
        namespace_a="fast",
        namespace_b="paced",
        log_times=True,
    )
    assert timed["identical"], {t: v for t, v in timed["topics"].items() if v["first_difference"] is not None}


def test_waves_through_the_nodes_take_the_rays_that_judging_every_candidate_takes(tmp_path):
    """``lookahead_wave`` through the nodes: the planner sends each candidate's rank and the
    wave (traversability/request), the traversability node judges in that order and answers
    ``not_evaluated`` for the candidates after the first safe group, and the mission is the
    one that judging every candidate gives (on flat rock every candidate is safe, so nothing
    is remembered that could part the two)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    every = mission(tmp_path, "every", *SHORT, "--real-time-factor", "max")
    waves = mission(
        tmp_path,
        "waves",
        *SHORT,
        "--real-time-factor",
        "max",
        "--planner-param",
        "lookahead_wave:=2",
        "--bag",
        str(tmp_path / "waves"),
    )
    assert every["outcome"] == "arrived", _logs(every["_logs"])
    assert {k: every.get(k) for k in SIMULATED} == {k: waves.get(k) for k in SIMULATED}
    reader = BagReader(tmp_path / "waves")
    requests = [
        deserialize_message(m.data, DiagnosticArray)
        for m in reader.messages(["/waves/traversability/request"])
    ]
    answers = [
        deserialize_message(m.data, DiagnosticArray)
        for m in reader.messages(["/waves/traversability/verdicts"])
    ]
    assert requests and answers
    for req in requests:
        assert {kv.key: kv.value for kv in req.status[0].values}["wave"] == "2"
        ranks = sorted(int({kv.key: kv.value for kv in st.values}["rank"]) for st in req.status[1:])
        assert ranks == list(range(len(req.status) - 1))
    for ans in answers:
        reasons = [st.message for st in ans.status]
        judged = [r for r in reasons if r != "not_evaluated"]
        assert 1 <= len(judged) <= 2 and "ok" in judged and len(reasons) > 10, reasons


#: A short mission on what the rover sees: up hidden_drop's ramp to the plateau, a quarter of
#: the default camera's pixels.
SENSED = [
    "--terrain",
    "hidden_drop",
    "--goal",
    "3.2",
    "3.0",
    "--terrain-source",
    "sensed",
    "--simulator-param",
    "camera_width:=160",
    "--simulator-param",
    "camera_height:=120",
]


def test_a_mission_on_the_sensed_map_is_the_same_at_any_speed_and_its_map_is_recorded(tmp_path):
    """The elevation map is fused from camera/points in the planner: under lockstep the same
    frames reach it in the same rounds at any speed, so the map, the plans on it and the
    recorded elevation_map messages are the same message by message."""
    fast = mission(tmp_path, "sfast", *SENSED, "--real-time-factor", "max", "--bag", str(tmp_path / "sfast"))
    paced = mission(
        tmp_path, "spaced", *SENSED, "--real-time-factor", "50", "--bag", str(tmp_path / "spaced")
    )
    assert fast["outcome"] == "arrived", _logs(fast["_logs"])
    assert fast["terrain_source"] == "sensed" and "perception" in fast
    assert {k: fast.get(k) for k in (*SIMULATED, "perception")} == {
        k: paced.get(k) for k in (*SIMULATED, "perception")
    }
    rep = compare_bags(tmp_path / "sfast", tmp_path / "spaced", namespace_a="sfast", namespace_b="spaced")
    differ = {t: v for t, v in rep["topics"].items() if v["first_difference"] is not None}
    assert rep["identical"], (differ, rep["only_in_a"], rep["only_in_b"])
    for topic in ("/elevation_map", "/elevation_map/known", "/camera/pose", "/traversability/request"):
        assert rep["topics"][topic]["count_a"] > 0, topic


def _wait_for(path: Path, text: str, timeout: float, count: int = 1) -> None:
    """Until ``path`` says ``text`` (``count`` times)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_text(errors="replace").count(text) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(
        f"{path.name} never said {text!r}:\n{path.read_text()[-3000:] if path.exists() else ''}"
    )


def _signal(name: str, node: str, sig: int) -> None:
    out = subprocess.run(
        ["pgrep", "-f", f"bin/{node} --ros-args -r __ns:=/{name}"], capture_output=True, text=True
    )
    pids = [int(p) for p in out.stdout.split()]
    assert pids, f"no {node} process in /{name}"
    for pid in pids:
        os.kill(pid, sig)


def test_nodes_killed_mid_mission_are_dropped_restarted_and_the_rover_arrives(tmp_path):
    def freeze_then_kill(logs, node, after, count):
        # frozen (alive, silent): dropped once it is due and sync_timeout has passed; then killed,
        # started again by mission, and back in the barrier
        _wait_for(logs / "traversability.log", after, 120, count)
        _signal("k", node, signal.SIGSTOP)
        _wait_for(logs / "simulator.log", f"/k/{node} dropped from the barrier", 60)
        _signal("k", node, signal.SIGKILL)
        _wait_for(logs / "simulator.log", f"/k/{node} rejoined", 120)

    def both(proc, logs):
        freeze_then_kill(logs, "traversability", "look-ahead 1:", 1)
        # the planner once the new look-ahead node has answered its first request: mid-mission
        # (how many more look-aheads the mission needs depends on what they judge)
        freeze_then_kill(logs, "path_planner", "look-ahead 1:", 2)

    rep = mission(
        tmp_path,
        "k",
        "--terrain",
        "hill_ahead",
        "--real-time-factor",
        "max",
        "--simulator-param",
        "sync_timeout:=2.0",
        during=both,
        # UDP, not Fast DDS's shared memory: a reader frozen by SIGSTOP holds the samples it was
        # sent in its publishers' shared segment (never released once it is killed); in one CI
        # run of 15 the restarted planner then never got the simulator's 260 kB latched terrain.
        # That is the likely cause, not a proven one; freezing a node is this test's own doing.
        env={"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},
    )
    sim_log = (rep["_logs"] / "simulator.log").read_text()
    assert rep["outcome"] == "arrived", (rep, _logs(rep["_logs"]))
    assert rep["restarts"] == {"traversability": 1, "path_planner": 1}
    assert rep["goal_resent"] == 1  # the new planner was given the goal again
    # the two frozen nodes were dropped once each and rejoined once each, restarted; a live
    # participant slower than sync_timeout (2 wall s here) on a loaded machine is dropped too
    # and comes back at once: every drop is logged and counted
    came_back = sim_log.count(" came back at t = ")
    assert rep["sync_drops"] == 2 + came_back == sim_log.count(" dropped from the barrier: ")
    for node in ("traversability", "path_planner"):
        assert sim_log.count(f"/k/{node} rejoined (restarted)") == 1, node
    assert "/k/traversability dropped from the barrier" in sim_log and "/k/path_planner dropped" in sim_log
    assert rep["wheel_one_to_goal_m"] < 0.1
