"""Parameter fuzz through each node's own ``~/set_parameters`` service (issue 18).

For every parameter every node declares, values of every other type, of an unknown type,
NaN, +-inf, just outside and on the declared range, huge, subnormal, and a few of the
right type: a value is accepted exactly when it is valid (the declared type and range,
not read-only, and the node's own rules: the simulator's start pose must be one where the
rover can be placed, its ``use_sim_time`` stays false, the planner's resolution must not
exceed its horizon), and every refusal names the parameter, the value and what is allowed.
"""

from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from rocker_bogie_sim.errors import RockerBogieError
from rocker_bogie_sim.model.lookahead import FLIGHT_COMPUTERS
from rocker_bogie_sim.model.params import load_vehicle, parse_faults
from rocker_bogie_sim.model.placement import place
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.nodes.bag_player import BagPlayerNode
from rocker_bogie_sim.nodes.bag_recorder import BagRecorderNode
from rocker_bogie_sim.nodes.live_view import LiveViewNode
from rocker_bogie_sim.nodes.path_planner import PathPlannerNode
from rocker_bogie_sim.nodes.simulator import SimulatorNode
from rocker_bogie_sim.nodes.traversability import TraversabilityNode

T = ParameterType
FIELD = {
    T.PARAMETER_BOOL: "bool_value",
    T.PARAMETER_INTEGER: "integer_value",
    T.PARAMETER_DOUBLE: "double_value",
    T.PARAMETER_STRING: "string_value",
    T.PARAMETER_BYTE_ARRAY: "byte_array_value",
    T.PARAMETER_BOOL_ARRAY: "bool_array_value",
    T.PARAMETER_INTEGER_ARRAY: "integer_array_value",
    T.PARAMETER_DOUBLE_ARRAY: "double_array_value",
    T.PARAMETER_STRING_ARRAY: "string_array_value",
}
SAMPLE = {
    T.PARAMETER_BOOL: True,
    T.PARAMETER_INTEGER: 3,
    T.PARAMETER_DOUBLE: 0.5,
    T.PARAMETER_STRING: "rock",
    T.PARAMETER_BYTE_ARRAY: [b"\x01"],
    T.PARAMETER_BOOL_ARRAY: [True, False],
    T.PARAMETER_INTEGER_ARRAY: [1, 2, 3],
    T.PARAMETER_DOUBLE_ARRAY: [0.1, math.nan],
    T.PARAMETER_STRING_ARRAY: ["odom", ""],
}


def msg(name, type_, value=None):
    v = ParameterValue(type=type_)
    if type_ in FIELD and value is not None:
        setattr(v, FIELD[type_], value)
    return ParameterMsg(name=name, value=v)


def candidates(d, current):
    """(message, value shown in the reason, why it is invalid or None) for one parameter."""
    name = d.name
    out = [(msg(name, 99), "type 99", "unknown type"), (msg(name, T.PARAMETER_NOT_SET), None, "unset")]
    out += [(msg(name, t, SAMPLE[t]), None, "wrong type") for t in FIELD if t != d.type]
    if d.type == T.PARAMETER_DOUBLE:
        out += [(msg(name, d.type, v), repr(v), "not finite") for v in (math.nan, math.inf, -math.inf)]
        if d.floating_point_range:
            r = d.floating_point_range[0]
            lo, hi = r.from_value, r.to_value
            step = 1e-3 * max(1.0, abs(hi - lo))
            out += [
                (msg(name, d.type, v), repr(v), "out of range") for v in (lo - step, hi + step, 1e308, -1e308)
            ]
            values = [lo, hi, 0.5 * (lo + hi), 5e-324]
        else:
            values = [1e308, 5e-324]
        out += (
            [(msg(name, d.type, v), repr(v), None if lo <= v <= hi else "out of range") for v in values]
            if d.floating_point_range
            else [(msg(name, d.type, v), repr(v), None) for v in values]
        )
    elif d.type == T.PARAMETER_INTEGER:
        r = d.integer_range[0] if d.integer_range else None
        for v in ((r.from_value - 1, r.to_value + 1, r.from_value, r.to_value) if r else ()) + (
            2**63 - 1,
            -(2**63),
        ):
            bad = r is not None and not r.from_value <= v <= r.to_value
            out.append((msg(name, d.type, v), repr(v), "out of range" if bad else None))
    elif d.type == T.PARAMETER_BOOL:
        out += [(msg(name, d.type, v), repr(v), None) for v in (not current, current)]
    elif d.type == T.PARAMETER_STRING:
        out += [(msg(name, d.type, v), repr(v)[:20], None) for v in ("", "x" * 5000, "no_such_preset")]
    elif d.type == T.PARAMETER_STRING_ARRAY:
        out += [(msg(name, d.type, v), None, None) for v in ([], ["odom"] * 100)]
    if d.read_only:
        out = [(m, shown, why or "read-only") for m, shown, why in out]
    return out


