"""The rover's senses against the model's truth (rocker_bogie_sim.sensors, no ROS): the IMU's
specific force at rest, wheel odometry exact when nothing slips and off by exactly the slip
when a wheel skids, and the mast camera's points on the surface, inside the horizon, never in
a crest's shadow and covering the ground it can see."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import RUNNING, Simulator
from rocker_bogie_sim.model.terrain import load_terrain, specified_terrain
from rocker_bogie_sim.sensors import CameraParams, ImuParams, RoverSensors, rigid_twist
from rocker_bogie_sim.sensors.camera import cast_rays
from rocker_bogie_sim.sensors.imu import ImuModel

CTRL = ControllerParams(max_time=1e6, arrive_radius=0.0)
#: 14 m of flat rock: room for a 10 m drive
LONG_FLAT = {"size": [14.0, 4.0], "resolution": 0.05, "soil": "rock", "features": []}


def rover(terrain, vehicle="rocky3", start=None, **sensor_kw):
    v = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    sim = Simulator(v, terrain, CTRL, batch=1)
    st = start or terrain.scenario["start"]
    sim.reset(st["x"], st["y"], st.get("yaw", 0.0))
    sensors = RoverSensors(sim, noise=sensor_kw.pop("noise", False), **sensor_kw)
    sensors.reset()
    return sim, sensors


def drive(sim, sensors, distance, every=0.05, limit=200.0):
    """Drive until the model's distance passes ``distance`` (m), the odometry updated every
    ``every`` simulated s (the simulator node's default publish rate)."""
    while sim.totals.distance[0] < distance and sim.time[0] < limit:
        assert sim.status[0] == RUNNING
        sim.step_until(sim.time[0] + every, min_steps=1)
        sensors.update_odometry()


# -- IMU ---------------------------------------------------------------------------------------


def test_imu_at_rest_on_the_side_slope_reads_gravity_rotated_into_the_body():
    terrain = load_terrain("side_slope")  # 15 degrees, rising to the left
    sim, sensors = rover(terrain)
    sim.set_command(speed=0.0, curvature=0.0)
    g = sim.vehicle.g
    for k in range(4):
        sim.step_until(sim.time[0] + 0.1, min_steps=1)
        truth = sensors.truth()
        _, gyro, force = sensors.imu_sample(float(sim.time[0]))
        assert np.abs(force - truth.rotation.T @ [0.0, 0.0, g]).max() < 1e-6
        assert np.linalg.norm(force) == pytest.approx(g, abs=1e-9)
    # by hand: the body leans with the slope, so gravity has a component along +y (up the
    # slope, to the left) of about g sin 15 deg; the tires' unequal compression takes a little off
    lean = math.degrees(math.atan2(force[1], force[2]))
    assert 13.0 < lean < 15.5
    assert np.abs(gyro).max() < 1e-9  # at rest once settled


def test_imu_noise_is_seeded_and_as_dense_as_specified():
    r = np.eye(3)
    p = ImuParams()
    a, b = ImuModel(3.68, p, seed=7), ImuModel(3.68, p, seed=7)
    rate = 100.0
    reads = []
    for k in range(4000):
        ra, rb = a.sample(k / rate, r, np.zeros(3)), b.sample(k / rate, r, np.zeros(3))
        assert all(np.array_equal(x, y) for x, y in zip(ra, rb))
        reads.append(ra[1])
    gyro = np.array(reads[1:])
    # white part: sigma = density sqrt(rate); the bias walk adds far less over 40 s
    assert gyro.std(axis=0) == pytest.approx([p.gyro_noise_density * math.sqrt(rate)] * 3, rel=0.1)
    quiet = ImuModel(3.68, p, noise=False)
    for k in range(3):
        _, w, f = quiet.sample(k / rate, r, np.zeros(3))
        assert np.array_equal(w, np.zeros(3)) and np.array_equal(f, [0.0, 0.0, 3.68])


def test_a_first_imu_sample_and_one_after_a_gap_say_they_have_no_rate():
    imu = ImuModel(3.68, noise=False)
    spin = 0.5  # rad/s about z

    def at(t):
        c, s = math.cos(spin * t), math.sin(spin * t)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    _, w, _ = imu.sample(0.0, at(0.0), np.zeros(3), max_gap=0.1)
    assert imu.first and np.array_equal(w, np.zeros(3)) and imu.covariances(0.05)[1][0] == -1.0
    _, w, _ = imu.sample(0.05, at(0.05), np.zeros(3), max_gap=0.1)
    assert not imu.first and w == pytest.approx([0.0, 0.0, spin], abs=1e-12)
    assert imu.covariances(0.05)[1][0] > 0.0
    # nobody listened for 10 s (5 rad turned): no rate folded out of the whole gap
    _, w, _ = imu.sample(10.05, at(10.05), np.zeros(3), max_gap=0.1)
    assert imu.first and np.array_equal(w, np.zeros(3))
    imu.sample(10.1, at(10.1), np.zeros(3), max_gap=0.1)
    imu.reset()
    _, w, _ = imu.sample(10.15, at(10.15), np.zeros(3), max_gap=0.1)
    assert imu.first and np.array_equal(w, np.zeros(3))


def test_imu_specific_force_adds_the_bodys_acceleration():
    imu = ImuModel(3.68, noise=False)
    yaw = 0.5
    r = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    # 0.2 m/s^2 forward along the heading: the accelerometer reads it on x, gravity's reaction on z
    a = 0.2 * r[:, 0]
    assert imu.specific_force(r, a) == pytest.approx([0.2, 0.0, 3.68], abs=1e-12)


# -- wheel odometry ----------------------------------------------------------------------------


def test_odometry_is_the_truth_straight_on_flat_rock_over_ten_metres():
    terrain = specified_terrain(LONG_FLAT, name="long_flat")
    sim, sensors = rover(terrain, start={"x": 1.0, "y": 2.0})
    sim.set_command(speed=0.2, curvature=0.0)
    drive(sim, sensors, 10.0)
    truth, o = sensors.truth(), sensors.odometry
    assert sim.totals.distance[0] >= 10.0
    assert math.hypot(o.x - truth.position[0], o.y - truth.position[1]) < 1e-3
    assert abs(o.yaw - truth.level_yaw) < 1e-6
    assert o.distance == pytest.approx(sim.totals.distance[0], abs=1e-3)
    assert np.abs(sensors.skid).max() < 1e-9  # nothing slipped


def test_odometry_follows_an_arc_on_flat_rock():
    terrain = specified_terrain(LONG_FLAT, name="long_flat")
    sim, sensors = rover(terrain, start={"x": 2.0, "y": 1.0})
    sim.set_command(speed=0.2, curvature=0.3)  # a 3.3 m radius turn to the left
    drive(sim, sensors, 3.0)
    truth, o = sensors.truth(), sensors.odometry
    assert truth.level_yaw > 0.8  # it did turn
    assert math.hypot(o.x - truth.position[0], o.y - truth.position[1]) < 1e-3
    assert abs(o.yaw - truth.level_yaw) < 1e-3


def test_a_locked_wheel_skids_and_the_odometry_is_short_by_the_mean_skid():
    """The locked wheel's encoder stands still while the model drags it along: each wheel's
    skid (its true travel less its encoder's) is what the model's motion says it slipped. On
    a straight drive the odometry's distance is the mean of the six wheels' travels, so it
    falls short by the mean skid: here the locked wheel's whole path over six."""
    terrain = specified_terrain(LONG_FLAT, name="long_flat")
    v = load_vehicle("rocky3").replace(faults={"front_left.drive": "locked"})
    sim, sensors = rover(terrain, v, start={"x": 1.0, "y": 2.0})
    sim.set_command(speed=0.2, curvature=0.0)
    drive(sim, sensors, 8.0)
    truth, o = sensors.truth(), sensors.odometry
    travelled = float(sim.totals.distance[0])
    skid = sensors.skid
    assert skid[0] == pytest.approx(travelled, rel=1e-3)  # the locked wheel slid all the way
    assert np.abs(skid[1:]).max() < 1e-6 * travelled  # the others rolled
    error = travelled - o.distance
    assert error == pytest.approx(skid.mean(), rel=0.01)
    assert error == pytest.approx(travelled / 6.0, rel=0.01)  # by hand
    # the rover measures it: the fit's residuals, and a covariance grown past the no-slip one
    assert o.slip_measured > 0.1 * error
    assert abs(o.y - truth.position[1]) < 1e-3 and abs(o.yaw) < 1e-9  # the steering says straight


@pytest.mark.parametrize(
    ("fault", "curvature"), [("rear_right.steering", 0.0), ("middle_left.steering", 0.2)]
)
def test_a_stuck_steering_wheel_is_outvoted_by_the_five_that_agree(fault, curvature):
    """A wheel whose steering is stuck (not wheel one, which the rover then steers by) points
    off the Ackerman turn: no motion lets all six roll. The five that agree decide the motion;
    without that the one misfit turned 3 m of driving into over a metre of error."""
    terrain = specified_terrain({**LONG_FLAT, "size": [14.0, 8.0]}, name="wide_flat")
    v = load_vehicle("rocky3").replace(faults={fault: "stuck(0.3)"})
    sim, sensors = rover(terrain, v, start={"x": 2.0, "y": 4.0})
    sim.set_command(speed=0.2, curvature=curvature)
    drive(sim, sensors, 3.0)
    truth, o = sensors.truth(), sensors.odometry
    assert math.hypot(o.x - truth.position[0], o.y - truth.position[1]) < 1e-3
    assert abs(o.yaw - truth.level_yaw) < 1e-3
    assert o.residual > 1e-4  # the stuck wheel's misfit: slip the rover sees


def test_rigid_twist_by_hand():
    xy = np.array(
        [[0.28, 0.125], [0.03, 0.125], [-0.2, 0.125], [0.28, -0.125], [0.03, -0.125], [-0.2, -0.125]]
    )
    (dx, dy, dpsi), res = rigid_twist(np.full(6, 0.01), np.zeros(6), xy)
    assert (dx, dy, dpsi) == pytest.approx((0.01, 0.0, 0.0), abs=1e-15) and res < 1e-15
    # a turn about the point (0, 1): each wheel rolls perpendicular to its radius from it
    centre = np.array([0.0, 1.0])
    rel = xy - centre
    steer = np.arctan2(rel[:, 0], -rel[:, 1])  # rolling direction perpendicular to the radius
    w = 0.02  # rad turned
    travel = w * np.hypot(rel[:, 0], rel[:, 1])
    (dx, dy, dpsi), res = rigid_twist(travel, steer, xy)
    assert dpsi == pytest.approx(w, rel=1e-9) and dx == pytest.approx(w * 1.0, rel=1e-9) and abs(dy) < 1e-12


def test_odometry_noise_makes_it_drift_and_its_covariance_grow():
    terrain = specified_terrain(LONG_FLAT, name="long_flat")
    sim, sensors = rover(terrain, start={"x": 1.0, "y": 2.0}, noise=True, seed=3)
    sim.set_command(speed=0.2, curvature=0.0)
    cov0 = sensors.odometry.cov.copy()
    assert np.all(np.diag(cov0) > 0.0)
    drive(sim, sensors, 5.0)
    truth, o = sensors.truth(), sensors.odometry
    err = math.hypot(o.x - truth.position[0], o.y - truth.position[1])
    assert 0.0 < err < 0.5
    sigma = math.sqrt(o.cov[0, 0] + o.cov[1, 1])
    assert sigma > 10 * math.sqrt(cov0[0, 0]) and err < 5 * sigma  # the covariance covers the error


def test_deferred_odometry_readings_integrate_to_the_same_bits_in_order():
    """Readings taken with ``defer`` and integrated later (``flush``, or a read of the odometry)
    give the same odometry, noise draws and skid as integrating each at once, also across a
    reset (the readings before it integrate first)."""
    terrain = specified_terrain(LONG_FLAT, name="long_flat")
    runs = []
    for defer in (False, True):
        sim, sensors = rover(terrain, start={"x": 1.0, "y": 2.0}, noise=True, seed=5)
        sim.set_command(speed=0.2, curvature=0.4)
        seen = []
        for k in range(60):
            sim.step_until(sim.time[0] + 0.05, min_steps=1)
            sensors.update_odometry(defer=defer)
            if k == 30:  # a read in between integrates what is pending
                seen.append((sensors.odometry.x, sensors.odometry.yaw))
            if k == 40:
                sim.reset(1.0, 2.0, 0.3)
                sensors.reset()
                sim.set_command(speed=0.2, curvature=-0.4)
        sensors.flush()
        o = sensors.odometry
        runs.append((seen, o.x, o.y, o.yaw, o.cov.tobytes(), o.slip_measured, sensors.skid.tobytes()))
        assert not sensors._readings
    assert runs[0] == runs[1]
    assert runs[1][1] != 1.0  # it moved after the reset


# -- the mast camera ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def hill_view():
    """hill_ahead from the start, the camera's horizon at 5 m so that the hill and the ground
    behind it lie within it."""
    terrain = load_terrain("hill_ahead")
    sim, sensors = rover(terrain, camera=CameraParams(horizon=5.0, width=160, height=120))
    pos, rot = sensors.camera_pose()
    pts = sensors.camera_frame().reshape(-1, 3)
    return terrain, sensors, pos, rot, pts


def clearance(terrain, eye, target, n=400, end=0.99):
    """Independent line of sight: the lowest height (m) of the segment eye -> target above the
    ground, over its first ``end`` (negative: the ground hides the target)."""
    s = np.linspace(0.0, end, n)[:, None]
    p = eye + s * (target - eye)
    return float(np.min(p[:, 2] - terrain.height(p[:, 0], p[:, 1])))


def visible(terrain, eye, target):
    return clearance(terrain, eye, target) > -1e-9


def test_camera_points_lie_on_the_terrain_within_the_horizon(hill_view):
    terrain, sensors, pos, rot, pts = hill_view
    seen = np.isfinite(pts[:, 0])
    world = pts[seen] @ rot.T + pos
    assert seen.sum() > 0.3 * seen.size
    assert np.abs(world[:, 2] - terrain.height(world[:, 0], world[:, 1])).max() < 1e-6
    assert np.linalg.norm(pts[seen], axis=1).max() <= 5.0 + 1e-9
    assert world[:, 2].max() > 0.2  # the hill is in view


def test_no_camera_point_lies_in_the_hills_shadow(hill_view):
    terrain, sensors, pos, rot, pts = hill_view
    world = pts[np.isfinite(pts[:, 0])] @ rot.T + pos
    rng = np.random.default_rng(0)
    for k in rng.choice(len(world), 400, replace=False):
        assert visible(terrain, pos, world[k]), world[k]


def test_the_camera_covers_the_ground_it_can_see_and_nothing_behind_the_crest(hill_view):
    """Ground samples inside the view angle and the horizon. A ray cast exactly at a sample
    stops at it if the sample is in sight (independent line of sight) and short of it if the
    hill hides it; and the pixel a sample in clear sight falls in sees something."""
    terrain, sensors, pos, rot, pts = hill_view
    p = sensors.camera_params
    f = p.focal_px
    xs, ys = np.meshgrid(np.linspace(1.2, 6.0, 60), np.linspace(0.5, 4.5, 50))
    ground = np.column_stack([xs.ravel(), ys.ravel(), terrain.height(xs.ravel(), ys.ravel())])
    cam = (ground - pos) @ rot  # in camera_link
    rng = np.linalg.norm(cam, axis=1)
    u = 0.5 * p.width - f * cam[:, 1] / cam[:, 0]
    v = 0.5 * p.height - f * cam[:, 2] / cam[:, 0]
    inside = (cam[:, 0] > 0) & (u >= 0) & (u < p.width) & (v >= 0) & (v < p.height) & (rng < 4.99)
    k = np.flatnonzero(inside)
    dirs = np.ascontiguousarray((ground[k] - pos) / rng[k, None])  # in the world
    cam_obj = sensors.camera
    exact = cast_rays(
        terrain.arrays,
        pos,
        np.eye(3),
        dirs,
        p.horizon,
        p.resolution,
        cam_obj.max_slope,
        cam_obj.z_top,
        np.empty(len(k)),
    )
    pixels = np.linalg.norm(pts, axis=1).reshape(p.height, p.width)
    seen = hidden = covered = near = 0
    for i, j in enumerate(k):
        c = clearance(terrain, pos, ground[j], n=2000, end=0.995)
        if c > 1e-3:  # in sight
            seen += 1
            assert exact[i] == pytest.approx(rng[j], abs=1e-6)
            if rng[j] < 0.95 * p.horizon:
                # the pixels around its own bracket its range: one sees the ground at it or
                # nearer, one at it or farther (or nothing: past the horizon), so the cloud
                # samples it at the camera's resolution (at grazing incidence neighbouring rays
                # land far apart)
                near += 1
                rows = slice(max(int(v[j]) - 1, 0), int(v[j]) + 2)
                cols = slice(max(int(u[j]) - 1, 0), int(u[j]) + 2)
                around = pixels[rows, cols]
                far = np.where(np.isfinite(around), around, np.inf)
                tol = 0.02 * rng[j]
                covered += bool(np.nanmin(around) <= rng[j] + tol and far.max() >= rng[j] - tol)
        elif c < -1e-3:  # behind the crest
            hidden += 1
            assert exact[i] < rng[j] - 1e-3
    assert hidden > 20 and seen > 300  # the hill casts a shadow
    assert covered == near > 1500


def test_camera_noise_grows_with_the_square_of_the_range_and_is_seeded(hill_view):
    terrain, sensors, pos, rot, exact = hill_view
    p = CameraParams(horizon=5.0, width=160, height=120, disparity_noise=0.5)
    a = RoverSensors(sensors.sim, noise=True, seed=11, camera=p)
    b = RoverSensors(sensors.sim, noise=True, seed=11, camera=p)
    fa, fb = a.camera_frame().reshape(-1, 3), b.camera_frame().reshape(-1, 3)
    assert np.array_equal(fa, fb, equal_nan=True)
    seen = np.isfinite(exact[:, 0])
    r0 = np.linalg.norm(exact[seen], axis=1)
    err = np.linalg.norm(fa[seen], axis=1) - r0
    for lo, hi in ((1.0, 2.0), (3.0, 4.5)):
        band = (r0 >= lo) & (r0 < hi)
        expected = np.sqrt(np.mean(p.range_sigma(r0[band]) ** 2))
        assert err[band].std() == pytest.approx(expected, rel=0.15)
