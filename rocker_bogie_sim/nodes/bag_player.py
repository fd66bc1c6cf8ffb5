"""bag_player node: replays a bag's topics with their recorded timing and QoS.

Parameters: ``bag`` (directory), ``rate`` (playback speed factor), ``start_offset`` (s into the
bag), ``loop``, ``topics`` (only these; empty = all), ``clock`` (publish /clock: the bag's own
/clock messages if it has them, else the log time of each message), ``prefix`` (a namespace
put in front of every replayed topic but /clock, e.g. to replay into a test's namespace),
``exit_when_done``. With ``sync`` the player is the lockstep coordinator (ros/sync.py) in the
simulator's place: the bag's time advances only as far as every participant
(``sync_participants``, e.g. a path_planner under test) allows, each round at the next time a
participant asks for or the next message's, the messages up to it published first, so a
replay gives the same decisions however loaded the machine (``rate`` is then unused).
Types without Python type support (e.g. tf2_msgs or rocker_bogie_sim_msgs
where interfaces/build.py could not build them) are skipped with a note. Messages are published
as the recorded bytes.
"""

from __future__ import annotations

import time

from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rosgraph_msgs.msg import Clock

from ..bags.reader import BagReader
from ..ros import conversions as cv, qos
from ..ros.interfaces import message_class
from ..ros.params import Param, declare_all, values
from ..ros.runner import run_node
from ..ros.sync import Coordinator

__all__ = ["BagPlayerNode", "main"]

PARAMS = {
    "bag": Param("", "bag directory to replay", read_only=True),
    "rate": Param(1.0, "playback speed factor", (0.01, 1000.0), read_only=True),
    "start_offset": Param(0.0, "seconds into the bag to start from", (0.0, 1.0e7), read_only=True),
    "loop": Param(False, "start over at the end", read_only=True),
    "topics": Param([""], "replay only these topics (empty: all)", read_only=True),
    "clock": Param(True, "publish /clock from the bag", read_only=True),
    "prefix": Param("", "namespace put in front of each replayed topic except /clock", read_only=True),
    "exit_when_done": Param(True, "end the process after the last message", read_only=True),
    "sync": Param(False, "lockstep: the bag's time waits for every participant", read_only=True),
    "sync_participants": Param([""], "who the lockstep waits for (node names)", read_only=True),
    "sync_timeout": Param(
        10.0, "wall seconds before a silent participant is dropped", (0.1, 3600.0), read_only=True
    ),
    "start_delay": Param(
        0.5, "wall seconds to wait for subscribers before the first message", (0.0, 60.0), read_only=True
    ),
}


