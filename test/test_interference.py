"""Body and link interference (model/interference.py): the chassis box and the links' members
against the terrain, by hand from the rover's geometry, and in a drive."""

import numpy as np
import pytest

from rocker_bogie_sim.model.interference import PARTS, part_names
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import EVENTS, Simulator
from rocker_bogie_sim.model.terrain import load_terrain, terrain_from_array

ROCKY = load_vehicle("rocky3")


def _ridge(height, x0=0.90, x1=0.93, res=0.01):
    """Flat ground with a ridge across it from x0 to x1 (m)."""
    X = res * np.arange(int(round(2.0 / res)) + 1)
    H = np.zeros((X.size, int(round(1.0 / res)) + 1))
    H[(X >= x0 - 1e-9) & (X <= x1 + 1e-9), :] = height
    return terrain_from_array(H, res, name="ridge")


def _rest(terrain, x=1.0):
    sim = Simulator(ROCKY, terrain, ControllerParams())
    sim.reset(x, 0.5, 0.0)
    return sim


def test_a_ridge_under_the_body_touches_what_hangs_lowest_above_it():
    # At rest on flat ground the body centroid is z0 above it, the rocker pivots at its height
    # (Fig. 2.9); the body box's bottom is h/2 = 0.025 m below, the rocker's horizontal member
    # (side s = 0.0254 m, its top at the pivot line) s below. A ridge 7-10 cm behind the
    # centroid lies between the middle and rear wheels (their rims end 3 cm and 14 cm behind)
    # and under the body box (+/- 0.1 m) and both rockers (-0.187 to +0.111 m), but not the
    # bogies (0.029 to 0.283 m ahead).
    z0 = float(_rest(_ridge(0.0)).config.z[0])
    body_bottom, rocker_bottom = z0 - ROCKY.body_height / 2, z0 - ROCKY.s
    assert rocker_bottom < body_bottom
    low = _rest(_ridge(rocker_bottom - 0.002))
    assert float(low.config.z[0]) == pytest.approx(z0, abs=1e-9)  # the wheels stand clear of it
    assert low.summary()[0]["interference"]["parts"] == []
    high_ridge = body_bottom + 0.002
    high = _rest(_ridge(high_ridge))
    touch = high.summary()[0]["interference"]
    assert touch["parts"] == ["body", "rocker_left", "rocker_right"]
    # deepest: a rocker member's bottom edge over the ridge, the rocker turned by its absolute
    # angle r (the body rests slightly pitched): z = z0 - u sin(r) - s cos(r) at u behind the pivot
    cfg = high.config
    depths, angles = [], (float(cfg.pitch[0] + cfg.rocker[0]), float(cfg.pitch[0] - cfg.rocker[0]))
    for r in angles:
        for u in (-0.10, -0.07):
            depths.append(high_ridge - (float(cfg.z[0]) - u * np.sin(r) - ROCKY.s * np.cos(r)))
    # (the samples lie half a mesh apart: 5 mm along a member tilted by r, 5 mm x sin(r) in z)
    assert touch["max_depth_m"] == pytest.approx(
        max(depths), abs=0.005 * max(abs(np.sin(a)) for a in angles) + 1e-9
    )
    assert touch["max_depth_m"] == pytest.approx(high_ridge - rocker_bottom, abs=5e-4)
    assert 0.90 - 1e-9 <= touch["deepest_point"][0] <= 0.93 + 1e-9
    rec = high.record()
    assert int(rec["interference"][0]) == PARTS["body"] | PARTS["rocker_left"] | PARTS["rocker_right"]
    assert int(rec["events"][0]) & EVENTS["interference"]
    assert part_names(PARTS["bogie_right"]) == ["bogie_right"]


def test_a_peak_that_touches_the_frame_is_reported_with_its_part_and_time():
    # Terrain IV's peak (0.2 m up and 0.2 m down) at 0.25 m: the wheels get over it, and the
    # frame between them meets its top (measured: body, rockers and bogies); at 0.1 m it
    # clears the frame. A study counts the first as a failure.
    sim = Simulator(ROCKY, load_terrain("terrain_IV", height=0.25), ControllerParams(max_time=200.0))
    sim.reset(1.5, 2.5, 0.0, goal=(4.0, 2.5))
    rec = sim.run()
    s = sim.summary()[0]
    assert s["outcome"] == "reached"
    assert {"body", "rocker_left", "rocker_right"} <= set(s["interference"]["parts"])
    assert s["interference"]["steps"] == int(np.count_nonzero(rec["interference"][:, 0]))
    first = rec["time"][np.nonzero(rec["interference"][:, 0])[0][0], 0]
    assert s["interference"]["first_time_s"] == pytest.approx(float(first))
    x_peak = 2.5 + 0.2
    assert abs(s["interference"]["deepest_point"][0] - x_peak) < 0.05
    sim = Simulator(ROCKY, load_terrain("terrain_IV", height=0.1), ControllerParams(max_time=200.0))
    sim.reset(1.5, 2.5, 0.0, goal=(4.0, 2.5))
    sim.run(record=False)
    assert sim.summary()[0]["interference"]["steps"] == 0
