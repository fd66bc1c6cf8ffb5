"""Determinism (issue 18): the recorded commands of the sample bag, played into the model on
the same terrain and vehicle, give a bit-identical physics record run twice, and the same
record for every rover of a batch, whatever the batch size and thread count."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from rocker_bogie_sim.bags import BagReader
from rocker_bogie_sim.model.codes import RUNNING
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
    # the planner sends a command when it changes (it holds it in lockstep): the hold before
    # the first plan, then a new aim point with each plan
    assert len({c[1:] for c in out}) == len(out) >= 3 and out[0][1] == 0.0 < out[1][1]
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


def _leaves(dtype, prefix=""):
    """Every leaf field of a structured dtype, nested records walked: 'traction.torque', ..."""
    for name in dtype.names:
        sub = dtype.fields[name][0]
        if sub.names:
            yield from _leaves(sub, prefix + name + ".")
        else:
            yield prefix + name


def _field(record, path):
    for part in path.split("."):
        record = record[part]
    return np.asarray(record)


def test_a_reset_leaves_nothing_of_the_run_before_in_the_rover_state():
    """Rover 0 has driven a run; every byte of rover 1's state is random. After one reset at
    the same pose, the two states agree in every field, bit for bit: a reset cannot forget a
    field (a field added to the state and not reset fails here). The feature window is a
    command kept over resets, so it is given to both."""
    sim = Simulator(load_vehicle("rocky3"), load_terrain("hill_ahead"), batch=2)
    start = (1.0, 2.5, 0.0)
    sim.reset(*start)
    sim.set_command(speed=0.05, curvature=0.3)
    sim.step(300)
    state = sim.state
    assert np.all(state.distance > 0.05) and np.all(state.has_traction == 1)  # a run to forget
    raw = state.view(np.uint8).reshape(2, -1)
    raw[1] = np.random.default_rng(1).integers(0, 256, raw.shape[1], dtype=np.uint8)
    state[1]["window"] = state[0]["window"]
    sim.reset(*start)
    leaves = list(_leaves(state.dtype))
    assert len(leaves) > 100 and "traction.torque" in leaves and "lateral.yaw_accel" in leaves
    differ = [p for p in leaves if _field(state[0], p).tobytes() != _field(state[1], p).tobytes()]
    assert differ == []
    assert state.distance[0] == 0.0 and state.status[0] == RUNNING


def test_every_state_field_is_in_one_part_and_a_new_run_clears_the_totals_and_bookkeeping():
    """``ROVER_PARTS`` places each ROVER_T field in exactly one part; ``begin_run`` (a new run,
    e.g. a look-ahead's ``start_from``) sets the totals, the look-ahead's bookkeeping and the
    feature window's tracking to ``RUN_START`` or zero, shifts the clocks, and leaves every
    other field as it was."""
    from rocker_bogie_sim.model.rover_state import ROVER_PARTS, ROVER_T, RUN_START

    placed = [name for part in ROVER_PARTS.values() for name in part]
    assert sorted(placed) == sorted(ROVER_T.names) and len(placed) == len(set(placed))
    sim = Simulator(load_vehicle("rocky3"), load_terrain("hill_ahead"), batch=1)
    sim.reset(1.0, 2.5, 0.0)
    sim.set_command(speed=0.05, curvature=0.3)
    sim.step(200)
    state = sim.state
    cleared = ROVER_PARTS["totals"] + ROVER_PARTS["lookahead"] + ROVER_PARTS["window"]
    for name in cleared:  # something that is not a new run's value
        state[name] = 7
    before = state.copy()
    sim.begin_run()
    for name in cleared:
        want = np.full_like(np.asarray(state[name][0]), RUN_START.get(name, 0))
        assert _field(state[0], name).tobytes() == want.tobytes(), name
    shifted = {"time", "ref_time", "drive_time0", "start_z", "start_xy"}
    kept = [n for part in ("state", "command") for n in ROVER_PARTS[part] if n not in shifted]
    changed = [n for n in kept if _field(state[0], n).tobytes() != _field(before[0], n).tobytes()]
    assert changed == []
    assert state.time[0] == 0.0 and state.ref_time[0] == before.ref_time[0] - before.time[0]
