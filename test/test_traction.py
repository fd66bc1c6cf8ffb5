"""Traction laws (thesis Sec. 3.1 and the optimal allocation): forces worked by hand for a
rover standing level, heading along x (``traction.allocate``), and the motors' limits."""

import numpy as np
import pytest

from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.traction import allocate

ROCKY = load_vehicle("rocky3")
UNLIMITED = ROCKY.__class__(**{**ROCKY.__dict__, "motor_stall_torque": None, "motor_no_load_speed": None})


def test_a_wheel_against_a_step_edge_is_held_by_the_smallest_common_ratio():
    # Wheel 1 pressed on a step edge at 40 deg with 3 N, the other five on flat rock with 3 N
    # each. To hold the rover, the tractive forces' forward parts must cancel the edge's push
    # back, 3 sin 40 = 1.928 N. Any allocation whose largest ratio is rho gives at most
    # rho (3 cos 40 + 5 x 3) forward, so the smallest largest ratio is
    # rho = 1.928 / (2.298 + 15) = 0.1115, every wheel at it.
    lam = np.zeros(6)
    lam[0] = np.radians(40.0)
    a = allocate(UNLIMITED, 3.0, lam, 0.8, 0.0)
    rho = 3 * np.sin(np.radians(40)) / (3 * np.cos(np.radians(40)) + 15)
    assert rho == pytest.approx(0.11148, abs=1e-5)
    assert a.ratio == pytest.approx(rho, rel=1e-9)
    assert a.tractive == pytest.approx(np.full(6, 3 * rho), rel=1e-9)
    assert a.force_given == pytest.approx(0.0, abs=1e-9)
    assert a.limit == "none"
    # the torque is the tractive force at the rim (rock: no resistance), Eq. 3.18
    assert a.torque == pytest.approx(a.tractive * ROCKY.r, rel=1e-12)


def test_the_thesis_law_holds_the_same_edge_with_a_larger_ratio():
    lam = np.zeros(6)
    lam[0] = np.radians(40.0)
    thesis = allocate(UNLIMITED, 3.0, lam, 0.8, 0.0, law="thesis")
    optimal = allocate(UNLIMITED, 3.0, lam, 0.8, 0.0)
    assert thesis.force_given == pytest.approx(0.0, abs=1e-9)
    assert np.max(np.abs(thesis.tractive) / 3.0) > optimal.ratio + 0.01


def test_on_flat_ground_the_demand_is_shared_in_proportion_to_the_loads():
    f_c = np.array([2.674, 3.332, 3.185, 2.674, 3.332, 3.185])
    a = allocate(UNLIMITED, f_c, 0.0, 0.8, 1.2)
    assert a.tractive == pytest.approx(1.2 * f_c / f_c.sum(), rel=1e-9)
    assert a.force_given == pytest.approx(1.2, rel=1e-12)
    # the thesis's C_p split (Eq. 3.14-3.15, C_p = 0.5): C_p / 2 to each rear wheel,
    # (1 - C_p) / 4 to each other
    t = allocate(UNLIMITED, f_c, 0.0, 0.8, 1.2, law="thesis")
    assert t.tractive == pytest.approx([0.15, 0.15, 0.3, 0.15, 0.15, 0.3], rel=1e-9)


