"""Quasi-Ackerman steering (Sec. 2.2): one Ackerman axis, turning in place, spin rates, Eq. 2.22."""

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.placement import steer_and_place
from rocker_bogie_sim.model.steering import (
    ackerman_pivot_x,
    quasi_ackerman,
    yaw_rate_from_radius,
    yaw_rate_from_wheel_one,
)
from rocker_bogie_sim.model.terrain import load_terrain

ROCKY = load_vehicle("rocky3")
PROTO = load_vehicle("rocky3_prototype")  # four-wheel steering, middle wheels fixed


def nominal_xy(p):
    x = np.array(p.nominal_axles_x)
    y = np.array([1, 1, 1, -1, -1, -1]) * p.half_track
    return np.stack([x, y], -1)


def axle_miss(xy, angles, icr):
    """Distance (m) from the Ackerman axis to each wheel's rolling-axis line (top view)."""
    axle = np.stack([-np.sin(angles), np.cos(angles)], -1)
    d = icr[..., None, :] - xy
    return np.abs(axle[..., 0] * d[..., 1] - axle[..., 1] * d[..., 0])


GOALS = (
    [("steer", d) for d in (-1.2, -0.6, -0.15, 0.05, 0.4, 1.0)]
    + [("radius", r) for r in (-3.0, -0.5, 0.2, 0.6, 5.0)]
    + [("yaw_rate", w) for w in (-0.3, 0.1, 0.25)]
)


@pytest.mark.parametrize("p", [ROCKY, PROTO], ids=["six_wheel", "four_wheel"])
@pytest.mark.parametrize("kind, value", GOALS)
def test_every_rolling_axis_meets_the_one_ackerman_axis(p, kind, value):
    xy = nominal_xy(p)
    V = 0.05
    px = ackerman_pivot_x(p, xy[..., 0])
    if kind == "steer":
        W = yaw_rate_from_wheel_one(value, V, xy[0], px)
    elif kind == "radius":
        W = yaw_rate_from_radius(value, V)
    else:
        W = value
    sol = quasi_ackerman(xy, V, W, wheel_radius=p.r, pivot_x=px)
    icr = np.array([float(px), float(sol.icr_y)])
    assert axle_miss(xy, sol.angles, icr).max() < 1e-12
    if kind == "steer":
        assert sol.angles[0] == pytest.approx(value, abs=1e-12)  # wheel one gets the angle asked for
    if p.steering == "four_wheel":
        assert np.allclose(sol.angles[[1, 4]], 0.0, atol=1e-12)
    # No lateral slip: each wheel's velocity lies along its heading; spin = speed / r (Eq. 2.20).
    dist = np.hypot(*(icr - xy).T)
    assert np.abs(sol.spin_rates) == pytest.approx(abs(float(W)) * dist / p.r, rel=1e-9)
    if p.steering == "six_wheel":
        assert float(sol.lateral_acceleration) == pytest.approx(V * float(W))  # Eq. 2.22 = V^2 / R
        assert float(sol.icr_y) == pytest.approx(V / float(W))


def test_thesis_case_one_angles_eq_2_14_2_16():
    """Left turn (delta_1 > 0 in our CCW sense) against the thesis's closed form with z_AK."""
    p, xy = ROCKY, nominal_xy(ROCKY)
    d1 = 0.3
    W = yaw_rate_from_wheel_one(d1, 0.05, xy[0])
    sol = quasi_ackerman(xy, 0.05, W, wheel_radius=p.r)
    d_L3, d_L2, d_L1 = xy[0, 0], xy[1, 0], -xy[2, 0]
    z_ak = d_L3 / np.tan(d1)  # lateral distance from wheel one to the Ackerman axis (Eq. 2.14-2.15)
    assert float(sol.icr_y) == pytest.approx(p.half_track + z_ak)
    assert sol.angles[1] == pytest.approx(np.arctan(d_L2 / z_ak))
    assert sol.angles[2] == pytest.approx(-np.arctan(d_L1 / z_ak))
    assert sol.angles[3] == pytest.approx(np.arctan(d_L3 / (z_ak + p.track)))  # Eq. 2.17 with z_AK + w
    assert sol.angles[5] == pytest.approx(-np.arctan(d_L1 / (z_ak + p.track)))


