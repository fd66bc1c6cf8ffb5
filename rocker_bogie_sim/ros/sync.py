"""Lockstep: simulated time advances only as far as every participant allows.

With the simulator's ``sync`` parameter on, the simulator is the coordinator of a barrier and
every other node that takes part (the path planner, the traversability node, the ``mission``
client, a bag recorder, the test harness, a user's node) is a participant. The world's clock
moves from one *round* to the next; a round is announced by a tick, and the world does not
move on until every participant due in that round has answered it. What a node computes then
depends only on simulated time, never on how fast the machine is or how loaded: the same
mission gives the same result at any real-time factor. Wall time only paces the simulation
(``real_time_factor``; 0 steps as soon as the barrier allows).

The protocol, on two plain topics relative to the simulator's namespace (any ROS 2 client
library can speak it; ``Participant`` below speaks it for rclpy nodes):

``sync/tick`` (diagnostic_msgs/DiagnosticArray, the simulator's, RELIABLE + TRANSIENT_LOCAL
depth 1, so a node starting late sees the current round at once). ``header.stamp``: the world's
simulated time t. One status named ``sync/tick`` with the values

* ``round``: the round's number (rounds at the same t follow each other: a message published in
  a round is delivered in a round at the same simulated time, so messages travel in zero
  simulated time; latency is modelled by the nodes themselves);
* ``due``: the participants that must answer this round, comma-separated;
* ``members``: every participant the simulator counts in the barrier;
* ``timeout_s``: its ``sync_timeout`` (a participant beats at least every quarter of it);
* ``seq:<topic>`` = ``<writer instance>:<n>``: for every topic a member publishes (and the
  simulator's own non-latched topics), how many messages its writer has published so far (the
  simulator's count may include a message it sends just after the tick: ``publish_later``).

A participant that is due waits until it has received, on each topic it reads, the message
whose publication sequence number (rmw's ``publication_sequence_number``) is the announced n,
hands its callbacks exactly the messages numbered up to n (topics in name order, each topic's
messages in order; later ones wait for a later round), does its work for time t, publishes
what it publishes, and answers.

``sync/ready`` (diagnostic_msgs/DiagnosticArray, RELIABLE + VOLATILE, each participant's).
``header.stamp``: the time of the tick answered. One status whose ``name`` is the
participant's (its node's fully qualified name), ``hardware_id`` an id of this process's
instance of it (a restarted node is a new instance), ``message`` its state: ``join`` (first
message; sent until the participant sees itself among the tick's members), ``ready`` (the
round is answered), ``busy`` (still working on the round: a heartbeat, sent at least every
quarter of ``sync_timeout``), ``leave`` (it goes; not waited for any more). Values:

* ``round``: the round answered (``join``: the last round seen);
* ``until_ns``: the simulated time (integer ns) the world may run to before this participant
  must be asked again, or ``inf``;
* ``wake``: topics (comma-separated, fully qualified) a new message on which makes it due at
  once, or ``*`` for every topic it reads;
* ``reads``: every topic it reads;
* ``latest``: of those, the topics it only uses the newest message of, at its rounds (the
  coordinator may send such a topic once a round, ``Coordinator.newest_only``);
* ``holds``: of the command topics it publishes, those whose last message stands while it is
  in the barrier and will be asked again: the simulator's command watchdog does not age the
  last command the participant announced on such a topic while it is a member with a finite
  ``until_ns`` (the world cannot pass that time without it), and counts ``command_timeout``
  from the moment it leaves, is dropped, answers ``until_ns`` = ``inf`` (idle) or another
  writer's command arrives, so an unchanged command need not be sent again to keep the rover
  driving;
* ``seq:<topic>`` = n: how many messages it has published on each topic it publishes.

Nothing hangs the world: a due participant that sends nothing for ``sync_timeout`` wall
seconds is dropped from the barrier (the simulator logs it and reports it in telemetry's
``sync_dropped``); its next message makes it a member again (a restarted node rejoins as a new
instance). A participant that waits for an announced message longer than that goes on without
it and logs which. Each tracked topic has one writer among the members (several writers'
sequence numbers cannot be told apart; order between them is then undefined). Messages that a
node published before a participant joined are not waited for.

The count a participant announces for a topic must be its writer's sequence number, which
counts every message since the publisher was made, also those sent before the node joined:
importing this module makes rclpy's ``Publisher.publish`` count its calls on the publisher
(``published``), so a node may publish before its participant exists.

Parts: ``Tick`` and ``Ready`` (the two messages), ``Inbox`` (the messages a node holds until
they are announced), ``Barrier`` (the coordinator's bookkeeping: who is due, when the next
round is), plain Python in ``barrier``; ``Coordinator`` (the simulator's side) and
``Participant`` (a node's side), here, put them on rclpy.
"""

