"""Placement on terrain (Sec. 2.3) and static contact forces at rest (Sec. 3.1), by hand."""

import numpy as np
import pytest

from rocker_bogie_sim.errors import PlacementError
from rocker_bogie_sim.model.kinematics import body_rpy
from rocker_bogie_sim.model.mass import mass_properties
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.placement import place, place_batch
from rocker_bogie_sim.model.terrain import load_terrain, specified_terrain
from rocker_bogie_sim.model.views import scan_contacts, static_contact_forces

ROCKY = load_vehicle("rocky3")
#: Rocky III with (numerically) massless links, for the textbook hand calculations.
LIGHT = load_vehicle("rocky3", {"rho": 1e-9, "m_w": 1e-9})


def tilted(slope_x_deg=0.0, slope_y_deg=0.0):
    return specified_terrain(
        {
            "size": [5, 5],
            "resolution": 0.1,
            "features": [
                {"type": "tilt", "slope_x_deg": slope_x_deg, "slope_y_deg": slope_y_deg, "x0": 2.5, "y0": 2.5}
            ],
        }
    )


def solve_side(a_cols, rhs):
    return np.linalg.solve(np.array(a_cols, float), np.array(rhs, float))


def test_flat_ground_geometry():
    res = place(ROCKY, load_terrain("flat"), 1.5, 1.5, 0.0)
    c = res.config
    for v in (c.roll, c.pitch, c.rocker, c.bogie_left, c.bogie_right):
        assert float(v) == pytest.approx(0.0, abs=1e-12)
    assert float(c.z) == pytest.approx(ROCKY.r + ROCKY.e)  # 0.1524 m
    assert np.allclose(res.contact.angle, 0.0, atol=1e-12)
    x_axles = 1.5 + np.array(ROCKY.nominal_axles_x)
    assert np.allclose(res.contact.point[:, 0], x_axles)
    assert np.allclose(res.contact.point[:, 1], 1.5 + np.array([1, 1, 1, -1, -1, -1]) * ROCKY.track / 2)
    assert np.allclose(res.contact.point[:, 2], 0.0, atol=1e-12)


def test_flat_ground_static_forces_by_hand():
    p, m = ROCKY, mass_properties(ROCKY)
    res = place(p, load_terrain("flat"), 1.5, 1.5, 0.0)
    f = static_contact_forces(res.kinematics, m, p.g)
    W = m.total * p.g
    # One side by hand: loads sum to W/2; no moment about the bogie pivot nor the rocker pivot.
    a, b, d1, d2, s, g = p.a, p.b, p.d1, p.d2, p.s, p.g
    m_e, m_ab, m_d, m_w = m.member_e, m.member_ab, m.member_d, p.m_w
    m_b, m_r = 2 * m_w + 2 * m_e + m_ab, m_w + m_e + m_d
    x_b = (m_w * (a - b) + m_e * ((a - s / 2) - (b - s / 2)) + m_ab * (a - b) / 2) / m_b
    x_r = (m_w * -d2 + m_e * -(d2 - s / 2) + m_d * (d1 - d2) / 2) / m_r
    Vf, Vm, Vr = solve_side(
        [[1, 1, 1], [a, -b, 0], [d1 + a, d1 - b, -d2]],
        [W / 2, m_b * g * x_b, g * (m_b * (d1 + x_b) + m_r * x_r)],
    )
    assert f.normal_force[:3] == pytest.approx([Vf, Vm, Vr], rel=1e-9)
    assert f.normal_force[3:] == pytest.approx([Vf, Vm, Vr], rel=1e-9)
    assert np.allclose(f.tractive_force, 0.0) and np.allclose(f.lateral_force, 0.0)
    assert f.stable


