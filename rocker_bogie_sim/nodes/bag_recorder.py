"""bag_recorder node: records topics into a rosbag2 bag (metadata.yaml v9, MCAP storage),
writing the serialized bytes as received (raw subscriptions).

Parameters: ``output`` (bag directory; default rosbag2_<date>-<time> in the working
directory), ``topics`` (names, relative ones resolved in the node's namespace; default
everything the three nodes publish and take, /clock, /tf, /tf_static and robot_description
included; the simulator's per-step ``physics`` only when named), ``all_topics`` (record every
topic seen), ``split_size`` (bytes, 0 = off), ``split_duration`` (s, 0 = off), ``chunk_size``
(bytes), ``flush_period`` (wall s: the open chunk is written through at least this often, so
a SIGKILL loses at most the last ``flush_period`` of what was received, or the open chunk if
that fills sooner), ``compression`` (zstd | lz4 | none), ``discovery_period`` (s).
Subscriptions match the publishers' QoS as rosbag2 does (reliable and transient-local only when
every publisher is) and the offered profiles are written to the metadata. Log times come from
the node's clock (``use_sim_time:=true`` records simulated time). In lockstep (the simulator's
``sync``, ros/sync.py) the recorder is a participant woken by every message it records: the
world waits for it, so nothing is lost at any speed, and each message's log time is the
simulated time of the round it was published in. SIGINT or SIGTERM closes the
bag cleanly; after a SIGKILL, ``rocker_bogie bag recover <bag>`` restores all but the chunk
being written (at most the last ``flush_period``).
"""

from __future__ import annotations

import datetime
import time

from rclpy.clock import Clock, ClockType

from ..bags.writer import BagWriter, duration_ns
from ..errors import BagError
from ..ros import qos, topics
from ..ros.interfaces import message_class
from ..ros.params import Param, declare_all, values
from ..ros.runner import LeanNode, run_node
from ..ros.sync import Participant

__all__ = ["BagRecorderNode", "main", "DEFAULT_TOPICS"]

#: What the simulator, path_planner and traversability publish (and the goals they take):
#: the recorded topics of the one table (ros/topics.py).
DEFAULT_TOPICS = topics.recorded()

PARAMS = {
    "output": Param("", "bag directory to create (default rosbag2_<date>-<time>)", read_only=True),
    "topics": Param(
        list(DEFAULT_TOPICS), "topics to record (relative names resolve in this namespace)", read_only=True
    ),
    "all_topics": Param(False, "record every topic seen", read_only=True),
    "split_size": Param(0, "start a new file after this many bytes (0 = never)", (0, 2**40), read_only=True),
    "split_duration": Param(
        0.0, "start a new file after this many seconds of log time (0 = never)", (0.0, 1.0e7), read_only=True
    ),
    "chunk_size": Param(
        256 * 1024,
        "MCAP chunk size in bytes (a SIGKILL loses at most the open chunk)",
        (1024, 2**30),
        read_only=True,
    ),
    "flush_period": Param(
        1.0,
        "wall seconds: the open chunk is written through at least this often, so a SIGKILL "
        "loses at most the last flush_period of data (0: by chunk_size only)",
        (0.0, 3600.0),
        read_only=True,
    ),
    "compression": Param("zstd", "chunk compression: zstd, lz4 or none", read_only=True),
    "discovery_period": Param(0.5, "wall seconds between looks for new topics", (0.01, 60.0), read_only=True),
}


def rihs01(type_hash) -> str | None:
    """rclpy's TypeHash (version 1, 32 bytes) as the 'RIHS01_<hex>' string bags record."""
    value = getattr(type_hash, "value", None)
    if getattr(type_hash, "version", 0) != 1 or not value:
        return None
    return "RIHS01_" + bytes(value).hex()


class BagRecorderNode(LeanNode):
    def __init__(self, **kw):
        super().__init__("bag_recorder", **kw)
        declare_all(self, PARAMS)
        p = values(self, PARAMS)
        out = p["output"] or datetime.datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        self.writer = BagWriter(
            out,
            split_size=int(p["split_size"]),
            split_duration_ns=duration_ns(p["split_duration"]),
            chunk_size=int(p["chunk_size"]),
            compression=p["compression"],
            flush_period=p["flush_period"],
        )
        self.wanted = {self._absolute(t) if not t.startswith("/") else t for t in p["topics"]}
        self.subscribed: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False
        self.discover()
        self.sync = Participant(self, lambda t_ns: None, wake=None, join_when=self.all_subscribed)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = self.create_timer(p["discovery_period"], self.step_once, clock=steady)
        if p["flush_period"] > 0:  # see BagWriter.flush_if_due: a tenth of the period keeps the bound
            self.flush_timer = self.create_timer(0.1 * p["flush_period"], self.flush_if_due, clock=steady)
        self.get_logger().info(f"recording into {self.writer.path}")

    def all_subscribed(self) -> bool:
        """Join the lockstep barrier only once every wanted topic the tick announces (every
        topic of the simulator and of the participants) is recorded: the first round's
        messages are then in the bag on any machine."""
        tick = self.sync.last_tick
        if tick is None:
            return False
        self.discover()
        return all(t in self.subscribed for t in tick.seqs if self._wants(t))

    def _wants(self, topic: str) -> bool:
        return self.get_parameter("all_topics").value or topic in self.wanted

    def _absolute(self, name: str) -> str:
        ns = self.get_namespace().rstrip("/")
        return f"{ns}/{name}" if name and not name.startswith("/") else name

    def step_once(self) -> None:
        self.discover()

    def flush_if_due(self) -> None:
        if not self.closed:
            self.writer.flush_if_due()

    def discover(self) -> None:
        """Subscribe to wanted topics that have appeared, matching their publishers' QoS."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or not self._wants(topic):
                continue
            msgtype = types[0]
            cls = message_class(msgtype)
            if cls is None:  # no type support here: said once, and not waited for
                self.get_logger().warning(f"not recording {topic}: no Python type support for {msgtype}")
                self.subscribed[topic] = None
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            offered = [p.qos_profile for p in pubs]
            try:
                self.writer.add_topic(
                    topic, msgtype, [qos.to_bag_qos(q) for q in offered], rihs01(pubs[0].topic_type_hash)
                )
            except BagError as exc:
                self.get_logger().warning(f"not recording {topic}: {exc}")
                self.subscribed[topic] = None
                continue
            self.counts[topic] = 0
            self.subscribed[topic] = self.create_subscription(
                cls, topic, self._writer_for(topic), qos.subscription_for(offered), raw=True
            )
            self.get_logger().info(f"recording {topic} ({msgtype})")

    def _writer_for(self, topic: str):
        def cb(data: bytes) -> None:
            if self.closed:
                return
            now = self.sync.now_ns if self.sync.on else self.get_clock().now().nanoseconds
            self.writer.write(topic, data, max(0, now), time.time_ns())
            self.counts[topic] += 1

        return cb

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            path = self.writer.close()
            self.get_logger().info(f"bag closed: {path} ({sum(self.counts.values())} messages)")

    def destroy_node(self):
        self.sync.leave()
        self.close()
        return super().destroy_node()


def main(args=None) -> int:
    # SIGINT/SIGTERM: take what DDS already delivered, then close the bag (see run_node).
    return run_node(BagRecorderNode, args, progress=lambda node: sum(node.counts.values()))


if __name__ == "__main__":
    raise SystemExit(main())
