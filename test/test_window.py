"""The feature window (model/window.py): a run measured over the feature it tests, as the thesis
reports its runs, beside the whole run; approach + window + departure are the run; a run that
starts on the feature's first node and ends at its last is all window; the efficiency is m_t g
(height gained) over the motors' energy on rock and on sand; the study figures use it."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.mass import mass_properties
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import RUNNING, Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.ros.conversions import window_values
from rocker_bogie_sim.studies.runner import compare_cases, half_figure

ROCKY = load_vehicle("rocky3")
PARTS = ("time_s", "distance_m", "work_J", "energy_J", "resistance_work_J", "height_gain_m")


def _drive(terrain, x0, until=None, window=None, max_steps=6000):
    """Rocky III from rest at x0 (the terrain's start y, heading +x) straight at 0.05 m/s, to the
    window's closing (``until="closed"``) or until the run ends; the simulator."""
    start = terrain.scenario["start"]
    sim = Simulator(ROCKY, terrain, ControllerParams(max_time=400.0), batch=1)
    if window is not None:
        sim.set_window(*window)
    sim.reset(x0, start["y"], 0.0, goal=(terrain.bounds[1] - 0.2, start["y"]))
    sim.set_command(speed=0.05)
    for _ in range(max_steps):
        if sim.status[0] != RUNNING:
            break
        w = sim.feature_window(0)
        if until == "closed" and w["closed"]:
            break
        sim.step()
    return sim


def test_a_terrain_with_a_main_feature_sets_the_window_to_its_nodes():
    """terrain_I's ramp starts at x = 2.5 m and reaches the plateau 0.2 m on; terrain V's thesis
    mesh floors the crevasse's lengths to the decimetre (0.1 m nodes), the window with them."""
    t1 = load_terrain("terrain_I")
    sim = Simulator(ROCKY, t1, ControllerParams(), batch=1)
    assert sim.state.window[0].tolist() == pytest.approx([2.5, 2.7], abs=1e-12)
    t5 = load_terrain("terrain_V_thesis", height=0.1, width=0.25)
    x0, x1 = t5.scenario["main_feature_extent"]
    assert round(x1 - x0, 9) == 0.2 and round(x0 * 10, 9) == round(x0 * 10)
    assert Simulator(ROCKY, load_terrain("flat"), ControllerParams(), batch=1).feature_window(0) is None


def test_approach_window_and_departure_add_up_to_the_whole_run():
    terrain = load_terrain("terrain_I", height=0.05)
    sim = _drive(terrain, 1.5)
    s = sim.summary()[0]
    w = s["feature_window"]
    assert s["outcome"] == "reached" and w["entered"] and w["closed"]
    run = {
        "time_s": s["sim_time_s"],
        "distance_m": s["distance_m"],
        "work_J": s["work_J"],
        "energy_J": s["energy_J"],
        "resistance_work_J": s["resistance_work_J"],
        "height_gain_m": s["height_gain_m"],
    }
    for k in PARTS:
        total = w["approach"][k] + w[k] + w["departure"][k]
        assert total == pytest.approx(run[k], rel=1e-12, abs=1e-12), k
    # the flat approach and departure are real parts of the run, not rounding
    assert w["approach"]["time_s"] > 5.0 and w["departure"]["time_s"] > 5.0
    assert 0 < w["time_s"] < s["sim_time_s"] - 10.0
    # the window opened when wheel one's contact reached the ramp's foot, and closed when the
    # last wheel's passed its top: 0.2 m of ramp plus the wheelbase, give or take a step
    wheelbase = max(ROCKY.nominal_axles_x) - min(ROCKY.nominal_axles_x)
    assert w["distance_m"] == pytest.approx(0.2 + wheelbase, abs=0.02)


def test_a_run_that_starts_on_the_first_node_and_ends_at_the_last_is_all_window():
    terrain = load_terrain("terrain_I", height=0.05)
    probe = _drive(terrain, 2.3, max_steps=0)
    x_first = float(probe.contact.point[0, 0, 0])  # wheel one's contact at rest there, steered
    sim = _drive(terrain, 2.3, until="closed", window=(x_first, 2.7))
    s = sim.summary()[0]
    w = s["feature_window"]
    assert w["entered"] and w["closed"] and s["outcome"] == "running"
    assert w["time_s"] == s["sim_time_s"] and w["distance_m"] == s["distance_m"]
    assert w["energy_J"] == s["energy_J"] and w["work_J"] == s["work_J"]
    assert w["height_gain_m"] == s["height_gain_m"]
    assert w["resistance_work_J"] == s["resistance_work_J"]
    assert all(w["approach"][k] == 0.0 and w["departure"][k] == 0.0 for k in PARTS)


@pytest.mark.parametrize("soil", ["rock", "sand"])
def test_the_window_efficiency_is_the_weight_times_the_ramp_height_over_the_motors_energy(soil):
    """Over the window of terrain I (a 0.05 m ramp) the body rises by the ramp's height: it
    stands on level ground before and after, with the same tire compression and, on sand, the
    same sinkage. Efficiency = m_t g p_2 / energy on both soils (Sec. 5.2: the sand's
    rolling-resistance work is not work required); on sand the figure that counts it is higher."""
    terrain = load_terrain("terrain_I", height=0.05, soil=soil)
    sim = _drive(terrain, 1.5)
    w = sim.summary()[0]["feature_window"]
    assert w["closed"]
    p2 = 0.05
    assert w["feature_height_m"] == pytest.approx(p2, abs=1e-12)
    # the body rises by p_2 too, but lags it at the window's end: the links settle at the
    # joints' rate bound (Sec. 4.2-4.3), so the last millimetre comes in the departure
    assert p2 - 2e-3 < w["height_gain_m"] <= p2 + 1e-6
    m_t = mass_properties(ROCKY).total
    weight = m_t * ROCKY.g
    assert w["efficiency"] == pytest.approx(weight * p2 / w["energy_J"], rel=1e-12)
    assert w["average_power_W"] == pytest.approx(w["energy_J"] / w["time_s"], rel=1e-12)
    if soil == "sand":
        assert w["resistance_work_J"] > 0 and w["efficiency_with_soil_work"] > w["efficiency"]
    else:
        assert w["resistance_work_J"] == 0.0 and w["efficiency_with_soil_work"] == w["efficiency"]


def test_the_window_is_refused_unless_finite_and_in_order_and_telemetry_says_its_phase():
    sim = Simulator(ROCKY, load_terrain("flat"), ControllerParams(), batch=1)
    for bad in ((1.0, math.nan), (2.0, 1.0), (math.inf, 3.0)):
        with pytest.raises(ParameterError, match="window"):
            sim.set_window(*bad)
    assert window_values(None) == {}
    terrain = load_terrain("terrain_I", height=0.05)
    sim = _drive(terrain, 1.5, max_steps=10)
    before = window_values(sim.feature_window(0))
    assert before["window"] == "before" and math.isnan(before["window_energy_J"])
    sim = _drive(terrain, 1.5)
    after = window_values(sim.feature_window(0))
    assert after["window"] == "after" and after["window_energy_J"] > 0
    assert np.isfinite(after["window_efficiency"]) and after["window_average_power_W"] > 0


def test_study_compare_takes_the_thesis_presets_and_measures_over_the_window():
    assert compare_cases(["terrain_V_thesis", "terrain_I"]) == [
        ("terrain_I", "climb"),
        ("terrain_V_thesis", "crevasse"),
    ]
    assert half_figure("terrain_II_thesis") == "efficiency"
    assert half_figure("terrain_VI_thesis") == "average_power_W"
    with pytest.raises(ParameterError, match="terrain_I_thesis"):
        compare_cases(["terrain_VII"])
