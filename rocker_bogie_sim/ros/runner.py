"""The small ``main`` every node's console script shares (the demo_nodes_py pattern): init,
build the node, spin, and on Ctrl-C, SIGTERM (rclpy's own signal handlers shut the context
down) or an external shutdown destroy the node and shut down. A bad parameter or input file
ends the process at start-up with the reason on stderr and exit status 2.

Nothing sent to a running node ends it: the executor (``GuardedExecutor``) logs an exception
raised in any callback, drops that message or request and keeps spinning (rclpy's own
executors re-raise it out of ``spin()``, which ends the process), and every service answers
a request whose callback raised (``answer_always``) instead of leaving the client waiting.

The executor also takes every message a ready subscription holds (up to ``TAKE_BATCH``) at
once: rclpy's SingleThreadedExecutor takes one per wait and rebuilds the wait set of all the
node's entities for each, which left the simulator unable to take 1 kHz of commands while it
stepped the model (docs/robustness.md). A subscription can be *parked* (``park``): left out of
the waits, its messages staying in its reader's history until its owner takes them; a lockstep
participant parks the readers of state it only needs the newest of between its rounds
(ros/sync.py), so the 20 Hz state does not wake the node for nothing.
"""

from __future__ import annotations

import signal
import sys
import time
import traceback
from contextlib import ExitStack
from typing import Callable

import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
    TimeoutObject,
    await_or_execute,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.utilities import timeout_sec_to_nsec

from ..errors import RockerBogieError
from ..lifetime import skip_exit_collection

__all__ = ["run_node", "GuardedExecutor", "LeanNode", "answer_always", "take_messages"]

#: Wall seconds between two logs of the same entity's failing callback.
ERROR_LOG_PERIOD = 1.0
#: The most messages taken from one ready subscription before the executor looks again.
TAKE_BATCH = 100