from __future__ import annotations

import threading
import time
import uuid
from typing import Any, Callable, Iterable

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..errors import ProtocolError
from .barrier import READY_TOPIC, TICK_TOPIC, Barrier, Inbox, Reader, Ready, Tick, seconds_of, tracked
from .runner import take_messages

__all__ = [
    "TICK_QOS",
    "READY_QOS",
    "Coordinator",
    "Participant",
    "BUSY",
]

TICK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
READY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: What ``Participant`` on_tick returns to answer the round later (``Participant.finish``).
BUSY = object()


def _count_publications() -> None:
    """Make every rclpy Publisher count what it publishes (``published(pub)``): its DDS
    writer numbers the samples 1, 2, 3, ... from its creation, and lockstep announces that
    number. Idempotent."""
    from rclpy.publisher import Publisher

    if getattr(Publisher, "_rbs_counts", False):
        return
    publish = Publisher.publish

    def counted(self, msg) -> None:
        publish(self, msg)
        self._rbs_published = getattr(self, "_rbs_published", 0) + 1

    counted.__doc__ = publish.__doc__
    Publisher.publish = counted
    Publisher._rbs_uncounted = publish
    Publisher._rbs_counts = True


_count_publications()


def publish_later(pub) -> Callable[[Any], None]:
    """Count one message of ``pub`` now, so that the next tick announces it, and return the
    call that publishes it later (uncounted): for work the coordinator does after its tick,
    while the participants work on the round; a reader due in the round waits for the
    announced message as for any other. The calls must come in the order of the counts."""
    pub._rbs_published = published(pub) + 1
    return pub._rbs_uncounted


def published(pub) -> int:
    """How many messages ``pub`` has published since it was made (its writer's last sequence
    number)."""
    return getattr(pub, "_rbs_published", 0)


# -- rclpy glue: counting publishers, holding subscriptions ------------------------------------


#: Wall seconds between two looks of the coordinator at the barrier beyond which the gap counts
#: as its own deafness, not as a participant's silence.
DEAF_GAP = 0.25
#: Wall seconds a new publisher is given to match the subscriptions the graph knows of.
MATCH_TIMEOUT = 2.0


def wait_matched(pubs, node: Node, timeout: float = MATCH_TIMEOUT) -> list[str]:
    """Wait (polling the graph, bounded by ``timeout`` wall s) until each publisher of
    ``pubs`` has matched every subscription the graph knows on its topic, so that nothing it
    publishes is lost to discovery; returns the topics still short when the time ran out."""
    deadline = time.monotonic() + timeout
    short = list(pubs)
    while short:
        short = [p for p in short if p.get_subscription_count() < node.count_subscribers(p.topic_name)]
        if not short or time.monotonic() > deadline:
            break
        time.sleep(0.002)
    return [p.topic_name for p in short]


