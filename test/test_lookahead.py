"""Traversability look-ahead: batched runs along candidates, verdicts, and the cost grid."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.lookahead import LookaheadParams, cost_grid, evaluate_candidates
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.terrain import load_terrain

ROCKY = load_vehicle("rocky3")


@pytest.fixture(scope="module")
def tipping():
    """hill_one_side at 0.2 m: driving straight puts the left wheels up a ramp and tips the
    rover over to the right (its frame meets the ramp on the way: interference allowed, so the
    tip is what ends it); turning right (away from the ramp) stays on flat ground."""
    t = load_terrain("hill_one_side", height=0.2)
    targets = np.array([[4.2, 2.5], [3.0, 1.2]])
    return t, evaluate_candidates(
        ROCKY,
        t,
        (1.8, 2.5, 0.0),
        targets,
        LookaheadParams(max_roll=1.6, max_pitch=1.6, allow_side_lift=True, allow_interference=True),
    )


def test_a_candidate_that_tips_is_rejected_and_a_flat_one_accepted(tipping):
    _, res = tipping
    over, away = res.verdicts
    assert not over.ok and over.reason == "tipped", over.summary()
    # It falls over the plateau's edge before its left wheels are all up (that stance would
    # roll it asin(0.2 m / track) = 0.93 rad): its centre of gravity leaves the support first.
    assert 0.7 < over.max_roll < math.asin(0.2 / (2 * ROCKY.half_track))
    assert away.ok and away.reason == "ok", away.summary()
    assert away.final_distance < 0.3
    assert away.max_roll < 0.05
    assert away.energy > 0 and away.time > 0
    assert away.steering_max[0] > 0.1  # it had to steer to turn right


def test_candidates_at_once_equal_one_at_a_time(tipping):
    t, res = tipping
    single = evaluate_candidates(
        ROCKY,
        t,
        (1.8, 2.5, 0.0),
        [[3.0, 1.2]],
        LookaheadParams(max_roll=1.6, max_pitch=1.6, allow_side_lift=True, allow_interference=True),
    )
    a, b = res.verdicts[1], single.verdicts[0]
    assert (a.reason, a.time, a.energy) == (b.reason, b.time, b.energy)
    assert np.array_equal(a.path, b.path)


def test_a_candidate_gets_the_verdict_alone_that_it_gets_among_others():
    # Candidates are judged on the map cropped to their window, which depends on the others.
    # On mars_random from (7, 6.5, 2.5) at 0.2 s steps candidate 2 of 64 is marginal: on a
    # window whose origin was shifted (positions in a cell off in the last bit) it was ok
    # judged alone (31.0 s) and stalled among the 64 (25.1 s). Crops keep the map's lattice.
    terrain = load_terrain("mars_random")
    heading = 2.5 + np.radians(np.linspace(-60.0, 60.0, 64))
    targets = np.stack([7.0 + 2.0 * np.cos(heading), 6.5 + 2.0 * np.sin(heading)], -1)
    coarse = ControllerParams(dt=0.2)
    fan = evaluate_candidates(ROCKY, terrain, (7.0, 6.5, 2.5), targets, controller=coarse, threads=2)
    for k in (2, 24, 50):
        one = evaluate_candidates(
            ROCKY, terrain, (7.0, 6.5, 2.5), targets[k : k + 1], controller=coarse, threads=1
        ).verdicts[0]
        a = fan.verdicts[k]
        assert (a.reason, a.time, a.energy) == (one.reason, one.time, one.energy), k
        assert np.array_equal(a.path, one.path), k


def test_limits_reject_with_their_own_reason():
    t = load_terrain("hill_one_side", height=0.2)
    res = evaluate_candidates(ROCKY, t, (1.8, 2.5, 0.0), [[4.2, 2.5]], LookaheadParams(max_roll=0.2))
    v = res.verdicts[0]
    assert v.reason in ("roll_limit", "side_lift") and not v.ok
    assert v.fail_at is not None and v.fail_at[0] > 2.3  # at the ramp, not before
    # and the run stopped there: much shorter than the run to the tip-over
    assert v.time < 25.0


def test_flat_ground_passes_and_a_target_off_the_map_is_beyond_the_horizon():
    t = load_terrain("flat")
    res = evaluate_candidates(ROCKY, t, (1.5, 2.5, 0.0), [[3.0, 2.5], [9.0, 2.5]])
    ok, off = res.verdicts
    assert ok.ok and ok.max_roll < 1e-3 and ok.max_pitch < 1e-2
    assert not off.ok and off.reason == "beyond_horizon" and off.path.size == 0
    # the look-ahead saw only the terrain around start and targets (plus the margin)
    x0, x1, y0, y1 = res.window
    assert x1 <= 3.0 + 1.0 + t.resolution + 1e-9 and x0 >= 0.0


def test_a_straight_run_on_flat_ground_takes_the_time_the_drive_law_gives():
    # Wheel one (front left) starts at x = 1.5 + d1 + a = 1.783 m and is driven straight at a
    # point 3.0 m along its own line; the run ends when it is within arrive_radius (0.3 m):
    # 0.917 m of travel. From rest the traction law accelerates at 0.05 m/s^2 for a second
    # (0.025 m) and then holds 0.05 m/s: 1 + 0.892 / 0.05 = 18.84 s, to a step (0.05 s).
    t = load_terrain("flat")
    w1_y = 2.5 + ROCKY.half_track
    res = evaluate_candidates(ROCKY, t, (1.5, 2.5, 0.0), [[3.0, w1_y]], controller=ControllerParams())
    v = res.verdicts[0]
    travel = 3.0 - 0.3 - (1.5 + ROCKY.d1 + ROCKY.a)
    assert v.ok and v.final_distance == pytest.approx(0.3, abs=0.0026)  # within one step's travel
    assert v.distance == pytest.approx(travel, abs=0.003)
    assert v.time == pytest.approx(1.0 + (travel - 0.025) / 0.05, abs=0.06)


def test_cost_grid_marks_failures_lethal_and_unvisited_unknown(tipping):
    _, res = tipping
    grid, origin = cost_grid(res, 0.1, 0.125)
    assert grid.dtype == np.int8
    assert (grid == -1).any() and (grid == 100).any()
    over = res.verdicts[0]
    j = int((over.fail_at[1] - origin[1]) / 0.1)
    i = int((over.fail_at[0] - origin[0]) / 0.1)
    assert grid[j, i] == 100
    away = res.verdicts[1]
    mid = away.path[len(away.path) // 2]
    assert 0 <= grid[int((mid[1] - origin[1]) / 0.1), int((mid[0] - origin[0]) / 0.1)] < 20
    with pytest.raises(ParameterError, match="resolution"):
        cost_grid(res, 0.0, 0.1)


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_roll", -0.1),
        ("max_time", math.nan),
        ("speed", 9.0),
        ("allow_side_lift", "yes"),
        ("joint_tolerance", 0.0),
        ("joint_tolerance", 2.0),
    ],
)
def test_bad_limits_name_the_field(field, value):
    with pytest.raises(ParameterError, match=field):
        LookaheadParams(**{field: value})


def test_bad_candidates_and_start_are_refused():
    t = load_terrain("flat")
    with pytest.raises(ParameterError, match="targets"):
        evaluate_candidates(ROCKY, t, (1.5, 2.5, 0.0), np.zeros((0, 2)))
    with pytest.raises(ParameterError, match="targets"):
        evaluate_candidates(ROCKY, t, (1.5, 2.5, 0.0), [[math.nan, 1.0]])
    with pytest.raises(ParameterError, match="start"):
        evaluate_candidates(ROCKY, t, (11.5, 2.5, 0.0), [[3.0, 2.5]])


def test_a_rover_at_rest_against_a_wall_is_stalled_without_waiting_out_the_stall_time():
    # A 0.3 m wall (above the 0.06 m the thesis's traction law climbs): the rover comes to rest
    # against it with its traction at the friction limit. With the early stall the verdict is
    # the same but the run ends rest_stall_time (1 s) after it came to rest, not stall_time
    # (10 s) after its last progress of stall_distance.
    from rocker_bogie_sim.model.terrain import specified_terrain

    wall = specified_terrain(
        {"resolution": 0.01, "features": [{"type": "step", "x": 2.2, "height": 0.3}]}, name="wall"
    )
    start, target, ctrl = (1.7, 2.5, 0.0), [[3.5, 2.5]], ControllerParams(traction_law="thesis")
    early, late = (
        evaluate_candidates(
            ROCKY,
            wall,
            start,
            target,
            LookaheadParams(rest_stall_time=rest, stall_rests=0.0, max_pitch=1.6),
            ctrl,
        ).verdicts[0]
        for rest in (1.0, 0.0)
    )
    # Simulated time and distance travelled (s, m), not wall-clock time: the early stall ends
    # the run sooner in the simulation, with the rover at rest against the same face.
    assert early.reason == late.reason == "stalled"
    assert early.time < late.time - 1.0
    assert early.distance == pytest.approx(late.distance, abs=1e-3)


def test_a_rover_rocking_against_a_rock_is_stalled_after_stall_rests_stops():
    # On mars_random from (7, 6.5) heading 2.5 rad, the candidate 2 m away at 2.5 - 12.4 deg:
    # the rover meets a rock it cannot climb at about (6.79, 6.72) and rocks against it, pushing
    # up, rolling back (to 10 cm/s) and pushing again, never at rest for rest_stall_time. After
    # two such stops without progress (the default) it is stalled at the same rock, about 9 s
    # sooner than by the controller's stall_time (measured: 8.2 s against 17.1 s). The rocking
    # is that of rovers settled to the controller's 0.01 N m; at the look-ahead's coarser
    # 0.1 N m this rover rocks less and the saving is smaller (measured: 7.5 s against 10.9 s).
    terrain = load_terrain("mars_random")
    heading = 2.5 + np.radians(np.linspace(-60.0, 60.0, 64)[24])
    target = [[7.0 + 2.0 * np.cos(heading), 6.5 + 2.0 * np.sin(heading)]]
    soon, late = (
        evaluate_candidates(
            ROCKY, terrain, (7.0, 6.5, 2.5), target, LookaheadParams(stall_rests=n, joint_tolerance=0.01)
        ).verdicts[0]
        for n in (LookaheadParams().stall_rests, 0.0)
    )
    assert soon.reason == late.reason == "stalled"
    assert soon.time < late.time - 5.0
    assert np.hypot(*(soon.fail_at - late.fail_at)) < 5e-3  # stalled at the same rock


@pytest.mark.parametrize("height, fine_reason", [(0.15, "ok"), (0.18, "interference")])
def test_coarse_look_ahead_steps_retake_the_abrupt_ones_and_judge_as_fine_steps(height, fine_reason):
    # A step straight ahead. At 0.4 s steps (2 cm of travel each) the front wheels meet its face
    # within one step: without refinement the rover rolls past the limit at a 0.15 m step that
    # fine steps climb cleanly, and at a 0.18 m one where fine steps see the body touch the
    # edge first (at 0.16 m coarse steps scrape the face at a 0.01 N m settle tolerance and
    # climb it at 0.1 N m: a chance outcome, so not the case tested). Retaking the steps that
    # changed a contact force abruptly at 0.05 s gives the verdict of 0.05 s steps throughout,
    # for a fraction of their steps.
    from rocker_bogie_sim.model.terrain import specified_terrain

    step = specified_terrain(
        {"resolution": 0.01, "features": [{"type": "step", "x": 2.2, "height": height}]}, name="step"
    )

    def judge(dt, refine):
        return evaluate_candidates(
            ROCKY,
            step,
            (1.7, 2.5, 0.0),
            [[3.5, 2.5]],
            LookaheadParams(refine_step=refine, max_pitch=1.6),
            ControllerParams(dt=dt),
        )

    fine, coarse, refined = judge(0.05, 0.0), judge(0.4, 0.0), judge(0.4, 0.05)
    assert fine.verdicts[0].reason == fine_reason
    assert coarse.verdicts[0].reason != fine_reason  # measured: roll_limit, roll_limit
    assert refined.verdicts[0].reason == fine_reason
    assert coarse.refined_steps == 0 < refined.refined_steps
    assert refined.rover_steps < 0.5 * fine.rover_steps


def test_refined_candidates_at_once_equal_one_at_a_time(tipping):
    t, _ = tipping
    prm = LookaheadParams(max_roll=1.6, max_pitch=1.6, allow_side_lift=True, allow_interference=True)
    coarse = ControllerParams(dt=0.4)
    targets = [[4.2, 2.5], [3.0, 1.2], [3.8, 3.4]]
    both = evaluate_candidates(ROCKY, t, (1.8, 2.5, 0.0), targets, prm, coarse, threads=2)
    assert both.refined_steps > 0
    for k, target in enumerate(targets):
        one = evaluate_candidates(ROCKY, t, (1.8, 2.5, 0.0), [target], prm, coarse, threads=1).verdicts[0]
        assert both.verdicts[k].reason == one.reason
        assert both.verdicts[k].time == one.time
        assert np.array_equal(both.verdicts[k].path, one.path)


@pytest.mark.parametrize("tolerance", [0.1, 0.01])
def test_the_look_ahead_rovers_settle_to_the_look_ahead_tolerance(monkeypatch, tolerance):
    # The look-ahead's rovers solve their hinge and roll balances to its own joint_tolerance
    # (the thesis's 0.1 N m by default), not the controller's 0.01 N m: every converged last
    # settle of a fan on rough ground has each free balance within it (a bogie held at its
    # stop carries its moment there and is left out).
    import rocker_bogie_sim.model.lookahead as lookahead

    made = []

    class Spy(lookahead.Simulator):
        def __init__(self, *args, **kw):
            super().__init__(*args, **kw)
            made.append(self)

    monkeypatch.setattr(lookahead, "Simulator", Spy)
    heading = 2.5 + np.radians([-40.0, -12.4, 0.0, 30.0])
    targets = np.stack([7.0 + 2.0 * np.cos(heading), 6.5 + 2.0 * np.sin(heading)], -1)
    evaluate_candidates(
        ROCKY,
        load_terrain("mars_random"),
        (7.0, 6.5, 2.5),
        targets,
        LookaheadParams(joint_tolerance=tolerance, max_time=20.0),
        ControllerParams(dt=0.2),
    )
    (sim,) = made
    assert sim.ctrl.joint_tolerance == tolerance
    results = sim.work["result"]
    checked = 0
    for res in results:
        if not res["converged"]:
            continue
        free = [0, 1, 2] + [3 + s for s in range(2) if res["at_stop"][s] == 0]
        assert np.all(np.abs(res["residual"][free]) < tolerance), res["residual"]
        checked += 1
    assert checked >= 2