class GuardedExecutor(SingleThreadedExecutor):
    """A SingleThreadedExecutor that survives its callbacks: an exception raised in one is
    logged (naming the subscription, service or timer, with the traceback the first time)
    and counted in ``callback_errors``, and spinning goes on. KeyboardInterrupt, SystemExit
    and an external shutdown still end ``spin()``."""

    def __init__(self, *, context=None) -> None:
        super().__init__(context=context)
        self.callback_errors = 0
        self._logged: dict[int, tuple[float, int]] = {}
        self._wait_sets: dict[tuple, object] = {}  # entity counts -> the wait set kept for them
        self._gathered = None  # (the nodes' entity lists' ids, the entities)
        self._parked: set[int] = set()  # ids of the subscriptions left out of the waits

    def park(self, sub) -> None:
        """Leave subscription ``sub`` out of the waits until ``unpark``: what it receives stays
        in its reader's history (its QoS depth) for its owner to take. Call it from this
        executor's thread (a callback)."""
        self._parked.add(id(sub))

    def unpark(self, sub) -> None:
        """Wait on ``sub`` again from the next wait on (call it from a callback)."""
        self._parked.discard(id(sub))

    def parked(self, sub) -> bool:
        return id(sub) in self._parked

    def spin_once(self, timeout_sec: float | None = None) -> None:
        self._spin_once_guarded(timeout_sec)

    def spin_once_until_future_complete(self, future, timeout_sec=None) -> None:
        future.add_done_callback(lambda _: self.wake())
        self._spin_once_guarded(timeout_sec, future.done)

    def _spin_once_guarded(self, timeout_sec, wait_condition=lambda: False) -> None:
        try:
            handler, entity, node = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            return
        handler()
        exc = handler.exception()
        if exc is None:
            return
        if isinstance(exc, (ExternalShutdownException, KeyboardInterrupt, SystemExit)):
            raise exc
        self._report(exc, entity, node)

    def _wait_for_ready_callbacks(self, timeout_sec=None, nodes=None, condition=lambda: False):
        """rclpy's wait loop (the pinned rclpy 7.1's order and rules: tasks in progress first,
        then timers, subscriptions, guard conditions, clients, services node by node, waitables
        checked before the next wait), with less Python per wake-up: the nodes' entities are
        gathered again only when a node's lists changed, one wait set is kept while the counts
        stay the same, and a timeout goes to the wait itself instead of a timer made for each
        wait. rclpy's own loop took about 0.4 ms a wake-up for a node with a dozen topics and
        its parameter services, most of a lockstep round (ros/sync.py)."""
        t = timeout_sec.timeout if isinstance(timeout_sec, TimeoutObject) else timeout_sec
        timeout_ns = timeout_sec_to_nsec(t)
        deadline = None if timeout_ns < 0 else time.monotonic_ns() + timeout_ns
        yielded = False
        while not yielded and not self._is_shutdown and not condition():
            use = self.get_nodes() if nodes is None else nodes
            yielded = yield from self._ready_tasks(use)
            entities = self._executable_entities(use)
            remaining = -1 if deadline is None else max(0, deadline - time.monotonic_ns())
            ready, woke = yield from self._wait(use, entities, remaining)
            handled = yield from self._ready_handlers(use, ready)
            yielded = yielded or woke or handled
            if not yielded and (
                timeout_ns == 0 or (deadline is not None and time.monotonic_ns() >= deadline)
            ):
                raise TimeoutException()
        if self._is_shutdown:
            raise ShutdownException()
        if condition():
            raise ConditionReachedException()

    def _ready_tasks(self, use):
        """Yield every task in progress of ``use`` (or of no node) that is neither executing nor
        done, newest first, then forget the finished ones; returns whether it yielded one."""
        yielded = False
        with self._tasks_lock:
            tasks = list(self._tasks)
        if tasks:
            for task, entity, node in reversed(tasks):
                if not task.executing() and not task.done() and (node is None or node in use):
                    yielded = True
                    yield task, entity, node
            with self._tasks_lock:
                self._tasks = [t for t in self._tasks if not t[0].done() and not t[0].cancelled()]
        return yielded

    def _executable_entities(self, use) -> tuple[list, list, list, list, list, list]:
        """The subscriptions, timers, clients, services, guard conditions (the executor's own
        two last; one triggered before and not handled is triggered again) and waitables of
        ``use`` whose callback groups can execute them."""
        subs, timers, clients, services, guards, waitables = self._gather(use)
        parked = self._parked
        subs = [e for e in subs if id(e) not in parked and self.can_execute(e)]
        timers = [e for e in timers if self.can_execute(e)]
        clients = [e for e in clients if self.can_execute(e)]
        services = [e for e in services if self.can_execute(e)]
        waitables = [e for e in waitables if self.can_execute(e)]
        gcs = []
        for gc in guards:
            if self.can_execute(gc):
                if gc._executor_triggered:  # triggered before and not handled: again
                    gc.trigger()
                gcs.append(gc)
        gcs += [self._guard, self._sigint_gc]
        return subs, timers, clients, services, gcs, waitables

    def _wait(self, use, entities, remaining: int):
        """Wait (at most ``remaining`` ns; -1: no limit) until one of ``entities`` is ready;
        mark the ready guard conditions triggered and yield the ready waitables' handlers while
        the context and the waitables are held. Returns the handles of the ready
        subscriptions, timers, clients and services, and whether it yielded."""
        gcs, waitables = entities[4], entities[5]
        yielded = False
        with ExitStack() as stack:
            stack.enter_context(self._context.handle)
            for w in waitables:
                stack.enter_context(w)
            ws = self._filled_wait_set(entities)
            ws.wait(remaining)
            if self._is_shutdown:
                raise ShutdownException()
            if not self._context.ok():
                raise ExternalShutdownException()
            subs_ready = set(ws.get_ready_entities("subscription"))
            guards_ready = set(ws.get_ready_entities("guard_condition"))
            timers_ready = set(ws.get_ready_entities("timer"))
            clients_ready = set(ws.get_ready_entities("client"))
            services_ready = set(ws.get_ready_entities("service"))
            for gc in gcs:
                if gc.handle.pointer in guards_ready:
                    gc._executor_triggered = True
            for node in use:
                for w in node.waitables:
                    if w in waitables and w.is_ready(ws) and w.callback_group.can_execute(w):
                        yielded = True
                        yield self._make_handler(w, node, self._take_waitable), w, node
        return (subs_ready, timers_ready, clients_ready, services_ready), yielded

    def _filled_wait_set(self, entities):
        """The wait set kept for these entity counts (a new one for counts not seen before: a
        parked subscription changes them), cleared and filled with ``entities``; the waitables
        must be entered."""
        subs, timers, clients, services, gcs, waitables = entities
        n_events = sum(w.get_num_entities().num_events for w in waitables)
        counts = (
            len(subs) + sum(w.get_num_entities().num_subscriptions for w in waitables),
            len(gcs) + sum(w.get_num_entities().num_guard_conditions for w in waitables),
            len(timers) + sum(w.get_num_entities().num_timers for w in waitables),
            len(clients) + sum(w.get_num_entities().num_clients for w in waitables),
            len(services) + sum(w.get_num_entities().num_services for w in waitables),
            n_events,
        )
        ws = self._wait_sets.get(counts)
        if ws is None:
            if len(self._wait_sets) > 8:  # entities come and go: keep the recent few
                self._wait_sets.clear()
            ws = self._wait_sets[counts] = _rclpy.WaitSet(*counts, self._context.handle)
        ws.clear_entities()
        for e in subs:
            ws.add_subscription(e.handle)
        for e in clients:
            ws.add_client(e.handle)
        for e in services:
            ws.add_service(e.handle)
        for e in timers:
            ws.add_timer(e.handle)
        for e in gcs:
            ws.add_guard_condition(e.handle)
        for w in waitables:
            w.add_to_wait_set(ws)
        return ws

    def _ready_handlers(self, use, ready):
        """Yield the handlers of what the wait found ready (``ready``: the handles of the ready
        subscriptions, timers, clients and services), node by node: timers, subscriptions,
        triggered guard conditions, clients, services; returns whether it yielded one."""
        subs_ready, timers_ready, clients_ready, services_ready = ready
        yielded = False
        for node in use:
            for tmr in node.timers:
                if tmr.handle.pointer in timers_ready and tmr.handle.is_timer_ready():
                    if tmr.callback_group.can_execute(tmr):
                        yielded = True
                        yield self._make_handler(tmr, node, self._take_timer), tmr, node
            for sub in node.subscriptions:
                if sub.handle.pointer in subs_ready and sub.callback_group.can_execute(sub):
                    yielded = True
                    yield self._make_handler(sub, node, self._take_subscription), sub, node
            for gc in node.guards:
                if gc._executor_triggered and gc.callback_group.can_execute(gc):
                    yielded = True
                    yield self._make_handler(gc, node, self._take_guard_condition), gc, node
            for cli in node.clients:
                if cli.handle.pointer in clients_ready and cli.callback_group.can_execute(cli):
                    yielded = True
                    yield self._make_handler(cli, node, self._take_client), cli, node
            for srv in node.services:
                if srv.handle.pointer in services_ready and srv.callback_group.can_execute(srv):
                    yielded = True
                    yield self._make_handler(srv, node, self._take_service), srv, node
        return yielded

    def _gather(self, nodes) -> tuple[list, list, list, list, list, list]:
        """Every node's subscriptions, timers, clients, services, guard conditions and
        waitables, gathered again only when one of those lists changed."""
        lists = [
            (n._subscriptions, n._timers, n._clients, n._services, n._guards, n._Node__waitables)
            for n in nodes
        ]
        key = tuple(tuple(tuple(map(id, lst)) for lst in per) for per in lists)
        if self._gathered is None or self._gathered[0] != key:
            out = ([], [], [], [], [], [])
            for per in lists:
                for acc, lst in zip(out, per):
                    acc.extend(lst)
            self._gathered = (key, out)
        return self._gathered[1]

    def _take_subscription(self, sub):
        """Take what ``sub`` holds now (at most TAKE_BATCH messages) and run the callback on
        each, an exception in one not stopping the others (overrides rclpy 7.1's one-message
        take; the pinned rclpy is what it was written against)."""
        try:
            taken = take_messages(sub, TAKE_BATCH)
        except RuntimeError:
            if not self._context.ok():  # shutting down: the message goes with the context
                return None
            raise
        if not taken:
            return None
        with_info = getattr(sub, "_callback_type", None) is Subscription.CallbackType.WithMessageInfo

        async def _execute():
            for msg, info in taken:
                try:
                    await await_or_execute(sub.callback, *((msg, info) if with_info else (msg,)))
                except (ExternalShutdownException, KeyboardInterrupt, SystemExit):
                    raise
                except Exception as exc:  # noqa: BLE001 - logged, the next message still runs
                    self._report(exc, sub, None)

        return _execute

    def _report(self, exc: BaseException, entity, node) -> None:
        self.callback_errors += 1
        what = (
            f"subscription '{entity.topic_name}'"
            if hasattr(entity, "topic_name")
            else f"service '{entity.srv_name}'"
            if hasattr(entity, "srv_name")
            else type(entity).__name__.lower()
        )
        now = time.monotonic()
        last, suppressed = self._logged.get(id(entity), (-float("inf"), 0))
        if now - last < ERROR_LOG_PERIOD:
            self._logged[id(entity)] = (last, suppressed + 1)
            return
        self._logged[id(entity)] = (now, 0)
        detail = (
            "".join(traceback.format_exception(exc))
            if last == -float("inf")
            else f"{type(exc).__name__}: {exc}"
        )
        more = f" ({suppressed} more since the last report)" if suppressed else ""
        logger = (
            node.get_logger()
            if node is not None
            else get_logger(entity.logger_name)
            if hasattr(entity, "logger_name")
            else get_logger("executor")
        )
        logger.error(f"the callback of {what} raised; dropped it and kept running{more}: {detail}")


