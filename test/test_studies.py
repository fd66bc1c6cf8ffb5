"""Design studies: answers known from geometry, monotone results, determinism serial /
parallel / Dask cluster, and bad inputs refused."""
import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.contact import static_contact_forces
from rocker_bogie_sim.model.studies import (SearchSpec, Trial, parse_grid, run_trial, search, drive_all, two_wheel_stances,
                                            vehicle_with)
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.studies import Runner, climb_like, sweep

ROCKY = load_vehicle("rocky3")
BIN = Path(sys.executable).parent


def test_a_step_taller_than_the_wheel_cannot_be_climbed():
    diameter = 2 * ROCKY.r
    with Runner(jobs=2) as runner:  # a 0.02 m step and a 0.13 m one, taller than the 0.117 m wheel
        res = climb_like("climb", terrain="step", spec=SearchSpec(0.02, 0.13, 0.11, 0.11), runner=runner)
    low, tall = res["trials"]
    assert tall["size"] > diameter and not tall["passed"] and tall["outcome"] in ("stalled", "tipped")
    assert low["passed"]  # the low step is crossed: the test can fail both ways
    assert res["max_height_m"] == 0.02 < diameter


@pytest.mark.xfail(strict=True, reason=(
    "issues 3 and 6: the soft tire (k_w = 600 N/m) can be pushed down between two edges closer than "
    "its diameter; at depths 0.525 and 1.0 m the front wheel slides into the slot and the rover tips "
    "forward. Strict: this test must start passing once edge contact is fixed."))
def test_a_crevasse_narrower_than_the_tire_is_crossed_at_any_depth():
    # A wheel of radius r over a gap of width w < 2r rests on both edges and dips by
    # r - sqrt(r^2 - w^2/4) = 0.016 m for w = 0.08 m (r = 0.0587 m): the bottom is never
    # reached, so every depth is crossed and the search ends at the top of its range.
    # (The stronger claim, "narrower than the smallest axle spacing", does not
    # follow from geometry for a gap wider than the tire: see the README's crevasse note.)
    w = 0.08
    dip = ROCKY.r - np.sqrt(ROCKY.r ** 2 - w ** 2 / 4)
    assert w < 2 * ROCKY.r and dip < 0.02
    with Runner(jobs=2) as runner:
        res = climb_like("crevasse", vehicle="rocky3_prototype", width=w,
                         spec=SearchSpec(0.05, 1.0, 0.475, 0.475), runner=runner)
    sizes = [t["size"] for t in res["trials"]]
    assert sizes == pytest.approx([0.05, 0.525, 1.0])
    assert all(t["passed"] for t in res["trials"]), [t["outcome"] for t in res["trials"]]
    assert res["max_depth_m"] == pytest.approx(1.0)


def test_two_wheel_stances_follow_the_centre_of_gravity():
    # Rocky III: the centre of gravity lies 6 mm behind the middle axle, so with rigid sides it
    # stands on middle + rear wheels (front over a gap) but not on front + middle (rear over it).
    st = two_wheel_stances(ROCKY)
    ax, cg = st["axles_x_m"], st["cg_x_m"]
    assert ax["rear"] < cg < ax["middle"] < ax["front"]
    assert st["stands_on"] == {"front_middle": False, "middle_rear": True, "front_rear": True}
    assert st["margin_m"]["middle_rear"] == pytest.approx(ax["middle"] - cg)
    assert st["margin_m"]["front_middle"] == pytest.approx(cg - ax["middle"])
    # The CG agrees with the exact static loads at rest: sum V_i x_i = m_t g x_cg.
    sim = Simulator(ROCKY, load_terrain("flat"))
    sim.reset(2.5, 2.5, 0.0)
    kin = dataclasses.replace(sim.kin, contact_points=sim.contact.point, contact_angles=sim.contact.angle)
    V = static_contact_forces(kin, sim.mass, ROCKY.g).vertical_load[0]
    x = sim.contact.point[0, :, 0] - sim.kin.position[0, 0]
    assert (V * x).sum() / V.sum() == pytest.approx(cg, abs=1e-6)
    # Moving the middle axle 15 mm back (b = 0.11 m: d1 - b = 0.014 m) puts it behind the CG:
    # the stances swap.
    back = two_wheel_stances(ROCKY.replace(b=0.11))
    assert back["axles_x_m"]["middle"] < back["cg_x_m"]
    assert back["stands_on"] == {"front_middle": True, "middle_rear": False, "front_rear": True}


def test_climb_search_is_monotone_and_finds_the_edge_to_the_resolution():
    res = climb_like("climb", terrain="terrain_I", spec=SearchSpec(0.10, 0.30, 0.10, 0.05))
    sizes = [t["size"] for t in res["trials"]]
    passed = [t["passed"] for t in res["trials"]]
    assert sizes == sorted(sizes)
    assert res["monotone"] and passed == sorted(passed, reverse=True)  # passes, then failures
    m = res["max_height_m"]
    assert m is not None and m + 0.05 in [round(s, 6) for s in sizes]  # the next size up failed
    failed = next(t for t in res["trials"] if not t["passed"])
    assert failed["size"] == pytest.approx(m + 0.05)
    ok = [t for t in res["trials"] if t["passed"]]
    # climbing costs at least the potential energy gained (efficiency <= 1), more for higher hills
    assert all(0 < t["efficiency"] <= 1 for t in ok)
    assert all(t["work_J"] >= ROCKY_WEIGHT() * t["height_gain_m"] for t in ok)