class _Instruments:
    """Counts the messages ``nodes`` publish and holds what their subscriptions receive in an
    ``Inbox`` (publishers and subscriptions made later are taken in by ``scan``, which returns
    the readers it took in)."""

    def __init__(
        self,
        nodes: Callable[[], Iterable[Node]],
        on_message: Callable[[], None],
        log: Callable[[str], None],
        latest: Iterable[str] = (),
    ):
        self.nodes = nodes
        self.on_message = on_message
        self.log = log
        self.latest = frozenset(latest)  # topics whose readers need only the newest message
        # (subscription, its node, the hold without the on_message call) of those readers
        self.latest_readers: list[tuple[Any, Node, Callable]] = []
        self.errors = 0
        self.inbox = Inbox()
        self.pubs: dict[str, list] = {}  # topic -> the publishers taken in
        self.readers: list[Reader] = []  # every subscription held, in the order taken in
        self.unwaited: set[Reader] = set()  # best-effort readers: not waited for
        self.unmatched: list[tuple[Any, Node]] = []  # publishers taken in, not yet known matched
        self._pubs: set[int] = set()
        self._subs: set[int] = set()
        self._size: tuple = ()

    @property
    def reads(self) -> set[str]:
        """The topics read."""
        return {t for t, _ in self.readers}

    @property
    def waited(self) -> list[Reader]:
        """The readers a round waits for (a best-effort one may never get a message)."""
        return [r for r in self.readers if r not in self.unwaited]

    def scan(self) -> list[Reader]:
        nodes = list(self.nodes())
        size = tuple(
            (
                len(n._publishers),
                len(n._subscriptions),
                id(n._publishers[-1]) if n._publishers else 0,
                id(n._subscriptions[-1]) if n._subscriptions else 0,
            )
            for n in nodes
        )
        if size == self._size:
            return []  # nothing made since the last scan (the common case: cheap)
        self._size = size
        new = []
        for node in nodes:
            for pub in list(node.publishers):
                if id(pub) not in self._pubs:
                    self._pubs.add(id(pub))
                    self._count(pub, node)
            for sub in list(node.subscriptions):
                if id(sub) not in self._subs:
                    self._subs.add(id(sub))
                    reader = self._hold(sub, node)
                    if reader:
                        new.append(reader)
        return new

    def check_matched(self) -> list[str]:
        """Wait (bounded) for the publishers taken in since the last call to match their
        topics' subscriptions; returns the topics that did not in time."""
        if not self.unmatched:
            return []
        pubs, self.unmatched = self.unmatched, []
        short = []
        for node in {id(n): n for _, n in pubs}.values():
            short += wait_matched([p for p, n in pubs if n is node], node)
        return short

    def _count(self, pub, node: Node) -> None:
        try:
            topic = pub.topic_name
        except Exception:  # noqa: BLE001 - destroyed meanwhile
            return
        if not tracked(topic):
            return
        self.unmatched.append((pub, node))
        self.pubs.setdefault(topic, []).append(pub)

    @property
    def counts(self) -> dict[str, int]:
        """Topic -> messages published on it so far (its writers' sequence numbers; several
        publishers of one topic are added up)."""
        return {t: sum(published(p) for p in pubs) for t, pubs in self.pubs.items()}

    def _hold(self, sub, node: Node) -> Reader | None:
        try:
            topic = sub.topic_name
        except Exception:  # noqa: BLE001 - destroyed meanwhile
            return None
        if not tracked(topic):
            return None
        from rclpy.subscription import Subscription

        reader = (topic, len(self.readers))
        self.readers.append(reader)
        qos = getattr(sub, "qos_profile", None)
        if qos is not None and qos.reliability == ReliabilityPolicy.BEST_EFFORT:
            self.unwaited.add(reader)
        callback = sub.callback
        with_info = sub._callback_type is Subscription.CallbackType.WithMessageInfo

        def hold(msg, info) -> bool:
            seq = (info or {}).get("publication_sequence_number")
            args = (msg, info) if with_info else (msg,)

            def deliver() -> None:
                try:
                    callback(*args)
                except Exception as exc:  # noqa: BLE001 - one bad message must not stop the round
                    self.errors += 1
                    self.log(f"the callback of subscription '{topic}' raised; dropped it: {exc!r}")

            return self.inbox.take(reader, seq, deliver)

        def held(msg, info) -> None:
            if hold(msg, info):
                self.on_message()

        sub.callback = held
        if topic in self.latest:
            self.latest_readers.append((sub, node, hold))
        return reader

    def park_latest(self, on: bool) -> None:
        """Leave the ``latest`` readers out of their executors' waits (on) or wait on them
        again; nothing where the executor cannot park (``runner.GuardedExecutor`` can)."""
        for sub, node, _ in self.latest_readers:
            ex = node.executor
            if hasattr(ex, "park"):
                ex.park(sub) if on else ex.unpark(sub)

    def take_parked(self) -> None:
        """Take what the parked ``latest`` readers hold into the inbox (no ``on_message``)."""
        for sub, node, hold in self.latest_readers:
            ex = node.executor
            if hasattr(ex, "parked") and ex.parked(sub):
                for msg, info in take_messages(sub):
                    hold(msg, info)