def take_messages(sub, limit: int | None = None) -> list:
    """What subscription ``sub`` holds now, oldest first, at most ``limit``: (message, or its CDR
    bytes for a raw subscription, and its info) each; none once it is destroyed."""
    taken = []
    try:
        with sub.handle:
            while limit is None or len(taken) < limit:
                got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                taken.append(got)
    except InvalidHandle:  # destroyed meanwhile
        return []
    return taken


class LeanNode(Node):
    """A Node whose publishers and subscriptions get no QoS event handlers unless given some:
    rclpy's default ones (warnings of an incompatible QoS or type) are two waitables per
    topic that every wake-up of the executor walks, and the package's nodes use one set of
    named profiles (ros/qos.py)."""

    def create_publisher(self, *args, event_callbacks=None, **kw):
        events = event_callbacks or PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(*args, event_callbacks=events, **kw)

    def create_subscription(self, *args, event_callbacks=None, **kw):
        events = event_callbacks or SubscriptionEventCallbacks(use_default_callbacks=False)
        return super().create_subscription(*args, event_callbacks=events, **kw)


def answer_always(node: Node) -> None:
    """Make every service of ``node`` answer a request whose callback raised: the exception
    is logged and the default response goes back (``success`` false and the error as
    ``message`` where the response has them) instead of no response at all."""
    for srv in node.services:
        if getattr(srv.callback, "_rbs_answers", False):
            continue
        srv.callback = _answering(node, srv.srv_name, srv.srv_type, srv.callback)


