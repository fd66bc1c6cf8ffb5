"""The autonomy loop's parts (model/autonomy.py) and the look-ahead from the rover's own state:
a promise holds the rover to a predicted track, remembered failures veto rays, the coarse
route goes around them, a run started from another rover's state goes on as that rover would,
and a lead starts the candidates where the rover takes its next ray."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model import mission
from rocker_bogie_sim.model.autonomy import AutonomyParams, Navigator
from rocker_bogie_sim.model.decisions import (
    CommandLink,
    Judgement,
    Observation,
    judgements_of,
    rover_seen,
    straight_ahead,
)
from rocker_bogie_sim.model.kinematics import configuration_from_pose, forward_kinematics
from rocker_bogie_sim.model.lookahead import Lead, LookaheadParams, evaluate_candidates
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.planner import PlannerParams, scan_rays
from rocker_bogie_sim.model.promises import Promise
from rocker_bogie_sim.model.recovery import FailureMemory, coarse_route
from rocker_bogie_sim.model.simulator import (
    RUNNING,
    STALLED,
    STATE_LAYOUT,
    Simulator,
    state_bytes,
    state_from_bytes,
)
from rocker_bogie_sim.model.terrain import load_terrain, random_terrain, specified_terrain, terrain_from_array

ROCKY = load_vehicle("rocky3")
FLAT = terrain_from_array(np.zeros((301, 301)), 0.02)  # 6 m x 6 m of flat rock


# -- the promise --------------------------------------------------------------------------------


def _straight_track():
    """A track along y = 1 from x = 0 to 1 m at 0.05 m/s, a point every second."""
    t = np.arange(0.0, 20.5, 1.0)
    return np.column_stack([t, 0.05 * t, np.ones_like(t)])


def test_a_rover_on_its_predicted_track_keeps_the_promise():
    p = Promise(_straight_track(), deviation=0.1, lag=5.0)
    for t in np.arange(0.0, 20.0, 0.5):
        why, dist, lag = p.check(t, (0.05 * t, 1.0 + 0.02))
        assert why == "" and dist == pytest.approx(0.02) and abs(lag) < 1e-9


def test_off_the_track_by_more_than_the_tolerance_breaks_it():
    p = Promise(_straight_track(), deviation=0.1, lag=5.0)
    assert p.check(5.0, (0.25, 1.05))[0] == ""
    why, dist, _ = p.check(6.0, (0.30, 1.15))
    assert why.startswith("off the predicted track by 0.150 m") and dist == pytest.approx(0.15)


def test_behind_the_track_by_more_than_the_lag_breaks_it():
    p = Promise(_straight_track(), deviation=0.1, lag=5.0)
    # at x = 0.3 m the track was there at t = 6 s: the rover is there at 11.5 s, 5.5 s late
    why, _, lag = p.check(11.5, (0.3, 1.0))
    assert lag == pytest.approx(5.5) and why.startswith("behind the predicted track by 5.5 s")


def test_a_delay_shifts_the_track_in_time():
    p = Promise(_straight_track(), deviation=0.1, lag=1.0, delay=3.0)  # set off 3 s late
    assert p.check(9.0, (0.3, 1.0)) == ("", 0.0, pytest.approx(0.0))


def test_past_the_tracks_end_nothing_more_is_promised():
    p = Promise(_straight_track(), deviation=0.1, lag=1.0)
    p.check(20.0, (1.0, 1.0))
    assert p.done and p.check(40.0, (1.5, 1.0))[0] == ""


def test_how_far_the_rover_is_from_passing_the_tracks_end():
    # the track ends at (1, 1) heading +x: the line across its end is x = 1, whatever y
    p = Promise(_straight_track(), deviation=0.1, lag=1.0)
    assert p.to_end((0.25, 1.3)) == pytest.approx(0.75) and p.to_end((1.2, 0.9)) == pytest.approx(-0.2)
    p.check(20.0, (1.0 - 1e-9, 1.0))
    assert not p.done  # not past the end while to_end > 0 ...
    p.check(20.0, (1.0 + 1e-9, 1.0))
    assert p.done  # ... and past it once to_end < 0
    # a track that ends standing still: its last segment has no length, so it is never done
    held = Promise(np.vstack([_straight_track(), [25.0, 1.0, 1.0]]), deviation=0.1, lag=1.0)
    assert held.to_end((2.0, 1.0)) == math.inf
    held.check(30.0, (1.0, 1.0))
    held.check(31.0, (2.0, 1.0))
    assert not held.done


def _measure_by_hand(tr: np.ndarray, k0: int, t: float, xy) -> tuple[float, float, int]:
    """Promise.measure's rule segment by segment, in plain Python: from segment k0 on, each
    segment's nearest point, the nearest so far kept (the first of equals), stopping at the
    first segment that ends more than 1 m plus the nearest distance past k0 and lies beyond
    the nearest one. Returns (distance, lag, the segment matched)."""
    best, best_k, best_u, run = math.inf, k0, 0.0, 0.0
    for k in range(k0, len(tr) - 1):
        a, d = tr[k, 1:], tr[k + 1, 1:] - tr[k, 1:]
        l2 = d[0] * d[0] + d[1] * d[1]
        u = 0.0 if l2 == 0.0 else min(max(((xy[0] - a[0]) * d[0] + (xy[1] - a[1]) * d[1]) / l2, 0.0), 1.0)
        dist = math.hypot(a[0] + u * d[0] - xy[0], a[1] + u * d[1] - xy[1])
        if dist < best:
            best, best_k, best_u = dist, k, u
        run += math.sqrt(l2)
        if run > 1.0 + best and k > best_k:
            break
    return best, t - (tr[best_k, 0] + best_u * (tr[best_k + 1, 0] - tr[best_k, 0])), best_k


def test_a_promise_matches_the_rover_on_its_track_as_the_rule_says_segment_by_segment():
    # long tracks (the scan goes a window of segments at a time), with zero-length segments, and
    # the rover near, far off and behind them
    rng = np.random.default_rng(3)
    for trial in range(40):
        T = int(rng.integers(2, 900))
        ang = np.cumsum(rng.normal(0.0, 0.02, T))
        tr = np.column_stack(
            [0.05 * np.arange(T), np.cumsum(0.0025 * np.cos(ang)), np.cumsum(0.0025 * np.sin(ang))]
        )
        tr[T // 3 : T // 3 + 4, 1:] = tr[T // 3, 1:]
        p = Promise(tr, 0.1, 5.0)
        for step in range(30):
            i = min(T - 1, step * T // 25)
            xy = tr[i, 1:] + rng.normal(0.0, 0.05, 2) * (10.0 if step % 7 == 0 else 1.0)
            t = float(tr[i, 0] + rng.normal(0.0, 1.0))
            dist, lag, k = _measure_by_hand(tr, p.k, t, xy)
            assert p.measure(t, xy) == pytest.approx((dist, lag), abs=1e-12)
            assert p.k == k, (trial, step)
            # a second look from the same place (the navigator's next one in the control step)
            # reuses the first's figures: it is a fresh measure from the new match, to the bit
            fresh = Promise(tr, 0.1, 5.0)
            fresh.k, fresh.done = p.k, p.done
            assert p.measure(t + 0.5, xy) == fresh.measure(t + 0.5, xy)
            assert (p.k, p.done) == (fresh.k, fresh.done), (trial, step)


def test_a_promise_needs_a_finite_track():
    with pytest.raises(ParameterError, match="track"):
        Promise(np.array([[0.0, np.nan, 1.0]]), 0.1, 1.0)


# -- memory and the coarse route -------------------------------------------------------------------


def _scan(origin, toward):
    prm = PlannerParams()
    return scan_rays(FLAT, np.asarray(origin, float), np.asarray(toward, float), prm, ROCKY.track)


def test_remembered_failures_veto_the_rays_that_pass_them_and_no_others():
    mem = FailureMemory(0.25)
    mem.add((2.5, 2.0), "stalled")
    scan = _scan((1.0, 2.0), (5.0, 2.0))
    veto = mem.veto(scan)
    for k, h in enumerate(scan.heading):
        # a ray within 0.25 m of (2.5, 2.0) at 1.5 m out turns less than asin(0.25 / 1.5)
        passes = abs(math.sin(h)) * 1.5 < 0.25 and math.cos(h) > 0
        far_off = abs(math.sin(h)) * 1.5 > 0.3
        if passes:
            assert veto[k].startswith("remembered stalled at (2.50, 2.00)"), (math.degrees(h), veto[k])
        if far_off:
            assert veto[k] == "", (math.degrees(h), veto[k])


def test_a_failure_where_the_rover_stands_vetoes_nothing():
    """The rover is there now: only what lies beyond memory_radius from its place counts."""
    mem = FailureMemory(0.25)
    mem.add((1.05, 2.0), "broken promise")
    assert not any(mem.veto(_scan((1.0, 2.0), (5.0, 2.0))))


def test_the_coarse_route_goes_around_a_remembered_failure():
    start, goal, blocked = (1.0, 3.0), (5.0, 3.0), (3.0, 3.0)
    straight = coarse_route(FLAT, start, goal, 0.2, 5.0)
    assert straight is not None
    assert np.hypot(*np.diff(straight, axis=0).T).sum() == pytest.approx(4.0, abs=0.01)
    around = coarse_route(FLAT, start, goal, 0.2, 5.0, [blocked], 0.5)
    assert around is not None
    assert np.min(np.hypot(*(around - blocked).T)) > 0.5
    assert np.allclose(around[0], start, atol=0.11) and np.allclose(around[-1], goal, atol=0.11)


def test_no_route_through_a_wall_of_failures():
    barrier = [(3.0, y) for y in np.arange(0.0, 6.01, 0.2)]  # failures across the whole map
    assert coarse_route(FLAT, (1.0, 3.0), (5.0, 3.0), 0.2, 5.0, barrier, 0.3) is None


def _route_by_hand(terrain, start, goal, resolution, slope_weight, blocked, blocked_radius):
    """coarse_route's Dijkstra written plainly over the grid's arrays."""
    import heapq

    x0, x1, y0, y1 = terrain.bounds
    nx = max(2, int(math.floor((x1 - x0) / resolution)) + 1)
    ny = max(2, int(math.floor((y1 - y0) / resolution)) + 1)
    xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    slope = np.asarray(terrain.height_and_slope(X.ravel(), Y.ravel())[1], float).reshape(nx, ny)
    slope = np.where(np.isfinite(slope), slope, 10.0)
    free = np.ones((nx, ny), bool)
    for bx, by in blocked:
        free &= np.hypot(X - bx, Y - by) > blocked_radius

    def cell(p):
        return (
            int(np.clip(round((p[0] - x0) / (xs[1] - xs[0])), 0, nx - 1)),
            int(np.clip(round((p[1] - y0) / (ys[1] - ys[0])), 0, ny - 1)),
        )

    s, g = cell(start), cell(goal)
    free[s] = free[g] = True
    dist = np.full((nx, ny), np.inf)
    prev = -np.ones((nx, ny, 2), int)
    dist[s] = 0.0
    heap = [(0.0, s)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        if (i, j) == g:
            break
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di or dj) and 0 <= a < nx and 0 <= b < ny and free[a, b]:
                    L = math.hypot(di * (xs[1] - xs[0]), dj * (ys[1] - ys[0]))
                    nd = d + L * (1.0 + slope_weight * max(slope[i, j], slope[a, b]))
                    if nd < dist[a, b]:
                        dist[a, b], prev[a, b] = nd, (i, j)
                        heapq.heappush(heap, (nd, (a, b)))
    if not math.isfinite(dist[g]):
        return None
    path = [g]
    while path[-1] != s:
        path.append(tuple(prev[path[-1]]))
    return np.array([(xs[i], ys[j]) for i, j in reversed(path)])


def test_the_coarse_route_is_the_plain_dijkstra_to_the_last_bit():
    rng = np.random.default_rng(5)
    for trial in range(6):
        terrain = random_terrain(8.0, 0.1, 0.05, trial, rock_fraction=0.3)
        for _ in range(3):  # the same terrain again: its grid is kept
            start, goal = rng.uniform(0.3, 7.7, 2), rng.uniform(0.3, 7.7, 2)
            blocked = [tuple(p) for p in rng.uniform(0.0, 8.0, (int(rng.integers(0, 60)), 2))]
            blocked += [tuple(start + rng.normal(0.0, 0.4, 2)) for _ in range(10)]
            radius = float(rng.choice([0.0, 0.25, 0.6]))
            want = _route_by_hand(terrain, start, goal, 0.2, 5.0, blocked, radius)
            got = coarse_route(terrain, start, goal, 0.2, 5.0, blocked, radius)
            assert (want is None) == (got is None), trial
            if want is not None:
                assert got.shape == want.shape and got.tobytes() == want.tobytes(), trial


def test_autonomy_parameters_name_the_field_and_range():
    with pytest.raises(ParameterError, match="promise_deviation"):
        AutonomyParams(promise_deviation=-1.0)
    with pytest.raises(ParameterError, match="recovery_views_deg"):
        AutonomyParams(recovery_views_deg=(90.0, 400.0))


# -- a run from another rover's state --------------------------------------------------------------


def _driving(terrain, seconds, x=1.0, y=3.0, yaw=0.0):
    sim = Simulator(ROCKY, terrain, ControllerParams().replace(arrive_radius=0.0), batch=1)
    sim.reset(x, y, yaw)
    sim.set_destination(np.array([x + 4.0 * math.cos(yaw), y + 4.0 * math.sin(yaw) + 0.3]))
    sim.set_command(speed=0.05)
    sim.step_until(seconds)
    return sim


def test_a_run_started_from_a_moving_rovers_state_goes_on_as_that_rover():
    """Same pose and distance 10 s on: no second start-up push (Eq. 3.12 is the drive's)."""
    terrain = load_terrain("mars_random")
    a = _driving(terrain, 10.0, 1.7, 2.5, 0.3)
    b = Simulator(ROCKY, terrain, ControllerParams().replace(arrive_radius=0.0), batch=1)
    b.start_from(a.state[0].copy())
    assert b.time[0] == 0.0 and b.totals.distance[0] == 0.0
    d0 = float(a.totals.distance[0])
    a.step_until(20.0)
    b.step_until(10.0)
    assert float(b.totals.distance[0]) == pytest.approx(float(a.totals.distance[0]) - d0, abs=1e-3)
    assert np.allclose(b.state.q[0, :3], a.state.q[0, :3], atol=1e-3)
    assert float(b.state.speed[0]) == pytest.approx(float(a.state.speed[0]), abs=1e-3)


def test_the_state_goes_over_the_wire_and_back():
    a = _driving(FLAT, 3.0)
    data = state_bytes(a.state[0])
    back = state_from_bytes(data, STATE_LAYOUT)
    assert back.tobytes() == a.state[0].tobytes()
    with pytest.raises(ParameterError, match="layout"):
        state_from_bytes(data, "ROVER_T/another")
    with pytest.raises(ParameterError, match="bytes"):
        state_from_bytes(data[:-8], STATE_LAYOUT)


def test_a_stalled_rover_drives_again_once_unstalled():
    # seed 2 of mars_random's Eq. 2.1 inputs: the straight drive to mars_random's goal stalls
    terrain = random_terrain(10.0, 0.1, 0.05, 2)
    sim = Simulator(ROCKY, terrain, ControllerParams().replace(arrive_radius=0.0), batch=1)
    sim.reset(1.617, 2.5, 0.0)
    sim.set_destination(np.array([4.9, 2.625]))
    sim.set_command(speed=0.05)
    sim.step_until(600.0)
    assert sim.status[0] == STALLED, sim.status
    sim.unstall()
    assert sim.status[0] == RUNNING
    sim.step()
    assert sim.status[0] == RUNNING


# -- the lead ------------------------------------------------------------------------------------


def test_with_a_lead_the_candidates_start_where_the_rover_takes_its_next_ray():
    """The lead is the rover's own drive: the candidates start from the very state the rover
    has at the first control step (0.1 s) with wheel one within 0.3 m of its aim point."""
    ctrl = ControllerParams().replace(arrive_radius=0.0)
    a = _driving(FLAT, 5.0, 1.0, 3.0, 0.0)
    start_state = a.state[0].copy()
    cg = a.state.q[0, :2].copy()
    aim = (3.0, 3.0)
    lead = Lead(aim, aim, 0.3, period=0.1, phase=0.0)
    targets = np.array([[4.8, 3.0], [4.4, 4.2], [4.4, 1.8]])
    a.set_destination(np.array(aim))
    res = evaluate_candidates(
        ROCKY,
        FLAT,
        (cg[0], cg[1], 0.0),
        targets,
        LookaheadParams(joint_tolerance=0.01),
        ctrl,
        lead=lead,
        initial=start_state,
    )
    # the rover itself, looked at every 0.1 s
    t = 5.0
    while math.hypot(*(a.kin.wheel_centres[0, 0, :2] - aim)) > 0.3:
        t = round(t + 0.1, 9)
        a.step_until(t)
    for v in res.verdicts:
        assert v.ok and not v.lead_failed, v.summary()
        assert np.allclose(v.path[0], a.state.q[0, :2], atol=1e-9), (v.path[0], a.state.q[0, :2])
        assert v.path_time[0] == pytest.approx(v.lead_time) and v.lead_time == pytest.approx(t - 5.0)
    # no second start-up push: the lead went at the rover's 0.05 m/s
    assert float(np.hypot(*(res.verdicts[0].path[0] - cg))) / res.verdicts[0].lead_time == pytest.approx(
        0.05, rel=0.02
    )
    js = judgements_of(res.verdicts, 5.0)
    assert js[0].track[0, 0] == pytest.approx(5.0 + res.verdicts[0].lead_time)


def test_the_straight_drive_at_a_near_goal_is_judged_and_taken():
    nav = Navigator(FLAT, PlannerParams(), ROCKY.track, AutonomyParams(direct_goal_distance=4.0))
    nav.set_goal((4.5, 3.0))
    req = nav.update(Observation(0.0, (1.0, 3.0), (1.2, 3.0), 0.0, 0.0)).request
    assert len(req.targets) == 20 and tuple(req.targets[-1]) == (4.5, 3.0)
    track = np.column_stack([np.arange(0.0, 71.0), 1.0 + 0.05 * np.arange(0.0, 71.0), np.full(71, 3.0)])
    nav.answer(req.key, [Judgement(False, "stalled")] * 19 + [Judgement(True, "ok", track)])
    act = nav.update(Observation(0.1, (1.0, 3.0), (1.2, 3.0), 0.0, 0.0))
    assert act.status[0] == "following" and "straight drive to the goal" in act.status[1]
    assert act.aim == (4.5, 3.0)
    # judged unsafe: a ray instead
    nav.set_goal((4.5, 3.0))
    req = nav.update(Observation(0.0, (1.0, 3.0), (1.2, 3.0), 0.0, 0.0)).request
    nav.answer(req.key, [Judgement(True, "ok", track)] * 19 + [Judgement(False, "stalled")])
    act = nav.update(Observation(0.1, (1.0, 3.0), (1.2, 3.0), 0.0, 0.0))
    assert act.status[0] == "following" and act.status[1].startswith("ray")


def test_the_navigator_takes_its_next_ray_from_the_replan_answer_without_stopping():
    nav = Navigator(FLAT, PlannerParams(), ROCKY.track, AutonomyParams(direct_goal_distance=0.0))
    nav.set_goal((5.0, 3.0))
    obs = Observation(0.0, (1.0, 3.0), (1.2, 3.0), 0.0, 0.0)
    act = nav.update(obs)
    req = act.request
    assert req is not None and req.blocking and req.lead is None
    track = np.column_stack([np.arange(0.0, 41.0), 1.0 + 0.05 * np.arange(0.0, 41.0), np.full(41, 3.0)])
    nav.answer(req.key, [Judgement(True, "ok", track)] * len(req.targets))
    act = nav.update(Observation(0.1, (1.0, 3.0), (1.2, 3.0), 0.0, 0.0))
    assert act.status[0] == "following" and act.aim is not None and act.speed > 0
    aim = nav.planner.aim.copy()
    # drive along the track until the look-ahead of the next leg is asked for, with a lead
    t, lead_req = 0.1, None
    while lead_req is None and t < 40:
        t = round(t + 0.1, 9)
        x = 1.0 + 0.05 * (t - 0.1)
        act = nav.update(Observation(t, (x, 3.0), (x + 0.2, 3.0), 0.0, 0.05))
        lead_req = act.request
    assert lead_req is not None and not lead_req.blocking
    assert lead_req.lead.point == pytest.approx(tuple(aim)) and lead_req.lead.radius == 0.3
    assert lead_req.lead.period == pytest.approx(0.1)
    assert 0.3 < math.hypot(*(aim - (x + 0.2, 3.0))) <= 0.3 + 0.3 + 0.01
    # the answer's tracks begin where the centre of gravity is at the re-plan: wheel one 0.3 m
    # from its aim
    x0 = aim[0] - math.sqrt(0.3**2 - (aim[1] - 3.0) ** 2) - 0.2
    ahead = np.column_stack([t + np.arange(0.0, 41.0), x0 + 0.05 * np.arange(0.0, 41.0), np.full(41, 3.0)])
    nav.answer(lead_req.key, [Judgement(True, "ok", ahead)] * len(lead_req.targets))
    # at the re-plan point: a new ray, no stop
    while nav.plans < 2 and t < 60:
        t = round(t + 0.1, 9)
        x = 1.0 + 0.05 * (t - 0.1)
        act = nav.update(Observation(t, (x, 3.0), (x + 0.2, 3.0), 0.0, 0.05))
        assert act.aim is not None and act.speed > 0, act
    assert nav.plans == 2 and nav.promises[0].outcome == "kept"


# -- judged from rest against entered at speed ---------------------------------------------------------


def _corridor():
    """Flat rock with a corridor 0.9 m wide between two 0.3 m walls for x < 2.3 m, and a 0.3 m
    post at (2.5, 3.5) just past the corridor's left end."""
    wall = 0.3
    spec = {
        "size": [6.0, 6.0],
        "resolution": 0.02,
        "soil": "rock",
        "features": [
            {"type": "step", "x": 0.0, "height": wall, "y_min": 3.45, "y_max": 6.0},
            {"type": "step", "x": 2.3, "height": -wall, "y_min": 3.45, "y_max": 6.0},
            {"type": "step", "x": 0.0, "height": wall, "y_min": 0.0, "y_max": 2.55},
            {"type": "step", "x": 2.3, "height": -wall, "y_min": 0.0, "y_max": 2.55},
            {"type": "mound", "x": 2.5, "y": 3.5, "height": 0.3, "radius": 0.15},
        ],
    }
    return specified_terrain(spec, name="corridor")


def test_the_planner_chooses_by_the_drive_entered_at_speed_not_by_one_from_rest(monkeypatch):
    """Out of the corridor toward (4.0, 4.6): at the look-ahead of plan 2, the best ray judged from
    rest at the rover's pose (the old way) passes, but entered from the re-plan point, moving, the
    rover swings into the corridor's end (interference); the planner takes the best ray judged
    the latter way, and the mission arrives with every promise kept."""
    terrain = _corridor()
    calls, taken = [], []
    real = mission.evaluate_candidates

    def recording(*a, **k):
        res = real(*a, **k)
        calls.append((a, k, res))
        return res

    monkeypatch.setattr(mission, "evaluate_candidates", recording)
    out = mission.run_mission(
        ROCKY,
        terrain,
        (0.6, 3.0, 0.0),
        (4.0, 4.6),
        params=AutonomyParams(direct_goal_distance=0.0),
        on_step=lambda t, obs, act: taken.append(act.taken) if act.taken is not None else None,
        max_time=400.0,
    )
    assert out["outcome"] == "arrived" and out["promises_broken"] == 0, out
    args, kw, at_speed = calls[1]
    assert kw["lead"] is not None and kw["initial"] is not None  # plan 2's, asked while driving
    scan, k, _ = taken[1]
    from_rest = evaluate_candidates(*args[:6])  # the same candidates from rest at the same pose
    safe_rest = np.array([v.ok for v in from_rest.verdicts]) & scan.on_map
    safe_speed = np.array([v.ok for v in at_speed.verdicts]) & scan.on_map
    k_rest, k_speed = scan.best(safe_rest), scan.best(safe_speed)
    assert k_rest != k_speed
    assert from_rest.verdicts[k_rest].ok and at_speed.verdicts[k_rest].reason == "interference"
    assert k == k_speed  # the planner took the ray judged from where and how it takes it


def test_the_rover_is_seen_as_its_forward_kinematics_has_it_to_the_last_bit():
    """rover_seen takes a short way to configuration_from_pose's forward kinematics."""
    rng = np.random.default_rng(4)
    for k in range(300):
        position = rng.uniform(-10.0, 10.0, 3)
        quaternion = rng.normal(size=4) * (1.0 if k % 2 else 1.0 / np.linalg.norm(rng.normal(size=4)))
        rocker, bogie_left, bogie_right = rng.uniform(-0.6, 0.6, 3)
        cfg = configuration_from_pose(
            position, quaternion, rocker=rocker, bogie_left=bogie_left, bogie_right=bogie_right
        )
        w1 = forward_kinematics(ROCKY, cfg).wheel_centres[0, :2]
        want = ((position[0], position[1]), (w1[0], w1[1]), float(cfg.yaw))
        assert rover_seen(ROCKY, position, quaternion, rocker, bogie_left, bogie_right) == want


def test_a_changed_command_goes_out_at_once_an_unchanged_one_never_again():
    """In lockstep the planner holds its command (the simulator's watchdog does not age it), so
    an unchanged command is not sent again, however long it stands."""
    link = CommandLink()
    assert link.send((0.05, 1.0, 2.0), 0.0)
    assert not link.send((0.05, 1.0, 2.0), 0.1)
    assert not link.send((0.05, 1.0, 2.0), 600.0)
    assert link.last == ((0.05, 1.0, 2.0), 0.0)
    assert link.send((0.05, 1.0, 2.1), 600.05)  # changed: at once
    assert link.last == ((0.05, 1.0, 2.1), 600.05)
    assert not link.send((0.05, 1.0, 2.1), 601.0)
    assert link.send((0.05, 1.0, 2.0), 601.1)  # back to the first: a change too


def test_a_rover_facing_the_map_edge_waits_for_its_plan_as_the_node_would():
    """Before the first plan the rover is held toward a point 1 m straight ahead of wheel one;
    facing the map's edge from closer than that, the point is off the map: the simulator node
    refuses that command, and run_mission likewise leaves the rover at rest (it used to raise)."""
    terrain = load_terrain("flat")
    x0 = terrain.bounds[0]
    start, goal = (x0 + 0.9, 2.5, math.pi), (x0 + 3.0, 2.5)
    seen, acts = [], []

    def on_step(t, obs, act):
        seen.append(obs)
        acts.append(act)

    out = mission.run_mission(ROCKY, terrain, start, goal, max_time=60.0, on_step=on_step)
    assert seen[0].yaw == pytest.approx(math.pi) and acts[0].aim is None  # held before the plan
    ahead = straight_ahead(seen[0].wheel_one, seen[0].yaw)
    assert not terrain.contains(*ahead)  # the hold's point was off the map
    # the plan turns it round to the goal behind it, 2.1 m off
    assert out["outcome"] == "arrived" and out["plans"] == 1, out
