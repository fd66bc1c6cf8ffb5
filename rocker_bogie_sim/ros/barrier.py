"""The lockstep protocol's plain-Python parts: the two messages (``Tick``, ``Ready``), the
messages a node holds until a tick announces them (``Inbox``) and the coordinator's bookkeeping
(``Barrier``: who is due, when the next round is). The protocol is described in ``sync``'s
module docstring; ``sync`` puts these parts on rclpy (``Coordinator``, ``Participant``).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..errors import ProtocolError
from . import topics

__all__ = [
    "TICK_TOPIC",
    "READY_TOPIC",
    "UNTRACKED_NAMES",
    "MAX_DELTA_ROUNDS",
    "Tick",
    "Ready",
    "Reader",
    "Inbox",
    "Member",
    "Barrier",
    "ns_of",
    "seconds_of",
    "tracked",
]

TICK_TOPIC = topics.SYNC_TICK
READY_TOPIC = topics.SYNC_READY
#: Topics never counted: ROS's own, /clock (the world's time is the tick's), /diagnostics (wall-clock
#: figures), the protocol's.
UNTRACKED_NAMES = ("/parameter_events", "/rosout", "/clock", "/diagnostics")
#: Rounds at one simulated time before the barrier moves time on anyway (a livelock guard).
MAX_DELTA_ROUNDS = 1000
_STATES = ("join", "ready", "busy", "leave")
_SEQ = "seq:"


def ns_of(t: float) -> int:
    """Simulated seconds as integer nanoseconds (the protocol's times)."""
    return int(round(float(t) * 1e9))


def seconds_of(ns: int) -> float:
    return ns * 1e-9


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def tracked(topic: str) -> bool:
    """Whether lockstep counts the messages of ``topic`` (a fully qualified name)."""
    return (
        topic not in UNTRACKED_NAMES
        and not topic.endswith("/" + TICK_TOPIC)
        and not topic.endswith("/" + READY_TOPIC)
    )


def _names(text: str) -> tuple[str, ...]:
    return tuple(sorted(n for n in text.split(",") if n))


def _int(values: Mapping[str, str], key: str, what: str) -> int:
    try:
        return int(values[key])
    except (KeyError, ValueError):
        raise ProtocolError(f"{what}: '{key}' = {values.get(key)!r}, needs a whole number") from None


# -- the two messages -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Tick:
    """One round: the world at ``time_ns``; ``due`` must answer; ``seqs`` topic -> (writer
    instance, messages published)."""

    round: int
    time_ns: int
    due: frozenset[str]
    members: frozenset[str]
    seqs: Mapping[str, tuple[str, int]]
    timeout: float = 10.0  # the coordinator's sync_timeout, wall s

    def to_msg(self, coordinator: str) -> DiagnosticArray:
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK, name=TICK_TOPIC, hardware_id=coordinator, message=f"round {self.round}"
        )
        st.values = [
            KeyValue(key="round", value=str(self.round)),
            KeyValue(key="due", value=",".join(sorted(self.due))),
            KeyValue(key="members", value=",".join(sorted(self.members))),
            KeyValue(key="timeout_s", value=repr(float(self.timeout))),
        ] + [KeyValue(key=_SEQ + t, value=f"{inst}:{n}") for t, (inst, n) in sorted(self.seqs.items())]
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = _stamp(self.time_ns)
        return msg

    @classmethod
    def from_msg(cls, msg: DiagnosticArray) -> "Tick":
        if len(msg.status) != 1 or msg.status[0].name != TICK_TOPIC:
            raise ProtocolError(f"{TICK_TOPIC}: needs one status named '{TICK_TOPIC}'")
        values = {kv.key: kv.value for kv in msg.status[0].values}
        seqs = {}
        for k, v in values.items():
            if k.startswith(_SEQ):
                inst, _, n = v.rpartition(":")
                try:
                    seqs[k[len(_SEQ) :]] = (inst, int(n))
                except ValueError:
                    raise ProtocolError(f"{TICK_TOPIC}: '{k}' = {v!r}, needs '<instance>:<count>'") from None
        try:
            timeout = float(values.get("timeout_s", "10.0"))
        except ValueError:
            raise ProtocolError(f"{TICK_TOPIC}: timeout_s = {values['timeout_s']!r}, needs seconds") from None
        return cls(
            _int(values, "round", TICK_TOPIC),
            _ns(msg.header.stamp),
            frozenset(_names(values.get("due", ""))),
            frozenset(_names(values.get("members", ""))),
            seqs,
            timeout,
        )