def test_straight_driving():
    xy = nominal_xy(ROCKY)
    sol = quasi_ackerman(xy, 0.05, 0.0, wheel_radius=ROCKY.r)
    assert np.allclose(sol.angles, 0.0) and np.allclose(sol.spin_rates, 0.05 / ROCKY.r)
    assert np.isinf(sol.icr_y) and float(sol.lateral_acceleration) == 0.0
    assert float(yaw_rate_from_wheel_one(0.0, 0.05, xy[0])) == 0.0
    assert float(yaw_rate_from_radius(np.inf, 0.05)) == 0.0
    back = quasi_ackerman(xy, -0.05, 0.0, wheel_radius=ROCKY.r)
    assert np.allclose(back.angles, 0.0) and np.allclose(back.spin_rates, -0.05 / ROCKY.r)


def test_turning_in_place_is_tangent_to_circles_about_the_centroid():
    xy = nominal_xy(ROCKY)
    sol = quasi_ackerman(xy, 0.0, 0.2, wheel_radius=ROCKY.r)
    heading = np.stack([np.cos(sol.angles), np.sin(sol.angles)], -1)
    assert np.abs((heading * xy).sum(-1)).max() < 1e-12  # heading perpendicular to the radius
    assert np.abs(sol.wheel_speeds) == pytest.approx(0.2 * np.hypot(*xy.T))
    # Front wheels roll one way, rear wheels the other, for a CCW turn: the velocity is z x R.
    vel = heading * sol.wheel_speeds[:, None]
    assert np.allclose(vel, 0.2 * np.stack([-xy[:, 1], xy[:, 0]], -1))
    assert float(sol.lateral_acceleration) == 0.0
    # Four-wheel steering turns in place about the middle axle instead.
    proto = quasi_ackerman(nominal_xy(PROTO), 0.0, 0.2, wheel_radius=PROTO.r, pivot_x=ackerman_pivot_x(PROTO))
    assert np.allclose(proto.angles[[1, 4]], 0.0)


def test_spin_rate_includes_the_contact_angle_eq_2_20():
    xy = nominal_xy(ROCKY)
    lam = np.array([0.3, 0.0, 0.0, 0.3, 0.0, 0.0])
    sol = quasi_ackerman(xy, 0.05, 0.0, wheel_radius=ROCKY.r, contact_angles=lam)
    assert sol.spin_rates == pytest.approx(0.05 / (ROCKY.r * np.cos(lam)))


def test_batched_goals():
    xy = np.broadcast_to(nominal_xy(ROCKY), (4, 6, 2))
    W = np.array([0.0, 0.1, -0.2, 0.3])
    sol = quasi_ackerman(xy, np.full(4, 0.05), W, wheel_radius=ROCKY.r)
    assert sol.angles.shape == (4, 6)
    for k in range(4):
        one = quasi_ackerman(xy[k], 0.05, W[k], wheel_radius=ROCKY.r)
        assert np.allclose(one.angles, sol.angles[k])


def test_bad_goals_are_refused():
    xy = nominal_xy(ROCKY)
    with pytest.raises(ParameterError, match="'yaw_rate'"):
        quasi_ackerman(xy, 0.05, np.nan, wheel_radius=ROCKY.r)
    with pytest.raises(ParameterError, match="'steer_angle'"):
        yaw_rate_from_wheel_one(np.pi / 2, 0.05, xy[0])
    with pytest.raises(ParameterError, match="'turning_radius'"):
        yaw_rate_from_radius(0.0, 0.05)


def test_steering_and_placement_iterate_on_terrain():
    t = load_terrain("terrain_I")
    res, _ = steer_and_place(ROCKY, t, 2.3, 2.5, 0.0, speed=0.05, yaw_rate=0.1)
    assert res.ok
    # The final angles come from the final contact points: re-steering changes nothing much.
    from rocker_bogie_sim.model.kinematics import contact_xy_level

    xy = contact_xy_level(res.kinematics, res.contact.point)
    again = quasi_ackerman(xy, 0.05, 0.1, wheel_radius=ROCKY.r, contact_angles=res.contact.angle)
    assert np.abs(again.angles - res.config.steering).max() < 1e-6
    # The thesis's two passes land within a few milliradians of the converged angles.
    res2, _ = steer_and_place(ROCKY, t, 2.3, 2.5, 0.0, speed=0.05, yaw_rate=0.1, passes=2)
    assert 0 < np.abs(res2.config.steering - res.config.steering).max() < 5e-3
