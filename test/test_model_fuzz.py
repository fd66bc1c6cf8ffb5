"""The model's API under random finite and non-finite inputs (issue 18): every call either
refuses with a RockerBogieError naming the field or gives a finite result; nothing crashes
and no NaN reaches the rover's state. Deterministic (seeded) so a failure repeats."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError, RockerBogieError
from rocker_bogie_sim.model.params import VEHICLE_FIELDS, ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import RUNNING, Simulator
from rocker_bogie_sim.model.terrain import load_terrain

NASTY = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 0.0, -1.0, 1e6, 0.05, 2.5, 3.0]
ROCKY = load_vehicle("rocky3")
TERRAIN = load_terrain("terrain_I")

STATE_FIELDS = ("q", "speed", "time", "lat_vel", "vert_vel", "yaw_rate")


def finite_state(sim) -> bool:
    return all(np.all(np.isfinite(np.asarray(sim.state[name], float))) for name in STATE_FIELDS)


def pick(rng, lo, hi) -> float:
    """A value in [lo, hi] two times in three, else one of NASTY."""
    return float(rng.uniform(lo, hi)) if rng.random() < 2 / 3 else float(rng.choice(NASTY))


@pytest.mark.parametrize("seed", range(4))
def test_reset_commands_and_steps_refuse_or_stay_finite(seed):
    rng = np.random.default_rng(seed)
    sim = Simulator(ROCKY, TERRAIN, ControllerParams(max_time=30.0))
    stepped = 0
    for _ in range(25):
        x, y, yaw = pick(rng, 1.0, 4.0), pick(rng, 1.0, 4.0), pick(rng, -3.2, 3.2)
        try:
            status = sim.reset(x, y, yaw)
        except ParameterError as exc:
            assert exc.field in ("x", "y", "yaw") and not all(map(math.isfinite, (x, y, yaw)))
            continue
        if status[0] != RUNNING:
            continue  # off the map or not placeable: it never moves
        assert finite_state(sim)
        kind = rng.choice(["curvature", "yaw_rate", "wheel_one_angle"])
        speed, steer = pick(rng, 0.0, 0.3), pick(rng, -0.5, 0.5)
        try:
            sim.set_command(speed=speed, **{str(kind): steer})
        except ParameterError as exc:
            assert exc.field in ("speed", str(kind)), exc
            continue
        for _ in range(5):
            sim.step()
        stepped += 1
        assert finite_state(sim), (x, y, yaw, speed, kind, steer)
        rec = sim.record()
        assert np.isfinite(rec["power"]).all() and np.isfinite(rec["normal_force"]).all()
    assert stepped >= 3  # the fuzz reached the physics, not only the refusals


def test_vehicle_fields_refuse_bad_values_by_name():
    rng = np.random.default_rng(7)
    names = sorted(VEHICLE_FIELDS)
    for _ in range(120):
        name, value = str(rng.choice(names)), float(rng.choice(NASTY))
        try:
            v = load_vehicle("rocky3", {name: value})
        except RockerBogieError as exc:
            assert isinstance(exc, ParameterError) and exc.field, exc
            assert name in str(exc) or exc.field in names, exc
            continue
        assert math.isfinite(getattr(v, name))


@pytest.mark.parametrize("height", [math.nan, math.inf, -1.0, 1e308, 5e-324, 0.0])
def test_terrain_heights_refuse_by_name_or_load_finite(height):
    try:
        t = load_terrain("terrain_I", height=height)
    except RockerBogieError as exc:
        assert "height" in str(exc), exc
        return
    assert np.isfinite(t.heights).all()