def ROCKY_WEIGHT():
    sim = Simulator(ROCKY, load_terrain("flat"))
    return sim.m_t * ROCKY.g


def test_search_asks_for_the_same_trials_however_it_is_run():
    spec = SearchSpec(0.05, 0.25, 0.10, 0.05)
    base = Trial(ROCKY, "terrain_I", None)
    asked = []

    def fake(trials):  # pass below 0.17 m: the search must land on 0.15
        asked.append([t.size for t in trials])
        return [{"size": t.size, "passed": t.size < 0.17, "outcome": "x"} for t in trials]
    (res,) = drive_all([search(base, spec)], fake)
    assert asked == [[0.05, 0.15, 0.25], [0.2]]
    assert res["max"] == 0.15 and res["monotone"]


def test_serial_local_processes_and_a_dask_cluster_give_the_same_sweep():
    distributed = pytest.importorskip("distributed")
    grid = ["stops=0.4,1.0"]
    spec = SearchSpec(0.08, 0.08, 0.08, 0.08)  # one size: one trial per grid point
    with Runner(jobs=1) as r1:
        serial = sweep("climb", grid, spec=spec, runner=r1)
    with Runner(jobs=2) as r2:
        local = sweep("climb", grid, spec=spec, runner=r2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        with Runner(scheduler=cluster.scheduler_address) as r3:
            dask = sweep("climb", grid, spec=spec, runner=r3)
    assert serial == local == dask
    assert [r["stops"] for r in serial] == [0.4, 1.0] and all(len(r["trials"]) == 1 for r in serial)
    assert serial[0]["trials"][0]["sim_time_s"] > 0


def test_hold_yaw_keeps_the_heading():
    t = load_terrain("flat")
    yaws = []
    for hold in (True, False):
        sim = Simulator(ROCKY, t, ControllerParams(max_time=10.0), hold_yaw=hold)
        sim.reset(1.5, 2.5, 0.0)
        sim.set_command(speed=0.05, curvature=1.0)  # a left turn of 1 m radius
        sim.run(record=False)
        yaws.append(float(sim.config.yaw[0]))
        assert float(sim.config.x[0]) > 1.8  # it drove
    assert yaws[0] == 0.0 and yaws[1] > 0.3


@pytest.mark.parametrize("items, match", [
    (["nonsense=1,2"], "cannot be swept"),
    (["b="], "empty"),
    (["b=0.2:0.1:0.01"], "start <= stop"),
    (["b=0.1:0.2:0"], "step > 0"),
    (["soil=mud"], "rock or sand"),
    ([], "at least one"),
])
def test_bad_grids_are_refused(items, match):
    with pytest.raises(ParameterError, match=match):
        parse_grid(items)


def test_bad_search_ranges_and_values_are_refused():
    with pytest.raises(ParameterError, match="start"):
        SearchSpec(0.3, 0.1, 0.05, 0.01)
    with pytest.raises(ParameterError, match="resolution"):
        SearchSpec(0.1, 0.3, 0.05, 0.1)
    with pytest.raises(ParameterError, match="b"):
        vehicle_with(ROCKY, {"b": -1.0})
    with pytest.raises(ParameterError, match="stops"):
        vehicle_with(ROCKY, {"stops": 0.0})
    out = subprocess.run([str(BIN / "rocker_bogie"), "study", "sweep", "--grid", "wheel=1"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "cannot be swept" in out.stderr
    out = subprocess.run([str(BIN / "rocker_bogie"), "study", "climb", "--terrain", "flat"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "main feature" in out.stderr


def test_sweep_and_compare_write_their_tables_and_plots(tmp_path):
    from rocker_bogie_sim.studies import compare, write_compare, write_sweep
    spec = SearchSpec(0.05, 0.05, 0.05, 0.05)
    with Runner(jobs=2) as runner:
        rows = sweep("climb", ["track=0.25,0.30"], spec=spec, runner=runner)
        files = write_sweep(rows, tmp_path / "sweep", "climb")
        cmp = compare(["rocky3", "chottiner_1992_recommended"], terrains=["terrain_I"], soils=["rock"], spec=spec,
                      runner=runner)
    lines = (tmp_path / "sweep" / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("track,max_m,size_m,outcome") and len(lines) == 3
    assert all(Path(f).stat().st_size > 1000 for k, f in files.items() if k.endswith("png") or "vs" in k)
    (row,) = cmp["rows"]
    assert row["max_rocky3"] == 0.05 and row["max_chottiner_1992_recommended"] == 0.05 and row["change_percent"] == 0.0
    half = row["at_half_rocky3"]
    assert half["size"] == 0.025 and half["passed"] and 0 < half["efficiency"] <= 1
    out = write_compare(cmp, tmp_path / "cmp")
    md = Path(out["markdown"]).read_text()
    assert "| terrain_I | rock | height | 0.05 | 0.05 | 0.0 |" in md and "compare_max.png" in md
    assert Path(out["max_plot"]).stat().st_size > 1000
