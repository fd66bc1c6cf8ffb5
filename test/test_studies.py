"""Design studies: answers known from geometry, monotone results, determinism serial /
parallel / Dask cluster, and bad inputs refused."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.mass import mass_properties
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import RUNNING, STATUS, Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.studies.runner import Runner, climb_like, sweep
from rocker_bogie_sim.studies.trials import (
    SearchSpec,
    Trial,
    crevasse_stances,
    drive_all,
    parse_grid,
    run_trial,
    search,
    vehicle_with,
)

ROCKY = load_vehicle("rocky3")
BIN = Path(sys.executable).parent


def test_rocky_climbs_a_step_of_one_and_a_half_wheel_diameters_and_its_body_touches_the_edge():
    # Rocker-bogie rovers climb steps of 1.5-2 wheel diameters: the middle and rear wheels
    # press the front one against the face, up which it climbs on friction (the optimal
    # traction law, the default). A 0.30 m wall (2.6 D) pitches it over or stops it. Rocky
    # III's body box hangs 0.115 m above flat ground (centroid 0.140 m, box 0.05 m high), so
    # on a 0.18 m step its body and rocker bottoms scrape the edge (measured: clear at 0.16 m,
    # touching from 0.17 m): a pass only where interference is allowed.
    diameter = 2 * ROCKY.r
    with Runner(jobs=2) as runner:
        res = climb_like(
            "climb",
            terrain="step",
            spec=SearchSpec(0.06, 0.30, 0.12, 0.12),
            allow_interference=True,
            runner=runner,
        )
    sizes = [t["size"] for t in res["trials"]]
    assert sizes == pytest.approx([0.06, 0.18, 0.30])
    low, mid, tall = res["trials"]
    assert low["passed"] and low["interference"]["steps"] == 0
    assert mid["passed"] and mid["size"] > 1.5 * diameter
    assert not tall["passed"] and tall["outcome"] in ("stalled", "tipped")
    assert res["max_height_m"] == pytest.approx(0.18) and res["allow_interference"]
    touched = run_trial(Trial(ROCKY, "step", 0.18))
    assert not touched["passed"] and touched["outcome"] == "interference"
    assert {"body", "rocker_left", "rocker_right"} <= set(touched["interference"]["parts"])
    assert 0 < touched["interference"]["max_depth_m"] < 0.02  # a scrape over the edge, not a crash
    assert touched["interference"]["deepest_point"][2] == pytest.approx(
        0.18, abs=0.02
    )  # at the step's top edge


def test_the_thesis_traction_split_climbs_less_than_the_optimal_one():
    # The thesis's split (Eq. 3.13-3.15) shares the force by fixed fractions C_p, whatever each
    # wheel's normal force, so the lightly loaded front wheel against the face reaches its
    # friction limit while the others could push more; the optimal split loads every wheel to
    # the same traction ratio and gets over a 0.12 m step the thesis's split stalls at.
    opt = run_trial(Trial(ROCKY, "step", 0.12))
    thesis = run_trial(Trial(ROCKY, "step", 0.12, traction_law="thesis"))
    assert opt["passed"] and opt["traction_law"] == "optimal"
    assert not thesis["passed"] and thesis["outcome"] == "stalled" and thesis["traction_limit"] == "friction"


def test_a_crevasse_narrower_than_the_rim_is_crossed_at_any_depth():
    # A wheel whose tire bottoms after 1 cm has a rim of radius r - 0.01 = 0.0487 m: over a gap
    # of width w = 0.08 m < 2 (r - 0.01) it rests on both edges and dips by at most
    # r_rim - sqrt(r_rim^2 - w^2/4) = 0.021 m, so the bottom is never reached and every depth
    # is crossed: the search ends at the top of its range. The thesis's linear tire has no rim:
    # two edges carry it with at most 2 k_w max_d (r - d) sqrt(1 - (w/2d)^2) (7.5 N here) and a
    # wheel pressed harder is pushed through the slot: its bottom sinks below the edges by more
    # than a rim would let it (dip + travel), as the last assertion shows. (Whether that rover
    # then gets out again is left to the settle, which misses on many steps of such a run.)
    w, travel = 0.08, 0.01
    rim = ROCKY.r - travel
    dip = rim - np.sqrt(rim**2 - w**2 / 4)
    assert w < 2 * rim and dip < 0.025
    with Runner(jobs=2) as runner:
        res = climb_like(
            "crevasse",
            vehicle="rocky3_prototype",
            sets={"tire_travel": travel},
            width=w,
            spec=SearchSpec(0.05, 1.0, 0.475, 0.475),
            runner=runner,
        )
    sizes = [t["size"] for t in res["trials"]]
    assert sizes == pytest.approx([0.05, 0.525, 1.0])
    assert all(t["passed"] for t in res["trials"]), [t["outcome"] for t in res["trials"]]
    assert res["max_depth_m"] == pytest.approx(1.0)
    assert _deepest_dip(load_vehicle("rocky3_prototype"), 1.0, w) > 2 * (dip + travel)


def _deepest_dip(p, depth, w, max_time=60.0):
    """How far (m) a wheel's lowest point sinks below the edges of terrain V's crevasse while
    its centre is over it, driving across until every contact is past it."""
    terrain = load_terrain("terrain_V", height=depth, width=w)
    x0, x1 = terrain.scenario["main_feature_extent"]
    start = terrain.scenario["start"]
    top = float(terrain.height(x0 - 0.05, start["y"]))
    sim = Simulator(p, terrain, ControllerParams(max_time=max_time))
    sim.reset(start["x"], start["y"], 0.0, goal=(x1 + 0.6, start["y"]))
    deepest = 0.0
    while sim.status[0] == RUNNING and not np.all(sim.contact.point[0, :, 0] > x1 + 0.01):
        sim.step()
        c = sim.kin.wheel_centres[0]
        over = (c[:, 0] > x0) & (c[:, 0] < x1)
        if over.any():
            deepest = max(deepest, float((top - (c[over, 2] - p.r)).max()))
    return deepest


def _side_heights(p, pitch, bogie):
    """Axle heights (front, middle, rear) below the rocker pivot, m, written out from the link
    lengths (Fig. 2.9; angles nose down positive): independent of forward_kinematics."""
    rb = pitch + bogie
    z_q = -p.d1 * np.sin(pitch)  # bogie pivot
    return (
        z_q - p.a * np.sin(rb) - p.e * np.cos(rb),
        z_q + p.b * np.sin(rb) - p.e * np.cos(rb),
        p.d2 * np.sin(pitch) - p.e * np.cos(pitch),
    )


def test_crevasse_stances_hold_each_hanging_wheel_at_its_stop():
    proto = load_vehicle("rocky3_prototype")
    st = crevasse_stances(proto)
    for hang, (i, j, h) in {"front": (1, 2, 0), "middle": (0, 2, 1), "rear": (0, 1, 2)}.items():
        s = st[hang]
        z = _side_heights(proto, s["pitch_rad"], s["bogie_rad"])
        assert abs(s["bogie_rad"]) == pytest.approx(0.23)  # at a stop
        assert z[i] == pytest.approx(z[j], abs=1e-9)  # the supporting axles stand level
        assert s["drop_m"] == pytest.approx(z[i] - z[h], abs=1e-9) and s["drop_m"] > 0
        lo, hi = sorted(s["axles_x_m"])
        assert s["margin_m"] == pytest.approx(min(hi - s["cg_x_m"], s["cg_x_m"] - lo))
    # Worked by hand for the middle wheel (front and rear level, bogie at -0.23 rad): pitch
    # 0.0773 rad, the middle axle 0.0388 m below the others (docs/model.md Sec. 19: "one radius"
    # holds for a level rocker: (a + b) sin 0.23 = 0.058 m; the rocker turns as the pivot drops).
    assert st["middle"]["pitch_rad"] == pytest.approx(0.0773, abs=2e-4)
    assert st["middle"]["drop_m"] == pytest.approx(0.0388, abs=2e-4)
    # Rocky III with its front wheels hanging at the stop: the bogie turned 0.23 rad brings the
    # middle axle under the centre of gravity and past it (10 mm), so over a gap wider than the
    # tire and deeper than the 0.086 m drop it pitches forward; with the rear wheels hanging it
    # stands by 0.6 mm. At rest the centre of gravity is 5.5 mm behind the middle axle.
    assert st["front"]["stands_on"] == "middle+rear" and not st["front"]["stands"]
    assert st["front"]["margin_m"] == pytest.approx(-0.0103, abs=5e-4)
    assert st["middle"]["stands"] and st["rear"]["stands"] and not st["every_depth"]
    rest = st["rest"]
    assert rest["axles_x_m"]["middle"] - rest["cg_x_m"] == pytest.approx(0.0055, abs=5e-4)
    # At rest (all joints at zero) the axles and the centre of gravity by hand, from the body
    # centroid on the rocker pivot: axles at d1 + a, d1 - b, -d2; the centre of gravity from the
    # links' members (Appendix B layout; the body's own centroid is on the pivot).
    p, m = proto, mass_properties(proto)
    assert list(rest["axles_x_m"].values()) == pytest.approx([p.d1 + p.a, p.d1 - p.b, -p.d2], abs=1e-12)
    m_e, m_ab, m_d, m_w = m.member_e, m.member_ab, m.member_d, p.m_w
    m_bogie, m_rocker = 2 * m_w + 2 * m_e + m_ab, m_w + m_e + m_d
    x_bogie = (
        m_w * (p.a - p.b) + m_e * ((p.a - p.s / 2) - (p.b - p.s / 2)) + m_ab * (p.a - p.b) / 2
    ) / m_bogie
    x_rocker = (m_w * -p.d2 + m_e * -(p.d2 - p.s / 2) + m_d * (p.d1 - p.d2) / 2) / m_rocker
    x_cg = 2 * (m_bogie * (p.d1 + x_bogie) + m_rocker * x_rocker) / m.total
    assert rest["cg_x_m"] == pytest.approx(x_cg, abs=1e-9)
    # With stops of 1 rad (rocky3: "no stops") the linkage folds far enough that every stance
    # stands, each with its wheel far down (0.15-0.25 m, taller than any step the rover climbs).
    free = crevasse_stances(ROCKY)
    assert free["every_depth"] and min(free[k]["drop_m"] for k in ("front", "middle", "rear")) > 0.15


def test_a_crevasse_wider_than_the_tire_tips_the_rover_where_its_stance_fails():
    # Terrain V (0.15 m, wider than the 0.117 m tire, narrower than every axle spacing): at
    # 0.3 m, far below the front wheel's 0.086 m drop at the stop, nothing but the walls holds
    # the front of Rocky III (its front stance fails by 10 mm), and it goes down; 0.04 m deep,
    # above every drop, the wheels roll through the dip.
    proto = load_vehicle("rocky3_prototype")
    st = crevasse_stances(proto)
    assert not st["front"]["stands"] and st["front"]["drop_m"] < 0.3
    deep = run_trial(Trial(proto, "terrain_V", 0.3, max_time=60.0))
    assert not deep["passed"] and deep["outcome"] == "tipped" and deep["max_pitch_rad"] > 0.5  # pitched over
    shallow = run_trial(Trial(proto, "terrain_V", 0.04, max_time=60.0))
    assert shallow["passed"], shallow["outcome"]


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


@pytest.mark.slow
def test_serial_local_processes_and_a_dask_cluster_give_the_same_sweep():
    distributed = pytest.importorskip("distributed")
    grid = ["stops=0.4,1.0"]
    spec = SearchSpec(0.08, 0.08, 0.08, 0.08)  # one size: one trial per grid point
    with Runner(jobs=1) as r1:
        serial = sweep("climb", grid, spec=spec, runner=r1)
    with Runner(jobs=2) as r2:
        local = sweep("climb", grid, spec=spec, runner=r2)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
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


@pytest.mark.parametrize(
    "items, match",
    [
        (["nonsense=1,2"], "cannot be swept"),
        (["b="], "empty"),
        (["b=0.2:0.1:0.01"], "start <= stop"),
        (["b=0.1:0.2:0"], "step > 0"),
        (["soil=mud"], "rock or sand"),
        ([], "at least one"),
    ],
)
def test_bad_grids_are_refused(items, match):
    with pytest.raises(ParameterError, match=match):
        parse_grid(items)


@pytest.mark.slow
def test_bad_search_ranges_and_values_are_refused():
    with pytest.raises(ParameterError, match="start"):
        SearchSpec(0.3, 0.1, 0.05, 0.01)
    with pytest.raises(ParameterError, match="resolution"):
        SearchSpec(0.1, 0.3, 0.05, 0.1)
    with pytest.raises(ParameterError, match="b"):
        vehicle_with(ROCKY, {"b": -1.0})
    with pytest.raises(ParameterError, match="stops"):
        vehicle_with(ROCKY, {"stops": 0.0})
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "study", "sweep", "--grid", "wheel=1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "cannot be swept" in out.stderr
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "study", "climb", "--terrain", "flat"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "main feature" in out.stderr
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "study", "climb", "--terrain", "step", "--traction", "sideways"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "--traction" in out.stderr and "optimal" in out.stderr


@pytest.mark.slow
def test_the_study_command_line_takes_the_traction_split_and_the_interference_rule():
    import json

    one = [
        "--start",
        "0.18",
        "--stop",
        "0.18",
        "--step",
        "0.18",
        "--resolution",
        "0.18",
        "--jobs",
        "1",
        "--json",
    ]
    runs = {}
    for extra in ([], ["--allow-interference"], ["--traction", "thesis", "--allow-interference"]):
        out = subprocess.run(
            [str(BIN / "rocker_bogie"), "study", "climb", "--terrain", "step", *one, *extra],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert out.returncode == 0, out.stderr
        runs[" ".join(extra)] = json.loads(out.stdout)
    # 0.18 m: the optimal split gets the wheels up but the body scrapes the edge; the thesis's stalls
    assert runs[""]["trials"][0]["outcome"] == "interference" and runs[""]["traction_law"] == "optimal"
    assert runs["--allow-interference"]["trials"][0]["outcome"] == "passed"
    thesis = runs["--traction thesis --allow-interference"]
    assert thesis["traction_law"] == "thesis" and thesis["trials"][0]["outcome"] == "stalled"


def test_sweep_and_compare_write_their_tables_and_plots(tmp_path):
    from rocker_bogie_sim.studies.report import write_compare, write_sweep
    from rocker_bogie_sim.studies.runner import compare

    spec = SearchSpec(0.05, 0.05, 0.05, 0.05)
    with Runner(jobs=2) as runner:
        rows = sweep("climb", ["track=0.25,0.30"], spec=spec, runner=runner)
        files = write_sweep(rows, tmp_path / "sweep", "climb")
        cmp = compare(
            ["rocky3", "chottiner_1992_recommended"],
            terrains=["terrain_I"],
            soils=["rock"],
            spec=spec,
            runner=runner,
        )
    lines = (tmp_path / "sweep" / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("track,max_m,size_m,outcome") and len(lines) == 3
    assert all(Path(f).stat().st_size > 1000 for k, f in files.items() if k.endswith("png") or "vs" in k)
    (row,) = cmp["rows"]
    assert (
        row["max_rocky3"] == 0.05
        and row["max_chottiner_1992_recommended"] == 0.05
        and row["change_percent"] == 0.0
    )
    half = row["at_half_rocky3"]
    assert half["size"] == 0.025 and half["passed"] and 0 < half["efficiency"] <= 1
    assert (
        half["efficiency_with_soil_work"] == half["efficiency"]
    )  # on rock there is no rolling-resistance work
    out = write_compare(cmp, tmp_path / "cmp")
    md = Path(out["markdown"]).read_text()
    assert "| terrain_I | rock | height | 0.05 | 0.05 | 0.0 |" in md and "compare_max.png" in md
    assert Path(out["max_plot"]).stat().st_size > 1000


def _climb_terrain_i(vehicle, height, until_x=None):
    """Rocky III driven as a climb trial drives it up terrain I's ramp of ``height`` m (rock),
    to where wheel one's contact reaches ``until_x`` m or the run ends; the simulator."""
    terrain = load_terrain("terrain_I", height=height, soil="rock")
    s, x_end = terrain.scenario["start"], terrain.scenario["main_feature_extent"][1]
    ax = vehicle.nominal_axles_x
    goal = (min(terrain.bounds[1] - 0.05, x_end + max(ax) - min(ax) + 0.4), s["y"])
    sim = Simulator(vehicle, terrain, ControllerParams(max_time=150.0), batch=1)
    sim.reset(s["x"], s["y"], 0.0, goal=goal)
    sim.set_command(speed=0.05)
    while sim.status[0] == RUNNING:
        sim.step()
        if until_x is not None and sim.contact.point[0, 0, 0] >= until_x:
            break
    return sim


