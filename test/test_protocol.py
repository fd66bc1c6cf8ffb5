"""The planner's status, the verdicts and the telemetry on the wire (ros/protocol.py): the texts
and keys the nodes have always sent parse to the right values and format back unchanged, what
another sender leaves out or garbles is refused by name. No ROS graph needed."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from rocker_bogie_sim.bags import BagReader
from rocker_bogie_sim.model.lookahead import evaluate_candidates
from rocker_bogie_sim.model.params import WHEEL_NAMES, load_vehicle
from rocker_bogie_sim.model.simulator import STATUS, Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.ros import conversions as cv
from rocker_bogie_sim.ros.protocol import (
    PlannerState,
    PlannerStatus,
    ProtocolError,
    RoverStatus,
    Telemetry,
    VerdictRow,
    verdict_rows,
    verdicts_msg,
)

S = PlannerState

#: Status texts as the planner sends them, each with the state and detail it means.
TEXTS = [
    ("idle: waiting for the terrain and a goal", S.IDLE, "waiting for the terrain and a goal"),
    ("planning: goal (6.500, 2.500) accepted", S.PLANNING, "goal (6.500, 2.500) accepted"),
    (
        "planning: 19 rays sent to the traversability node",
        S.PLANNING,
        "19 rays sent to the traversability node",
    ),
    ("following ray -30 deg to (4.14, 1.50), plan 2", S.FOLLOWING, "ray -30 deg to (4.14, 1.50), plan 2"),
    ("homing wheel one on the goal (6.50, 2.50)", S.HOMING, "wheel one on the goal (6.50, 2.50)"),
    (
        "arrived: wheel one at (6.407, 2.467) after 4 plans",
        S.ARRIVED,
        "wheel one at (6.407, 2.467) after 4 plans",
    ),
    ("stopped: no safe ray (19 tipped)", S.STOPPED, "no safe ray (19 tipped)"),
    ("goal refused: frame 'base_link' is not 'map'", S.REFUSED, "frame 'base_link' is not 'map'"),
    ("arrived", S.ARRIVED, ""),
]


@pytest.mark.parametrize("text, state, detail", TEXTS)
def test_a_status_text_parses_to_its_state_and_formats_back_unchanged(text, state, detail):
    status = PlannerStatus.parse(text)
    assert (status.state, status.detail) == (state, detail)
    assert status.text == text and status.to_msg().data == text


def test_only_arrived_stopped_and_refused_end_a_goal():
    assert {s for s in PlannerState if s.ends_goal} == {S.ARRIVED, S.STOPPED, S.REFUSED}


def test_every_status_of_the_sample_bag_parses(repo):
    reader = BagReader(repo / "bags" / "default_mission")
    texts = [deserialize_message(m.data, String).data for m in reader.messages(["/planner/status"])]
    states = [PlannerStatus.parse(t).state for t in texts]
    # idle until the goal (whether the recorder saw the latched idle depends on discovery), then
    # the goal accepted ... arrived
    goal = states.index(S.PLANNING)
    assert set(states[:goal]) <= {S.IDLE} and states[-1] is S.ARRIVED and S.IDLE not in states[goal:]
    assert S.FOLLOWING in states and S.HOMING in states


def test_the_status_texts_of_bags_recorded_before_every_text_began_with_its_state_parse():
    # The planner's statuses in a bag recorded before every text began with its state
    # (the goal's acceptance and the held goal had none): bags keep working.
    old = [
        "idle: waiting for the terrain and a goal",
        "goal held until the terrain arrives",
        "goal (6.500, 2.500) accepted",
        "planning: 19 rays sent to the traversability node",
        "following ray 0 deg to (3.00, 2.50), plan 1",
        "homing wheel one on the goal (6.50, 2.50)",
        "arrived: wheel one at (6.407, 2.467) after 4 plans",
    ]
    assert [PlannerStatus.parse(t).state for t in old] == [
        S.IDLE,
        S.PLANNING,
        S.PLANNING,
        S.PLANNING,
        S.FOLLOWING,
        S.HOMING,
        S.ARRIVED,
    ]


@pytest.mark.parametrize("text", ["", "idleness", "following", "Arrived: at the goal", "goal refusedx"])
def test_a_text_that_names_no_state_is_refused(text):
    if text == "following":  # a state's name alone is that state
        assert PlannerStatus.parse(text).state is S.FOLLOWING
        return
    with pytest.raises(ProtocolError, match="does not start with a planner state"):
        PlannerStatus.parse(text)


# -- verdicts ------------------------------------------------------------------------------------


def test_verdicts_go_in_request_order_with_the_keys_they_always_had():
    t = load_terrain("flat")
    pts = np.array([[3.0, 2.5], [9.0, 2.5]])  # the second beyond the map
    res = evaluate_candidates(load_vehicle("rocky3"), t, (1.5, 2.5, 0.0), pts)
    req = cv.candidates_msg(pts, np.array([0.0, 0.1]), 12.5)
    back_pts, back_hd = cv.candidates_from(req)
    assert np.allclose(back_pts, pts) and np.allclose(back_hd, [0.0, 0.1])
    rows = [
        VerdictRow.from_verdict(
            v, back_hd[k], back_pts[k], start=(1.5, 2.5, 0.0), start_time=4.0, age=1.25, wall=0.5
        )
        for k, v in enumerate(res.verdicts)
    ]
    msg = verdicts_msg(rows, req.header)
    assert msg.header.stamp == req.header.stamp
    assert [st.name for st in msg.status] == ["candidate/0", "candidate/1"]
    assert [st.level for st in msg.status] == [DiagnosticStatus.OK, DiagnosticStatus.ERROR]
    assert [st.message for st in msg.status] == ["ok", "beyond_horizon"]
    assert [kv.key for kv in msg.status[0].values] == [
        "ok",
        "reason",
        "heading_rad",
        "target_x_m",
        "target_y_m",
        "start_x_m",
        "start_y_m",
        "start_yaw_rad",
        "start_time_s",
        "age_s",
        "wall_s",
        "time_s",
        "energy_J",
        "distance_m",
        "max_roll_rad",
        "max_pitch_rad",
        "lateral_slip_m",
        "final_distance_m",
        "max_steering_rad",
        "track",  # new: the predicted track of an ok verdict, after the keys it always had
    ]
    values = {kv.key: kv.value for kv in msg.status[1].values}
    assert (values["ok"], values["reason"], values["target_x_m"], values["heading_rad"]) == (
        "false",
        "beyond_horizon",
        "9",
        "0.1",
    )
    back = verdict_rows(msg)
    assert [(r.ok, r.reason, r.target) for r in back] == [
        (True, "ok", (3.0, 2.5)),
        (False, "beyond_horizon", (9.0, 2.5)),
    ]
    assert back[0].time_s == pytest.approx(res.verdicts[0].time, rel=1e-5)
    assert back[0].age_s == 1.25 and back[0].start_time_s == 4.0 and len(back[0].max_steering_rad) == 6
    # the track: (simulated s, x m, y m) from the look-ahead's start time on, first and last point
    # of the run, about a second apart
    tr = np.array(back[0].track)
    v0 = res.verdicts[0]
    assert tr[0] == pytest.approx((4.0 + v0.path_time[0], *v0.path[0]), abs=1e-3)
    assert tr[-1] == pytest.approx((4.0 + v0.path_time[-1], *v0.path[-1]), abs=1e-3)
    assert np.all(np.diff(tr[:-1, 0]) >= 1.0 - 1e-9) and back[1].track is None
    assert back[1].final_distance_m == math.inf  # never ran: no distance reached


def status(name, **values):
    return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v) for k, v in values.items()])


def test_a_verdict_with_only_ok_and_reason_parses_and_a_garbled_one_is_refused_by_key():
    row = VerdictRow.from_status(status("candidate/0", ok="true", reason="ok"))
    assert row.ok and row.reason == "ok" and row.target is None and row.age_s is None
    with pytest.raises(
        ProtocolError, match=r"verdict 'candidate/0': 'ok' = 'maybe', expected 'true' or 'false'"
    ):
        VerdictRow.from_status(status("candidate/0", ok="maybe", reason="ok"))
    with pytest.raises(ProtocolError, match=r"verdict 'candidate/3': 'target_x_m' = 'x' is not a number"):
        VerdictRow.from_status(status("candidate/3", ok="false", reason="tipped", target_x_m="x"))
    with pytest.raises(ProtocolError, match=r"no 'reason'"):
        VerdictRow.from_status(status("candidate/0", ok="false"))


# -- telemetry -----------------------------------------------------------------------------------


def test_rover_status_names_every_model_status_and_paused():
    assert {s.value for s in RoverStatus} == set(STATUS.values()) | {"paused"}
    assert {s for s in RoverStatus if s.failed} == {
        RoverStatus.TIPPED,
        RoverStatus.STALLED,
        RoverStatus.OFF_MAP,
    }


def test_telemetry_parses_to_the_values_of_the_record_it_was_made_from():
    sim = Simulator(load_vehicle("rocky3"), load_terrain("flat"))
    sim.reset(1.5, 2.5, 0.0)
    sim.set_command(speed=0.05)
    for _ in range(40):
        sim.step()
    rec = sim.record(as_dict=False)
    pts = sim.contact.point
    extra = {
        "real_time_factor": 12.5,
        "received_commands": 7,
        "watchdog": "braked",
        "watchdog_stop_time_s": math.nan,
    }
    msg = cv.telemetry(rec, "running", ["stop_hit"], ["rock"] * 6, pts, extra)
    tel = Telemetry.from_msg(msg)
    r = tel.rover
    assert r.status is RoverStatus.RUNNING and r.events == ("stop_hit",)
    assert r.time_s == pytest.approx(float(rec["time"][0]), rel=1e-5)
    assert r.speed_mps == pytest.approx(float(rec["speed"][0]), rel=1e-5) and r.speed_mps > 0.0
    assert r.distance_m == pytest.approx(float(rec["distance"][0]), rel=1e-5)
    assert (r.real_time_factor, r.received_commands, r.watchdog) == (12.5, 7, "braked")
    assert math.isnan(r.watchdog_stop_time_s) and r.max_roll_rad is None  # not sent: None
    assert list(tel.wheels) == list(WHEEL_NAMES) and tel.wheel_one.name == "front_left"
    for w, wheel in enumerate(tel.wheels.values()):
        assert wheel.normal_force_N == pytest.approx(float(rec["normal_force"][0, w]), rel=1e-5)
        assert wheel.contact == pytest.approx(tuple(pts[0, w]), rel=1e-5) and wheel.soil == "rock"


@pytest.mark.parametrize(
    "msg, match",
    [
        (DiagnosticArray(), "the first status is not 'rover'"),
        (DiagnosticArray(status=[status("rover")]), "'status' = None"),
        (
            DiagnosticArray(status=[status("rover", status="running", time_s="abc")]),
            "'time_s' = 'abc' is not a number",
        ),
        (
            DiagnosticArray(status=[status("rover", status="flying")]),
            "'status' = 'flying', expected one of running",
        ),
        (
            None,
            r"statuses \['wheel/front_left'\] after 'rover', "
            r"expected wheel/<name> for front_left, middle_left",
        ),
    ],
)
def test_telemetry_that_is_not_the_simulators_is_refused_by_key(msg, match):
    if msg is None:  # the rover's values complete, one wheel only
        values = dict(
            status="running",
            time_s="1",
            speed_mps="0",
            power_W="0",
            work_J="0",
            energy_J="0",
            distance_m="0",
            roll_rad="0",
            pitch_rad="0",
        )
        msg = DiagnosticArray(status=[status("rover", **values), status("wheel/front_left")])
    with pytest.raises(ProtocolError, match=match):
        Telemetry.from_msg(msg)


def test_a_sensed_map_patch_travels_in_a_request_exactly_and_a_garbled_one_is_refused():
    from rocker_bogie_sim.ros.protocol import LookaheadRequest
    from rocker_bogie_sim.sensors.sensed_patch import SensedPatch

    rng = np.random.default_rng(5)
    h = rng.normal(0.0, 0.1, (7, 5))
    h[2, 3] = np.nan  # unknown
    var = np.where(np.isfinite(h), rng.uniform(1e-6, 1e-3, h.shape), np.inf)
    patch = SensedPatch(12, 30, h, var, (0.25, -1.5), 0.05, 0.02)
    req = LookaheadRequest(
        7_500_000_000, (1.0, 2.0, 0.3), 0.05, ((2.0, 2.0),), (0.0,), sensed=patch, unknown_cells="extrapolate"
    )
    back = LookaheadRequest.from_msg(req.to_msg())
    p = back.sensed
    assert (p.i0, p.j0, p.origin, p.resolution, p.uncertain_sigma) == (12, 30, (0.25, -1.5), 0.05, 0.02)
    np.testing.assert_array_equal(p.heights, h)  # NaN where NaN, every bit elsewhere
    np.testing.assert_array_equal(p.variance, var)
    assert back.unknown_cells == "extrapolate"
    assert (
        LookaheadRequest.from_msg(
            LookaheadRequest(1, (0.0, 0.0, 0.0), 0.0, ((1.0, 1.0),), (0.0,)).to_msg()
        ).sensed
        is None
    )
    msg = req.to_msg()
    for kv in msg.status[0].values:
        if kv.key == "sensed_nx":
            kv.value = "8"  # the grid no longer holds 8 x 5 float64
    with pytest.raises(ProtocolError, match="sensed_heights holds 280 bytes, needs 320"):
        LookaheadRequest.from_msg(msg)
    msg = req.to_msg()
    for kv in msg.status[0].values:
        if kv.key == "sensed_unknown_cells":
            kv.value = "guess"
    with pytest.raises(ProtocolError, match="sensed_unknown_cells"):
        LookaheadRequest.from_msg(msg)


def test_a_verdict_on_a_sensed_map_carries_its_unknown_and_uncertain_fractions():
    import dataclasses

    terrain = load_terrain("flat")
    v = evaluate_candidates(load_vehicle("rocky3"), terrain, (1.0, 2.5, 0.0), [[1.8, 2.5]]).verdicts[0]
    v = dataclasses.replace(v, unknown_fraction=0.25, uncertain_fraction=0.125)
    row = VerdictRow.from_verdict(v, 0.0, (1.8, 2.5), sensed=True)
    back = VerdictRow.from_status(row.to_status(0))
    assert (back.unknown_fraction, back.uncertain_fraction) == (0.25, 0.125)
    plain = VerdictRow.from_status(VerdictRow.from_verdict(v, 0.0, (1.8, 2.5)).to_status(0))
    assert plain.unknown_fraction is None  # on the terrain as given: not sent
