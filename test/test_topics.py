"""One home for every topic name (ros/topics.py): each node's publishers and subscriptions are
in the table with the table's type, each node publishes what the table says it does, the bag
recorder records the table's recorded topics, and the README and docs/usage.md list them all."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rocker_bogie_sim.nodes.bag_recorder import DEFAULT_TOPICS, BagRecorderNode
from rocker_bogie_sim.nodes.live_view import LiveViewNode
from rocker_bogie_sim.nodes.path_planner import PathPlannerNode
from rocker_bogie_sim.nodes.simulator import SimulatorNode
from rocker_bogie_sim.nodes.traversability import TraversabilityNode
from rocker_bogie_sim.ros import topics as T
from rocker_bogie_sim.testing.harness import type_name

REPO = Path(__file__).resolve().parents[1]
#: Topics of ROS itself that every node has (parameter events, the logger).
ROS_OWN = {"/parameter_events", "/rosout"}


def _relative(node, name: str) -> str:
    """``name`` as the table writes it: an absolute topic of the table as it is, the rest
    relative to the node's namespace."""
    if any(t.name == name for t in T.TABLE):
        return name
    ns = node.get_namespace().rstrip("/") + "/"
    return name[len(ns) :] if name.startswith(ns) else name


def _endpoints(node):
    pubs = {(_relative(node, p.topic_name), type_name(p.msg_type)) for p in node.publishers}
    subs = {(_relative(node, s.topic_name), type_name(s.msg_type)) for s in node.subscriptions}
    return {e for e in pubs if e[0] not in ROS_OWN}, {e for e in subs if e[0] not in ROS_OWN}


@pytest.fixture
def nodes(harness):
    sim = harness.add(SimulatorNode(**harness.kw(terrain="flat", start_x=1.5, start_y=2.5, sync=True)))
    return {
        "simulator": [sim],
        "path_planner": [
            harness.add(PathPlannerNode(**harness.kw(sync=True))),
            harness.add(PathPlannerNode(**harness.kw(terrain_source="sensed", steering="angle"))),
        ],
        "traversability": [harness.add(TraversabilityNode(**harness.kw(sync=True)))],
        "live_view": [harness.add(LiveViewNode(**harness.kw(port=0)))],
    }


def test_every_publisher_and_subscription_is_in_the_table_with_its_type(nodes):
    table = {t.name: t for t in T.TABLE}
    for who, made in nodes.items():
        for node in made:
            pubs, subs = _endpoints(node)
            for name, typ in pubs | subs:
                assert name in table, f"{who}: topic {name} is not in ros/topics.py"
                assert table[name].type == typ, f"{who}: {name} is {typ}, the table says {table[name].type}"
            for name, _ in pubs:
                assert who in table[name].by, f"{who} publishes {name}: not in the table's 'by'"


def test_each_node_publishes_what_the_table_says(nodes):
    for who, made in nodes.items():
        published = set().union(*(_endpoints(n)[0] for n in made))
        names = {name for name, _ in published}
        for topic in T.published_by(who):
            assert topic.name in names, f"the table says {who} publishes {topic.name}; it does not"


def test_the_recorder_records_the_tables_recorded_topics(harness, tmp_path):
    assert DEFAULT_TOPICS == T.recorded()
    rec = harness.add(BagRecorderNode(**harness.kw(output=str(tmp_path / "bag"))))
    assert list(rec.get_parameter("topics").value) == T.recorded()


@pytest.mark.parametrize("doc", ["README.md", "docs/usage.md"])
def test_the_docs_list_every_topic(doc):
    text = (REPO / doc).read_text()
    listed = set(re.findall(r"`([a-z/_]+)`", text))
    missing = [t.name for t in T.TABLE if t.name not in listed]
    assert not missing, f"{doc} does not list {missing}"