def node_rule(node, name, value):
    """The node's own rules, worked from the model (not the node's code): why invalid, or None."""
    if isinstance(node, SimulatorNode):
        if name == "use_sim_time" and value is True:
            return "/clock source"
        if name in ("start_x", "start_y", "start_yaw") and isinstance(value, float) and math.isfinite(value):
            pose = {k: node.get_parameter(k).value for k in ("start_x", "start_y", "start_yaw")}
            pose[name] = value
            try:
                place(node.vehicle, node.terrain, pose["start_x"], pose["start_y"], pose["start_yaw"])
            except RockerBogieError:
                return "cannot be placed"
    if isinstance(node, (SimulatorNode, TraversabilityNode)) and name == "faults" and isinstance(value, str):
        if not (isinstance(node, TraversabilityNode) and value == "follow"):
            try:
                parse_faults(value)
            except RockerBogieError:
                return "not a list of <wheel>.drive=<fault>"
    if isinstance(node, TraversabilityNode) and name == "flight_computer" and isinstance(value, str):
        if value not in (*FLIGHT_COMPUTERS, "custom"):
            return "not a flight computer"
    if isinstance(node, PathPlannerNode) and name == "unknown_cells" and isinstance(value, str):
        if value not in ("avoid", "extrapolate"):
            return "not a policy for unseen terrain"
    if isinstance(node, PathPlannerNode) and name in ("resolution", "horizon") and isinstance(value, float):
        res = value if name == "resolution" else node.get_parameter("resolution").value
        hor = value if name == "horizon" else node.get_parameter("horizon").value
        if res > hor:
            return "must not exceed the horizon"
    return None


def fuzz(harness, node):
    probe = harness.node(f"fuzz_{node.get_name()}")
    cli = probe.create_client(SetParameters, f"{node.get_fully_qualified_name()}/set_parameters")
    assert harness.spin_until(cli.service_is_ready)
    tried, wrong = 0, []
    for name in sorted(node.list_parameters([], 0).names):
        d = node.describe_parameter(name)
        current = node.get_parameter(name).value
        for m, shown, why in candidates(d, current):
            value = Parameter.from_parameter_msg(m).value if m.value.type in FIELD else None
            if why is None:
                why = node_rule(node, name, value)
            fut = cli.call_async(SetParameters.Request(parameters=[m]))
            assert harness.spin_until(fut.done), (name, m)
            r = fut.result().results[0]
            tried += 1
            if r.successful != (why is None):
                wrong.append((name, value, why, r.reason))
            if r.successful:
                node.set_parameters([Parameter(name, value=current)])  # back, for the next value
            else:
                assert f"'{name}'" in r.reason and "allowed" in r.reason, (name, value, r.reason)
                if shown is not None:
                    assert shown in r.reason, (name, shown, r.reason)
                if why in ("/clock source", "cannot be placed", "must not exceed the horizon"):
                    assert why in r.reason, (name, r.reason)
    return tried, wrong


@pytest.mark.parametrize(
    "make",
    [
        lambda h, tmp: SimulatorNode(**h.kw(terrain="flat", real_time_factor=5.0, start_x=1.5, start_y=2.5)),
        lambda h, tmp: PathPlannerNode(**h.kw()),
        lambda h, tmp: TraversabilityNode(**h.kw()),
        lambda h, tmp: BagRecorderNode(**h.kw(output=str(tmp / "rec"), topics=["odom"])),
        lambda h, tmp: BagPlayerNode(**h.kw(bag="bags/default_mission", topics=["/none"])),
        lambda h, tmp: LiveViewNode(**h.kw(port=0)),
    ],
    ids=["simulator", "path_planner", "traversability", "bag_recorder", "bag_player", "live_view"],
)
def test_every_invalid_parameter_is_refused_with_the_reason(harness, tmp_path, make, repo, monkeypatch):
    monkeypatch.chdir(repo)
    node = harness.add(make(harness, tmp_path))
    tried, wrong = fuzz(harness, node)
    assert tried > 50
    assert wrong == []


def test_simulator_start_is_where_the_rover_can_stand_and_use_sim_time_stays_false(harness):
    node = harness.add(SimulatorNode(**harness.kw(terrain="flat", start_x=1.5, start_y=2.5)))
    res = node.set_parameters([Parameter("start_x", value=0.0)])[0]  # issue 18: on the map, off it for a tire
    assert not res.successful and "start_x" in res.reason  # outside the declared range now
    res = node.set_parameters([Parameter("start_x", value=0.2)])[0]  # inside it, but not at this heading
    assert not res.successful
    assert (
        "'start_x' = 0.2" in res.reason and "cannot be placed" in res.reason and "off the map" in res.reason
    )
    assert "allowed" in res.reason
    assert node.get_parameter("start_x").value == 1.5
    d = node.describe_parameter("start_x").floating_point_range[0]
    flat = load_terrain("flat")
    assert 0.0 < d.from_value and d.to_value < flat.bounds[1]  # the declared range is inside the map
    with pytest.raises(
        RockerBogieError
    ):  # the declared range's edge: no heading puts all six tires on the map
        place(load_vehicle("rocky3"), flat, d.from_value - 1e-3, 2.5, math.pi / 2)
    assert node.set_parameters([Parameter("start_x", value=2.0)])[0].successful
    res = node.set_parameters([Parameter("use_sim_time", value=True)])[0]
    assert not res.successful and "/clock source" in res.reason
    assert node.get_parameter("use_sim_time").value is False
    with pytest.raises(ValueError, match="start_x.*cannot be placed"):  # at start-up too
        SimulatorNode(**harness.kw(terrain="flat", start_x=0.2, start_y=2.5))


def test_planner_parameters_set_at_run_time_take_effect_and_are_checked_together(harness):
    node = harness.add(PathPlannerNode(**harness.kw(horizon=2.0, resolution=0.1)))
    res = node.set_parameters([Parameter("resolution", value=3.0)])[0]
    assert not res.successful and "must not exceed the horizon 2 m" in res.reason
    assert node.set_parameters_atomically(
        [Parameter("horizon", value=4.0), Parameter("resolution", value=3.0)]
    ).successful
    assert (node.params.horizon, node.params.resolution) == (4.0, 3.0)
    assert node.set_parameters([Parameter("view_angle_deg", value=30.0)])[0].successful
    assert node.params.view_angle == pytest.approx(math.radians(30.0))