@dataclass(frozen=True)
class Ready:
    """A participant's answer (``state`` ready), heartbeat (busy), join or leave."""

    participant: str
    instance: str
    state: str
    round: int
    time_ns: int = 0
    until_ns: int | None = None
    wake: tuple[str, ...] | None = None  # None: every topic it reads
    reads: tuple[str, ...] = ()
    seqs: Mapping[str, int] = field(default_factory=dict)
    latest: tuple[str, ...] = ()  # of ``reads``: only the newest message is used, at its rounds
    holds: tuple[str, ...] = ()  # of its command topics: the last command stands while it is a member

    def to_msg(self) -> DiagnosticArray:
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK, name=self.participant, hardware_id=self.instance, message=self.state
        )
        st.values = [
            KeyValue(key="round", value=str(self.round)),
            KeyValue(key="until_ns", value="inf" if self.until_ns is None else str(int(self.until_ns))),
            KeyValue(key="wake", value="*" if self.wake is None else ",".join(self.wake)),
            KeyValue(key="reads", value=",".join(self.reads)),
            KeyValue(key="latest", value=",".join(self.latest)),
            KeyValue(key="holds", value=",".join(self.holds)),
        ] + [KeyValue(key=_SEQ + t, value=str(int(n))) for t, n in sorted(self.seqs.items())]
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = _stamp(self.time_ns)
        return msg

    @classmethod
    def from_msg(cls, msg: DiagnosticArray) -> "Ready":
        if len(msg.status) != 1 or not msg.status[0].name:
            raise ProtocolError(f"{READY_TOPIC}: needs one status named after the participant")
        st = msg.status[0]
        if st.message not in _STATES:
            raise ProtocolError(f"{READY_TOPIC} from {st.name}: state {st.message!r}, allowed {_STATES}")
        values = {kv.key: kv.value for kv in st.values}
        until = values.get("until_ns", "inf")
        try:
            until_ns = None if until == "inf" else int(until)
        except ValueError:
            raise ProtocolError(f"{READY_TOPIC} from {st.name}: until_ns = {until!r}") from None
        wake = values.get("wake", "*")
        seqs = {}
        for k, v in values.items():
            if k.startswith(_SEQ):
                try:
                    seqs[k[len(_SEQ) :]] = int(v)
                except ValueError:
                    raise ProtocolError(f"{READY_TOPIC} from {st.name}: '{k}' = {v!r}") from None
        return cls(
            st.name,
            st.hardware_id,
            st.message,
            _int(values, "round", f"{READY_TOPIC} from {st.name}"),
            _ns(msg.header.stamp),
            until_ns,
            None if wake == "*" else _names(wake),
            _names(values.get("reads", "")),
            seqs,
            _names(values.get("latest", "")),
            _names(values.get("holds", "")),
        )


# -- holding messages until they are announced -------------------------------------------------


class _Stream:
    __slots__ = ("instance", "released", "buffer", "baseline")

    def __init__(self) -> None:
        self.instance: str | None = None  # the writer instance last announced
        self.released = 0  # highest sequence number delivered since that instance was announced
        self.buffer: deque = deque()  # (seq, deliver) in arrival order
        self.baseline = 0  # announced when this node joined: not waited for

    @property
    def seen(self) -> int:
        """The highest sequence number received (delivered or held)."""
        return max(self.released, max((q for q, _ in self.buffer), default=0))


#: A reader: (its topic, its number among the subscriptions one participant holds).
Reader = tuple[str, int]


