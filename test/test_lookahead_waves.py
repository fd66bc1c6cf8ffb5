"""Look-ahead in waves (``evaluate_candidates(wave=n)``): candidates run n at a time in the
order given, stopping after the first group with a safe verdict. Each verdict given must be
the one a run of all candidates gives, to the bit, and the candidates left out are exactly
those after the first safe group."""

import dataclasses

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.lookahead import Lead, LookaheadParams, evaluate_candidates
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.planner import PlannerParams
from rocker_bogie_sim.model.terrain import load_terrain

ROCKY = load_vehicle("rocky3")
COARSE = ControllerParams(dt=0.2)
START = (7.0, 6.5, 2.5)


def _same(a, b) -> bool:
    """Two verdicts equal in every field, arrays to the bit."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is None or y is None or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


@pytest.fixture(scope="module")
def fan():
    """A 64-ray fan on mars_random (some candidates fail there, docs/performance.md), every
    candidate run, with and without a lead."""
    terrain = load_terrain("mars_random")
    heading = START[2] + np.radians(np.linspace(-60.0, 60.0, 64))
    targets = np.stack([START[0] + 2.0 * np.cos(heading), START[1] + 2.0 * np.sin(heading)], -1)
    aim = (START[0] + 0.5 * np.cos(START[2]), START[1] + 0.5 * np.sin(START[2]))
    lead = Lead(aim, aim, 0.3, period=0.1, phase=0.0)
    full = {
        name: evaluate_candidates(ROCKY, terrain, START, targets, controller=COARSE, threads=2, lead=ld)
        for name, ld in (("rest", None), ("lead", lead))
    }
    return terrain, targets, lead, full


@pytest.mark.parametrize("start_from", ["rest", "lead"])
@pytest.mark.parametrize("wave", [1, 3])
def test_a_wave_gives_the_verdicts_of_a_run_of_all_and_stops_at_the_first_safe_group(fan, start_from, wave):
    terrain, targets, lead, full = fan
    ref = full[start_from].verdicts
    ok = np.array([v.ok for v in ref])
    assert ok.any() and not ok.all(), "the fan needs safe and unsafe candidates"
    # the failed candidates first, so that several groups run before a safe one
    order = np.concatenate([np.flatnonzero(~ok)[:5], np.flatnonzero(ok), np.flatnonzero(~ok)[5:]])
    res = evaluate_candidates(
        ROCKY,
        terrain,
        START,
        targets[order],
        controller=COARSE,
        threads=2,
        lead=lead if start_from == "lead" else None,
        wave=wave,
    )
    first_ok = 5  # the first safe candidate in the order given
    run = -(-(first_ok + 1) // wave) * wave  # every group up to and with it
    for pos, v in enumerate(res.verdicts):
        if pos < run:
            assert _same(v, ref[order[pos]]), (pos, v.summary(), ref[order[pos]].summary())
        else:
            assert v.reason == "not_evaluated" and not v.ok, (pos, v.reason)
            assert np.array_equal(v.fail_at, targets[order[pos]])
    assert [v.ok for v in res.verdicts].index(True) == first_ok
    # the rover-steps are the lead's once and the run candidates' own
    lead_steps = round(ref[0].lead_time / COARSE.dt) if start_from == "lead" else 0
    assert res.rover_steps < full[start_from].rover_steps
    assert full[start_from].rover_steps > lead_steps
    assert res.steps <= full[start_from].steps


def test_with_no_safe_candidate_every_group_runs_and_agrees(fan):
    terrain, targets, _, full = fan
    ref = full["rest"].verdicts
    bad = np.flatnonzero([not v.ok for v in ref])
    res = evaluate_candidates(ROCKY, terrain, START, targets[bad], controller=COARSE, wave=2)
    assert all(_same(v, ref[k]) for v, k in zip(res.verdicts, bad))
    # one group or all at once: the same steps (each candidate's run is its own)
    whole = evaluate_candidates(ROCKY, terrain, START, targets[bad], controller=COARSE)
    assert res.rover_steps == whole.rover_steps


def test_after_a_failed_lead_every_candidate_says_so_as_in_a_run_of_all():
    # hill_one_side at 0.2 m: driving straight at (4.2, 2.5) tips the rover (test_lookahead)
    t = load_terrain("hill_one_side", height=0.2)
    prm = LookaheadParams(max_roll=1.6, max_pitch=1.6, allow_side_lift=True, allow_interference=True)
    lead = Lead((4.2, 2.5), (4.2, 2.5), 0.3)
    targets = np.array([[4.6, 2.5], [4.4, 1.6], [4.4, 3.4], [3.8, 1.2]])
    all_of = evaluate_candidates(ROCKY, t, (1.8, 2.5, 0.0), targets, prm, lead=lead)
    assert all(v.lead_failed and not v.ok for v in all_of.verdicts)
    # every candidate fails where the lead did, at no step of its own: all are run at once and
    # say so, as in a run of all (the planner remembers the lead's failure from them)
    res = evaluate_candidates(ROCKY, t, (1.8, 2.5, 0.0), targets, prm, lead=lead, wave=1)
    assert all(_same(a, b) for a, b in zip(res.verdicts, all_of.verdicts))
    assert res.rover_steps == all_of.rover_steps


def test_a_target_off_the_map_is_beyond_the_horizon_in_waves_too():
    t = load_terrain("flat")
    x1 = t.bounds[1]
    res = evaluate_candidates(ROCKY, t, (1.0, 1.0, 0.0), [[x1 + 5.0, 1.0], [2.0, 1.0], [2.0, 1.5]], wave=1)
    assert [v.reason for v in res.verdicts] == ["beyond_horizon", "ok", "not_evaluated"]


@pytest.mark.parametrize("wave", [-1, 1.5, True, 10_001])
def test_a_bad_wave_names_the_field(wave):
    t = load_terrain("flat")
    with pytest.raises(ParameterError, match="wave"):
        evaluate_candidates(ROCKY, t, (1.0, 1.0, 0.0), [[2.0, 1.0]], wave=wave)


def test_an_order_judges_in_that_order_and_answers_in_the_candidates_order(fan):
    terrain, targets, _, full = fan
    ref = full["rest"].verdicts
    ok = np.flatnonzero([v.ok for v in ref])
    order = np.roll(np.arange(len(targets)), -int(ok[-1]))  # the last safe one judged first
    res = evaluate_candidates(ROCKY, terrain, START, targets, controller=COARSE, wave=2, order=order)
    assert _same(res.verdicts[ok[-1]], ref[ok[-1]])
    assert _same(res.verdicts[order[1]], ref[order[1]])
    left = [v.reason == "not_evaluated" for v in res.verdicts]
    assert sum(left) == len(targets) - 2 and not left[ok[-1]] and not left[order[1]]
    # every candidate judged, in any order: the verdicts of a run of all, in the candidates' order
    back = evaluate_candidates(ROCKY, terrain, START, targets, controller=COARSE, order=order[::-1])
    assert all(_same(a, b) for a, b in zip(back.verdicts, ref))


@pytest.mark.parametrize("order", [[0, 0], [0], [0, 2], [0.0, 1.0]])
def test_an_order_that_is_not_a_permutation_is_refused(order):
    t = load_terrain("flat")
    with pytest.raises(ParameterError, match="order"):
        evaluate_candidates(ROCKY, t, (1.0, 1.0, 0.0), [[2.0, 1.0], [2.0, 1.5]], wave=1, order=order)


# -- the planner's order and the wire ------------------------------------------------------------


def test_the_navigator_asks_for_its_choice_first_and_takes_the_ray_judging_all_gives():
    from rocker_bogie_sim.model.autonomy import AutonomyParams, Navigator
    from rocker_bogie_sim.model.decisions import Judgement, Observation
    from rocker_bogie_sim.model.planner import PlannerParams

    terrain = load_terrain("mars_random")
    obs = Observation(0.0, (2.0, 2.0), (2.2, 2.1), 0.4, 0.0)
    taken = {}
    for wave in (0, 2):
        nav = Navigator(terrain, PlannerParams(), ROCKY.track, AutonomyParams(lookahead_wave=wave))
        nav.set_goal((5.0, 4.5))  # within direct_goal_distance: the straight drive is a candidate
        req = nav.update(obs).request
        K = len(req.targets) - 1
        scan = nav.open_scan
        if wave:
            assert req.wave == 2 and req.order[0] == K  # the straight drive first
            rays = list(req.order[1:])
            assert sorted(rays) == list(range(K))
            cost = np.where(scan.on_map, scan.cost, np.inf)
            assert all(cost[a] <= cost[b] for a, b in zip(rays, rays[1:]))
        else:
            assert req.wave == 0 and req.order is None
        # the straight drive and the three cheapest rays fail; every other ray is ok
        cheapest = list(np.argsort(np.where(scan.on_map, scan.cost, np.inf), kind="stable")[:3])
        track = np.array([[0.0, 2.0, 2.0], [10.0, 2.4, 2.3]])
        js = [
            Judgement(False, "stalled") if k in cheapest else Judgement(True, "ok", track) for k in range(K)
        ]
        nav.answer(req.key, [*js, Judgement(False, "tipped")])
        act = nav.update(dataclasses.replace(obs, t=0.1))
        taken[wave] = act.taken[1]
    assert taken[0] == taken[2] is not None


def test_a_request_carries_its_wave_and_order_exactly_and_a_bad_one_is_refused():
    from rocker_bogie_sim.ros.protocol import LookaheadRequest, ProtocolError

    req = LookaheadRequest(
        7,
        (1.0, 2.0, 0.5),
        0.0,
        ((1.0, 1.0), (2.0, 2.0), (3.0, 3.0)),
        (0.0, 0.1, 0.2),
        wave=2,
        order=(2, 0, 1),
    )
    msg = req.to_msg()
    ranks = [next(kv.value for kv in st.values if kv.key == "rank") for st in msg.status[1:]]
    assert ranks == ["1", "2", "0"]  # candidate 2 judged first
    back = LookaheadRequest.from_msg(msg)
    assert back.wave == 2 and back.order == (2, 0, 1) and back.targets == req.targets
    plain = LookaheadRequest.from_msg(
        LookaheadRequest(7, (1.0, 2.0, 0.5), 0.0, ((1.0, 1.0),), (0.0,)).to_msg()
    )
    assert plain.wave == 0 and plain.order is None
    for key, value, where in (("wave", "-1", 0), ("wave", "2.5", 0), ("rank", "0", 2), ("rank", "x", 1)):
        bad = req.to_msg()
        for kv in bad.status[where].values:
            if kv.key == key:
                kv.value = value
        with pytest.raises(ProtocolError, match=key):
            LookaheadRequest.from_msg(bad)


@pytest.mark.parametrize(
    "wave, order", [(-1, None), (2.0, None), (True, None), (2, (0, 0, 1)), (2, (0, 1)), (2, (0.0, 1.0, 2.0))]
)
def test_a_request_with_a_bad_wave_or_order_is_not_built(wave, order):
    from rocker_bogie_sim.ros.protocol import LookaheadRequest, ProtocolError

    pts = ((1.0, 1.0), (2.0, 2.0), (3.0, 3.0))
    with pytest.raises(ProtocolError, match="wave" if order is None else "order"):
        LookaheadRequest(7, (1.0, 2.0, 0.5), 0.0, pts, (0.0, 0.1, 0.2), wave=wave, order=order)


@pytest.mark.parametrize("wave", [-1, 0.5, 10_001])
def test_the_navigator_refuses_a_bad_wave_naming_it(wave):
    from rocker_bogie_sim.model.autonomy import AutonomyParams

    with pytest.raises(ParameterError, match="lookahead_wave"):
        AutonomyParams(lookahead_wave=wave)


def test_a_lead_failed_in_waves_is_remembered_as_when_every_candidate_is_judged():
    from rocker_bogie_sim.model.autonomy import AutonomyParams, Navigator
    from rocker_bogie_sim.model.decisions import Observation, judgements_of

    # the verdicts of a look-ahead whose lead tipped (test_a_failed_lead...), in waves of 1
    t = load_terrain("hill_one_side", height=0.2)
    prm = LookaheadParams(max_roll=1.6, max_pitch=1.6, allow_side_lift=True, allow_interference=True)
    lead = Lead((4.2, 2.5), (4.2, 2.5), 0.3)
    flat = load_terrain("flat")
    remembered = []
    for wave in (0, 1):
        nav = Navigator(flat, PlannerParams(), ROCKY.track, AutonomyParams(lookahead_wave=wave))
        nav.set_goal((4.0, 1.0))
        req = nav.update(Observation(0.0, (1.0, 1.0), (1.2, 1.0), 0.0, 0.0)).request
        targets = np.column_stack(
            [np.linspace(4.4, 4.6, len(req.targets)), np.linspace(1.6, 3.4, len(req.targets))]
        )
        res = evaluate_candidates(
            ROCKY, t, (1.8, 2.5, 0.0), targets, prm, lead=lead, wave=wave, order=req.order
        )
        nav.answer(req.key, judgements_of(res.verdicts, 0.0))
        nav.update(Observation(0.1, (1.0, 1.0), (1.2, 1.0), 0.0, 0.0))
        remembered.append(len(nav.memory))
    assert remembered[0] == remembered[1] == 1


def test_candidates_not_judged_paint_nothing_in_the_cost_grid():
    from rocker_bogie_sim.model.lookahead import cost_grid

    t = load_terrain("flat")
    targets = [[2.0, 1.0], [2.0, 1.5], [1.8, 0.6]]
    one = evaluate_candidates(ROCKY, t, (1.0, 1.0, 0.0), targets, wave=1)
    assert [v.reason for v in one.verdicts] == ["ok", "not_evaluated", "not_evaluated"]
    grid, _ = cost_grid(one, 0.05, 0.2)
    assert grid.max() < 100  # no lethal disc at a target never judged
    alone = evaluate_candidates(ROCKY, t, (1.0, 1.0, 0.0), targets[:1])
    assert np.count_nonzero(grid >= 0) == np.count_nonzero(cost_grid(alone, 0.05, 0.2)[0] >= 0)


def _wave_answer(full: list, order, wave: int) -> list:
    """What a look-ahead in waves answers, from the judgements of a run of all: the groups of
    ``order`` up to the first that holds an ok one; the rest not_evaluated."""
    from rocker_bogie_sim.model.decisions import Judgement

    out = [Judgement(False, "not_evaluated")] * len(full)
    for g in range(0, len(order), wave):
        for k in order[g : g + wave]:
            out[k] = full[k]
        if any(full[k].ok for k in order[g : g + wave]):
            break
    return out


def test_the_ray_taken_from_an_answer_in_waves_is_the_one_judging_every_candidate_gives():
    """Random scans on mars_random with remembered failures (vetoed rays), the straight drive
    at a near goal, random verdicts and waves of 1 to 3: the navigator given the answer a
    look-ahead in waves gives takes the ray (or the straight drive) that the navigator given
    every verdict takes."""
    from rocker_bogie_sim.model.autonomy import AutonomyParams, Navigator
    from rocker_bogie_sim.model.decisions import Judgement, Observation

    terrain = load_terrain("mars_random")
    rng = np.random.default_rng(7)
    compared = vetoed = direct = 0
    for trial in range(150):
        o = rng.uniform(2.5, 7.5, 2)
        goal = tuple(np.clip(o + rng.uniform(-4.0, 4.0, 2), 1.0, 9.0))
        wave = int(rng.integers(1, 4))
        failures = o + rng.uniform(-1.5, 1.5, (3, 2))
        ok_fraction = rng.uniform(0.05, 0.6)
        obs = Observation(0.0, tuple(o), tuple(o + (0.2, 0.0)), 0.0, 0.0)
        track = np.array([[0.0, o[0], o[1]], [10.0, o[0] + 0.1, o[1]]])
        taken, full = [], None
        for w in (0, wave):
            nav = Navigator(terrain, PlannerParams(), ROCKY.track, AutonomyParams(lookahead_wave=w))
            nav.set_goal(goal)
            for p in failures:
                nav.memory.add(tuple(p), "stalled")
            req = nav.update(obs).request
            if req is None:
                break
            if full is None:
                ok = rng.random(len(req.targets)) < ok_fraction
                full = [Judgement(True, "ok", track) if a else Judgement(False, "stalled") for a in ok]
                vetoed += any(nav.open_veto)
            nav.answer(req.key, full if w == 0 else _wave_answer(full, req.order, w))
            act = nav.update(dataclasses.replace(obs, t=0.1))
            taken.append((act.taken[1] if act.taken else None, act.aim, act.status))
        if len(taken) == 2:
            assert taken[0] == taken[1], (trial, wave, taken)
            compared += 1
            direct += "straight drive" in str(taken[0][2])
    assert compared > 100 and vetoed > 10 and direct > 10, (compared, vetoed, direct)
