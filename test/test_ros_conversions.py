"""Model <-> message conversions (no ROS graph needed)."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.errors import TerrainError
from rocker_bogie_sim.model.kinematics import Configuration, body_quaternion, configuration_from_pose
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.ros import conversions as cv


def test_terrain_cloud_round_trip_is_exact():
    for name in ("mars_random", "hill_ahead"):
        t = load_terrain(name)
        back = cv.cloud_to_terrain(cv.terrain_to_cloud(t))
        assert back.shape == t.shape and back.resolution == pytest.approx(t.resolution, rel=1e-12)
        assert back.origin == pytest.approx(t.origin)
        assert np.array_equal(back.heights, t.heights)
        assert np.array_equal(back.soil_index, t.soil_index)
        x, y = np.random.default_rng(1).uniform(1, 4, (2, 100))
        assert np.array_equal(back.height(x, y), t.height(x, y))


def test_a_terrain_from_its_cloud_gives_the_kernels_arrays_of_the_same_types():
    # numba compiles every kernel once per argument type, and a read-only array is another type
    # than a writeable one: a planner or look-ahead node, whose terrain comes from the cloud,
    # compiled the whole model again at its first evaluation after the warm-up had compiled it
    # for loaded terrains (about two minutes at the first `make run` after an install).
    import numba

    loaded = load_terrain("hill_ahead")
    received = cv.cloud_to_terrain(cv.terrain_to_cloud(loaded))
    assert numba.typeof(received.arrays) == numba.typeof(loaded.arrays)


def test_a_foreign_cloud_is_refused():
    msg = cv.terrain_to_cloud(load_terrain("flat"))
    msg.fields = msg.fields[:3]
    with pytest.raises(TerrainError, match="fields"):
        cv.cloud_to_terrain(msg)
    msg = cv.terrain_to_cloud(load_terrain("flat"))
    msg.data = msg.data[:-32]
    with pytest.raises(TerrainError, match="do not match"):
        cv.cloud_to_terrain(msg)


def test_configuration_from_pose_inverts_body_quaternion():
    rng = np.random.default_rng(3)
    c = Configuration.make(
        x=1.0,
        y=2.0,
        z=0.3,
        yaw=rng.uniform(-3, 3, 20),
        roll=rng.uniform(-0.6, 0.6, 20),
        pitch=rng.uniform(-0.6, 0.6, 20),
    )
    q = body_quaternion(c)
    back = configuration_from_pose(np.stack([c.x, c.y, c.z], -1), q)
    for f in ("yaw", "roll", "pitch"):
        assert np.allclose(getattr(back, f), getattr(c, f), atol=1e-10), f


def test_the_body_quaternion_is_right_at_every_heading_through_pi():
    """A heading at or near pi leaves the quaternion's w near 0: taken from w alone (as it once
    was), a rover at yaw pi was published at yaw 0. Headings at, just either side of, and
    near pi, with and without roll and pitch, come back from the quaternion, which is a unit
    one with w >= 0 whose matrix is the body's rotation."""
    from rocker_bogie_sim.sensors.imu import quaternion_matrix

    yaws = np.array([math.pi, -math.pi, math.pi - 1e-9, -math.pi + 1e-9, math.pi - 1e-4, 3.0, 0.0, 1.0])
    for roll, pitch in ((0.0, 0.0), (0.0, 0.3), (0.2, -0.1), (-0.5, 0.5)):
        c = Configuration.make(x=1.0, y=2.0, z=0.3, yaw=yaws, roll=roll, pitch=pitch)
        q = body_quaternion(c)
        assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12) and np.all(q[:, 3] >= 0.0)
        back = configuration_from_pose(np.stack([c.x, c.y, c.z], -1), q)
        dyaw = np.angle(np.exp(1j * (back.yaw - yaws)))  # yaw compared on the circle
        assert np.max(np.abs(dyaw)) < 1e-9, (roll, pitch, back.yaw)
        assert np.allclose(back.roll, roll, atol=1e-9) and np.allclose(back.pitch, pitch, atol=1e-9)
        for k in range(len(yaws)):  # the matrix of the quaternion is the body's rotation
            cy, sy, cr, sr = math.cos(yaws[k]), math.sin(yaws[k]), math.cos(roll), math.sin(roll)
            cp, sp = math.cos(pitch), math.sin(pitch)
            rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
            rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
            ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
            assert np.allclose(quaternion_matrix(q[k]), rz @ rx @ ry, atol=1e-12), (yaws[k], roll, pitch)


def test_state_messages_carry_the_record():
    v = load_vehicle("rocky3")
    sim = Simulator(v, load_terrain("flat"))
    sim.reset(1.5, 2.5, 0.3)
    sim.set_command(speed=0.05)
    for _ in range(30):
        sim.step()
    rec = sim.record()
    q = body_quaternion(sim.config)
    od = cv.odometry(rec, q)  # the ground truth, in map
    assert od.header.frame_id == "map" and od.child_frame_id == "base_link"
    assert od.pose.pose.position.x == pytest.approx(rec["x"][0])
    assert cv.quaternion_yaw(od.pose.pose.orientation) == pytest.approx(0.3, abs=1e-6)
    assert cv.from_stamp(od.header.stamp) == pytest.approx(rec["time"][0], abs=1e-9)
    js = cv.joint_state(rec)
    assert len(js.name) == len(js.position) == len(js.velocity) == len(js.effort) == 16
    assert js.velocity[10] == pytest.approx(rec["wheel_rate"][0, 0]) and js.velocity[10] > 0
    assert js.effort[10:] == pytest.approx(list(rec["torque"][0]))


def test_stamps_and_grids():
    st = cv.to_stamp(12.345678901)
    assert (st.sec, st.nanosec) == (12, 345678901)
    grid = cv.terrain_to_grid(load_terrain("hill_ahead"))
    assert (
        grid.info.width == 161 and grid.info.height == 101 and max(grid.data) == 100 and min(grid.data) == 0
    )
    assert not math.isnan(grid.info.origin.position.z)