class Inbox:
    """The messages a node's readers received on tracked topics, held until a tick announces
    them. Each reader (a subscription) is a stream of its own: two subscriptions of one topic
    each wait for the announced message.

    ``take`` each message with its reader, its sequence number and a ``deliver`` callable;
    ``missing`` the readers whose announced message has not arrived; ``release`` delivers
    every held message the announcement covers. While ``passing`` (the node has not joined)
    every message is delivered at once, and counted; from then until the first announcement
    everything is held; a topic no announcement names is not tracked and its messages are
    delivered at once."""

    def __init__(self) -> None:
        self.streams: dict[Reader, _Stream] = {}
        self.announced: Mapping[str, tuple[str, int]] | None = None
        self.known: set[str] = set()  # every topic an announcement has named
        self.passing = True

    def take(self, reader: Reader, seq: int | None, deliver: Callable[[], None]) -> bool:
        """Hold (True) or deliver now (False: before joining, or on a topic no announcement
        has named)."""
        s = self.streams.setdefault(reader, _Stream())
        if self.passing or (self.announced is not None and reader[0] not in self.known):
            deliver()
            s.released = max(s.released, int(seq or 0))
            return False
        s.buffer.append((int(seq or 0), deliver))
        return True

    def set_baseline(self, seqs: Mapping[str, tuple[str, int]], readers: Iterable[Reader]) -> None:
        """What was announced when these readers joined (the node joining, or a subscription
        made later): those messages are not waited for."""
        self.known.update(seqs)
        for reader in readers:
            if reader[0] in seqs:
                inst, n = seqs[reader[0]]
                s = self.streams.setdefault(reader, _Stream())
                self._follow(s, inst, n)
                s.baseline = n

    @staticmethod
    def _follow(s: _Stream, instance: str, n: int) -> None:
        if s.instance != instance:
            if s.instance is not None:  # a new writer (the node restarted): numbers start again
                s.baseline = 0
                s.released = 0
            s.instance = instance

    def missing(self, seqs: Mapping[str, tuple[str, int]], readers: Iterable[Reader]) -> list[str]:
        """Readers (of ``readers``) whose announced message has not arrived yet."""
        self.known.update(seqs)
        out = []
        for reader in sorted(readers):
            topic = reader[0]
            if topic not in seqs:
                continue
            inst, n = seqs[topic]
            s = self.streams.setdefault(reader, _Stream())
            self._follow(s, inst, n)
            if n > s.baseline and s.seen < n:
                out.append(f"{topic} #{n} (have #{s.seen})")
        return out

    def release(self, seqs: Mapping[str, tuple[str, int]]) -> int:
        """Deliver every held message the announcement ``seqs`` covers (readers in topic
        order, then in the order they were made); messages of topics it does not name are
        delivered too (not tracked). Returns how many."""
        self.announced = dict(seqs)
        self.known.update(seqs)
        done = 0
        for reader in sorted(self.streams):
            s = self.streams[reader]
            if reader[0] in seqs:
                inst, n = seqs[reader[0]]
                self._follow(s, inst, n)
            else:
                n = None
            keep: deque = deque()
            while s.buffer:
                seq, deliver = s.buffer.popleft()
                if n is None or seq <= n:
                    deliver()
                    s.released = max(s.released, seq)
                    done += 1
                else:
                    keep.append((seq, deliver))
            s.buffer = keep
        return done


# -- the coordinator's bookkeeping -----------------------------------------------------------


@dataclass
class Member:
    name: str
    instance: str
    until_ns: int | None = None
    wake: frozenset[str] | None = None
    reads: frozenset[str] = frozenset()
    latest: frozenset[str] = frozenset()  # of reads: only the newest message is used
    holds: frozenset[str] = frozenset()  # command topics whose last message stands while a member
    seqs: dict[str, int] = field(default_factory=dict)
    answered: int = -1  # the last round it answered
    seen: dict[str, tuple[str, int]] = field(default_factory=dict)  # its wake topics when last due
    heard: float = 0.0  # wall time of its last message (s, monotonic)
    dropped: bool = False
    fresh: bool = True  # joined and not yet due

    def wakes_on(self, topic: str) -> bool:
        return topic in (self.reads if self.wake is None else self.wake)


