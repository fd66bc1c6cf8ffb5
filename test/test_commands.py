"""Commands accounted for (received, rejected, dropped) and the watchdog's stop (issue 18)."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from rocker_bogie_sim.model.params import ControllerParams
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.nodes.simulator import PARAMS, SimulatorNode
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.commands import CommandCount, CommandRefused, aim_goal, steering_goal, velocity_goal
from rocker_bogie_sim.ros.protocol import RoverStatus, Telemetry
from rocker_bogie_sim.ros.watchdog import CommandWatchdog


def info(seq):
    return {"publication_sequence_number": seq, "reception_sequence_number": None}


def test_the_goals_are_the_models_commands_and_a_refusal_names_the_field_and_range():
    # cmd_vel: a yaw rate at zero speed turns in place; both zero stop
    assert velocity_goal(0.05, 0.2, 0.3, 1.0) == {"speed": 0.05, "yaw_rate": 0.2}
    assert velocity_goal(0.0, -0.4, 0.3, 1.0) == {"speed": 0.0, "yaw_rate": -0.4}
    assert velocity_goal(0.0, 0.0, 0.3, 1.0) == {"speed": 0.0, "curvature": 0.0}
    assert steering_goal([0.06, -0.3], 0.3, 0.5) == {"speed": 0.06, "wheel_one_angle": -0.3}
    terrain = load_terrain("hill_ahead")
    x0, x1, y0, y1 = terrain.bounds
    assert aim_goal([0.05, 0.5 * (x0 + x1), 0.5 * (y0 + y1)], 0.3, terrain) == (
        0.05,
        (0.5 * (x0 + x1), 0.5 * (y0 + y1)),
    )
    refused = [
        (lambda: velocity_goal(-0.01, 0.0, 0.3, 1.0), "cmd_vel linear.x = -0.01 m/s: allowed [0, 0.3]"),
        (lambda: velocity_goal(0.1, 1.5, 0.3, 1.0), "cmd_vel angular.z = 1.5 rad/s: allowed [-1, 1]"),
        (lambda: velocity_goal(math.nan, 0.0, 0.3, 1.0), "must be finite"),
        (lambda: steering_goal([0.1], 0.3, 0.5), "cmd_steering needs 2 values"),
        (lambda: steering_goal([0.1, 0.6], 0.3, 0.5), "wheel one angle = 0.6 rad: allowed [-0.5, 0.5]"),
        (lambda: steering_goal([0.4, 0.0], 0.3, 0.5), "cmd_steering speed = 0.4 m/s: allowed [0, 0.3]"),
        (lambda: aim_goal([0.1, 1.0], 0.3, terrain), "cmd_aim needs 3 values"),
        (lambda: aim_goal([0.1, x1 + 1.0, y0], 0.3, terrain), "off the map"),
        (lambda: aim_goal([0.1, math.inf, y0], 0.3, terrain), "must be finite"),
    ]
    for call, words in refused:
        with pytest.raises(CommandRefused) as err:
            call()
        assert words in str(err.value)


def test_drops_are_the_gaps_in_each_publishers_sequence_numbers():
    c = CommandCount()
    for s in (1, 2, 3, 7, 8, 10):  # 4, 5, 6 and 9 never arrived
        c.note("cmd_vel", info(s))
    assert (c.received, c.dropped) == (6, 4)
    for s in (1, 2, 5):  # another topic is another stream: 3 and 4 lost
        c.note("cmd_steering", info(s))
    assert (c.received, c.dropped) == (9, 6)
    # a second publisher on cmd_vel (numbers from 1 again), interleaved with the first
    for s in (1, 11, 2, 12, 4, 14):  # second: 3 lost; first: 13 lost
        c.note("cmd_vel", info(s))
    assert (c.received, c.dropped) == (15, 8)
    c.note("cmd_vel", None)  # an rmw without sequence numbers: counted as received, no gap known
    c.note("cmd_vel", {"publication_sequence_number": None})
    assert (c.received, c.dropped) == (17, 8)


def test_watchdog_expires_once_and_measures_the_stop():
    w = CommandWatchdog()
    assert w.braking and not w.expired(10.0, 0.5)  # nothing commanded: nothing to expire
    w.command(1.0, 0.30)
    w.observe(1.2, 0.31, 0.05)
    assert not w.expired(1.5, 0.5) and w.expired(1.55, 0.5) and not w.expired(1.6, 0.5)
    w.observe(1.9, 0.33, 0.02)
    assert math.isnan(w.stop_time)
    w.observe(2.2, 0.345, 0.0)
    assert (w.stops, w.stop_time, w.stop_distance) == (1, pytest.approx(1.2), pytest.approx(0.045))
    w.command(3.0, 0.345)  # a rover standing still when its command times out is not measured
    assert w.expired(3.6, 0.5) and w.telemetry()["watchdog"] == "braked"
    w.observe(3.65, 0.345, 0.0)
    assert w.stops == 1


def test_a_held_command_does_not_age_and_ages_from_the_last_step_it_was_held():
    w = CommandWatchdog()
    w.hold(True, 0.5, 0.0)  # nothing commanded yet: holding does not release the brake
    assert w.braking and not w.expired(10.0, 0.5)
    w.command(1.0, 0.30)
    for k in range(1, 101):  # held through 10 s of steps: never older than one step
        t = 1.0 + 0.1 * k
        w.hold(True, t, 0.30 + 0.005 * k)
        assert not w.expired(t, 0.5) and w.expires(0.5) == pytest.approx(t + 0.5)
    assert w.telemetry()["watchdog"] == "held"
    w.hold(False, 11.1, 0.81)  # the writer dropped from the barrier: it ages from 11.0 s on
    assert w.telemetry()["watchdog"] == "commanded"
    w.observe(11.1, 0.81, 0.05)
    assert not w.expired(11.5, 0.5) and w.expired(11.55, 0.5)
    w.observe(11.9, 0.83, 0.0)
    assert (w.stops, w.stop_time, w.stop_distance) == (1, pytest.approx(0.9), pytest.approx(0.03))


def rover(tel: DiagnosticArray):
    return Telemetry.from_msg(tel).rover


@pytest.fixture
def sim(harness):
    node = harness.add(
        SimulatorNode(**harness.kw(terrain="flat", real_time_factor=5.0, start_x=1.5, start_y=2.5))
    )
    probe = harness.node("probe")
    seen = {"tel": None}
    probe.create_subscription(DiagnosticArray, "telemetry", lambda m: seen.update(tel=m), qos.STATE_SUB)
    return node, probe, seen


def test_every_command_is_received_or_counted_as_dropped(harness, sim):
    node, probe, seen = sim
    # a publisher whose own queue holds everything, so what is lost is lost at the node
    pub = probe.create_publisher(
        Float64MultiArray, "cmd_steering", QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    )
    assert harness.spin_until(lambda: pub.get_subscription_count() > 0)
    for k in range(100):
        pub.publish(Float64MultiArray(data=[0.05, 0.1] if k % 4 == 0 else [math.nan, 0.0]))
    assert harness.spin_until(lambda: node.commands.received == 100)
    assert (node.commands.rejected, node.commands.dropped) == (75, 0)
    # a burst of 1500 while the node takes nothing: its queue (COMMAND_SUB, 1000 deep) overflows
    for k in range(1500):
        pub.publish(Float64MultiArray(data=[0.05, 0.1] if k % 4 == 0 else [0.05]))
    assert harness.spin_until(lambda: node.commands.received + node.commands.dropped == 1600, timeout=60)
    taken = node.commands.received - 100
    assert taken + node.commands.dropped == 1500 and node.commands.dropped >= 1500 - qos.COMMAND_SUB.depth
    assert node.commands.rejected == 75 + sum(1 for k in range(1500) if k % 4 and k >= 1500 - taken)
    assert harness.spin_until(
        lambda: seen["tel"] is not None and rover(seen["tel"]).received_commands == 100 + taken
    )
    tel = rover(seen["tel"])
    assert tel.dropped_commands == node.commands.dropped and tel.rejected_commands == node.commands.rejected


def stop_bound(ctrl: ControllerParams, v0: float, timeout: float) -> tuple[float, float]:
    """Upper bounds (s, m) on the time and distance from the last command to standstill.

    After the timeout (detected within one step dt) the speed band is [0, 0] and the traction
    law (model/params.py ControllerParams, Eq. 3.12's controller) brakes with a force that
    starts at F_0 = m_t a_0 (a_0 = startup_accel) and grows as exp(C_d t): on flat rock the
    deceleration is at least a_0 exp(C_d t), so from v0 the rover stops within
    T_b = ln(1 + C_d v0 / a_0) / C_d, having gone v0 T_b - a_0 (exp(C_d T_b) - 1 - C_d T_b) / C_d^2,
    plus one more step for the stop to show in the speed.
    """
    a0, cd, dt = ctrl.startup_accel, ctrl.C_d, ctrl.dt
    tb = math.log(1.0 + cd * v0 / a0) / cd
    t = timeout + dt + tb + dt
    d = v0 * (timeout + 2 * dt) + v0 * tb - a0 * (math.exp(cd * tb) - 1.0 - cd * tb) / cd**2
    return t, d


def test_watchdog_brakes_to_a_stop_within_the_traction_laws_bound_at_the_default_speed(harness, sim):
    node, probe, seen = sim
    ctrl = ControllerParams(dt=PARAMS["time_step"].default)
    timeout = PARAMS["command_timeout"].default
    assert timeout == 0.5  # diff_drive_controller's default
    speed = ctrl.speed_min  # the default speed goal (the planner's too)
    v_hi = speed + (ctrl.speed_max - ctrl.speed_min)  # the top of the goal band it cruises in
    pub = probe.create_publisher(Twist, "cmd_vel", qos.COMMAND)
    assert harness.spin_until(lambda: pub.get_subscription_count() > 0)
    go = Twist()
    go.linear.x = speed
    t0 = node.clock
    sent = [node.commands.received]

    def cruising():  # commands keep coming; wait for 3 s (simulated) of driving in the band
        pub.publish(go)
        sent[0] += 1
        v = float(node.sim.record()["speed"][0])
        return node.clock > t0 + 5.0 and speed - 1e-3 <= v <= v_hi

    assert harness.spin_until(cruising, timeout=60)
    # every command sent has reached the simulator: none still on its way can start the rover
    # again after the watchdog's stop (on a loaded machine one came 0.001 m/s later)
    assert harness.spin_until(lambda: node.commands.received >= sent[0], timeout=60)
    assert harness.spin_until(
        lambda: seen["tel"] is not None and rover(seen["tel"]).watchdog_stops == 1, timeout=60
    )
    tel = rover(seen["tel"])
    t_stop, d_stop = tel.watchdog_stop_time_s, tel.watchdog_stop_distance_m
    t_max, d_max = stop_bound(ctrl, v_hi, timeout)
    assert timeout < t_stop <= t_max  # 0.5 < t <= 1.39 s
    assert speed * timeout * 0.9 < d_stop <= d_max  # 0.0225 < d <= 0.063 m
    # the watchdog counts the stop below 1 mm/s (ros/watchdog.py STANDSTILL_SPEED); the brakes
    # then hold the rover at exactly zero within a step or two, and the run goes on
    assert harness.spin_until(lambda: float(node.sim.record()["speed"][0]) == 0.0, timeout=10)
    assert tel.status is RoverStatus.RUNNING