def test_on_a_uniform_slope_the_optimal_law_holds_each_tire_at_the_slope():
    # Every tire on a 20 deg slope: holding the rover needs sum f_t = sum f_c tan(20 deg), and
    # the smallest largest ratio is tan(20 deg) at every tire (the contact and tractive forces
    # then sum to a vertical f_c / cos(20 deg) per tire, the weight in all).
    theta = np.radians(20.0)
    f_c = 18.38 * np.cos(theta) / 6
    a = allocate(UNLIMITED, f_c, theta, 0.8, 0.0)
    assert a.tractive == pytest.approx(np.full(6, f_c * np.tan(theta)), rel=1e-9)
    assert a.ratio == pytest.approx(np.tan(theta), rel=1e-9)
    assert a.force_given == pytest.approx(0.0, abs=1e-9)
    assert 6 * (f_c * np.cos(theta) + a.tractive[0] * np.sin(theta)) == pytest.approx(18.38, rel=1e-9)
    # The thesis's law splits the same total by C_p (Eq. 3.8-3.11, 3.14-3.15): a quarter of it
    # to each rear wheel, an eighth to each other, so its rear tires need 2 tan(20 deg) x 6/8.
    t = allocate(UNLIMITED, f_c, theta, 0.8, 0.0, law="thesis")
    total = 6 * f_c * np.tan(theta)
    assert t.tractive == pytest.approx(total * np.array([1, 1, 2, 1, 1, 2]) / 8, rel=1e-9)
    assert t.force_given == pytest.approx(0.0, abs=1e-9)
    assert t.tractive[2] / f_c == pytest.approx(1.5 * np.tan(theta), rel=1e-9)


def test_friction_too_small_for_the_slope_is_reported_with_friction_binding():
    # mu = 0.3 < tan(20 deg) = 0.364: no allocation holds the rover; each tire gives mu f_c
    # and the forward force falls short by 6 f_c (sin 20 - 0.3 cos 20).
    theta = np.radians(20.0)
    a = allocate(UNLIMITED, 3.0, theta, 0.3, 0.0)
    assert a.limit == "friction"
    assert a.tractive == pytest.approx(np.full(6, 0.9), rel=1e-12)
    assert a.force_given == pytest.approx(18 * (0.3 * np.cos(theta) - np.sin(theta)), rel=1e-9)
    assert allocate(UNLIMITED, 3.0, theta, 0.37, 0.0).limit == "none"


def test_sand_resistance_takes_its_share_of_the_friction():
    # On sand a tire's tractive force is at most mu f_c - f_r (Eq. 3.20): 0.3 x 3 - 0.55 on
    # each of six tires is 2.1 N, so asking 2.5 N binds on friction and gives 2.1 N.
    a = allocate(UNLIMITED, 3.0, 0.0, 0.3, 2.5, resistance=0.55)
    assert a.limit == "friction"
    assert a.force_given == pytest.approx(6 * (0.9 - 0.55), rel=1e-12)
    assert a.torque == pytest.approx(np.full(6, 0.9 * ROCKY.r), rel=1e-12)  # (f_t + f_r) r


def test_the_motor_gives_less_torque_the_faster_it_turns():
    # Rocky III's assumed motors: 0.6 N m at stall, none at 3 rad/s. At 0.088 m/s on the
    # ground the wheel turns at 0.088 / 0.0587 = 1.5 rad/s: half the stall torque, 0.3 N m,
    # 5.11 N at the rim per wheel, short of the 40 N asked (friction would allow 0.8 x 10 N).
    assert (ROCKY.motor_stall_torque, ROCKY.motor_no_load_speed) == (0.6, 3.0)
    v = 1.5 * ROCKY.r
    a = allocate(ROCKY, 10.0, 0.0, 0.8, 40.0, rolling_speeds=v)
    assert a.limit == "motor"
    assert a.tractive == pytest.approx(np.full(6, 0.3 / ROCKY.r), rel=1e-9)
    at_rest = allocate(ROCKY, 10.0, 0.0, 0.8, 50.0)  # at stall 0.6 / r = 10.2 N: friction binds first
    assert at_rest.limit == "friction"
    assert at_rest.tractive == pytest.approx(np.full(6, 8.0), rel=1e-12)
    past_no_load = allocate(ROCKY, 10.0, 0.0, 0.8, 40.0, rolling_speeds=3.5 * ROCKY.r)
    assert past_no_load.limit == "motor" and past_no_load.tractive == pytest.approx(np.zeros(6), abs=1e-12)


