"""Horizon-slope-scan planner (thesis Sec. 4.4): ray geometry, Eq. 4.43-4.45 by hand, the
Fig. 4.17 situation, and the planner driving the model rover around a hill (no ROS)."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.planner import HorizonPlanner, PlannerParams, aim_point, scan_headings, scan_rays
from rocker_bogie_sim.model.simulator import RUNNING, Simulator
from rocker_bogie_sim.model.steering import wheel_one_steering
from rocker_bogie_sim.model.terrain import load_terrain, specified_terrain

ROCKY = load_vehicle("rocky3")


def test_headings_cover_the_view_in_5_degree_steps_plus_the_direct_line():
    h, k = scan_headings(0.0, math.radians(90))
    assert len(h) == 19 and h[k] == 0.0
    assert np.allclose(np.diff(np.degrees(h)), 5.0)
    assert np.degrees(h[0]) == pytest.approx(-45.0) and np.degrees(h[-1]) == pytest.approx(45.0)
    # A view angle that is not a multiple of 5 deg misses theta_f: it is added (Sec. 4.4).
    h, k = scan_headings(0.3, math.radians(62))
    assert h[k] == 0.3 and len(h) == 13 + 1
    assert np.degrees(h[0]) == pytest.approx(np.degrees(0.3) - 31.0)


def test_roughness_is_the_average_absolute_slope_eq_4_43_and_ct_adds_eq_4_44():
    # A plane rising 10 deg along x: along heading xi the slope is tan(10 deg) |cos xi|.
    t = specified_terrain(
        {"size": [10, 10], "resolution": 0.1, "features": [{"type": "tilt", "slope_x_deg": 10.0}]},
        name="tilt",
    )
    prm = PlannerParams(view_angle=math.radians(90), horizon=2.0, resolution=0.1, central_tendency=0.15)
    s = scan_rays(t, (5.0, 5.0), (8.0, 5.0), prm, width=0.25)
    expect = math.tan(math.radians(10)) * np.abs(np.cos(s.heading))
    assert s.roughness == pytest.approx(expect, rel=1e-9, abs=1e-12)
    assert s.cost == pytest.approx(expect + 0.15 * np.abs(s.heading), rel=1e-9)
    # Here C_t keeps the direct ray (0.176 < 0.125 + 0.118 at 45 deg); with C_t = 0 the
    # least-sloped rays, at +/-45 deg, win.
    assert s.best() == s.direct
    s0 = scan_rays(t, (5.0, 5.0), (8.0, 5.0), prm.replace(central_tendency=0.0), width=0.25)
    assert s0.best() in (0, len(s0.heading) - 1)
    assert s.point[s.direct] == pytest.approx([7.0, 5.0])


def test_aim_point_eq_4_45_puts_wheel_one_half_a_width_left_of_the_ray():
    W, D = 0.25, 2.0
    a = aim_point((1.0, 1.0), (3.0, 1.0), W)
    theta_i = math.asin(W / (4 * D))
    assert np.hypot(*(a - [1.0, 1.0])) == pytest.approx(D)
    assert a[1] - 1.0 == pytest.approx(D * math.sin(2 * theta_i))  # to the left (+y)
    assert a[1] - 1.0 == pytest.approx(0.5 * W * math.cos(theta_i))


def test_rays_leaving_the_map_are_not_candidates_and_a_goal_off_the_map_is_refused():
    t = load_terrain("flat")
    prm = PlannerParams(view_angle=math.radians(180), horizon=2.0)
    s = scan_rays(t, (4.0, 0.5), (4.9, 0.5), prm, width=0.25)  # rays to the right leave y >= 0
    assert not s.on_map.all() and s.on_map.any()
    assert np.all(np.isinf(s.cost[~s.on_map]))
    assert s.on_map[s.best()]
    pl = HorizonPlanner(t, prm, 0.25)
    with pytest.raises(ParameterError, match="off the map: x must be in"):
        pl.set_goal((7.0, 2.0))
    with pytest.raises(ParameterError, match="goal"):
        pl.set_goal((float("nan"), 2.0))


def test_planner_states_home_arrive_and_scan_off_below_5_degrees():
    t = load_terrain("flat")
    pl = HorizonPlanner(t, PlannerParams(view_angle=math.radians(4.0)), 0.25)
    pl.set_goal((4.0, 2.5))
    assert pl.update((1.5, 2.5), (1.8, 2.6)).mode == "home"  # no scan: straight at the goal
    pl = HorizonPlanner(t, PlannerParams(), 0.25)
    assert pl.update((1.5, 2.5), (1.8, 2.6)).mode == "idle"
    pl.set_goal((4.0, 2.5))
    assert pl.update((1.5, 2.5), (1.8, 2.6)).mode == "plan"
    d = pl.choose(pl.scan((1.5, 2.5)))
    assert d.mode == "follow" and pl.point == pytest.approx([3.5, 2.5])
    assert pl.update((1.6, 2.5), (1.9, 2.6)).mode == "follow"
    assert pl.update((3.25, 2.5), (3.5, 2.6)).mode == "plan"  # within 0.3 m of the intermediate point
    assert pl.update((3.6, 2.5), (3.85, 2.6)).mode == "home"  # within 0.5 m of the goal
    assert pl.update((3.7, 2.5), (3.95, 2.55)).mode == "arrived"
    assert pl.update((3.7, 2.5), (3.95, 2.55)).mode == "arrived"


def test_vetoed_rays_are_never_taken_and_none_left_stops_with_the_reasons():
    t = load_terrain("flat")
    pl = HorizonPlanner(t, PlannerParams(), 0.25)
    pl.set_goal((4.0, 2.5))
    s = pl.scan((1.5, 2.5))
    safe = np.ones(len(s.heading), bool)
    safe[s.direct] = False
    pl.choose(s, safe)
    k = int(np.argmin(np.hypot(*(s.point - pl.point).T)))
    assert k != s.direct and safe[k]
    d = pl.choose(s, np.zeros(len(s.heading), bool), ["tipped"] * len(s.heading))
    assert d.mode == "stopped" and "no safe ray" in d.reason and "tipped" in d.reason
    assert pl.update((1.5, 2.5), (1.8, 2.6)).mode == "stopped"


@pytest.mark.parametrize("ct, around", [(0.1, True), (1.0, False)])
def test_fig_4_17_hill_in_the_way_ct_below_015_goes_around(ct, around):
    t = load_terrain("hill_ahead")  # a 0.3 m round hill of radius 0.8 m at (4, 2.5)
    prm = PlannerParams(view_angle=math.radians(90), horizon=2.0, resolution=0.1, central_tendency=ct)
    s = scan_rays(t, (2.7, 2.5), (6.5, 2.5), prm, width=ROCKY.track)
    k = s.best()
    top = float(t.height(s.samples[k, :, 0], s.samples[k, :, 1]).max())
    assert (top < 0.02) == around and (top > 0.25) == (not around)  # past the hill's foot, or over its top
    assert (k == s.direct) == (not around)


def test_planner_drives_the_model_rover_around_the_hill(tmp_path):
    """The planner in the loop with the simulator (Eq. 2.5-2.6 steering each step)."""
    t = load_terrain("hill_ahead")
    sim = Simulator(ROCKY, t, ControllerParams(max_time=400.0))
    sim.reset(1.0, 2.5, 0.0)
    pl = HorizonPlanner(t, PlannerParams(), ROCKY.track)
    pl.set_goal((6.5, 2.5))
    heights, plans = [], 0
    while sim.status[0] == RUNNING and sim.time[0] < 400:
        cg = np.array([sim.config.x[0], sim.config.y[0]])
        w1 = sim.contact.point[0, 0, :2]
        d = pl.update(cg, w1)
        if d.mode == "plan":
            plans += 1
            d = pl.choose(pl.scan(cg))
        if d.mode == "arrived":
            break
        assert d.mode in ("follow", "home")
        delta = wheel_one_steering(w1, sim.config.yaw[0], d.aim, 1.2)
        sim.set_command(speed=0.05, wheel_one_angle=float(delta))
        sim.step()
        heights.append(float(t.height(*cg)))
    assert d.mode == "arrived", (sim.status, sim.time)
    assert np.hypot(*(sim.contact.point[0, 0, :2] - [6.5, 2.5])) < 0.1
    assert plans >= 3
    assert max(heights) < 0.05  # the centre of gravity never went up the 0.3 m hill


def test_wheel_one_slows_near_the_goal():
    pl = HorizonPlanner(load_terrain("flat"), PlannerParams(speed=0.05, approach_distance=0.3), 0.25)
    pl.set_goal((4.0, 2.5))
    assert pl.speed_goal((3.0, 2.5)) == 0.05
    assert pl.speed_goal((3.85, 2.5)) == pytest.approx(0.05 * 0.15 / 0.3)
    assert pl.speed_goal((3.99, 2.5)) == pytest.approx(0.01)  # never below a fifth
    off = HorizonPlanner(load_terrain("flat"), PlannerParams(approach_distance=0.0), 0.25)
    off.set_goal((4.0, 2.5))
    assert off.speed_goal((3.99, 2.5)) == 0.05
