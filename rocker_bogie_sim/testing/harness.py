"""RosHarness: one rclpy context, executor and namespace for one test, and bounded waits.

The pattern of the project's own tests (docs: GUIDE "pub/sub integration tests without launch
files"): a fresh ``rclpy.Context`` initialised on the reserved domain, a
SingleThreadedExecutor on it, nodes made with that context and a namespace unique to the test,
and teardown that destroys every node, shuts the executor down and the context. Waits spin in
short slices until a predicate holds or a monotonic deadline passes; never a bare sleep.
"""

from __future__ import annotations

import importlib
import itertools
import os
import time
from typing import Any, Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor, TimeoutException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .errors import HarnessError, WaitTimeout

__all__ = ["RosHarness", "MessageLog", "message_type", "describe_message"]

_ns_counter = itertools.count()

#: How a probe subscribes when the topic has no publisher yet: reliable, volatile, deep.
PROBE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def message_type(msg_type: type | str) -> type:
    """A message class from itself or from its name, ``pkg/msg/Name`` (``pkg/Name`` too)."""
    if isinstance(msg_type, type):
        return msg_type
    parts = str(msg_type).split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise HarnessError(f"message type {msg_type!r}: give a message class or 'pkg/msg/Name'")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise HarnessError(f"message type {msg_type!r}: no such message class importable here") from None


def type_name(cls: type) -> str:
    mod = cls.__module__.split(".")
    return f"{mod[0]}/{mod[1] if len(mod) > 1 else 'msg'}/{cls.__name__}"


def describe_message(msg: Any, limit: int = 300) -> str:
    """A message as text for a failure message, cut to ``limit`` characters."""
    text = repr(msg)
    return text if len(text) <= limit else text[:limit] + "..."


class MessageLog:
    """Every message a probe subscription received on one topic, with a count."""

    def __init__(
        self,
        harness: "RosHarness",
        topic: str,
        msg_type: type | str,
        qos: QoSProfile | None = None,
        keep: int = 100,
    ):
        self.harness = harness
        self.cls = message_type(msg_type)
        probe = harness.probe
        self.topic = probe.resolve_topic_name(topic)
        self.messages: list[Any] = []
        self.count = 0
        self.keep = keep
        self.subscription = probe.create_subscription(
            self.cls, self.topic, self._take, qos or self._matching_qos()
        )

    def _matching_qos(self) -> QoSProfile:
        """rosbag2's rule: reliable and transient-local only when every publisher offers it, so
        a latched topic's last message arrives; with no publisher yet, reliable + volatile."""
        offered = [p.qos_profile for p in self.harness.probe.get_publishers_info_by_topic(self.topic)]
        if not offered:
            return PROBE_QOS
        rel = (
            ReliabilityPolicy.RELIABLE
            if all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
            else ReliabilityPolicy.BEST_EFFORT
        )
        dur = (
            DurabilityPolicy.TRANSIENT_LOCAL
            if all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            else DurabilityPolicy.VOLATILE
        )
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=rel, durability=dur)

    def _take(self, msg) -> None:
        self.count += 1
        self.messages.append(msg)
        if len(self.messages) > self.keep:
            del self.messages[0]

    def first(self, predicate: Callable[[Any], bool] | None = None):
        """The first kept message that satisfies ``predicate`` (any message without one), or None."""
        for m in self.messages:
            if predicate is None or predicate(m):
                return m
        return None

    def seen(self, predicate: Callable[[Any], bool] | None = None) -> str:
        """What arrived, for a failure message: the count, the last message, the publishers."""
        pubs = self.harness.probe.get_publishers_info_by_topic(self.topic)
        who = ", ".join(sorted({f"{p.node_namespace.rstrip('/')}/{p.node_name}" for p in pubs})) or "none"
        if self.count == 0:
            text = "no message arrived"
        else:
            text = f"{self.count} message(s) arrived" + (
                f", none satisfying {getattr(predicate, '__name__', 'the predicate')}" if predicate else ""
            )
            text += f"; the last: {describe_message(self.messages[-1])}"
        text += f"; publishers of {self.topic}: {who}"
        if not pubs:
            ns = self.harness.probe.get_namespace().rstrip("/") + "/"
            names = sorted(t for t, _ in self.harness.probe.get_topic_names_and_types() if t.startswith(ns))
            text += f"; topics in {ns}: {', '.join(names) or 'none'}"
        return text

    def close(self) -> None:
        if self.subscription is not None:
            self.harness.probe.destroy_subscription(self.subscription)
            self.subscription = None


