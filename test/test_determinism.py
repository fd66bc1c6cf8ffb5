"""Determinism (issue 18): the recorded commands of the sample bag, played into the model on
the same terrain and vehicle, give a bit-identical physics record run twice, and the same
record for every rover of a batch, whatever the batch size and thread count."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from rocker_bogie_sim.bags import BagReader
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain

SECONDS = 60.0  # of the recorded mission's commands


@pytest.fixture(scope="module")
def commands(repo):
    """(simulated time s, speed m/s, wheel one's aim x m, y m) of the bag's /cmd_aim."""
    out = []
    for m in BagReader(repo / "bags" / "default_mission").messages(["/cmd_aim"]):
        t = m.log_time_ns * 1e-9
        if t > SECONDS:
            break
        speed, x, y = deserialize_message(m.data, Float64MultiArray).data
        out.append((t, float(speed), float(x), float(y)))
    assert len(out) > 50
    return out


def replay(commands, batch=1, threads=None):
    t = load_terrain("hill_ahead")
    start = t.scenario["start"]
    ctrl = ControllerParams(max_time=1e6).replace(arrive_radius=0.0)
    sim = Simulator(load_vehicle("rocky3"), t, ctrl, batch=batch, threads=threads)
    sim.reset(start["x"], start["y"], start.get("yaw", 0.0))
    rows, k = [], 0
    while sim.time[0] < SECONDS:
        while k < len(commands) and commands[k][0] <= sim.time[0]:
            sim.set_destination(np.array(commands[k][2:]))
            sim.set_command(speed=commands[k][1])
            k += 1
        sim.step()
        rows.append(sim.record(as_dict=False).copy())
    return rows


def test_the_bag_commands_give_the_same_physics_twice_and_in_every_batch(commands):
    one = replay(commands)
    again = replay(commands)
    batch = replay(commands, batch=3, threads=2)
    assert len(one) == len(again) == len(batch) > 1000
    moved = np.hypot(one[-1]["x"][0] - one[0]["x"][0], one[-1]["y"][0] - one[0]["y"][0])
    assert moved > 1.0  # the commands drove it
    for a, b, c in zip(one, again, batch):
        for name in a.dtype.names:
            assert np.array_equal(a[name], b[name], equal_nan=True), name
            for r in range(3):
                assert np.array_equal(a[name][0], c[name][r], equal_nan=True), (name, r)