# -- the simulator's side -----------------------------------------------------------------------


class Coordinator:
    """The barrier on the simulator's node: publishes ``sync/tick``, hears ``sync/ready``,
    counts the node's own publications and holds its command subscriptions until the
    commands are announced. ``ready()`` says whether the round is answered (and delivers the
    commands); ``tick(t)`` starts the next one. ``on_change`` is called when a participant's
    message arrives (the node then tries to go on at once)."""

    def __init__(
        self,
        node: Node,
        expected: Iterable[str] = (),
        timeout: float = 10.0,
        on_change: Callable[[], None] | None = None,
    ):
        self.node = node
        self.instance = uuid.uuid4().hex[:12]
        ns = node.get_namespace().rstrip("/")
        self.expected = tuple(n if n.startswith("/") else f"{ns}/{n}" for n in expected)
        self.barrier = Barrier(self.instance, self.expected, timeout)
        self.on_change = on_change or (lambda: None)
        self.instruments = _Instruments(
            lambda: [node], self.on_change, lambda text: node.get_logger().error(text)
        )
        self.instruments.inbox.passing = False  # commands wait for their round from the start
        self.pub_tick = node.create_publisher(DiagnosticArray, TICK_TOPIC, TICK_QOS)
        node.create_subscription(DiagnosticArray, READY_TOPIC, self._on_ready, READY_QOS)
        self.log = node.get_logger()
        self.round_wall = time.monotonic()
        self._waiting_logged = 0.0
        self._missing_logged = -1
        self._readers: dict[str, int] = {}  # topic -> members known to read it, matched
        self._based: set[tuple[str, str]] = set()  # members whose earlier messages are not waited for
        self._last_ready = time.monotonic()
        self.rejected = 0

    def scan(self) -> None:
        """Take in the node's publishers and subscriptions made since the last call."""
        self.instruments.scan()

    def _on_ready(self, msg: DiagnosticArray) -> None:
        try:
            r = Ready.from_msg(msg)
        except ProtocolError as exc:
            self.rejected += 1
            self.log.warning(f"sync/ready ignored: {exc}", throttle_duration_sec=1.0)
            return
        members = len(self.barrier.active())
        self.barrier.hear(r)
        self._flush_notes()
        if not self.barrier.started or len(self.barrier.active()) != members:
            self.beacon()  # the joiner sees itself among the members
        self.on_change()

    def _flush_notes(self) -> None:
        for note in self.barrier.notes:
            if "dropped" in note or "livelock" in note:  # rclpy: one severity per call site
                self.log.warning(f"sync: {note}")
            else:
                self.log.info(f"sync: {note}")
        self.barrier.notes.clear()

    def ready(self) -> bool:
        """Whether every due participant has answered this round and every announced command
        has arrived; if so, the commands are delivered (their callbacks run) and True."""
        b = self.barrier
        now = time.monotonic()
        # This runs at least every loop_period while the world waits. A longer gap is time the
        # coordinator could not listen (a starved process, a wait for matching): nobody's silence.
        deaf = now - self._last_ready - DEAF_GAP
        if deaf > 0:
            for m in b.members.values():
                m.heard += deaf
        self._last_ready = now
        if not b.started:
            if now - self._waiting_logged > 5.0:
                self._waiting_logged = now
                missing = sorted(set(b.expected) - b.ever)
                self.log.info(f"sync: waiting for {', '.join(missing)} to join before the clock starts")
            return False
        pending = b.pending()
        self._flush_notes()
        if pending:
            return False
        self._match_readers()
        self.instruments.scan()
        b.own = dict(self.instruments.counts)
        ann = b.announced()
        inbox = self.instruments.inbox
        for m in b.active():  # what a participant published before it joined is not waited for
            if m.fresh and (m.name, m.instance) not in self._based:
                self._based.add((m.name, m.instance))
                inbox.set_baseline({t: (m.instance, n) for t, n in m.seqs.items()}, self.instruments.readers)
        missing = inbox.missing(ann, self.instruments.waited)
        if missing and now - self.round_wall < b.timeout:
            return False
        if missing and self._missing_logged != b.round:
            self._missing_logged = b.round
            self.log.warning(f"sync: round {b.round}: going on without {', '.join(missing)}")
        inbox.release(ann)
        return True

    def next_time(self) -> int | None:
        return self.barrier.next_time()

    def _match_readers(self) -> None:
        """When a member reads one of this node's topics that it did not before, wait
        (bounded) until the topic's publisher has matched that many readers, so that nothing
        published from now on is lost to discovery."""
        readers: dict[str, int] = {}
        for m in self.barrier.active():
            for t in m.reads:
                readers[t] = readers.get(t, 0) + 1
        grown = {t: n for t, n in readers.items() if n > self._readers.get(t, 0)}
        if not grown:
            return
        pubs = [p for p in self.node.publishers if p.topic_name in grown]
        deadline = time.monotonic() + MATCH_TIMEOUT
        while pubs and time.monotonic() < deadline:
            pubs = [p for p in pubs if p.get_subscription_count() < grown[p.topic_name]]
            if pubs:
                time.sleep(0.002)
        if pubs:
            self.log.warning(f"sync: readers not matched in time on {', '.join(p.topic_name for p in pubs)}")
        self._readers.update(grown)

    def tick(self, time_ns: int) -> Tick:
        """Start the next round at ``time_ns`` and announce it."""
        self.instruments.scan()
        self.barrier.own = dict(self.instruments.counts)
        t = self.barrier.begin(time_ns)
        self.round_wall = time.monotonic()
        self.pub_tick.publish(t.to_msg(self.instance))
        return t

    def beacon(self) -> None:
        """Announce the current round again (nobody due): before the clock starts, so that
        nodes see sync is on and that their join was heard."""
        self.instruments.scan()
        self.barrier.own = dict(self.instruments.counts)
        b = self.barrier
        members = frozenset(m.name for m in b.active())
        t = Tick(b.round, b.time_ns, frozenset(), members, b.announced(), b.timeout)
        self.pub_tick.publish(t.to_msg(self.instance))

    def has_fresh(self) -> bool:
        """Whether a participant joined since the last round (it needs the state anew)."""
        return any(m.fresh for m in self.barrier.active())

    def wakes_on(self, topic: str) -> bool:
        return self.barrier.wakes_on(topic)

    def holds(self, topic: str, seq: int | None) -> bool:
        """Whether a member holds the command numbered ``seq`` on ``topic`` (``Barrier.holds``)."""
        return self.barrier.holds(topic, seq)

    def newest_only(self, pub) -> bool:
        """Whether only a round's newest message on ``pub``'s topic is needed: each of its
        subscribers is a member that reads it as ``latest`` (``Barrier.latest_readers``); then
        the node may send it once a round: the newest, just before the tick (or counted before it
        and sent just after, as telemetry)."""
        n = self.barrier.latest_readers(pub.topic_name)
        return n is not None and pub.get_subscription_count() == n

    def status(self) -> dict[str, Any]:
        """For telemetry: who is in the barrier and who was dropped (names relative to the
        simulator's namespace)."""
        b = self.barrier
        ns = self.node.get_namespace().rstrip("/") + "/"
        rel = lambda n: n[len(ns) :] if n.startswith(ns) else n  # noqa: E731
        return {
            "sync_members": ",".join(sorted(rel(m.name) for m in b.active())),
            "sync_dropped": ",".join(rel(n) for n in b.dropped()),
            "sync_drops": b.drops,
        }