class Barrier:
    """Who is in the barrier, who is due, and when the next round is (no ROS).

    ``hear`` every sync/ready; ``pending`` lists the due members that have not answered the
    round (and drops those silent for ``timeout`` wall seconds); when it is empty,
    ``next_time`` says when the next round is (the same time while a member has news on a
    topic it wakes on, else the earliest ``until``; None: nobody limits the world) and
    ``begin`` starts it. ``own`` holds the coordinator's own topics' counts.
    """

    def __init__(
        self, instance: str, expected: Iterable[str] = (), timeout: float = 10.0, clock=time.monotonic
    ):
        self.instance = instance
        self.expected = frozenset(expected)
        self.timeout = float(timeout)
        self.clock = clock
        self.round = 0
        self.time_ns = 0
        self.members: dict[str, Member] = {}
        self.due: frozenset[str] = frozenset()
        self.own: dict[str, int] = {}
        self.delta_rounds = 0
        self.started = not self.expected
        self.ever: set[str] = set()
        self.drops = 0
        self.notes: list[str] = []  # what happened, for the coordinator's log

    # -- messages in ----------------------------------------------------------------------------
    def hear(self, r: Ready) -> None:
        now = self.clock()
        m = self.members.get(r.participant)
        if r.state == "leave":
            if m is not None and m.instance == r.instance:
                del self.members[r.participant]
                self.notes.append(f"{r.participant} left")
            return
        if m is None or m.instance != r.instance or m.dropped:
            how = (
                "joined"
                if m is None and r.participant not in self.ever
                else "came back"
                if m is not None and m.instance == r.instance
                else "rejoined (restarted)"
            )
            old_seen = m.seen if m is not None and m.instance == r.instance else {}
            m = Member(r.participant, r.instance, seen=dict(old_seen))
            self.members[r.participant] = m
            self.ever.add(r.participant)
            self.notes.append(f"{r.participant} {how} at t = {seconds_of(self.time_ns):.3f} s")
            if not self.started and self.expected <= self.ever:
                self.started = True
        m.heard = now
        m.seqs = dict(r.seqs)
        m.reads = frozenset(r.reads)
        m.latest = frozenset(r.latest) & m.reads
        m.holds = frozenset(r.holds)
        m.wake = None if r.wake is None else frozenset(r.wake)
        if r.state == "join" and m.fresh:
            m.until_ns = r.until_ns
        elif r.state == "ready" and r.round == self.round:
            m.until_ns = r.until_ns
            m.answered = r.round

    # -- the round ------------------------------------------------------------------------------
    def active(self) -> list[Member]:
        return [m for m in self.members.values() if not m.dropped]

    def pending(self) -> list[str]:
        """Due members that have not answered this round; those silent for ``timeout`` wall
        seconds are dropped first (``notes`` says so)."""
        now = self.clock()
        out = []
        for name in sorted(self.due):
            m = self.members.get(name)
            if m is None or m.dropped or m.answered >= self.round:
                continue
            if now - m.heard > self.timeout:
                m.dropped = True
                self.drops += 1
                self.notes.append(
                    f"{name} dropped from the barrier: no answer to round {self.round} "
                    f"(t = {seconds_of(self.time_ns):.3f} s) for {self.timeout:g} s (wall clock)"
                )
                continue
            out.append(name)
        return out

    def waiting(self) -> list[str]:
        """Due members that have not answered this round (nobody is dropped here)."""
        return [
            n
            for n in sorted(self.due)
            if n in self.members and not self.members[n].dropped and self.members[n].answered < self.round
        ]

    def dropped(self) -> list[str]:
        return sorted(m.name for m in self.members.values() if m.dropped)

    def announced(self) -> dict[str, tuple[str, int]]:
        """Topic -> (writer instance, messages published): every member's, and the
        coordinator's own."""
        out = {t: (self.instance, n) for t, n in self.own.items()}
        for m in self.members.values():
            for t, n in m.seqs.items():
                out[t] = (m.instance, n)
        return out

    def _news(self, m: Member, announced) -> bool:
        return any(m.wakes_on(t) and m.seen.get(t) != v for t, v in announced.items())

    def next_time(self) -> int | None:
        """When the next round is (ns): now while a member is fresh or has news on a topic it
        wakes on, else the earliest ``until`` (None: no member limits the world)."""
        ann = self.announced()
        active = self.active()
        if self.delta_rounds < MAX_DELTA_ROUNDS and any(m.fresh or self._news(m, ann) for m in active):
            return self.time_ns
        untils = [m.until_ns for m in active if m.until_ns is not None]
        if not untils:
            return None
        lo = min(untils)
        if lo <= self.time_ns and self.delta_rounds >= MAX_DELTA_ROUNDS:
            self.notes.append(
                f"{MAX_DELTA_ROUNDS} rounds at t = {seconds_of(self.time_ns):.3f} s: time moves on (livelock)"
            )
            return self.time_ns + 1
        return max(self.time_ns, lo)

    def holds(self, topic: str, seq: int | None) -> bool:
        """Whether the command numbered ``seq`` (its writer's publication sequence number) on
        ``topic`` is held: a member in the barrier (not dropped) holds the topic, will be asked
        again (a finite ``until``: the world cannot pass it without the member), and that
        command is the last one the member announced on it (not another writer's)."""
        return seq is not None and any(
            topic in m.holds and m.until_ns is not None and m.seqs.get(topic) == seq for m in self.active()
        )

    def wakes_on(self, topic: str) -> bool:
        """Whether a message on ``topic`` makes some member due at once."""
        return any(m.wakes_on(topic) for m in self.active())

    def latest_readers(self, topic: str) -> int | None:
        """How many members read ``topic``, when each of them uses only its newest message at
        its rounds (``latest``) and none wakes on it; None when some member needs every
        message. The coordinator may then send only a round's newest message, just before the
        tick, provided nobody else subscribes."""
        n = 0
        for m in self.active():
            if m.wakes_on(topic):  # woken by each message (also one that does not read it)
                return None
            if topic in m.reads:
                if topic not in m.latest:
                    return None
                n += 1
        return n

    def begin(self, time_ns: int) -> Tick:
        """Start the next round at ``time_ns`` (>= the current time)."""
        time_ns = max(int(time_ns), self.time_ns)
        self.delta_rounds = self.delta_rounds + 1 if time_ns == self.time_ns and self.round else 0
        self.round += 1
        self.time_ns = time_ns
        ann = self.announced()
        due = []
        for m in self.active():
            if m.fresh or (m.until_ns is not None and m.until_ns <= time_ns) or self._news(m, ann):
                due.append(m.name)
                m.fresh = False
                m.seen = {t: v for t, v in ann.items() if m.wakes_on(t)}
                m.heard = max(m.heard, self.clock())  # its silence counts from this round's start
        self.due = frozenset(due)
        members = frozenset(m.name for m in self.active())
        return Tick(self.round, time_ns, self.due, members, ann, self.timeout)