def _answering(node: Node, name: str, srv_type, callback):
    def answer(request, response):
        try:
            return callback(request, response)
        except Exception as exc:  # noqa: BLE001 - any failure is answered, never raised into spin
            node.get_logger().error(
                f"service '{name}': request failed, answered with an error: {type(exc).__name__}: {exc}",
                throttle_duration_sec=ERROR_LOG_PERIOD,
            )
            out = srv_type.Response()
            if hasattr(out, "success"):
                out.success = False
            if hasattr(out, "message"):
                out.message = f"{type(exc).__name__}: {exc}"
            return out

    answer._rbs_answers = True
    return answer


def run_node(
    factory: Callable[[], Node],
    args: list[str] | None = None,
    done: Callable[[Node], bool] | None = None,
    progress: Callable[[Node], int] | None = None,
) -> int:
    """Run the node made by ``factory`` until shutdown (or until ``done(node)`` holds).

    With ``progress`` (a count that grows while the node has work, e.g. messages recorded),
    SIGINT and SIGTERM stop the node gracefully instead: the executor keeps taking what DDS
    has already delivered until the count stops growing (at most 2 s), and only then is the
    node destroyed, so a recorder loses nothing it had received.
    """
    argv = args if args is not None else sys.argv
    graceful = progress is not None
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO if graceful else None)
    stop = {"now": False}
    if graceful:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.update(now=True))
    node = None
    try:
        try:
            node = factory()
        except (RockerBogieError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        answer_always(node)
        executor = GuardedExecutor()
        executor.add_node(node)
        if done is None and not graceful:
            executor.spin()
        else:
            while not stop["now"] and not (done is not None and done(node)):
                executor.spin_once(timeout_sec=0.05)
            if graceful:
                deadline, last, quiet = time.monotonic() + 2.0, progress(node), 0
                while time.monotonic() < deadline and quiet < 4:
                    executor.spin_once(timeout_sec=0.05)
                    now = progress(node)
                    quiet = quiet + 1 if now == last else 0
                    last = now
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        skip_exit_collection()  # the node's files are closed: exit without the last collection
    return 0
