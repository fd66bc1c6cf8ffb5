"""Drive faults (free, locked, torque-limited wheels): hand-worked power, what they change in a
climb, and how they reach the simulator, the command line and the nodes."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.params import WHEEL_NAMES, ControllerParams, load_vehicle, parse_faults
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.soils import ROCK
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.nodes.simulator import SimulatorNode
from rocker_bogie_sim.nodes.traversability import TraversabilityNode
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.studies.trials import Trial, run_trial

ROCKY = load_vehicle("rocky3")
BIN = Path(sys.executable).parent
MIDDLE_RIGHT = WHEEL_NAMES.index("middle_right")


def cruise(vehicle, seconds=40.0):
    """Straight on flat rock at 0.05 m/s; the record of the last 10 s."""
    sim = Simulator(vehicle, load_terrain("flat"), ControllerParams(max_time=seconds))
    sim.reset(1.5, 2.5, 0.0)
    sim.set_command(speed=0.05, curvature=0.0)
    rec = sim.run()
    last = rec["time"][:, 0] > seconds - 10.0
    return {k: v[last, 0] for k, v in rec.items()}


def test_faults_are_parsed_and_bad_ones_named():
    assert parse_faults({"front_right.drive": "locked", "rear_left.drive": "ok"}) == (
        ("front_right.drive", "locked"),
    )
    assert parse_faults("middle_left.drive=torque_limit(0.2), front_left.drive=free") == (
        ("front_left.drive", "free"),
        ("middle_left.drive", "torque_limit(0.2)"),
    )
    v = load_vehicle("rocky3", {"faults": ["front_right.drive=locked"]})
    assert v.drive_faults()[0][WHEEL_NAMES.index("front_right")] == 2 and v != ROCKY
    with pytest.raises(ParameterError, match="must name a wheel \\(front_left"):
        parse_faults("nose.drive=locked")
    with pytest.raises(ParameterError, match="one of ok, free, locked, torque_limit"):
        parse_faults("front_left.drive=broken")
    with pytest.raises(ParameterError, match="torque_limit\\(T\\) takes a torque T >= 0"):
        parse_faults("front_left.drive=torque_limit(-1)")
    with pytest.raises(ParameterError, match="a wheel's faults are <wheel>.drive, <wheel>.steering and"):
        parse_faults("front_left.brake=on")
    with pytest.raises(ParameterError, match="stuck\\(A\\) with \\|A\\| < pi/2"):
        parse_faults("front_left.steering=stuck(2.0)")
    with pytest.raises(ParameterError, match="bogie_left.stop=broken"):
        parse_faults("bogie_left.stop=bent")
    assert parse_faults("front_left.steering=stuck(0.1),bogie_right.stop=broken") == (
        ("bogie_right.stop", "broken"),
        ("front_left.steering", "stuck(0.1)"),
    )


def test_a_locked_middle_wheel_costs_the_work_of_dragging_it():
    # At a steady 0.05 m/s on flat rock the healthy rover needs no tractive force (no rolling
    # resistance on rock). A locked wheel is dragged: kinetic friction mu f_c against the motion,
    # which the five others must push against, so the motors' power rises by mu f_c v
    # (mu = 0.8 on rock, f_c the locked wheel's own normal force).
    healthy = cruise(ROCKY)
    locked = cruise(ROCKY.replace(faults={"middle_right.drive": "locked"}))
    n = locked["normal_force"][:, MIDDLE_RIGHT]
    v = locked["speed"]
    assert np.allclose(v, 0.05, atol=1e-6) and np.allclose(healthy["speed"], 0.05, atol=1e-6)
    extra = locked["power"].sum(axis=-1) - healthy["power"].sum(axis=-1)
    assert extra.mean() == pytest.approx(ROCK.mu * (n * v).mean(), rel=1e-3)
    assert np.allclose(locked["tractive_force"][:, MIDDLE_RIGHT], -ROCK.mu * n, rtol=1e-9)
    # it does not turn and its motor does nothing
    assert np.all(locked["wheel_rate"][:, MIDDLE_RIGHT] == 0.0)
    assert np.all(locked["torque"][:, MIDDLE_RIGHT] == 0.0) and np.all(
        locked["power"][:, MIDDLE_RIGHT] == 0.0
    )


def test_a_free_wheel_rolls_without_torque_and_a_torque_limit_holds():
    free = cruise(ROCKY.replace(faults={"middle_right.drive": "free"}))
    assert np.all(free["tractive_force"][:, MIDDLE_RIGHT] == 0.0) and np.all(
        free["torque"][:, MIDDLE_RIGHT] == 0.0
    )
    assert free["wheel_rate"][:, MIDDLE_RIGHT] == pytest.approx(0.05 / ROCKY.r, rel=1e-6)  # it rolls along
    # up a 0.12 m step the front wheels need more than 0.02 N m; limited, they give no more
    limit = 0.02
    for faults, most in (({}, None), ({"front_left.drive": f"torque_limit({limit})"}, limit)):
        sim = Simulator(
            ROCKY.replace(faults=faults), load_terrain("step", height=0.12), ControllerParams(max_time=40.0)
        )
        sim.reset(1.5, 2.5, 0.0, goal=(4.0, 2.5))
        torque = np.abs(sim.run()["torque"][:, 0, 0])
        if most is None:
            assert torque.max() > 2 * limit
        else:
            assert torque.max() <= limit + 1e-12


def test_a_free_front_wheel_lowers_the_step_the_rover_climbs():
    # 0.09 m: the healthy rover gets over; with its left front wheel free the front wheel
    # against the face has no torque to climb it with
    assert run_trial(Trial(ROCKY, "step", 0.09))["passed"]
    free = run_trial(Trial(ROCKY.replace(faults={"front_left.drive": "free"}), "step", 0.09))
    assert not free["passed"]


def test_faults_set_on_a_running_simulator_take_effect_from_the_next_step():
    sim = Simulator(ROCKY, load_terrain("flat"), ControllerParams(max_time=60.0))
    sim.reset(1.5, 2.5, 0.0)
    sim.set_command(speed=0.05, curvature=0.0)
    while sim.time[0] < 20.0:
        sim.step()
    before = sim.record()["power"][0].sum()
    sim.set_faults("middle_right.drive=locked")
    sim.step()
    rec = sim.record()
    assert rec["power"][0].sum() > before + 0.05  # mu f_c v ~ 0.8 x 2.3 N x 0.05 m/s
    assert rec["wheel_rate"][0, MIDDLE_RIGHT] == 0.0
    with pytest.raises(ParameterError, match="faults"):
        sim.set_faults("middle_right.drive=exploded")
    assert sim.vehicle.faults == (("middle_right.drive", "locked"),)  # unchanged by the refusal


@pytest.mark.slow
def test_drive_and_study_take_faults_on_the_command_line():
    out = subprocess.run(
        [
            str(BIN / "rocker_bogie"),
            "drive",
            "--terrain",
            "flat",
            "--fault",
            "middle_right.drive=locked",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    locked = json.loads(out.stdout)
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "drive", "--terrain", "flat", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    healthy = json.loads(out.stdout)
    s_locked = locked["summary"] if "summary" in locked else locked
    s_healthy = healthy["summary"] if "summary" in healthy else healthy
    assert s_locked["energy_J"] > s_healthy["energy_J"] + 1.0
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "drive", "--fault", "tail.drive=locked"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "must name a wheel" in out.stderr
    out = subprocess.run(
        [
            str(BIN / "rocker_bogie"),
            "study",
            "fault",
            "--terrain",
            "step",
            "--faults",
            "front_left.drive=free",
            "--start",
            "0.09",
            "--stop",
            "0.09",
            "--step",
            "0.09",
            "--resolution",
            "0.09",
            "--jobs",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    rows = {r["fault"]: r for r in json.loads(out.stdout)["fault_rows"]}
    assert rows["none"]["max_m"] == pytest.approx(0.09) and rows["front_left.drive=free"]["max_m"] is None


def test_the_simulator_node_reports_takes_and_refuses_faults_and_the_look_ahead_follows(harness):
    node = harness.add(
        SimulatorNode(**harness.kw(terrain="flat", real_time_factor=50.0, faults="rear_left.drive=free"))
    )
    look = harness.add(TraversabilityNode(**harness.kw(use_sim_time=True)))
    probe = harness.node("probe")
    seen = []
    probe.create_subscription(DiagnosticArray, "telemetry", seen.append, qos.STATE_SUB)

    def reported():
        for msg in reversed(seen):
            for st in msg.status:
                if st.name == "rover":
                    return next(kv.value for kv in st.values if kv.key == "faults")
        return None

    assert harness.spin_until(lambda: reported() == "rear_left.drive=free")
    assert harness.spin_until(lambda: look.rover().faults == (("rear_left.drive", "free"),))
    bad = node.set_parameters([Parameter("faults", Parameter.Type.STRING, "rear_left.drive=gone")])[0]
    assert not bad.successful and "one of ok, free, locked, torque_limit" in bad.reason
    ok = node.set_parameters([Parameter("faults", Parameter.Type.STRING, "front_right.drive=locked")])[0]
    assert ok.successful
    assert harness.spin_until(lambda: reported() == "front_right.drive=locked")
    assert harness.spin_until(lambda: look.rover().faults == (("front_right.drive", "locked"),))
    assert node.sim.vehicle.faults == (("front_right.drive", "locked"),)


def test_wheel_one_stuck_curves_the_path_with_the_quasi_ackerman_radius():
    # Wheel one (front left) held at 0.2 rad under a straight command: its normal meets the
    # Ackerman axis (six-wheel steering: the lateral line through the centroid) at
    # y_AK = y_1 + x_1 cot(0.2) (Eq. 2.14-2.15); at rest on flat ground its contact lies at
    # x_1 = d1 + a = 0.283 m ahead of the centroid (0.2839 with the settled links) and
    # y_1 = track / 2 = 0.125 m to the left, so the rover turns left at 1 / 1.526 m.
    x1, y1 = 0.2839, ROCKY.track / 2
    radius = y1 + x1 / np.tan(0.2)
    sim = Simulator(
        ROCKY.replace(faults={"front_left.steering": "stuck(0.2)"}),
        load_terrain("flat"),
        ControllerParams(max_time=20.0),
    )
    sim.reset(1.5, 2.5, 0.0)
    sim.set_command(speed=0.05, curvature=0.0)
    rec = sim.run()
    last = rec["time"][:, 0] > 10.0
    assert (rec["yaw_rate"][last, 0] / rec["speed"][last, 0]).mean() == pytest.approx(1.0 / radius, rel=2e-3)
    assert np.all(rec["steering"][:, 0, 0] == 0.2)
    healthy = Simulator(ROCKY, load_terrain("flat"), ControllerParams(max_time=20.0))
    healthy.reset(1.5, 2.5, 0.0)
    healthy.set_command(speed=0.05, curvature=0.0)
    assert np.abs(healthy.run()["yaw_rate"][:, 0]).max() < 1e-9


def test_a_broken_stop_lets_its_bogie_turn_past_it():
    # rocky3_prototype's stops hold both bogies at +/- 0.23 rad going down a 0.1 m step
    # (test_dynamics.py); with the left one broken only the right bogie stays within them.
    from rocker_bogie_sim.model.terrain import specified_terrain

    proto = load_vehicle("rocky3_prototype")
    step_down = specified_terrain(
        {"resolution": 0.01, "features": [{"type": "step", "x": 2.5, "height": -0.1}]}, name="step_down"
    )
    sim = Simulator(
        proto.replace(faults="bogie_left.stop=broken"), step_down, ControllerParams(max_time=60.0)
    )
    sim.reset(1.5, 2.5, 0.0)
    sim.set_command(speed=0.05, curvature=0.0)
    rec = sim.run()
    left, right = rec["bogie_left"][:, 0], rec["bogie_right"][:, 0]
    assert max(abs(left.min()), left.max()) > proto.stop_max + 0.03
    assert right.min() >= proto.stop_min - 1e-9 and right.max() <= proto.stop_max + 1e-9


def test_a_wheel_in_sand_on_rock_pays_its_rolling_resistance():
    # The right middle tire forced into the thesis's sand (mu 0.3, Bekker n 1.1, k_c 0.1,
    # k_phi 3.9 in lb and in) on flat rock. Its resistance by hand from Eq. 3.23's printed
    # constants at the recorded load (W lb, D = 2 r and b = w_t in inches), and at a steady
    # speed the motors' power rises by exactly f_r v (the tractive forces sum to zero; the
    # torques carry the resistance, Eq. 3.18).
    sandy = cruise(ROCKY.replace(faults="middle_right.soil=sand"))
    healthy = cruise(ROCKY)
    n = sandy["normal_force"][:, MIDDLE_RIGHT]
    W = n / 4.4482216152605
    D, b = 2 * ROCKY.r / 0.0254, ROCKY.w_t / 0.0254
    f_r = (3 * W) ** 1.313 / (4.877 * D**0.656 * (0.1 + 3.9 * b) ** 0.3125) * 4.4482216152605
    assert sandy["resistance"][:, MIDDLE_RIGHT] == pytest.approx(f_r, rel=2e-3)  # the constants are rounded
    assert np.all(sandy["sinkage"][:, MIDDLE_RIGHT] > 0.0) and np.all(healthy["sinkage"] == 0.0)
    extra = sandy["power"].sum(axis=-1) - healthy["power"].sum(axis=-1)
    resistance = sandy["resistance"][:, MIDDLE_RIGHT]
    assert extra.mean() == pytest.approx((resistance * sandy["speed"]).mean(), rel=1e-3)