class BagPlayerNode(Node):
    def __init__(self, **kw):
        super().__init__("bag_player", **kw)
        declare_all(self, PARAMS)
        p = values(self, PARAMS)
        if not p["bag"]:
            raise ValueError("parameter 'bag' is required: the bag directory to replay")
        self.reader = BagReader(p["bag"])
        wanted = [t for t in p["topics"] if t]
        self.prefix = "/" + p["prefix"].strip("/") if p["prefix"].strip("/") else ""
        self.publishers_ = {}
        self.latched: set[str] = set()  # recorded transient-local
        self.latched_sent = False
        self.skipped = []
        for topic, info in self.reader.topics.items():
            if wanted and topic not in wanted:
                continue
            if topic == "/clock" and not p["clock"]:
                continue
            cls = message_class(info["type"])
            if cls is None:
                self.skipped.append(topic)
                continue
            name = topic if topic == "/clock" else self.prefix + topic
            profile = qos.from_bag_qos(info["qos"][0]) if info["qos"] else qos.COMMAND
            self.publishers_[topic] = self.create_publisher(cls, name, profile)
            if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                self.latched.add(topic)
        if self.skipped:
            self.get_logger().info(f"not replayed (no Python type support here): {', '.join(self.skipped)}")
        self.own_clock = p["clock"] and "/clock" not in self.reader.topics
        self.pub_clock = self.create_publisher(Clock, "/clock", qos.CLOCK) if self.own_clock else None
        self.rate = p["rate"]
        self.offset_ns = int(p["start_offset"] * 1e9)
        self.loop = p["loop"]
        self.exit_when_done = p["exit_when_done"]
        self.finished = False
        self.played = 0
        self._restart()
        self.t_begin = time.monotonic() + p["start_delay"]
        self.coordinator = None
        if p["sync"]:
            self.coordinator = Coordinator(self, [n for n in p["sync_participants"] if n], p["sync_timeout"])
            self.coordinator.scan()  # every publication from here on is counted
            self.coordinator.beacon()  # sync is on: nodes that see this join
        self.timer = self.create_timer(
            0.002,
            self.step_sync if p["sync"] else self.step_once,
            clock=RclClock(clock_type=ClockType.STEADY_TIME),
        )

    def _restart(self) -> None:
        self.stream = (
            m
            for m in self.reader.messages(list(self.publishers_) or None)
            if m.topic in self.publishers_ and m.log_time_ns >= self.reader.start_ns + self.offset_ns
        )
        self.pending = next(self.stream, None)
        self.first_ns = None
        self.wall0 = None

    def step_once(self) -> None:
        """Publish every message whose time has come."""
        if self.finished or time.monotonic() < self.t_begin:
            return
        now = time.monotonic()
        while self.pending is not None:
            m = self.pending
            if self.first_ns is None:
                self.first_ns, self.wall0 = m.log_time_ns, now
            due = self.wall0 + (m.log_time_ns - self.first_ns) * 1e-9 / self.rate
            if due > now:
                return
            if self.pub_clock is not None:
                self.pub_clock.publish(Clock(clock=cv.to_stamp(m.log_time_ns * 1e-9)))
            self.publishers_[m.topic].publish(m.data)
            self.played += 1
            self.pending = next(self.stream, None)
        if self.loop:
            self._restart()
            return
        self.finished = True
        self.get_logger().info(f"replayed {self.played} messages")

    def step_sync(self) -> None:
        """Lockstep: when the round is answered, the next one at the earliest of what the
        participants ask for and the next message's time, the messages up to it published
        first (the bag's own /clock among them)."""
        if self.finished or time.monotonic() < self.t_begin:
            return
        co = self.coordinator
        if not co.barrier.started and not self.latched_sent:
            # the latched topics of the bag's first instant (the terrain) go out before the clock
            # starts, as the simulator's do: a participant may wait for them to join
            self.latched_sent = True
            held = []
            while self.pending is not None and self.pending.log_time_ns <= self.reader.start_ns:
                m = self.pending
                if m.topic in self.latched:
                    self.publishers_[m.topic].publish(m.data)
                    self.played += 1
                else:
                    held.append(m)
                self.pending = next(self.stream, None)
            rest = self.stream
            self.stream = iter([*held[1:], *([self.pending] if self.pending is not None else []), *rest])
            self.pending = held[0] if held else next(self.stream, None)
        for _ in range(64):  # then the executor takes what arrived
            if not co.ready():
                return
            if self.pending is None:
                self.finished = True
                self.get_logger().info(f"replayed {self.played} messages")
                return
            now_ns = co.barrier.time_ns
            asked = co.next_time()
            target = self.pending.log_time_ns if asked is None else min(asked, self.pending.log_time_ns)
            target = max(target, now_ns)
            while self.pending is not None and self.pending.log_time_ns <= target:
                m = self.pending
                if self.pub_clock is not None:
                    self.pub_clock.publish(Clock(clock=cv.to_stamp(m.log_time_ns * 1e-9)))
                self.publishers_[m.topic].publish(m.data)
                self.played += 1
                self.pending = next(self.stream, None)
            co.tick(target)


def main(args=None) -> int:
    return run_node(BagPlayerNode, args, done=lambda node: node.finished and node.exit_when_done)


if __name__ == "__main__":
    raise SystemExit(main())