class RosHarness:
    """One rclpy context, one SingleThreadedExecutor and one namespace for a test.

    ``add(node)`` puts a node under test on the executor; ``node(name)`` makes a plain node for
    publishing and subscribing; ``kw(**params)`` gives the constructor keywords that put a node
    of your own into this context and namespace. Everything is destroyed at ``close()`` (the
    ``ros_harness`` fixture calls it; ``with RosHarness(domain) as h:`` does too).
    """

    def __init__(self, domain_id: int, namespace: str | None = None):
        if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
            raise HarnessError(f"domain_id = {domain_id!r}: must be a whole number in [0, 232]")
        self.domain_id = domain_id
        self.namespace = (namespace or f"t{os.getpid()}_{next(_ns_counter)}").strip("/")
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.nodes: list[Node] = []
        self._probe: Node | None = None
        self.closed = False

    # -- nodes -------------------------------------------------------------------------------
    def add(self, node: Node) -> Node:
        """Spin ``node`` on this harness's executor and destroy it at close; returns it."""
        if node.context is not self.ctx:
            raise HarnessError(
                f"node {node.get_name()} was made in another context: construct it with "
                "**harness.kw() (context and namespace of this harness)"
            )
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove(self, node: Node) -> None:
        """Take ``node`` off the executor and destroy it now (not at close)."""
        if node in self.nodes:
            self.nodes.remove(node)
            self.executor.remove_node(node)
            node.destroy_node()
        if node is self._probe:
            self._probe = None

    def node(self, name: str) -> Node:
        """A plain node in this context and namespace, spun by the executor."""
        return self.add(rclpy.create_node(name, context=self.ctx, namespace=self.namespace))

    @property
    def probe(self) -> Node:
        """The harness's own node (``harness_probe``) that waits and probes subscribe on."""
        if self._probe is None:
            self._probe = self.node("harness_probe")
        return self._probe

    def kw(self, **params) -> dict:
        """Constructor keywords for a node: this context, this namespace, and ``params`` as
        parameter overrides, e.g. ``MyNode(**harness.kw(use_sim_time=True, speed=0.1))``."""
        return {
            "context": self.ctx,
            "namespace": self.namespace,
            "parameter_overrides": [Parameter(k, value=v) for k, v in params.items()],
        }

    # -- spinning ----------------------------------------------------------------------------
    def drain(self, limit: int = 10000) -> int:
        """Run every callback that is ready now, and those they make ready, until none is (or
        ``limit`` ran); never waits. Returns how many ran. Messages between nodes of one
        process are delivered while they are published, so one drain carries a published
        message through to every subscriber here, and their answers on."""
        done = 0
        while done < limit:
            try:
                handler, _, _ = self.executor.wait_for_ready_callbacks(timeout_sec=0.0)
            except TimeoutException:
                break
            handler()
            if handler.exception() is not None:
                raise handler.exception()
            done += 1
        return done

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 20.0) -> bool:
        """Spin in short slices until ``predicate()`` holds or ``timeout`` wall seconds pass;
        returns whether it holds (for ``assert harness.spin_until(...)``)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
            if predicate():
                return True
        return bool(predicate())

    def wait_until(
        self, predicate: Callable[[], bool], timeout: float, what: str, seen: Callable[[], str] | None = None
    ) -> None:
        """``spin_until`` that fails: WaitTimeout naming ``what`` was awaited for ``timeout``
        wall seconds and, from ``seen()``, what was seen instead."""
        if not self.spin_until(predicate, timeout):
            raise WaitTimeout(
                f"waited {timeout:g} s (wall clock) for {what}: " + (seen() if seen else "it did not happen")
            )

    def wait_for_message(
        self,
        topic: str,
        msg_type: type | str,
        timeout: float = 10.0,
        predicate: Callable[[Any], bool] | None = None,
        qos: QoSProfile | None = None,
    ):
        """The first message on ``topic`` (relative names resolve in this namespace) of
        ``msg_type`` (a class or 'pkg/msg/Name') that satisfies ``predicate``, within
        ``timeout`` wall seconds; WaitTimeout otherwise, naming the topic, the type and what
        arrived. Without ``qos`` the subscription matches the publishers present (latched
        topics deliver their last message). For a simulator stepped by the test use
        ``rover_sim.wait_for_message``, whose timeout is simulated time."""
        log = MessageLog(self, topic, msg_type, qos)
        try:
            self.wait_until(
                lambda: log.first(predicate) is not None,
                timeout,
                f"a message on {log.topic} ({type_name(log.cls)})",
                lambda: log.seen(predicate),
            )
            return log.first(predicate)
        finally:
            log.close()

    # -- teardown ------------------------------------------------------------------------------
    def close(self) -> None:
        """Destroy every node, shut the executor and the context down. Idempotent."""
        if self.closed:
            return
        self.closed = True
        for n in reversed(self.nodes):
            self.executor.remove_node(n)
            n.destroy_node()
        self.nodes.clear()
        self.executor.shutdown()
        self.ctx.try_shutdown()

    def __enter__(self) -> "RosHarness":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