def test_a_wheel_at_a_30_degree_sand_contact_worked_by_hand():
    """Wheel one meeting a 30 degree sand ramp (Rocky III at 0.05 m/s). Eq. 3.17 (sinkage) and
    Eq. 3.23 (resistance) are written for a wheel on level ground under its load; the model
    applies them in the contact's own frame. Worked by hand at that contact:

    * load: the contact force f_c, along the contact normal, 30 degrees from the vertical
      (n = (-sin 30, 0, cos 30)), not its vertical part;
    * sinkage, along the normal: y_s = (3 W / ((3 - n)(k_c + b k_phi) sqrt(D)))^(2/(2n+1)) in
      Bekker's units (W = f_c in lb, b = 0.025 m and D = 0.1174 m in inches, set 12: n 1.1,
      k_c 0.1, k_phi 3.9);
    * resistance, along the tire's rolling direction (up the face), against the motion:
      R = (3 W)^e / ((3 - n)^e (n + 1) k^(1/(2n+1)) D^((n+1)/(2n+1))), e = (2n+2)/(2n+1);
    * friction cone: the ground's tangential force on the tire, the motor's thrust less R, lies
      in [-(mu f_c + R), mu f_c - R] (mu 0.3). At 30 degrees a sand wheel needs more than the
      cone gives, so the tractive force sits on its top: mu f_c - R.

    The traction terms of a step are taken from the contact at the step's start."""
    import math

    from rocker_bogie_sim.model.params import ControllerParams
    from rocker_bogie_sim.model.simulator import RUNNING, Simulator
    from rocker_bogie_sim.model.terrain import specified_terrain

    def bekker_by_hand(f_c):
        W = f_c / 4.4482216152605  # lb
        b, D = 0.025 / 0.0254, 2 * 0.0587 / 0.0254  # in
        n, k = 1.1, 0.1 + b * 3.9
        y_s = (3 * W / ((3 - n) * k * math.sqrt(D))) ** (2 / (2 * n + 1)) * 0.0254
        e = (2 * n + 2) / (2 * n + 1)
        R = (3 * W) ** e / ((3 - n) ** e * (n + 1) * k ** (1 / (2 * n + 1)) * D ** ((n + 1) / (2 * n + 1)))
        return y_s, R * 4.4482216152605

    ramp = {"type": "up_ramp", "x": 2.0, "base": 0.3, "height": 0.3 * math.tan(math.radians(30.0))}
    terrain = specified_terrain({"size": [5.0, 3.0], "soil": "sand", "features": [ramp]}, name="ramp_30")
    sim = Simulator(ROCKY, terrain, ControllerParams(max_time=200.0), batch=1)
    sim.reset(1.5, 1.5, 0.0, goal=(4.5, 1.5))
    sim.set_command(speed=0.05)
    seen = 0
    for _ in range(2000):
        assert sim.status[0] == RUNNING
        con = sim.state.contact[0]
        f_c, lam, normal = float(con.magnitude[0]), float(con.angle[0]), con.normal[0].copy()
        sim.step()
        if f_c <= 0.0 or abs(lam - math.radians(30.0)) > math.radians(0.25):
            continue
        tr = sim.state.traction[0]
        y_s, R = bekker_by_hand(f_c)
        assert math.degrees(math.acos(normal[2] / np.linalg.norm(normal))) == pytest.approx(30.0, abs=0.3)
        assert tr.sinkage[0] == pytest.approx(y_s, rel=1e-9)
        assert tr.resistance[0] == pytest.approx(R, rel=1e-9)
        # the vertical load would give a resistance smaller by (cos 30)^1.3125, 17 %: the test
        # tells the two readings apart
        assert bekker_by_hand(f_c * math.cos(lam))[1] < 0.85 * R
        mu = 0.3
        assert tr.mu[0] == mu
        assert tr.tractive[0] == pytest.approx(mu * f_c - R, rel=1e-9)  # the cone's top, binding
        assert -(mu * f_c + R) < tr.tractive[0]
        assert R > 0.5 * mu * f_c  # over half the friction the tire has goes into the soil's resistance
        seen += 1
        if seen == 5:
            break
    assert seen == 5