@pytest.mark.parametrize("alpha_deg", [10.0, -10.0])
def test_ten_degree_slope_pitch_and_load_shift(alpha_deg):
    p, m = LIGHT, mass_properties(LIGHT)
    t = tilted(slope_x_deg=alpha_deg)
    res = place(p, t, 2.5, 2.5, 0.0)
    c = res.config
    al = np.radians(alpha_deg)
    roll, pitch, yaw = body_rpy(c)
    # REP-103: pitch about +y is nose-down positive, so climbing a 10 degree slope is -10 degrees.
    assert float(pitch) == pytest.approx(-al, abs=1e-6)
    assert float(roll) == pytest.approx(0.0, abs=1e-9)
    for v in (c.rocker, c.bogie_left, c.bogie_right):
        assert float(v) == pytest.approx(0.0, abs=1e-6)
    # The centroid sits r + e from the slope plane, i.e. (r + e) / cos(alpha) above it vertically.
    assert float(c.z) - t.height(2.5, 2.5) == pytest.approx((p.r + p.e) / np.cos(al), abs=1e-6)
    assert np.allclose(res.contact.angle, al, atol=1e-5)
    f = static_contact_forces(res.kinematics, m, p.g)
    W = m.total * p.g
    # Hand calculation, vertical reactions at the contacts (horizontal arms from the pivots).
    ca, k = np.cos(al), (p.e + p.r) * np.sin(al)
    xf, xm, xr = (p.d1 + p.a) * ca + k, (p.d1 - p.b) * ca + k, -p.d2 * ca + k
    xq = p.d1 * ca
    Vf, Vm, Vr = solve_side([[1, 1, 1], [xf - xq, xm - xq, 0], [xf, xm, xr]], [W / 2, 0, 0])
    assert f.vertical_load[:3] == pytest.approx([Vf, Vm, Vr], rel=1e-5)
    assert f.normal_force[:3] == pytest.approx(np.array([Vf, Vm, Vr]) * ca, rel=1e-5)
    assert f.tractive_force[:3] == pytest.approx(f.normal_force[:3] * np.tan(al), rel=1e-4)  # Eq. 3.11
    # The load moves to the lower wheels: to the rear when climbing, to the front going down.
    flat = static_contact_forces(place(p, tilted(), 2.5, 2.5, 0.0).kinematics, m, p.g)
    if alpha_deg > 0:
        assert f.vertical_load[2] > flat.vertical_load[2] and f.vertical_load[0] < flat.vertical_load[0]
    else:
        assert f.vertical_load[2] < flat.vertical_load[2] and f.vertical_load[0] > flat.vertical_load[0]


def test_side_slope_roll_equals_slope():
    p, m = ROCKY, mass_properties(ROCKY)
    t = load_terrain("side_slope")  # rises 15 degrees to the left
    res = place(p, t, 2.0, 2.5, 0.0)
    roll, pitch, _ = body_rpy(res.config)
    assert float(roll) == pytest.approx(np.radians(15.0), abs=1e-6)
    assert float(pitch) == pytest.approx(0.0, abs=1e-6)
    f = static_contact_forces(res.kinematics, m, p.g)
    assert f.vertical_load[3:].sum() > f.vertical_load[:3].sum()  # the lower (right) side carries more
    # By hand, all the weight at the body centroid (massless links): it stands r + e off the
    # slope plane along its normal, (r + e) sin(15 deg) downhill of the contacts' midline, while
    # the two sides' contacts lie (track / 2) cos(15 deg) either side of it. No roll moment:
    # the uphill side carries W / 2 (1 - 2 (r + e) tan(15 deg) / track), a third of W here.
    light = mass_properties(LIGHT)
    f = static_contact_forces(place(LIGHT, t, 2.0, 2.5, 0.0).kinematics, light, LIGHT.g)
    W = light.total * LIGHT.g
    uphill = W / 2 * (1 - 2 * (LIGHT.r + LIGHT.e) * np.tan(np.radians(15.0)) / LIGHT.track)
    assert f.vertical_load[:3].sum() == pytest.approx(uphill, rel=1e-6)
    assert uphill == pytest.approx(0.3367 * W, rel=1e-3)
    # Same rover turned around: now the left side is downhill, the roll changes sign.
    back = place(p, t, 2.0, 2.5, np.pi)
    assert float(body_rpy(back.config)[0]) == pytest.approx(-np.radians(15.0), abs=1e-6)


