"""Named QoS profiles, one place for all nodes (the pattern of tf2 static and nav2 map topics).

* LATCHED: terrain, maps, planner status - RELIABLE + TRANSIENT_LOCAL, depth 1, so a node or
  a recorder that starts late still gets the last message.
* STATE_PUB: high-rate state published RELIABLE (depth 100) so that reliable subscribers (bag
  recorders, tests) and best-effort ones both match, and a lockstep round's burst (ros/sync.py:
  the world runs on until a participant is due) stays in the writer's history; STATE_SUB: the
  sensor-data style subscription (BEST_EFFORT, depth 5) for a node that wants the latest state
  only; STATE_READ: what the package's own nodes read state with (RELIABLE, depth 100), so that
  in lockstep every message counted is delivered; STATE_LATEST: the same with depth 1, for a
  reader that only ever uses the newest state (a lockstep participant's ``latest`` topics: its
  reader is left out of the executor's waits between its rounds, ros/sync.py).
* COMMAND: steering/velocity goals and requests - RELIABLE, VOLATILE, depth 5 (publishers).
* COMMAND_SUB: the simulator's command subscriptions - RELIABLE, VOLATILE, depth 1000. At
  1 kHz a queue of 5 overflows while the executor steps the model (40 % of 10,000 commands
  never reached the node, docs/robustness.md); 1000 holds a second of commands at 1 kHz, more
  than one stepping call takes (at most 0.8 loop_period + 20 ms and a step), and
  ros/commands.py counts whatever is still dropped.
* CLOCK: /clock - RELIABLE publisher, which rclpy's BEST_EFFORT time source matches.
* TF: /tf as tf2_ros broadcasts it - RELIABLE, VOLATILE, depth 100 (/tf_static is LATCHED, as
  tf2_ros's static broadcaster offers it).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    "LATCHED",
    "STATE_PUB",
    "STATE_SUB",
    "STATE_READ",
    "STATE_LATEST",
    "COMMAND",
    "COMMAND_SUB",
    "CLOCK",
    "TF",
    "to_bag_qos",
    "from_bag_qos",
    "subscription_for",
]

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
STATE_PUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
STATE_SUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
STATE_READ = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
STATE_LATEST = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
COMMAND_SUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
TF = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


# -- bag QoS (v9 metadata dicts) <-> rclpy profiles ----------------------------------------------


def to_bag_qos(profile: QoSProfile) -> dict:
    """An rclpy profile (e.g. a publisher's offered QoS) as a v9 metadata mapping."""
    from ..bags.metadata import QOS_DEFAULT_DURATION

    def dur(d) -> dict:
        ns = d.nanoseconds if hasattr(d, "nanoseconds") else 0
        if ns <= 0 or ns >= 9223372036854775807:
            return dict(QOS_DEFAULT_DURATION)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": dur(profile.deadline),
        "lifespan": dur(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": dur(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def from_bag_qos(q: dict) -> QoSProfile:
    """The profile a player offers for a recorded topic (history, depth, reliability, durability)."""
    hist = HistoryPolicy.KEEP_ALL if q.get("history") == "keep_all" else HistoryPolicy.KEEP_LAST
    rel = (
        ReliabilityPolicy.BEST_EFFORT if q.get("reliability") == "best_effort" else ReliabilityPolicy.RELIABLE
    )
    dur = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if q.get("durability") == "transient_local"
        else DurabilityPolicy.VOLATILE
    )
    # A replay faster than real time sends bursts: keep at least 100 messages of history so a
    # recorded depth of 1-10 does not drop messages a reliable subscriber would have had live.
    depth = int(q.get("depth", 10) or 10)
    if dur == DurabilityPolicy.VOLATILE:
        depth = max(depth, 100)
    return QoSProfile(history=hist, depth=max(1, depth), reliability=rel, durability=dur)


def subscription_for(offered: list[QoSProfile]) -> QoSProfile:
    """What a recorder subscribes with to match every publisher (rosbag2's adaptive rule):
    reliable only if all publishers are, transient-local only if all publishers are."""
    rel = (
        ReliabilityPolicy.RELIABLE
        if offered and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
        else ReliabilityPolicy.BEST_EFFORT
    )
    dur = (
        DurabilityPolicy.TRANSIENT_LOCAL
        if offered and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
        else DurabilityPolicy.VOLATILE
    )
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=rel, durability=dur)
