"""One source of the autonomy (issue 34): the default mission through the three node processes
in lockstep (``mission``) and the same mission in process without ROS
(``model.mission.run_mission``) make the same decisions and end in the same rover state.

Compared to the last bit: the look-ahead requests (start pose, targets, headings, speed goal
and the rover's whole model state each starts from), the outcome and its simulated time, and
at every control step the rover (pose, joints, steering, contacts, speeds, distance, work and
energy) against the simulator node's physics record of the same moment. Both skip the control
steps that cannot change a decision (``decisions.quiet_steps``) alike. The plain mission, without
a bag, gives the recorded one's summary (test_lockstep), so it is this mission too."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rocker_bogie_sim.bags import BagReader
from rocker_bogie_sim.bags.physics import PHYSICS_TOPIC, physics_step_from_cdr
from rocker_bogie_sim.model.kinematics import Q_BOGIE_L, Q_BOGIE_R, Q_ROCKER, Q_STEER, Q_X, Q_Y, Q_Z
from rocker_bogie_sim.model.mission import run_mission
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.simulator import state_bytes
from rocker_bogie_sim.model.terrain import load_terrain

pytestmark = pytest.mark.slow

MISSION = Path(sys.executable).parent / "mission"


def _node_mission(tmp_path: Path) -> tuple[dict, Path]:
    bag = tmp_path / "bag"
    cmd = [str(MISSION), "--terrain", "hill_ahead", "--real-time-factor", "max", "--namespace", "one"]
    cmd += ["--bag", str(bag), "--log-dir", str(tmp_path / "logs"), "--timeout", "240"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert p.stdout.strip(), p.stderr[-3000:]
    return json.loads(p.stdout), bag


def _in_process(on_step=None) -> dict:
    """run_mission on hill_ahead from the scenario's start to its goal (as ``mission`` drives
    it), ``on_step`` called at every control step it runs; its summary."""
    terrain = load_terrain("hill_ahead")
    start, goal = terrain.scenario["start"], terrain.scenario["goal"]
    return run_mission(
        load_vehicle("rocky3"),
        terrain,
        (start["x"], start["y"], start.get("yaw", 0.0)),
        (goal["x"], goal["y"]),
        on_step=on_step,
    )


def _recorded(bag: Path):
    """The bag's look-ahead requests (``ros.protocol.LookaheadRequest``) in log order, and its
    physics record (every model step) by the step's end time, ns."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from rocker_bogie_sim.ros.protocol import LookaheadRequest

    reader = BagReader(bag)
    requests = [
        LookaheadRequest.from_msg(deserialize_message(m.data, DiagnosticArray))
        for m in reader.messages(["/one/traversability/request"])
    ]
    steps = {}
    for m in reader.messages([PHYSICS_TOPIC]):
        step = physics_step_from_cdr(m.data)
        steps[step.stamp.sec * 1_000_000_000 + step.stamp.nanosec] = step
    return requests, steps


def _physics_of(state) -> list[float]:
    """What a PhysicsStep says of the rover, from its model state (``step.record_into``)."""
    q, c = state["q"], state["contact"]
    joints = [q[Q_X], q[Q_Y], q[Q_Z], q[Q_ROCKER], q[Q_BOGIE_L], q[Q_BOGIE_R]]
    motion = [state[k] for k in ("speed", "lat_vel", "vert_vel", "yaw_rate", "distance", "work_drive")]
    energy = [state["work_drive"] + state["work_brake"]]
    wheels = [q[Q_STEER : Q_STEER + 6], c["magnitude"], c["angle"], state["wheel_rate"], state["wheel_angle"]]
    return (
        [float(v) for v in joints + motion + energy]
        + [float(v) for a in wheels for v in a]
        + [float(v) for v in c["point"].ravel()]
    )


def _physics_msg(step) -> list[float]:
    p = step.pose.position
    joints = [p.x, p.y, p.z, step.rocker_left, step.bogie_left, step.bogie_right]
    motion = [
        step.speed,
        step.lateral_velocity,
        step.vertical_velocity,
        step.yaw_rate,
        step.distance,
        step.work,
    ]
    w = step.wheels
    wheels = [
        [x.steering_angle for x in w],
        [x.normal_force for x in w],
        [x.contact_angle for x in w],
        [x.spin_rate for x in w],
        [x.spin_angle for x in w],
    ]
    points = [v for x in w for v in (x.contact_point.x, x.contact_point.y, x.contact_point.z)]
    return joints + motion + [step.energy] + [v for a in wheels for v in a] + points


def test_the_nodes_in_lockstep_and_run_mission_are_one_mission_to_the_last_bit(tmp_path):
    summary, bag = _node_mission(tmp_path)
    steps, wanted = [], []

    def on_step(t, obs, act):
        steps.append((t, obs))
        if act.request is not None:
            wanted.append((act.request, obs.state_t))

    out = _in_process(on_step)
    assert summary["outcome"] == out["outcome"] == "arrived", summary
    assert summary["outcome_time_s"] == out["time_s"] == steps[-1][0]
    # watching the control steps (a copy of the model state at each) changes nothing
    quiet = _in_process()
    figures = ("time_s", "energy_J", "distance_m", "final")
    assert [quiet[k] for k in figures] == [out[k] for k in figures]

    requests, physics = _recorded(bag)
    assert len(requests) == len(wanted) == out["lookaheads"] >= 2
    for got, (want, state_t) in zip(requests, wanted):
        assert got.start == tuple(want.start)
        assert np.array_equal(np.asarray(got.targets), np.asarray(want.targets))
        assert np.array_equal(np.asarray(got.headings), np.asarray(want.headings))
        assert got.speed_goal == want.speed_goal and got.arrive_radius == want.arrive_radius
        assert got.model_state == state_bytes(want.state)  # the whole rover state it starts from
        assert got.wave == want.wave and got.order == (None if want.order is None else tuple(want.order))
        assert (got.lead is None) == (want.lead is None)
        if want.lead is not None:
            lead = want.lead
            assert got.lead[:6] == (*lead.aim, *lead.point, lead.radius, lead.period)
            # the lead's phase is the request's time less its state's: the nodes carry times as
            # whole ns, run_mission as the model's sums, so the two agree to about 1e-12 s
            assert got.lead[6] == pytest.approx(lead.phase, abs=1e-9)
        assert got.model_state_time == pytest.approx(state_t, abs=1e-9)

    # the rover at every control step run, to the outcome: the simulator node's model step of the
    # same end time says the same, to the last bit
    compared = 0
    for t, obs in steps:
        ns = int(round(float(obs.state["time"]) * 1e9))
        if ns > 0:
            assert ns in physics, f"no model step of the simulator's ended at {ns} ns (control step {t} s)"
            assert _physics_msg(physics[ns]) == _physics_of(obs.state), t
            compared += 1
    assert compared == len(steps) - 1 > 300  # the control steps run, quiet ones skipped alike
    last = steps[-1][1].state
    assert float(last["distance"]) == out["distance_m"]