def test_yawed_placement_on_a_slope_keeps_the_pose():
    t = tilted(slope_x_deg=8.0, slope_y_deg=-5.0)
    res = place(ROCKY, t, 2.4, 2.6, 0.7)
    c = res.config
    assert float(c.x) == 2.4 and float(c.y) == 2.6 and float(c.yaw) == 0.7
    # The level frame's x axis (the thesis's local x) stays horizontal, at the commanded heading.
    fwd = res.kinematics.level_frame[:, 0]
    assert fwd[2] == pytest.approx(0.0, abs=1e-12) and np.arctan2(fwd[1], fwd[0]) == pytest.approx(0.7)
    assert float(res.residual) < 1e-8
    # On a plane all joints stay zero at any heading.
    assert abs(float(c.rocker)) < 1e-6 and abs(float(c.bogie_left)) < 1e-6


def test_every_tire_touches_and_none_penetrates_on_rough_terrain():
    t = load_terrain("mars_random")
    xs = np.array([4.0, 5.0, 6.0, 7.5])
    res = place_batch(ROCKY, t, xs, np.full(4, 5.0), np.array([0.0, 0.5, -1.0, 2.0]))
    assert res.ok.all()
    assert np.abs(res.contact.clearance).max() < 1e-8
    # An independent, finer scan of every rim: the lowest point is on the terrain, never below it.
    fine = scan_contacts(
        t,
        res.kinematics.wheel_centres,
        res.kinematics.wheel_heading,
        res.kinematics.wheel_up,
        ROCKY.r,
        step=np.radians(0.1),
    )
    assert fine.clearance.min() > -2e-6 and np.abs(fine.clearance).max() < 2e-6
    # The differential: the right rocker is the mirror of the left.
    assert np.allclose(res.config.joints()[..., 1], -res.config.joints()[..., 0])


def test_batch_equals_single_runs():
    t = load_terrain("terrain_I")
    xs, ys, yaws = np.array([2.2, 2.35, 2.5]), np.array([2.5, 2.4, 2.6]), np.array([0.0, 0.1, -0.2])
    batch = place_batch(ROCKY, t, xs, ys, yaws)
    for k in range(3):
        one = place(ROCKY, t, xs[k], ys[k], yaws[k])
        assert np.allclose(one.config.joints(), batch.config.joints()[k], atol=1e-8)
        assert float(one.config.z) == pytest.approx(float(batch.config.z[k]), abs=1e-9)


def test_front_wheel_on_a_ramp_lifts_the_bogie():
    res = place(ROCKY, load_terrain("terrain_I"), 2.3, 2.5, 0.0)
    c = res.config
    # Front wheels on the 0.2 m / 0.1 m ramp: contact angle atan(0.5), bogie nose up (negative).
    assert res.contact.angle[0] == pytest.approx(np.arctan(0.5), abs=1e-4)
    assert float(c.bogie_left) < -0.1 and float(c.bogie_left) == pytest.approx(float(c.bogie_right))
    assert abs(float(c.roll)) < 1e-9


def test_stops_refuse_a_placement_that_needs_a_wheel_in_the_air():
    proto = load_vehicle("rocky3_prototype")
    t = load_terrain("terrain_VI")
    with pytest.raises(PlacementError, match=r"bogie_left = -0\.\d+ rad.*stops \[-0.23, 0.23\]"):
        place(proto, t, 2.6, 2.5, 0.0)
    # Without stops the same pose is placed, with the bogie beyond 0.23 rad.
    free = place(ROCKY, t, 2.6, 2.5, 0.0)
    assert float(free.config.bogie_left) < -0.23
    res = place_batch(proto, t, np.array([1.5, 2.6]), np.array([2.5, 2.5]), np.zeros(2))
    assert list(res.ok) == [True, False] and list(res.reason) == ["", "stop"]


def test_off_the_map_is_refused():
    t = load_terrain("flat")
    with pytest.raises(PlacementError, match="off the map"):
        place(ROCKY, t, 4.9, 2.5, 0.0)
    with pytest.raises(PlacementError, match="off the map"):
        place(ROCKY, t, 1.0, 0.05, 0.0)
    with pytest.raises(Exception, match="'x'"):
        place(ROCKY, t, float("nan"), 2.5, 0.0)