# -- a node's side ---------------------------------------------------------------------------------


class Participant:
    """A node (or several, e.g. a test's) taking part in the lockstep barrier.

    ``on_tick(t_ns)`` is called in every round this participant is due, after the messages
    announced for the round were handed to the nodes' callbacks; it does the node's work for
    simulated time t and returns the time (ns) it must be asked again at the latest (None:
    only when a message wakes it), or ``BUSY`` to answer later with ``finish(until)``.
    ``wake``: the topics a new message on which makes it due (None: every topic its nodes
    read). ``join_when()``: the participant joins the barrier once it holds (e.g. the
    terrain has arrived and the publishers have matched). ``now_ns``/``now_s``: the simulated
    time of the round being worked on; nodes stamp and time with it. ``on`` is True once a
    tick was seen (sync is on): then the node's own timers must leave the work to ``on_tick``.
    Heartbeats keep a participant that is still working (``BUSY``, or inside ``working()``)
    from being dropped. ``latest``: topics of which the node only ever uses the newest message
    (state it reads at its rounds, not a stream it integrates): subscribe to them with depth 1
    (``qos.STATE_LATEST``); between its rounds their readers are parked (left out of the
    executor's waits, ``runner.GuardedExecutor.park``), so a 20 Hz state stream does not wake
    the node for each message; a round hands their callbacks the newest announced message.
    ``holds``: command topics the node publishes whose last message stands while it is a
    member (the simulator's watchdog does not age it; the node need not send it again).
    """

    def __init__(
        self,
        node: Node,
        on_tick: Callable[[int], Any],
        *,
        name: str | None = None,
        wake: Iterable[str] | None = None,
        join_when: Callable[[], bool] | None = None,
        nodes: Callable[[], Iterable[Node]] | None = None,
        timeout: float = 10.0,
        latest: Iterable[str] = (),
        holds: Iterable[str] = (),
    ):
        self.node = node
        self.on_tick = on_tick
        self.name = name or node.get_fully_qualified_name()
        self.instance = uuid.uuid4().hex[:12]
        self.wake = None if wake is None else tuple(sorted(node.resolve_topic_name(t) for t in wake))
        self.holds = tuple(sorted(node.resolve_topic_name(t) for t in holds))
        self.join_when = join_when or (lambda: True)
        self.timeout = float(timeout)
        self.instruments = _Instruments(
            nodes or (lambda: [node]),
            self._try,
            lambda text: node.get_logger().error(text),
            latest=(node.resolve_topic_name(t) for t in latest),
        )
        self.instruments.scan()  # from now on what arrives is counted, and held once joined
        self.on = False
        self.joined = False
        self.member = False
        self.memberships = 0  # times this participant became a member (a rejoin counts anew)
        self.last_tick: Tick | None = None
        self.pending: Tick | None = None
        self.pending_wall = 0.0
        self.deferred: Tick | None = None
        self.done_round = -1
        self.now_ns = 0
        self.until_ns: int | None = None
        self.rounds = 0
        self._join_wall = -1e9
        self._missing_logged = -1
        self._working = 0
        self._closed = threading.Event()
        self.sub_tick = node.create_subscription(DiagnosticArray, TICK_TOPIC, self._on_tick, TICK_QOS)
        self.pub_ready = node.create_publisher(DiagnosticArray, READY_TOPIC, READY_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = node.create_timer(0.05, self._poll, clock=steady)
        # heartbeats come from a thread: a participant holding the world (BUSY, or working)
        # keeps its place also while nothing spins its executor
        self._heart = threading.Thread(target=self._heartbeats, daemon=True, name="sync-heartbeat")
        self._heart.start()

    @property
    def now_s(self) -> float:
        return seconds_of(self.now_ns)

    # -- joining ---------------------------------------------------------------------------------
    def _on_tick(self, msg: DiagnosticArray) -> None:
        try:
            tick = Tick.from_msg(msg)
        except ProtocolError as exc:
            self.node.get_logger().warning(f"sync/tick ignored: {exc}", throttle_duration_sec=1.0)
            return
        self.on = True
        self.last_tick = tick
        self.timeout = tick.timeout  # heartbeats and waits follow the coordinator's sync_timeout
        if not self.joined:
            self._join()
            return
        if self.name in tick.members:
            if not self.member:
                self.memberships += 1  # a new membership: what the coordinator knew may be gone
            self.member = True
        elif self.member and tick.round > self.done_round:  # dropped meanwhile: answer, rejoin
            self.member = False
            self._send("join", tick)
        if self.name in tick.due and tick.round > self.done_round:
            self.pending, self.pending_wall = tick, time.monotonic()
            self._try()

    def _join(self) -> None:
        if self.joined or self.last_tick is None or not self.join_when():
            return
        self.instruments.scan()
        self.instruments.check_matched()
        self.instruments.inbox.set_baseline(self.last_tick.seqs, self.instruments.readers)
        self.instruments.inbox.passing = False
        self.joined = True
        self._join_wall = time.monotonic()
        self._send("join", self.last_tick)

    def _poll(self) -> None:
        """Wall-clock housekeeping (it decides nothing the rover does): join when ready, repeat
        an unconfirmed join, heartbeats while busy, the wait for announced messages."""
        if not self.on:
            return
        now = time.monotonic()
        if not self.joined:
            self._join()
        elif not self.member and now - self._join_wall > 0.5 and self.pending is None:
            self._join_wall = now
            self._send("join", self.last_tick)
        if self.pending is not None:
            self._try()

    def _heartbeats(self) -> None:
        while not self._closed.wait(self.timeout / 4):
            if self.joined and (self.deferred is not None or self._working):
                try:
                    self._send("busy", self.deferred or self.last_tick, scan=False)
                except RuntimeError:  # the counts changed under it (a scan): next time
                    continue
                except Exception:  # noqa: BLE001 - the context is going away
                    return

    def _scan(self) -> None:
        """Take in new publishers and subscriptions; a subscription made after joining does
        not wait for what was announced before it existed."""
        new = self.instruments.scan()
        if new and self.last_tick is not None and self.joined:
            self.instruments.inbox.set_baseline(self.last_tick.seqs, new)

    # -- a round ---------------------------------------------------------------------------------
    def _try(self) -> None:
        tick = self.pending
        if tick is None or self.deferred is not None:
            return
        self._scan()
        self.instruments.take_parked()
        missing = self.instruments.inbox.missing(tick.seqs, self.instruments.waited)
        if missing:
            if time.monotonic() - self.pending_wall < self.timeout / 2:
                self.instruments.park_latest(False)  # the announced message is on its way
                return
            if self._missing_logged != tick.round:
                self._missing_logged = tick.round
                self.node.get_logger().warning(
                    f"sync: round {tick.round}: going on without {', '.join(missing)}"
                )
        self.pending = None
        self.now_ns = tick.time_ns  # the callbacks of the round's messages see its time
        self.instruments.inbox.release(tick.seqs)
        self.rounds += 1
        until = self.on_tick(tick.time_ns)
        if until is BUSY:
            self.deferred = tick
            self._send("busy", tick)
            return
        self._answer(tick, until)

    def finish(self, until: int | None) -> None:
        """Answer the round ``on_tick`` returned BUSY for."""
        tick, self.deferred = self.deferred, None
        if tick is not None:
            self._answer(tick, until)

    def _answer(self, tick: Tick, until) -> None:
        self.until_ns = None if until is None else int(until)
        self.done_round = tick.round
        self._scan()
        with self.working():  # heartbeats while it waits
            short = self.instruments.check_matched()  # what it publishes next reaches its readers
        if short:
            self.node.get_logger().warning(f"sync: publishers not matched in time: {', '.join(short)}")
        self.instruments.park_latest(True)  # until the next round it is due in
        self._send("ready", tick)

    def working(self):
        """``with participant.working(): ...``: heartbeats go on while the block runs (a
        look-ahead computed inside on_tick), so the participant is not dropped."""
        part = self

        class _Working:
            def __enter__(self):
                part._working += 1
                return self

            def __exit__(self, *exc):
                part._working -= 1
                return False

        return _Working()

    def _send(self, state: str, tick: Tick | None, scan: bool = True) -> None:
        if scan:
            self._scan()
        r = Ready(
            self.name,
            self.instance,
            state,
            tick.round if tick is not None else -1,
            tick.time_ns if tick is not None else 0,
            self.until_ns,
            self.wake,
            tuple(sorted(self.instruments.reads)),
            dict(self.instruments.counts),
            tuple(sorted(self.instruments.latest & self.instruments.reads)),
            self.holds,
        )
        self.pub_ready.publish(r.to_msg())

    def leave(self) -> None:
        """Leave the barrier (the world is not held for this participant any more); the
        heartbeats stop."""
        self._closed.set()
        self.instruments.park_latest(False)
        if self.joined:
            try:
                self._send("leave", self.last_tick, scan=False)
            except Exception:  # noqa: BLE001 - the context may be shutting down
                pass
            self.joined = False