def test_the_bogie_stops_hang_the_front_wheels_off_the_ramp_top_and_the_rest_bind_on_the_face():
    """Why stops of +/- 0.23 rad cost Rocky III terrain I height (docs/model.md Sec. 19),
    worked at the pose where the 0.19 m climb fails. The middle and rear wheels stand on the
    43.4 degree face (0.19 m over 0.2 m) and its foot, the body pitched 34 degrees nose up;
    to put the front wheels on the top the bogies would have to turn to about 0.38 rad (the
    rover without stops does, there), so at the 0.23 rad stop they hang about 3 cm above it and
    carry nothing. The four loaded tires are all at mu = 0.8, and on a face steeper than
    atan(0.8) = 38.7 degrees a tire pushes back more than it can pull: each gives
    f_c (mu cos(lambda) - sin(lambda)) forward, -0.107 f_c at 43.4 degrees, +0.363 f_c for the
    rear one on the foot's 22 degrees. Their sum is zero: the rover is held, not climbing."""
    from rocker_bogie_sim.model.kinematics import Q_BOGIE_L, Q_BOGIE_R

    proto = load_vehicle("rocky3_prototype")
    sim = _climb_terrain_i(proto, 0.19)
    st = sim.state[0]
    assert STATUS[int(st.status)] == "stalled" and st.speed == 0.0
    assert st.q[Q_BOGIE_L] == pytest.approx(0.23, abs=1e-9) and st.q[Q_BOGIE_R] == pytest.approx(
        0.23, abs=1e-9
    )
    fc, lam, ft = st.contact.magnitude, st.contact.angle, st.traction.tractive
    assert fc[0] == 0.0 and fc[3] == 0.0  # the front wheels carry nothing ...
    assert np.all(st.contact.point[[0, 3], 2] > 0.19 + 0.02)  # ... hanging over the ramp's top
    loaded = [1, 2, 4, 5]
    assert ft[loaded] / fc[loaded] == pytest.approx(np.full(4, 0.8), rel=0.01)  # all at friction
    assert np.degrees(lam[[1, 2, 4]]) == pytest.approx(np.full(3, 43.4), abs=0.1)
    forward = fc[loaded] * (0.8 * np.cos(lam[loaded]) - np.sin(lam[loaded]))
    assert np.all(forward[:3] < 0) and forward[3] > 0
    assert abs(forward.sum()) < 0.02 * fc.sum()  # the tires together just hold the rover
    # the static balance: the ground's forces carry the weight (m_t g, N)
    kin = sim.kin_record[0]
    tangent = np.cos(lam)[:, None] * kin["heading"] + np.sin(lam)[:, None] * kin["up"]
    ground = (st.contact.force + ft[:, None] * tangent).sum(0)
    weight = mass_properties(proto).total * proto.g
    assert ground[2] == pytest.approx(weight, rel=0.01) and abs(ground[0]) < 0.01 * weight
    # without stops, at the same place, the bogies turn past 0.23 rad and the front wheels bear
    free = _climb_terrain_i(ROCKY, 0.19, until_x=float(st.contact.point[0, 0]))
    fs = free.state[0]
    assert fs.q[Q_BOGIE_L] > 0.33 and fs.q[Q_BOGIE_R] > 0.33
    assert np.all(fs.contact.magnitude[[0, 3]] > 1.0) and STATUS[int(fs.status)] == "running"
